"""Serial chains in screw coordinates: twists, accelerations, products of exponentials.

A serial chain of ``n`` one-freedom joints is described, at its current configuration, by its
joint screws ``S_1 ... S_n`` in the fixed frame (``(s; r x s)`` or ``(0; d)``, see
:mod:`pru_upr.screw.algebra`) and the joint rates ``theta_dot``. Body ``k`` is the body that
joint ``k`` moves (it carries joints ``k + 1 ...``). Then (paper eqs. 15-17 and 29-31):

- twist of body k: ``V_k = sum_{m <= k} S_m theta_dot_m`` (referred to O);
- a joint screw moves with the body that carries it, so ``dS_m/dt = [V_{m-1}, S_m]``
  (Lie bracket, eq. 6), with ``V_0 = 0`` for a fixed base;
- acceleration of body k, the time derivative of its twist:
  ``A_k = sum_{m <= k} (S_m theta_ddot_m + [V_{m-1}, S_m] theta_dot_m)``. Its dual part is
  ``a_O - omega x v_O`` (eq. 29), ``a_O`` the acceleration of the body point at O. The sum of the
  bracket terms is the paper's ``S_L`` (eq. 31), written there pairwise:
  ``S_L = sum_{l < m} [S_l theta_dot_l, S_m theta_dot_m]``.

Arrays are batch-first: screws (..., n, 6), rates (..., n); the loops are over joints
(a handful), never over samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import DescriptionError, InputError
from pru_upr.screw.algebra import adjoint_apply, exp_twist, twist_bracket

Array = NDArray[np.float64]


def _screws_and_rates(screws: ArrayLike, rates: ArrayLike, name: str = "rates") -> tuple[Array, Array]:
    S = np.asarray(screws, dtype=np.float64)
    r = np.asarray(rates, dtype=np.float64)
    if S.ndim < 2 or S.shape[-1] != 6:
        raise InputError(f"screws must have shape (..., n, 6), got {S.shape}", name="screws", shape=S.shape)
    if r.shape[-1:] != S.shape[-2:-1]:
        raise InputError(
            f"{name} must have shape (..., {S.shape[-2]}) to match {S.shape[-2]} screws, got {r.shape}",
            name=name,
            shape=r.shape,
        )
    return S, r


def chain_twists(screws: ArrayLike, rates: ArrayLike) -> Array:
    """Twists of the bodies of a serial chain (eqs. 15-17), shape (..., n, 6).

    Args:
        screws: Joint screws in the fixed frame at the current configuration, (..., n, 6).
        rates: Joint rates (rad/s or m/s), (..., n).

    Returns:
        ``V_k = sum_{m <= k} S_m theta_dot_m`` for each body k, referred to O.
    """
    S, r = _screws_and_rates(screws, rates)
    return np.cumsum(S * r[..., None], axis=-2)


def bracket_terms(screws: ArrayLike, rates: ArrayLike) -> Array:
    """The velocity-product terms ``[V_{m-1}, S_m] theta_dot_m`` of each joint, (..., n, 6).

    ``V_{m-1}`` is the twist of the body that carries joint m (zero for the first joint of a
    chain on the fixed base). Their running sum is the paper's ``S_L`` (eq. 31).
    """
    S, r = _screws_and_rates(screws, rates)
    Sr = S * r[..., None]
    V = np.cumsum(Sr, axis=-2)
    parent = np.concatenate([np.zeros_like(V[..., :1, :]), V[..., :-1, :]], axis=-2)
    return twist_bracket(parent, Sr)


def screw_derivatives(screws: ArrayLike, rates: ArrayLike) -> Array:
    """Time derivatives of the fixed-frame joint screws, ``dS_m/dt = [V_{m-1}, S_m]``, (..., n, 6)."""
    S, r = _screws_and_rates(screws, rates)
    V = np.cumsum(S * r[..., None], axis=-2)
    parent = np.concatenate([np.zeros_like(V[..., :1, :]), V[..., :-1, :]], axis=-2)
    return twist_bracket(parent, S)


def chain_accelerations(screws: ArrayLike, rates: ArrayLike, accelerations: ArrayLike) -> Array:
    """Accelerations of the bodies of a serial chain (eq. 31), shape (..., n, 6).

    ``A_k = sum_{m <= k} (S_m theta_ddot_m + [V_{m-1}, S_m] theta_dot_m)``, the time derivative
    of the twist ``V_k`` referred to O: ``(omega_dot; a_O - omega x v_O)`` (eq. 29).
    """
    S, r = _screws_and_rates(screws, rates)
    acc = np.asarray(accelerations, dtype=np.float64)
    if acc.shape[-1:] != r.shape[-1:]:
        raise InputError(
            f"accelerations must have shape (..., {S.shape[-2]}), got {acc.shape}",
            name="accelerations",
            shape=acc.shape,
        )
    return np.cumsum(S * acc[..., None] + bracket_terms(S, r), axis=-2)


def product_of_exponentials(
    home_screws: ArrayLike, q: ArrayLike, home_poses: ArrayLike | None = None
) -> tuple[Array, Array]:
    """Current joint screws and body poses of a serial chain by the product of exponentials.

    With ``T_k(q) = exp([S_1] q_1) ... exp([S_k] q_k)``, the current screw of joint k is
    ``Ad_{T_{k-1}} S_k^home`` and the pose of body k is ``T_k M_k``.

    Args:
        home_screws: Joint screws in the fixed frame at ``q = 0``, (n, 6).
        q: Joint positions (rad or m), (..., n).
        home_poses: Poses of the body frames at ``q = 0``, (n, 4, 4); identity when omitted.

    Returns:
        ``(screws, poses)``: current joint screws (..., n, 6) and body poses (..., n, 4, 4).
    """
    S0 = np.asarray(home_screws, dtype=np.float64)
    qq = np.asarray(q, dtype=np.float64)
    n = S0.shape[0]
    if S0.shape != (n, 6) or qq.shape[-1:] != (n,):
        raise InputError(
            f"home_screws must be (n, 6) and q (..., n); got {S0.shape} and {qq.shape}",
            name="q",
            shape=qq.shape,
        )
    M = np.broadcast_to(np.eye(4), (n, 4, 4)) if home_poses is None else np.asarray(home_poses, float)
    E = exp_twist(S0, qq)  # (..., n, 4, 4)
    T = np.broadcast_to(np.eye(4), (*E.shape[:-3], 4, 4))
    screws = np.empty((*qq.shape, 6))
    poses = np.empty((*qq.shape, 4, 4))
    for k in range(n):
        screws[..., k, :] = adjoint_apply(T, S0[k])
        T = T @ E[..., k, :, :]
        poses[..., k, :, :] = T @ M[k]
    return screws, poses


def space_jacobian(home_screws: ArrayLike, q: ArrayLike) -> Array:
    """Space Jacobian (..., 6, n) of a serial chain: column k is the current screw of joint k.

    The end body's twist (referred to O, ``(omega; v)`` order) is ``J @ q_dot``.
    """
    screws, _ = product_of_exponentials(home_screws, q)
    return np.swapaxes(screws, -1, -2)


@dataclass(frozen=True)
class SerialChain:
    """A serial robot on a fixed base, in screw coordinates at its home configuration q = 0.

    Attributes:
        joint_names: Names of the n moving joints, base to tip.
        home_screws: (n, 6) joint screws in the base frame at q = 0.
        home_poses: (n, 4, 4) poses of the body frames (the child frame of each joint) at q = 0.
        masses: (n,) body masses (kg), fixed-joint children merged in.
        coms: (n, 3) centroids in the body frames (m).
        inertias: (n, 3, 3) inertia tensors about the centroids, in the body axes (kg m^2).
        body_names: Name of the body each joint moves.
    """

    joint_names: tuple[str, ...]
    home_screws: Array
    home_poses: Array
    masses: Array
    coms: Array
    inertias: Array
    body_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        shapes = {
            "home_screws": (n, 6),
            "home_poses": (n, 4, 4),
            "masses": (n,),
            "coms": (n, 3),
            "inertias": (n, 3, 3),
        }
        for name, shape in shapes.items():
            a = np.array(getattr(self, name), dtype=np.float64)
            if a.shape != shape:
                raise DescriptionError(f"SerialChain.{name} must have shape {shape}, got {a.shape}", element=name)
            if not np.isfinite(a).all():
                raise DescriptionError(f"SerialChain.{name} has non-finite entries", element=name)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return len(self.joint_names)

    def forward(self, q: ArrayLike) -> tuple[Array, Array]:
        """Current joint screws (..., n, 6) and body poses (..., n, 4, 4) at q (..., n)."""
        return product_of_exponentials(self.home_screws, q, self.home_poses)

    def space_jacobian(self, q: ArrayLike) -> Array:
        """Space Jacobian (..., 6, n) at q, ``(omega; v_O)`` rows."""
        return space_jacobian(self.home_screws, q)
