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
