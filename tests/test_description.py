"""The robot description: URDF, sidecar, meshes and the two loaders."""

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import trimesh
import yaml

import pru_upr
from pru_upr import _meshes, description, kinematics
from pru_upr.errors import DescriptionError, InputError, ParameterError
from pru_upr.pinocchio.loader import load_pinocchio, load_yourdfpy, parse_sidecar, validate_urdf
from tolerances import (
    CLOSURE,
    DESCRIPTION_JOINT_POSITIONS,
    FK_AGREEMENT,
    IK_REFERENCE,
    INERTIA_MATCH,
    INERTIA_TRIANGLE_SLACK,
    REF_ETA,
    REF_Q,
)

#: Random configurations compared between the two parsers.
N_RANDOM = 25


# Helpers ----------------------------------------------------------------------------------
def tree_values(g, eta):
    """The 12 tree joint values, written here from the closed-form conventions of the contract.

    Independent of pru_upr.kinematics: direct formulas on the anchors A_i.
    """
    z, a, b = eta
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    p = np.array([0.0, z * np.tan(a), z])
    u = np.array([cb, -sa * sb, -ca * sb])
    v = np.array([0.0, ca, -sa])
    A1, A2, A3 = p + g.a1 * v, p - g.a2 * v, p + g.a3 * u
    q1 = A1[1] + np.sqrt(g.l1**2 - A1[2] ** 2)
    q2 = -A2[1] + np.sqrt(g.l2**2 - A2[2] ** 2)
    dy, dz = (A1[1] - q1) / g.l1, A1[2] / g.l1
    th1 = np.arctan2(-dy, dz)
    th2 = np.arctan2(A2[1] + q2, A2[2])
    d3 = A3 - np.array([g.b3, 0.0, 0.0])
    psi = np.arctan2(g.a3 * cb - g.b3, z / ca - g.a3 * sb)
    q3 = np.linalg.norm(d3)
    return np.array([q1, th1, -a - th1, b, q2, th2, a - th2, -b, -a, psi, q3, b - psi])


def platform_frame(g, eta):
    z, a, b = eta
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    R = np.array([[cb, 0.0, sb], [-sa * sb, ca, sa * cb], [-ca * sb, -sa, ca * cb]])  # columns u, v, w
    return np.array([0.0, z * np.tan(a), z]), R


def random_etas(rng, n):
    return np.column_stack([rng.uniform(0.12, 0.2, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n)])


def frame(model, data, name):
    return data.oMf[model.getFrameId(name)]


def closure_residuals(model, q):
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    out = []
    for a, b in description.CLOSURE_FRAME_PAIRS:
        out.append(np.abs(pin.log6(frame(model, data, a).actInv(frame(model, data, b))).vector).max())
    return out


def user_params(**geometry):
    paper = pru_upr.Parameters.paper()
    return dataclasses.replace(paper, geometry=dataclasses.replace(paper.geometry, **geometry), name="mine")


@pytest.fixture(scope="module")
def loaded():
    return load_pinocchio()


@pytest.fixture(scope="module")
def paper_urdf():
    return description.packaged_urdf_path().read_text(encoding="utf-8")


# Checked-in files ---------------------------------------------------------------------------
def test_checked_in_files_equal_generated(params, paper_urdf):
    assert paper_urdf == description.urdf_text(params)
    assert description.packaged_sidecar_path().read_text(encoding="utf-8") == description.sidecar_text(params)
    for name, data in _meshes.mesh_bytes().items():
        assert (description.packaged_mesh_dir() / f"{name}.stl").read_bytes() == data, name


def test_generation_is_deterministic(params, tmp_path):
    assert description.urdf_text(params) == description.urdf_text(pru_upr.Parameters.paper())
    urdf_path, sidecar_path = description.write_description(params, tmp_path)
    assert urdf_path.read_bytes() == description.packaged_urdf_path().read_bytes()
    assert sidecar_path.read_bytes() == description.packaged_sidecar_path().read_bytes()


def test_package_dirs_hold_the_package():
    (root,) = description.package_dirs()
    assert (description.packaged_urdf_path()).is_file()
    assert description.packaged_urdf_path().is_relative_to(root)
    assert description.resolve_mesh_uri("package://pru_upr/meshes/link.stl").is_file()


def test_sidecar_matches_gepetto_format(params):
    data = yaml.safe_load(description.sidecar_text(params))
    assert data["closed_loop"] == [["end_1", "platform_a1"], ["end_2", "platform_a2"]]
    assert data["type"] == ["6d", "6d"]
    assert data["name_mot"] == ["slider_1_joint", "slider_2_joint", "piston_3_joint"]
    assert data["joint_name"] == [] and data["joint_type"] == []


def test_every_mesh_uri_resolves_and_loads(paper_urdf):
    root = ET.fromstring(paper_urdf)
    uris = {m.get("filename") for m in root.iter("mesh")}
    assert uris == {description.mesh_uri(n) for n in _meshes.MESH_NAMES}
    total = 0
    for uri in sorted(uris):
        assert uri.startswith("package://pru_upr/meshes/")
        path = description.resolve_mesh_uri(uri)
        mesh = trimesh.load(path, force="mesh")
        assert len(mesh.faces) > 0 and np.all(mesh.extents > 0), uri
        total += path.stat().st_size
    assert total < 1_000_000


def test_every_visual_has_collision_and_distinct_platform_colour(paper_urdf):
    root = ET.fromstring(paper_urdf)
    colours = {}
    for link in root.iter("link"):
        vis, col = link.findall("visual"), link.findall("collision")
        assert len(vis) == len(col)
        for v in vis:
            colours.setdefault(link.get("name"), set()).add(v.find("material/color").get("rgba"))
    assert colours["platform"] == {"1.0 0.5 0.0 1.0"}
    others = set().union(*(c for name, c in colours.items() if name != "platform"))
    assert "1.0 0.5 0.0 1.0" not in others
    assert set(colours) >= {"base", "slider_1", "link_1", "slider_2", "link_2", "cylinder_3", "piston_3", "tool"}


def test_limits_from_params(paper_urdf, params, loaded):
    model = loaded.model
    lim = params.limits
    for i, name in enumerate(description.ACTUATED_JOINT_NAMES):
        j = model.joints[model.getJointId(name)]
        assert model.lowerPositionLimit[j.idx_q] == lim.actuator_lower[i]
        assert model.upperPositionLimit[j.idx_q] == lim.actuator_upper[i]
    custom = dataclasses.replace(params, limits=dataclasses.replace(lim, passive={"u_3b_joint": (-1.0, 0.5)}))
    m2 = load_pinocchio(custom).model
    j = m2.joints[m2.getJointId("u_3b_joint")]
    assert (m2.lowerPositionLimit[j.idx_q], m2.upperPositionLimit[j.idx_q]) == (-1.0, 0.5)
    j = m2.joints[m2.getJointId("u_3a_joint")]
    assert (m2.lowerPositionLimit[j.idx_q], m2.upperPositionLimit[j.idx_q]) == (-np.pi, np.pi)


# The Pinocchio tree -------------------------------------------------------------------------
def test_tree_shape_and_joint_order(loaded):
    model, constraint_models, _actuation, visual_model, collision_model = loaded  # Gepetto's shape
    assert model.njoints - 1 == 12 and model.nq == 12 and model.nv == 12
    assert tuple(model.names[1:]) == kinematics.TREE_JOINT_NAMES
    assert [model.joints[i].shortname() for i in range(1, 13)] == [
        "JointModelPY", "JointModelRX", "JointModelRX", "JointModelRY",
        "JointModelPY", "JointModelRX", "JointModelRX", "JointModelRY",
        "JointModelRX", "JointModelRY", "JointModelPZ", "JointModelRY",
    ]  # fmt: skip
    assert len(constraint_models) == 2
    assert all(cm.type == pin.ContactType.CONTACT_6D for cm in constraint_models)
    assert len(visual_model.geometryObjects) == len(collision_model.geometryObjects) > 0


def test_actuation(loaded, rng):
    model, actuation = loaded.model, loaded.actuation
    assert actuation.names == ("slider_1_joint", "slider_2_joint", "piston_3_joint")
    assert actuation.idx_q == actuation.idx_v == kinematics.ACTUATED_INDICES
    assert list(actuation.mot_ids_v) == list(kinematics.ACTUATED_INDICES)
    assert sorted([*actuation.free_ids_v, *actuation.mot_ids_v]) == list(range(12))
    assert [model.names[i] for i in actuation.joint_ids] == list(actuation.names)
    v = rng.normal(size=12)
    assert np.array_equal(actuation.selection @ v, v[list(kinematics.ACTUATED_INDICES)])
    assert not actuation.selection.flags.writeable


def test_pinocchio_and_yourdfpy_agree(loaded, rng):
    model = loaded.model
    robot = load_yourdfpy(load_meshes=False)
    data = model.createData()
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    assert set(links) == set(description.LINK_NAMES)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    for _ in range(N_RANDOM):
        q = rng.uniform(lo, hi)
        pin.framesForwardKinematics(model, data, q)
        robot.update_cfg({name: q[model.joints[model.getJointId(name)].idx_q] for name in model.names[1:]})
        for link in links:
            err = np.abs(robot.get_transform(link, "base") - frame(model, data, link).homogeneous).max()
            assert err < FK_AGREEMENT, (link, q)


# Closure and frames at poses ----------------------------------------------------------------
def test_reference_joint_values(params):
    ours = tree_values(params.geometry, REF_ETA)
    np.testing.assert_allclose(ours[[0, 4, 10]], REF_Q, atol=IK_REFERENCE)
    np.testing.assert_allclose(
        kinematics.joint_positions(params.geometry, REF_ETA), ours, atol=DESCRIPTION_JOINT_POSITIONS
    )


def test_closure_and_tool_at_reference(loaded, params):
    model, g = loaded.model, params.geometry
    q = tree_values(g, REF_ETA)
    assert max(closure_residuals(model, q)) < CLOSURE
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    p, R = platform_frame(g, REF_ETA)
    np.testing.assert_allclose(frame(model, data, "platform").translation, p, atol=CLOSURE)
    np.testing.assert_allclose(frame(model, data, "platform").rotation, R, atol=CLOSURE)
    np.testing.assert_allclose(frame(model, data, "tool").translation, p + g.H * R[:, 2], atol=CLOSURE)
    np.testing.assert_allclose(
        frame(model, data, "tool").translation, kinematics.tool_point(g, REF_ETA), atol=CLOSURE
    )
    # frames named in the contract: end_2 has the platform axes turned by pi about w
    Rz = np.diag([-1.0, -1.0, 1.0])
    np.testing.assert_allclose(frame(model, data, "end_2").rotation, R @ Rz, atol=CLOSURE)
    np.testing.assert_allclose(frame(model, data, "end_1").rotation, R, atol=CLOSURE)
    np.testing.assert_allclose(frame(model, data, "piston_3").translation,
                               kinematics.anchors(g, REF_ETA)[2], atol=CLOSURE)


def test_constraint_models_vanish_on_the_closure(loaded, params, rng):
    """Residual through Pinocchio's own constraint data (c1Mc2), a second way."""
    model, cms = loaded.model, loaded.constraint_models
    data = model.createData()
    for eta in random_etas(rng, N_RANDOM):
        q = tree_values(params.geometry, eta)
        pin.forwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        for cm in cms:
            cd = cm.createData()
            cm.calc(model, data, cd)
            assert np.abs(pin.log6(cd.c1Mc2).vector).max() < CLOSURE, eta
        # and the closure breaks when a joint moves alone
        q_off = q.copy()
        q_off[2] += 1e-3
        assert max(closure_residuals(model, q_off)) > 1e-4


def test_user_parameter_set_gets_its_own_urdf(tmp_path, rng):
    mine = user_params(l1=0.3, a3=0.06)
    urdf_path, sidecar_path = description.write_description(mine, tmp_path)
    text = urdf_path.read_text(encoding="utf-8")
    assert text != description.packaged_urdf_path().read_text(encoding="utf-8")
    from_file = load_pinocchio(urdf_path=urdf_path, sidecar_path=sidecar_path)
    in_memory = load_pinocchio(mine)
    yd = load_yourdfpy(urdf_path=urdf_path)
    assert len(yd.scene.geometry) > 0
    for eta in random_etas(rng, 5):
        q = kinematics.joint_positions(mine.geometry, eta)
        np.testing.assert_allclose(q, tree_values(mine.geometry, eta), atol=DESCRIPTION_JOINT_POSITIONS)
        for model in (from_file.model, in_memory.model):
            assert max(closure_residuals(model, q)) < CLOSURE, eta
        # the paper's URDF does not close at the user's joint values
        assert max(closure_residuals(load_pinocchio().model, q)) > 1e-3


# Inertias -----------------------------------------------------------------------------------
def test_inertias_match_params_and_are_physical(loaded, params):
    model = loaded.model
    bodies = dict(params.bodies.items())
    joint_of_body = {"slider_1": "slider_1_joint", "link_1": "link_1_joint", "slider_2": "slider_2_joint",
                     "link_2": "link_2_joint", "cylinder_3": "u_3b_joint", "piston_3": "piston_3_joint"}
    for name, joint in joint_of_body.items():
        b = bodies[name]
        expected = pin.Inertia(b.mass, np.array(b.com), np.diag(b.moments))
        got = model.inertias[model.getJointId(joint)]
        np.testing.assert_allclose(got.matrix(), expected.matrix(), atol=INERTIA_MATCH, err_msg=name)
    # the platform is fixed to platform_hinge at (-a3, 0, 0): its inertia moves by that placement
    b = bodies["platform"]
    placement = pin.SE3(np.eye(3), np.array([-params.geometry.a3, 0.0, 0.0]))
    expected = placement.act(pin.Inertia(b.mass, np.array(b.com), np.diag(b.moments)))
    got = model.inertias[model.getJointId("platform_joint")]
    np.testing.assert_allclose(got.matrix(), expected.matrix(), atol=INERTIA_MATCH)
    assert sum(model.inertias[i].mass for i in range(model.njoints)) == pytest.approx(params.bodies.total_mass)
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        moments = np.linalg.eigvalsh(inertia.inertia)
        if inertia.mass == 0.0:
            assert np.all(moments == 0.0), model.names[i]
            continue
        assert np.all(moments > 0), model.names[i]
        m = np.sort(moments)
        assert m[0] + m[1] >= m[2] * (1 - INERTIA_TRIANGLE_SLACK), model.names[i]
        assert np.all(np.linalg.eigvalsh(inertia.matrix()) > 0), model.names[i]


def test_massless_bodies_have_no_inertial(paper_urdf):
    root = ET.fromstring(paper_urdf)
    with_inertial = {link.get("name") for link in root.iter("link") if link.find("inertial") is not None}
    assert with_inertial == {"slider_1", "link_1", "slider_2", "link_2", "cylinder_3", "platform"}


# Errors -------------------------------------------------------------------------------------
def test_malformed_urdf_names_file_and_line(tmp_path, paper_urdf):
    bad = tmp_path / "bad.urdf"
    bad.write_text(paper_urdf[: len(paper_urdf) // 2], encoding="utf-8")
    with pytest.raises(DescriptionError) as info:
        load_pinocchio(urdf_path=bad, sidecar_path=description.packaged_sidecar_path())
    assert info.value.path == str(bad) and str(bad) in str(info.value)
    assert info.value.element.startswith("line ")


def test_bad_urdf_element_is_named(tmp_path, paper_urdf):
    bad = tmp_path / "bad.urdf"
    text = paper_urdf.replace('<origin xyz="0.0 0.0 0.259"', '<origin xyz="0.0 zero 0.259"', 1)
    assert text != paper_urdf
    bad.write_text(text, encoding="utf-8")
    with pytest.raises(DescriptionError) as info:
        load_yourdfpy(urdf_path=bad)
    assert info.value.element == "joint 'u_1a_joint' <origin xyz>"
    assert info.value.path == str(bad)
    text = paper_urdf.replace('<child link="end_1"/>', '<child link="end_one"/>')
    with pytest.raises(DescriptionError) as info:
        validate_urdf(text, "x.urdf")
    assert info.value.element == "joint 'u_1b_joint' <child>" and "end_1" in info.value.available


def test_malformed_sidecar_names_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("closed_loop: [[end_1, platform_a1]\ntype: [6d]\n", encoding="utf-8")
    with pytest.raises(DescriptionError) as info:
        load_pinocchio(sidecar_path=bad)
    assert info.value.path == str(bad) and str(bad) in str(info.value)
    with pytest.raises(DescriptionError) as info:
        parse_sidecar("closed_loop: [[end_1, platform_a1]]\ntype: [6d, 6d]\nname_mot: []\n", "s.yaml")
    assert info.value.element == "type"
    with pytest.raises(DescriptionError) as info:
        parse_sidecar("closed_loop: [[end_1]]\nname_mot: []\n", "s.yaml")
    assert info.value.element == "closed_loop[0]"
    with pytest.raises(DescriptionError) as info:
        parse_sidecar("type: [6d]\nname_mot: []\n", "s.yaml")
    assert info.value.element == "closed_loop"


def test_missing_closure_frame_lists_frames(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "closed_loop: [['end_1', 'platform_a1'], ['end_2', 'platform_a3']]\ntype: ['6d', '6d']\n"
        "name_mot: ['slider_1_joint', 'slider_2_joint', 'piston_3_joint']\n",
        encoding="utf-8",
    )
    with pytest.raises(DescriptionError) as info:
        load_pinocchio(sidecar_path=bad)
    err = info.value
    assert err.path == str(bad) and err.element == "closed_loop[1][1]"
    assert "platform_a3" in str(err) and "platform_a2" in str(err)
    assert {"end_1", "end_2", "platform_a1", "platform_a2", "tool"} <= set(err.available)


def test_unknown_motor_lists_joints(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(description.sidecar_text(pru_upr.Parameters.paper()).replace("piston_3_joint", "piston_joint"),
                   encoding="utf-8")
    with pytest.raises(DescriptionError) as info:
        load_pinocchio(sidecar_path=bad)
    assert info.value.element == "name_mot[2]" and "piston_3_joint" in info.value.available


def test_missing_file_and_bad_arguments(tmp_path, params):
    with pytest.raises(DescriptionError) as info:
        load_pinocchio(urdf_path=tmp_path / "none.urdf")
    assert info.value.element == "file"
    with pytest.raises(InputError):
        load_pinocchio(params, urdf_path=description.packaged_urdf_path())
    with pytest.raises(ParameterError):
        description.urdf_text("paper")
    with pytest.raises(DescriptionError):
        description.resolve_mesh_uri("package://pru_upr/meshes/nothing.stl")


def test_massless_joints_are_the_zero_rows_of_the_mass_matrix(loaded, params):
    from pru_upr.pinocchio.loader import massless_joints

    model = loaded.model
    names = massless_joints(model)
    assert names == ("u_1a_joint", "u_1b_joint", "u_2a_joint", "u_2b_joint")
    q = tree_values(params.geometry, REF_ETA)
    M = pin.crba(model, model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    zero_rows = [model.names[1 + i] for i in range(model.nv) if not np.any(M[i])]
    assert tuple(zero_rows) == names


def test_sidecar_beside_the_urdf_is_used(tmp_path, params):
    urdf_path, sidecar_path = description.write_description(params, tmp_path)
    assert len(load_pinocchio(urdf_path=urdf_path).constraint_models) == 2
    sidecar_path.write_text("closed_loop: [['end_1', 'nowhere']]\nname_mot: []\n", encoding="utf-8")
    with pytest.raises(DescriptionError) as info:
        load_pinocchio(urdf_path=urdf_path)
    assert info.value.path == str(sidecar_path) and "nowhere" in str(info.value)
