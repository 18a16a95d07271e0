"""Typed parsing of nested dicts (from TOML) into frozen dataclasses, with precise errors.

A dataclass field's type drives the parsing: ``bool``, ``int``, ``float`` (ints accepted),
``str``, ``Literal[...]``, ``X | None``, ``tuple[T, ...]``, fixed ``tuple[T1, T2]``, nested
dataclasses and tuples of them. Field metadata adds range checks: ``ge``, ``gt``, ``le``,
``lt``; every number must be finite unless the field allows ``inf`` (``rng(inf=True)``: +inf,
meaning "never"). Strings hold no control characters but tab and newline. Unknown keys are
errors. Every error names the source and the dotted key.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Literal, get_args, get_origin

from mjswarm.scenario_limits import MAX_ITEMS

MAX_STRING = 10_000  # characters of a string value
_CONTROL = {chr(c) for c in range(32)} - {"\t", "\n", "\r"} | {"\x7f"}


class ScenarioError(ValueError):
    """Bad scenario input: ``source`` (a file or "--set"), ``key`` (dotted) and what was expected."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source, self.key, self.message = source, key, message
        where = f"{_shown(source, 4096)}: " if source else ""
        super().__init__(f"{where}{_shown(key) or '<root>'}: {_shown(message, 400)}")


def _shown(text: str, limit: int = 120) -> str:
    """``text`` for a one-line message: control characters escaped, cut to ``limit``."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def rng(
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    inf: bool = False,
) -> dict[str, float]:
    """Metadata for a range-checked field: ``field(default=1.0, metadata=rng(gt=0, le=10))``;
    ``inf``: +inf is also accepted (beyond ``le``/``lt``), e.g. a stop time meaning "never"."""
    meta: dict[str, Any] = {
        k: v for k, v in (("ge", ge), ("gt", gt), ("le", le), ("lt", lt)) if v is not None
    }
    if inf:
        meta["inf"] = True
    return meta


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_type_name(args[0])}"
        return f"a list of {len(args)} values"
    if dataclasses.is_dataclass(tp):
        return "a table"
    if tp is type(None):
        return "nothing"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def _describe(value: Any) -> str:
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # an integer past Python's digit limit, deep nesting
        return f"a {type(value).__name__} too large to show"
    return text if len(text) <= 60 else text[:57] + "..."


def parse_value(tp: Any, value: Any, key: str, source: str) -> Any:
    """Convert ``value`` to type ``tp`` or raise ScenarioError naming ``key``."""
    origin = get_origin(tp)

    def fail() -> typing.NoReturn:
        raise ScenarioError(source, key, f"expected {_type_name(tp)}, got {_describe(value)}")

    if origin is Literal:
        if value in get_args(tp) and type(value) in {type(a) for a in get_args(tp)}:
            return value
        fail()
    if origin in (typing.Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return parse_value(arg, value, key, source)
            except ScenarioError as err:
                errors.append(err)
        if len(errors) == 1:
            raise errors[0]
        fail()
    if origin is tuple:
        if not isinstance(value, list | tuple):
            fail()
        if len(value) > MAX_ITEMS:
            raise ScenarioError(
                source, key, f"expected at most {MAX_ITEMS} items, got {len(value)}"
            )
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(
                parse_value(args[0], v, f"{key}[{i}]", source) for i, v in enumerate(value)
            )
        if len(value) != len(args):
            fail()
        return tuple(
            parse_value(a, v, f"{key}[{i}]", source)
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            fail()
        return build(tp, value, key, source)
    if tp is bool:
        if isinstance(value, bool):
            return value
        fail()
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        fail()
    if tp is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            try:
                v = float(value)
            except OverflowError:  # an integer beyond any float
                raise ScenarioError(
                    source, key, "expected a finite number, got a huge integer"
                ) from None
            if math.isnan(v):
                raise ScenarioError(source, key, "expected a number, got NaN")
            return v
        fail()
    if tp is str:
        if not isinstance(value, str):
            fail()
        if len(value) > MAX_STRING:
            raise ScenarioError(
                source, key, f"expected at most {MAX_STRING} characters, got {len(value)}"
            )
        bad = next((c for c in value if c in _CONTROL), None)
        if bad is not None:
            raise ScenarioError(
                source, key, f"expected text without control characters, got {bad!r} in it"
            )
        return value
    raise TypeError(f"unsupported schema type {tp!r} at {key}")  # a bug in the schema itself


def _numbers(value: Any, key: str):
    """(key, number) of every number in ``value`` (nested tuples indexed ``key[i]``)."""
    if isinstance(value, tuple):
        for i, v in enumerate(value):
            yield from _numbers(v, f"{key}[{i}]")
    elif isinstance(value, int | float) and not isinstance(value, bool):
        yield key, value


_OPS = (
    ("ge", lambda a, b: a >= b, ">="),
    ("gt", lambda a, b: a > b, ">"),
    ("le", lambda a, b: a <= b, "<="),
    ("lt", lambda a, b: a < b, "<"),
)


def _check_range(value: Any, meta: typing.Mapping[str, Any], key: str, source: str) -> None:
    """Every number in ``value`` finite (or +inf where ``meta`` allows it) and in range."""
    for k, v in _numbers(value, key):
        if isinstance(v, float) and not math.isfinite(v):
            if v > 0 and meta.get("inf"):
                continue
            raise ScenarioError(source, k, f"expected a finite number{_span(meta)}, got {v!r}")
        for name, op, word in _OPS:
            if name in meta and not op(v, meta[name]):
                got = _describe(v)
                raise ScenarioError(source, k, f"expected a value {word} {meta[name]:g}, got {got}")


def _span(meta: typing.Mapping[str, Any]) -> str:
    parts = [f"{word} {meta[name]:g}" for name, _, word in _OPS if name in meta]
    return f" ({', '.join(parts)}{', or inf' if meta.get('inf') else ''})" if parts else ""


def build(cls: type, data: dict[str, Any], prefix: str = "", source: str = "") -> Any:
    """Build dataclass ``cls`` from ``data``; unknown keys and bad values raise ScenarioError."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for name in data:
        if name not in fields:
            key = f"{prefix}.{name}" if prefix else name
            known = ", ".join(sorted(fields))
            raise ScenarioError(source, key, f"unknown key (known keys here: {known})")
    kwargs = {}
    for name, f in fields.items():
        if name not in data:
            continue
        key = f"{prefix}.{name}" if prefix else name
        value = parse_value(hints[name], data[name], key, source)
        _check_range(value, f.metadata, key, source)
        kwargs[name] = value
    obj = cls(**kwargs)
    check = getattr(obj, "check", None)
    if check is not None:
        for sub, message in check():
            raise ScenarioError(source, f"{prefix}.{sub}" if prefix else sub, message)
    return obj


def to_dict(obj: Any) -> Any:
    """Plain-data view of a (nested) config dataclass, for summaries and TOML dumps."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_dict(v) for v in obj]
    if isinstance(obj, float) and math.isinf(obj):
        return "inf" if obj > 0 else "-inf"  # JSON has no infinity
    return obj
