"""Speed and peak memory of ``Trajectory.from_csv`` on a large file, as ratios to issue 16's targets.

Run: ``.venv/bin/python bench/csv_read.py [--rows N]``. Writes N rows (default 1,000,000) of the
paper helix with ``Trajectory.to_csv`` (17 significant digits, about 200 bytes a row) to a
temporary folder, then reads it back in a fresh process, so that the memory figures are that
read's alone:

- rows/s: best of ``--repeats`` reads; target at least 500,000 rows/s;
- peak memory: numpy's allocations (tracemalloc) plus the peak of Arrow's memory pool (which
  tracemalloc does not see), over the bytes of the trajectory's arrays; target at most 3x.

The line-by-line reader (the fallback for files pyarrow refuses) is timed on the first 100,000
rows for comparison.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import pru_upr

_READ = """
import json, sys, time, tracemalloc
from pathlib import Path
import pyarrow as pa
from pru_upr import trajectory as T
path, repeats = Path(sys.argv[1]), int(sys.argv[2])
tracemalloc.start()
t0 = time.perf_counter()
traj, lines = T.read_csv(path)
first = time.perf_counter() - t0
_, peak = tracemalloc.get_traced_memory()
arrow_peak = pa.default_memory_pool().max_memory()
nbytes = sum(a.nbytes for a in (traj.t, traj.eta, traj.eta_dot, traj.eta_ddot))
tracemalloc.stop()
n = len(traj)
del traj, lines
best = first
for _ in range(repeats - 1):
    t0 = time.perf_counter()
    T.read_csv(path)
    best = min(best, time.perf_counter() - t0)
small = path.with_name("small.csv")
with path.open() as src, small.open("w") as dst:
    for k, line in enumerate(src):
        if k > 100_000:
            break
        dst.write(line)
hdr = T._read_header(small)
t0 = time.perf_counter()
T._read_csv_by_line(small, hdr, [hdr.index(c) for c in T.CSV_COLUMNS])
slow = (time.perf_counter() - t0) / 100_000
print(json.dumps({"rows": n, "best": best, "peak": peak, "arrow": arrow_peak, "nbytes": nbytes, "slow": slow}))
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "traj.csv"
        pru_upr.paper_helix(samples=args.rows).to_csv(path)
        size = path.stat().st_size
        out = subprocess.run(
            [sys.executable, "-c", _READ, str(path), str(args.repeats)], capture_output=True, text=True, check=True
        )
    r = json.loads(out.stdout)
    rate = r["rows"] / r["best"]
    mem = (r["peak"] + r["arrow"]) / r["nbytes"]
    print(f"CSV read, {r['rows']:,} rows, {size / 1e6:.0f} MB file, pyarrow {__import__('pyarrow').__version__}")
    print(f"{'measurement':<52} {'value':>14} {'ratio':>10} {'target':>10}")
    print(f"{'Trajectory.from_csv rows per second':<52} {rate:14,.0f} {rate / 500_000:9.2f}x {'>= 1x':>10}")
    print(
        f"{'peak memory (numpy + Arrow pool) / array bytes':<52} "
        f"{(r['peak'] + r['arrow']) / 1e6:11.0f} MB {mem:9.2f}x {'<= 3x':>10}"
    )
    print(f"{'  numpy (tracemalloc) / Arrow pool peak':<52} {r['peak'] / 1e6:6.0f} / {r['arrow'] / 1e6:.0f} MB")
    slow = 1.0 / r["slow"]
    print(f"{'line-by-line reader (fallback), rows per second':<52} {slow:14,.0f} {slow / rate:9.2f}x")
    print("all targets met" if rate >= 500_000 and mem <= 3 else "SOME TARGETS MISSED")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
