"""The layout tables of pru_upr.topology against the robot description and the Pinocchio model.

The screw solvers read the index tables as constants; these tests check each table against what
the URDF and the model built from it say, so that a table and the description cannot drift apart.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from pru_upr import description
from pru_upr import kinematics as kin
from pru_upr import topology as T
from tolerances import MODEL_POSE_MATCH

ETA = np.array([0.15, 0.12, -0.2])


@pytest.fixture(scope="module")
def urdf(params):
    return ET.fromstring(description.urdf_text(params))


def test_joint_and_link_names_are_the_urdf_s(urdf):
    moving = [j for j in urdf.findall("joint") if j.get("type") != "fixed"]
    assert tuple(j.get("name") for j in moving) == T.TREE_JOINT_NAMES
    kinds = {j.get("name"): j.get("type") for j in moving}
    assert {i for i, n in enumerate(T.TREE_JOINT_NAMES) if kinds[n] == "prismatic"} == set(T.ACTUATED_INDICES)
    assert {i for i, n in enumerate(T.TREE_JOINT_NAMES) if kinds[n] == "revolute"} == set(T.REVOLUTE_JOINTS)
    assert tuple(link.get("name") for link in urdf.findall("link")) == T.LINK_NAMES
    inertial = {link.get("name") for link in urdf.findall("link") if link.find("inertial") is not None}
    assert inertial <= set(T.BODY_NAMES)
    assert T.PASSIVE_JOINT_NAMES == tuple(n for n in T.TREE_JOINT_NAMES if kinds[n] == "revolute")


def test_welds_are_the_sidecar_s_and_the_loader_s(params, cl):
    text = description.sidecar_text(params)
    for a, b in T.WELDS:
        assert f"['{a}', '{b}']" in text
    assert cl.weld_names == T.WELD_NAMES


def test_downstream_bodies_match_the_model_subtrees(cl):
    m = cl.model
    body_joint = {name: m.frames[m.getFrameId(name)].parentJoint for name in T.BODY_NAMES}
    for j, name in enumerate(T.TREE_JOINT_NAMES):
        subtree = set(m.subtrees[m.getJointId(name)])
        below = {b for b, bname in enumerate(T.BODY_NAMES) if body_joint[bname] in subtree}
        assert below == set(T.DOWNSTREAM[j]), name
    # the tables that name a body's parent joint
    limb_bodies = T.BODY_NAMES[:6]
    assert tuple(T.TREE_JOINT_NAMES.index(m.names[body_joint[b]]) for b in limb_bodies) == T.BODY_JOINT


def test_revolute_point_table_lies_on_each_joint_axis(params, cl):
    """REVOLUTE_POINT names, for each revolute joint, a row of [B1, B2, B3, A1, A2, A3, p] on its axis."""
    g = params.geometry
    q = kin.inverse_kinematics(g, ETA)
    p, _ = kin.platform_pose(ETA)
    points = np.vstack([kin.base_points(g, q), kin.anchors(g, ETA), p[None]])
    assert points.shape == (7, 3) and T.POINT_P == 6 and T.POINT_A1 == 3
    d = cl.model.createData()
    J = pin.computeJointJacobians(cl.model, d, cl.tree_configuration(ETA))  # (6, nv), WORLD
    for j, row in zip(T.REVOLUTE_JOINTS, T.REVOLUTE_POINT, strict=True):
        S = J[:, cl.idx_v[j]]  # (v at the world origin; omega) of a unit rate
        # a point r on the axis does not move: v + omega x r = 0
        assert np.abs(S[:3] + np.cross(S[3:], points[row])).max() <= MODEL_POSE_MATCH, (T.TREE_JOINT_NAMES[j], row)
    # and the table can fail: B1 is not on the axis of u_1a
    S = J[:, cl.idx_v[T.TREE_JOINT_NAMES.index("u_1a_joint")]]
    assert np.abs(S[:3] + np.cross(S[3:], points[T.POINT_B1])).max() > 1e-3
