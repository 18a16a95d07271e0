"""Stopping a run or a sweep cleanly on the signals a user or a scheduler sends, and worker
processes that die with their parent.

SIGINT (Ctrl-C), SIGTERM (``kill``, batch schedulers, containers) and SIGHUP (a closed
terminal) only set a flag; the run loop looks at it after every control tick and stops with
status "interrupted", so no signal ever cuts a tick or a file write short. While outputs are
being saved the signals are blocked (held pending, delivered after the save, when they change
nothing), so a second signal during the save cannot corrupt a file.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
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
        if not _IGNORED_TO_EXIT:
            for s, handler in previous.items():
                signal.signal(s, handler)


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Block the stop signals for the block in the calling (main) thread: they stay pending
    and arrive after it. The mask is per thread; a signal the kernel gives to another thread
    (tqdm's monitor, say) still runs the handler, which under :func:`stop_on_signals` only
    records it, and every output is written atomically either way."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


_IGNORED_TO_EXIT = False


def ignore_signals_until_exit() -> None:
    """Ignore the stop signals for the rest of the process: once a stopped run is saved, a
    later signal (a second Ctrl-C) must not kill it while Python shuts down (which resets its
    handlers, not an ignored signal), turning its exit status into the signal's."""
    global _IGNORED_TO_EXIT
    _IGNORED_TO_EXIT = True
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_IGN)


@contextlib.contextmanager
def interrupt_on_signals() -> Iterator[StopRequest]:
    """Within the block, the first SIGINT/SIGTERM/SIGHUP raises KeyboardInterrupt (where the
    main thread is); later ones are only recorded, so that the clean-up after the first is not
    cut short. Does nothing outside the main thread."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return

    def handle(signum: int, frame: FrameType | None) -> None:
        first = request.signum is None
        request._handle(signum, frame)
        if first:
            raise KeyboardInterrupt

    previous = {s: signal.signal(s, handle) for s in STOP_SIGNALS}
    try:
        yield request
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent: int | None) -> None:
    """In a worker process: be killed (SIGKILL) as soon as the process that started it exits,
    even by SIGKILL (Linux ``prctl(PR_SET_PDEATHSIG)``); exit at once if ``parent`` (its pid)
    is already gone. Elsewhere nothing happens (the pool's own shutdown is all there is)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if parent is not None and os.getppid() != parent:  # the parent died before the prctl
        os._exit(1)
