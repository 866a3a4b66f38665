"""The robot as built: build errors, their compatibility, and the kinematics of a built set."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pru_upr import Parameters
from pru_upr import kinematics as K
from pru_upr.build import BuildErrors
from pru_upr.errors import ParameterError

PAPER = Parameters.paper()
RNG = np.random.default_rng(7)
ETA = np.stack([RNG.uniform(0.10, 0.22, 40), RNG.uniform(-0.4, 0.4, 40), RNG.uniform(-0.4, 0.4, 40)], axis=-1)


def built(seed: int, position: float = 1e-3, angle: float = np.radians(0.5)) -> Parameters:
    return PAPER.perturbed(position=position, angle=angle, seed=seed)


# --- the error model --------------------------------------------------------------------------
def test_ideal_is_default_and_paper_unchanged() -> None:
    assert PAPER.geometry.errors == BuildErrors()
    assert PAPER.geometry.is_ideal
    assert "errors" not in PAPER.to_dict()["geometry"]


def test_toml_round_trip_of_a_built_set(tmp_path) -> None:
    p = built(3)
    path = tmp_path / "built.toml"
    p.to_toml(path)
    assert "[geometry.errors]" in path.read_text()
    back = Parameters.from_toml(path)
    assert back == p
    assert back.geometry.errors == p.geometry.errors


def test_perturbed_is_seeded_compatible_and_sized() -> None:
    a, b, c = built(1), built(1), built(2)
    assert a == b and a != c
    e = a.geometry.errors
    assert e.slider_1_axis[1] == 0.0 and e.slider_2_axis[1] == 0.0
    assert e.anchor_1[0] == e.anchor_2[0] and e.anchor_1[2] == e.anchor_2[2]
    p1, p2 = e.planes()
    assert abs(p1 - p2) < 1e-15
    assert max(abs(v) for v in e.slider_1 + e.anchor_3) <= 1e-3
    assert max(abs(v) for v in e.piston_3_axis) <= np.radians(0.5)
    for seed in (-1, 1.5, True):  # numpy's ValueError before; now the package's error, naming the seed
        with pytest.raises(ParameterError, match=rf"seed must be None or a whole number >= 0, got {seed!r}"):
            PAPER.perturbed(seed=seed)  # type: ignore[arg-type]


def test_encoder_offsets_map_readings_to_q() -> None:
    e = built(2).geometry.errors
    q = K.inverse_kinematics(built(2).geometry, ETA[:3])
    readings = e.readings_of_q(q)
    assert np.abs(readings - q).max() > 1e-6 and np.abs(e.q_of_readings(readings) - q).max() < 1e-16
    assert np.abs(readings + np.asarray(e.encoder_offset) - q).max() < 1e-16


@pytest.mark.parametrize(
    ("errors", "field"),
    [
        ({"slider_1_axis": (0.0, 1e-3)}, "geometry.errors.slider_1_axis[1]"),
        ({"ujoint_1": (3e-4, 0.0, 0.0)}, "geometry.errors.ujoint_2[0]"),
        ({"anchor_1": (0.0, 0.0, 3e-4)}, "geometry.errors.anchor_2[2]"),
        ({"anchor_2": (3e-4, 0.0, 0.0)}, "geometry.errors.anchor_2[0]"),
    ],
)
def test_incompatible_set_is_refused_with_field_and_gap(errors: dict, field: str) -> None:
    with pytest.raises(ParameterError, match="loops would be left open by about") as info:
        dataclasses.replace(PAPER.geometry, errors=BuildErrors(**errors))
    assert info.value.field == field


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ({"anchor_3": [True, 0.0, 0.0]}, "geometry.errors.anchor_3[0]"),
        ({"anchor_3": [float("nan"), 0.0, 0.0]}, "geometry.errors.anchor_3[0]"),
        ({"tool": [0.0, 0.0]}, "geometry.errors.tool"),
        ({"piston_3_axis": [0.0, 1.0]}, "geometry.errors.piston_3_axis[1]"),
        ({"nonsense": [0.0, 0.0, 0.0]}, "geometry.errors.nonsense"),
    ],
)
def test_bad_error_fields_are_refused(table: dict, field: str) -> None:
    d = PAPER.to_dict()
    d["geometry"]["errors"] = table
    with pytest.raises(ParameterError) as info:
        Parameters.from_dict(d)
    assert info.value.field == field


def test_errors_too_large_to_assemble_are_refused() -> None:
    g = dataclasses.replace(PAPER.geometry, errors=BuildErrors(ujoint_3=(0.0, 0.0, 0.3)))
    with pytest.raises(ParameterError, match="too large for the robot to assemble") as info:
        dataclasses.replace(PAPER, geometry=g)
    assert info.value.field == "geometry.errors.ujoint_3[2]" and info.value.value == 0.3


# --- kinematics of a built set ------------------------------------------------------------------
def test_built_formulas_reduce_to_eq8_on_the_ideal_geometry() -> None:
    from pru_upr import _built

    g = PAPER.geometry
    t = _built.terms(g, *ETA.T)
    assert np.abs(np.stack(t["q"], axis=-1) - K.inverse_kinematics(g, ETA)).max() < 1e-15
    assert np.abs(np.stack(_built.tree(t, ETA[:, 1], ETA[:, 2]), axis=-1) - K.joint_positions(g, ETA)).max() < 1e-14


@pytest.mark.parametrize("seed", range(4))
def test_fk_of_ik_is_identity_on_built_sets(seed: int) -> None:
    g = built(seed).geometry
    q = K.inverse_kinematics(g, ETA)
    assert np.abs(K.forward_kinematics(g, q, tol=1e-14) - ETA).max() < 1e-12
    assert np.abs(q - K.inverse_kinematics(PAPER.geometry, ETA)).max() > 1e-5  # the errors matter


def test_jacobians_of_a_built_set_match_finite_differences() -> None:
    g = built(5).geometry
    h = 1e-6
    eye = np.eye(3)
    fd = np.stack(
        [
            (K.inverse_kinematics(g, ETA + h * eye[k]) - K.inverse_kinematics(g, ETA - h * eye[k])) / (2 * h)
            for k in range(3)
        ],
        axis=-1,
    )
    assert np.abs(K.actuator_jacobian(g, ETA) - fd).max() < 1e-7
    pos = [K.platform_pose(ETA + s * h * eye[k], g)[0] for k in range(3) for s in (1, -1)]
    fd_p = np.stack([(pos[2 * k] - pos[2 * k + 1]) / (2 * h) for k in range(3)], axis=-1)
    Je = K.twist_jacobian(ETA, g)
    assert np.abs(Je[:, 3:] - fd_p).max() < 1e-8
    assert np.abs(Je[:, 3, :]).max() > 1e-5  # the parasitic x moves
    ed = RNG.normal(size=ETA.shape)
    fd_dot = (K.twist_jacobian(ETA + h * ed, g) - K.twist_jacobian(ETA - h * ed, g)) / (2 * h)
    assert np.abs(K.twist_jacobian_dot(ETA, ed, g) - fd_dot).max() < 1e-7
    G = K.tree_jacobian(g, ETA)
    fd_tree = np.stack(
        [(K.joint_positions(g, ETA + h * eye[k]) - K.joint_positions(g, ETA - h * eye[k])) / (2 * h) for k in range(3)],
        axis=-1,
    )
    assert np.abs(G - fd_tree).max() < 1e-7


def test_tool_point_round_trip_on_a_built_set() -> None:
    g = built(6).geometry
    tool = K.tool_point(g, ETA)
    assert np.abs(K.tool_to_eta(g, tool) - ETA).max() < 1e-12
    assert np.abs(tool - K.tool_point(PAPER.geometry, ETA)).max() > 1e-5


# --- both solvers on built sets -----------------------------------------------------------------
def _random_motion(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    eta = np.stack([rng.uniform(0.11, 0.21, n), rng.uniform(-0.35, 0.35, n), rng.uniform(-0.35, 0.35, n)], axis=-1)
    return eta, rng.normal(scale=0.5, size=(n, 3)), rng.normal(scale=3.0, size=(n, 3))


def test_the_urdf_of_a_built_set_closes_at_the_fk_configuration() -> None:
    from pru_upr.pinocchio.model import ClosedLoopModel

    for seed in range(3):
        p = built(seed)
        m = ClosedLoopModel(p)
        q_act = K.inverse_kinematics(p.geometry, ETA[:8])
        eta = K.forward_kinematics(p.geometry, q_act)
        assert np.abs(m.closure_residual(m.tree_configuration(eta))).max() < 1e-12
        # and Pinocchio's own constrained FK from the actuators lands on the same pose
        qt = m.configuration_from_actuators(q_act[:2])
        assert np.abs(qt - m.tree_configuration(eta[:2])).max() < 1e-9


def test_screw_and_pinocchio_agree_on_20_random_builds() -> None:
    from pru_upr.pinocchio.model import ClosedLoopModel
    from pru_upr.screw import pru_upr as S

    rng = np.random.default_rng(11)
    worst = 0.0
    for seed in range(20):
        p = built(100 + seed)
        eta, ed, edd = _random_motion(rng, 12)
        tau_s = S.inverse_dynamics(p, eta, ed, edd)
        tau_p = ClosedLoopModel(p).inverse_dynamics(eta, ed, edd).tau
        worst = max(worst, float(np.abs(tau_s - tau_p).max()))
    assert worst < 1e-9


def test_a_built_set_is_not_answered_by_the_ideal_kernels() -> None:
    from pru_upr.screw import pru_upr as S

    p = built(4)
    eta, ed, edd = _random_motion(np.random.default_rng(3), 6)
    for backend in ("auto", "compiled"):
        tau = S.inverse_dynamics(p, eta, ed, edd, backend=backend)
        assert np.array_equal(tau, S.inverse_dynamics(p, eta, ed, edd, backend="numpy"))
    assert np.abs(tau - S.inverse_dynamics(PAPER, eta, ed, edd)).max() > 1e-3
    assert np.abs(S.reduced_inertia(p, eta) - S.reduced_inertia(p, eta, backend="numpy")).max() == 0.0


def test_the_compiled_tree_motion_of_a_built_set_is_the_numpy_one() -> None:
    pytest.importorskip("numba")
    rng = np.random.default_rng(21)
    for seed in range(3):
        p = built(30 + seed)
        eta, ed, edd = _random_motion(rng, 40)
        e, _ = K.as_batch(eta, "eta")
        out = K.compiled_tree_motion(p.geometry, p.limits, e, ed, edd)
        assert out is not None  # the built robot's compiled closed form answers
        q, v, a, G, Jinv = out
        m = K.joint_motion(p.geometry, eta, ed, edd)
        assert np.abs(q - m.q).max() < 1e-14 and np.abs(v - m.v).max() < 1e-13
        assert np.abs(a - m.a).max() < 1e-12 * np.abs(m.a).max()
        assert np.abs(G - K.tree_jacobian(p.geometry, eta)).max() < 1e-13
        assert np.abs(Jinv - np.linalg.inv(K.actuator_jacobian(p.geometry, eta))).max() < 1e-12
    # a pose outside the built robot's workspace is left to the numpy path (which raises)
    bad = np.array([[0.40, 0.0, 0.0]])
    assert K.compiled_tree_motion(p.geometry, p.limits, bad, np.zeros(3), np.zeros(3)) is None


def test_power_balance_on_a_built_set() -> None:
    """tau . q_dot = d/dt (kinetic + potential energy) along the helix, on a built robot."""
    from pru_upr.screw import pru_upr as S
    from pru_upr.trajectory import paper_helix

    p = built(8)
    t = np.linspace(0.05, 0.55, 11)
    dt = 1e-5
    h, hp, hm = paper_helix(t), paper_helix(t + dt), paper_helix(t - dt)
    tau = S.inverse_dynamics(p, h.eta, h.eta_dot, h.eta_ddot)
    _, qd, _ = K.actuator_motion(p.geometry, h.eta, h.eta_dot, h.eta_ddot)
    power = np.einsum("ni,ni->n", tau, qd)

    def energy(x) -> np.ndarray:
        kin, pot = S.mechanical_energy(p, x.eta, x.eta_dot)
        return (kin + pot).sum(axis=1)

    dE = (energy(hp) - energy(hm)) / (2 * dt)
    assert np.abs(power - dE).max() < 1e-6 * np.abs(power).max()


# --- downstream on a built set ------------------------------------------------------------------
def test_body_frames_of_a_built_set_are_the_urdf_frames() -> None:
    import pinocchio as pin

    from pru_upr.pinocchio.model import ClosedLoopModel
    from pru_upr.screw import body_poses
    from pru_upr.topology import BODY_NAMES

    p = built(9)
    cl = ClosedLoopModel(p)
    eta = ETA[:5]
    R, c = body_poses(p, eta)
    com = np.array([b.com for _, b in p.bodies.items()])
    origin = c - np.einsum("nbij,bj->nbi", R, com)
    m, d = cl.model, cl.model.createData()
    for k in range(eta.shape[0]):
        pin.framesForwardKinematics(m, d, cl.tree_configuration(eta[k]))
        for b, name in enumerate(BODY_NAMES):
            M = d.oMf[m.getFrameId(name)]
            assert np.abs(M.rotation - R[k, b]).max() < 1e-12, name
            assert np.abs(M.translation - origin[k, b]).max() < 1e-12, name


def test_identification_regressors_on_a_built_set() -> None:
    from pru_upr.identification import layout as L
    from pru_upr.identification.base import random_states
    from pru_upr.identification.regressor import regressor
    from pru_upr.pinocchio.model import ClosedLoopModel
    from pru_upr.pinocchio.regressor import pinocchio_regressor
    from pru_upr.screw import pru_upr as S

    p = built(10)
    eta, ed, edd = random_states(p, 12, seed=4)
    tau = S.inverse_dynamics(p, eta, ed, edd)
    theta = L.parameter_vector(p)
    theta[L.N_BODY_PARAMETERS :] = 0.0  # the mechanism alone (no drive columns)
    for backend in ("numpy", "auto"):
        Y = regressor(p, eta, ed, edd, backend=backend)
        assert np.abs(Y @ theta - tau).max() < 1e-9
    Yp = pinocchio_regressor(ClosedLoopModel(p), eta, ed, edd)
    assert np.abs(Yp @ theta - tau).max() < 1e-9


def test_dme_of_a_built_set_agrees_between_solvers() -> None:
    from pru_upr import Robot
    from pru_upr.trajectory import paper_helix

    eta = paper_helix(samples=7).eta
    r = Robot(built(12))
    ms, mp = r.manipulability(eta), r.manipulability(eta, solver="pinocchio")
    assert np.abs(ms.omega_t - mp.omega_t).max() < 1e-9 and np.abs(ms.omega_r - mp.omega_r).max() < 1e-9
    m0 = Robot(PAPER).manipulability(eta)
    assert 1e-6 < np.abs(ms.omega_t - m0.omega_t).max() < 0.05  # a small, real change
    assert np.all(ms.rank_defect > 1e-6)  # the parasitic translation, reported


def test_sizing_and_planning_on_a_built_set() -> None:
    from pru_upr import Robot
    from pru_upr.trajectory import paper_helix, tool_path

    r = Robot(built(13))
    h = paper_helix(samples=31)
    ls, lp = r.motor_loads(h), r.motor_loads(h, solver="pinocchio")
    assert np.abs(ls.torque - lp.torque).max() < 1e-9
    assert np.abs(ls.torque - Robot(PAPER).motor_loads(h).torque).max() > 1e-4
    # a tool path of the built robot, and the time-optimal plan through its tool points
    tool = r.tool_point(h.eta)
    speed = np.gradient(tool, h.t, axis=0)
    back = tool_path(r.geometry, h.t, tool, speed, np.gradient(speed, h.t, axis=0))
    assert np.abs(back.eta - h.eta).max() < 1e-12
    assert np.abs(r.tool_point(back.eta) - tool).max() < 1e-12
    waypoints = tool[::6]
    plan = r.time_optimal(waypoints, grid=200)
    assert np.abs(r.tool_point(plan.eta[[0, -1]]) - waypoints[[0, -1]]).max() < 1e-9


def test_control_on_a_built_set() -> None:
    from pru_upr import Robot
    from pru_upr.errors import InputError
    from pru_upr.trajectory import paper_helix

    r = Robot(built(14))
    h = paper_helix(samples=61)
    ideal_model = r.track(h, "pd", solver="pinocchio", model=PAPER)
    # the Pinocchio plant is the built robot: its welds hold, its q and tool follow its kinematics
    assert np.abs(ideal_model.closure_position).max() < 1e-8
    assert np.abs(K.inverse_kinematics(r.geometry, ideal_model.eta) - ideal_model.q).max() < 1e-8
    assert np.abs(K.tool_point(r.geometry, ideal_model.eta) - ideal_model.tool).max() < 1e-12
    # a controller with the built (calibrated) model tracks the tool ten times better than the ideal one
    built_model = r.track(h, "pd", solver="pinocchio")
    assert built_model.tool_error.max() < 0.1 * ideal_model.tool_error.max()
    with pytest.raises(InputError, match="build errors"):
        r.track(h, "pd")


def test_urdf_and_mjcf_commands_on_a_built_set(tmp_path) -> None:
    import subprocess
    import sys

    p = built(15)
    toml = tmp_path / "built.toml"
    p.to_toml(toml)
    cli = [sys.executable, "-m", "pru_upr.cli"]
    subprocess.run([*cli, "urdf", "--params", str(toml), "--out", str(tmp_path / "u")], check=True, capture_output=True)
    urdf = next((tmp_path / "u").rglob("*.urdf")).read_text()
    from pru_upr.description import urdf_text

    assert urdf == urdf_text(p, standalone=True) or urdf == urdf_text(p)
    out = subprocess.run(
        [*cli, "mjcf", "--params", str(toml), "--out", str(tmp_path / "m")], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    mujoco = pytest.importorskip("mujoco")
    from pru_upr import mjcf

    model, data = mjcf.load_mujoco(p)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, mjcf.HOME_KEY)
    mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    assert np.abs(data.efc_pos[:12]).max() < 1e-12  # the welds close at the built robot's home pose
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, mjcf.TOOL_SITE)
    home = np.array([0.5 * p.geometry.l1, 0.0, 0.0])
    assert np.abs(data.site_xpos[site] - K.tool_point(p.geometry, home)).max() < 1e-12


def test_viewer_scene_of_a_built_set() -> None:
    from pru_upr import viewer
    from pru_upr.trajectory import paper_helix

    p = built(16)
    h = paper_helix(samples=31)
    tau = {"screw": np.zeros((31, 3))}
    scene = viewer.build_scene(
        h, p, tau, np.tile(np.diag([0.05, 0.03, 0.0]), (31, 1, 1)), speed=0.5, fps=30.0, force_scale=None,
        ellipsoid_scale=1.0,
    )  # fmt: skip
    (frame,) = [tr for tr in scene.tracks if tr.path == f"{viewer.ROOT}/platform_frame"]
    pos, rot = K.platform_pose(h.eta[scene.samples], p.geometry)
    assert np.abs(frame.position - pos).max() < 1e-9
    assert np.abs(frame.rotation - rot).max() < 1e-9


def test_wrench_matrix_of_a_built_set_holds_constraint_wrenches() -> None:
    """Rows 3-5 of the wrench matrix are reciprocal to the joint screws of the limbs they constrain."""
    from pru_upr.screw import solve

    p = built(17)
    eta = ETA[:6]
    S = solve(p, eta, np.zeros(3), np.zeros(3)).limb_jacobians  # (N, limb, 6, joint), twists (w; v) at O
    W = K.wrench_matrix(p.geometry, eta)  # rows (f; m / l1)
    L = p.geometry.l1

    def reciprocal(row: int, limb: int) -> float:
        f, m = W[:, row, :3], W[:, row, 3:] * L
        return float(
            np.abs(np.einsum("ni,nij->nj", f, S[:, limb, 3:]) + np.einsum("ni,nij->nj", m, S[:, limb, :3])).max()
        )

    assert max(reciprocal(3, 0), reciprocal(3, 1), reciprocal(4, 0), reciprocal(4, 1), reciprocal(4, 2)) < 1e-12
    assert reciprocal(5, 2) < 1e-12
    # the reactions (minimum-norm weld wrenches) of both solvers agree on a built set
    from pru_upr import Robot

    r = Robot(p)
    ed, edd = np.full((6, 3), 0.2), np.full((6, 3), 1.0)
    a, b = r.reactions(eta, ed, edd), r.reactions(eta, ed, edd, solver="pinocchio")
    assert np.abs(a.wrenches - b.wrenches).max() < 1e-9
