"""Dynamic manipulability (paper section VI): M_eta three ways, the indices, maps, outputs."""

import argparse
import csv
import dataclasses

import numpy as np
import pytest

import pru_upr
from pru_upr import kinematics as kin
from pru_upr import manipulability as mm
from pru_upr import reports
from pru_upr.cli import dme as cli_dme
from tolerances import (
    MANIP_ASYMMETRY_VISIBLE,
    MANIP_AXES,
    MANIP_CHUNKED,
    MANIP_CSV_ROUND_TRIP,
    MANIP_INDEX_CROSS_CHECK,
    MANIP_INDEX_SOLVERS,
    MANIP_INERTIA_BRUTE_FORCE,
    MANIP_INERTIA_SOLVERS,
    MANIP_INERTIA_SYMMETRY,
    MANIP_MAP_POINTWISE,
    MANIP_MASS_SCALE,
    MANIP_POSE_STEP,
    MANIP_RANK_DEFECT,
    MANIP_RANK_TWO,
    MANIP_SYMMETRY,
    MANIP_UNIT_BOUND,
)

SMALL = np.radians(np.linspace(-40.0, 40.0, 21))


def random_poses(rng, n=40, z=(0.11, 0.2), ang=0.45):
    return np.column_stack([rng.uniform(*z, n), rng.uniform(-ang, ang, n), rng.uniform(-ang, ang, n)])


def scaled_gap(M, ref):
    """max_ij |M_ij - ref_ij| / sqrt(ref_ii ref_jj), per pose (N,)."""
    d = np.sqrt(np.einsum("nii->ni", ref))
    return np.max(np.abs(M - ref) / (d[:, :, None] * d[:, None, :]), axis=(1, 2))


# --------------------------------------------------------------------------------------------
# M_eta by brute force: body frames of the conventions (section 3), finite differences of
# their poses, kinetic energy, polarisation. No screws, no Pinocchio, no analytic Jacobians.
# --------------------------------------------------------------------------------------------
def body_frames(params, eta):
    """{body: (R (N,3,3), origin (N,3))} from positions only."""
    g = params.geometry
    q = kin.inverse_kinematics(g, eta)
    A = kin.anchors(g, eta)
    B = kin.base_points(g, q)
    p, R = kin.platform_pose(eta)
    n = eta.shape[0]
    ex = np.broadcast_to([1.0, 0.0, 0.0], (n, 3))

    def frame(x, z):
        return np.stack([x, np.cross(z, x), z], axis=-1)

    d1 = (A[:, 0] - B[:, 0]) / g.l1
    d2 = (A[:, 1] - B[:, 1]) / g.l2
    d3 = A[:, 2] - B[:, 2]
    d3 = d3 / np.linalg.norm(d3, axis=-1, keepdims=True)
    y3 = R[..., 1]  # cylinder_3: y parallel to v, z along B3 -> A3
    x3 = np.cross(y3, d3)
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    rz_pi = np.broadcast_to(np.diag([-1.0, -1.0, 1.0]), (n, 3, 3))
    return {
        "slider_1": (eye, B[:, 0]),
        "link_1": (frame(ex, d1), B[:, 0]),
        "slider_2": (rz_pi, B[:, 1]),
        "link_2": (frame(-ex, d2), B[:, 1]),
        "cylinder_3": (np.stack([x3, y3, d3], axis=-1), B[:, 2]),
        "piston_3": (np.stack([x3, y3, d3], axis=-1), A[:, 2]),
        "platform": (R, p),
    }


def kinetic_energy_fd(params, eta, direction, h=MANIP_POSE_STEP):
    """T (N,) of the mechanism moving with eta_dot = direction, from poses at eta +- h direction."""
    plus, minus = body_frames(params, eta + h * direction), body_frames(params, eta - h * direction)
    here = body_frames(params, eta)
    T = np.zeros(eta.shape[0])
    for name, body in params.bodies.items():
        (Rp, op), (Rm, om) = plus[name], minus[name]
        R0 = here[name][0]
        com = np.asarray(body.com)
        cdot = ((op + Rp @ com) - (om + Rm @ com)) / (2 * h)
        W = np.einsum("nij,nkj->nik", (Rp - Rm) / (2 * h), R0)  # Rdot R^T = [omega]x
        omega = 0.5 * np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]], -1)
        Iw = np.einsum("nij,j,nkj,nk->ni", R0, np.asarray(body.moments), R0, omega)
        T += 0.5 * body.mass * np.einsum("ni,ni->n", cdot, cdot) + 0.5 * np.einsum("ni,ni->n", omega, Iw)
    return T


def reduced_inertia_fd(params, eta):
    """M_eta (N,3,3) from T = 1/2 eta_dot^T M_eta eta_dot by polarisation."""
    E = np.eye(3)
    M = np.empty((eta.shape[0], 3, 3))
    for i in range(3):
        M[:, i, i] = 2.0 * kinetic_energy_fd(params, eta, E[i])
        for j in range(i):
            M[:, i, j] = M[:, j, i] = 0.5 * (
                kinetic_energy_fd(params, eta, E[i] + E[j]) - kinetic_energy_fd(params, eta, E[i] - E[j])
            )
    return M


def params_with_piston(params):
    """The paper set with a massive, off-centre piston_3 and off-axis centroids (all bodies count)."""
    b = params.bodies
    bodies = dataclasses.replace(
        b,
        piston_3=pru_upr.BodyInertia(mass=2.0, com=(0.004, -0.003, 0.02), moments=(2e-3, 3e-3, 1.5e-3)),
        cylinder_3=dataclasses.replace(b.cylinder_3, com=(0.005, 0.002, 0.16)),
        link_1=dataclasses.replace(b.link_1, com=(0.001, 0.003, 0.12)),
    )
    return dataclasses.replace(params, bodies=bodies, name="piston")


# --------------------------------------------------------------------------------------------
# M_eta
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["paper", "piston"])
def test_reduced_inertia_three_ways(params, rng, which):
    p = params if which == "paper" else params_with_piston(params)
    eta = random_poses(rng)
    Ms = mm.reduced_inertia(p, eta, "screw")
    Mp = mm.reduced_inertia(p, eta, "pinocchio")
    Mf = reduced_inertia_fd(p, eta)
    gap_sp, gap_sf, gap_pf = scaled_gap(Mp, Ms), scaled_gap(Mf, Ms), scaled_gap(Mf, Mp)
    worst = int(np.argmax(gap_sf))
    assert gap_sp.max() < MANIP_INERTIA_SOLVERS, f"screw vs pinocchio at eta = {eta[int(np.argmax(gap_sp))]}"
    assert gap_sf.max() < MANIP_INERTIA_BRUTE_FORCE, f"screw vs finite differences at eta = {eta[worst]}"
    assert gap_pf.max() < MANIP_INERTIA_BRUTE_FORCE
    # a real inertia: symmetric positive definite, and the platform alone bounds M_zz from below
    assert np.abs(Ms - np.swapaxes(Ms, 1, 2)).max() < MANIP_INERTIA_SYMMETRY * np.abs(Ms).max()
    assert np.linalg.eigvalsh(Ms).min() > 0
    assert (Ms[:, 0, 0] > p.bodies.platform.mass).all()


def test_reduced_inertia_single_pose_and_errors(params):
    eta = np.array(kin.as_batch([0.13, 0.05, 0.1], "eta")[0][0])
    M = mm.reduced_inertia(params, eta)
    assert M.shape == (3, 3)
    assert np.allclose(M, mm.reduced_inertia(params, eta[None])[0], rtol=0, atol=0)
    with pytest.raises(pru_upr.InputError):
        mm.reduced_inertia(params, eta, solver="adams")
    with pytest.raises(pru_upr.WorkspaceError):
        mm.reduced_inertia(params, [0.3, 0.0, 0.0])  # above the links' reach


# --------------------------------------------------------------------------------------------
# The indices
# --------------------------------------------------------------------------------------------
def test_indices_in_unit_interval_and_cross_checked(params, rng):
    eta = random_poses(rng, n=60)
    r = mm.manipulability(params, eta)
    for omega in (r.omega_r, r.omega_t):
        assert omega.shape == (60,)
        assert (omega > 0).all() and (omega <= 1 + MANIP_UNIT_BOUND).all()
    # independently: nonzero eigenvalues of J~^+T M~^T M~ J~^+ (eq. 53) with numpy's pinv
    Jd = kin.actuator_jacobian(params.geometry, eta)
    Jt = kin.twist_jacobian(eta) @ np.linalg.inv(Jd)
    Mt = np.swapaxes(np.linalg.inv(Jd), 1, 2) @ mm.reduced_inertia(params, eta) @ np.linalg.inv(Jd)
    for rows, omega, sigma in ((slice(0, 3), r.omega_r, r.sigma_r), (slice(3, 6), r.omega_t, r.sigma_t)):
        A = Mt @ np.linalg.pinv(Jt[:, rows], rcond=1e-10)
        lam = np.linalg.eigvalsh(np.swapaxes(A, 1, 2) @ A)  # ascending; lam[:, 0] ~ 0
        assert (np.abs(lam[:, 0]) < MANIP_RANK_TWO * lam[:, 2]).all(), "M~ J~^+ must have rank 2"
        assert np.abs(np.sqrt(lam[:, 1] / lam[:, 2]) - omega).max() < MANIP_INDEX_CROSS_CHECK
        assert np.abs(np.sqrt(lam[:, 2]) - sigma[:, 0]).max() < MANIP_INDEX_CROSS_CHECK * sigma[:, 0].max()
        assert (sigma[:, 2] < MANIP_RANK_TWO * sigma[:, 0]).all()
    assert (r.rank_defect < MANIP_RANK_DEFECT).all()


def test_ellipsoid_axes(params, rng):
    """Semi-axes lie on eq. (53)'s ellipsoid, are orthogonal, and lie in the plane of feasible accelerations."""
    eta = random_poses(rng, n=30)
    r = mm.manipulability(params, eta)
    _, R = kin.platform_pose(eta)
    normals = {  # the platform rotates about axes in span(x, v); o moves in the y-z plane
        "r": np.cross(np.broadcast_to([1.0, 0, 0], (30, 3)), R[..., 1]),
        "t": np.broadcast_to([1.0, 0, 0], (30, 3)),
    }
    Jd_inv = np.linalg.inv(kin.actuator_jacobian(params.geometry, eta))
    Jt = kin.twist_jacobian(eta) @ Jd_inv
    for key, rows in (("r", slice(0, 3)), ("t", slice(3, 6))):
        X = getattr(r, f"axes_{key}")
        assert X.shape == (30, 3, 3) and np.all(X[:, :, 2] == 0)
        L = np.linalg.norm(X[:, :, :2], axis=1)
        assert (L[:, 0] >= L[:, 1]).all()
        ratio = L[:, 1] / L[:, 0]
        assert np.abs(ratio - getattr(r, f"omega_{key}")).max() < MANIP_AXES
        n = normals[key] / np.linalg.norm(normals[key], axis=-1, keepdims=True)
        assert np.abs(np.einsum("ni,nik->nk", n, X[:, :, :2])).max() < MANIP_AXES * L.max()
        assert np.abs(np.einsum("ni,ni->n", X[:, :, 0], X[:, :, 1])).max() < MANIP_AXES * L.max() ** 2
        # the actuator force that gives a semi-axis acceleration has unit norm (eq. 52/53)
        A = r.actuator_inertia @ np.linalg.pinv(Jt[:, rows], rcond=1e-10)
        F = np.einsum("nij,njk->nik", A, X[:, :, :2])
        assert np.abs(np.linalg.norm(F, axis=1) - 1.0).max() < MANIP_AXES


def test_indices_do_not_depend_on_the_mass_scale(params, rng):
    eta = random_poses(rng, n=10)
    M = mm.reduced_inertia(params, eta)
    a = mm.manipulability(params, eta, m_eta=M)
    b = mm.manipulability(params, eta, m_eta=3.0 * M)
    assert a.solver == "given"
    assert np.abs(a.omega_t - b.omega_t).max() < MANIP_MASS_SCALE
    assert np.abs(a.omega_r - b.omega_r).max() < MANIP_MASS_SCALE
    # the ellipses X X^T (free of the singular vectors' signs) shrink by the mass factor squared
    for key in ("axes_t", "axes_r"):
        Ea, Eb = (np.einsum("nik,njk->nij", getattr(x, key), getattr(x, key)) for x in (a, b))
        assert np.abs(9.0 * Eb - Ea).max() < MANIP_MASS_SCALE * np.abs(Ea).max()


def test_solvers_give_the_same_indices(params, rng):
    eta = random_poses(rng, n=20)
    s, p = mm.manipulability(params, eta, "screw"), mm.manipulability(params, eta, "pinocchio")
    assert np.abs(s.omega_t - p.omega_t).max() < MANIP_INDEX_SOLVERS
    assert np.abs(s.omega_r - p.omega_r).max() < MANIP_INDEX_SOLVERS


def test_symmetric_in_alpha_for_the_paper_geometry(params, rng):
    g = params.geometry
    assert g.a1 == g.a2 and g.l1 == g.l2
    eta = random_poses(rng, n=40)
    mirror = eta * np.array([1.0, -1.0, 1.0])
    a, b = mm.manipulability(params, eta), mm.manipulability(params, mirror)
    assert np.abs(a.omega_t - b.omega_t).max() < MANIP_SYMMETRY
    assert np.abs(a.omega_r - b.omega_r).max() < MANIP_SYMMETRY
    # ... and a robot that is not symmetric is not: the check above can fail
    lopsided = dataclasses.replace(params, geometry=dataclasses.replace(g, a2=0.06, l2=0.25))
    c, d = mm.manipulability(lopsided, eta), mm.manipulability(lopsided, mirror)
    assert np.abs(c.omega_t - d.omega_t).max() > MANIP_ASYMMETRY_VISIBLE


def test_single_pose_gives_scalars_and_read_only_arrays(params):
    r = mm.manipulability(params, [0.13, 0.05, 0.1])
    assert isinstance(r.omega_r, float) and isinstance(r.omega_t, float)
    assert r.axes_r.shape == (3, 3) and r.sigma_t.shape == (3,) and r.eta.shape == (3,)
    with pytest.raises(ValueError, match="read-only"):
        r.axes_t[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.omega_r = 0.5  # type: ignore[misc]


def test_manipulability_raises_out_of_reach_and_at_singularities(params):
    with pytest.raises(pru_upr.WorkspaceError):
        mm.manipulability(params, [[0.13, 0.0, 0.0], [0.30, 0.0, 0.0]])
    # limb 3 along u: p - B3 parallel to u, i.e. tan(beta) = z / (b3 cos(alpha)) (independent of a3)
    z = 0.10
    singular = [z, 0.0, np.arctan(z / params.geometry.b3)]
    assert kin.check(params.geometry, singular, params.limits).singular
    with pytest.raises(pru_upr.SingularityError) as info:
        mm.manipulability(params, singular)
    assert info.value.kind in ("actuator", "parallel")
    with pytest.raises(pru_upr.InputError):
        mm.manipulability(params, [0.13, 0.0, 0.0], m_eta=np.eye(2))
    with pytest.raises(pru_upr.InputError):
        mm.manipulability(params, [0.13, 0.0, np.nan])


# --------------------------------------------------------------------------------------------
# Maps
# --------------------------------------------------------------------------------------------
def test_map_masks_instead_of_raising(params):
    z = 0.10
    beta_s = np.arctan(z / params.geometry.b3)  # on the singular curve at alpha = 0
    beta = np.sort(np.concatenate([SMALL, [beta_s]]))
    m = mm.dme_map(params, z, SMALL, beta)
    assert m.omega_t.shape == (21, 22) and m.reason.shape == (21, 22)
    j = int(np.argmin(np.abs(beta - beta_s)))
    assert m.mask[10, j] and m.reason[10, j].startswith("singular (") and m.reachable[10, j]
    assert m.omega_t.mask[10, j] and m.omega_r.mask[10, j]
    others = np.ones_like(m.mask)
    others[10, j] = False
    assert not m.mask[others].any()

    # z = 0.22: the links cannot reach for large |alpha|; far above: nothing is reachable
    high = mm.dme_map(params, 0.22, SMALL, SMALL)
    assert high.mask.any() and not high.mask.all()
    assert all(r.startswith(("reach", "actuator_limit", "anchor")) for r in high.reason[high.mask])
    assert np.isnan(high.omega_t.data[high.mask]).all()
    assert np.isfinite(high.omega_t.data[~high.mask]).all()
    assert not high.reachable[high.mask].any()
    void = mm.dme_map(params, 0.40, SMALL[:5], SMALL[:5])
    assert void.mask.all() and void.valid_fraction == 0.0
    stats = mm.dme_statistics(void)
    assert stats.omega_t.maximum is None


def test_map_matches_pointwise_indices(params):
    m = mm.dme_map(params, 0.14, SMALL, SMALL)
    i, j = 3, 17
    r = mm.manipulability(params, [0.14, SMALL[i], SMALL[j]])
    assert (
        abs(m.omega_t[i, j] - r.omega_t) < MANIP_MAP_POINTWISE
        and abs(m.omega_r[i, j] - r.omega_r) < MANIP_MAP_POINTWISE
    )
    assert m.omega_t.min() > 0 and m.omega_t.max() <= 1
    st = mm.dme_statistics(m)
    assert st.omega_t.alpha_asymmetry < MANIP_SYMMETRY and st.omega_r.alpha_asymmetry < MANIP_SYMMETRY
    assert st.omega_r.beta_asymmetry > MANIP_ASYMMETRY_VISIBLE  # the paper: asymmetric in beta


def test_map_survives_a_solver_that_refuses_poses(params, monkeypatch):
    real = mm._raw_reduced_inertia

    def picky(p, eta, solver, model):
        bad = np.flatnonzero(eta[:, 1] > 0.5)
        if bad.size:
            raise pru_upr.SingularityError("refused", kind="actuator", index=int(bad[0]))
        return real(p, eta, solver, model)

    monkeypatch.setattr(mm, "_raw_reduced_inertia", picky)
    m = mm.dme_map(params, 0.14, SMALL, SMALL[:7])
    refused = SMALL > 0.5
    assert (m.reason[refused] == "singular (solver)").all() and m.mask[refused].all()
    assert not m.mask[~refused].any()


def test_chunked_threads_match_one_batch(params, monkeypatch):
    ang = np.radians(np.linspace(-40, 40, 41))
    one = mm.dme_map(params, 0.18, ang, ang)
    monkeypatch.setattr(mm, "_CHUNK", 97)
    many = mm.dme_map(params, 0.18, ang, ang)
    assert np.array_equal(one.mask, many.mask) and np.array_equal(one.reason, many.reason)
    assert np.abs(one.omega_r - many.omega_r).max() < MANIP_CHUNKED


def test_map_input_errors(params):
    for bad in (0.0, -0.1, np.nan, "high"):
        with pytest.raises(pru_upr.InputError):
            mm.dme_map(params, bad, SMALL, SMALL)
    with pytest.raises(pru_upr.InputError):
        mm.dme_map(params, 0.14, np.zeros((2, 2)), SMALL)
    with pytest.raises(pru_upr.InputError):
        mm.dme_map(params, 0.14, [], SMALL)
    with pytest.raises(pru_upr.InputError):
        mm.dme_map(params, 0.14, SMALL, SMALL, solver="adams")
    with pytest.raises(pru_upr.InputError):
        mm.dme_maps(params, zs=())


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_maps():
    return mm.dme_maps(pru_upr.Parameters.paper(), zs=(0.10, 0.22), alpha=SMALL, beta=SMALL, progress=False)


def test_csv_and_png_are_written(small_maps, tmp_path):
    import matplotlib.image

    out = reports.write_dme_outputs(small_maps, tmp_path / "dme")
    with out.csv.open() as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == reports.DME_CSV_COLUMNS
    assert len(rows) == 2 * 21 * 21
    first = rows[0]
    assert float(first["z"]) == 0.10 and float(first["alpha_deg"]) == -40 and float(first["beta_deg"]) == -40
    m = small_maps[1]
    masked = [r for r in rows if r["reason"]]
    assert len(masked) == int(m.mask.sum()) > 0
    assert all(r["omega_t"] == "" and r["omega_r"] == "" for r in masked)
    valid = [r for r in rows if not r["reason"]]
    vals = np.array([float(r["omega_t"]) for r in valid])
    assert (vals > 0).all() and (vals <= 1).all()
    # the CSV holds the map's numbers
    k = 21 * 21 + 5 * 21 + 9  # z = 0.22, alpha index 5, beta index 9
    assert float(rows[k]["alpha_deg"]) == pytest.approx(np.degrees(SMALL[5]))
    assert float(rows[k]["omega_r"]) == pytest.approx(float(m.omega_r[5, 9]), rel=MANIP_CSV_ROUND_TRIP)

    img = matplotlib.image.imread(out.figure)
    h, w = img.shape[:2]
    assert w > 800 and h > 500
    rgb = img[..., :3].reshape(-1, 3)
    assert rgb.std() > 0.1  # not blank
    assert len(np.unique(np.round(rgb * 255).astype(int), axis=0)) > 200  # colour maps, not just text
    assert "omega_T" in out.statistics.read_text()


def test_statistics(small_maps):
    st = [mm.dme_statistics(m) for m in small_maps]
    for s, m in zip(st, small_maps, strict=True):
        for name in ("omega_t", "omega_r"):
            x = getattr(s, name)
            w = getattr(m, name)
            assert x.maximum == pytest.approx(float(w.max()))
            i = int(np.argmin(np.abs(m.alpha_deg - x.argmax_alpha_deg)))
            j = int(np.argmin(np.abs(m.beta_deg - x.argmax_beta_deg)))
            assert w[i, j] == x.maximum
            assert 0.0 <= x.collapsed_fraction <= 1.0
            assert x.collapsed_fraction == pytest.approx(float((w < 0.1).sum() / w.count()))
    # the paper's trend that survives with a3 assumed: omega_R's maximum falls as z rises
    assert st[1].omega_r.maximum < st[0].omega_r.maximum
    table = reports.statistics_table(st)
    assert table.count("\n") == 2 + 4


def test_cli_subcommand(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="pru-upr")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--params")
    cli_dme.add_dme_subcommand(parser.add_subparsers(dest="command"), parents=[common])
    args = parser.parse_args(["dme", "--z", "0.12", "0.2", "--out", str(tmp_path), "--samples", "11", "--no-progress"])
    assert args.func(args) == 0
    assert (tmp_path / "dme_maps.png").stat().st_size > 10_000
    assert (tmp_path / "dme_maps.csv").read_text().count("\n") == 1 + 2 * 11 * 11
    assert "omega_R" in capsys.readouterr().out
