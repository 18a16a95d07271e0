"""The ``mjswarm view`` command: arguments and what it runs (:mod:`mjswarm.view.live`).

Exit status: 0 when the run reached its duration or the window was closed, 1 when the run
became unstable or was interrupted (Ctrl-C), 2 when no window can open here (one ``error:`` line naming the alternatives)
or the scenario is bad.

mujoco 4.0.1's passive viewer can crash at interpreter exit after ``close()`` (seen under
Xvfb: a segmentation fault in GLFW's teardown). Once a viewer has opened, this command flushes
its output and ends the process with ``os._exit``, so the exit status is the run's, never the
teardown's.
"""

from __future__ import annotations

import argparse
import os
import sys

from mjswarm.cli_options import add_set_option
from mjswarm.scenario import load_scenario

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

DESCRIPTION = (
    "Watch a scenario run live in MuJoCo's interactive viewer (the embedded default, thesis "
    "Table 11, when none is given): robots coloured by allocation state (free, manager, "
    "worker, faulty) with their ids, primary-sensor rings, task sources, communication links "
    "and the selected robot's force arrows. Keys: Space pause/resume, Enter one tick while "
    "paused, +/- speed, Up/Down select a robot; MuJoCo's own keys and mouse move the camera. "
    "Needs a display (or xvfb-run); without one, record with `mjswarm run --video` or "
    "`--rerun`. Exit status: 0 ok or window closed, 1 the run failed (unstable), 2 bad input "
    "or no display."
)


def _speed(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 <= value <= 1024:  # also rejects NaN
        raise argparse.ArgumentTypeError(
            f"expected simulated seconds per wall second in [0, 1024] (0: as fast as possible), got {text!r}"
        )
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", nargs="?", help="scenario TOML file (default: the embedded Table 11 scenario)"
    )
    add_set_option(p, "override a scenario key, e.g. --set run.duration=60")
    p.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="X",
        help="simulated seconds per wall second (default: 1, real time; 0: as fast as possible)",
    )
    p.add_argument(
        "--select", type=int, default=0, metavar="ID", help="robot whose forces are drawn first"
    )


def command(args: argparse.Namespace) -> int:
    # lazy: these load mujoco, which `mjswarm` must not import before a subcommand picks MUJOCO_GL
    from mjswarm.view.live import ViewError, run_live, window_problem

    problem = window_problem()  # before the scenario is built: the answer comes at once
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from mjswarm.sim import Simulation  # lazy: mujoco (see above)

    scenario = load_scenario(args.scenario, list(args.overrides))
    sim = Simulation(scenario)
    if not 0 <= args.select < sim.n:
        print(
            f"error: --select {args.select}: expected a robot id in [0, {sim.n - 1}]",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    try:
        result = run_live(sim, scenario.run.duration, speed=args.speed, selected=args.select)
    except ViewError as err:
        print(f"error: {err}", file=sys.stderr)
        return _end(EXIT_BAD_INPUT)
    rtf = result.sim_time / result.wall_time if result.wall_time > 0 else float("inf")
    print(
        f"{result.status}: {result.sim_time:.1f} s simulated in {result.wall_time:.1f} s "
        f"(x{rtf:.2f}), {result.ticks} ticks",
        file=sys.stderr,
    )
    if result.status in ("unstable", "interrupted"):
        print(f"error: run {result.status}: {result.reason}", file=sys.stderr)
        return _end(EXIT_FAILED)
    return _end(EXIT_OK)


def _end(code: int) -> int:
    """End the process now with ``code`` (see the module doc): the viewer's teardown at
    interpreter exit cannot change it."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
