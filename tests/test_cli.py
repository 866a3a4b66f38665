import numpy as np
from tolerances import REF_ETA, REF_Q

from pru_upr.cli import main


def test_ik_and_fk(capsys):
    assert main(["ik", " ".join(map(str, REF_ETA))]) == 0
    out = capsys.readouterr().out
    q = np.array([float(x) for x in out.split("=")[1].split()[:3]])
    assert np.abs(q - REF_Q).max() < 1e-9
    assert main(["fk", " ".join(map(str, REF_Q))]) == 0
    eta = np.array([float(x) for x in capsys.readouterr().out.split("=")[1].split()[:3]])
    assert np.abs(eta - REF_ETA).max() < 1e-9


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
