"""Command line: ``mjswarm run``, ``mjswarm bench``.

Exit status: 0 success, 1 the run itself failed (unstable, interrupted), 2 bad input (one line
``error: ...`` on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from mjswarm.config_schema import ScenarioError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one ``error:`` line with exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a scenario", description=(
        "Run a scenario (the embedded default, thesis Table 11, when none is given) and write "
        "DIR/summary.json. Exit status: 0 ok, 1 the run failed (unstable), 2 bad input."))
    p.add_argument("scenario", nargs="?", help="scenario TOML file (default: the embedded Table 11 scenario)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set run.duration=60 (repeatable; VALUE is TOML)")
    p.add_argument("--out", metavar="DIR", default="runs/latest",
                   help="output folder for summary.json and trajectory.npz (default: runs/latest)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--dump-mjcf", metavar="FILE", help="write the compiled world's MJCF XML to FILE")
    p.add_argument("--duration", type=float, metavar="S", help="shorthand for --set run.duration=S")
    p.set_defaults(func=cmd_run)


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="measure simulation speed", description=(
        "Robot-seconds simulated per wall-second per core for 5, 50 and 200 robots, and the "
        "ratio of the full loop to raw mj_step on the same model, measured side by side."))
    p.add_argument("--robots", type=int, nargs="+", default=[5, 50, 200], help="robot counts")
    p.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per case")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=cmd_bench)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mjswarm", description="MuJoCo swarm simulator (Akın 2005)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_run(sub)
    _add_bench(sub)
    return parser


def cmd_run(args: argparse.Namespace) -> int:
    from mjswarm.progress import ProgressBar
    from mjswarm.scenario import load_scenario
    from mjswarm.sim import Simulation

    overrides = list(args.overrides)
    if args.duration is not None:
        overrides.append(f"run.duration={args.duration}")
    scenario = load_scenario(args.scenario, overrides)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)  # fail on a bad --out before, not after, the run
    sim = Simulation(scenario)
    if args.dump_mjcf:
        Path(args.dump_mjcf).write_text(sim.world.root.to_xml_string())
    bar = None if args.quiet else ProgressBar(scenario.run.duration, "run")
    try:
        result = sim.run(progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    sim.save_outputs(out, result)
    if not args.quiet:
        print(f"{result.status}: {result.sim_time:.1f} s simulated in {result.wall_time:.1f} s "
              f"→ {out / 'summary.json'}", file=sys.stderr)
    if result.status != "ok":
        print(f"error: run {result.status}: {result.reason}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from mjswarm.bench import format_table, run_bench

    report = run_bench(args.robots, args.seconds)
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as err:
        print(f"error: {err.filename or ''}: {err.strerror or err}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
