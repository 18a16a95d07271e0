"""Scenario loading: thesis defaults, and bad input named by file and dotted key."""

from __future__ import annotations

import pytest

from mjswarm.scenario import ScenarioError, default_scenario, load_scenario, parse_override


def test_embedded_default_is_thesis_table_11():
    s = default_scenario()
    assert s.run.control_hz == 10.0
    assert s.run.duration == 3600.0
    assert s.swarm.count == 5 and s.swarm.start == "center"
    assert s.world.size == 100.0 and s.world.obstacles.density == 0.0
    assert s.sensors.psr == 10.0 and s.sensors.noise == 0.05
    assert s.comms.range == 50.0
    assert s.swarm.max_speed == 2.5  # Table 8


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, key, words",
    [
        ("[run]\nduratoin = 5\n", "run.duratoin", "unknown key"),
        ("[run]\nduration = 'long'\n", "run.duration", "expected a number"),
        ("[sensors]\npsr = -1.0\n", "sensors.psr", ">= 0.01"),
        ("[swarm]\ncount = 0\n", "swarm.count", ">= 1"),
        ("[run]\ncontrol_hz = 10.0\nphysics_dt = 0.2\n", "run.physics_dt", "<= 0.1"),
        ("[run]\ncontrol_hz = 50.0\nphysics_dt = 0.05\n", "run.physics_dt", "control period"),
        ("[run]\nduration = nan\n", "run.duration", "NaN"),
        ("[run]\ndynamics = 'bullet'\n", "run.dynamics", "one of"),
        (
            "[world.terrain]\nkind = 'mesh'\nmesh = 'nowhere.obj'\n",
            "world.terrain.mesh",
            "existing mesh file",
        ),
        (
            "[world.obstacles]\nitems = [{shape = 'blob'}]\n",
            "world.obstacles.items[0].shape",
            "one of",
        ),
        (
            "[swarm]\nstart = 'fixed'\ncount = 2\npositions = [[1.0, 2.0]]\n",
            "swarm.positions",
            "expected 2",
        ),
        ("bogus = 1\n", "bogus", "unknown key"),
        ("[run\n", "", "not valid TOML"),
    ],
)
def test_bad_scenario_file_names_file_and_key(tmp_path, text, key, words):
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert err.source == str(path)
    assert err.key == key
    assert words in str(err)


def test_bad_override_is_named_as_set_option():
    with pytest.raises(ScenarioError) as info:
        default_scenario(["swarm.count=-3"])
    assert info.value.source == "--set" and info.value.key == "swarm.count"
    with pytest.raises(ScenarioError) as info:
        default_scenario(["run.nosuch=1"])
    assert info.value.key == "run.nosuch"
    with pytest.raises(ScenarioError):
        parse_override("no-equals-sign")


def test_overrides_parse_toml_values_and_bare_strings():
    assert parse_override("run.duration=60") == ("run.duration", 60)
    assert parse_override("run.dynamics=kinematic") == ("run.dynamics", "kinematic")
    assert parse_override("swarm.positions=[[1.0, 2.0]]") == ("swarm.positions", [[1.0, 2.0]])
    s = default_scenario(["run.duration=60", "run.dynamics=kinematic"])
    assert s.run.duration == 60.0 and s.run.dynamics == "kinematic"


def test_mesh_path_is_resolved_relative_to_scenario_file(tmp_path):
    sub = tmp_path / "terrains"
    sub.mkdir()
    (sub / "t.obj").write_text("v 0 0 0\n")
    path = _write(tmp_path, "[world.terrain]\nkind = 'mesh'\nmesh = 'terrains/t.obj'\n")
    s = load_scenario(path)
    assert s.world.terrain.mesh == str((sub / "t.obj").resolve())


def test_shipped_scenarios_all_load():
    from mjswarm.paths import SCENARIOS

    files = sorted(SCENARIOS.glob("*.toml"))
    assert files
    for f in files:
        load_scenario(f)
