"""The README's examples run (STYLE: examples are tests)."""

import json
import re
from pathlib import Path

from server.cli import build_parser
from sim.maps import MapError, parse

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _json_blocks():
    return [json.loads(b) for b in re.findall(r"```json\n(.*?)```", README, re.S)]


def test_the_map_and_scenario_examples_validate():
    map_example, scenario_part = _json_blocks()[:2]
    assert type(parse(map_example)).__name__ == "Map"
    scenario = parse(map_example | scenario_part)
    assert scenario.max_agents == 40 and scenario.agent.radius == 0.3


def test_the_error_example_is_what_validation_says():
    shown = re.search(r"error broken.json: (.*)\n", README).group(1)
    loc, reason = shown.split(": ", 1)
    data = _json_blocks()[0]
    data["obstacles"] = data["obstacles"][:3] + [[4.5, 2, 5, 3]]
    try:
        parse(data)
    except MapError as err:
        assert (loc, reason) in err.errors
    else:
        raise AssertionError("the README's broken map validated")


def test_every_command_in_the_table_exists():
    commands = set(re.findall(r"`traffic-rules (\w[\w-]*)", README))
    known = set(build_parser()._subparsers._group_actions[0].choices)
    assert commands and commands <= known, commands - known


def test_the_evaluate_example_prints_what_the_readme_shows(tmp_path, capsys):
    from server.cli import main

    shown = re.search(r"```\n\$ traffic-rules evaluate (.*?)\n(.*?)```", README, re.S)
    cross = _json_blocks()[0] | _json_blocks()[1]
    (tmp_path / "set").mkdir()
    (tmp_path / "set" / "cross.json").write_text(json.dumps(cross))
    (tmp_path / "set" / "short.json").write_text(json.dumps(cross | {"name": "short", "horizon": 20}))
    args = shown.group(1).replace("--scenarios set", f"--scenarios {tmp_path / 'set'}").split()
    assert main(["evaluate", *args]) == 0
    assert capsys.readouterr().out == shown.group(2)
