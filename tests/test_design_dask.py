"""The search on Dask clusters: the same front on 1 and 2 workers, after a killed worker, after an
interrupted and resumed study. The 2-worker cluster is a separately started ``dask scheduler`` and
``dask worker`` on 127.0.0.1 (the way a cluster is used); the 1-worker run starts its own
``LocalCluster`` (``client=None``).

Small studies (6 designs, 3 generations) on a tiny task (18 poses, an 8-point path) keep these to a few tens of seconds.
"""

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pru_upr.design import DesignSpace, Task, optimise

distributed = pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")

pytestmark = pytest.mark.slow

TINY = {"heights": 2, "angles": 3, "path_samples": 8, "plan_grid": 12, "clearance_samples": 2}
STUDY = {"population": 6, "generations": 3, "seed": 3}
#: Columns that depend on the run (wall time), not on the design.
RUN_COLUMNS = ["seconds", "cpu_seconds"]


@pytest.fixture(scope="module")
def space():
    from pru_upr.parameters import Parameters

    return DesignSpace.around(Parameters.paper(), rel=0.2)


@pytest.fixture(scope="module")
def task():
    return Task.paper(**TINY)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def address(tmp_path_factory):
    """A separately started ``dask scheduler`` and ``dask worker`` (2 processes) on 127.0.0.1, as a cluster is used."""
    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path_factory.mktemp("cluster") / "cluster.log", "w")
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        procs.append(
            subprocess.Popen(
                [dask, "worker", addr, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        )
        yield addr
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


@pytest.fixture(scope="module")
def client(address):
    c = distributed.Client(address, timeout="60s")
    c.wait_for_workers(2, timeout=60)
    yield c
    c.close()


@pytest.fixture(scope="module")
def reference(space, task, client):
    return optimise(space, task, client=client, **STUDY)


def same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.drop(columns=RUN_COLUMNS), b.drop(columns=RUN_COLUMNS), check_exact=True)


def test_the_start_is_in_the_first_population_and_the_front_is_pareto(reference, space):
    ev = reference.evaluations
    assert len(ev) == STUDY["population"] * STUDY["generations"]
    np.testing.assert_array_equal(reference.start[space.names].to_numpy(dtype=float), space.start)
    front = reference.front
    assert len(front) >= 1 and front["feasible"].all()
    F = np.stack([front[o] * (-1 if o.startswith("omega") else 1) for o in reference.objectives], axis=-1)
    for i in range(len(F)):  # no front design dominates another
        dominated = np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1)
        assert not dominated.any()
    p = reference.params(0)
    assert p.geometry.l1 == pytest.approx(front.loc[0, "l1"])


def test_same_front_on_one_worker_as_on_two(reference, space, task):
    one = optimise(space, task, client=None, workers=1, **STUDY)  # a LocalCluster of one process
    same(one.front, reference.front)
    same(one.evaluations, reference.evaluations)


def test_same_front_after_a_worker_is_killed_mid_generation(reference, space, task, client):
    client.wait_for_workers(2)
    before = client.run(os.getpid)
    killed: list[int] = []

    def kill_one(gen: int, done: int, total: int) -> None:
        if gen == 2 and done == 1 and not killed:
            pid = sorted(before.values())[0]
            psutil.Process(pid).kill()
            killed.append(pid)

    study = optimise(space, task, client=client, progress=kill_one, **STUDY)
    assert killed, "the kill did not happen"
    client.wait_for_workers(2, timeout=60)
    after = client.run(os.getpid)
    assert killed[0] not in after.values()  # the nanny started a new worker process
    same(study.front, reference.front)
    same(study.evaluations, reference.evaluations)


def test_interrupted_and_resumed_study_gives_the_same_front(reference, space, task, client, tmp_path):
    def interrupt(gen: int, done: int, total: int) -> None:
        if gen == 2 and done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        optimise(space, task, client=client, store=tmp_path, progress=interrupt, **STUDY)
    files = sorted(p.name for p in (tmp_path / "evaluations").iterdir())
    assert files == ["gen-00000.parquet", "gen-00001.parquet"]  # the completed generations are kept
    stored = pd.read_parquet(tmp_path / "evaluations")
    assert len(stored) == 2 * STUDY["population"]
    resumed = optimise(space, task, client=client, store=tmp_path, resume=True, **STUDY)
    same(resumed.front, reference.front)
    same(resumed.evaluations, reference.evaluations)
    # the resumed run evaluated only the missing generations: the stored ones kept their wall times
    first = resumed.evaluations[resumed.evaluations["generation"] < 2]["seconds"].to_numpy()
    np.testing.assert_array_equal(first, stored.sort_values(["generation", "index"])["seconds"].to_numpy())


def test_resume_refuses_a_store_of_another_task(space, task, client, tmp_path):
    from pru_upr.errors import StoreError

    optimise(space, task, client=client, store=tmp_path, population=4, generations=1, seed=0)
    other = Task.paper(**{**TINY, "angles": 2})
    with pytest.raises(StoreError, match="another task"):
        optimise(space, other, client=client, store=tmp_path, resume=True, population=4, generations=2, seed=0)


def test_the_search_on_a_scheduler_address(reference, space, task, address):
    """The address itself (a client of its own), waiting for the 2 workers: the same front."""
    study = optimise(space, task, client=address, workers=2, connect_timeout=30.0, **STUDY)
    same(study.front, reference.front)


def _cli(*args: str) -> list[str]:
    return [str(Path(sys.executable).with_name("pru-upr")), "design", *args]


def test_cli_ctrl_c_keeps_the_completed_generations_and_resume_writes_the_front(address, tmp_path):
    import signal

    out = tmp_path / "study"
    args = ["--population", "4", "--generations", "3", "--scheduler", address, "--out", str(out)]
    proc = subprocess.Popen(_cli(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = out / "evaluations" / "gen-00000.parquet"
    deadline = time.monotonic() + 120
    while not first.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "pru-upr design: interrupted (Ctrl-C)"
    assert first.exists()
    r = subprocess.run(_cli(*args, "--resume"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "12 designs evaluated over 3 generations" in r.stdout
    assert "generation 3/3" in r.stderr  # a progress bar per generation
    front = pd.read_csv(out / "front.csv")
    assert len(front) >= 1
    assert len(list((out / "designs").glob("front-*.toml"))) == len(front)
    assert pd.read_parquet(out / "front.parquet").shape[0] == len(front)
    assert (out / "design_front.png").stat().st_size > 10_000
    assert "Plotly" in (out / "design_front.html").read_text()[:200_000]
    table = (out / "table.md").read_text().splitlines()
    assert table[0].startswith("The starting design and, of the") and table[4].startswith("| start | 259.0 |")
    from pru_upr.parameters import Parameters

    p = Parameters.from_toml(out / "designs" / "front-000.toml")
    assert p.geometry.l1 == pytest.approx(front.loc[0, "l1"])
