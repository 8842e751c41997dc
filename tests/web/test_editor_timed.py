"""A timed rule in the editor (issue #17): the arrows follow the playback step's phase, fetched once
per phase; the phase is shown beside the step counter; a static rule shows no phase and is fetched once;
the whole cycle downloads as a phase plan, and a refused plan is shown, not saved."""

import io
import json
import zipfile

import pytest

from server.settings import Settings
from tests.server.test_api import tiny_model
from tests.server.test_timed_api import PERIOD, timed_model
from tests.support import service_in_thread
from tests.web.test_editor import CHROMIUM, TOKEN, browser, page, state  # noqa: F401
from tests.web.test_editor_playback import open_scenario, simulate

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason=f"no {CHROMIUM} (see tests/web/test_editor.py)")


@pytest.fixture(scope="module")
def base_url(tmp_path_factory):
    """The service with a tiny static model and a tiny timed one (the default)."""
    tmp = tmp_path_factory.mktemp("timed-editor")
    tiny_model(tmp / "shipped" / "tiny")
    timed_model(tmp / "shipped" / "timed")
    settings = Settings(data_dir=tmp / "data", api_token=TOKEN, shipped_models_dir=tmp / "shipped",
                        default_model="timed", scenarios_root=tmp)
    with service_in_thread(settings) as url:
        yield url


def rules_requests(page):
    seen = []
    page.on("request", lambda req: seen.append(req.url) if "/rules?" in req.url else None)
    return seen


def at_frame(page, frame):
    page.get_by_test_id("timeline").fill(str(frame))
    page.wait_for_function(f"window.editorState().rulesTime === {frame % PERIOD}")
    return state(page)["rulesField"]


def test_a_timed_rules_arrows_follow_the_phase_and_the_label_shows_it(page, tmp_path):  # noqa: F811
    seen = rules_requests(page)
    open_scenario(page, tmp_path)
    page.get_by_test_id("sim-steps").fill("50")
    simulate(page, 51)
    page.wait_for_function(f"window.editorState().rulesPeriod === {PERIOD}")
    assert state(page)["rulesPolicy"] == "timed"
    assert "timed, every 40 steps" in page.locator("#policy option[value=timed]").inner_text()
    field_0 = at_frame(page, 0)
    label = page.get_by_test_id("phase")
    assert label.is_visible() and label.inner_text() == f"t = 0 · phase 0/{PERIOD}"
    field_20 = at_frame(page, 20)
    assert label.inner_text() == f"t = 20 · phase 20/{PERIOD}"
    assert field_20 != field_0 and state(page)["arrows"] > 0
    # A cycle later the phase, and the field, are those of step 5, read from the cache.
    at_frame(page, 5)
    asked = len(seen)
    assert at_frame(page, 5 + PERIOD) == at_frame(page, 5)
    assert label.inner_text() == f"t = 5 · phase 5/{PERIOD}"
    page.get_by_test_id("timeline").fill(str(PERIOD))  # phase 0: cached too
    page.wait_for_function("window.editorState().rulesTime === 0")
    assert len(seen) == asked, seen[asked:]
    # Playing through fetches each phase at most once: never one request per frame.
    page.get_by_test_id("speed").select_option("8")
    page.get_by_test_id("play").click()
    page.wait_for_function("window.editorState().frame === 50 && !window.editorState().playing", timeout=20000)
    timed = [u for u in seen if "policy=timed" in u]
    phases = [u.rsplit("time=", 1)[1] for u in timed]
    assert len(phases) == len(set(phases)) and len(timed) <= PERIOD, phases


def test_a_static_rule_shows_no_phase_and_is_fetched_once(page, tmp_path):  # noqa: F811
    seen = rules_requests(page)
    open_scenario(page, tmp_path)
    page.get_by_test_id("policy").select_option("tiny")
    page.get_by_test_id("sim-steps").fill("30")
    simulate(page, 31)
    page.wait_for_function("window.editorState().rulesPolicy === 'tiny'")
    s = state(page)
    assert s["rulesPeriod"] is None and s["arrows"] > 0
    first = s["rulesField"]
    asked = len([u for u in seen if "policy=tiny" in u])
    for frame in (3, 17, 29):
        page.get_by_test_id("timeline").fill(str(frame))
        page.wait_for_function(f"window.editorState().frame === {frame}")
        assert not page.get_by_test_id("phase").is_visible()
        assert state(page)["rulesField"] == first
    assert len([u for u in seen if "policy=tiny" in u]) == asked == 1


def test_the_whole_cycle_downloads_a_phase_plan_and_a_refused_one_is_shown(page, tmp_path):  # noqa: F811
    open_scenario(page, tmp_path)
    page.get_by_test_id("export-format").select_option("vda5050")
    count = page.get_by_test_id("export-phases")
    assert not count.is_visible()
    page.get_by_test_id("export-when").select_option("cycle")
    count.fill("4")
    with page.expect_download() as download:
        page.get_by_test_id("export").click()  # uploads first: the map's rule is the timed default
    assert download.value.suggested_filename == "plus-vda5050-4-phases.zip"
    saved = tmp_path / "plan.zip"
    download.value.save_as(saved)
    with zipfile.ZipFile(io.BytesIO(saved.read_bytes())) as archive:
        names = set(archive.namelist())
        schedule = json.loads(archive.read("schedule.json"))
    assert names == {"schedule.json"} | {f"phase-0{k}/{f}" for k in range(4) for f in ("zone_set.json", "summary.json")}
    assert (schedule["period"], schedule["phases"], len(schedule["windows"])) == (PERIOD, 4, 4)
    note = page.get_by_test_id("export-note")
    assert note.inner_text().startswith(f"phase plan: 4 windows of {PERIOD // 4} steps")
    count.fill("1")
    downloads = []
    page.on("download", downloads.append)
    page.get_by_test_id("export").click()
    page.wait_for_function("document.getElementById('export-note').textContent.startsWith('export refused (422)')")
    assert "phases" in note.inner_text() and not downloads
