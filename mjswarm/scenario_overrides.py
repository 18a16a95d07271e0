"""Command-line overrides of a scenario (``--set KEY=VALUE``): parsed, applied to the raw
table before validation (so they are checked exactly like file content), and blamed when they
caused an error (it then names ``--set``)."""

from __future__ import annotations

import tomllib
from typing import Any

from mjswarm.config_schema import ScenarioError
from mjswarm.scenario_files import DEFAULT_SOURCE, toml_problem
from mjswarm.scenario_limits import MAX_DEPTH


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``KEY=VALUE``; VALUE is TOML (``3``, ``2.5``, ``true``, ``[1, 2]``, ``"s"``) or a bare
    string."""
    if "=" not in text:
        raise ScenarioError("--set", text, "expected KEY=VALUE")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ScenarioError("--set", text, "expected a dotted key such as run.duration")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    except (ValueError, RecursionError, MemoryError) as err:  # too many digits, too deep
        raise ScenarioError("--set", key, f"cannot read the value: {toml_problem(err)}") from None
    return key, value


def check_depth(data: Any, source: str) -> None:
    """Tables and lists nested at most MAX_DEPTH levels (deeper input is no scenario, and
    would exhaust Python's recursion in copying and checking it)."""
    stack = [(data, "", 0)]
    while stack:
        node, key, depth = stack.pop()
        if depth > MAX_DEPTH:
            shown = key if len(key) <= 60 else key[:57] + "..."
            raise ScenarioError(
                source, shown, f"expected tables and lists nested at most {MAX_DEPTH} levels"
            )
        if isinstance(node, dict):
            stack.extend((v, f"{key}.{k}" if key else str(k), depth + 1) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{key}[{i}]", depth + 1) for i, v in enumerate(node))


def blame_overrides(
    err: ScenarioError, source: str, overrides: list[str] | tuple[str, ...]
) -> ScenarioError:
    """``err`` (about the scenario from ``source``) as an error of ``--set`` when an override
    caused it: its key is, lies under or above an overridden key, or the scenario is the
    embedded default (valid by itself, so only an override can make it fail)."""
    if err.source != source or not overrides:
        return err
    keys = []
    for text in overrides:
        try:
            keys.append(parse_override(text)[0])
        except ScenarioError:
            continue
    if source.startswith(DEFAULT_SOURCE) or any(_related(err.key, k) for k in keys):
        return ScenarioError("--set", err.key, err.message)
    return err


def _related(a: str, b: str) -> bool:
    """Whether dotted keys ``a`` and ``b`` are the same or one lies under the other."""
    if a == b:
        return True
    short, long = sorted((a, b), key=len)
    return bool(short) and long.startswith(short) and long[len(short)] in ".["


def apply_override(data: dict[str, Any], key: str, value: Any) -> None:
    """Set dotted ``key`` of the raw table ``data`` to ``value``, making the tables on its
    way (ScenarioError naming ``--set`` where one of them is not a table)."""
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ScenarioError("--set", key, f"{part} is not a table")
        node = nxt
    node[parts[-1]] = value
