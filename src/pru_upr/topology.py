"""The robot's layout, written once: joints, bodies, links, frames, welds and index tables.

Everything here is a plain tuple of names or integers, so that any layer can import it (it
imports nothing of the package and no third-party module) and numba's compiled kernel reads the
index tables as compile-time constants. The kinematics, both screw-theory backends, the URDF
writer, the Pinocchio loader and model, the viewer and the reports all take their names and
index tables from here.

The kinematic tree (``docs/conventions.md``): limbs 1 and 2 are slider - link - U joint and end
in the massless bodies ``end_1`` and ``end_2``; limb 3 is a U joint - cylinder - piston -
platform hinge, and carries the platform. Two 6D welds close the loops:
``end_1 == platform_a1`` at A1 and ``end_2 == platform_a2`` at A2.
"""

from __future__ import annotations

#: The 12 joints of the URDF tree, in the order of every (N, 12) tree array of this package.
TREE_JOINT_NAMES: tuple[str, ...] = (
    "slider_1_joint",
    "link_1_joint",
    "u_1a_joint",
    "u_1b_joint",
    "slider_2_joint",
    "link_2_joint",
    "u_2a_joint",
    "u_2b_joint",
    "u_3a_joint",
    "u_3b_joint",
    "piston_3_joint",
    "platform_joint",
)
#: Indices of q1, q2, q3 in the tree arrays.
ACTUATED_INDICES: tuple[int, int, int] = (0, 4, 10)
#: The actuated joints (q1, q2, q3).
ACTUATED_JOINT_NAMES: tuple[str, ...] = tuple(TREE_JOINT_NAMES[i] for i in ACTUATED_INDICES)
#: Indices of the passive joints in the tree arrays.
PASSIVE_INDICES: tuple[int, ...] = tuple(i for i in range(len(TREE_JOINT_NAMES)) if i not in ACTUATED_INDICES)
#: Names of the passive joints (the ones that may carry limits), in tree order.
PASSIVE_JOINT_NAMES: tuple[str, ...] = tuple(TREE_JOINT_NAMES[i] for i in PASSIVE_INDICES)
#: Limb (1, 2, 3) of each tree joint.
JOINT_LIMB: tuple[int, ...] = (1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3)

#: Bodies that carry inertia, in the order of the parameter sets, the description files and
#: every (N, 7, ...) body array.
BODY_NAMES: tuple[str, ...] = (
    "slider_1",
    "link_1",
    "slider_2",
    "link_2",
    "cylinder_3",
    "piston_3",
    "platform",
)

#: Every link of the URDF, parents before children.
LINK_NAMES: tuple[str, ...] = (
    "base",
    "slider_1",
    "link_1",
    "cross_1",
    "end_1",
    "slider_2",
    "link_2",
    "cross_2",
    "end_2",
    "cross_3",
    "cylinder_3",
    "piston_3",
    "platform_hinge",
    "platform",
    "platform_a1",
    "platform_a2",
    "tool",
)

#: Frame (link) at the tool point o', and at the platform centre o.
TOOL_FRAME = "tool"
PLATFORM_FRAME = "platform"
#: Frames of the two base sliders and of the limb-3 piston (drawn by the viewer).
SLIDER_FRAMES: tuple[str, str] = ("slider_1", "slider_2")
PISTON_FRAME = "piston_3"

#: The loop closures: pairs (frame on the limb, frame on the platform) welded together (6D).
WELDS: tuple[tuple[str, str], ...] = (("end_1", "platform_a1"), ("end_2", "platform_a2"))


def weld_name(frame_a: str, frame_b: str) -> str:
    """Name of the weld between two frames, as the loader names its constraint (Gepetto's format)."""
    return f"{frame_a}C{frame_b}"


#: Names of the two welds.
WELD_NAMES: tuple[str, ...] = tuple(weld_name(a, b) for a, b in WELDS)

# ---------------------------------------------------------------------------------------------
# Workspace conditions, in the order they are checked and reported
# ---------------------------------------------------------------------------------------------
ALPHA_RANGE = "alpha_range"  # |alpha| < pi/2
BETA_RANGE = "beta_range"  # |beta| < pi/2
REACH = "reach"  # link i reaches its anchor: l_i^2 - z_Ai^2 > 0 (limbs 1, 2)
ANCHOR_BELOW_BASE = "anchor_below_base"  # anchor A_i above the base (limbs 1-3)
LIMB3_DIRECTION = "limb3_direction"  # limb 3 points upward
ACTUATOR_LIMIT = "actuator_limit"  # q_i within its actuator limits
PASSIVE_LIMIT = "passive_limit"  # a passive joint within its limits
#: The workspace conditions (``WorkspaceError.condition``), in the order they are checked.
WORKSPACE_CONDITIONS: tuple[str, ...] = (
    ALPHA_RANGE,
    BETA_RANGE,
    REACH,
    ANCHOR_BELOW_BASE,
    LIMB3_DIRECTION,
    ACTUATOR_LIMIT,
    PASSIVE_LIMIT,
)

# ---------------------------------------------------------------------------------------------
# Index tables of the screw-theory solvers (numpy and compiled); tree indices as above
# ---------------------------------------------------------------------------------------------
#: Rows of the point table both solvers build: B1, B2, B3 (base joint centres), A1, A2, A3
#: (platform anchors), p (platform centre o).
POINT_B1, POINT_B2, POINT_B3, POINT_A1, POINT_A2, POINT_A3, POINT_P = range(7)
#: Revolute tree joints, and the point-table row of a point on each one's axis.
REVOLUTE_JOINTS: tuple[int, ...] = (1, 2, 3, 5, 6, 7, 8, 9, 11)
REVOLUTE_POINT: tuple[int, ...] = (
    POINT_B1, POINT_A1, POINT_A1, POINT_B2, POINT_A2, POINT_A2, POINT_B3, POINT_B3, POINT_A3,
)  # fmt: skip
#: Joints whose reciprocal wrench (eq. 19) is a force: slider_1 (d1 through A1), link_1 (e_z
#: through A1), slider_2 (d2 through A2), link_2 (e_z through A2), u_3b (d3 x v through A3),
#: piston_3 (d3 through A3), and the point-table row it passes through. The others get a unit
#: couple along their own axis.
FORCE_JOINTS: tuple[int, ...] = (0, 1, 4, 5, 9, 10)
FORCE_POINT: tuple[int, ...] = (POINT_A1, POINT_A1, POINT_A2, POINT_A2, POINT_A3, POINT_A3)
#: A couple along an axis measures the sum of that axis's rates: joint SUM_JOINT[i] subtracts
#: the rate of SUM_MINUS[i] (u_1b - link_1, u_2b - link_2, platform - u_3b).
SUM_JOINT: tuple[int, ...] = (2, 6, 11)
SUM_MINUS: tuple[int, ...] = (1, 5, 9)
#: Tree joint whose child is each limb body (slider_1, link_1, slider_2, link_2, cylinder_3, piston_3).
BODY_JOINT: tuple[int, ...] = (0, 1, 4, 5, 9, 10)
#: The solvers' internal body order, as indices into :data:`BODY_NAMES`: the platform before
#: piston_3, so that a massless piston_3 (the paper's set) is left out by slicing.
INTERNAL_BODY_ORDER: tuple[int, ...] = (0, 1, 2, 3, 4, 6, 5)
#: Limb body of each internal body 0-4 and 6 in the (6, 3 limbs, 3 joints, N) running twists.
BODY_IN_LIMB: tuple[int, ...] = (0, 1, 3, 4, 7)
#: Point-table row of each body frame's origin (internal body order): B1, B1, B2, B2, B3, p, A3.
BODY_ORIGIN: tuple[int, ...] = (POINT_B1, POINT_B1, POINT_B2, POINT_B2, POINT_B3, POINT_P, POINT_A3)
#: DOWNSTREAM[j] lists the bodies (indices into :data:`BODY_NAMES`) downstream of tree joint j
#: that carry inertia (the crosses and end_i are massless).
DOWNSTREAM: tuple[tuple[int, ...], ...] = (
    (0, 1),  # slider_1_joint: slider_1, link_1
    (1,),  # link_1_joint: link_1
    (),  # u_1a_joint: cross_1, end_1 (massless)
    (),  # u_1b_joint: end_1
    (2, 3),  # slider_2_joint: slider_2, link_2
    (3,),  # link_2_joint: link_2
    (),  # u_2a_joint
    (),  # u_2b_joint
    (4, 5, 6),  # u_3a_joint: cylinder_3, piston_3, platform
    (4, 5, 6),  # u_3b_joint: the same (cross_3 is massless)
    (5, 6),  # piston_3_joint: piston_3, platform
    (6,),  # platform_joint: platform
)

# --------------------------------------------------------------------------------------------
# Collision geometry and the equivalent trees of the simulators
# --------------------------------------------------------------------------------------------
#: Geometry pairs (URDF collision names) that touch by design at a U-joint centre, with why; the
#: self-collision check (Coal) and the MJCF export both leave them out.
DESIGNED_CONTACTS: dict[frozenset[str], str] = {
    frozenset({"link_1", "platform_a1_side"}): "link 1 ends in the U joint at A1, inside the platform plate",
    frozenset({"link_2", "platform_a2_side"}): "link 2 ends in the U joint at A2, inside the platform plate",
    frozenset({"cylinder_3", "post_3"}): "the limb-3 tube starts at the U joint B3 on top of its post",
}

#: Share of the platform's spatial inertia moved onto each welded limb end ``end_i`` in the trees
#: that simulate (Pinocchio's simulation model and the MJCF): the massless crosses and ends make
#: the URDF tree's mass matrix singular, and the closed chain's dynamics do not change.
END_INERTIA_SHARE = 0.1
