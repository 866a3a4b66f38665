"""Forward dynamics of the closed chain: ``pinocchio.constraintDynamics`` integrated by RK4.

:class:`Integrator` works through the public interface of
:class:`~pru_upr.pinocchio.model.ClosedLoopModel` and the functions of
:mod:`pru_upr.pinocchio.closures` only. :meth:`ClosedLoopModel.simulate
<pru_upr.pinocchio.model.ClosedLoopModel.simulate>` checks the inputs and runs it.

Massless bodies. The U-joint crosses and ``end_i`` carry no inertia, so the tree mass matrix
is singular (rank 8 in the paper set) and ``constraintDynamics`` returns NaN on it. Forward
dynamics therefore runs on a copy of the tree (:func:`simulation_model`) in which a share
:data:`END_INERTIA_SHARE` of the platform's spatial inertia is moved onto each ``end_i``.
Because the welds hold ``end_i`` rigidly on the platform, the closed chain has exactly the same
inertia and gravity load: the motion and the actuator forces are unchanged (only the split of
the internal weld reactions would change, and those are computed on the original model). No
armature is added.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pru_upr import budget, topology
from pru_upr import kinematics as kin
from pru_upr.errors import InputError, ParameterError
from pru_upr.pinocchio import closures
from pru_upr.results import Simulation

if TYPE_CHECKING:
    from pru_upr.pinocchio.model import ClosedLoopModel

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: Share of the platform's spatial inertia moved onto each ``end_i`` for forward dynamics.
END_INERTIA_SHARE = topology.END_INERTIA_SHARE


def _readonly(*arrays: NDArray[Any]) -> None:
    """Mark arrays read-only."""
    for a in arrays:
        a.setflags(write=False)


#: Most RK4 steps one ``simulate`` call accepts by default (1000 s at 1 ms).
MAX_SIMULATION_STEPS = 1_000_000
#: Cost of one RK4 step (tree state, forces, residuals and the derived arrays; measured with
#: tracemalloc: about 660 bytes; about 0.7 ms a step on the README's machine: four
#: constrained-dynamics solves): the estimate a refused simulation reports.
STEP_COST = budget.Cost("RK4 step", bytes_per_item=700.0, seconds_per_item=7e-4)


def check_budget(duration: float, dt: float, max_steps: int) -> int:
    """Number of RK4 steps, or BudgetError (with the estimate) when above ``max_steps``."""
    steps = duration / dt
    budget.check(
        f"simulate(duration={duration:g} s, dt={dt:g} s)", steps, STEP_COST, max_steps, "max_steps",
        "simulate a shorter span (open-loop runs diverge within ~0.5 s anyway)", name="duration",
    )  # fmt: skip
    return math.ceil(steps - 1e-9)


def simulation_model(owner: ClosedLoopModel) -> pin.Model:
    """The tree used for forward dynamics: the platform's inertia shared onto ``end_i``.

    A share :data:`END_INERTIA_SHARE` of the platform body's spatial inertia is moved onto
    the parent joint of each weld's frame 1 (``end_1``, ``end_2``), expressed there through
    the weld placement; the platform keeps the rest. Mass, centroid and rotational
    inertia of the rigid platform-plus-ends are unchanged whenever the welds hold, so the
    closed chain's dynamics are exactly those of :attr:`model`; the tree mass matrix
    becomes positive definite.

    Raises:
        ParameterError: The platform is massless, so there is nothing to share and the
            tree mass matrix stays singular.
    """
    m = owner.model.copy()
    j2 = {cm.joint2_id for cm in owner.constraint_models}
    if len(j2) != 1:
        raise ParameterError("the welds must all close onto one body (the platform)", field="welds")
    jp = j2.pop()
    Ip = owner.model.inertias[jp]
    if Ip.mass <= 0.0:
        raise ParameterError(
            "the platform is massless: the tree mass matrix is singular and constraintDynamics "
            "cannot run; give the platform a mass",
            field="bodies.platform.mass",
            value=Ip.mass,
        )
    f = END_INERTIA_SHARE
    share = pin.Inertia(f * Ip.mass, Ip.lever, f * Ip.inertia)
    for cm in owner.constraint_models:
        X = cm.joint1_placement * cm.joint2_placement.inverse()  # joint2 frame seen from joint1
        m.inertias[cm.joint1_id] = m.inertias[cm.joint1_id] + X.act(share)
    keep = 1.0 - f * len(owner.constraint_models)
    m.inertias[jp] = pin.Inertia(keep * Ip.mass, Ip.lever, keep * Ip.inertia)
    return m


def check_settings(
    duration: float, dt: float, mu: float, iterations: int, baumgarte: tuple[float, float]
) -> None:
    """Check the settings of :meth:`~pru_upr.pinocchio.model.ClosedLoopModel.simulate`.

    Raises:
        InputError: A setting is not a number or is out of its range (naming it and the range).
    """
    for name, value in (("duration", duration), ("dt", dt), ("mu", mu), ("iterations", iterations)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise InputError(f"{name} must be a number, got {value!r}", name=name)
    try:
        kp, kd = (float(x) for x in baumgarte)
    except (TypeError, ValueError) as exc:
        raise InputError(f"baumgarte must be two gains (Kp, Kd), got {baumgarte!r}", name="baumgarte") from exc
    if not math.isfinite(duration):
        raise InputError(f"duration must be a finite time in s, got {duration}", name="duration")
    if not duration > 0:
        raise InputError(f"duration must be > 0 s, got {duration}", name="duration")
    if not (0 < dt <= 1e-3):
        raise InputError(f"dt must be in (0, 1e-3] s, got {dt}", name="dt")
    if not (1e-9 <= mu <= 1e-1):
        raise InputError(f"mu must be in [1e-9, 1e-1] (1e-6 .. 1e-3 advised), got {mu}", name="mu")
    if not (1 <= int(iterations) <= 1000):
        raise InputError(f"iterations must be in [1, 1000], got {iterations}", name="iterations")
    if not (kp >= 0 and kd >= 0 and math.isfinite(kp) and math.isfinite(kd)):
        raise InputError(f"baumgarte gains must be finite and >= 0, got {baumgarte}", name="baumgarte")

def forcing(
    tau: Callable[[float], ArrayLike] | ArrayLike | None,
    controller: Callable[[float, Array, Array], ArrayLike] | None,
) -> Callable[..., Array]:
    """The actuator forces as ``force(t, eta, eta_dot) -> (3,)``, each value checked when it is produced."""

    def checked(value: ArrayLike, t: float) -> Array:
        try:
            out = kin.real_array(value, "tau")  # booleans, complex numbers, strings refused
        except InputError as exc:
            raise InputError(
                f"actuator forces at t = {t:.6g} s must be 3 finite numbers: {exc}", name="tau"
            ) from exc
        if out.shape != (3,) or not np.isfinite(out).all():
            raise InputError(
                f"actuator forces at t = {t:.6g} s must be 3 finite numbers, got {value!r}",
                name="tau",
                shape=out.shape,
            )
        return out

    if controller is not None:
        if not callable(controller):
            raise InputError("controller must be callable(t, eta, eta_dot) -> (3,)", name="controller")
        return lambda t, eta, eta_dot: checked(controller(t, eta, eta_dot), t)
    if tau is None:
        zero = np.zeros(3)
        return lambda t, *_: zero
    if callable(tau):
        return lambda t, *_: checked(tau(t), t)
    const = checked(tau, 0.0)
    return lambda t, *_: const


class Integrator:
    """RK4 on the tree state (q, v) with constraintDynamics accelerations (one per simulate call)."""

    def __init__(
        self,
        owner: ClosedLoopModel,
        force: Callable[..., Array],
        feedback: bool,
        mu: float,
        iterations: int,
        baumgarte: tuple[float, float],
    ) -> None:
        self.owner = owner
        self.force = force
        self.feedback = feedback
        self.model = simulation_model(owner)
        # Fresh constraint models and datas: changing the corrector of shared ones and reusing
        # datas across constraint sets corrupts Pinocchio's memory.
        self.cms = pin.StdVec_RigidConstraintModel()
        for cm in owner.constraint_models:
            new = pin.RigidConstraintModel(
                cm.type,
                self.model,
                cm.joint1_id,
                cm.joint1_placement,
                cm.joint2_id,
                cm.joint2_placement,
                cm.reference_frame,
            )
            new.name = cm.name
            new.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(*map(float, baumgarte)))
            self.cms.append(new)
        self.cds = pin.StdVec_RigidConstraintData([cm.createData() for cm in self.cms])
        self.data = self.model.createData()  # used only by constraintDynamics
        self.kin_data = self.model.createData()  # platform pose for feedback
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(1e-14, mu, int(iterations))
        self.tau_tree = np.zeros(self.model.nv)
        self._check_mass(owner.tree_configuration(owner.home_pose()))

    def _check_mass(self, q: Array) -> None:
        M = pin.crba(self.model, self.model.createData(), q)
        M = np.triu(M) + np.triu(M, 1).T
        lo = float(np.linalg.eigvalsh(M)[0])
        if not lo > 0.0:
            raise ParameterError(
                f"the tree mass matrix of the simulation model is not positive definite (smallest "
                f"eigenvalue {lo:.3g}); some joint moves no mass",
                field="bodies",
                value=lo,
            )

    def state_eta(self, q: Array, v: Array) -> tuple[Array, Array]:
        """Platform coordinates and rates (3,), (3,) of a tree state, from the platform frame."""
        m, d = self.model, self.kin_data
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacement(m, d, self.owner.platform_frame)
        oMp = d.oMf[self.owner.platform_frame]
        eta = kin.eta_from_platform(oMp.rotation, oMp.translation)
        tw = pin.getFrameVelocity(m, d, self.owner.platform_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return eta, kin.eta_dot_from_twist(eta, tw.angular, tw.linear)

    def tau_at(self, t: float, q: Array, v: Array) -> Array:
        """Actuator forces (3,) at time t and tree state (q, v)."""
        if self.feedback:
            eta, eta_dot = self.state_eta(q, v)
            return self.force(t, eta, eta_dot)
        return self.force(t)

    def accel(self, t: float, q: Array, v: Array) -> tuple[Array, Array]:
        """Tree acceleration (nv,) from ``constraintDynamics``, and the actuator forces used."""
        tau = self.tau_at(t, q, v)
        self.tau_tree[self.owner.act_v] = tau
        a = pin.constraintDynamics(self.model, self.data, q, v, self.tau_tree, self.cms, self.cds, self.prox)
        return np.array(a), tau

    def _step(
        self, k: int, T: Array, q: Array, v: Array, dt: float, Q: Array, V: Array, TAU: Array, ACC: Array,
        stop_at_limits: bool,
    ) -> tuple[Array, Array, str]:
        """One RK4 step from sample k; stores sample k + 1 and returns (q, v, stop reason or "")."""
        owner = self.owner
        t = T[k]
        a1, tau1 = self.accel(t, q, v)
        TAU[k] = tau1
        Jc = closures.constraint_jacobian(owner, q)
        ACC[k] = np.max(np.abs(Jc @ a1 + closures.drift(owner, q, v)))
        q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2, _ = self.accel(t + 0.5 * dt, q2, v2)
        q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
        a3, _ = self.accel(t + 0.5 * dt, q3, v3)
        q4, v4 = q + dt * v3, v + dt * a3
        a4, _ = self.accel(t + dt, q4, v4)
        q = q + dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            return q, v, f"non-finite state at t = {T[k + 1]:.6g} s (the KKT solve failed)"
        if stop_at_limits:
            eta, _ = self.state_eta(q, v)
            err = kin.first_violation(owner.geometry, eta[None, :], owner.params.limits)
            if err is not None:
                return q, v, f"stopped before t = {T[k + 1]:.6g} s: {err}"
        Q[k + 1], V[k + 1] = q, v
        return q, v, ""

    def run(self, q0: Array, v0: Array, duration: float, dt: float, stop_at_limits: bool) -> Simulation:
        """Integrate from the tree state (q0, v0) for ``duration`` s in steps of ``dt``."""
        owner = self.owner
        steps = math.ceil(duration / dt - 1e-9)
        nq, nv = self.model.nq, self.model.nv
        Q = np.empty((steps + 1, nq))
        V = np.empty((steps + 1, nv))
        TAU = np.empty((steps + 1, 3))
        ACC = np.empty(steps)
        T: Array = dt * np.arange(steps + 1, dtype=np.float64)
        q, v = np.array(q0), np.array(v0)
        Q[0], V[0] = q, v
        reason = ""
        last = 0  # index of the last valid sample
        for k in range(steps):
            try:
                q, v, reason = self._step(k, T, q, v, dt, Q, V, TAU, ACC, stop_at_limits)
            except KeyboardInterrupt:  # Ctrl-C: keep what was computed
                reason = f"interrupted (KeyboardInterrupt) at t = {T[k]:.6g} s"
            if reason:
                break
            last = k + 1
        if reason:
            logger.warning("simulation stopped early after %d of %d steps: %s", last, steps, reason)
        K = last + 1
        Q, V, T, ACC = Q[:K], V[:K], T[:K], ACC[:last]
        TAU[last] = self.tau_at(float(T[last]), Q[last], V[last])  # the integrator never needed these
        TAU = TAU[:K]
        eta = np.empty((K, 3))
        eta_dot = np.empty((K, 3))
        tool = np.empty((K, 3))
        cpos, cvel = np.empty(K), np.empty(K)
        for i in range(K):
            eta[i], eta_dot[i] = self.state_eta(Q[i], V[i])
            pin.updateFramePlacement(self.model, self.kin_data, owner.tool_frame)
            tool[i] = self.kin_data.oMf[owner.tool_frame].translation
            cpos[i] = np.max(np.abs(closures.residual(owner, Q[i])))
            cvel[i] = np.max(np.abs(closures.constraint_jacobian(owner, Q[i]) @ V[i]))
        c = np.ascontiguousarray
        sim = Simulation(
            t=c(T), eta=c(eta), eta_dot=c(eta_dot), q=c(Q[:, owner.act_q]), q_dot=c(V[:, owner.act_v]), tau=c(TAU),
            tool=c(tool), q_tree=c(Q), v_tree=c(V), closure_position=c(cpos), closure_velocity=c(cvel),
            constraint_acceleration=c(ACC), stop_reason=reason, dt=dt,
        )  # fmt: skip
        _readonly(sim.t, sim.eta, sim.eta_dot, sim.q, sim.q_dot, sim.tau, sim.tool, sim.q_tree, sim.v_tree,
                  sim.closure_position, sim.closure_velocity, sim.constraint_acceleration)  # fmt: skip
        return sim
