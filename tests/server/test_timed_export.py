"""Exports of a timed rule (issue #17): a snapshot at an explicit time, from the service and the
command alike; refused by name without one; static exports ignore the time."""

import json

import numpy as np
import pytest

from model import LearnedPolicy, load
from model.export import read_rule
from server.cli import main
from sim.maps import parse
from sim.world import World
from tests.server.test_export_api import STAMP, unzip
from tests.server.test_timed_api import PERIOD, PLUS, client, upload  # noqa: F401 (fixture)


def test_a_timed_field_is_read_at_its_step_and_says_so(tmp_path):
    from tests.server.test_timed_api import timed_model

    net, _ = load(timed_model(tmp_path / "timed"))
    world = World.for_scenario(parse(PLUS))
    policy = LearnedPolicy(world, net)
    a, b = read_rule(world, policy, step=0), read_rule(world, policy, step=PERIOD // 2)
    assert np.abs(a.responses - b.responses).max() > 1e-2
    assert (a.step, a.period, b.step) == (0.0, PERIOD, PERIOD // 2)
    with pytest.raises(ValueError, match="timed"):
        read_rule(world, policy)
    static = read_rule(world, None, step=7)
    assert (static.step, static.period) == (None, None)


def test_the_service_exports_a_timed_rule_only_at_a_time(client):  # noqa: F811
    m = upload(client, "timed")
    r = client.get(f"/maps/{m['id']}/export", params={"format": "vda5050"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == "time", r.text
    assert "timed (period 40 steps)" in r.json()["detail"][0]["msg"]
    files = {}
    for t in (0, PERIOD // 2):
        r = client.get(f"/maps/{m['id']}/export", params={"format": "nav2", "time": t})
        assert r.status_code == 200, r.text
        files[t] = unzip(r.content)
        summary = json.loads(files[t]["summary.json"])
        assert (summary["time"], summary["period"]) == (t, PERIOD)
    for bad in ("-1", "nan", "1e13", "soon"):
        r = client.get(f"/maps/{m['id']}/export", params={"format": "nav2", "time": bad})
        assert r.status_code == 422 and "time" in r.json()["detail"][0]["loc"], r.text


def test_a_static_export_ignores_the_time(client):  # noqa: F811
    m = upload(client, "tiny")
    plain = client.get(f"/maps/{m['id']}/export", params={"format": "vda5050", "timestamp": STAMP})
    at = client.get(f"/maps/{m['id']}/export", params={"format": "vda5050", "timestamp": STAMP, "time": 17})
    assert plain.status_code == at.status_code == 200
    assert plain.content == at.content
    assert "time" not in json.loads(unzip(plain.content)["summary.json"])


def test_the_command_needs_time_for_a_timed_model_and_matches_the_service(client, tmp_path, capsys):  # noqa: F811
    spec = tmp_path / "plus.json"
    spec.write_text(json.dumps(PLUS))
    model = tmp_path / "shipped" / "timed"
    with pytest.raises(SystemExit) as exit_:
        main(["export", str(spec), "--model", str(model), "--format", "rmf", "--out", str(tmp_path / "x")])
    assert exit_.value.code == 2 and "--time STEP" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["export", str(spec), "--model", str(model), "--format", "rmf", "--out", str(tmp_path / "x"),
              "--time", "-3"])
    assert "must be a step" in capsys.readouterr().err
    out = tmp_path / "out"
    assert main(["export", str(spec), "--model", str(model), "--format", "rmf", "--out", str(out),
                 "--time", "25"]) == 0
    assert "at step 25 (phase 25/40)" in capsys.readouterr().out
    m = upload(client, "timed")
    served = unzip(client.get(f"/maps/{m['id']}/export", params={"format": "rmf", "time": 25}).content)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == served
