"""Command-line options shared by ``mjswarm.cli`` and the ``experiments`` commands, below both
so that ``experiments`` never imports ``mjswarm.cli`` (which imports ``experiments``)."""

from __future__ import annotations

import argparse

__all__ = ["add_set_option"]


def add_set_option(p: argparse.ArgumentParser, what: str) -> None:
    """The repeatable ``--set KEY=VALUE`` scenario override (into ``args.overrides``); ``what``
    starts its help text."""
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"{what} (repeatable; VALUE is TOML)",
    )
