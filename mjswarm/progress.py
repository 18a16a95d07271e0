"""Progress on stderr: a bar over simulated time (sim time, real-time factor and ETA, tqdm) and
notes for slow set-up steps (terrain sampling, world compilation)."""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from tqdm import tqdm


class ProgressBar:
    """Progress of one run of ``total`` simulated seconds; ``update(sim_t, wall_s)`` each tick."""

    def __init__(self, total: float, desc: str = "run", min_interval: float = 0.5) -> None:
        self._bar = tqdm(
            total=round(total, 3),
            desc=desc,
            unit="sim-s",
            file=sys.stderr,
            mininterval=min_interval,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} sim-s "
            "[{elapsed}<{remaining}{postfix}]",
            dynamic_ncols=True,
        )
        self._shown = 0.0

    def update(self, sim_t: float, wall_s: float) -> None:
        sim_t = min(sim_t, self._bar.total)
        step = round(sim_t - self._shown, 3)
        if step <= 0:
            return
        step = min(step, round(self._bar.total - self._bar.n, 3))
        self._shown = sim_t
        if wall_s > 0:
            self._bar.set_postfix_str(f"RTF {sim_t / wall_s:.1f}x", refresh=False)
        self._bar.update(step)
        if self._bar.n > self._bar.total:  # summed rounded steps may overshoot by 1e-12
            self._bar.n = self._bar.total

    def close(self) -> None:
        self._bar.close()


SLOW_NOTE_AFTER = 1.0  # s: a set-up step that takes longer than this says what it is doing


@contextmanager
def slow_note(what: str, size: int | None = None) -> Iterator[None]:
    """Print ``what…`` on stderr if the block takes more than ``SLOW_NOTE_AFTER`` s, and how
    long it took when it ends (nothing for a quick block). ``size``: the number of grid samples
    or items, shown with the note."""
    t0 = time.perf_counter()
    extra = f" ({size:,} samples)" if size else ""
    timer = threading.Timer(
        SLOW_NOTE_AFTER, lambda: print(f"{what}{extra}…", file=sys.stderr, flush=True)
    )
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        elapsed = time.perf_counter() - t0
        if elapsed > SLOW_NOTE_AFTER:
            print(f"{what}: done in {elapsed:.1f} s", file=sys.stderr, flush=True)
