"""Reading scenario files into one raw table: TOML, and ``extends`` chains.

A file may say ``extends = "default"`` (the embedded default, thesis Table 11) or
``extends = "other.toml"`` (a path relative to the file) and override from there: tables merge
key by key, every other value (arrays included, so ``[[tasks.specs]]`` and ``[[faults]]``)
replaces the inherited one. A file without ``extends`` starts from the schema's defaults, as
before. A relative ``world.terrain.mesh`` stays relative to the file that names it.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from mjswarm.config_schema import ScenarioError
from mjswarm.scenario_limits import MAX_DEPTH, MAX_FILE_BYTES

DEFAULT = "default"  # the name ``extends`` uses for the embedded default
DEFAULT_SOURCE = "<default: Table 11>"
_BOM = b"\xef\xbb\xbf"


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` laid on ``base``: nested tables merge, any other value replaces (a new dict)."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def toml_problem(err: BaseException) -> str:
    """What the TOML reader's ``err`` means, in a user's words."""
    if isinstance(err, tomllib.TOMLDecodeError):
        return f"not valid TOML: {err}"
    if isinstance(err, RecursionError):
        return f"tables or lists nested too deeply (at most {MAX_DEPTH} levels)"
    if isinstance(err, MemoryError):
        return "too large to read"
    if "digits" in str(err):
        return "an integer with more than 4300 digits"
    return f"cannot be read as TOML: {err}"


def _parse(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except (ValueError, RecursionError, MemoryError) as err:  # TOMLDecodeError is a ValueError
        raise ScenarioError(source, "", toml_problem(err)) from None


def _read(path: Path, source: str) -> dict[str, Any]:
    """A scenario file's table: an existing UTF-8 file (no BOM) of at most MAX_FILE_BYTES."""
    if not path.is_file():
        raise ScenarioError(source, "", "no such scenario file")
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ScenarioError(source, "", f"expected a file of at most {MAX_FILE_BYTES} bytes")
        raw = path.read_bytes()
    except OSError as err:
        raise ScenarioError(source, "", f"cannot read: {err}") from None
    if raw.startswith(_BOM):
        raise ScenarioError(
            source, "", "starts with a UTF-8 byte-order mark (BOM): save it as UTF-8 without BOM"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(source, "", f"cannot read: {err}") from None
    return _parse(text, source)


def _anchor_mesh(data: dict[str, Any], base_dir: Path) -> None:
    """Make an inherited file's relative ``world.terrain.mesh`` absolute (from its own folder)."""
    terrain = data.get("world", {}).get("terrain", {})
    mesh = terrain.get("mesh") if isinstance(terrain, dict) else None
    if isinstance(mesh, str) and mesh and not Path(mesh).expanduser().is_absolute():
        terrain["mesh"] = str(base_dir / mesh)


def default_table() -> dict[str, Any]:
    """The embedded default scenario's raw table (mjswarm/data/default.toml)."""
    text = resources.files("mjswarm").joinpath("data/default.toml").read_text()
    return _parse(text, DEFAULT_SOURCE)


def read_scenario_table(path: str | Path | None) -> tuple[dict[str, Any], str, Path | None]:
    """The raw table of scenario file ``path`` (the embedded default when None) with its
    ``extends`` chain resolved; also its source name (for messages) and folder."""
    if path is None:
        return default_table(), DEFAULT_SOURCE, None
    p = Path(path)
    data = _resolve(p, str(p), ())
    return data, str(p), p.resolve().parent


def _resolve(path: Path, source: str, chain: tuple[Path, ...]) -> dict[str, Any]:
    data = _read(path, source)
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str) or not parent:
        raise ScenarioError(
            source, "extends", f'expected "default" or a scenario file name, got {parent!r}'
        )
    if parent == DEFAULT:
        return merge(default_table(), data)
    here = path.resolve()
    target = (here.parent / Path(parent).expanduser()).resolve()
    seen = (*chain, here)
    if target in seen:
        loop = " → ".join(str(p) for p in (*seen, target))
        raise ScenarioError(source, "extends", f"expected no cycle, got {loop}")
    if not target.is_file():
        raise ScenarioError(
            source, "extends", f"expected an existing scenario file, got {str(target)!r}"
        )
    base = _resolve(target, str(target), seen)
    _anchor_mesh(base, target.parent)
    return merge(base, data)
