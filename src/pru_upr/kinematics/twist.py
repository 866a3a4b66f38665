"""The platform twist (conventions, section 1; replaces the paper's eq. 11) and its inverse maps."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import _built as B
from pru_upr.kinematics.checks import as_batch, matching, squeeze
from pru_upr.kinematics.closed_form import seed_jacobian, seed_jacobian_dot, split_eta, stack_part
from pru_upr.parameters import Geometry

Array = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# The platform twist (conventions, section 1; replaces the paper's eq. 11)
# --------------------------------------------------------------------------------------------
def twist_jacobian(eta: ArrayLike, geometry: Geometry | None = None) -> Array:
    """J_e (N, 6, 3): platform twist (omega; v_o) = J_e eta_dot, v_o the velocity of o.

    omega = (-alpha_dot, beta_dot cos(alpha), -beta_dot sin(alpha)),
    v_o = (0, z_dot tan(alpha) + z alpha_dot / cos^2(alpha), z_dot) on the ideal robot. On a
    built one (``geometry`` with build errors) v_o = d p / dt carries the parasitic x and y
    (exact, on jets).
    """
    e, single = as_batch(eta, "eta")
    z, a, _ = split_eta(e)
    ca, sa, ta = np.cos(a), np.sin(a), np.tan(a)
    Je = np.zeros((e.shape[0], 6, 3))
    Je[:, 0, 1] = -1.0
    Je[:, 1, 2] = ca
    Je[:, 2, 2] = -sa
    if geometry is not None and not geometry.is_ideal:
        zj, aj, bj = seed_jacobian(e)
        p = B.terms(geometry, zj, aj, bj)["p"]
        Je[:, 3:6, :] = stack_part(list(p), "da", e.shape[0], 3)
        return squeeze(Je, single)
    Je[:, 4, 0] = ta
    Je[:, 4, 1] = z / ca**2
    Je[:, 5, 0] = 1.0
    return squeeze(Je, single)


def twist_jacobian_dot(eta: ArrayLike, eta_dot: ArrayLike, geometry: Geometry | None = None) -> Array:
    """Time derivative of J_e along eta_dot (N, 6, 3) (``geometry`` as in :func:`twist_jacobian`)."""
    e, single = as_batch(eta, "eta")
    ed = matching(eta_dot, e, "eta_dot")
    z, a, _ = split_eta(e)
    zd, ad = ed[:, 0], ed[:, 1]
    ca, sa, ta = np.cos(a), np.sin(a), np.tan(a)
    sec2 = 1.0 / ca**2
    Jd = np.zeros((e.shape[0], 6, 3))
    Jd[:, 1, 2] = -sa * ad
    Jd[:, 2, 2] = -ca * ad
    if geometry is not None and not geometry.is_ideal:
        zj, aj, bj = seed_jacobian_dot(e, ed)
        p = B.terms(geometry, zj, aj, bj)["p"]
        Jd[:, 3:6, :] = stack_part(list(p), "dab", e.shape[0], 3)
        return squeeze(Jd, single)
    Jd[:, 4, 0] = sec2 * ad
    Jd[:, 4, 1] = zd * sec2 + 2.0 * z * ta * sec2 * ad
    return squeeze(Jd, single)


def platform_twist(eta: ArrayLike, eta_dot: ArrayLike, geometry: Geometry | None = None) -> Array:
    """Platform twist (omega; v_o) (N, 6), v_o the velocity of the centre o (rad/s, m/s)."""
    e, single = as_batch(eta, "eta")
    ed = matching(eta_dot, e, "eta_dot")
    return squeeze(np.einsum("nij,nj->ni", twist_jacobian(e, geometry), ed), single)


def platform_acceleration(
    eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike, geometry: Geometry | None = None
) -> Array:
    """(omega_dot; a_o) (N, 6): angular acceleration and acceleration of the point o."""
    e, single = as_batch(eta, "eta")
    ed = matching(eta_dot, e, "eta_dot")
    edd = matching(eta_ddot, e, "eta_ddot")
    acc = np.einsum("nij,nj->ni", twist_jacobian(e, geometry), edd)
    acc += np.einsum("nij,nj->ni", twist_jacobian_dot(e, ed, geometry), ed)
    return squeeze(acc, single)
