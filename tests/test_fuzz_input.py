"""Fuzzing the scenario edge (issue 15): generated ``--set`` values over every key of the
schema, generated and garbage scenario files, deep nesting, broken meshes, infeasible worlds.

Each case must end as a valid Scenario (then its numbers are finite and inside the budgets)
or one ScenarioError (one line, naming ``--set`` or the file and a key) — never another
exception, never a hang (an alarm fails a case that runs on). Most cases validate in-process
through the scenario loader; a few build worlds; a handful run the CLI on tiny durations.
Hypothesis runs derandomized (same examples every run) and keeps no database; set
``MJSWARM_FUZZ_EXAMPLES`` for a longer randomized search.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import typing
from contextlib import contextmanager
from types import UnionType
from typing import Any, get_args, get_origin

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mjswarm import scenario_limits as lim
from mjswarm.config_schema import ScenarioError, to_dict
from mjswarm.scenario import Scenario, default_scenario, load_scenario
from mjswarm.seeding import SeedStreams
from mjswarm.world.arena import make_terrain

#: a deeper, randomized search: MJSWARM_FUZZ_EXAMPLES=5000 pytest tests/test_fuzz_input.py
DEEP = int(os.environ.get("MJSWARM_FUZZ_EXAMPLES", "0"))
FUZZ = settings(
    derandomize=not DEEP,
    max_examples=DEEP or 100,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
ALARM_S = 60  # a case still running after this long is a hang


@contextmanager
def no_hang(seconds: int = ALARM_S):
    """Fail (instead of waiting forever) when the body runs past ``seconds``."""

    def fire(signum, frame):
        raise TimeoutError(f"still running after {seconds} s: a hang")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# -- the schema's leaves -----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Leaf:
    """One key of the schema: ``path`` a TOML ``--set`` key, ``wrap`` the list-of-tables
    levels above it (``world.obstacles.items`` → ``[{...}]``), ``tp`` its type, ``meta``."""

    path: str
    inner: tuple[str, ...]  # keys inside the list-of-tables value, outermost first
    tp: Any
    meta: typing.Mapping[str, Any]


def _table_item(tp: Any) -> type | None:
    """The dataclass of a ``tuple[Dataclass, ...]`` type, else None."""
    if get_origin(tp) is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis and dataclasses.is_dataclass(args[0]):
            return args[0]
    return None


def _leaves(cls: type, prefix: str = "", inner: tuple[str, ...] = ()) -> list[Leaf]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if cls is Scenario and f.name == "source":
            continue
        tp = hints[f.name]
        item = _table_item(tp)
        if dataclasses.is_dataclass(tp):
            if inner:
                out += _leaves(tp, prefix, (*inner, f.name))
            else:
                out += _leaves(tp, f"{prefix}{f.name}.", inner)
        elif item is not None:
            if inner:
                continue  # a list of tables inside a list of tables (subtasks): covered by files
            out += _leaves(item, f"{prefix}{f.name}", ("",))
        elif inner:
            out.append(Leaf(prefix, (*inner[1:], f.name), tp, f.metadata))
        else:
            out.append(Leaf(f"{prefix}{f.name}", (), tp, f.metadata))
    return out


LEAVES = _leaves(Scenario)


def _numeric(tp: Any) -> bool:
    if tp in (int, float):
        return True
    if get_origin(tp) in (typing.Union, UnionType, tuple):
        return any(_numeric(a) for a in get_args(tp) if a is not Ellipsis)
    return False


def test_schema_walk_covers_the_scenario():
    paths = {leaf.path + "." + ".".join(leaf.inner) if leaf.inner else leaf.path for leaf in LEAVES}
    for key in (
        "run.duration",
        "world.terrain.resolution",
        "world.obstacles.items.yaw",
        "tasks.specs.count",
        "faults.magnitude",
        "sensors.psr",
        "allocation.request_fitness",
    ):
        assert key in paths


def test_every_number_in_the_schema_has_a_finite_range():
    """Every numeric key names both ends of its range (``rng``): no key takes any number."""
    loose = [
        leaf.path + ("." + ".".join(leaf.inner) if leaf.inner else "")
        for leaf in LEAVES
        if _numeric(leaf.tp)
        and not (
            {"ge", "gt"} & set(leaf.meta)
            and {"le", "lt"} & set(leaf.meta)
            and all(math.isfinite(leaf.meta[k]) for k in ("ge", "gt", "le", "lt") if k in leaf.meta)
        )
    ]
    assert loose == []


# -- TOML text of generated values ---------------------------------------------------------------
def toml_value(v: Any) -> str:
    """``v`` as a TOML value (inline tables and arrays; non-finite floats as TOML writes them)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, dict):
        return (
            "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
        )
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


def _wrapped(leaf: Leaf, value: Any) -> Any:
    """The ``--set`` value of ``leaf`` holding ``value`` (a list of one table for table lists)."""
    if not leaf.inner:
        return value
    for key in reversed(leaf.inner):
        value = {key: value}
    return [value]


NASTY_FLOATS = st.sampled_from(
    [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e30, -1e30, 1e-308, 5e-324, -0.0, 0.0, 1e12]
)
NASTY_INTS = st.sampled_from([0, -1, 1, 2**31, 2**63 - 1, 2**64, -(2**63), 10**30, 10**300])
SCALARS = st.one_of(
    NASTY_FLOATS,
    NASTY_INTS,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.booleans(),
    st.text(max_size=20),
    st.sampled_from(["", "\x00", "a\x00b", "\x7f", "\u202e", "\ud7ff", "x" * 20_000]),
)
_LIST = st.lists(SCALARS, max_size=4)
_TABLE = st.dictionaries(st.text(max_size=8), SCALARS, max_size=3)
VALUES = st.one_of(  # scalars, lists and tables of them, and one more level of nesting
    SCALARS,
    _LIST,
    _TABLE,
    st.lists(_LIST | _TABLE, max_size=3),
    st.dictionaries(st.text(max_size=8), _LIST | _TABLE, max_size=2),
)


def _near(leaf: Leaf) -> st.SearchStrategy:
    """Values at and just past the ends of ``leaf``'s range (and as lists for list keys)."""
    ends = [float(leaf.meta[k]) for k in ("ge", "gt", "le", "lt") if k in leaf.meta]
    pts = [v for e in ends for v in (e, math.nextafter(e, math.inf), math.nextafter(e, -math.inf))]
    base = st.sampled_from(pts) if pts else NASTY_FLOATS
    nums = base | base.map(lambda v: int(v) if math.isfinite(v) else v)
    return (
        nums
        | st.lists(nums, min_size=1, max_size=4)
        | st.lists(st.lists(nums, min_size=2, max_size=2), min_size=1, max_size=3)
    )


def _check_outcome(make, source: str) -> Scenario | None:
    """Run ``make()``: a Scenario with JSON-safe numbers, or one one-line ScenarioError from
    ``source``; anything else fails the test."""
    try:
        with no_hang():
            sc = make()
    except ScenarioError as err:
        text = str(err)
        assert "\n" not in text and err.source == source, text
        return None
    json.dumps(to_dict(sc), allow_nan=False)  # every number finite (inf only as "inf")
    assert sc.world.size <= lim.MAX_WORLD_SIZE and sc.run.duration <= lim.MAX_DURATION
    return sc


@FUZZ
@given(st.sampled_from(LEAVES), st.data())
def test_set_any_key_to_any_value(leaf, data):
    value = data.draw(st.one_of(VALUES, _near(leaf)), label="value")
    text = f"{leaf.path}={toml_value(_wrapped(leaf, value))}"
    _check_outcome(lambda: default_scenario([text]), "--set")


@FUZZ
@given(st.sampled_from(LEAVES), st.text(max_size=40))
def test_set_any_key_to_any_text(leaf, raw):
    _check_outcome(lambda: default_scenario([f"{leaf.path}={raw}"]), "--set")


@FUZZ
@given(st.text(max_size=30))
def test_set_garbage_keys(raw):
    _check_outcome(lambda: default_scenario([raw]), "--set")


# -- files --------------------------------------------------------------------------------------
SECTIONS = sorted({leaf.path.split(".")[0] for leaf in LEAVES})


@FUZZ
@given(
    st.dictionaries(
        st.sampled_from(SECTIONS) | st.text(max_size=6),
        VALUES
        | st.dictionaries(st.sampled_from([leaf.path.split(".")[-1] for leaf in LEAVES]), VALUES),
        max_size=4,
    )
)
def test_generated_scenario_files(tmp_path_factory, doc):
    path = tmp_path_factory.mktemp("f") / "s.toml"
    path.write_text("".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in doc.items()))
    _check_outcome(lambda: load_scenario(path), str(path))


@FUZZ
@given(st.binary(max_size=200) | st.sampled_from([b"\xef\xbb\xbf", b"\xff\xfe", b"\x00" * 10]))
def test_garbage_bytes_files(tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("g") / "s.toml"
    path.write_bytes(blob)
    _check_outcome(lambda: load_scenario(path), str(path))


@settings(FUZZ, max_examples=30)
@given(st.integers(0, 1200), st.sampled_from(["inline", "array", "header", "mixed"]))
def test_deep_nesting(tmp_path_factory, depth, how):
    if how == "inline":
        text = "x = " + "{a = " * depth + "1" + "}" * depth
    elif how == "array":
        text = "x = " + "[" * depth + "1" + "]" * depth
    elif how == "header":
        text = "[" + ".".join(["a"] * max(depth, 1)) + "]\nb = 1"
    else:
        text = "x = " + "[{a = " * depth + "1" + "}]" * depth
    path = tmp_path_factory.mktemp("d") / "s.toml"
    path.write_text(text + "\n")
    _check_outcome(lambda: load_scenario(path), str(path))
    _check_outcome(lambda: default_scenario([f"run.{text.split(' = ', 1)[0]}={text[4:]}"]), "--set")


# -- meshes -------------------------------------------------------------------------------------
COORD = st.one_of(
    st.floats(-20, 30),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e9, -1e9, 1e300, 0.0]),
)


@FUZZ
@given(
    st.lists(st.tuples(COORD, COORD, COORD), max_size=8),
    st.lists(st.tuples(st.integers(-2, 10), st.integers(-2, 10), st.integers(-2, 10)), max_size=6),
    st.sampled_from(["obj", "stl", "ply"]),
    st.binary(max_size=40),
)
def test_broken_meshes(tmp_path_factory, verts, faces, ext, junk):
    d = tmp_path_factory.mktemp("m")
    mesh = d / f"t.{ext}"
    if ext == "obj":
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in verts]
        lines += [f"f {a} {b} {c}" for a, b, c in faces]
        mesh.write_text("\n".join(lines) + "\n")
    else:
        mesh.write_bytes(junk)
    path = d / "s.toml"
    path.write_text(
        f'[world]\nsize = 10.0\n[world.terrain]\nkind = "mesh"\nmesh = "t.{ext}"\nresolution = 1.0\n'
    )
    sc = _check_outcome(lambda: load_scenario(path), str(path))
    if sc is None:
        return
    try:
        with no_hang():
            terrain = make_terrain(sc, SeedStreams(0))
    except ScenarioError as err:
        assert err.key == "world.terrain.mesh" and "\n" not in str(err)
        return
    assert max(terrain.zmax, -terrain.zmin) <= lim.MAX_ELEVATION


# -- worlds that validate but may not be buildable ---------------------------------------------
@settings(FUZZ, max_examples=8)
@given(
    st.floats(5, 40),
    st.floats(0, 0.59),
    st.floats(0.05, 40),
    st.sampled_from(["center", "random"]),
    st.integers(1, 30),
    st.tuples(st.floats(0, 40), st.floats(0, 40), st.floats(0, 40), st.floats(0, 40)),
)
def test_infeasible_worlds_are_bad_input(size, density, side, start, count, region):
    from mjswarm.sim import Simulation

    x0, x1 = sorted(region[::2])
    y0, y1 = sorted(region[1::2])
    sets = [
        f"world.size={size!r}",
        f"world.obstacles.density={density!r}",
        f"world.obstacles.min_size={min(side, 5.0)!r}",
        f"world.obstacles.max_size={side!r}",
        f'swarm.start="{start}"',
        f"swarm.count={count}",
        'tasks.deployment="regional"',
        f"tasks.region=[{x0!r}, {y0!r}, {x1 + 0.1!r}, {y1 + 0.1!r}]",
        "tasks.min_separation=0.0",
        'tasks.specs=[{kind="uncorrelated", count=2}]',
    ]
    sc = _check_outcome(lambda: default_scenario(sets), "--set")
    if sc is None:
        return
    try:
        with no_hang():
            Simulation(sc)
    except ScenarioError as err:
        assert "\n" not in str(err) and err.key


# -- the command line, end to end (a handful) --------------------------------------------------
HILLY = 'world.terrain.kind="hills"'
NOISY = "faults=[{robot=1, kind='sensor_noise', magnitude=1000.0}]"
CLI_CASES = [  # (arguments, the exit codes that may end them)
    (
        ["--set", "world.size=20", "--set", "tasks.specs=[]", "--set", "swarm.count=2"]
        + ["--set", HILLY, "--set", "world.terrain.hills=1000", "--set", NOISY],
        {0, 1},
    ),
    (["--set", "world.terrain.resolution=-inf"], {2}),
]


@pytest.mark.parametrize(("args", "codes"), CLI_CASES)
def test_cli_ends_in_0_1_or_2_with_one_error_line(tmp_path, args, codes):
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mjswarm", "run", *args, "--set", "run.duration=0.5"]
        + ["--quiet", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert "Traceback" not in proc.stderr
    assert proc.returncode in codes, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    if proc.returncode == 2:
        assert len(errors) == 1
    else:
        assert json.loads((out / "summary.json").read_text())["status"] in ("ok", "unstable")


def test_garbage_scenario_file_through_the_cli(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xef\xbb\xbf[run]\nduration = \x00\xff\n")
    proc = subprocess.run(
        [sys.executable, "-m", "mjswarm", "run", str(bad), "--quiet", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    assert proc.returncode == 2 and len(errors) == 1 and str(bad) in errors[0]
    assert "Traceback" not in proc.stderr
