"""Stopping a run cleanly on the signals a user or a scheduler sends.

SIGINT (Ctrl-C), SIGTERM (``kill``, batch schedulers, containers) and SIGHUP (a closed
terminal) only set a flag; the run loop looks at it after every control tick and stops with
status "interrupted", so no signal ever cuts a tick or a file write short. While outputs are
being saved the signals are blocked (held pending, delivered after the save, when they change
nothing), so a second signal during the save cannot corrupt a file.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from types import FrameType

STOP_SIGNALS = tuple(
    s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None
)


class StopRequest:
    """The first stop signal received (``signum``), None until one arrives."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __bool__(self) -> bool:
        return self.signum is not None

    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum is not None else ""

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum


@contextlib.contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Within the block, SIGINT/SIGTERM/SIGHUP set the yielded :class:`StopRequest` instead of
    killing the process; the previous handlers come back after it."""
    request = StopRequest()
    previous = {s: signal.signal(s, request._handle) for s in STOP_SIGNALS}
    try:
        yield request
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Block the stop signals for the block (they stay pending and arrive after it)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
