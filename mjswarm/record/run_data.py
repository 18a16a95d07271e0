"""A finished run's outputs read back as arrays (``summary.json``, ``scenario.json``,
``trajectory.npz`` and the run log), and what ran, in words: the scenario's name with its file,
or the keys changed from the embedded default. Read by :mod:`mjswarm.record.plots`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjswarm.config_schema import to_dict
from mjswarm.record.run_log import load_run_log
from mjswarm.scenario import default_scenario

__all__ = ["RunData", "load_run", "changed_keys", "scenario_title"]


@dataclass
class RunData:
    """A finished run's outputs as arrays (see :class:`mjswarm.record.run_log.RunLog`)."""

    summary: dict[str, Any]
    scenario: dict[str, Any] | None  # scenario.json: the resolved scenario that ran
    time: np.ndarray  # (T,) s, trajectory samples
    poses: np.ndarray  # (T, n, 4) x, y, z m, yaw rad
    log: dict[str, np.ndarray] | None
    meta: dict[str, Any] | None

    @property
    def n(self) -> int:
        return self.poses.shape[1]

    def faulty(self) -> np.ndarray:
        """(n,) bool: robots that were faulty at some sample."""
        if self.log is None or self.meta is None or "faulty" not in self.meta["robot_states"]:
            return np.zeros(self.n, dtype=bool)
        code = self.meta["robot_states"].index("faulty")
        return (
            (self.log["state"] == code).any(axis=0)
            if len(self.log["state"])
            else np.zeros(self.n, dtype=bool)
        )


def load_run(run_dir: Path | str) -> RunData:
    """Read a run folder; FileNotFoundError when summary.json or trajectory.npz is missing."""
    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    with np.load(run_dir / "trajectory.npz") as tr:
        time, poses = tr["time"], tr["poses"]
    loaded = load_run_log(run_dir)
    log, meta = loaded if loaded is not None else (None, None)
    sc_path = run_dir / "scenario.json"
    scenario = json.loads(sc_path.read_text()) if sc_path.is_file() else None
    return RunData(
        summary,
        scenario,
        np.asarray(time, dtype=float),
        np.asarray(poses, dtype=float),
        log,
        meta,
    )


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def changed_keys(scenario: dict[str, Any]) -> list[str]:
    """``key=value`` for every key of a resolved scenario that differs from the embedded
    default (``source`` ignored), in the scenario's key order."""
    base = _flat(json.loads(json.dumps(to_dict(default_scenario()))))
    return [
        f"{k}={json.dumps(v)}"
        for k, v in _flat(scenario).items()
        if k not in ("source", "description") and base.get(k, object()) != v
    ]


def scenario_title(data: RunData) -> str:
    """What ran: the scenario's name with its file, or with the keys changed from the
    embedded default (--set on the default scenario)."""
    sc = data.scenario
    if sc is None:
        return str(data.summary.get("scenario", ""))
    name, source = sc.get("name", ""), str(sc.get("source", ""))
    if source and not source.startswith("<"):
        return f"{name} ({Path(source).name})"
    changed = [c for c in changed_keys(sc) if not c.startswith("name=")]
    if not changed:
        return name
    more = f" (+{len(changed) - 3} more)" if len(changed) > 3 else ""
    return f"{name} with " + ", ".join(changed[:3]) + more
