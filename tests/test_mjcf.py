"""The MJCF export: its text, MuJoCo reading and simulating it, Pinocchio's MJCF reader reading it."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import pru_upr
from pru_upr import description, kinematics, mjcf
from pru_upr.errors import InputError, MissingDependencyError, ParameterError, WorkspaceError
from pru_upr.pinocchio import collision
from pru_upr.trajectory import paper_helix
from tolerances import (
    MJCF_CLEARANCE_MATCH,
    MJCF_CLOSED,
    MJCF_CLOSURE_TARGET,
    MJCF_HOME_HOLD,
    MJCF_ID_AGREEMENT,
    MJCF_TRACK_OPEN_LOOP,
    MJCF_TRACK_PD,
)

try:
    import mujoco
except ImportError:  # pragma: no cover - CI installs the extra
    mujoco = None

needs_mujoco = pytest.mark.skipif(
    mujoco is None, reason="mujoco is not installed (optional extra: pip install 'pru-upr[mujoco]')"
)
#: PD gains of the tracking test (those of bench/mjcf_closure.py).
KP, KD = 2.0e4, 2.0e2


def user_params():
    import dataclasses

    paper = pru_upr.Parameters.paper()
    return dataclasses.replace(paper, geometry=dataclasses.replace(paper.geometry, l1=0.3, a3=0.06), name="mine")


def helix_at_steps(duration):
    return paper_helix(mjcf.TIMESTEP * np.arange(round(duration / mjcf.TIMESTEP) + 1))


# The text -----------------------------------------------------------------------------------
def test_checked_in_mjcf_equals_generated():
    assert mjcf.packaged_mjcf_path().read_text(encoding="utf-8") == mjcf.packaged_mjcf_text()
    assert mjcf.packaged_mjcf_path().parent == description.packaged_urdf_path().parent


def test_generation_is_deterministic_and_follows_the_parameters(params):
    assert mjcf.mjcf_text(params) == mjcf.mjcf_text(pru_upr.Parameters.paper())
    assert mjcf.mjcf_text(user_params()) != mjcf.mjcf_text(params)
    with pytest.raises(ParameterError):
        mjcf.mjcf_text("paper")


def test_structure_of_the_text(params):
    root = ET.fromstring(mjcf.packaged_mjcf_text())
    world = root.find("worldbody")
    assert [b.get("name") for b in world] == ["base"]  # one root body (pinocchio#2364)
    bodies = [b.get("name") for b in root.iter("body")]
    assert bodies == list(description.LINK_NAMES)
    joints = [(j.get("name"), j.get("type")) for j in root.iter("joint")]
    kinds = {"slider_1_joint": "slide", "slider_2_joint": "slide", "piston_3_joint": "slide"}
    assert joints == [(n, kinds.get(n, "hinge")) for n in kinematics.TREE_JOINT_NAMES]
    welds = root.find("equality").findall("weld")
    pairs = [(w.get("body1"), w.get("body2")) for w in welds]
    assert pairs == [("platform_hinge", "end_1"), ("platform_hinge", "end_2")]
    assert [w.get("name") for w in welds] == [f"{a}C{b}" for a, b in description.CLOSURE_FRAME_PAIRS]
    for w in welds:
        assert tuple(map(float, w.get("solref").split())) == mjcf.WELD_SOLREF
        assert tuple(map(float, w.get("solimp").split())) == mjcf.WELD_SOLIMP
    motors = root.find("actuator").findall("motor")
    assert [m.get("joint") for m in motors] == list(description.ACTUATED_JOINT_NAMES)
    for motor, drive in zip(motors, params.drives, strict=True):
        assert float(motor.get("gear")) == 1.0
        lo, hi = map(float, motor.get("ctrlrange").split())
        assert (lo, hi) == (-drive.peak_force, drive.peak_force)
        assert hi == pytest.approx(drive.peak_torque * 2 * math.pi / drive.lead * drive.efficiency)
    # every geom is out of the contype/conaffinity filter: only the explicit pairs collide
    assert all(g.get("contype") == "0" and g.get("conaffinity") == "0" for g in root.iter("geom"))


def test_collision_pairs_are_the_coal_pairs(params):
    coal_pairs = collision.SelfCollision().pair_names
    ours = mjcf.collision_pairs(params)
    assert len(ours) == len(coal_pairs) > 0
    assert {frozenset(p) for p in ours} == {frozenset(p) for p in coal_pairs}
    assert mjcf.DESIGNED_CONTACTS == frozenset(collision.DESIGNED_CONTACTS)
    root = ET.fromstring(mjcf.mjcf_text(params))
    assert [(p.get("geom1"), p.get("geom2")) for p in root.find("contact")] == list(ours)


def test_bad_settings_are_named(params):
    import dataclasses

    from pru_upr.parameters import BodyInertia

    massless = dataclasses.replace(params, bodies=dataclasses.replace(params.bodies, platform=BodyInertia(0.0)))
    with pytest.raises(ParameterError, match="platform is massless"):
        mjcf.mjcf_text(massless)
    with pytest.raises(InputError, match="solref"):
        mjcf.mjcf_text(params, solref=(0.01,))
    with pytest.raises(InputError, match="solimp"):
        mjcf.mjcf_text(params, solimp=(0.9, 0.95, 0.001, 0.5, float("nan")))


def test_home_outside_the_limits_is_named():
    import dataclasses

    paper = pru_upr.Parameters.paper()
    narrow = dataclasses.replace(paper, limits=dataclasses.replace(paper.limits, actuator_upper=(0.2, 0.45, 0.45)))
    with pytest.raises(WorkspaceError, match="home"):
        mjcf.mjcf_text(narrow)


# MuJoCo -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def mj():
    if mujoco is None:
        pytest.skip("mujoco is not installed (optional extra: pip install 'pru-upr[mujoco]')")
    return mjcf.load_mujoco()


@needs_mujoco
def test_mujoco_loads_the_packaged_file(mj, params):
    model, _data = mj
    assert (model.nq, model.nv, model.nu, model.neq, model.npair) == (12, 12, 3, 2, len(mjcf.collision_pairs(params)))
    assert all(model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD for i in range(model.neq))
    idx = mjcf.qpos_indices(model)
    assert list(idx) == list(range(12))
    lo, hi = params.limits.actuator_lower, params.limits.actuator_upper
    for i, name in enumerate(description.ACTUATED_JOINT_NAMES):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert tuple(model.jnt_range[jid]) == (lo[i], hi[i]) and model.jnt_limited[jid]
        assert model.actuator_trnid[i, 0] == jid and model.actuator_gear[i, 0] == 1.0
    # the inertias: the parameter set's total mass, plus MuJoCo's floor on the massless bodies
    floored = {model.body(i).name for i in range(1, model.nbody) if model.body_mass[i] == mjcf.BOUND_MASS}
    assert floored == {"base", "cross_1", "cross_2", "cross_3", "piston_3", "platform_hinge", "platform_a1",
                       "platform_a2", "tool"}
    n_floor = len(floored)
    assert model.body_mass.sum() == pytest.approx(params.bodies.total_mass + n_floor * mjcf.BOUND_MASS, abs=1e-12)


@needs_mujoco
def test_home_keyframe_is_closed_and_held(mj, params):
    model, _data = mj
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, mjcf.HOME_KEY)
    np.testing.assert_array_equal(model.key_qpos[key], mjcf.home_configuration(params))
    assert not np.any(model.key_qvel[key])
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, key)
    mujoco.mj_forward(model, d)
    assert np.abs(d.efc_pos[: 12]).max() < MJCF_CLOSED  # the welds' rows come first
    home_eta = np.array([0.5 * params.geometry.l1, 0.0, 0.0])
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, mjcf.TOOL_SITE)
    np.testing.assert_allclose(d.site_xpos[site], kinematics.tool_point(params.geometry, home_eta), atol=MJCF_CLOSED)
    tool0 = d.site_xpos[site].copy()
    for _ in range(100):  # 0.2 s with the keyframe's gravity forces: the soft welds settle, no more
        mujoco.mj_step(model, d)
    assert np.linalg.norm(d.site_xpos[site] - tool0) < MJCF_HOME_HOLD
    # and without them it falls
    mujoco.mj_resetDataKeyframe(model, d, key)
    d.ctrl[:] = 0.0
    for _ in range(100):
        mujoco.mj_step(model, d)
    assert np.linalg.norm(d.site_xpos[site] - tool0) > 100 * MJCF_HOME_HOLD


@needs_mujoco
def test_mujoco_dynamics_projected_equal_the_package(mj, robot, params):
    """MuJoCo's own tree dynamics, M a + bias, through the closure null space: the package's forces."""
    model, _ = mj
    d = mujoco.MjData(model)
    h = paper_helix(np.linspace(0.0, 0.6, 13))
    tau_pkg = robot.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot)
    motion = kinematics.joint_motion(params.geometry, h.eta, h.eta_dot, h.eta_ddot)
    G = kinematics.tree_jacobian(params.geometry, h.eta)
    Jd = kinematics.actuator_jacobian(params.geometry, h.eta)
    idx = mjcf.qpos_indices(model)
    for k in range(len(h.t)):
        d.qpos[idx], d.qvel[idx] = motion.q[k], motion.v[k]
        mujoco.mj_forward(model, d)
        Ma = np.zeros(model.nv)
        a = np.zeros(model.nv)
        a[idx] = motion.a[k]
        mujoco.mj_mulM(model, d, Ma, a)
        f = (Ma + d.qfrc_bias)[idx]
        tau = np.linalg.solve(Jd[k].T, G[k].T @ f)
        assert np.abs(tau - tau_pkg[k]).max() <= MJCF_ID_AGREEMENT, (h.t[k], tau - tau_pkg[k])
        # the welds' rows: 12, rank 9 (the three redundant rows are kept), and closed
        rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        J = d.efc_J.reshape(d.nefc, model.nv)[rows]
        sv = np.linalg.svd(J, compute_uv=False)
        assert J.shape[0] == 12 and int(np.sum(sv > 1e-9 * sv[0])) == 9
        assert np.abs(d.efc_pos[rows]).max() < MJCF_CLOSED and np.abs(J @ d.qvel).max() < MJCF_CLOSED


@needs_mujoco
def test_mujoco_clearance_along_the_helix_is_coals(mj, robot, params):
    """The explicit pairs give MuJoCo Coal's closest pair and distance, and no contact, along the helix."""
    model, _ = mj
    d = mujoco.MjData(model)
    h = paper_helix(np.linspace(0.0, 0.6, 31))
    coal_min = robot.min_distance(h)
    motion = kinematics.joint_motion(params.geometry, h.eta, h.eta_dot, h.eta_ddot)
    idx = mjcf.qpos_indices(model)
    names = [(model.geom(model.pair_geom1[i]).name, model.geom(model.pair_geom2[i]).name) for i in range(model.npair)]
    for k in range(len(h.t)):
        d.qpos[idx] = motion.q[k]
        mujoco.mj_forward(model, d)
        assert d.ncon == 0  # no contact along the helix
        dist = [mujoco.mj_geomDistance(model, d, model.pair_geom1[i], model.pair_geom2[i], 0.05, None)
                for i in range(model.npair)]
        best = int(np.argmin(dist))
        assert set(names[best]) == set(coal_min.pair_names[coal_min.pair[k]]), h.t[k]
        assert abs(dist[best] - coal_min.distance[k]) <= MJCF_CLEARANCE_MATCH, (h.t[k], dist[best])


@needs_mujoco
def test_helix_with_light_pd_tracks_and_keeps_the_closure(mj, params):
    model, data = mj
    run = mjcf.simulate_trajectory(model, data, params, helix_at_steps(0.5), kp=KP, kd=KD)
    assert run.warnings == 0
    assert run.closure.max() <= MJCF_CLOSURE_TARGET / 10, run.closure.max()
    assert run.tool_error.max() <= MJCF_TRACK_PD, run.tool_error.max()
    # the PD only corrects: a small share of the feed-forward force
    assert np.abs(run.ctrl - run.feedforward).max() < 0.05 * np.abs(run.feedforward).max()
    h = helix_at_steps(0.5)
    tau = pru_upr.Robot(params).inverse_dynamics(h.eta[150], h.eta_dot[150], h.eta_ddot[150])
    np.testing.assert_allclose(run.feedforward[150], tau, atol=MJCF_ID_AGREEMENT)


@needs_mujoco
def test_open_loop_helix_tracks_for_its_first_fifth_of_a_second(mj, params):
    model, data = mj
    run = mjcf.simulate_trajectory(model, data, params, helix_at_steps(0.5))
    k = round(0.2 / mjcf.TIMESTEP) + 1
    assert run.tool_error[:k].max() <= MJCF_TRACK_OPEN_LOOP, run.tool_error[:k].max()
    assert run.closure[:k].max() <= MJCF_CLOSURE_TARGET
    assert run.warnings == 0


@needs_mujoco
def test_user_parameters_and_export(tmp_path):
    mine = user_params()
    model, _ = mjcf.load_mujoco(mine)
    ref, _ = mjcf.load_mujoco()
    assert model.nq == ref.nq and not np.allclose(model.key_qpos, ref.key_qpos)
    path = mjcf.export_mjcf(mine, tmp_path / "out" / "robot.xml")
    assert sorted(p.name for p in (path.parent / "meshes").glob("*.stl")) == sorted(
        p.name for p in description.packaged_mesh_dir().glob("*.stl")
    )
    from_file = mujoco.MjModel.from_xml_path(str(path))
    np.testing.assert_array_equal(from_file.key_qpos, model.key_qpos)
    np.testing.assert_array_equal(from_file.body_mass, model.body_mass)
    # without copies, the file points at the installed meshes
    bare = mjcf.export_mjcf(mine, tmp_path / "bare" / "robot.xml", copy_meshes=False)
    assert not (bare.parent / "meshes").exists()
    assert f'meshdir="{description.packaged_mesh_dir()}"' in bare.read_text(encoding="utf-8")
    assert mujoco.MjModel.from_xml_path(str(bare)).nmesh == from_file.nmesh


def test_missing_mujoco_is_a_clear_error(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)  # as if not installed: importing it raises ImportError
    with pytest.raises(MissingDependencyError, match=r"pru-upr\[mujoco\]") as info:
        mjcf.load_mujoco()
    assert info.value.package == "mujoco" and isinstance(info.value, ImportError)


# Pinocchio's MJCF reader --------------------------------------------------------------------
@pytest.fixture(scope="module")
def pin_mjcf():
    model, points, frames = pin.buildModelAndConstraintsFromMJCF(str(mjcf.packaged_mjcf_path()))
    return model, list(points), list(frames)


def test_pinocchio_reads_the_same_tree_and_closures(pin_mjcf, cl, params, rng):
    model, points, welds = pin_mjcf
    assert model.nq == model.nv == cl.model.nq == 12
    assert tuple(model.names[1:]) == tuple(cl.model.names[1:]) == kinematics.TREE_JOINT_NAMES
    assert [model.joints[i].shortname() for i in range(1, 13)] == [cl.model.joints[i].shortname() for i in range(1, 13)]
    np.testing.assert_array_equal(model.lowerPositionLimit, cl.model.lowerPositionLimit)
    np.testing.assert_array_equal(model.upperPositionLimit, cl.model.upperPositionLimit)
    assert points == [] and len(welds) == len(cl.constraint_models) == 2
    assert sum(w.residualSize() for w in welds) == cl.nc == 12
    ids = {(w.joint1_id, w.joint2_id) for w in welds}
    assert ids == {(cm.joint2_id, cm.joint1_id) for cm in cl.constraint_models}  # same joints, other order
    data = model.createData()
    etas = np.column_stack([rng.uniform(0.12, 0.2, 10), rng.uniform(-0.3, 0.3, 10), rng.uniform(-0.3, 0.3, 10)])
    for eta in etas:
        q = kinematics.joint_positions(params.geometry, eta)
        pin.forwardKinematics(model, data, q)
        for w in welds:
            m1, m2 = data.oMi[w.joint1_id] * w.joint1_placement, data.oMi[w.joint2_id] * w.joint2_placement
            assert np.abs(pin.log6(m1.actInv(m2)).vector).max() < MJCF_CLOSED, eta
        q_off = q.copy()
        q_off[2] += 1e-3  # one joint alone breaks it
        pin.forwardKinematics(model, data, q_off)
        assert max(np.abs(pin.log6((data.oMi[w.joint1_id] * w.joint1_placement).actInv(
            data.oMi[w.joint2_id] * w.joint2_placement)).vector).max() for w in welds) > 1e-4


def test_pinocchio_inverse_dynamics_from_the_mjcf_equals_the_package(pin_mjcf, robot, params):
    model, _, welds = pin_mjcf
    np.testing.assert_array_equal(model.gravity.linear, params.gravity)
    data = model.createData()
    cdatas = [w.createData() for w in welds]
    h = paper_helix(np.linspace(0.0, 0.6, 13))
    tau_pkg = robot.inverse_dynamics(h.eta, h.eta_dot, h.eta_ddot)
    motion = kinematics.joint_motion(params.geometry, h.eta, h.eta_dot, h.eta_ddot)
    G = kinematics.tree_jacobian(params.geometry, h.eta)
    Jd = kinematics.actuator_jacobian(params.geometry, h.eta)
    S = np.zeros((3, 12))
    S[[0, 1, 2], list(kinematics.ACTUATED_INDICES)] = 1.0
    for k in range(len(h.t)):
        q, v, a = motion.q[k], motion.v[k], motion.a[k]
        f = pin.rnea(model, data, q, v, a)
        # 1. projected through the closures' null space, as ClosedLoopModel.inverse_dynamics
        tau_g = np.linalg.solve(Jd[k].T, G[k].T @ f)
        # 2. through the MJCF welds' own constraint Jacobian: f = S^T tau + J_c^T lambda
        pin.computeJointJacobians(model, data, q)
        Jc = []
        for w, cd in zip(welds, cdatas, strict=True):
            w.calc(model, data, cd)
            Jc.append(w.jacobian(model, data, cd))
        Jc = np.vstack(Jc)
        assert np.abs(Jc @ v).max() < MJCF_CLOSED and np.abs(Jc @ G[k]).max() < MJCF_CLOSED
        s = np.linalg.svd(Jc, compute_uv=False)
        assert int(np.sum(s > 1e-9 * s[0])) == 9  # 12 rows of rank 9: the 3 redundant rows are there
        x = np.linalg.lstsq(np.hstack([S.T, Jc.T]), f, rcond=None)[0]
        assert np.abs(tau_g - tau_pkg[k]).max() <= MJCF_ID_AGREEMENT, (h.t[k], tau_g - tau_pkg[k])
        assert np.abs(x[:3] - tau_pkg[k]).max() <= MJCF_ID_AGREEMENT, (h.t[k], x[:3] - tau_pkg[k])
