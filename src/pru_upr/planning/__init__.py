"""Time-optimal motion along a path within the drives' limits (TOPP, with toppra).

A tool path fixes the platform motion (``tool_to_eta`` is closed form), so only the timing
s(t) along the path is free. Along a path eta(s), with eta' = d eta/ds and eta'' = d^2 eta/ds^2,

    eta_dot = eta' s_dot,        eta_ddot = eta' s_ddot + eta'' s_dot^2,

and, since the rigid actuator forces are linear in eta_ddot and quadratic in eta_dot, they are
exactly ``tau = a(s) s_ddot + b(s) s_dot^2 + c(s)`` with (three screw-solver calls per grid point)

    c = tau(eta, 0, 0),   a = tau(eta, 0, eta') - c,   b = tau(eta, eta', eta'') - c.

The motor torque of drive i (``pru_upr.drives.motor_torque``) is
``T = gain (tau + coulomb sign(q_dot) + viscous q_dot) + J r q_ddot``, with ``q_dot = q' s_dot``,
``q_ddot = q' s_ddot + q'' s_dot^2`` and ``gain = 1/(efficiency r)`` when the motor drives the load,
``back_efficiency / r`` when the load drives it. How each term enters the linear constraints that
toppra wants (``docs/planning.md``):

- Efficiency branch: s_dot >= 0, so the branch depends on the sign of the force F against the
  sign of q'. For q' > 0 the torque is the convex function ``max(F/(e r), e_b F/r) + A``, so its
  upper bound is exactly the two linear rows of both branches, and its lower bound is kept
  (conservatively) with the back-driven row alone, which is exact whenever F < 0, i.e. whenever
  the lower bound can bind through the force. For q' < 0 the same holds mirrored; at q' = 0
  both rows of the motoring branch are kept. At the two ends of the path the motor is at rest and
  ``motor_torque`` takes the motoring branch whatever the force's sign, without coulomb force:
  two more rows per drive hold that there.
- Coulomb friction is a constant ``coulomb sign(q')`` in c.
- Viscous friction ``viscous q' s_dot`` is not of toppra's form: where it adds to a row it is
  over-estimated by the tangent ``s_dot <= (s_dot^2 + x0) / (2 sqrt(x0))`` at the previous
  round's x0 = s_dot^2 (exact there, conservative elsewhere); where it helps it is dropped.
- Motor speeds and the tool speed bound s_dot^2 directly; the tool acceleration, whose vector
  lies in the plane of (p', p''), is held inside a 32-gon inscribed in its disc (at most 0.5 %
  conservative).

toppra solves on the grid with the interpolation discretization (each row also at the next grid
point, with x + 2 delta u), the trajectory is built exactly as toppra's model has it (constant
s_ddot per segment), and then checked on a grid ten times denser with the package's own
inverse dynamics and motor formula. Where a limit is crossed there by more than ``tolerance``,
the limits of the neighbouring grid points are tightened and the problem solved again.
"""

from pru_upr.planning.limits import PlanLimits, UniformScaling, limit_use, uniform_time_scaling
from pru_upr.planning.optimal import CHECK_FACTOR, DEFAULT_GRID, GRID_COST, MAX_GRID, TimeOptimal, time_optimal
from pru_upr.planning.path import KINDS, MIN_CHORD, PathSample, SplinePath, fit_path, paper_waypoints, read_waypoints
from pru_upr.planning.rows import ACCEL_SIDES, TOPPRA_SOLVERS, feasible_speed

__all__ = [
    "ACCEL_SIDES",
    "CHECK_FACTOR",
    "DEFAULT_GRID",
    "GRID_COST",
    "KINDS",
    "MAX_GRID",
    "MIN_CHORD",
    "TOPPRA_SOLVERS",
    "PathSample",
    "PlanLimits",
    "SplinePath",
    "TimeOptimal",
    "UniformScaling",
    "feasible_speed",
    "fit_path",
    "limit_use",
    "paper_waypoints",
    "read_waypoints",
    "time_optimal",
    "uniform_time_scaling",
]
