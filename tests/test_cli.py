import numpy as np

from pru_upr.cli import main
from tolerances import IK_REFERENCE, REF_ETA, REF_Q, SOLVER_AGREEMENT, TAU_REFERENCE


def test_ik_and_fk(capsys):
    assert main(["ik", " ".join(map(str, REF_ETA))]) == 0
    out = capsys.readouterr().out
    q = np.array([float(x) for x in out.split("=")[1].split()[:3]])
    assert np.abs(q - REF_Q).max() < IK_REFERENCE
    assert main(["fk", " ".join(map(str, REF_Q))]) == 0
    eta = np.array([float(x) for x in capsys.readouterr().out.split("=")[1].split()[:3]])
    assert np.abs(eta - REF_ETA).max() < IK_REFERENCE


def test_bad_input_is_one_line_and_status_2(capsys):
    assert main(["ik", "0.13 nan 0.1"]) == 2
    err = capsys.readouterr().err
    assert "error" in err and "finite" in err and "Traceback" not in err
    assert main(["ik", "0.13 0.1"]) == 2
    assert "expected 3 numbers" in capsys.readouterr().err


def test_check_reports_unreachable(capsys):
    assert main(["check", "0.3 0 0"]) == 1
    assert "reach (limb 1)" in capsys.readouterr().out


def test_params_file(tmp_path, params, capsys):
    path = tmp_path / "p.toml"
    params.to_toml(path)
    assert main(["ik", "--params", str(path), " ".join(map(str, REF_ETA))]) == 0
    (tmp_path / "bad.toml").write_text("nonsense = [")
    assert main(["ik", "--params", str(tmp_path / "bad.toml"), "0.13 0 0"]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_compare_writes_the_three_files(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--samples", "61", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "max |delta|" in text and "tau3" in text
    data = np.loadtxt(out / "compare.csv", delimiter=",", skiprows=1)
    assert data.shape == (61, 16)
    assert np.abs(data[:, 7:10] - data[:, 10:13]).max() < SOLVER_AGREEMENT
    assert np.abs(data[:, 13:16]).max() < SOLVER_AGREEMENT
    png = (out / "forces.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    html = (out / "compare.html").read_text()
    assert "<html" in html.lower() and len(html) > 100_000


def test_inverse_dynamics_command(tmp_path, capsys):
    import pru_upr

    traj = pru_upr.paper_helix(samples=31)
    path = tmp_path / "traj.csv"
    traj.to_csv(path)
    results = {}
    for solver in ("screw", "pinocchio"):
        out = tmp_path / f"tau_{solver}.csv"
        assert main(["inverse-dynamics", "--input", str(path), "--solver", solver, "--output", str(out)]) == 0
        results[solver] = np.loadtxt(out, delimiter=",", skiprows=1)
    assert results["screw"].shape == (31, 4)
    assert np.abs(results["screw"] - results["pinocchio"]).max() < SOLVER_AGREEMENT
    # a sample out of the workspace is reported by its line in the file
    lines = path.read_text().splitlines()
    fields = lines[5].split(",")
    fields[1] = "0.5"  # z = 0.5 m: the links cannot reach
    lines[5] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert main(["inverse-dynamics", "--input", str(path), "--output", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "line 6" in err and "limb 1" in err


def test_mobility_command(capsys):
    assert main(["mobility"]) == 0
    out = capsys.readouterr().out
    assert "rank of J_c              9" in out and "redundant constraints    3" in out
    assert out.count("redundant direction") == 3


def test_collisions_command(capsys):
    assert main(["collisions", "--samples", "61"]) == 0
    assert "minimum distance" in capsys.readouterr().out


def test_urdf_command_for_a_user_set(tmp_path, params):
    import dataclasses

    import pru_upr

    mine = dataclasses.replace(params, geometry=dataclasses.replace(params.geometry, l1=0.3, l2=0.3), name="mine")
    mine.to_toml(tmp_path / "mine.toml")
    assert main(["urdf", "--params", str(tmp_path / "mine.toml"), "--out", str(tmp_path / "d")]) == 0
    text = (tmp_path / "d" / "pru_upr.urdf").read_text()
    assert text != pru_upr.packaged_urdf_path().read_text()
    assert main(["urdf", "--out", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "pru_upr.urdf").read_text() == pru_upr.packaged_urdf_path().read_text()


def test_dme_command(tmp_path, capsys):
    out = tmp_path / "dme"
    assert main(["dme", "--z", "0.10", "0.22", "--samples", "21", "--out", str(out), "--no-progress"]) == 0
    rows = np.genfromtxt(out / "dme_maps.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert len(rows) == 2 * 21 * 21
    png = (out / "dme_maps.png").read_bytes()
    assert png[:4] == b"\x89PNG" and len(png) > 50_000


def test_inverse_dynamics_of_the_paper_helix(capsys):
    assert main(["inverse-dynamics", "--input", "paper", "--samples", "601"]) == 0
    out = capsys.readouterr().out
    assert "601 samples, solver screw" in out
    row = next(line for line in out.splitlines() if line.strip().startswith("0.300"))
    tau = np.array([float(x) for x in row.split()[1:]])
    assert np.abs(tau - np.array([-206.0428356, -180.3019386, 65.4382875])).max() < TAU_REFERENCE


def test_unwritable_outputs_are_one_line_errors(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["compare", "--no-html", "--samples", "11", "--out", str(blocker)]) == 2
    assert main(["inverse-dynamics", "--input", "paper", "--output", str(tmp_path / "no" / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 2 and "Traceback" not in err


def test_a_singular_row_is_reported_by_its_line(tmp_path, capsys, params):
    import pru_upr

    near = np.array([params.geometry.l1 * (1 - 1e-14), 0.0, 0.0])  # links vertical: J_d blows up
    zero = np.zeros((3, 3))
    tr = pru_upr.Trajectory(np.array([0.0, 0.1, 0.2]), np.array([REF_ETA, near, REF_ETA]), zero, zero)
    path = tmp_path / "t.csv"
    tr.to_csv(path)
    assert main(["inverse-dynamics", "--input", str(path), "--solver", "pinocchio"]) == 2
    assert "line 3" in capsys.readouterr().err


def test_mjcf_command_for_a_user_set(tmp_path, params):
    import dataclasses

    import pru_upr
    from pru_upr import mjcf

    mine = dataclasses.replace(params, geometry=dataclasses.replace(params.geometry, l1=0.3), name="mine")
    mine.to_toml(tmp_path / "mine.toml")
    assert main(["mjcf", "--params", str(tmp_path / "mine.toml"), "--out", str(tmp_path / "d")]) == 0
    text = (tmp_path / "d" / "pru_upr.xml").read_text()
    assert text == mjcf.mjcf_text(pru_upr.Parameters.from_toml(tmp_path / "mine.toml"))
    assert text != mjcf.packaged_mjcf_text()
    assert (tmp_path / "d" / "meshes" / "platform.stl").read_bytes() == (
        pru_upr.description.packaged_mesh_dir() / "platform.stl"
    ).read_bytes()
