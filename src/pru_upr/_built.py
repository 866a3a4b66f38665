"""Closed-form kinematics of the robot as built (:class:`pru_upr.build.BuildErrors`).

The formulas are written once with the functions of :mod:`pru_upr._jets`, so they run on plain
arrays and on hyper-dual numbers alike (exact rates and Jacobians). :mod:`pru_upr.kinematics`
calls them for a geometry with build errors; an ideal geometry keeps its own (eq. 8) formulas.

With the compatible errors (``docs/conventions.md``, "The robot as built") the revolute and
U-joint axes keep their directions, so the platform's orientation is still
``R = Rx(-alpha) Ry(beta)``; its centre p = (x, y, z) has x and y fixed by the limbs:

- x: A1 and A2 lie in the limbs' common plane x = x_plane, so x = x_plane - (R a_1)_x.
- y and q3: limb 3 keeps A3 - B3 = Rc (o3 + q3 d3) with Rc = Rx(-alpha) Ry(psi3); its
  component along v and its length give a quadratic in q3 (a linear one in y), solved in
  closed form on its root near the ideal one.
- q1, q2: in its slider's frame, limb i's U-joint centre is at distance L_i (in the limb's
  plane) from the revolute point P_i + q_i s_i: the outboard root of a quadratic.

Nothing here needs Newton's method; the forward kinematics inverts these by Newton in
:mod:`pru_upr.kinematics`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from pru_upr import _jets as J
from pru_upr.build import piston_axis, slider_axis
from pru_upr.parameters import Geometry


@dataclass(frozen=True)
class Frame:
    """The constants of a built geometry, as floats (see the module docstring).

    Limb i in {1, 2} is written in its slider's frame (x' = s_i (x - S_i), y' = s_i (y - S_i),
    z' = z - S_i, with s_1 = +1, s_2 = -1: slider_2's frame is the base turned by pi about z).
    """

    sign: tuple[float, float]  # +1 for limb 1, -1 for limb 2
    S: tuple[tuple[float, float, float], ...]  # slider origins (base frame)
    P: tuple[tuple[float, float, float], ...]  # revolute points at q = 0 (slider frames)
    s: tuple[tuple[float, float, float], ...]  # slider axes (slider frames)
    ell: tuple[tuple[float, float, float], ...]  # revolute point -> U centre (link frames)
    anchor: tuple[tuple[float, float, float], ...]  # A1, A2, A3 (platform frame)
    B3: tuple[float, float, float]
    o3: tuple[float, float, float]  # piston axis origin (cylinder_3 frame)
    d3: tuple[float, float, float]  # piston axis (cylinder_3 frame)
    tool: tuple[float, float, float]  # o' (platform frame)
    x_plane: float  # x of the limbs' common plane (base frame)


def _t(v: Any) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


@functools.lru_cache(maxsize=64)
def frame(g: Geometry) -> Frame:
    """The constants of a geometry (cached; the ideal geometry gives the ideal constants)."""
    e = g.errors
    add = lambda a, b: _t(np.asarray(a, dtype=float) + np.asarray(b, dtype=float))  # noqa: E731
    return Frame(
        sign=(1.0, -1.0),
        S=(_t(e.slider_1), _t(e.slider_2)),
        P=(_t(e.revolute_1), _t(e.revolute_2)),
        s=(_t(slider_axis(e.slider_1_axis)), _t(slider_axis(e.slider_2_axis))),
        ell=(add((0.0, 0.0, g.l1), e.ujoint_1), add((0.0, 0.0, g.l2), e.ujoint_2)),
        anchor=(
            add((0.0, g.a1, 0.0), e.anchor_1),
            add((0.0, -g.a2, 0.0), e.anchor_2),
            add((g.a3, 0.0, 0.0), e.anchor_3),
        ),
        B3=add((g.b3, 0.0, 0.0), e.ujoint_3),
        o3=_t(e.piston_3),
        d3=_t(piston_axis(e.piston_3_axis)),
        tool=add((0.0, 0.0, g.H), e.tool),
        x_plane=e.planes()[0],
    )


def _rotate(ca: Any, sa: Any, cb: Any, sb: Any, a: tuple[float, float, float]) -> tuple[Any, Any, Any]:
    """R a with R = Rx(-alpha) Ry(beta): a_u u + a_v v + a_w w."""
    au, av, aw = a
    return (au * cb + aw * sb, -au * sa * sb + av * ca + aw * sa * cb, -au * ca * sb - av * sa + aw * ca * cb)


def terms(g: Geometry, z: Any, a: Any, b: Any) -> dict[str, Any]:
    """Every quantity of the built robot's inverse kinematics, as functions of (z, alpha, beta).

    Keys: ``q`` (q1, q2, q3), ``theta`` (link angles), ``psi3``, ``p`` (platform centre x, y,
    z), ``A`` (anchors, base frame, 3 x 3 tuples), ``radicands`` (limbs 1, 2 and limb 3's
    discriminant; > 0 where reachable), ``heights`` (z of A1, A2, A3), ``limb3_height``
    (component of A3 - B3 along the cylinder's axis plane normal, > 0 upward), ``ca``..``sb``.
    """
    f = frame(g)
    ca, sa, cb, sb = J.cos(a), J.sin(a), J.cos(b), J.sin(b)
    RA = [_rotate(ca, sa, cb, sb, f.anchor[k]) for k in range(3)]
    px = f.x_plane - RA[0][0]
    # limb 3: c = A3 - B3 without y; v . (A3 - B3) = o3_y + q3 d3_y, |A3 - B3| = |o3 + q3 d3|
    o3, d3, B3 = f.o3, f.d3, f.B3
    cx = px + RA[2][0] - B3[0]
    cy = RA[2][1] - B3[1]
    cz = z + RA[2][2] - B3[2]
    vc = ca * cy - sa * cz
    k0 = (o3[1] - vc) / ca
    k1 = d3[1] / ca
    od = o3[0] * d3[0] + o3[1] * d3[1] + o3[2] * d3[2]
    oo = o3[0] * o3[0] + o3[1] * o3[1] + o3[2] * o3[2]
    qa = k1 * k1 - 1.0
    qb = 2.0 * (cy * k1 + k0 * k1 - od)
    qc = cx * cx + cy * cy + cz * cz + 2.0 * cy * k0 + k0 * k0 - oo
    disc = qb * qb - 4.0 * qa * qc
    q3 = 2.0 * qc / (J.sqrt(disc) - qb)
    py = k0 + k1 * q3
    ry = cy + py
    rho_x, rho_z = cx, sa * ry + ca * cz
    mx, mz = o3[0] + q3 * d3[0], o3[2] + q3 * d3[2]
    psi3 = J.arctan2(mz * rho_x - mx * rho_z, mx * rho_x + mz * rho_z)
    p = (px, py, z)
    A = [tuple(p[j] + RA[k][j] for j in range(3)) for k in range(3)]
    qs, thetas, rads = [], [], []
    for i in range(2):
        sg, S, P, s, ell = f.sign[i], f.S[i], f.P[i], f.s[i], f.ell[i]
        dy = sg * (A[i][1] - S[1]) - P[1]
        dz = A[i][2] - S[2] - P[2]
        sd = s[1] * dy + s[2] * dz
        r = sd * sd - (dy * dy + dz * dz) + (ell[1] * ell[1] + ell[2] * ell[2])
        qi = sd + J.sqrt(r)
        wy, wz = dy - qi * s[1], dz - qi * s[2]
        th = J.arctan2(ell[1] * wz - ell[2] * wy, ell[1] * wy + ell[2] * wz)
        qs.append(qi)
        thetas.append(th)
        rads.append(r)
    rads.append(disc)
    return {
        "q": [qs[0], qs[1], q3],
        "theta": thetas,
        "psi3": psi3,
        "p": p,
        "A": A,
        "radicands": rads,
        "heights": [A[0][2], A[1][2], A[2][2]],
        "limb3_height": rho_z,
        "ca": ca, "sa": sa, "cb": cb, "sb": sb,
    }  # fmt: skip


def tree(t: dict[str, Any], a: Any, b: Any) -> list[Any]:
    """The 12 tree joint values in :data:`pru_upr.topology.TREE_JOINT_NAMES` order."""
    q1, q2, q3 = t["q"]
    th1, th2 = t["theta"]
    psi3 = t["psi3"]
    return [q1, th1, -a - th1, b, q2, th2, a - th2, -b, -a, psi3, q3, b - psi3]


def tool_point(g: Geometry, t: dict[str, Any]) -> list[Any]:
    """The tool point o' = p + R t (base frame)."""
    rt = _rotate(t["ca"], t["sa"], t["cb"], t["sb"], frame(g).tool)
    return [t["p"][j] + rt[j] for j in range(3)]
