"""The two ways a sweep fails as a whole (a run that fails is a row, not an error): bad input
(``SweepError``, exit status 2) and a lost worker process (``WorkerLost``, exit status 1)."""

from __future__ import annotations


class SweepError(Exception):
    """Bad input for a sweep (reported as one ``error:`` line, exit status 2)."""


class WorkerLost(Exception):
    """A worker process died (e.g. killed for memory); finished rows are kept (exit status 1)."""
