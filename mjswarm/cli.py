"""Command line: ``mjswarm run``, ``mjswarm view``, ``mjswarm bench``, ``mjswarm experiment``,
``mjswarm plot``, ``mjswarm validate``.

Exit status: 0 success, 1 the run itself failed (unstable, interrupted), 2 bad input (one line
``error: ...`` on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from importlib.metadata import version
from pathlib import Path

from experiments import experiment_command, validate
from mjswarm import __version__
from mjswarm.cli_options import add_set_option
from mjswarm.config_schema import ScenarioError
from mjswarm.interrupts import ignore_signals_until_exit, signals_held, stop_on_signals
from mjswarm.outputs import write_text_atomic
from mjswarm.progress import ProgressBar
from mjswarm.record.rerun_viewer import parse_address, parse_stride
from mjswarm.record.run_log import RunLog
from mjswarm.record.video import (
    VideoError,
    VideoRecorder,
    parse_camera,
    parse_positive,
    parse_size,
    prepare_gl,
)
from mjswarm.scenario import load_scenario
from mjswarm.scenario_files import DEFAULT_SOURCE
from mjswarm.scenario_overrides import blame_overrides
from mjswarm.view import command as view_command

# Imported where used, not here: the modules that load mujoco (mjswarm.sim, mjswarm.bench),
# because `mjswarm run --video` must pick MUJOCO_GL before mujoco is first imported, and the
# heavy optional recorders (rerun, matplotlib).

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one ``error:`` line with exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run a scenario",
        description=(
            "Run a scenario (the embedded default, thesis Table 11, when none is given) and write "
            "DIR/summary.json. Exit status: 0 ok, 1 the run failed (unstable), 2 bad input."
        ),
    )
    p.add_argument(
        "scenario", nargs="?", help="scenario TOML file (default: the embedded Table 11 scenario)"
    )
    add_set_option(p, "override a scenario key, e.g. --set run.duration=60")
    p.add_argument(
        "--out",
        metavar="DIR",
        type=_arg_type(parse_out_dir, "DIR"),
        default="runs/latest",
        help="output folder for summary.json and trajectory.npz (default: runs/latest)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--dump-mjcf", metavar="FILE", help="write the compiled world's MJCF XML to FILE"
    )
    p.add_argument("--duration", type=float, metavar="S", help="shorthand for --set run.duration=S")
    _add_record_options(p)
    p.set_defaults(func=cmd_run)


def parse_out_dir(text: str) -> str:
    """An output folder name: not empty (that would write into the current folder)."""
    if not text.strip():
        raise ValueError("expected a folder name, got an empty string")
    if "\0" in text:
        raise ValueError("expected a folder name without a NUL character")
    return text


def _arg_type(parse, name: str):
    def convert(text: str):
        try:
            return parse(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    convert.__name__ = name
    return convert


def _add_record_options(p: argparse.ArgumentParser) -> None:
    """Rerun recording and video options of ``mjswarm run`` (mjswarm.record)."""
    g = p.add_argument_group("recording")
    g.add_argument(
        "--rerun", metavar="FILE.rrd", help="write a Rerun recording of the run to FILE.rrd"
    )
    g.add_argument(
        "--rerun-spawn",
        action="store_true",
        help="also stream to a Rerun viewer it starts on 127.0.0.1 (or finds there); "
        "waits at most 15 s for it, then records to the file only",
    )
    g.add_argument(
        "--rerun-connect",
        nargs="?",
        const="127.0.0.1",
        type=_arg_type(parse_address, "address"),
        metavar="ADDR",
        help="stream live to a running Rerun viewer (start one with `rerun`) at HOST[:PORT] "
        "(default 127.0.0.1:9876); waits at most 5 s for it, then records to the file only",
    )
    g.add_argument(
        "--rerun-every",
        type=_arg_type(parse_stride, "stride"),
        default=1,
        metavar="N",
        help="log poses, forces, sensing and series every N control ticks (default: 1); "
        "events every tick",
    )
    g.add_argument(
        "--video",
        metavar="FILE.mp4",
        help="render an H.264 MP4 offscreen (MUJOCO_GL=egl, else osmesa)",
    )
    g.add_argument(
        "--video-fps",
        type=_arg_type(parse_positive, "fps"),
        default=30.0,
        metavar="FPS",
        help="video frame rate (default: 30)",
    )
    g.add_argument(
        "--video-size",
        type=_arg_type(parse_size, "size"),
        default=(960, 540),
        metavar="WxH",
        help="video size in pixels, even numbers (default: 960x540)",
    )
    g.add_argument(
        "--video-speed",
        type=_arg_type(parse_positive, "speed"),
        default=10.0,
        metavar="X",
        help="simulated seconds per second of video (default: 10)",
    )
    g.add_argument(
        "--camera",
        type=_arg_type(parse_camera, "camera"),
        default="top",
        metavar="top|orbit|track:ID|follow:ID",
        help=(
            "video camera: top-down over the region, orbiting it, looking at robot ID, or "
            "following behind robot ID (default: top)"
        ),
    )


def _recorders(args: argparse.Namespace, out: Path) -> list:
    """The recorders a run attaches: always the run log; Rerun and video when asked for."""
    recorders: list = [RunLog(out)]
    if args.rerun or args.rerun_spawn or args.rerun_connect:
        from mjswarm.record.rerun import RerunRecorder  # lazy: the Rerun SDK, only when asked

        recorders.append(
            RerunRecorder(
                args.rerun,
                spawn=args.rerun_spawn,
                connect=args.rerun_connect,
                every=args.rerun_every,
            )
        )
    if args.video:
        recorders.append(
            VideoRecorder(
                args.video,
                fps=args.video_fps,
                size=args.video_size,
                camera=args.camera,
                speed=args.video_speed,
            )
        )
    return recorders


def _add_bench(sub: argparse._SubParsersAction) -> None:
    from mjswarm.bench import add_arguments  # lazy: mujoco (see the imports)

    p = sub.add_parser(
        "bench",
        help="measure simulation speed",
        description=(
            "Robot-seconds simulated per wall-second per core for 5, 50, 200 and 1,000 robots on "
            "each backend, and the ratio of the full loop to raw mj_step on the same model, "
            "measured side by side in one process per case."
        ),
    )
    add_arguments(p)
    p.set_defaults(func=cmd_bench)


def _add_experiment(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="run a thesis study (a sweep) and report it beside the thesis",
        description=experiment_command.EXPERIMENT_HELP,
    )
    experiment_command.add_arguments(p)
    p.set_defaults(func=experiment_command.command)


def _add_view(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view", help="watch a scenario run live", description=view_command.DESCRIPTION
    )
    view_command.add_arguments(p)
    p.set_defaults(func=view_command.command)


def _add_validate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="run the thesis's §6.2-6.5 studies and check every number (validation.md)",
        description=validate.VALIDATE_HELP,
    )
    validate.add_arguments(p)
    p.set_defaults(func=validate.command)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mjswarm", description="MuJoCo swarm simulator (Akın 2005)")
    parser.add_argument("--version", action="version", version=version_line())
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_run(sub)
    _add_view(sub)
    _add_bench(sub)
    _add_plot(sub)
    _add_experiment(sub)
    _add_validate(sub)
    return parser


def version_line() -> str:
    """``mjswarm X.Y.Z (mujoco A.B.C, Python D.E)`` from the installed package metadata."""
    py = ".".join(str(v) for v in sys.version_info[:3])
    return f"mjswarm {__version__} (mujoco {version('mujoco')}, Python {py})"


def final_line(
    result, out: Path, args: argparse.Namespace, video_speed: float | None = None
) -> str:
    """The last line of ``mjswarm run``: the outcome and every file the run wrote;
    ``video_speed`` is the speed-up the video actually plays (whole ticks per frame)."""
    rate = result.sim_time / result.wall_time if result.wall_time > 0 else float("inf")
    names = ("summary.json", "scenario.json", "trajectory.npz", "timeseries.npz", "timeseries.json")
    wrote = [n for n in names if (out / n).is_file()]
    parts = [f"{out}/{{{', '.join(wrote)}}}"]
    if args.video and Path(args.video).is_file():
        speed = args.video_speed if video_speed is None else video_speed
        parts.append(f"video {args.video} ({speed:g}× speed-up, {args.video_fps:g} fps)")
    if args.rerun and Path(args.rerun).is_file():
        parts.append(f"Rerun {args.rerun}")
    return (
        f"{result.status}: {result.sim_time:.1f} s simulated in {result.wall_time:.1f} s "
        f"({rate:.1f}× real time) → " + "; ".join(parts)
    )


def cmd_run(args: argparse.Namespace) -> int:
    with stop_on_signals() as stop:
        return _run(args, stop)


def _run(args: argparse.Namespace, stop) -> int:
    """``mjswarm run`` under :func:`mjswarm.interrupts.stop_on_signals` (``stop`` is set by
    SIGINT/SIGTERM/SIGHUP; the run ends after the current tick with status "interrupted")."""
    if args.video:  # choose the offscreen GL backend before mujoco is first imported
        prepare_gl()
    from mjswarm.sim import Simulation  # lazy: mujoco, after the GL backend is chosen

    overrides = list(args.overrides)
    if args.duration is not None:
        overrides.append(f"run.duration={args.duration}")
    scenario = load_scenario(args.scenario, overrides)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)  # fail on a bad --out before, not after, the run
    sim = Simulation(scenario, recorders=_recorders(args, out))
    sim.spill_to(out)  # the trajectory goes to disk as it grows
    terrain = sim.terrain_summary()
    if terrain["hfield_rms_error_m"] is not None:
        print(
            f"note: terrain hfield {terrain['hfield_shape'][0]}×{terrain['hfield_shape'][1]} vs "
            f"mesh: RMS error {terrain['hfield_rms_error_m']:.3f} m, max "
            f"{terrain['hfield_max_error_m']:.3f} m (at cell centres)",
            file=sys.stderr,
        )
    if args.dump_mjcf:
        write_text_atomic(Path(args.dump_mjcf), sim.world.xml)
    # summary.json is written last: a folder without one holds no finished save
    (out / "summary.json").unlink(missing_ok=True)
    bar = None if args.quiet else ProgressBar(scenario.run.duration, "run")

    def each_tick(sim_t: float, wall_s: float) -> None:
        if bar:
            bar.update(sim_t, wall_s)
        if stop:
            raise KeyboardInterrupt  # Simulation.run: status "interrupted"

    try:
        result = sim.run(progress=each_tick)
    finally:
        if bar:
            bar.close()
    if result.status == "interrupted" and stop:
        result.reason = f"{stop.name()} at t={result.sim_time:.1f} s"
        result.summary["reason"] = result.reason
    with signals_held():  # a second signal waits until every file is complete
        sim.save_outputs(out, result)
    if stop:  # stopped by a signal: a later one changes nothing, up to the exit
        ignore_signals_until_exit()
    for note in (n for r in sim.recorders for n in getattr(r, "notes", ())):
        print(f"note: {note}", file=sys.stderr)
    if not args.quiet:
        played = [r.played for r in sim.recorders if hasattr(r, "played")]
        print(final_line(result, out, args, played[0] if played else None), file=sys.stderr)
    if result.status != "ok":
        print(f"error: run {result.status}: {result.reason}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _add_plot(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="draw a finished run's figures",
        description=(
            "Draw the thesis's figures (paths, coverage map, fitness, tasks) from RUN_DIR's summary.json, "
            "trajectory.npz and timeseries.npz into RUN_DIR/figures/ (or --out)."
        ),
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="output folder of a finished `mjswarm run`")
    p.add_argument("--out", metavar="DIR", help="folder for the PNGs (default: RUN_DIR/figures)")
    p.set_defaults(func=cmd_plot)


def cmd_plot(args: argparse.Namespace) -> int:
    from mjswarm.record.plots import make_figures  # lazy: matplotlib, only for plots

    report = make_figures(args.run_dir, args.out)
    for note in report.notes:
        print(f"note: {note}", file=sys.stderr)
    for path in report.written:
        print(path)
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from mjswarm.bench import main as bench_main  # lazy: mujoco (see the imports)

    return bench_main(args)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as err:
        if args.func is cmd_run:  # an error found building the world may be an override's
            err = blame_overrides(err, args.scenario or DEFAULT_SOURCE, args.overrides)
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except VideoError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as err:
        where = f"{err.filename}: " if err.filename else ""
        print(f"error: {where}{err.strerror or err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # before a command installed its own handling
        print("error: interrupted", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    raise SystemExit(main())
