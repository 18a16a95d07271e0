"""Two code trees' whole simulation loops timed back to back (``python -m mjswarm.bench_pairs``).

On a shared or throttled machine one process's speed drifts (this project's 2-core machine
switches between a fast and a slow state, up to 2× apart), so two ``mjswarm bench`` runs an
hour apart do not compare. This times ``Simulation.run`` of the bench world
(``mjswarm.bench.bench_scenario``) from two checkouts, alternating A, B, A, B, … in fresh
processes (each started in its tree with ``PYTHONPATH`` set to it; the child checks that it
imported that tree's code), and prints each pair and the ratios B / A.

Each run is CPU time per robot per control tick (µs), the build excluded and the garbage
collector run once after it. Each tree first runs once untimed (2 robots, 0.2 s), so that
its compile caches (Python bytecode, numba's compiled kernels) are filled before any
measured run: a first run would otherwise pay the kernels' compile. The timed code is only ``bench_scenario`` and ``Simulation``,
so any two trees that have them compare, older ones included.

``--instructions`` counts instead of timing, which no other load or machine state changes:
each tree's run under Valgrind's callgrind (Debian ``valgrind``; ~50× slower) at two
lengths, ``--seconds`` and twice that, and the difference of the instructions executed
("Collected" Ir) per robot per tick of the longer run's extra ticks (the build, imports and
first ticks cancel), after one uncounted run under callgrind that fills numba's cache for the
CPU Valgrind presents.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

from mjswarm.bench import bench_scenario

# Each child runs in its tree (``cwd``) with the tree on PYTHONPATH: ``python -c`` puts the
# working directory first on sys.path, so a child started in another checkout would import
# that checkout's code, not its tree's. The child checks which code it imported.
_WHICH = """
import os, sys
import mjswarm
tree = os.path.realpath(os.environ["PYTHONPATH"])
if not os.path.realpath(mjswarm.__file__).startswith(tree + os.sep):
    sys.exit(f"imported {mjswarm.__file__}, not the tree {tree}")
"""

# run in the child, against its tree: µs of CPU per robot-tick of the whole loop
_CHILD = (
    _WHICH
    + """
import gc, sys, time
from mjswarm.bench import bench_scenario
from mjswarm.sim import Simulation
n, secs, dyn = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
sim = Simulation(bench_scenario(n, secs, dyn))
gc.collect()
t = time.process_time()
sim.run()
dt = time.process_time() - t
print(dt * 1e6 / (n * round(secs * sim.scenario.run.control_hz)))
"""
)


def loop_us(tree: Path, robots: int, seconds: float, dynamics: str) -> float:
    """CPU µs per robot-tick of one run of the bench world's loop with the code in ``tree``."""
    env = dict(
        os.environ, PYTHONPATH=str(tree.resolve()), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1"
    )
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(robots), str(seconds), dynamics],
        env=env,
        cwd=tree,
        capture_output=True,
        text=True,
    )
    if out.returncode:
        raise RuntimeError(f"{tree}: {robots} robots exited {out.returncode}: {out.stderr[-800:]}")
    return float(out.stdout.strip().splitlines()[-1])


_RUN = (
    _WHICH
    + """
import sys
from mjswarm.bench import bench_scenario
from mjswarm.sim import Simulation
Simulation(bench_scenario(int(sys.argv[1]), float(sys.argv[2]), sys.argv[3])).run()
"""
)
_COLLECTED = re.compile(r"Collected\s*:\s*(\d+)")


def collected(valgrind_stderr: str) -> int:
    """The instructions callgrind counted ("Collected : N" of its summary)."""
    found = _COLLECTED.findall(valgrind_stderr)
    if not found:
        raise RuntimeError("no 'Collected' line in callgrind's output")
    return int(found[-1])


def instructions(tree: Path, robots: int, seconds: float, dynamics: str) -> float:
    """Instructions per robot-tick of the bench world's loop with the code in ``tree``: two
    runs under callgrind, ``seconds`` and 2 × ``seconds`` long, and their difference over the
    extra robot-ticks. A first, uncounted run under callgrind (2 robots, 0.2 s) fills numba's
    cache for the CPU Valgrind presents, which is not the host's: otherwise the first counted
    run would compile the kernels and the second load them."""
    env = dict(
        os.environ, PYTHONPATH=str(tree.resolve()), PYTHONHASHSEED="0", OPENBLAS_NUM_THREADS="1"
    )
    counts = []
    for length in (None, seconds, 2 * seconds):
        run = (2, 0.2) if length is None else (robots, length)
        out = subprocess.run(
            ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null"]
            + [sys.executable, "-c", _RUN, str(run[0]), str(run[1]), dynamics],
            env=env,
            cwd=tree,
            capture_output=True,
            text=True,
        )
        if out.returncode:
            tail = "\n".join(out.stderr.splitlines()[-15:])
            raise RuntimeError(
                f"{tree}: {run[0]} robots, {run[1]} s under callgrind exited {out.returncode}:\n"
                + tail
            )
        if length is not None:
            counts.append(collected(out.stderr))
    ticks = round(seconds * bench_scenario(robots, seconds, dynamics).run.control_hz)
    return (counts[1] - counts[0]) / (robots * ticks)


def pairs(
    a: Path, b: Path, robots: int, seconds: float, dynamics: str, count: int
) -> list[tuple[float, float]]:
    """``count`` (A, B) timings, A then B each time (µs per robot-tick)."""
    return [
        (loop_us(a, robots, seconds, dynamics), loop_us(b, robots, seconds, dynamics))
        for _ in range(count)
    ]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mjswarm.bench_pairs", description=__doc__)
    p.add_argument("a", type=Path, help="first code tree (e.g. a `git archive` of main)")
    p.add_argument("b", type=Path, help="second code tree")
    p.add_argument("--robots", type=int, nargs="+", default=[5, 200, 1000])
    p.add_argument("--seconds", type=float, nargs="+", default=[60.0, 5.0, 3.0])
    p.add_argument("--dynamics", default="kinematic", choices=["kinematic", "mujoco"])
    p.add_argument("--pairs", type=int, default=5)
    p.add_argument(
        "--instructions",
        action="store_true",
        help="count instructions per robot-tick under callgrind instead of timing (one pair)",
    )
    args = p.parse_args(argv)
    if len(args.seconds) != len(args.robots):
        p.error("give one --seconds per --robots")
    for tree in (args.a, args.b):
        if not (tree / "mjswarm" / "sim.py").is_file():
            p.error(f"{tree}: not a code tree (no mjswarm/sim.py)")
    if args.instructions:
        if shutil.which("valgrind") is None:
            p.error("--instructions needs Valgrind (Debian: apt-get install valgrind)")
        print(f"{'robots':>6} {'A instr':>10} {'B instr':>10} {'B / A':>6}")
        for robots, seconds in zip(args.robots, args.seconds, strict=True):
            x, y = (instructions(t, robots, seconds, args.dynamics) for t in (args.a, args.b))
            print(f"{robots:>6} {x:10.0f} {y:10.0f} {y / x:6.3f}", flush=True)
        return 0
    for tree in (args.a, args.b):  # untimed: fill each tree's bytecode and numba caches
        loop_us(tree, 2, 0.2, args.dynamics)
    print(f"{'robots':>6} {'A µs':>8} {'B µs':>8} {'B / A':>6}")
    for robots, seconds in zip(args.robots, args.seconds, strict=True):
        got = pairs(args.a, args.b, robots, seconds, args.dynamics, args.pairs)
        for x, y in got:
            print(f"{robots:>6} {x:8.1f} {y:8.1f} {y / x:6.3f}", flush=True)
        ratios = [y / x for x, y in got]
        best = min(y for _, y in got) / min(x for x, _ in got)
        print(f"{robots:>6} median B / A {statistics.median(ratios):.3f}, min B / min A {best:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
