"""``pru-upr excitation`` and ``identify`` on bad input (issue 24) and with a payload run (issue 25).

Every refusal comes before the search (fast), exits 2 and names the value and the limit; the
API raises the package's error.
"""

import re
import time

import numpy as np
import pytest

import pru_upr
from pru_upr.cli import main
from pru_upr.identification.excitation import excitation
from pru_upr.identification.synthetic import demo_truth, simulate_measurements


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--seed", "-1"], r"--seed must be an integer >= 0, got -1"),
        (["--simulate", "demo", "--noise", "-1"], r"--noise must be a finite number of newtons >= 0, got -1"),
        (["--simulate", "demo", "--noise", "nan"], r"--noise must be .* got nan"),
        (["--harmonics", "1000"], r"harmonics = 1000 exceeds 30, half the 60 samples per period"),
        (["--periods", "3", "--duration", "0.01"], r"1\.5e\+03 Hz, is above the identification's low-pass cut-off"),
        (["--duration", "0.5"], r"5 / 0.05 s = 100 Hz, is above .* cut-off rate / 20 = 50 Hz.*at least 0\.1 s"),
        (["--simulate", "missing.toml"], r"missing\.toml"),
        (
            ["--duration", "1e6"],
            r"1e\+09 samples, above the budget max_samples = 1,000,000: about 700 GB of memory and 1\.16 days",
        ),
        (["--duration", "20", "--max-samples", "1000"], r"2e\+04 samples, above the budget max_samples = 1,000"),
        (["--payload-mass", "2"], r"--payload-mass needs --simulate"),
        (["--simulate", "demo", "--payload-mass", "-2"], r"--payload-mass must be > 0 kg"),
    ],
)
def test_excitation_refuses_bad_input_up_front(tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert main(["excitation", "--out", str(out), *argv]) == 2
    assert time.perf_counter() - t0 < 5.0  # before the search (which takes ~10 s)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert re.search(words, err), err
    assert not out.exists()  # nothing written


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"seed": -1}, r"seed must be an integer >= 0, got -1"),
        ({"harmonics": 1000}, r"harmonics = 1000 exceeds 30"),
        ({"duration": 0.5}, r"above the identification's low-pass cut-off"),
        ({"duration": 1e6}, r"above the budget max_samples"),
        ({"duration": float("nan")}, r"duration must be finite and > 0, got nan"),
        ({"periods": 0}, r"periods must be an integer >= 1, got 0"),
    ],
)
def test_excitation_api_raises_the_package_error(params, kwargs, words):
    with pytest.raises(pru_upr.InputError, match=words):
        excitation(params, **kwargs)


@pytest.mark.slow
def test_useless_excitation_is_refused_with_its_condition(params):
    """A period of 0.1 s passes the up-front checks, but the drives' limits leave it no amplitude."""
    with pytest.raises(pru_upr.IdentificationError, match=r"condition number .* above usable_condition = 1e\+04.*"):
        excitation(params, duration=1.0, periods=10, starts=1, iterations=0)


def test_simulated_measurements_refuse_bad_noise_and_seed(params):
    tr = pru_upr.quintic([0.13, -0.2, 0.1], [0.17, 0.25, -0.2], 1.0, samples=101)
    truth = demo_truth(params)
    for noise in (-1.0, float("nan"), float("inf")):
        with pytest.raises(pru_upr.InputError, match="force_noise must be finite and >= 0 N"):
            simulate_measurements(truth, tr, force_noise=noise)
    with pytest.raises(pru_upr.InputError, match="seed must be an integer >= 0, got -1"):
        simulate_measurements(truth, tr, seed=-1)
    meas = simulate_measurements(truth, tr, force_noise=0.0)
    assert np.isfinite(meas.tau).all() and np.array_equal(meas.tau, meas.tau_exact)


@pytest.mark.slow
def test_cli_payload_run_fixes_the_scale(tmp_path, capsys):
    ex = tmp_path / "ex"
    assert main(["excitation", "--out", str(ex), "--simulate", "demo", "--payload-mass", "2"]) == 0
    assert (ex / "payload.csv").stat().st_size > 0
    capsys.readouterr()
    argv = ["identify", str(ex / "data.csv"), "--out", str(tmp_path / "id"), "--payload", str(ex / "payload.csv")]
    assert main([*argv, "--payload-mass", "2", "--payload-point", "0,0,0.05"]) == 0
    printed = capsys.readouterr().out
    assert "from the payload run" in printed and "noise level" in printed
    ident = pru_upr.Parameters.from_toml(tmp_path / "id" / "identified.toml")
    # demo_truth keeps the prototype's efficiency 0.9 forward and back
    assert [d.efficiency for d in ident.drives] == pytest.approx([0.9] * 3, rel=0.01)
    assert [d.back_efficiency for d in ident.drives] == pytest.approx([0.9] * 3, rel=0.01)
    assert main([*argv, "--payload-mass", "2"]) == 2
    assert "--payload needs --payload-mass and --payload-point" in capsys.readouterr().err
    bad = ["identify", str(ex / "data.csv"), "--out", str(tmp_path / "id2"), "--known", "platform.m=3"]
    assert main(bad) == 2
    assert "platform.m is not determined" in capsys.readouterr().err
