"""Every bad input of issue 15's list ends in exit 2 with one ``error:`` line naming its
source (the file, ``--set`` or ``--out``) and its key; never a traceback, never a hang."""

from __future__ import annotations

import pytest

from mjswarm.cli import main
from tests.bad_input_cases import CASES


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_listed_bad_input_exits_2_with_one_error_line(case, tmp_path, capsys):
    argv = case.argv(tmp_path)
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse's usage errors
        code = exit_.code
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    line = lines[0]
    assert case.expected_source(tmp_path) in line and case.key in line, line
    assert not (tmp_path / "out" / "summary.json").exists()  # refused before any run


def test_an_error_in_the_file_names_the_file_even_with_overrides(tmp_path):
    from mjswarm.scenario import ScenarioError, load_scenario

    path = tmp_path / "s.toml"
    path.write_text("[sensors]\npsr = inf\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, ["run.duration=5", "sensors.odsr=4.0"])
    assert info.value.source == str(path) and info.value.key == "sensors.psr"
    with pytest.raises(ScenarioError) as info:  # the override's own key: --set
        load_scenario(path, ["sensors.psr=1e308"])
    assert info.value.source == "--set" and info.value.key == "sensors.psr"
