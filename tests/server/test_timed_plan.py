"""A timed rule's phase plan from the service (``GET /maps/{id}/export?phases=N``) and the command
(``traffic-rules export --phases N``): the same files, each phase the single export at its
snapshot step, the schedule in the service clock's seconds, bad phase counts refused by name."""

import json

import pytest
from fastapi.testclient import TestClient

from model.export import FORMATS
from server.app import create_app
from server.cli import main
from tests.server.test_export_api import STAMP, unzip
from tests.server.test_timed_api import PERIOD, PLUS, client, timed_settings, upload  # noqa: F401 (fixture)


def export(client, map_id, **params):  # noqa: F811
    r = client.get(f"/maps/{map_id}/export", params=params)
    assert r.status_code == 200, r.text
    return r


def command(tmp_path, model, *extra):
    spec = tmp_path / "plus.json"
    spec.write_text(json.dumps(PLUS))
    return main(["export", str(spec), "--model", str(tmp_path / "shipped" / model), *extra])


def folder(path):
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_services_plan_is_the_commands_folder(client, tmp_path, capsys, fmt):  # noqa: F811
    m = upload(client, "timed")
    r = export(client, m["id"], format=fmt, phases=4, time=5, timestamp=STAMP, block_size=0.5)
    assert r.headers["content-disposition"] == f'attachment; filename="plus-{fmt}-4-phases.zip"'
    served = unzip(r.content)
    out = tmp_path / "out"
    assert command(tmp_path, "timed", "--format", fmt, "--out", str(out), "--phases", "4", "--time", "5",
                   "--block-size", "0.5") == 0
    assert "a plan of 4 phases of 10 steps over its period of 40 from step 5" in capsys.readouterr().out
    written = folder(out)
    assert set(written) == set(served)
    assert {"schedule.json", "phase-00/summary.json", "phase-03/summary.json"} <= set(served)
    if fmt == "vda5050":  # the command stamps its own time, one for every phase
        for name in [n for n in served if n.endswith("zone_set.json")]:
            a, b = json.loads(served.pop(name)), json.loads(written.pop(name))
            assert a.pop("timestamp") == STAMP and a == {k: v for k, v in b.items() if k != "timestamp"}
    assert written == served


def test_each_served_phase_is_the_single_export_at_its_snapshot(client):  # noqa: F811
    m = upload(client, "timed")
    plan = unzip(export(client, m["id"], format="vda5050", phases=8, timestamp=STAMP).content)
    schedule = json.loads(plan["schedule.json"])
    assert (schedule["rule"], schedule["period"], schedule["phases"], schedule["start"]) == ("timed", PERIOD, 8, 0.0)
    assert schedule["seconds_per_step"] == 0.2 and schedule["windows"][-1]["end_s"] == PERIOD * 0.2
    ids = set()
    for w in schedule["windows"]:
        single = unzip(export(client, m["id"], format="vda5050", time=w["snapshot"], timestamp=STAMP).content)
        assert {n: plan[f"{w['folder']}/{n}"] for n in single} == single
        ids.add(w["zoneSetId"])
    assert len(ids) >= 2  # the test rule's phases differ


def test_the_schedule_is_in_the_service_clocks_seconds(tmp_path):
    with TestClient(create_app(timed_settings(tmp_path, steps_per_second=10.0))) as c:
        m = upload(c, "timed")
        schedule = json.loads(unzip(export(c, m["id"], format="rmf", phases=2).content)["schedule.json"])
    assert schedule["seconds_per_step"] == 0.1
    assert [(w["start_s"], w["end_s"]) for w in schedule["windows"]] == [(0.0, 2.0), (2.0, 4.0)]


@pytest.mark.parametrize("phases, loc, message", [
    ("0", "phases", "from 2 to 40"), ("1", "phases", "from 2 to 40"), ("41", "phases", "from 2 to 40"),
    ("99999999999999999999999", "phases", "from 2 to 40"), ("2.5", "query.phases", "integer"),
    ("soon", "query.phases", "integer"),
])
def test_the_service_refuses_bad_phase_counts_by_name(client, phases, loc, message):  # noqa: F811
    m = upload(client, "timed")
    r = client.get(f"/maps/{m['id']}/export", params={"format": "nav2", "phases": phases})
    assert r.status_code == 422, r.text
    (problem,) = r.json()["detail"]
    assert problem["loc"] == loc and message in problem["msg"]


def test_a_static_rule_has_no_plan_in_the_service_or_the_command(client, tmp_path, capsys):  # noqa: F811
    m = upload(client, "tiny")
    r = client.get(f"/maps/{m['id']}/export", params={"format": "vda5050", "phases": 4})
    assert r.status_code == 422
    assert r.json()["detail"] == [{"loc": "phases", "msg": "the rule is static: one field; export without phases"}]
    with pytest.raises(SystemExit) as exit_:
        command(tmp_path, "tiny", "--format", "rmf", "--out", str(tmp_path / "x"), "--phases", "4")
    assert exit_.value.code == 2
    assert "--phases: the rule is static: one field; export without phases" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("phases, message", [
    ("1", "--phases: phases must be from 2 to 40 (min(period 40, 120)), got 1"),
    ("41", "--phases: phases must be from 2 to 40"),
    ("2.5", "argument --phases: must be an integer (a number of phases), got 2.5"),
])
def test_the_command_refuses_bad_phase_counts_by_name(tmp_path, capsys, phases, message):
    timed_settings(tmp_path)  # the shipped test models
    with pytest.raises(SystemExit) as exit_:
        command(tmp_path, "timed", "--format", "nav2", "--out", str(tmp_path / "x"), "--phases", phases)
    assert exit_.value.code == 2 and message in capsys.readouterr().err
