"""``pru-upr track``: closed-loop tracking of a trajectory with sampled controllers (:mod:`pru_upr.control`).

Prints one summary row per controller and writes ``track_<controller>.csv``, ``tool_error.png``
and (unless ``--no-html``) the viewer page ``track.html`` of the last controller's run (its title
and the output line name that controller), with the reference tool path beside the actual one.
"torque use" is the largest |motor torque| / peak torque over the run: the torque for the force
applied, the armature's acceleration and friction included, through the drive's efficiency.
"""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pru_upr.cli._common import announce, at_file_line, load_params, load_trajectory_with_lines
from pru_upr.control import CONTROLLER_NAMES as CONTROLLERS

log = logging.getLogger("pru_upr")



def add_parser(subparsers: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``track``."""
    s = subparsers.add_parser("track", parents=list(parents), help="closed-loop tracking with a sampled controller")
    s.add_argument("--trajectory", default="paper", help="'paper' (eq. 48) or a trajectory CSV")
    s.add_argument(
        "--controller",
        action="append",
        choices=CONTROLLERS,
        help="pd, ff-pd or computed-torque; repeat to compare (default: all three)",
    )
    s.add_argument("--model-params", metavar="FILE", help="the controller's parameter set (TOML); default the plant's")
    s.add_argument("--rate", type=float, default=1000.0, help="sample rate in Hz (default 1000)")
    s.add_argument(
        "--dt", type=float, default=None, metavar="SECONDS",
        help="RK4 step, at most 1e-3 and dividing 1/rate (default: the largest such step)",
    )  # fmt: skip
    s.add_argument(
        "--inertia-scale", type=float, default=1.0,
        help="scale the plant's principal moments (Table 1) by this factor, not the model's (default 1)",
    )  # fmt: skip
    s.add_argument("--solver", choices=("screw", "pinocchio"), default="screw")
    s.add_argument(
        "--max-samples", type=int, default=1_000_000, metavar="N",
        help="budget: most control samples of a run (default 1,000,000); more are refused with their estimate",
    )  # fmt: skip
    s.add_argument("--out", default="out/track", help="output folder (default out/track)")
    s.add_argument("--no-html", action="store_true", help="skip the viewer page (track.html)")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Track a trajectory with each controller: summaries, one CSV each, tool_error.png, track.html."""
    from pru_upr import budget, plots
    from pru_upr.control import SAMPLE_COST, check_rate, refuse_built_computed_torque, scale_inertias
    from pru_upr.parameters import Parameters
    from pru_upr.robot import Robot
    from pru_upr.trajectory import Trajectory, paper_helix

    plant = load_params(args)
    model = Parameters.from_toml(args.model_params) if args.model_params else plant
    if args.inertia_scale != 1.0:
        plant = scale_inertias(plant, args.inertia_scale)
    robot = Robot(plant)
    rate, dt, _ = check_rate(args.rate, args.dt)  # before any output: a bad rate is one line and exit 2
    if args.trajectory == "paper":
        n = math.floor(0.6 * rate + 1e-9)  # the helix's samples at the rate, within its 0.6 s
        est = budget.check(
            f"track(rate={rate:g} Hz) of the 0.6 s helix", n, SAMPLE_COST, args.max_samples, "--max-samples",
            "track at a lower rate", name="rate",
        )  # fmt: skip
        ref = paper_helix(np.arange(n + 1) / rate, H=plant.geometry.H)
        lines = np.arange(2, len(ref) + 2)
    else:
        ref, lines = load_trajectory_with_lines(args.trajectory, 0, robot)
        est = budget.estimate(max(1.0, ref.duration * rate), SAMPLE_COST)
    names = list(dict.fromkeys(args.controller or CONTROLLERS))
    for name in names:  # before any run: a refused controller is one line and exit 2
        refuse_built_computed_torque(name, model, args.solver)
    total = budget.estimate(est.items * len(names), SAMPLE_COST)
    announce("track", f"{len(names)} run(s) of {est.items:,.0f} control samples", total)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: list[Any] = []
    for name in names:  # each once, in the order given
        log.info("tracking with %s", name)
        with at_file_line(args.trajectory, lines):  # a refused reference sample by its file line
            r = robot.track(ref, name, rate=rate, dt=dt, model=model, solver=args.solver, max_samples=args.max_samples)
        if not results:  # the header once the first run is in (an error above prints nothing else)
            print(f"{'controller':<16} {'max error [m]':>14} {'RMS error [m]':>14} {'torque use':>11} "
                  f"{'saturated':>10}")  # fmt: skip
        results.append(r)
        s = r.summary
        print(f"{name:<16} {s.max_tool_error:14.3e} {s.rms_tool_error:14.3e} {100 * s.max_torque_use:10.1f}% "
              f"{s.saturated_samples:10d}")  # fmt: skip
        if r.stop_reason:
            print(f"  {name}: {r.stop_reason}")
    if any(r.summary.max_torque_use > 1.0 and r.summary.saturated_samples for r in results):
        print("  torque use: largest |motor torque| / peak torque, for the force applied with the armature and "
              "friction; above 100 % only where the force was clipped at saturation (the clip holds the force, "
              "the torque adds the efficiency loss on the armature's share)")  # fmt: skip
    written = [r.to_csv(out / f"track_{r.controller}.csv") for r in results]
    written.append(plots.plot_tool_error(results, out / "tool_error.png"))
    if not args.no_html:
        from pru_upr import viewer

        last = results[-1]
        names = [r.controller for r in results]
        title = f"pru-upr track: the {last.controller} run" + (
            f" (the last of {', '.join(names)}; --controller picks one)" if len(names) > 1 else ""
        )
        motion = Trajectory(last.t, last.eta, last.eta_dot, np.zeros_like(last.eta))
        page = viewer.export_html(motion, out / "track.html", plant, reference=last.tool_reference, title=title)
        written.append(page)
    for path in written:
        print(f"wrote {path}" + (f" (the {results[-1].controller} run)" if path.name == "track.html" else ""))
    return 0
