"""Kinematics of the 2PRU-UPR robot in the package's conventions (``docs/conventions.md``).

Independent coordinates ``eta = (z, alpha, beta)``; actuated coordinates ``q = (q1, q2, q3)``.
Every function takes one pose of shape (3,) or a batch of shape (N, 3) and returns arrays with
the same leading shape (no axis for a single pose). Nothing here loops over samples.

The passive joint angles of the URDF tree are closed-form functions of eta. They are written
once and evaluated on hyper-dual numbers (:mod:`pru_upr._jets`), which gives their rates, the
tree Jacobian ``G = d(tree q)/d(eta)`` and its time derivative exactly, with no finite
differences.

Where the paper and the conventions differ: the paper's eq. (11) for the platform twist is
inconsistent with its eqs. (7), (8), (13) and (48); :func:`twist_jacobian` uses the twist of the
conventions instead (the orientation is ``R = Rx(-alpha) Ry(beta)``).

The package is split by concept: :mod:`~pru_upr.kinematics.checks` (input checks),
:mod:`~pru_upr.kinematics.closed_form` (formulas, poses, inverse kinematics, workspace, rates),
:mod:`~pru_upr.kinematics.twist` (the platform twist), :mod:`~pru_upr.kinematics.singular`
(singularities, assembly modes, the pose report) and :mod:`~pru_upr.kinematics.forward` (forward
kinematics, the compiled tree motion). Every public name is importable from here.
"""

from __future__ import annotations

from pru_upr.kinematics.checks import (  # noqa: F401
    Array,
    WorkspaceCheck,
    as_batch,
    initial_state,
    matching,
    real_array,
    require_finite,
    squeeze,
)
from pru_upr.kinematics.closed_form import (  # noqa: F401
    BuiltPose,
    JointMotion,
    Reach,
    _q_from_terms,
    _terms,
    _tree_from_terms,
    actuator_jacobian,
    actuator_jacobian_dot,
    actuator_motion,
    anchors,
    base_points,
    built_constants,
    built_pose,
    check_batch,
    eta_of_tool_motion,
    first_violation,
    inverse_kinematics,
    joint_motion,
    joint_motion_batch,
    joint_positions,
    joint_positions_batch,
    platform_pose,
    reach,
    seed_jacobian,
    seed_jacobian_dot,
    split_eta,
    stack_part,
    tool_jets,
    tool_point,
    tool_to_eta,
    tree_jacobian,
    tree_jacobian_batch,
    tree_jacobian_dot,
    workspace_violations,
)
from pru_upr.kinematics.forward import (  # noqa: F401
    compiled_tree_motion,
    forward_kinematics,
)
from pru_upr.kinematics.singular import (  # noqa: F401
    SINGULAR_CONDITION,
    SINGULARITY_CHUNK,
    PoseReport,
    actuator_condition,
    actuator_singularity,
    assembly_mode,
    check,
    eta_dot_from_twist,
    eta_from_platform,
    first_singularity,
    inverse_and_condition,
    paper_assembly_mode,
    require_regular,
    wrench_matrix,
)
from pru_upr.kinematics.twist import (  # noqa: F401
    platform_acceleration,
    platform_twist,
    twist_jacobian,
    twist_jacobian_dot,
)
from pru_upr.parameters import ACTUATOR_CONDITION_LIMIT  # noqa: F401  (re-exported as before)
from pru_upr.topology import ACTUATED_INDICES, JOINT_LIMB, TREE_JOINT_NAMES  # noqa: F401
