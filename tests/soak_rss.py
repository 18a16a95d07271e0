"""Soak test of memory (not collected by pytest; minutes to hours): run ``mjswarm run`` in this
process, exactly as the command line does (its recorders, spill files and save), and sample the
resident set size every ``--every`` simulated seconds.

    python tests/soak_rss.py --duration 86400 --csv runs/soak/rss.csv --out runs/soak/run

Prints the RSS at the end of the first simulated minute, the largest RSS after it and the
growth per simulated hour (least squares over the samples after the first minute); exits 1 when
the largest RSS is more than ``--limit`` MB above the first minute's (Linux: /proc/self/status).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from mjswarm import cli


def rss_mb() -> float:
    """This process's resident set size (MB, 10^6 bytes)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024 / 1e6
    raise RuntimeError("no VmRSS in /proc/self/status")


class RssProbe:
    """Recorder: (sim s, wall s, RSS MB) every ``every`` simulated seconds, appended to ``csv``."""

    def __init__(self, every: float, csv: Path) -> None:
        self.every, self.csv = every, csv
        self.samples: list[tuple[float, float, float]] = []

    def on_start(self, sim) -> None:
        self._next = self.every
        self._t0 = time.perf_counter()
        self._f = self.csv.open("w", buffering=1)
        self._f.write("sim_s,wall_s,rss_mb\n")

    def on_tick(self, sim, tick) -> None:
        if tick.time + 1e-9 >= self._next:
            self._next += self.every
            row = (tick.time, time.perf_counter() - self._t0, rss_mb())
            self.samples.append(row)
            self._f.write(f"{row[0]:.1f},{row[1]:.1f},{row[2]:.2f}\n")

    def on_end(self, sim, result) -> None:
        self._f.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=86400.0, help="simulated seconds")
    p.add_argument("--robots", type=int, default=5)
    p.add_argument("--dynamics", default="kinematic")
    p.add_argument("--every", type=float, default=60.0, help="simulated seconds between samples")
    p.add_argument("--limit", type=float, default=50.0, help="MB allowed above the first minute")
    p.add_argument("--out", type=Path, default=Path("runs/soak/run"))
    p.add_argument("--csv", type=Path, default=Path("runs/soak/rss.csv"))
    args = p.parse_args(argv)
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    probe = RssProbe(args.every, args.csv)
    recorders = cli._recorders
    cli._recorders = lambda a, out: [*recorders(a, out), probe]
    status = cli.main(
        [
            "run",
            "--quiet",
            "--out",
            str(args.out),
            "--set",
            f"run.duration={args.duration}",
            "--set",
            f'run.dynamics="{args.dynamics}"',
            "--set",
            f"swarm.count={args.robots}",
        ]
    )
    s = np.array(probe.samples).reshape(-1, 3)
    if len(s) < 2:
        print("too short to measure", file=sys.stderr)
        return 1
    first = s[0, 2]
    slope = np.polyfit(s[1:, 0], s[1:, 2], 1)[0] * 3600 if len(s) > 2 else float("nan")
    print(
        f"run exit {status}; {s[-1, 0]:.0f} s simulated in {s[-1, 1]:.0f} s; RSS at "
        f"{s[0, 0]:.0f} s {first:.1f} MB, largest after {s[1:, 2].max():.1f} MB "
        f"(+{s[1:, 2].max() - first:.1f} MB), last {s[-1, 2]:.1f} MB; "
        f"slope {slope:+.3f} MB per simulated hour"
    )
    return 0 if s[1:, 2].max() - first <= args.limit else 1


if __name__ == "__main__":
    raise SystemExit(main())
