"""Inverse dynamics of the 2PRU-UPR robot by screw theory and virtual work (paper sections IV-V).

The data flow is parameters -> :mod:`pru_upr.kinematics` (q, platform pose, platform twist
Jacobian and its rate) -> this module. Nothing here imports Pinocchio.

Steps (equation numbers are the paper's):

1. Twist systems of the three limbs in the fixed frame at the current pose (eq. 13 for limb 1;
   limbs 2 and 3 the same way), in the joint order and axis signs of the URDF tree
   (:data:`pru_upr.kinematics.TREE_JOINT_NAMES`):

   - limb 1 (P R U): ``(0; e_y)``, ``e_x`` through B1, ``e_x`` through A1, ``v`` through A1;
   - limb 2 (P R U): ``(0; -e_y)``, ``-e_x`` through B2, ``-e_x`` through A2, ``-v`` through A2
     (the slider_2 frame is turned by pi about z);
   - limb 3 (U P R): ``e_x`` through B3, ``v`` through B3, ``(0; d3)`` with d3 the unit vector
     B3 -> A3, ``v`` through A3.

   Each gives a 6x4 limb Jacobian ``J_i`` (eqs. 17-18) with ``J_i theta_dot_i = V_p``, the
   platform twist referred to O.
2. Joint rates (eq. 19). ``J_i`` is 6x4 and the system is consistent (V_p lies in each limb's
   twist space), so the paper's "inverse" must be a left inverse. It is built in closed form by
   reciprocal screws, the paper's own device of eqs. (20)-(21) applied to every joint: for each
   joint k a wrench ``Y_k`` reciprocal to the limb's other joints gives
   ``theta_dot_k = Y_k Delta V_p / (Y_k Delta S_k)``. For limb 1 (limb 2 alike):

   - the slider: the force along the link through A1 (the actuation wrench, eq. 20);
   - the R joint at B1: a vertical force through A1 (reciprocal to the U joint at A1 and, being
     perpendicular to y, to the slider);
   - the U joint's second axis v: the couple along v (reciprocal to every x axis and to P);
   - the U joint's first axis: the couple along x measures the sum of the two x rates, from
     which the R rate is subtracted.

   For limb 3: the couple along x (first U axis); a force through A3 along d3 x v (second U
   axis, reciprocal to the x axis at B3, to P and to the R joint at A3); the force along the
   limb (P, eq. 20); the couple along v gives the sum of the two v rates. No matrix is
   inverted; ``Y^T Delta J_i = I_4`` holds to rounding (a test checks it).
3. Actuation (eqs. 20-22): ``q_dot_i = $_i Delta V_p / ($_i Delta S_i^q)`` with ``$_i`` the unit
   force along limb i, so ``J_d = diag(1/($_i Delta S_i^q)) J_s^T Delta J_e`` (the paper's eq.
   22 writes ``J_s^T Delta J_i J_w^i``, the same product once ``J_i J_w^i = V_p``). The paper's
   eq. (23), ``J_w^i = (J_s^T Delta J_i)^-1 q_dot``, inverts a 3x4 matrix; what is meant, and what
   is computed, is ``theta_dot_i = J_i^+ J_e J_d^-1 q_dot``, whose matrix is the influence
   coefficients G of eqs. (24)-(25).
4. Centroid partial screws (eqs. 26-28): the twist of each body per unit rate. The transport in
   eq. (28), ``D(S) + theta(S) x r``, is the correct one (unlike eq. 5).
5. Accelerations (eqs. 29-36): body accelerations are time derivatives of twists referred to O,
   ``(omega_dot; a_O - omega x v_O)``; a joint screw's derivative is ``[V_{k-1}, S_k]`` (eq. 6),
   the sum of those terms along a limb is ``S_L`` (eq. 31), and the joint accelerations follow
   from ``J_i theta_ddot_i = A_p - S_L^i`` (eq. 32) with the same left inverse.
6. Wrenches (eqs. 38-41) on slider_1, link_1, slider_2, link_2, cylinder_3, piston_3 and the
   platform, and generalized forces by virtual work (eqs. 45-47), ``tau_j = -sum_b F_b . S_b^j``.
   The sums are formed per unit eta_dot (``tau_eta``) and mapped by ``tau = J_d^-T tau_eta``,
   which is eq. (47) with the partial screws per unit q_dot (``S_b^eta J_d^-1``). The crosses of
   the U joints are massless and left out.

Where the paper is ambiguous, the package conventions decide: the platform twist of eq. (11) is
replaced by that of :func:`pru_upr.kinematics.twist_jacobian`; the paper's "link 3" is
``cylinder_3`` (frame at B3, z along B3 -> A3, y along v) and the sliding block at A3 is
``piston_3`` (massless in the paper set, but supported).

Results: ``tau`` is conjugate to ``q`` (``tau . q_dot`` is the actuator power); ``tau1 > 0`` pushes
slider 1 toward +y, ``tau2 > 0`` pushes slider 2 toward -y, ``tau3 > 0`` extends limb 3.

Backends: :func:`inverse_dynamics` and :func:`reduced_inertia` take ``backend="auto"``
(default), ``"compiled"`` or ``"numpy"``. ``"compiled"`` runs the same steps, with the same
names, as one numba kernel per sample (:mod:`pru_upr.screw._kernel`, imported and compiled on
first use, cached on disk); ``"auto"`` uses it when numba imports and this module otherwise.
Input validation is the same code for both. The kernel flags each sample whose workspace
margins, actuator or passive limits, or cond(J_d) are at or near their limits (or whose result
is not finite); any flag sends the whole call through this module, which raises exactly the
errors it always raises (or, for a pose on the very edge, returns its own result). Both
backends agree to rounding (about 1e-15 relative). :func:`solve` and the other functions here
are numpy only.

Implementation notes: internally every array has the samples on its last axis ((6, 12, N) joint
screws, (3, 7, N) centroids ...), so that each numpy call runs over long contiguous rows; the
public functions take and return batch-first arrays. Internally the platform comes before
piston_3, so that a massless piston_3 (the paper's set) drops out by slicing; results are
returned in the order of :data:`BODIES`.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr import kinematics as K
from pru_upr import topology as T
from pru_upr._jitcache import announce_compile
from pru_upr.errors import InputError
from pru_upr.options import BACKENDS as OPTION_BACKENDS
from pru_upr.options import Backend, check_backend
from pru_upr.parameters import Geometry, Limits, Parameters
from pru_upr.screw.algebra import DELTA_INDEX, cross, twist_bracket
from pru_upr.screw.pose import PoseGeometry as _Geometry
from pru_upr.screw.pose import body_frames as _body_frames
from pru_upr.screw.pose import body_origins as _body_origins
from pru_upr.screw.pose import inertia_table as _inertia_table
from pru_upr.screw.pose import inertia_times as _inertia_times
from pru_upr.screw.pose import joint_screws as _joint_screws
from pru_upr.screw.pose import left_inverses as _left_inverses
from pru_upr.screw.pose import platform_screws as _platform_screws
from pru_upr.screw.pose import pose_geometry as _geometry

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Bodies that carry inertia, in the order of every (N, 7, ...) body array of this module.
BODIES: tuple[str, ...] = T.BODY_NAMES

#: Default Frobenius condition number of J_d beyond which a pose is refused as singular; the
#: limit used is ``params.limits.actuator_condition`` (:attr:`pru_upr.Limits.actuator_condition`).
ACTUATOR_CONDITION_LIMIT: float = K.ACTUATOR_CONDITION_LIMIT
#: Backends of :func:`inverse_dynamics` and :func:`reduced_inertia` (module docstring).
BACKENDS: tuple[str, ...] = OPTION_BACKENDS

# --- layout of the 12 tree joints (TREE_JOINT_NAMES order), from pru_upr.topology -------------
_EX, _EY, _EZ = np.eye(3)
#: Revolute joints, and the column of the (3, 7, N) point array [B1, B2, B3, A1, A2, A3, p]
#: holding a point of each one's axis.
_REVOLUTE = np.array(T.REVOLUTE_JOINTS)
_REVOLUTE_POINT = np.array(T.REVOLUTE_POINT)
#: Tree index of q1, q2, q3.
_ACTUATED = np.array(T.ACTUATED_INDICES)
# --- the dual basis of reciprocal wrenches (module docstring, step 2; topology.FORCE_JOINTS) --
_FORCE_JOINTS = np.array(T.FORCE_JOINTS)
_FORCE_POINT = np.array(T.FORCE_POINT)
# a couple along an axis measures the sum of that axis's rates: subtract the other joint's rate
_SUM_JOINT = np.array(T.SUM_JOINT)
_SUM_MINUS = np.array(T.SUM_MINUS)
# --- bodies -----------------------------------------------------------------------------------
_BODY_JOINT = np.array(T.BODY_JOINT)
#: Internal body order (topology.INTERNAL_BODY_ORDER); ``_PUBLIC`` restores that of :data:`BODIES`.
_INTERNAL = np.array(T.INTERNAL_BODY_ORDER)
_PUBLIC = np.argsort(_INTERNAL)
_BODY_IN_LIMB = np.array(T.BODY_IN_LIMB)
_BODY_ORIGIN = np.array(T.BODY_ORIGIN)
_SWAP = np.array(DELTA_INDEX)  # x[_SWAP] = Delta x


@dataclass(frozen=True)
class ScrewSolution:
    """Everything the screw-theory solver computes for a batch of N samples.

    Shapes are given for a batch; a single pose (3,) gives the same arrays without the N axis.
    Body arrays follow :data:`BODIES`; tree-joint arrays follow
    :data:`pru_upr.kinematics.TREE_JOINT_NAMES`. Twists, wrenches and screws are referred to
    the fixed-frame origin O unless said otherwise.

    Attributes:
        tau: (N, 3) actuator forces (N), conjugate to q (eq. 47).
        tau_eta: (N, 3) generalized forces conjugate to eta (N, N m, N m): ``J_d^T tau``.
        q: (N, 3) actuated coordinates (m).
        q_dot: (N, 3) actuator rates from the limb solves (m/s).
        q_ddot: (N, 3) actuator accelerations from the limb solves (m/s^2).
        actuator_jacobian: (N, 3, 3) J_d = dq/deta from reciprocal screws (eqs. 20-22).
        twist_jacobian: (N, 6, 3) J_e referred to O: platform twist at O per unit eta_dot.
        limb_jacobians: (N, 3, 6, 4) J_i, columns the joint screws of limb i (eqs. 17-18).
        limb_left_inverses: (N, 3, 4, 6) rows ``Y_k^T Delta / (Y_k Delta S_k)``: joint rates of
            limb i are ``limb_left_inverses[:, i] @ V_p`` (eq. 19).
        actuation_wrenches: (N, 3, 6) unit wrenches $_i along each limb through A_i (eq. 20).
        joint_rates: (N, 12) tree joint rates (eq. 19).
        joint_accelerations: (N, 12) tree joint accelerations (eq. 32).
        influence: (N, 3, 4, 3) G: limb-i joint rates per unit q_dot (eqs. 24-25).
        platform_twist: (N, 6) platform twist referred to O (eq. 16).
        platform_acceleration: (N, 6) platform acceleration referred to O (eq. 29).
        body_twists: (N, 7, 6) twists of the bodies.
        body_accelerations: (N, 7, 6) accelerations ``(omega_dot; a_O - omega x v_O)`` (eq. 29).
        centroids: (N, 7, 3) centroid positions (m).
        centroid_partial_screws: (N, 7, 6, 3) body twist per unit q_dot_j referred to the
            body's centroid (eq. 28): columns ``(omega^j; v_c^j)``.
        body_wrenches: (N, 7, 6) total wrench on each body, eq. (41), referred to O.
    """

    tau: Array
    tau_eta: Array
    q: Array
    q_dot: Array
    q_ddot: Array
    actuator_jacobian: Array
    twist_jacobian: Array
    limb_jacobians: Array
    limb_left_inverses: Array
    actuation_wrenches: Array
    joint_rates: Array
    joint_accelerations: Array
    influence: Array
    platform_twist: Array
    platform_acceleration: Array
    body_twists: Array
    body_accelerations: Array
    centroids: Array
    centroid_partial_screws: Array
    body_wrenches: Array


# ---------------------------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------------------------
def _rows(x: ArrayLike, n: int, name: str, width: int = 3) -> Array:
    """Validate (width,) or (n, width); return it batch-first, (1, width) or (n, width)."""
    a, _ = K.as_batch(x, name, width)
    if a.shape[0] != n and a.shape[0] != 1:
        raise InputError(f"{name} has {a.shape[0]} samples but eta has {n}", name=name, shape=a.shape)
    return a


def _matching(x: ArrayLike, n: int, name: str, width: int = 3) -> Array:
    """Validate (width,) or (n, width) and return it samples-last, (width, n)."""
    a = _rows(x, n, name, width)
    if a.shape[0] != n:
        return np.broadcast_to(a.T, (width, n))
    return a.T


def _batch_first(a: Array, single: bool) -> Array:
    """Samples-last (..., N) -> batch-first (N, ...), dropping N for a single pose."""
    b = np.moveaxis(a, -1, 0)
    return b[0] if single else b


def _inverse3(M: Array) -> tuple[Array, Array, Array]:
    """Inverse (3, 3, N), determinant (N,) and Frobenius condition number (N,) of (3, 3, N) matrices.

    :func:`pru_upr.kinematics.inverse_and_condition` on the samples-last layout: the one
    definition of cond(J_d) both solvers use.
    """
    inv, det, cond = K.inverse_and_condition(M.transpose(2, 0, 1))
    return inv.transpose(1, 2, 0), det, cond


def _check_actuator(Jd: Array, eta: Array, params: Parameters) -> Array:
    """J_d^-1 (3, 3, N), raising SingularityError at the first refused sample.

    Refused: cond(J_d) above ``params.limits.actuator_condition``, or a sample off the paper's
    assembly mode (:func:`pru_upr.kinematics.actuator_singularity`).
    """
    inv, det, cond = _inverse3(Jd)
    mode = K.paper_assembly_mode(params.geometry)
    err = K.actuator_singularity(eta, cond, params.limits.actuator_condition, det, mode)
    if err is not None:
        raise err
    return inv


@dataclass(frozen=True)
class _Velocity:
    geo: _Geometry
    Je: Array  # (6, 3, N) platform twist (omega; v_o) per unit eta_dot, v_o at o
    S: Array  # (6, 12, N) joint screws
    Sb: Array  # (6, 6, N) screws of the joints whose children are the limb bodies
    L: Array  # (6, 12, N) left-inverse rows, Delta applied
    JeO: Array  # (6, 3, N)
    H: Array  # (12, 3, N) joint rates per unit eta_dot
    Pb: Array  # (6, 7, 3, N) body partial screws per unit eta_dot, at O, internal body order
    Jd_inv: Array  # (3, 3, N)


def _velocity_level(params: Parameters, e: Array, enforce_limits: bool) -> _Velocity:
    """Screws, left inverses, J_d and the partial screws (eqs. 13, 17-28), samples last."""
    geo = _geometry(params, e, enforce_limits)
    S = _joint_screws(geo)
    L = _left_inverses(geo, S)
    Je = np.ascontiguousarray(K.twist_jacobian(e).transpose(1, 2, 0))
    if geo.dp is not None:  # a built robot: v_o = dp/dt carries the parasitic x and y
        Je[3:] = geo.dp
    JeO = _platform_screws(geo, Je)
    H = np.einsum("ikn,ijn->kjn", L, JeO)
    Jd_inv = _check_actuator(H[_ACTUATED], e, params)  # J_d: rows of H for q1, q2, q3 (eqs. 21-22)
    # partial screws (eqs. 26-28), internal body order: each limb body moves with the joints
    # before it in its limb; the platform with J_e
    Sb = S[:, _BODY_JOINT]  # the joint whose child is each limb body
    Pb = np.empty((6, 7, 3, e.shape[0]))
    Pb[:, [0, 1, 2, 3, 4, 6]] = Sb[:, :, None] * H[None, _BODY_JOINT]
    Pb[:, 1] += Pb[:, 0]  # link_1 = slider_1 + link_1_joint
    Pb[:, 3] += Pb[:, 2]  # link_2 = slider_2 + link_2_joint
    Pb[:, 4] += S[:, 8, None] * H[None, 8]  # cylinder_3 = u_3a + u_3b
    Pb[:, 6] += Pb[:, 4]  # piston_3 = cylinder_3 + piston_3_joint
    Pb[:, 5] = JeO
    return _Velocity(geo=geo, Je=Je, S=S, Sb=Sb, L=L, JeO=JeO, H=H, Pb=Pb, Jd_inv=Jd_inv)


# ---------------------------------------------------------------------------------------------
# The compiled backend (pru_upr.screw._kernel, numba), loaded on first use
# ---------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def _load_kernel() -> tuple[ModuleType | None, str]:
    """The compiled kernel module and "", or None and why it cannot be imported."""
    try:
        from pru_upr.screw import _kernel
    except (ImportError, OSError) as exc:  # numba missing, or its LLVM cannot load
        logger.info("compiled screw backend unavailable, using numpy: %s", exc)
        return None, f"{type(exc).__name__}: {exc}"
    return _kernel, ""


#: Seconds numba takes to compile the kernel's entry points on their first call after an install:
#: the CPU time ``bench/first_run.py`` printed (13.4 s, 3.7 s), what the call takes on an idle
#: machine; the one-time message says it.
KERNEL_COMPILE_SECONDS = {"inverse dynamics": 13.0, "inertia": 4.0}


def _kernel_for(backend: Backend | str, params: Parameters | None = None) -> ModuleType | None:
    """The kernel module for ``backend``, or None for the numpy path.

    A parameter set with build errors always takes the numpy path: the kernel holds the ideal
    robot's closed form (eq. 8) only, and must not answer for a built one.

    Raises:
        InputError: Unknown backend, or "compiled" without a working numba.
    """
    if check_backend(backend) == "numpy":
        return None
    kernel, why = _load_kernel()
    if kernel is None and backend == "compiled":
        raise InputError(f"backend 'compiled' needs numba, which cannot be imported ({why})", name="backend")
    if params is not None and not params.geometry.is_ideal:
        logger.debug("parameter set %r has build errors: the numpy screw path answers", params.name)
        return None
    return kernel


def _kernel_constants(params: Parameters) -> Array:
    """The kernel's constants vector (read-only, cached): see :func:`_kernel_constants_of`."""
    return _kernel_constants_of(params.geometry, params.gravity, params.limits.actuator_condition)


@functools.lru_cache(maxsize=64)
def _kernel_constants_of(geometry: Geometry, gravity: tuple[float, float, float], limit: float) -> Array:
    """l1 l2 a1 a2 a3 b3 H, gravity, the cond(J_d) limit and the paper's sign of det J_d (read-only)."""
    g = geometry
    if not g.is_ideal:
        raise InputError(
            f"the compiled screw kernel models the ideal robot only, and this geometry has build errors "
            f"({g.errors!r:.120}); use backend='numpy' (the numpy path handles built robots)",
            name="backend",
        )
    mode = K.paper_assembly_mode(g)
    k = np.array([g.l1, g.l2, g.a1, g.a2, g.a3, g.b3, g.H, *gravity, limit, mode], dtype=np.float64)
    k.setflags(write=False)
    return k


def _kernel_limits(limits: Limits | None) -> tuple[Array, Array, bool]:
    """(12,) lower and upper limits of the tree joints (-inf / inf where free), and whether any is passive."""
    if limits is None:
        return _kernel_limits_of(None)
    return _kernel_limits_of((limits.actuator_lower, limits.actuator_upper, tuple(sorted(limits.passive.items()))))


@functools.lru_cache(maxsize=64)
def _kernel_limits_of(key: tuple | None) -> tuple[Array, Array, bool]:
    lo, hi = np.full(12, -np.inf), np.full(12, np.inf)
    passive: tuple = ()
    if key is not None:
        lower, upper, passive = key
        lo[_ACTUATED], hi[_ACTUATED] = lower, upper
        for name, (a, b) in passive:
            j = T.TREE_JOINT_NAMES.index(name)
            lo[j], hi[j] = a, b
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi, bool(passive)


#: The kernel tables of the last few parameter sets, by identity: a parameter set is frozen, so
#: its tables never change, and looking them up by identity costs no hashing of the whole set
#: (which was a tenth of a one-sample call). Holding the set keeps its id from being reused.
_TABLES: dict[tuple[int, bool], tuple[Parameters, tuple]] = {}


def _kernel_tables(params: Parameters, enforce_limits: bool) -> tuple:
    """(mass, com, moments, nb, lower, upper, has_passive, constants) for the kernel, cached."""
    key = (id(params), enforce_limits)
    hit = _TABLES.get(key)
    if hit is not None and hit[0] is params:
        return hit[1]
    mass, com, moments, nb = _inertia_table(params)
    lo, hi, has_passive = _kernel_limits(params.limits if enforce_limits else None)
    tables = (mass, com, moments, nb, lo, hi, has_passive, _kernel_constants(params))
    if len(_TABLES) >= 16:
        _TABLES.clear()
    _TABLES[key] = (params, tables)
    return tables


def _compiled_tau(
    kernel: ModuleType,
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None,
    enforce_limits: bool,
    motion: Array | None = None,
) -> Array | None:
    """Actuator forces from the compiled kernel, or None when the numpy path must decide (module docstring).

    ``motion`` (N, 9), when given, gets q, q_dot and q_ddot of every sample (see ``tau_batch``).

    Raises:
        InputError: Bad eta, eta_dot or eta_ddot (the same checks, in the same order, as
            :func:`_solve`).
    """
    e, single = K.as_batch(eta, "eta")
    n = e.shape[0]
    ed = _rows(eta_dot, n, "eta_dot")
    edd = _rows(eta_ddot, n, "eta_ddot")
    wr = None
    if wrench is not None:
        try:
            wr = _rows(wrench, n, "wrench", width=6)
        except InputError:
            return None  # the numpy path raises it, after the checks that come first there
    mass, com, moments, nb, lo, hi, has_passive, k = _kernel_tables(params, enforce_limits)
    announce_compile("the screw solver's kernel", KERNEL_COMPILE_SECONDS["inverse dynamics"], kernel.tau_range)
    tau, flags = kernel.tau_batch(e, ed, edd, wr, k, mass, com, moments, nb, lo, hi, has_passive, motion)
    if (flags[0] != 0) if n == 1 else flags.any():
        logger.debug("compiled screw backend flagged %d of %d samples; numpy decides", np.count_nonzero(flags), n)
        return None
    return tau[0] if single else tau


# ---------------------------------------------------------------------------------------------
# The solver
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Motion:
    vel: _Velocity
    rates: Array  # (12, N) tree joint rates (eq. 19)
    accs: Array  # (12, N) tree joint accelerations (eq. 32)
    V_O: Array  # (6, N) platform twist at O
    A_O: Array  # (6, N) platform acceleration at O (eq. 29)
    TA: Array  # (6, 2, 7, N) body twists [:, 0] and accelerations [:, 1] at O, internal body order


def _motion(params: Parameters, e: Array, ed: Array, edd: Array, enforce_limits: bool) -> _Motion:
    """Joint rates and accelerations, body twists and accelerations at O (eqs. 15-19, 29-32), samples last.

    Args:
        params: The parameter set.
        e: (N, 3) poses.
        ed: (3, N) rates (samples last).
        edd: (3, N) accelerations (samples last).
        enforce_limits: As :func:`solve`.
    """
    n = e.shape[0]
    vel = _velocity_level(params, e, enforce_limits)
    geo, S, L, H = vel.geo, vel.S, vel.L, vel.H

    # joint rates (eq. 19); platform twist and acceleration, at o from the kinematics, then at O:
    # V_O = (w; v_o + p x w) (eq. 16) and A_O = d/dt V_O = (w_dot; a_o + p x w_dot + v_o x w) (eq. 29)
    rates = np.einsum("kjn,jn->kn", H, ed)
    Je = vel.Je
    Jed = K.twist_jacobian_dot(e, ed.T, params.geometry).transpose(1, 2, 0)
    Vo = np.einsum("ijn,jn->in", Je, ed)
    A_O = np.einsum("ijn,jn->in", Je, edd) + np.einsum("ijn,jn->in", Jed, ed)
    left, right = np.empty((3, 3, n)), np.empty((3, 3, n))
    left[:, 0], left[:, 1], left[:, 2] = geo.p, Vo[3:], geo.p
    right[:, 0], right[:, 1], right[:, 2] = A_O[:3], Vo[:3], Vo[:3]
    px = cross(left, right, axis=0)  # p x w_dot, v_o x w, p x w
    A_O[3:] += px[:, 0] + px[:, 1]
    V_O = np.concatenate([Vo[:3], Vo[3:] + px[:, 2]])

    # running twists along each limb after its joints 1-3 (eqs. 15-17), which carry joints 2-4
    Sr = (S * rates).reshape(6, 3, 4, n)
    Vl = np.empty((6, 3, 3, n))
    Vl[:, :, 0] = Sr[:, :, 0]
    np.add(Vl[:, :, 0], Sr[:, :, 1], out=Vl[:, :, 1])
    np.add(Vl[:, :, 1], Sr[:, :, 2], out=Vl[:, :, 2])
    # Lie-bracket terms [V_{k-1}, S_k theta_dot_k] (eqs. 29-31), S_L, joint accelerations (eq. 32)
    Bk = twist_bracket(Vl, Sr[:, :, 1:], axis=0)
    S_L = Bk.sum(axis=2)
    accs = np.einsum("ilkn,iln->lkn", L.reshape(6, 3, 4, n), A_O[:, None] - S_L).reshape(12, n)

    # body motion, internal order: TA[:, 0] twists, TA[:, 1] accelerations (eq. 29), at O
    TA = np.empty((6, 2, 7, n))
    Vb, Ab = TA[:, 0], TA[:, 1]
    Vb[:, :5] = Vl.reshape(6, 9, n)[:, _BODY_IN_LIMB]
    Vb[:, 5] = V_O
    Vb[:, 6] = Vl[:, 2, 2]
    Ab[:, [0, 1, 2, 3, 4, 6]] = vel.Sb * accs[_BODY_JOINT]
    Ab[:, 1] += Ab[:, 0] + Bk[:, 0, 0]
    Ab[:, 3] += Ab[:, 2] + Bk[:, 1, 0]
    Ab[:, 4] += S[:, 8] * accs[8] + Bk[:, 2, 0]
    Ab[:, 6] += Ab[:, 4] + Bk[:, 2, 1]
    Ab[:, 5] = A_O
    return _Motion(vel=vel, rates=rates, accs=accs, V_O=V_O, A_O=A_O, TA=TA)


def _solve(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None,
    full: bool,
    enforce_limits: bool,
) -> tuple[dict[str, Array], bool]:
    e, single = K.as_batch(eta, "eta")
    n = e.shape[0]
    ed = _matching(eta_dot, n, "eta_dot")
    edd = _matching(eta_ddot, n, "eta_ddot")
    mo = _motion(params, e, ed, edd, enforce_limits)
    vel, rates, accs, V_O, A_O, TA = mo.vel, mo.rates, mo.accs, mo.V_O, mo.A_O, mo.TA
    geo, S, L, JeO, H, Pb = vel.geo, vel.S, vel.L, vel.JeO, vel.H, vel.Pb
    Vb, Ab = TA[:, 0], TA[:, 1]

    # wrenches (eqs. 38-41) of the bodies that carry inertia, at the centroids, then at O
    mass, com, moments, nb = _inertia_table(params)
    Rb, c = _body_frames(geo, com)
    mass, moments, Rb, c, TAm = mass[:nb], moments[:nb], Rb[:, :, :nb], c[:, :nb], TA[:, :, :nb]
    W2 = TAm[:3]  # (3, 2, nb, N): omega, omega_dot
    wc = cross(W2, c[:, None], axis=0)  # omega x c, omega_dot x c
    v_c = TAm[3:, 0] + wc[:, 0]
    Iw = _inertia_times(Rb, moments, W2)
    right = np.empty((3, 2, nb, n))
    right[:, 0], right[:, 1] = v_c, Iw[:, 0]
    wx = cross(W2[:, :1], right, axis=0)  # omega x v_c, omega x I omega
    F = np.empty((6, 7, n))
    F[:, nb:] = 0.0
    Fm = F[:, :nb]
    np.subtract(np.asarray(params.gravity)[:, None, None], TAm[3:, 1] + wc[:, 1] + wx[:, 0], out=Fm[:3])
    Fm[:3] *= mass[:, None]  # m (g - a_c)
    np.subtract(cross(c, Fm[:3], axis=0), Iw[:, 1] + wx[:, 1], out=Fm[3:])  # c x f - I w_dot - w x I w
    if wrench is not None:
        We = _matching(wrench, n, "wrench", width=6)
        tool = (
            geo.p + params.geometry.H * geo.R[:, 2]
            if geo.tree is None
            else K.tool_point(params.geometry, e).T  # the built robot's tool point
        )
        F[:3, 5] += We[:3]
        F[3:, 5] += We[3:] + cross(tool, We[:3], axis=0)

    # virtual work (eqs. 45-47)
    nw = 7 if wrench is not None else nb
    tau_eta = -np.einsum("ibn,ibjn->jn", F[_SWAP, :nw], Pb[:, :nw])
    tau = np.einsum("jin,jn->in", vel.Jd_inv, tau_eta)
    out: dict[str, Array] = {"tau": tau}
    if full:
        G = np.einsum("kjn,jin->kin", H, vel.Jd_inv).reshape(3, 4, 3, n)  # eq. 25
        c_all = _body_frames(geo, com)[1]
        Pq = np.einsum("ibjn,jkn->ibkn", Pb, vel.Jd_inv)  # per unit q_dot, at O
        Pc = np.concatenate([Pq[:3], Pq[3:] + cross(Pq[:3], c_all[:, :, None], axis=0)])  # at centroids (eq. 28)
        out.update(
            tau_eta=tau_eta,
            q=geo.q,
            q_dot=rates[_ACTUATED],
            q_ddot=accs[_ACTUATED],
            actuator_jacobian=H[_ACTUATED],
            twist_jacobian=JeO,
            limb_jacobians=S.reshape(6, 3, 4, n).transpose(1, 0, 2, 3),
            limb_left_inverses=L.reshape(6, 3, 4, n).transpose(1, 2, 0, 3),
            actuation_wrenches=np.concatenate([geo.d, cross(geo.points[:, 3:6], geo.d, axis=0)]).transpose(1, 0, 2),
            joint_rates=rates,
            joint_accelerations=accs,
            influence=G,
            platform_twist=V_O,
            platform_acceleration=A_O,
            body_twists=Vb[:, _PUBLIC].transpose(1, 0, 2),
            body_accelerations=Ab[:, _PUBLIC].transpose(1, 0, 2),
            centroids=c_all[:, _PUBLIC].transpose(1, 0, 2),
            centroid_partial_screws=Pc[:, _PUBLIC].transpose(1, 0, 2, 3),
            body_wrenches=F[:, _PUBLIC].transpose(1, 0, 2),
        )
    return out, single


def _finite_solve(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None,
    full: bool,
    enforce_limits: bool,
) -> tuple[dict[str, Array], bool]:
    """:func:`_solve`, raising InputError instead of returning forces that overflowed."""
    with np.errstate(over="ignore", invalid="ignore"):
        out, single = _solve(params, eta, eta_dot, eta_ddot, wrench, full, enforce_limits)
    tau = out["tau"].T
    if not np.isfinite(tau).all():
        inputs = {"eta_dot": np.atleast_2d(np.asarray(eta_dot, float)),
                  "eta_ddot": np.atleast_2d(np.asarray(eta_ddot, float))}  # fmt: skip
        if wrench is not None:
            inputs["wrench"] = np.atleast_2d(np.asarray(wrench, float))
        K.require_finite(tau, "actuator forces", inputs)
    return out, single


def solve(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None = None,
    *,
    enforce_limits: bool = True,
) -> ScrewSolution:
    """Inverse dynamics with every intermediate result (see :class:`ScrewSolution`).

    Args:
        params: The robot's parameter set.
        eta: (3,) or (N, 3) poses (z, alpha, beta) in m, rad.
        eta_dot: Rates, same shape (or (3,) broadcast to N).
        eta_ddot: Accelerations, same shape.
        wrench: Optional (6,) or (N, 6) load the environment applies to the platform at the
            tool point o': force f (N) then moment m (N m), both in the fixed frame.
        enforce_limits: Check the actuator (and passive) limits of ``params.limits``.

    Raises:
        InputError: Bad shapes or non-finite values.
        WorkspaceError: A pose is out of reach (or outside the limits).
        SingularityError: J_d is singular at some sample.
    """
    out, single = _finite_solve(params, eta, eta_dot, eta_ddot, wrench, True, enforce_limits)
    return ScrewSolution(**{k: _batch_first(v, single) for k, v in out.items()})


def inverse_dynamics(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None = None,
    *,
    enforce_limits: bool = True,
    backend: Backend = "auto",
) -> Array:
    """Actuator forces tau (N, 3) or (3,) (N) by screw theory and virtual work (eq. 47).

    ``tau . q_dot`` is the power the actuators deliver. Arguments and errors as :func:`solve`;
    ``backend`` is "auto", "compiled" or "numpy" (module docstring). The errors do not depend
    on the backend.

    Raises:
        InputError: Also for an unknown backend, or "compiled" when numba cannot be imported.
    """
    kernel = _kernel_for(backend, params)
    if kernel is not None:
        tau = _compiled_tau(kernel, params, eta, eta_dot, eta_ddot, wrench, enforce_limits)
        if tau is not None:
            return tau
    out, single = _finite_solve(params, eta, eta_dot, eta_ddot, wrench, False, enforce_limits)
    return _batch_first(out["tau"], single)


def inverse_dynamics_and_motion(
    params: Parameters,
    eta: ArrayLike,
    eta_dot: ArrayLike,
    eta_ddot: ArrayLike,
    wrench: ArrayLike | None = None,
    *,
    backend: Backend = "auto",
) -> tuple[Array, Array, Array, Array]:
    """:func:`inverse_dynamics` (N, 3) and the actuator motion q, q_dot, q_ddot (N, 3 each) of a batch.

    The compiled backend gives the motion from the same pass (the kernel's geometry, joint
    rates and accelerations); otherwise it comes from
    :func:`pru_upr.kinematics.actuator_motion`. They agree to rounding. Raises as
    :func:`inverse_dynamics`.
    """
    kernel = _kernel_for(backend, params)
    if kernel is not None:
        n = K.as_batch(eta, "eta")[0].shape[0]
        motion = np.empty((n, 9))
        tau = _compiled_tau(kernel, params, eta, eta_dot, eta_ddot, wrench, True, motion)
        if tau is not None:
            return tau.reshape(n, 3), motion[:, :3], motion[:, 3:6], motion[:, 6:]
    tau = inverse_dynamics(params, eta, eta_dot, eta_ddot, wrench, backend="numpy")
    q, qd, qdd = K.actuator_motion(params.geometry, eta, eta_dot, eta_ddot, check=False)
    n = q.reshape(-1, 3).shape[0]
    return tau.reshape(n, 3), q.reshape(n, 3), qd.reshape(n, 3), qdd.reshape(n, 3)


def reduced_inertia(
    params: Parameters, eta: ArrayLike, *, enforce_limits: bool = True, backend: Backend = "auto"
) -> Array:
    """Reduced inertia matrix M_eta (N, 3, 3) or (3, 3): ``tau_eta = M_eta eta_ddot + ...``.

    ``M_eta = sum_b m_b V_b^T V_b + Omega_b^T I_b Omega_b``, with ``Omega_b`` and ``V_b`` (3x3)
    the angular and centroid-velocity parts of body b's partial screws per unit eta_dot
    (eqs. 26-28). It equals the generalized force of unit accelerations at zero rates and no
    gravity (a test checks that against :func:`solve`). Units by block: kg, kg m, kg m^2.
    ``J_d^-T M_eta J_d^-1`` is the actuator-space inertia. Raises as :func:`solve`;
    ``backend`` as :func:`inverse_dynamics`.
    """
    kernel = _kernel_for(backend, params)
    e, single = K.as_batch(eta, "eta")
    if kernel is not None:
        mass, com, moments, _ = _inertia_table(params)
        lo, hi, has_passive = _kernel_limits(params.limits if enforce_limits else None)
        k = _kernel_constants(params)
        announce_compile("the screw solver's inertia kernel", KERNEL_COMPILE_SECONDS["inertia"], kernel.inertia_range)
        M, flags = kernel.inertia_batch(e, k, mass, com, moments, lo, hi, has_passive)
        if not flags.any():
            return M[0] if single else M
        logger.debug("compiled screw backend flagged %d of %d poses; numpy decides", np.count_nonzero(flags), len(e))
    vel = _velocity_level(params, e, enforce_limits)
    mass, com, moments, _ = _inertia_table(params)
    Rb, c = _body_frames(vel.geo, com)
    Om = vel.Pb[:3]  # (3, 7, 3 eta, N)
    Vc = vel.Pb[3:] + cross(Om, c[:, :, None], axis=0)
    IOm = _inertia_times(Rb, moments, Om.transpose(0, 2, 1, 3)).transpose(0, 2, 1, 3)
    M = np.einsum("b,ibjn,ibkn->jkn", mass, Vc, Vc) + np.einsum("ibjn,ibkn->jkn", Om, IOm)
    return _batch_first(M, single)


def actuator_jacobian(params: Parameters, eta: ArrayLike, *, enforce_limits: bool = False) -> Array:
    """J_d = dq/deta (N, 3, 3) or (3, 3) from the reciprocal actuation screws (eqs. 20-22).

    Row i is ``$_i^T Delta J_e / ($_i^T Delta S_i^q)``, ``$_i`` the unit force along limb i
    through A_i and ``S_i^q`` the screw of its actuated prismatic joint.
    """
    e, single = K.as_batch(eta, "eta")
    return _batch_first(_velocity_level(params, e, enforce_limits).H[_ACTUATED], single)


def body_poses(params: Parameters, eta: ArrayLike, *, enforce_limits: bool = False) -> tuple[Array, Array]:
    """Body orientations (N, 7, 3, 3) (columns the body axes) and centroids (N, 7, 3) (:data:`BODIES`)."""
    e, single = K.as_batch(eta, "eta")
    Rb, c = _body_frames(_geometry(params, e, enforce_limits), _inertia_table(params)[1])
    Rb, c = Rb[:, :, _PUBLIC], c[:, _PUBLIC]
    return _batch_first(Rb.transpose(2, 0, 1, 3), single), _batch_first(c.transpose(1, 0, 2), single)


def mechanical_energy(
    params: Parameters, eta: ArrayLike, eta_dot: ArrayLike, *, enforce_limits: bool = False
) -> tuple[Array, Array]:
    """Kinetic and potential energy of each body, (N, 7) each or (7,) (J), from the body twists.

    ``T_b = 1/2 m |v_c|^2 + 1/2 omega . I omega`` and ``U_b = -m g . c``.
    """
    e, single = K.as_batch(eta, "eta")
    ed = _matching(eta_dot, e.shape[0], "eta_dot")
    vel = _velocity_level(params, e, enforce_limits)
    V = np.einsum("ibjn,jn->ibn", vel.Pb, ed)
    mass, com, moments, _ = _inertia_table(params)
    Rb, c = _body_frames(vel.geo, com)
    w = V[:3]
    vc = V[3:] + cross(w, c, axis=0)
    Iw = _inertia_times(Rb, moments, w)
    T = 0.5 * (mass[:, None] * np.einsum("ibn,ibn->bn", vc, vc) + np.einsum("ibn,ibn->bn", w, Iw))
    U = -mass[:, None] * np.einsum("ibn,i->bn", c, np.asarray(params.gravity))
    return _batch_first(T[_PUBLIC], single), _batch_first(U[_PUBLIC], single)


# ---------------------------------------------------------------------------------------------
# Body motion for regressors (identification): public, batch-first, BODIES order
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BodyMotion:
    """What a regressor linear in the inertias needs at N poses; batch-first, :data:`BODIES` order.

    Attributes:
        axes: (N, 7, 3, 3) body orientations, columns the body axes.
        origin: (N, 7, 3) body frame origins (m), in the fixed frame.
        twist: (N, 7, 6) body twists (omega; v at O, the fixed origin).
        acceleration: (N, 7, 6) their time derivatives (omega_dot; a at O), gravity not included.
        partial: (N, 7, 3, 6) partial screws of each body per unit eta_dot_j, at O.
        jd_inverse: (N, 3, 3) the inverse of J_d = dq/deta.
        q_dot: (N, 3) actuator rates (m/s).
        q_ddot: (N, 3) actuator accelerations (m/s^2).
    """

    axes: Array
    origin: Array
    twist: Array
    acceleration: Array
    partial: Array
    jd_inverse: Array
    q_dot: Array
    q_ddot: Array


def body_motion(
    params: Parameters, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike, *, enforce_limits: bool = True
) -> BodyMotion:
    """Body frames, twists, accelerations and partial screws of a motion (eqs. 13-32), batch-first.

    Only the geometry and limits of ``params`` are used (nothing here depends on the inertias).

    Args:
        params: The parameter set.
        eta: (N, 3) or (3,) poses (m, rad).
        eta_dot: Their rates, same shape (or (3,), broadcast).
        eta_ddot: Their accelerations.
        enforce_limits: Check the actuator and passive-joint limits.

    Raises:
        InputError: Bad shapes or non-finite values.
        WorkspaceError: A pose out of reach (or outside the limits).
        SingularityError: J_d singular at a sample.
    """
    e, _ = K.as_batch(eta, "eta")
    n = e.shape[0]
    mo = _motion(params, e, _matching(eta_dot, n, "eta_dot"), _matching(eta_ddot, n, "eta_ddot"), enforce_limits)
    Rb, _ = _body_frames(mo.vel.geo, np.zeros((7, 3)))
    origin = _body_origins(mo.vel.geo)  # a built robot's slider origins included
    TA = mo.TA[:, :, _PUBLIC]
    return BodyMotion(
        axes=np.ascontiguousarray(Rb[:, :, _PUBLIC].transpose(3, 2, 0, 1)),
        origin=np.ascontiguousarray(origin[:, _PUBLIC].transpose(2, 1, 0)),
        twist=np.ascontiguousarray(TA[:, 0].transpose(2, 1, 0)),
        acceleration=np.ascontiguousarray(TA[:, 1].transpose(2, 1, 0)),
        partial=np.ascontiguousarray(mo.vel.Pb[:, _PUBLIC].transpose(3, 1, 2, 0)),
        jd_inverse=np.ascontiguousarray(mo.vel.Jd_inv.transpose(2, 0, 1)),
        q_dot=np.ascontiguousarray(mo.rates[_ACTUATED].T),
        q_ddot=np.ascontiguousarray(mo.accs[_ACTUATED].T),
    )


# Public names of the kernel plumbing that :mod:`pru_upr.screw.forward` shares with this solver.
kernel_for = _kernel_for
kernel_constants = _kernel_constants
kernel_limits = _kernel_limits
check_rows = _rows
