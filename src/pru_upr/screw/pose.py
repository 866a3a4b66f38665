"""The geometry and screws of a pose, samples last: the points, axes, joint screws and body frames.

The first steps of the screw solver (:mod:`pru_upr.screw.pru_upr`, steps 1-4 of its docstring):
the joint points and axes from :mod:`pru_upr.kinematics` (the ideal robot's eqs. 7-8, or a built
robot's actual points and axes), the 12 joint screws, the reciprocal wrenches of the limb left
inverses, J_e referred to O, and the body frames and centroids. Every array has the samples on
its last axis.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pru_upr import kinematics as K
from pru_upr import topology as T
from pru_upr.parameters import Bodies, Parameters
from pru_upr.screw.algebra import cross

Array = NDArray[np.float64]

_EX, _EY, _EZ = np.eye(3)
#: Revolute joints, and the column of the (3, 7, N) point array [B1, B2, B3, A1, A2, A3, p]
#: holding a point of each one's axis.
_REVOLUTE = np.array(T.REVOLUTE_JOINTS)
_REVOLUTE_POINT = np.array(T.REVOLUTE_POINT)
# the dual basis of reciprocal wrenches (topology.FORCE_JOINTS)
_FORCE_JOINTS = np.array(T.FORCE_JOINTS)
_FORCE_POINT = np.array(T.FORCE_POINT)
# a couple along an axis measures the sum of that axis's rates: subtract the other joint's rate
_SUM_JOINT = np.array(T.SUM_JOINT)
_SUM_MINUS = np.array(T.SUM_MINUS)
_INTERNAL = np.array(T.INTERNAL_BODY_ORDER)
_BODY_ORIGIN = np.array(T.BODY_ORIGIN)


@dataclass(frozen=True)
class PoseGeometry:
    """The points and axes of a batch of poses, samples last (built-robot fields None on the ideal one)."""

    q: Array  # (3, N)
    p: Array  # (3, N) platform centre
    R: Array  # (3, 3, N) platform axes u, v, w as columns
    points: Array  # (3, 7, N) columns B1, B2, B3, A1, A2, A3, p
    d: Array  # (3, 3, N) unit limb directions B_i -> A_i as columns
    axes: Array | None = None  # built robot: (3, 3, N) prismatic axes s1, s2, piston (None: ideal)
    tree: Array | None = None  # built robot: (12, N) tree joint values
    slider_shift: Array | None = None  # built robot: (3, 2) slider_i frame origin - B_i (base frame)
    dp: Array | None = None  # built robot: (3, 3, N) d p / d eta, the translation rows of J_e


def pose_geometry(params: Parameters, eta: Array, enforce_limits: bool) -> PoseGeometry:
    """q, platform pose and joint centres (eqs. 7-8) from :mod:`pru_upr.kinematics`.

    Raises:
        WorkspaceError: A pose is out of reach (or outside the limits, when enforced).
    """
    g = params.geometry
    if not g.is_ideal:
        return built_pose_geometry(params, eta, enforce_limits)
    q = K.inverse_kinematics(g, eta, params.limits if enforce_limits else None).T
    p, R = K.platform_pose(eta)
    p, R = p.T, R.transpose(1, 2, 0)
    n = eta.shape[0]
    pts = np.zeros((3, 7, n))
    pts[1, 0] = q[0]
    pts[1, 1] = -q[1]
    pts[0, 2] = g.b3
    # A1 = p + a1 v, A2 = p - a2 v, A3 = p + a3 u
    pts[:, 3] = p + g.a1 * R[:, 1]
    pts[:, 4] = p - g.a2 * R[:, 1]
    pts[:, 5] = p + g.a3 * R[:, 0]
    pts[:, 6] = p
    d = pts[:, 3:6] - pts[:, 0:3]
    d[:, 0] /= g.l1
    d[:, 1] /= g.l2
    d[:, 2] /= q[2]
    return PoseGeometry(q=q, p=p, R=R, points=pts, d=d)


def built_pose_geometry(params: Parameters, eta: Array, enforce_limits: bool) -> PoseGeometry:
    """:func:`pose_geometry` of a robot with build errors: the actual joint points and axes.

    B1, B2 are the revolute points, B3 the U-joint centre, A1..A3 the platform anchors
    (:func:`pru_upr.kinematics.base_points`, :func:`~pru_upr.kinematics.anchors`); the prismatic
    axes are the tilted slider axes and the piston axis Rc d3 (Rc = Rx(-alpha) Ry(psi3)).
    """
    g = params.geometry
    bp = K.built_pose(g, eta, params.limits if enforce_limits else None)
    tree, p = bp.tree, bp.p
    q = tree[:, list(T.ACTUATED_INDICES)]
    R = K.platform_pose(eta)[1]
    n = eta.shape[0]
    pts = np.empty((3, 7, n))
    pts[:, 0:3] = K.base_points(g, q).transpose(2, 1, 0)
    pts[:, 3:6] = bp.anchors.transpose(2, 1, 0)
    pts[:, 6] = p.T
    d = pts[:, 3:6] - pts[:, 0:3]
    d /= np.linalg.norm(d, axis=0, keepdims=True)
    f = K.built_constants(g)
    axes = np.empty((3, 3, n))
    for i in range(2):
        axes[:, i] = (np.array([f.sign[i], f.sign[i], 1.0]) * np.asarray(f.s[i]))[:, None]
    a, psi = -eta[:, 1], tree[:, 9]  # u_3a = -alpha, u_3b = psi3
    ca, sa, cp, sp = np.cos(a), np.sin(a), np.cos(psi), np.sin(psi)
    dx, dy, dz = f.d3
    lx = cp * dx + sp * dz  # Ry(psi) d3, then Rx(-alpha)
    lz = -sp * dx + cp * dz
    axes[0, 2], axes[1, 2], axes[2, 2] = lx, ca * dy - sa * lz, sa * dy + ca * lz
    shift = np.stack([-np.array([f.sign[i], f.sign[i], 1.0]) * np.asarray(f.P[i]) for i in range(2)], axis=-1)
    return PoseGeometry(
        q=q.T, p=p.T, R=R.transpose(1, 2, 0), points=pts, d=d, axes=axes, tree=tree.T, slider_shift=shift,
        dp=bp.dp.transpose(1, 2, 0),
    )  # fmt: skip


def joint_screws(geo: PoseGeometry) -> Array:
    """The 12 tree joint screws in the fixed frame (eq. 13 and its analogues), (6, 12, N).

    Axes: ``e_y``, ``e_x``, ``e_x``, ``v`` (limb 1); ``-e_y``, ``-e_x``, ``-e_x``, ``-v`` (limb 2);
    ``e_x``, ``v``, ``d3``, ``v`` (limb 3). Prismatic joints (0, 4, 10) are ``(0; axis)``, the
    others ``(s; r x s)`` with r a point of the axis.
    """
    n = geo.p.shape[-1]
    v = geo.R[:, 1]
    S = np.zeros((6, 12, n))
    S[0, [1, 2, 8]] = 1.0
    S[0, [5, 6]] = -1.0
    S[:3, [3, 9, 11]] = v[:, None]
    S[:3, 7] = -v
    if geo.axes is None:
        S[4, 0] = 1.0
        S[4, 4] = -1.0
        S[3:, 10] = geo.d[:, 2]
    else:  # the built robot's tilted slider and piston axes
        S[3:, 0], S[3:, 4], S[3:, 10] = geo.axes[:, 0], geo.axes[:, 1], geo.axes[:, 2]
    S[3:, _REVOLUTE] = cross(geo.points[:, _REVOLUTE_POINT], S[:3, _REVOLUTE], axis=0)
    return S


def left_inverses(geo: PoseGeometry, S: Array) -> Array:
    """Rows ``Y_k^T Delta / (Y_k Delta S_k)`` of the limb left inverses (eq. 19), (6, 12, N).

    Column k, dotted with a platform twist V referred to O, gives joint k's rate; it is stored
    with Delta already applied, so that the reciprocal product is a plain dot product. See the
    module docstring for the wrenches Y_k. The couples are unit vectors along their own joint's
    axis, so their denominators are 1.
    """
    n = S.shape[-1]
    v, d = geo.R[:, 1], geo.d
    force = np.empty((3, 6, n))
    force[:, [0, 2, 5]] = d
    if geo.axes is None:
        force[:, [1, 3]] = _EZ[:, None, None]
        force[:, 4] = cross(d[:, 2], v, axis=0)
    else:
        # link_i: a force through A_i perpendicular to x and to the slider axis (reciprocal to
        # the slider and the U joint); u_3b: through A3, perpendicular to the piston axis and to
        # x x (A3 - B3) (reciprocal to the x axis at B3, the piston and the revolute at A3)
        ax = geo.axes
        force[:, 1] = cross(_EX[:, None], ax[:, 0], axis=0)
        force[:, 3] = cross(_EX[:, None], ax[:, 1], axis=0)
        r3 = geo.points[:, 5] - geo.points[:, 2]
        force[:, 4] = cross(ax[:, 2], cross(_EX[:, None], r3, axis=0), axis=0)
    L = np.zeros((6, 12, n))  # L[:3] pairs with angular velocity, L[3:] with linear velocity
    L[0, [2, 8]] = 1.0
    L[0, 6] = -1.0
    L[:3, [3, 11]] = v[:, None]
    L[:3, 7] = -v
    moment = cross(geo.points[:, _FORCE_POINT], force, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.einsum("ikn,ikn->kn", moment, S[:3, _FORCE_JOINTS]) + np.einsum(
            "ikn,ikn->kn", force, S[3:, _FORCE_JOINTS]
        )
        L[:3, _FORCE_JOINTS] = moment / den
        L[3:, _FORCE_JOINTS] = force / den
    L[:, _SUM_JOINT] -= L[:, _SUM_MINUS]
    return L


def platform_screws(geo: PoseGeometry, Je: Array) -> Array:
    """J_e referred to O, (6, 3, N): twist at O per unit (z_dot, alpha_dot, beta_dot)."""
    # v_O = v_o + omega x (O - p) = v_o + p x omega (eq. 5, corrected)
    JeO = Je.copy()
    JeO[3:] += cross(geo.p[:, None], Je[:3], axis=0)
    return JeO


def inertia_table(params: Parameters) -> tuple[Array, Array, Array, int]:
    """Masses (7,), centroids in the body frames (7, 3), principal moments (7, 3), internal order.

    The fourth value is the number of bodies to carry: 6 when piston_3 (last internally) is
    massless, else 7. Cached per (frozen, hashable) :class:`~pru_upr.parameters.Bodies`.
    """
    return inertia_table_of(params.bodies)


@functools.lru_cache(maxsize=64)
def inertia_table_of(bodies_set: Bodies) -> tuple[Array, Array, Array, int]:
    """:func:`inertia_table` of a (frozen, hashable) body set, cached."""
    bodies = [bodies_set.items()[k][1] for k in _INTERNAL]
    count = 6 if bodies[6].is_massless else 7
    mass, com, moments = (
        np.array([getattr(b, f) for b in bodies], dtype=np.float64) for f in ("mass", "com", "moments")
    )
    for a in (mass, com, moments):
        a.setflags(write=False)
    return mass, com, moments, count


def body_frames(geo: PoseGeometry, com: Array) -> tuple[Array, Array]:
    """Body orientations (3, 3, 7, N) (columns x, y, z) and centroids (3, 7, N), internal order.

    Frames of the conventions, section 3: slider_1 fixed axes at B1; link_1 x = e_x, z along
    B1 -> A1; slider_2 the fixed axes turned by pi about z at B2; link_2 x = -e_x, z along
    B2 -> A2; cylinder_3 at B3 and piston_3 at A3 with z along B3 -> A3, y = v; the platform
    at o with axes u, v, w. In every frame y = z x x, written out: d1 and d2 have no x part.

    Args:
        geo: The pose.
        com: (7, 3) centroids in the body frames, internal order.
    """
    n = geo.p.shape[-1]
    u, v, w = geo.R[:, 0], geo.R[:, 1], geo.R[:, 2]
    d1, d2, d3 = geo.d[:, 0], geo.d[:, 1], geo.d[:, 2]
    Rb = np.zeros((3, 3, 7, n))
    X, Y, Z = Rb[:, 0], Rb[:, 1], Rb[:, 2]
    X[0, 0:2] = 1.0
    X[0, 2:4] = -1.0
    X[:, 4] = X[:, 6] = cross(v, d3, axis=0)
    X[:, 5] = u
    Y[1, 0] = 1.0
    Y[1, 1], Y[2, 1] = d1[2], -d1[1]
    Y[1, 2] = -1.0
    Y[1, 3], Y[2, 3] = -d2[2], d2[1]
    Y[:, 4:] = v[:, None]
    Z[2, 0] = Z[2, 2] = 1.0
    Z[:, 1] = d1
    Z[:, 3] = d2
    Z[:, 4] = Z[:, 6] = d3
    Z[:, 5] = w
    origin = body_origins(geo)
    if geo.tree is not None:  # the built robot: frames from the joint angles
        th1, th2, psi = geo.tree[1], geo.tree[5], geo.tree[9]
        Y[:, 1] = np.stack([np.zeros(n), np.cos(th1), np.sin(th1)])
        Z[:, 1] = np.stack([np.zeros(n), -np.sin(th1), np.cos(th1)])
        Y[:, 3] = np.stack([np.zeros(n), -np.cos(th2), np.sin(th2)])
        Z[:, 3] = np.stack([np.zeros(n), np.sin(th2), np.cos(th2)])
        ca, sa, cp, sp = np.cos(geo.tree[8]), np.sin(geo.tree[8]), np.cos(psi), np.sin(psi)
        # cylinder_3 and piston_3: Rx(u_3a) Ry(psi3), y = v
        X[:, 4] = X[:, 6] = np.stack([cp, -sa * -sp, ca * -sp])
        Z[:, 4] = Z[:, 6] = np.stack([sp, -sa * cp, ca * cp])
    c = origin + np.einsum("ijbn,bj->ibn", Rb, com)
    return Rb, c


def body_origins(geo: PoseGeometry) -> Array:
    """Body frame origins (3, 7, N), internal order: B1, B1, B2, B2, B3, p, A3 (ideal robot).

    On a built robot slider_i's frame origin is off the revolute point B_i by the revolute
    joint's offset (``BuildErrors.revolute_i``).
    """
    origin = geo.points[:, _BODY_ORIGIN]
    if geo.slider_shift is not None:
        origin[:, [0, 2]] += geo.slider_shift[:, :, None]
    return origin


def inertia_times(Rb: Array, moments: Array, x: Array) -> Array:
    """``I x`` with ``I = R diag(moments) R^T`` (eq. 38), x of shape (3, ..., B, N), moments (B, 3)."""
    local = np.einsum("ijbn,i...bn->j...bn", Rb, x)
    local *= moments.T.reshape((3,) + (1,) * (x.ndim - 3) + (moments.shape[0], 1))
    return np.einsum("ijbn,j...bn->i...bn", Rb, local)
