"""The scaled identification Jacobian, and which combinations of errors position data can see.

The unknowns of a campaign are the tracker frame (a rotation vector rho about the tracker's
origin, base axes, and a shift dt), the reflector r on the platform, and the build errors x of
the :class:`~pru_upr.calibration.model.ErrorModel`: ``theta = (rho, dt, r, x)``. Each column of
the scaled Jacobian is the change of all the tracker readings per unit of its scale (1 mm or
1 mrad, :data:`~pru_upr.calibration.model.LENGTH_SCALE`), so that the rank decision and the
observability indices do not depend on units.

Identifiability (:func:`identifiable`): the nine tracker and reflector unknowns are always
estimated; the build errors' columns, with the frame's and reflector's projected out, then get
their rank r from a QR decomposition with column pivoting (``scipy.linalg.qr(pivoting=True)``):
the diagonal entries of R above :data:`RANK_TOLERANCE` times the largest scaled column norm.
The r identified errors are chosen in the model's order (each kept when it adds a direction),
so that their names do not depend on the poses; the others are kept at their nominal value
(zero), and each identified one absorbs a fixed combination of them
(:attr:`Identifiability.expressions`), as the base parameters of a dynamic identification do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from pru_upr.calibration.frames import TrackerFrame
from pru_upr.calibration.model import ANGLE_SCALE, LENGTH_SCALE, ErrorModel
from pru_upr.errors import IdentificationError
from pru_upr.summary import summary_repr

Array = NDArray[np.float64]

#: Names of the nine tracker and reflector unknowns, in the order of theta.
NUISANCE_NAMES = (
    "tracker_rx", "tracker_ry", "tracker_rz", "tracker_x", "tracker_y", "tracker_z",
    "reflector_u", "reflector_v", "reflector_w",
)  # fmt: skip
NUISANCE_UNITS = ("rad",) * 3 + ("m",) * 6
NUISANCE = len(NUISANCE_NAMES)
#: A build error whose pivoted diagonal entry of R (scaled columns, frame and reflector projected
#: out) is below this fraction of the largest is not identified. Measured on the paper set with
#: 200 random poses: the identified entries are above 2e-3, the others below 1e-9.
RANK_TOLERANCE = 1e-6
#: Finite-difference step of the frame and build-error columns (m or rad).
FD_STEP = 1e-6
#: Finite-difference step in eta of the implicit differentiation (m or rad).
ETA_STEP = 1e-7
#: Entries of an expression's coefficient below this are not printed.
_PRINT = 1e-6


def scales(model: ErrorModel) -> Array:
    """The scale of each unknown of theta (m or rad): 1 mm for lengths, 1 mrad for angles."""
    unit = {"m": LENGTH_SCALE, "rad": ANGLE_SCALE}
    return np.array([unit[u] for u in (*NUISANCE_UNITS, *model.units)])


def names(model: ErrorModel) -> tuple[str, ...]:
    """The names of theta: the nine tracker and reflector unknowns, then the model's errors."""
    return (*NUISANCE_NAMES, *model.names)


def units(model: ErrorModel) -> tuple[str, ...]:
    """``"m"`` or ``"rad"`` for each unknown of theta."""
    return (*NUISANCE_UNITS, *model.units)


def jacobian(
    model: ErrorModel,
    x: Array,
    frame: TrackerFrame,
    reflector: Array,
    readings: Array,
    eta: Array,
    build: bool = True,
) -> Array:
    """d(tracker readings)/d(theta) at fixed encoder readings, shape (N, 3, 9 + k), unscaled.

    ``eta`` must be the poses of the readings under x (the model's forward kinematics). The
    frame columns come by central differences on the poses, the shift and reflector columns in
    closed form, and the build errors' by implicit differentiation of the closed-form inverse
    kinematics: at fixed readings, d eta / dx = -J_d^-1 d(readings)/dx at fixed eta, so that
    d b / dx = (d b / dx at fixed eta) + (d b / d eta) d eta / dx, with b = p + R r; each
    partial derivative by central differences of the closed forms (no forward kinematics).
    With ``build=False`` the build-error columns are left at zero.
    """
    n = readings.shape[0]
    k = len(model.names)
    J = np.zeros((n, 3, NUISANCE + k))
    r = np.asarray(reflector, dtype=float)
    p, R = model.pose(x, eta)
    b = p + np.einsum("nij,j->ni", R, r)
    Rt = frame.rotation
    for i in range(3):
        d = np.zeros(3)
        d[i] = FD_STEP
        J[:, :, i] = (frame.moved(d, np.zeros(3)).to_tracker(b) - frame.moved(-d, np.zeros(3)).to_tracker(b)) / (
            2 * FD_STEP
        )
    J[:, :, 3:6] = -Rt.T
    J[:, :, 6:9] = np.einsum("ji,njk->nik", Rt, R)
    if not build:
        return J

    def point(xx: Array, ee: Array) -> Array:
        pp, RR = model.pose(xx, ee)
        return pp + np.einsum("nij,j->ni", RR, r)

    db_deta = np.empty((n, 3, 3))
    Jd = np.empty((n, 3, 3))
    for i in range(3):
        d = np.zeros(3)
        d[i] = ETA_STEP
        db_deta[:, :, i] = (point(x, eta + d) - point(x, eta - d)) / (2 * ETA_STEP)
        Jd[:, :, i] = (model.ik(x, eta + d) - model.ik(x, eta - d)) / (2 * ETA_STEP)
    for j in range(k):
        d = np.zeros(k)
        d[j] = FD_STEP
        dread = (model.ik(x + d, eta) - model.ik(x - d, eta)) / (2 * FD_STEP)
        db_fixed = (point(x + d, eta) - point(x - d, eta)) / (2 * FD_STEP)
        deta = -np.linalg.solve(Jd, dread[..., None])[..., 0]
        db = db_fixed + np.einsum("nij,nj->ni", db_deta, deta)
        J[:, :, NUISANCE + j] = db @ Rt
    return J


@dataclass(frozen=True)
class Identifiability:
    """Which build errors a set of poses identifies (see the module docstring).

    Attributes:
        names: Names of theta (nine tracker and reflector unknowns, then the build errors).
        identified: Indices into theta of the unknowns a fit estimates (the nine first, then the
            identified build errors in pivot order).
        fixed: Indices of the build errors kept at their nominal value.
        diagonal: |R_ii| / (largest scaled column norm) of the pivoted QR of the build-error
            columns, in pivot order (the rank decision).
        absorbed: K (len(identified) - 9, len(fixed)): identified error i stands for
            x_i + sum_j K_ij x_fixed_j (unscaled units).
        singular_values: Singular values of the scaled Jacobian of the identified unknowns.
        rows: Rows of that Jacobian (three per pose).
    """

    __repr__ = summary_repr

    names: tuple[str, ...]
    identified: tuple[int, ...]
    fixed: tuple[int, ...]
    diagonal: Array
    absorbed: Array
    singular_values: Array
    rows: int

    @property
    def count(self) -> int:
        """Number of unknowns the fit estimates (the nine and the identified build errors)."""
        return len(self.identified)

    @property
    def build_errors(self) -> tuple[str, ...]:
        """Names of the identified build errors (pivot order)."""
        return tuple(self.names[i] for i in self.identified[NUISANCE:])

    @property
    def unidentified(self) -> tuple[str, ...]:
        """Names of the build errors kept at nominal."""
        return tuple(self.names[i] for i in self.fixed)

    @property
    def expressions(self) -> tuple[str, ...]:
        """Each identified build error as the combination it estimates, e.g. ``l1 + 0.98 offset_q1``."""
        out = []
        for row, i in enumerate(self.identified[NUISANCE:]):
            text = self.names[i]
            for col, j in enumerate(self.fixed):
                c = self.absorbed[row, col]
                if abs(c) > _PRINT:
                    text += f" {'+' if c > 0 else '-'} {abs(c):.4g} {self.names[j]}"
            out.append(text)
        return tuple(out)

    @property
    def o1(self) -> float:
        """Observability index O1 (Borm and Menq): geometric mean of the singular values / sqrt(rows)."""
        return float(np.exp(np.mean(np.log(self.singular_values))) / np.sqrt(self.rows))

    @property
    def sigma_min(self) -> float:
        """Smallest singular value of the scaled Jacobian of the identified unknowns (O3)."""
        return float(self.singular_values[-1])


def _in_order(A: Array, threshold: float) -> list[int]:
    """Columns of A kept in order, each when its part orthogonal to those kept exceeds threshold."""
    kept: list[int] = []
    basis = np.zeros((A.shape[0], 0))
    for j in range(A.shape[1]):
        c = A[:, j] - basis @ (basis.T @ A[:, j])
        c = c - basis @ (basis.T @ c)  # twice is enough (Kahan)
        norm = float(np.linalg.norm(c))
        if norm > threshold:
            kept.append(j)
            basis = np.column_stack([basis, c / norm])
    return kept


def identifiable(model: ErrorModel, J: Array, tolerance: float = RANK_TOLERANCE) -> Identifiability:
    """The identified unknowns of a Jacobian (N, 3, 9 + k) (see the module docstring).

    Raises:
        IdentificationError: The poses do not even fix the tracker frame and the reflector
            (all at one orientation, or fewer than three distinct points).
    """
    all_names = names(model)
    s = scales(model)
    A = J.reshape(-1, J.shape[-1]) * s
    An, Ag = A[:, :NUISANCE], A[:, NUISANCE:]
    Qn, Rn = np.linalg.qr(An)
    dn = np.abs(np.diag(Rn))
    if dn.min() <= tolerance * dn.max():
        weak = [all_names[i] for i in np.flatnonzero(dn <= tolerance * dn.max())]
        raise IdentificationError(
            f"the poses do not fix the tracker frame and the reflector ({', '.join(weak)} undetermined): "
            "use poses that turn the platform in alpha and beta and spread over the workspace",
            rank=int((dn > tolerance * dn.max()).sum()),
            expected=NUISANCE,
            undetermined=tuple(weak),
        )
    Ar = Ag - Qn @ (Qn.T @ Ag)
    _, Rg, piv = scipy.linalg.qr(Ar, mode="economic", pivoting=True)
    diag = np.abs(np.diag(Rg))
    ref = float(np.linalg.norm(A, axis=0).max())
    rank = int((diag > tolerance * ref).sum())
    ident_g = _in_order(Ar, tolerance * ref)
    if len(ident_g) != rank:  # the scan in the model's order disagrees with the pivoted rank
        ident_g = sorted(int(i) for i in piv[:rank])
    fixed_g = [i for i in range(Ag.shape[1]) if i not in ident_g]
    K = np.zeros((rank, len(fixed_g)))
    if rank and fixed_g:
        Ks = np.linalg.lstsq(Ar[:, ident_g], Ar[:, fixed_g], rcond=None)[0]
        sg = s[NUISANCE:]
        K = Ks * sg[ident_g][:, None] / sg[fixed_g][None, :]
    identified = (*range(NUISANCE), *(NUISANCE + i for i in ident_g))
    sv = np.linalg.svd(A[:, list(identified)], compute_uv=False)
    return Identifiability(
        names=all_names,
        identified=identified,
        fixed=tuple(NUISANCE + i for i in fixed_g),
        diagonal=diag / ref,
        absorbed=K,
        singular_values=np.asarray(sv, dtype=float),
        rows=A.shape[0],
    )
