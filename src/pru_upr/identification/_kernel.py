"""Compiled (numba) body part of the screw regressor: the same formulas as the numpy path.

Imported on first use by :func:`pru_upr.identification.regressor.regressor` (when numba
imports); ``cache=True`` keeps the compiled code on disk. See the regressor module's docstring
for the formulas; names match the numpy code there.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, fastmath=False, nogil=True)
def body_columns(Rb, origin, TA, Pb, Jd_inv, g, public, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Fill out (N, 3, 70) with the body columns; arrays samples-last, bodies in BODIES order."""
    n_samples = Rb.shape[3]
    n_bodies = Rb.shape[2]
    row = np.empty(10)
    for n in range(n_samples):
        for b in range(n_bodies):
            col0 = 10 * public[b]
            # body axes: column k of R is axis k; x_body[k] = sum_i R[i, k] x[i]
            R00, R10, R20 = Rb[0, 0, b, n], Rb[1, 0, b, n], Rb[2, 0, b, n]
            R01, R11, R21 = Rb[0, 1, b, n], Rb[1, 1, b, n], Rb[2, 1, b, n]
            R02, R12, R22 = Rb[0, 2, b, n], Rb[1, 2, b, n], Rb[2, 2, b, n]
            ox, oy, oz = origin[0, b, n], origin[1, b, n], origin[2, b, n]
            Wx, Wy, Wz = TA[0, 0, b, n], TA[1, 0, b, n], TA[2, 0, b, n]
            Vx, Vy, Vz = TA[3, 0, b, n], TA[4, 0, b, n], TA[5, 0, b, n]
            Dx, Dy, Dz = TA[0, 1, b, n], TA[1, 1, b, n], TA[2, 1, b, n]
            Ax, Ay, Az = TA[3, 1, b, n], TA[4, 1, b, n], TA[5, 1, b, n]
            # v at the origin: V + W x o; a: A + D x o - g
            vx = Vx + Wy * oz - Wz * oy
            vy = Vy + Wz * ox - Wx * oz
            vz = Vz + Wx * oy - Wy * ox
            ax = Ax + Dy * oz - Dz * oy - g[0]
            ay = Ay + Dz * ox - Dx * oz - g[1]
            az = Az + Dx * oy - Dy * ox - g[2]
            w0 = R00 * Wx + R10 * Wy + R20 * Wz
            w1 = R01 * Wx + R11 * Wy + R21 * Wz
            w2 = R02 * Wx + R12 * Wy + R22 * Wz
            v0 = R00 * vx + R10 * vy + R20 * vz
            v1 = R01 * vx + R11 * vy + R21 * vz
            v2 = R02 * vx + R12 * vy + R22 * vz
            d0 = R00 * Dx + R10 * Dy + R20 * Dz
            d1 = R01 * Dx + R11 * Dy + R21 * Dz
            d2 = R02 * Dx + R12 * Dy + R22 * Dz
            a0 = R00 * ax + R10 * ay + R20 * az
            a1 = R01 * ax + R11 * ay + R21 * az
            a2 = R02 * ax + R12 * ay + R22 * az
            # beta = a + w x v
            b0 = a0 + w1 * v2 - w2 * v1
            b1 = a1 + w2 * v0 - w0 * v2
            b2 = a2 + w0 * v1 - w1 * v0
            for j in range(3):
                Px, Py, Pz = Pb[0, b, j, n], Pb[1, b, j, n], Pb[2, b, j, n]
                Qx = Pb[3, b, j, n] + Py * oz - Pz * oy
                Qy = Pb[4, b, j, n] + Pz * ox - Px * oz
                Qz = Pb[5, b, j, n] + Px * oy - Py * ox
                wj0 = R00 * Px + R10 * Py + R20 * Pz
                wj1 = R01 * Px + R11 * Py + R21 * Pz
                wj2 = R02 * Px + R12 * Py + R22 * Pz
                vj0 = R00 * Qx + R10 * Qy + R20 * Qz
                vj1 = R01 * Qx + R11 * Qy + R21 * Qz
                vj2 = R02 * Qx + R12 * Qy + R22 * Qz
                row[0] = vj0 * b0 + vj1 * b1 + vj2 * b2
                # h: vj x wd + w x (w x vj) + beta x wj
                c0 = w1 * vj2 - w2 * vj1
                c1 = w2 * vj0 - w0 * vj2
                c2 = w0 * vj1 - w1 * vj0
                row[1] = (vj1 * d2 - vj2 * d1) + (w1 * c2 - w2 * c1) + (b1 * wj2 - b2 * wj1)
                row[2] = (vj2 * d0 - vj0 * d2) + (w2 * c0 - w0 * c2) + (b2 * wj0 - b0 * wj2)
                row[3] = (vj0 * d1 - vj1 * d0) + (w0 * c1 - w1 * c0) + (b0 * wj1 - b1 * wj0)
                # I: sym(wd, wj) + sym(w, wj x w)
                e0 = wj1 * w2 - wj2 * w1
                e1 = wj2 * w0 - wj0 * w2
                e2 = wj0 * w1 - wj1 * w0
                row[4] = d0 * wj0 + w0 * e0
                row[5] = d0 * wj1 + d1 * wj0 + w0 * e1 + w1 * e0
                row[6] = d1 * wj1 + w1 * e1
                row[7] = d0 * wj2 + d2 * wj0 + w0 * e2 + w2 * e0
                row[8] = d1 * wj2 + d2 * wj1 + w1 * e2 + w2 * e1
                row[9] = d2 * wj2 + w2 * e2
                for i in range(3):
                    f = Jd_inv[j, i, n]
                    for k in range(10):
                        out[n, i, col0 + k] += f * row[k]
