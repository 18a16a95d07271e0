"""``extends``: a scenario file built on the embedded default or on another file."""

from __future__ import annotations

from pathlib import Path

import pytest

from mjswarm.scenario import ScenarioError, default_scenario, load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _write(folder: Path, name: str, text: str) -> Path:
    p = folder / name
    p.write_text(text)
    return p


def test_extends_default_keeps_table_11_and_overrides_one_key(tmp_path):
    p = _write(tmp_path, "dense.toml", 'extends = "default"\n[world.obstacles]\ndensity = 0.1\n')
    s, d = load_scenario(p), default_scenario()
    assert s.world.obstacles.density == 0.1
    assert s.world.obstacles.walls == d.world.obstacles.walls
    assert s.tasks == d.tasks and s.allocation == d.allocation and s.swarm == d.swarm


def test_without_extends_a_file_starts_from_the_schema_defaults(tmp_path):
    s = load_scenario(_write(tmp_path, "bare.toml", "[world.obstacles]\ndensity = 0.1\n"))
    assert s.tasks.specs == ()  # the schema default: no tasks (unlike the embedded default)


def test_chain_merges_tables_and_replaces_arrays(tmp_path):
    _write(
        tmp_path,
        "base.toml",
        'extends = "default"\nname = "base"\n[run]\nduration = 60.0\n'
        '[[tasks.specs]]\nkind = "uncorrelated"\ncount = 4\n',
    )
    (tmp_path / "sub").mkdir()
    child = _write(tmp_path / "sub", "child.toml", 'extends = "../base.toml"\n[run]\nseed = 3\n')
    s = load_scenario(child)
    assert s.name == "base" and s.run.duration == 60.0 and s.run.seed == 3
    assert s.run.control_hz == default_scenario().run.control_hz
    assert [(t.kind, t.count) for t in s.tasks.specs] == [("uncorrelated", 4)]


def test_inherited_mesh_path_is_relative_to_the_file_that_names_it(tmp_path):
    (tmp_path / "deep").mkdir()
    child = _write(tmp_path / "deep", "c.toml", f'extends = "{SCENARIOS / "hills_mesh.toml"}"\n')
    s = load_scenario(child)
    assert Path(s.world.terrain.mesh).name == "hills.stl" and Path(s.world.terrain.mesh).is_file()


def test_overrides_apply_after_extends(tmp_path):
    p = _write(tmp_path, "a.toml", 'extends = "default"\n[run]\nduration = 60.0\n')
    assert load_scenario(p, ["run.duration=5"]).run.duration == 5.0


@pytest.mark.parametrize(
    "files, words",
    [
        ({"a.toml": 'extends = "missing.toml"\n'}, "existing scenario file"),
        ({"a.toml": 'extends = "b.toml"\n', "b.toml": 'extends = "a.toml"\n'}, "cycle"),
        ({"a.toml": 'extends = "a.toml"\n'}, "cycle"),
        ({"a.toml": "extends = 3\n"}, "expected"),
        ({"a.toml": 'extends = "b.toml"\n', "b.toml": "[run\n"}, "not valid TOML"),
    ],
)
def test_bad_extends_is_an_error_naming_the_file(tmp_path, files, words):
    for name, text in files.items():
        _write(tmp_path, name, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "a.toml")
    assert words in str(info.value)
    assert ".toml" in info.value.source


def test_bad_extends_exits_2_with_one_error_line(tmp_path):
    from mjswarm.cli import main

    _write(tmp_path, "a.toml", 'extends = "b.toml"\n')
    _write(tmp_path, "b.toml", 'extends = "a.toml"\n')
    assert main(["run", str(tmp_path / "a.toml"), "--quiet", "--out", str(tmp_path)]) == 2
