"""pru-upr track: the summary table, one CSV per controller, the tool-error plot and the viewer page."""

import csv

from pru_upr.cli import main


def test_track_writes_its_files(tmp_path, capsys):
    out = tmp_path / "trk"
    assert main(["track", "--controller", "pd", "--controller", "computed-torque", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in text.splitlines() if line.startswith(("pd", "computed"))}
    assert set(rows) == {"pd", "computed-torque"}
    assert float(rows["computed-torque"][1]) < 1e-6 < float(rows["pd"][1])
    for name in ("track_pd.csv", "track_computed-torque.csv", "tool_error.png", "track.html"):
        assert (out / name).stat().st_size > 0, name
    with (out / "track_pd.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 601 and float(table[-1]["t"]) == 0.6
    assert abs(float(table[300]["tool_error"])) < 1e-4
    assert (out / "tool_error.png").read_bytes()[:4] == b"\x89PNG"


def test_track_model_error_and_bad_rate(tmp_path, capsys):
    out = tmp_path / "trk"
    args = ["track", "--controller", "computed-torque", "--inertia-scale", "10", "--no-html", "--out", str(out)]
    assert main(args) == 0
    err = float(next(line for line in capsys.readouterr().out.splitlines() if line.startswith("computed")).split()[1])
    assert 1e-7 < err < 1e-5
    assert main(["track", "--rate", "20", "--out", str(out)]) == 2
    assert "50 Hz" in capsys.readouterr().err
    assert main(["track", "--rate", "1000", "--dt", "3e-4", "--out", str(out)]) == 2
    assert "not a multiple of the integrator step dt = 0.0003 s" in capsys.readouterr().err
    for rate in ("inf", "nan", "1e300"):  # one line and status 2, before any output
        assert main(["track", "--rate", rate, "--out", str(out)]) == 2
        captured = capsys.readouterr()
        assert captured.out == "" and captured.err.count("\n") == 1, (rate, captured)


def test_track_a_file_names_the_bad_line_and_runs_each_controller_once(tmp_path, capsys):
    import numpy as np

    import pru_upr

    h = pru_upr.paper_helix(np.arange(121) / 200.0)
    h.to_csv(tmp_path / "ok.csv")
    out = tmp_path / "trk"
    assert main(["track", "--trajectory", str(tmp_path / "ok.csv"), "--controller", "pd", "--controller", "pd",
                 "--no-html", "--out", str(out)]) == 0  # fmt: skip
    assert [line.split()[0] for line in capsys.readouterr().out.splitlines()].count("pd") == 1
    bad = pru_upr.Trajectory(h.t, h.eta + np.where(np.arange(121)[:, None] == 57, [0.2, 0.0, 0.0], 0.0),
                             h.eta_dot, h.eta_ddot)  # fmt: skip
    bad.to_csv(tmp_path / "bad.csv")
    assert main(["track", "--trajectory", str(tmp_path / "bad.csv"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'bad.csv'}: line 59: the reference's sample 57 eta" in err, err



def test_computed_torque_with_a_built_model_is_refused_up_front(tmp_path, capsys):
    """On solver='pinocchio' a built set runs pd and ff-pd; computed torque's compiled law is refused before any run."""
    import pytest

    from pru_upr import Parameters, control, paper_helix
    from pru_upr.errors import InputError

    built = Parameters.paper().perturbed(seed=0)
    toml = tmp_path / "built.toml"
    built.to_toml(toml)
    args = ["track", "--params", str(toml), "--solver", "pinocchio", "--no-html", "--out", str(tmp_path / "o")]
    assert main(args) == 2
    cap = capsys.readouterr()
    assert cap.out == ""  # refused before the pd and ff-pd runs, not after them
    assert "computed torque's model 'paper-built' has build errors" in cap.err and "--model-params" in cap.err
    with pytest.raises(InputError, match="computed torque's model 'paper-built' has build errors"):
        control.track(built, paper_helix(samples=61), "computed-torque", solver="pinocchio")
