import numpy as np
import pytest

import pru_upr
from pru_upr import _jets as J
from pru_upr.trajectory import Trajectory, paper_helix, quintic, tool_path, tool_path_from_function
from tolerances import FD_MATCH, FD_STEP, TRAJ_CLOSED_FORM_ACCELERATION, TRAJ_CLOSED_FORM_POSITION, TRAJ_TOOL_PATH


def _fd_check(make, t, h=FD_STEP, tol=FD_MATCH):
    tr = make(t)
    plus, minus = make(t + h), make(t - h)
    vel = (plus.eta - minus.eta) / (2 * h)
    acc = (plus.eta_dot - minus.eta_dot) / (2 * h)
    scale = max(1.0, np.abs(tr.eta_ddot).max())
    assert np.abs(vel - tr.eta_dot).max() < tol * scale
    assert np.abs(acc - tr.eta_ddot).max() < tol * scale


def test_helix_defaults():
    tr = paper_helix()
    assert len(tr) == 601 and tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(0.6)
    assert tr.duration == pytest.approx(0.6)


def test_helix_derivatives_match_finite_differences():
    _fd_check(lambda t: paper_helix(t), np.linspace(0.01, 0.59, 59))


def test_helix_equations_48():
    t = np.linspace(0, 0.6, 13)
    tr = paper_helix(t)
    a = np.arctan(0.015 * np.sin(np.pi * t) / (0.15 + 0.03 * np.pi * t))
    b = np.arcsin(0.015 * np.cos(np.pi * t) / 0.049)
    z = 0.15 + 0.03 * np.pi * t - 0.049 * np.cos(a) * np.cos(b)
    assert np.abs(tr.eta - np.column_stack([z, a, b])).max() < TRAJ_CLOSED_FORM_POSITION


def test_tool_path_reproduces_the_helix(params):
    t = np.linspace(0, 0.6, 31)
    w = np.pi
    pos = np.column_stack([0.015 * np.cos(w * t), 0.015 * np.sin(w * t), 0.15 + 0.03 * w * t])
    vel = np.column_stack([-0.015 * w * np.sin(w * t), 0.015 * w * np.cos(w * t), np.full_like(t, 0.03 * w)])
    acc = np.column_stack([-0.015 * w**2 * np.cos(w * t), -0.015 * w**2 * np.sin(w * t), np.zeros_like(t)])
    tr = tool_path(params.geometry, t, pos, vel, acc)
    ref = paper_helix(t)
    for name in ("eta", "eta_dot", "eta_ddot"):
        assert np.abs(getattr(tr, name) - getattr(ref, name)).max() < TRAJ_TOOL_PATH

    def circle(tj):
        return 0.01 * J.cos(2 * tj), 0.01 * J.sin(2 * tj), 0.16 + 0.0 * tj

    _fd_check(lambda tt: tool_path_from_function(params.geometry, tt, circle), np.linspace(0.1, 1.0, 10))


def test_tool_path_refuses_unreachable(params):
    t = np.array([0.0, 1.0])
    pos = np.array([[0.0, 0.0, 0.2], [0.06, 0.0, 0.2]])  # |x'| > H = 0.049
    with pytest.raises(pru_upr.TrajectoryError, match="sample 1"):
        tool_path(params.geometry, t, pos, np.zeros((2, 3)), np.zeros((2, 3)))


def test_quintic():
    e0, e1 = np.array([0.12, 0.0, 0.0]), np.array([0.16, 0.2, -0.1])
    tr = quintic(e0, e1, 0.5, samples=101)
    assert np.allclose(tr.eta[0], e0) and np.allclose(tr.eta[-1], e1)
    assert np.allclose(tr.eta_dot[[0, -1]], 0) and np.allclose(tr.eta_ddot[[0, -1]], 0)
    # the closed form is self-consistent: its derivatives are those of its positions
    _fd_check(lambda t: Trajectory(t, *_q(e0, e1, 0.5, t)), np.linspace(0.05, 0.45, 9))
    with pytest.raises(pru_upr.TrajectoryError, match="duration"):
        quintic(e0, e1, 0.0)


def _q(e0, e1, T, t):
    x = t / T
    s = 10 * x**3 - 15 * x**4 + 6 * x**5
    sd = (30 * x**2 - 60 * x**3 + 30 * x**4) / T
    sdd = (60 * x - 180 * x**2 + 120 * x**3) / T**2
    d = e1 - e0
    return e0 + s[:, None] * d, sd[:, None] * d, sdd[:, None] * d


def test_quintic_matches_its_formula():
    e0, e1 = np.array([0.12, 0.0, 0.0]), np.array([0.16, 0.2, -0.1])
    tr = quintic(e0, e1, 0.5, samples=11)
    eta, _, edd = _q(e0, e1, 0.5, tr.t)
    assert (
        np.abs(tr.eta - eta).max() < TRAJ_CLOSED_FORM_POSITION
        and np.abs(tr.eta_ddot - edd).max() < TRAJ_CLOSED_FORM_ACCELERATION
    )


def test_validation():
    z = np.zeros((3, 3))
    with pytest.raises(pru_upr.TrajectoryError, match="strictly increasing"):
        Trajectory(np.array([0.0, 0.2, 0.1]), z, z, z)
    with pytest.raises(pru_upr.TrajectoryError, match="shape"):
        Trajectory(np.array([0.0, 0.1, 0.2]), np.zeros((3, 2)), z, z)
    bad = z.copy()
    bad[1, 2] = np.nan
    with pytest.raises(pru_upr.TrajectoryError, match=r"eta_dot\[1, 2\]"):
        Trajectory(np.array([0.0, 0.1, 0.2]), z, bad, z)
    tr = Trajectory(np.array([0.0, 0.1, 0.2]), z, z, z)
    assert not tr.eta.flags.writeable


def test_csv_round_trip(tmp_path):
    tr = paper_helix(samples=21)
    path = tmp_path / "traj.csv"
    tr.to_csv(path)
    back = Trajectory.from_csv(path)
    for name in ("t", "eta", "eta_dot", "eta_ddot"):
        assert np.array_equal(getattr(back, name), getattr(tr, name))


def test_csv_bad_rows_name_the_line(tmp_path):
    tr = paper_helix(samples=5)
    path = tmp_path / "traj.csv"
    tr.to_csv(path)
    lines = path.read_text().splitlines()
    broken = lines.copy()
    broken[3] = broken[3].replace(broken[3].split(",")[2], "abc", 1)
    path.write_text("\n".join(broken))
    with pytest.raises(pru_upr.TrajectoryError) as e:
        Trajectory.from_csv(path)
    assert e.value.line == 4 and "line 4" in str(e.value)
    swapped = [*lines[:2], lines[3], lines[2], *lines[4:]]
    path.write_text("\n".join(swapped))
    with pytest.raises(pru_upr.TrajectoryError, match="line 4"):
        Trajectory.from_csv(path)
    path.write_text("t,z\n0,1\n")
    with pytest.raises(pru_upr.TrajectoryError, match="header lacks"):
        Trajectory.from_csv(path)
    with pytest.raises(pru_upr.TrajectoryError, match="cannot read"):
        Trajectory.from_csv(tmp_path / "nope.csv")


@pytest.mark.parametrize(
    "make",
    [
        lambda: paper_helix("abc"),
        lambda: paper_helix(samples=10.5),
        lambda: paper_helix(samples=10**9),
        lambda: paper_helix(H=0.01),
        lambda: paper_helix(H=-0.049),
        lambda: quintic([0.1, 0, 0], [0.12, 0, 0], "a"),
        lambda: Trajectory("abc", np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3))),
        lambda: Trajectory([0.0, 1.0], [[0, 0, 0], [1, 2]], np.zeros((2, 3)), np.zeros((2, 3))),
    ],
)
def test_bad_arguments_are_trajectory_errors(make):
    with pytest.raises(pru_upr.TrajectoryError):
        make()


def test_non_utf8_csv(tmp_path):
    path = tmp_path / "t.csv"
    path.write_bytes(b"t,z\n\xff\xfe\n")
    with pytest.raises(pru_upr.TrajectoryError, match="UTF-8"):
        Trajectory.from_csv(path)
