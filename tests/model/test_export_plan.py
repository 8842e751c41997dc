"""A phase plan (``model.export.phase_plan``): one export per window of a timed rule's cycle and the
schedule to switch on; every folder is the single export at its window's middle step; windows tile
the cycle; static rules and bad phase counts are refused by name."""

import json
import math

import pytest

from model import LearnedPolicy, load
from model.export import (
    FORMATS, ExportOptions, PlanError, export, phase_at, phase_plan, read_rule, windows,
)
from model.export.plan import check_phases
from tests.server.test_timed_api import PERIOD, timed_model

STAMP = ExportOptions(timestamp="2026-12-17T00:00:00.000Z", block_size=0.5, max_speed=1.2)


@pytest.fixture
def timed(plus_world, tmp_path):
    """The timed exports' test rule (period 40, large random phase weights) on the plus."""
    return LearnedPolicy(plus_world, load(timed_model(tmp_path / "timed"))[0])


def folders(files):
    return sorted({name.split("/")[0] for name in files if "/" in name})


def phase_files(files, folder):
    return {name.split("/", 1)[1]: data for name, data in files.items() if name.startswith(folder + "/")}


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_phase_is_the_single_export_at_its_windows_middle(plus_world, timed, fmt):
    files = phase_plan(plus_world, timed, fmt, STAMP, phases=4, start=10, seconds_per_step=0.25, rule="timed")
    schedule = json.loads(files["schedule.json"])
    assert folders(files) == ["phase-00", "phase-01", "phase-02", "phase-03"]
    assert {k: schedule[k] for k in ("format", "map", "rule", "period", "phases", "start", "seconds_per_step")} == {
        "format": fmt, "map": "plus", "rule": "timed", "period": PERIOD, "phases": 4, "start": 10.0,
        "seconds_per_step": 0.25}
    assert schedule["how"] == "at step t, use phase floor(((t - 10) mod 40) / (40/4))"
    assert [(w["index"], w["start"], w["end"], w["snapshot"], w["start_s"], w["end_s"], w["folder"])
            for w in schedule["windows"]] == [(k, 10 + 10 * k, 20 + 10 * k, 15 + 10 * k, 2.5 * k, 2.5 * k + 2.5,
                                               f"phase-{k:02d}") for k in range(4)]
    for w in schedule["windows"]:
        single = export(read_rule(plus_world, timed, rule="timed", step=w["snapshot"]), fmt, STAMP)
        assert phase_files(files, w["folder"]) == single
        assert json.loads(single["summary.json"])["time"] == w["snapshot"]
        if fmt == "vda5050":
            assert w["zoneSetId"] == json.loads(single["zone_set.json"])["zoneSet"]["zoneSetId"]
        else:
            assert "zoneSetId" not in w
    assert set(files) == {"schedule.json"} | {f"{w['folder']}/{n}" for w in schedule["windows"] for n in single}


def test_phases_of_the_timed_rule_differ_and_same_as_names_the_first_equal_one(plus_world, timed):
    files = phase_plan(plus_world, timed, "vda5050", STAMP, phases=8)
    entries = json.loads(files["schedule.json"])["windows"]
    fleet = [phase_files(files, w["folder"])["zone_set.json"] for w in entries]
    assert len(set(fleet)) >= 2
    assert len({w["zoneSetId"] for w in entries}) == len(set(fleet))
    for k, w in enumerate(entries):
        earlier = [j for j in range(k) if fleet[j] == fleet[k]]
        assert w.get("same_as") == (earlier[0] if earlier else None)
    assert len(entries) == 8  # listed even where the same as an earlier phase: no dedupe


def test_one_timestamp_for_every_phase_when_none_is_given(plus_world, timed):
    files = phase_plan(plus_world, timed, "vda5050", phases=3)
    stamps = {json.loads(data)["timestamp"] for name, data in files.items() if name.endswith("zone_set.json")}
    assert len(stamps) == 1


@pytest.mark.parametrize("start", [0.0, 12.5, 1e12])
@pytest.mark.parametrize("period, phases", [(60, 2), (60, 7), (60, 13), (60, 60), (40, 3), (7, 7)])
def test_windows_tile_the_cycle_exactly(start, period, phases):
    cut = windows(start, period, phases)
    assert len(cut) == phases and cut[0][0] == start and cut[-1][1] == start + period
    assert all(cut[k][1] == cut[k + 1][0] for k in range(phases - 1))
    for k, (begin, end, snapshot) in enumerate(cut):
        assert begin < snapshot < end and math.isclose(snapshot - begin, end - snapshot, rel_tol=1e-9, abs_tol=1e-3)
        if start < 1e6:  # where a step's fraction is still held: every step finds its own window
            whole = period % phases == 0 and start.is_integer()  # bounds are whole steps, exact in floats
            for t in (begin if whole else begin + 1e-6, snapshot, end - 1e-6):
                assert phase_at(t, start, period, phases) == k
                assert phase_at(t + 3 * period, start, period, phases) == k
                assert phase_at(t - period, start, period, phases) == k  # before t0: the cycle repeats


def test_a_static_rule_has_no_plan(plus_world, make_net):
    for policy in (None, LearnedPolicy(plus_world, make_net())):
        with pytest.raises(PlanError, match="the rule is static: one field; export without phases") as err:
            phase_plan(plus_world, policy, "nav2", phases=4)
        assert err.value.field == "phases"


@pytest.mark.parametrize("phases, message", [
    (0, "from 2 to 40"), (1, "from 2 to 40"), (41, "from 2 to 40"), (-3, "from 2 to 40"),
    (2.5, "an integer"), (4.0, "an integer"), ("4", "an integer"), (True, "an integer"), (None, "an integer"),
])
def test_bad_phase_counts_are_refused_by_name(plus_world, timed, phases, message):
    with pytest.raises(PlanError, match=message) as err:
        phase_plan(plus_world, timed, "rmf", phases=phases)
    assert err.value.field == "phases" and "phases" in str(err.value)


def test_the_limit_is_the_period_or_120_phases():
    assert check_phases(40, 40) == 40 and check_phases(500, 120) == 120
    with pytest.raises(PlanError, match=r"from 2 to 120 \(min\(period 500, 120\)\), got 121"):
        check_phases(500, 121)


@pytest.mark.parametrize("field, kwargs", [
    ("format", {"fmt": "opendrive"}), ("start", {"start": -1.0}), ("start", {"start": math.nan}),
    ("seconds_per_step", {"seconds_per_step": 0.0}), ("seconds_per_step", {"seconds_per_step": math.inf}),
])
def test_other_bad_inputs_are_refused_by_name(plus_world, timed, field, kwargs):
    args = {"fmt": "nav2", "phases": 4} | kwargs
    fmt = args.pop("fmt")
    with pytest.raises(PlanError) as err:
        phase_plan(plus_world, timed, fmt, **args)
    assert err.value.field == field and field in str(err.value)
