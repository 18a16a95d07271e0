"""Per-tick rows buffered and sent to Rerun one ``send_columns`` call per entity, which costs
far less than one ``log`` call per entity per tick (timelines ``tick`` and ``sim_time``, s)."""

from __future__ import annotations

import numpy as np
import rerun as rr


class Columns:
    """Rows of entities buffered per tick. ``ragged`` entities hold a batch (possibly empty)
    per tick; the others one instance per row (rows may share a tick). ``dt`` s per tick."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.rows: dict[str, tuple[type, bool, list[int], dict[str, list]]] = {}

    def add(
        self, path: str, archetype: type, tick: int, ragged: bool = False, **fields: object
    ) -> None:
        entry = self.rows.get(path)
        if entry is None:
            entry = self.rows[path] = (archetype, ragged, [], {k: [] for k in fields})
        entry[2].append(tick)
        for k, v in fields.items():
            entry[3][k].append(v)

    def send(self, rec: rr.RecordingStream) -> None:
        """Send every buffered row and empty the buffers."""
        for path, (archetype, ragged, ticks, fields) in self.rows.items():
            if not ticks:
                continue
            t = np.asarray(ticks, dtype=np.int64)
            if ragged:
                lengths = [len(v) for v in next(iter(fields.values()))]
                joined = {
                    k: [x for row in v for x in row]
                    if isinstance(v[0], list)
                    else np.concatenate(v)
                    for k, v in fields.items()
                }
                columns = archetype.columns(**joined).partition(lengths)
            else:
                columns = archetype.columns(**{k: np.asarray(v) for k, v in fields.items()})
            rec.send_columns(
                path,
                indexes=[
                    rr.TimeColumn("tick", sequence=t),
                    rr.TimeColumn("sim_time", duration=t * self.dt),
                ],
                columns=columns,
            )
            ticks.clear()
            for v in fields.values():
                v.clear()
