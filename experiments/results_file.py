"""``DIR/results.csv``: one row per finished run (status ``ok``, ``unstable`` or ``error`` with
its reason), keyed by (point, seed), sorted, rewritten atomically after every run, so that a
sweep run again skips what is done. Metrics and ``wall_s`` (s) are written exactly
(``repr``).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from experiments.registry import Experiment, Point
from experiments.sweep_errors import SweepError
from mjswarm.outputs import write_text_atomic

FINAL = ("ok", "unstable", "error")  # the statuses of a finished run (a row)


def _fmt(value: Any) -> str:
    """A CSV cell: floats by ``repr`` (read back exactly), booleans lower case, None empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _parse_float(text: str) -> float:
    """A float cell; an empty one is NaN."""
    return float(text) if text else math.nan


class ResultsFile:
    """``results.csv``: one row per finished run, keyed by (point, seed), rewritten atomically
    (temporary file + ``os.replace``) after each run."""

    def __init__(self, path: Path, exp: Experiment) -> None:
        self.path = path
        self.exp = exp
        self.params = ["part", *exp.axis_names(), "dynamics"]
        self.metrics = [m.name for m in exp.metrics]
        self.columns = ["point", "seed", *self.params, *self.metrics, "status", "reason", "wall_s"]
        self.rows: dict[tuple[int, int], dict[str, str]] = {}
        self._lines: dict[tuple[int, int], str] = {}  # each row's CSV text, formatted once

    def _keep(self, key: tuple[int, int], cells: dict[str, str]) -> None:
        buf = io.StringIO()
        csv.DictWriter(buf, fieldnames=self.columns, lineterminator="\n").writerow(cells)
        self.rows[key] = cells
        self._lines[key] = buf.getvalue()

    def load(self, points: Sequence[Point]) -> None:
        """Read finished rows; SweepError if the file is another experiment's or grid's."""
        if not self.path.exists():
            return
        with self.path.open(newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames != self.columns:
                raise SweepError(
                    f"{self.path}: columns differ from experiment {self.exp.name!r}'s; "
                    "use another --out"
                )
            for raw in reader:
                if raw["status"] not in FINAL:
                    continue
                pid = int(raw["point"])
                if pid < len(points):
                    expect = self._param_cells(points[pid])
                    if any(raw[k] != v for k, v in expect.items()):
                        raise SweepError(
                            f"{self.path}: point {pid} has other parameters than this "
                            "grid's; use another --out"
                        )
                self._keep((pid, int(raw["seed"])), raw)

    def _param_cells(self, point: Point) -> dict[str, str]:
        return {k: _fmt(point.params.get(k)) for k in self.params}

    def add(self, point: Point, row: dict[str, Any]) -> None:
        cells = {"point": str(point.id), "seed": str(row["seed"]), **self._param_cells(point)}
        cells.update({m: _fmt(float(row[m])) for m in self.metrics})
        cells.update(status=row["status"], reason=row["reason"], wall_s=_fmt(float(row["wall_s"])))
        self._keep((point.id, int(row["seed"])), cells)
        self.write()

    def write(self) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.columns)
        write_text_atomic(
            self.path, buf.getvalue() + "".join(self._lines[k] for k in sorted(self._lines))
        )

    def typed(self, points: Sequence[Point], seeds: Iterable[int]) -> list[dict[str, Any]]:
        """Rows of the current grid and seeds with typed values (parameters from the points)."""
        wanted = set(seeds)
        out = []
        for (pid, seed), raw in sorted(self.rows.items()):
            if pid >= len(points) or seed not in wanted:
                continue
            row: dict[str, Any] = {"point": pid, "seed": seed, **points[pid].params}
            row.update({m: _parse_float(raw[m]) for m in self.metrics})
            row.update(
                status=raw["status"], reason=raw["reason"], wall_s=_parse_float(raw["wall_s"])
            )
            out.append(row)
        return out
