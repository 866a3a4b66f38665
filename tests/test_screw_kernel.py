"""The compiled (numba) backend of the screw solver against the numpy one, and its errors.

The two backends share the method but no code below the input checks: the numpy one works on
whole arrays (samples last), the compiled one on scalars per sample. Their agreement to
rounding, on the helix, with loads, a heavy piston and random poses, checks each against the
other; the reference value of the conventions checks both against an independent number.
Every bad input must raise the same error, with the same attributes and message, through
either backend.
"""

from __future__ import annotations

import dataclasses
import logging
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

import tolerances as T
from pru_upr import kinematics as K
from pru_upr import screw
from pru_upr.errors import InputError, SingularityError, WorkspaceError
from pru_upr.parameters import BodyInertia, Limits, Parameters
from pru_upr.screw import pru_upr as S
from pru_upr.trajectory import paper_helix

pytest.importorskip("numba")
from pru_upr.screw import _kernel  # after the skip: needs numba


# --- helpers ------------------------------------------------------------------------------------
def random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reachable poses (z, alpha, beta) with random rates and accelerations."""
    eta = np.column_stack([rng.uniform(0.12, 0.21, n), rng.uniform(-0.35, 0.35, n), rng.uniform(-0.45, 0.45, n)])
    return eta, rng.normal(0, 0.5, (n, 3)) * [0.2, 1, 1], rng.normal(0, 2.0, (n, 3)) * [0.2, 1, 1]


def both(params: Parameters, *args, **kwargs) -> tuple[np.ndarray, np.ndarray]:
    c = screw.inverse_dynamics(params, *args, backend="compiled", **kwargs)
    n = screw.inverse_dynamics(params, *args, backend="numpy", **kwargs)
    return c, n


def assert_backends_agree(compiled: np.ndarray, numpy_tau: np.ndarray) -> None:
    assert compiled.shape == numpy_tau.shape
    err = np.abs(compiled - numpy_tau).max()
    assert err <= T.KERNEL_BACKENDS_ABS, err
    assert err <= T.KERNEL_BACKENDS_REL * np.abs(numpy_tau).max(), err / np.abs(numpy_tau).max()


def same_error(call, exc_type):
    """Run call with both backends; both raise exc_type with the same message and attributes."""
    errors = []
    for backend in ("numpy", "compiled"):
        with pytest.raises(exc_type) as info:
            call(backend)
        errors.append(info.value)
    a, b = errors
    assert type(a) is type(b) and str(a) == str(b)
    assert vars(a).keys() == vars(b).keys()
    for key, value in vars(a).items():  # NaN-aware
        assert value == vars(b)[key] or (value != value and vars(b)[key] != vars(b)[key]), key
    return a


@pytest.fixture(scope="module")
def helix():
    tr = paper_helix()
    return tr.eta, tr.eta_dot, tr.eta_ddot


@pytest.fixture(scope="module")
def heavy(params) -> Parameters:
    """piston_3 with mass and inertia, so that the seventh body's terms are exercised."""
    bodies = dataclasses.replace(
        params.bodies, piston_3=BodyInertia(0.7, (0.003, -0.002, -0.01), (2e-4, 3e-4, 1.5e-4), name="piston_3")
    )
    return dataclasses.replace(params, bodies=bodies)


@pytest.fixture(scope="module")
def skewed(params) -> Parameters:
    """Every body with a centroid off all its axes and three different moments.

    The compiled kernel leaves out the sliders' and the planar links' structural zeros, which
    come from the joints alone; these bodies check that no term of the inertia is left out too.
    """
    bodies = params.bodies
    changes = {}
    for i, name in enumerate(("slider_1", "link_1", "slider_2", "link_2", "cylinder_3", "piston_3", "platform")):
        com = (0.011 * (i + 1), -0.007 * (i + 2), 0.013 * (3 - i))
        moments = (2e-3 + 1e-4 * i, 2.5e-3 + 2e-4 * i, 3e-3 - 1e-4 * i)
        changes[name] = BodyInertia(0.5 + 0.3 * i, com, moments, name=name)
    return dataclasses.replace(params, bodies=dataclasses.replace(bodies, **changes))


def singular_pose(params: Parameters) -> np.ndarray:
    """A reachable pose with cond(J_d) far past the limit: alpha = 0, beta bisected near atan(z / b3)."""
    z = 0.15

    def det(b: float) -> float:
        return float(np.linalg.det(K.actuator_jacobian(params.geometry, np.array([z, 0.0, b]))))

    lo, hi = 0.5, 1.1
    assert det(lo) * det(hi) < 0
    for _ in range(40):  # |det| ~ 1e-12 of its scale: cond ~ 1e12, still finite
        mid = 0.5 * (lo + hi)
        if det(lo) * det(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return np.array([z, 0.0, 0.5 * (lo + hi)])


# =================================================================================================
# Agreement
# =================================================================================================
def test_reference_value(params):
    """MECHANISM section 5 at t = 0.3 s, through the compiled backend and through "auto"."""
    tr = paper_helix(np.array([T.REF_T]))
    args = (tr.eta[0], tr.eta_dot[0], tr.eta_ddot[0])
    for backend in ("compiled", "auto"):
        tau = screw.inverse_dynamics(params, *args, backend=backend)
        assert tau.shape == (3,)
        np.testing.assert_allclose(tau, T.REF_TAU, rtol=0, atol=T.TAU_REFERENCE)


def test_helix_agrees_with_numpy(params, helix):
    compiled, numpy_tau = both(params, *helix)
    assert compiled.shape == (601, 3)
    assert_backends_agree(compiled, numpy_tau)
    assert np.abs(numpy_tau).max() > 100.0  # real forces, not zeros


def test_external_wrench_agrees_with_numpy(params, helix, rng):
    n = helix[0].shape[0]
    per_sample = rng.normal(size=(n, 6)) * [20, 20, 20, 2, 2, 2]
    assert_backends_agree(*both(params, *helix, wrench=per_sample))
    one = np.array([3.0, -7.0, 11.0, 0.4, -0.9, 0.2])
    compiled, numpy_tau = both(params, *helix, wrench=one)
    assert_backends_agree(compiled, numpy_tau)
    # the load changes tau, so the check above is not the unloaded case again
    assert np.abs(compiled - screw.inverse_dynamics(params, *helix)).max() > 1.0


def test_random_poses_heavy_piston_and_broadcast_rates(params, heavy, skewed, rng):
    eta, ed, edd = random_states(rng, 300)
    wrench = rng.normal(size=(300, 6)) * 10
    for p in (params, heavy, skewed):
        assert_backends_agree(*both(p, eta, ed, edd, enforce_limits=False))
        assert_backends_agree(*both(p, eta, ed, edd, wrench, enforce_limits=False))
        # one row of rates and accelerations for the whole batch
        assert_backends_agree(*both(p, eta, ed[0], edd[7], wrench[3], enforce_limits=False))
    # the heavy piston matters
    light, loaded = (screw.inverse_dynamics(p, eta, ed, edd, enforce_limits=False) for p in (params, heavy))
    assert np.abs(loaded - light).max() > 0.1


def test_threaded_and_serial_drivers_give_the_same_bits(params, helix):
    """601 samples run in two threads on two CPUs, slices of 100 on the calling thread alone."""
    assert _kernel._chunks(601) == min(2, _kernel._threads()) and _kernel._chunks(100) == 1
    whole = screw.inverse_dynamics(params, *helix, backend="compiled")
    parts = [
        screw.inverse_dynamics(params, *(x[i : i + 100] for x in helix), backend="compiled") for i in range(0, 601, 100)
    ]
    np.testing.assert_array_equal(whole, np.concatenate(parts))


def test_concurrent_calls_from_python_threads(params, helix):
    expected = screw.inverse_dynamics(params, *helix, backend="compiled")
    results: list[np.ndarray] = []

    def work() -> None:
        for _ in range(5):
            results.append(screw.inverse_dynamics(params, *helix, backend="compiled"))

    threads = [threading.Thread(target=work) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 15
    for r in results:
        np.testing.assert_array_equal(r, expected)


def test_a_forked_child_makes_its_own_threads(params, helix, monkeypatch):
    screw.inverse_dynamics(params, *helix, backend="compiled")
    from pru_upr import threads

    pool = threads._state["pool"]
    monkeypatch.setitem(threads._state, "pid", -1)  # as if this process were a forked child
    tau = screw.inverse_dynamics(params, *helix, backend="compiled")
    if threads.available_cpus() > 1:
        assert threads._state["pool"] is not pool and threads._state["pid"] > 0
        pool.shutdown(wait=True)
    assert_backends_agree(tau, screw.inverse_dynamics(params, *helix, backend="numpy"))


def test_reduced_inertia_agrees_with_numpy(params, heavy, skewed, rng):
    eta = random_states(rng, 700)[0]  # threads
    for p in (params, heavy, skewed):
        Mc = screw.reduced_inertia(p, eta, backend="compiled", enforce_limits=False)
        Mn = screw.reduced_inertia(p, eta, backend="numpy", enforce_limits=False)
        np.testing.assert_allclose(Mc, Mn, rtol=0, atol=T.KERNEL_INERTIA_REL * np.abs(Mn).max())
        one = screw.reduced_inertia(p, eta[5], backend="compiled")
        assert one.shape == (3, 3)
        np.testing.assert_array_equal(one, Mc[5])


def test_numpy_backend_and_defaults(params, helix):
    tau = screw.inverse_dynamics(params, *helix, backend="numpy")
    auto = screw.inverse_dynamics(params, *helix)
    np.testing.assert_array_equal(auto, screw.inverse_dynamics(params, *helix, backend="compiled"))
    assert tau.shape == (601, 3) and np.all(np.isfinite(tau))


# =================================================================================================
# Errors: the same through both backends
# =================================================================================================
def test_unknown_backend(params, helix):
    for backend in ("fortran", "", "Numpy"):
        with pytest.raises(InputError) as info:
            screw.inverse_dynamics(params, *helix, backend=backend)
        assert info.value.name == "backend"
        with pytest.raises(InputError):
            screw.reduced_inertia(params, helix[0], backend=backend)


def test_compiled_without_numba(params, helix, monkeypatch):
    monkeypatch.setattr(S, "_load_kernel", lambda: (None, "ImportError: no numba here"))
    with pytest.raises(InputError, match="needs numba"):
        screw.inverse_dynamics(params, *helix, backend="compiled")
    tau = screw.inverse_dynamics(params, *helix, backend="auto")  # falls back to numpy
    np.testing.assert_array_equal(tau, screw.inverse_dynamics(params, *helix, backend="numpy"))


def test_input_errors(params, helix):
    eta, ed, edd = (x[:4] for x in helix)
    with_nan = np.where(np.arange(12).reshape(4, 3) == 7, np.nan, eta)
    cases = [
        lambda b: screw.inverse_dynamics(params, eta[:, :2], ed, edd, backend=b),
        lambda b: screw.inverse_dynamics(params, with_nan, ed, edd, backend=b),
        lambda b: screw.inverse_dynamics(params, eta, ed[:3], edd, backend=b),
        lambda b: screw.inverse_dynamics(params, eta, ed, [[0.0, 1.0, "x"]], backend=b),
        lambda b: screw.inverse_dynamics(params, eta, ed, edd, wrench=np.ones(5), backend=b),
        lambda b: screw.inverse_dynamics(params, eta, ed, edd, wrench=np.full((4, 6), np.inf), backend=b),
        lambda b: screw.reduced_inertia(params, eta[0, :2], backend=b),
    ]
    for call in cases:
        same_error(call, InputError)


def test_workspace_errors_name_the_same_sample_limb_and_condition(params, helix):
    eta, ed, edd = (np.array(x[:8]) for x in helix)
    bad = {
        3: ([0.3, 0.0, 0.0], "reach", 1),  # link 1 cannot reach A1
        5: ([0.15, 1.6, 0.0], "alpha_range", None),
        6: ([0.01, 0.0, 0.9], "anchor_below_base", 3),
    }
    for i, (pose, condition, limb) in bad.items():
        e = eta.copy()
        e[i] = pose
        err = same_error(lambda b, e=e: screw.inverse_dynamics(params, e, ed, edd, backend=b), WorkspaceError)
        assert (err.index, err.condition, err.limb) == (i, condition, limb)
        err = same_error(lambda b, e=e: screw.reduced_inertia(params, e, backend=b), WorkspaceError)
        assert (err.index, err.condition, err.limb) == (i, condition, limb)
    # the first of several bad samples is named, and a load does not change that
    e = eta.copy()
    e[2], e[6] = [0.01, 0.0, 0.9], [0.3, 0.0, 0.0]
    err = same_error(lambda b: screw.inverse_dynamics(params, e, ed, edd, np.ones(6), backend=b), WorkspaceError)
    assert err.index == 2
    # a single pose: "pose", no sample index in the message
    same_error(lambda b: screw.inverse_dynamics(params, [0.3, 0.0, 0.0], ed[0], edd[0], backend=b), WorkspaceError)


def test_actuator_and_passive_limits(params, helix, caplog):
    eta, ed, edd = (np.array(x[:50]) for x in helix)
    q = K.inverse_kinematics(params.geometry, eta)
    limits = params.limits
    # q2 of sample 17 just past a tightened upper limit
    upper = (0.45, float(q[17, 1]) - 1e-6, 0.45)
    tight = dataclasses.replace(params, limits=dataclasses.replace(limits, actuator_upper=upper))
    err = same_error(lambda b: screw.inverse_dynamics(tight, eta, ed, edd, backend=b), WorkspaceError)
    assert (err.index, err.condition, err.limb) == (int(np.argmax(q[:, 1] > upper[1])), "actuator_limit", 2)
    # ... and ignored when the limits are not enforced
    assert_backends_agree(*both(tight, eta, ed, edd, enforce_limits=False))
    # a limit exactly at a sample's value is inside (q <= upper); the kernel leaves it to numpy
    exact = dataclasses.replace(params, limits=dataclasses.replace(limits, actuator_upper=(0.45, q[:, 1].max(), 0.45)))
    with caplog.at_level(logging.DEBUG, logger=S.__name__):
        assert_backends_agree(*both(exact, eta, ed, edd))
    assert "flagged 1 of 50 samples" in caplog.text
    # passive limits: inside, then broken by the samples with the largest u_1b value
    passive = Limits(passive={"u_1b_joint": (-1.0, 1.0), "u_3b_joint": (-1.5, 1.5)})
    assert_backends_agree(*both(dataclasses.replace(params, limits=passive), eta, ed, edd))
    u1b = K.joint_positions(params.geometry, eta)[:, K.TREE_JOINT_NAMES.index("u_1b_joint")]
    bound = float(u1b.max()) - 1e-3
    broken = dataclasses.replace(params, limits=Limits(passive={"u_1b_joint": (-1.0, bound)}))
    err = same_error(lambda b: screw.inverse_dynamics(broken, eta, ed, edd, backend=b), WorkspaceError)
    assert (err.index, err.condition, err.limb) == (int(np.argmax(u1b > bound)), "passive_limit", 1)


def test_singularity_error(params, helix):
    eta, ed, edd = (np.array(x[:6]) for x in helix)
    e = eta.copy()
    e[4] = singular_pose(params)
    err = same_error(lambda b: screw.inverse_dynamics(params, e, ed, edd, backend=b), SingularityError)
    assert err.index == 4 and err.kind == "actuator"
    assert S.ACTUATOR_CONDITION_LIMIT < err.condition_number < np.inf
    err = same_error(lambda b: screw.reduced_inertia(params, e, enforce_limits=False, backend=b), SingularityError)
    assert err.index == 4


# =================================================================================================
# Imports
# =================================================================================================
def test_importing_pru_upr_imports_no_numba():
    """The kernel is imported (and compiled, or loaded from the cache) on first use only."""
    code = textwrap.dedent(
        """
        import sys
        import pru_upr, pru_upr.screw
        from pru_upr.parameters import Parameters
        assert "numba" not in sys.modules and "pru_upr.screw._kernel" not in sys.modules
        pru_upr.screw.inverse_dynamics(Parameters.paper(), [0.15, 0.0, 0.0], [0, 0, 0], [0, 0, 0], backend="numpy")
        assert "numba" not in sys.modules
        pru_upr.screw.inverse_dynamics(Parameters.paper(), [0.15, 0.0, 0.0], [0, 0, 0], [0, 0, 0])
        assert "pru_upr.screw._kernel" in sys.modules
        print("ok")
        """
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.strip() == "ok"
