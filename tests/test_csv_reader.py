"""The vectorised trajectory CSV reader: BOM, line numbers of bad rows, the line-by-line fallback."""

import numpy as np
import pytest

import pru_upr
from pru_upr import trajectory as T
from pru_upr.trajectory import Trajectory, paper_helix, read_csv


@pytest.fixture
def helix_csv(tmp_path):
    tr = paper_helix(samples=41)
    path = tmp_path / "traj.csv"
    tr.to_csv(path)
    return tr, path


def same(a: Trajectory, b: Trajectory) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("t", "eta", "eta_dot", "eta_ddot"))


def test_fast_path_reads_exactly_what_was_written(helix_csv, monkeypatch):
    tr, path = helix_csv
    calls = []
    monkeypatch.setattr(T, "_read_csv_by_line", lambda *a: calls.append(a))  # must not be needed
    back, lines = read_csv(path)
    assert same(back, tr) and not calls
    assert lines.dtype == np.int64 and list(lines[:3]) == [2, 3, 4] and lines[-1] == 42
    assert not back.eta.flags.writeable and not back.t.flags.writeable


def test_utf8_bom_is_accepted(helix_csv):
    """Spreadsheet exports start with a BOM; it was reported as "header lacks columns ['t']"."""
    tr, path = helix_csv
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert same(Trajectory.from_csv(path), tr)
    path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n"))  # and Windows line ends
    assert same(Trajectory.from_csv(path), tr)


def test_columns_in_any_order(helix_csv):
    tr, path = helix_csv
    rows = [line.split(",") for line in path.read_text().splitlines()]
    order = [3, 0, 9, 1, 2, 8, 4, 5, 6, 7]
    path.write_text("\n".join(",".join(r[k] for k in order) for r in rows) + "\n")
    assert same(Trajectory.from_csv(path), tr)


@pytest.mark.parametrize(
    ("edit", "line", "words"),
    [
        (lambda f: f.__setitem__(2, "abc"), 7, "not a number"),
        (lambda f: f.__setitem__(4, "nan"), 7, "z_dot is not finite"),
        (lambda f: f.__setitem__(0, "inf"), 7, "t is not finite"),
        (lambda f: f.append("1.0"), 7, "11 fields, header has 10"),
        (lambda f: f.pop(), 7, "9 fields"),
        (lambda f: f.__setitem__(0, "0.0"), 7, "does not increase"),
        (lambda f: f.__setitem__(9, ""), 7, "not a number"),
    ],
)
def test_bad_rows_are_reported_by_line(helix_csv, edit, line, words):
    _, path = helix_csv
    rows = path.read_text().splitlines()
    fields = rows[line - 1].split(",")
    edit(fields)
    rows[line - 1] = ",".join(fields)
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(pru_upr.TrajectoryError, match=f"line {line}: .*{words}") as e:
        Trajectory.from_csv(path)
    assert e.value.line == line


def test_blank_lines_and_padding_use_the_line_reader(helix_csv):
    tr, path = helix_csv
    rows = path.read_text().splitlines()
    rows.insert(3, "")
    rows[10] = " , ".join(rows[10].split(","))
    path.write_text("\n".join(rows) + "\n\n")
    back, lines = read_csv(path)
    assert same(back, tr)
    assert list(lines[:4]) == [2, 3, 5, 6]  # line 4 is blank
    rows[20] = rows[20].replace(rows[20].split(",")[3], "x", 1)
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(pru_upr.TrajectoryError, match="line 21"):
        read_csv(path)


def test_unreadable_inputs(tmp_path):
    with pytest.raises(pru_upr.TrajectoryError, match=r"str or pathlib\.Path"):
        read_csv(3)  # type: ignore[arg-type]
    empty = tmp_path / "e.csv"
    empty.write_text("")
    with pytest.raises(pru_upr.TrajectoryError, match="empty file"):
        read_csv(empty)
    only = tmp_path / "h.csv"
    only.write_text(",".join(T.CSV_COLUMNS) + "\n")
    with pytest.raises(pru_upr.TrajectoryError, match="no data rows"):
        read_csv(only)
    binary = tmp_path / "b.csv"
    binary.write_bytes((",".join(T.CSV_COLUMNS) + "\n").encode() + b"\xff\xfe,1\n")
    with pytest.raises(pru_upr.TrajectoryError, match="UTF-8"):
        read_csv(binary)
