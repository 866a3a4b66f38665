"""Bad input to the calibration (issue 22): each a package error naming the row and the value."""

import math

import numpy as np
import pytest

from pru_upr import Parameters
from pru_upr import calibration as C
from pru_upr.cli import main
from pru_upr.errors import ConvergenceError, IdentificationError, InputError, WorkspaceError

SIGMA = 1e-5


@pytest.fixture(scope="module")
def nominal() -> Parameters:
    return Parameters.paper()


@pytest.fixture(scope="module")
def campaign(nominal):
    eta = C.candidate_poses(nominal, 40, seed=5)
    return C.simulate(nominal.perturbed(5e-4, math.radians(0.3), seed=5), eta, SIGMA, seed=5)


def test_nan_row(nominal, campaign):
    y = np.array(campaign.measured)
    y[7, 1] = np.nan
    with pytest.raises(InputError, match=r"measured row 7 column 2 is nan"):
        C.calibrate(nominal, campaign.q, y)
    q = np.array(campaign.q)
    q[3, 0] = np.inf
    with pytest.raises(InputError, match=r"q row 3 column 1 is inf"):
        C.calibrate(nominal, q, campaign.measured)


def test_too_few_poses(nominal, campaign):
    with pytest.raises(IdentificationError, match=r"need at least 8 poses") as info:
        C.calibrate(nominal, campaign.q[:7], campaign.measured[:7])
    assert info.value.expected == 22 and info.value.rank == 21
    assert "22 identifiable combinations" in str(info.value)
    with pytest.raises(IdentificationError, match=r"need at least 8 poses"):
        C.calibration_poses(nominal, 5, candidates=100)


def test_no_convergence(nominal, campaign):
    with pytest.raises(ConvergenceError, match=r"did not converge from any start") as info:
        C.calibrate(nominal, campaign.q, campaign.measured, max_evaluations=2)
    text = str(info.value)
    assert text.count("reflector guess") == 3  # every start tried is named, with its residual
    assert "rms" in text


def test_measurements_in_mm(nominal, campaign):
    with pytest.raises(InputError, match=r"units\?.*mm\? divide by 1000"):
        C.calibrate(nominal, campaign.q, campaign.measured * 1e3)


@pytest.mark.slow
def test_wrong_data_says_units(nominal, campaign):
    """Readings and measurements that do not belong together leave a residual of thousands of sigma.

    Slow (~30 s on a loaded machine): every start runs its full Levenberg-Marquardt budget.
    """
    shuffled = np.array(campaign.measured)[np.random.default_rng(0).permutation(40)]
    with pytest.raises(InputError, match=r"units\? the best fit leaves"):
        C.calibrate(nominal, campaign.q, shuffled)


def test_poses_outside_the_workspace(nominal, campaign):
    q = np.array(campaign.q)
    q[12, 2] = 0.6
    with pytest.raises(WorkspaceError, match=r"row 12: q3 = 0.6 m is outside the actuator limits") as info:
        C.calibrate(nominal, q, campaign.measured)
    assert info.value.index == 12 and info.value.value == 0.6
    with pytest.raises(WorkspaceError, match=r"row 1: eta"):
        C.simulate(nominal, [[0.15, 0.0, 0.0], [0.40, 0.0, 0.0]], SIGMA)


def test_compensate_out_of_reach(nominal, campaign):
    cal = C.calibrate(nominal, campaign.q, campaign.measured)
    targets = np.array(campaign.measured[:3])
    targets[2] = cal.frame.to_tracker(np.array([[0.0, 0.0, 0.6]]))[0]  # 0.6 m above the base
    with pytest.raises(WorkspaceError, match=r"target row 2"):
        cal.compensate(targets)


def test_bad_arguments(nominal, campaign):
    with pytest.raises(InputError, match="measure must be 'position'"):
        C.calibrate(nominal, campaign.q, campaign.measured, measure="orientation")
    with pytest.raises(InputError, match="sigma must be a positive noise level"):
        C.calibrate(nominal, campaign.q, campaign.measured, sigma=-1.0)
    with pytest.raises(InputError, match=r"q has 40 rows but measured has 39"):
        C.calibrate(nominal, campaign.q, campaign.measured[:39])
    with pytest.raises(InputError, match=r"shape \(N, 3\)"):
        C.calibrate(nominal, campaign.q[:, :2], campaign.measured)


def test_bad_seed_and_reflector(nominal, campaign, tmp_path, capsys):
    """A negative seed or a NaN reflector guess: a package error with the value, not numpy's traceback."""
    with pytest.raises(InputError, match=r"seed must be a whole number >= 0, got -1"):
        C.calibration_poses(nominal, 30, candidates=300, seed=-1)
    with pytest.raises(InputError, match=r"seed must be a whole number >= 0, got -1"):
        C.simulate(nominal, campaign.eta, SIGMA, seed=-1)
    with pytest.raises(InputError, match=r"reflector must be 3 finite numbers .*nan"):
        C.calibrate(nominal, campaign.q, campaign.measured, reflector=[np.nan, 0.0, 0.0])
    with pytest.raises(InputError, match=r"reflector must be 3 finite numbers"):
        C.calibrate(nominal, campaign.q, campaign.measured, reflector=[0.0, 0.0])
    assert main(["calibration-plan", "--n", "30", "--out", str(tmp_path / "p.csv"), "--seed", "-1"]) == 2
    assert "seed must be a whole number >= 0, got -1" in capsys.readouterr().err
    meas = tmp_path / "m.csv"
    C.write_csv(meas, campaign.q, campaign.measured)
    assert main(["calibrate", str(meas), "--out", str(tmp_path / "r"), "--reflector", "nan,0,0"]) == 2
    assert "reflector must be 3 finite numbers" in capsys.readouterr().err


def test_too_many_candidates_are_refused_up_front(nominal, tmp_path, capsys):
    """A million candidates: BudgetError with the estimate, before any is drawn.

    ``seed=-1`` is refused when the candidates are drawn: the budget comes first (without it, the
    draw's error, or hours of work).
    """
    from pru_upr.errors import BudgetError

    with pytest.raises(BudgetError, match=r"needs 1,000,000 candidate poses, above the budget max_candidates "
                                          r"= 100,000: about 5.9 GB of memory") as err:
        C.calibration_poses(nominal, 60, candidates=10**6, seed=-1)
    assert err.value.name == "candidates"
    from pru_upr import Robot

    with pytest.raises(BudgetError, match=r"above the budget max_candidates = 500"):  # the facade passes it on
        Robot(nominal).calibration_poses(60, candidates=1000, seed=-1, max_candidates=500)
    out = tmp_path / "p.csv"
    assert main(["calibration-plan", "--candidates", "1000000", "--seed", "-1", "--out", str(out)]) == 2
    assert "raise max_candidates" in capsys.readouterr().err and not out.exists()


def test_a_bad_simulation_writes_no_plan(tmp_path, capsys):
    """--sigma -1 or a missing --simulate file: exit 2 before the plan is written (it was, then the error)."""
    for extra, said in ((["--sigma", "-1"], "sigma must be a noise level >= 0 in m, got -1.0"),
                        ([], "does not exist")):  # fmt: skip
        out = tmp_path / "p" / "plan.csv"
        simulate = ["--simulate", "demo" if extra else str(tmp_path / "nope.toml")]
        assert main(["calibration-plan", "--n", "30", "--out", str(out), *simulate, *extra]) == 2
        assert said in capsys.readouterr().err
        assert not out.exists()


def test_cli_end_to_end(tmp_path, capsys):
    plan = tmp_path / "plan.csv"
    assert main(["calibration-plan", "--n", "30", "--candidates", "300", "--out", str(plan), "--simulate", "demo"]) == 0
    out = capsys.readouterr().out
    assert "O1" in out and "random" in out
    header = plan.read_text().splitlines()[0]
    assert header == "z,alpha,beta,q1,q2,q3" and len(plan.read_text().splitlines()) == 31
    meas = tmp_path / "measurements.csv"
    assert meas.exists()
    res = tmp_path / "res"
    assert main(["calibrate", str(meas), "--out", str(res)]) == 0
    out = capsys.readouterr().out
    assert "22 unknowns identified" in out
    assert "| after: calibrated |" in (res / "report.md").read_text()
    calibrated = Parameters.from_toml(res / "calibrated.toml")
    assert not calibrated.geometry.errors.is_ideal
    assert (res / "residuals.png").stat().st_size > 20_000
    # a lost pose (NaN) in the file: exit 2, naming the line and the column
    lines = meas.read_text().splitlines()
    fields = lines[5].split(",")
    fields[4] = "nan"
    lines[5] = ",".join(fields)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    assert main(["calibrate", str(bad), "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "line 6: column y is 'nan'" in err


def test_analysis_layer():
    """pru_upr.calibration imports no Robot and no presentation; only Calibration.figure imports plots."""
    import ast
    from pathlib import Path

    banned = ("pru_upr.robot", "pru_upr.cli", "pru_upr.reports", "pru_upr.viewer", "pru_upr.plots")
    root = Path(C.__file__).parent
    for path in sorted(root.glob("*.py")):
        tree = ast.parse(path.read_text())
        for fn in [None, *(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef))]:
            nodes = ast.walk(fn) if fn is not None else tree.body
            for node in nodes:
                if isinstance(node, ast.ImportFrom):
                    names = [node.module or ""]
                elif isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                else:
                    continue
                for name in names:
                    if name.startswith(banned):
                        allowed = fn is not None and fn.name == "figure" and name == "pru_upr.plots"
                        assert allowed, f"{path.name}: imports {name}"
