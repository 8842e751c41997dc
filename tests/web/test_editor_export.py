"""The editor's export download in a real browser: pick a format, press the button, get the service's zip."""

import io
import json
import zipfile

import pytest

from tests.web.test_editor import CHROMIUM, Canvas, add_group, base_url, browser, page, set_size  # noqa: F401

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason=f"no {CHROMIUM} (see tests/web/test_editor.py)")


@pytest.mark.parametrize("fmt, member", [("rmf", "nav_graph.yaml"), ("vda5050", "zone_set.json")])
def test_export_uploads_if_needed_and_downloads_the_zip(page, fmt, member, tmp_path):  # noqa: F811
    set_size(page, 6, 6)
    canvas = Canvas(page)
    page.get_by_role("radio", name="Obstacle").check()
    canvas.drag((2, 2), (4, 4))
    add_group(page, canvas, (0.5, 0.5), (5.5, 5.5))
    page.get_by_test_id("export-format").select_option(fmt)
    with page.expect_download() as download:
        page.get_by_test_id("export").click()  # not uploaded yet: the button uploads first
    assert download.value.suggested_filename == f"untitled-{fmt}.zip"
    saved = tmp_path / "export.zip"
    download.value.save_as(saved)
    with zipfile.ZipFile(io.BytesIO(saved.read_bytes())) as archive:
        assert sorted(archive.namelist()) == sorted([member, "summary.json"])
        summary = json.loads(archive.read("summary.json"))
    assert summary["format"] == fmt and summary["map"] == "untitled" and sum(summary["blocks"].values()) == 32
    assert page.evaluate("window.editorState().mapId")


def test_the_whole_cycle_of_a_static_rule_is_its_one_field_and_says_so(page, tmp_path):  # noqa: F811
    set_size(page, 6, 6)
    canvas = Canvas(page)
    add_group(page, canvas, (0.5, 0.5), (5.5, 5.5))
    page.get_by_test_id("export-format").select_option("nav2")
    page.get_by_test_id("export-when").select_option("cycle")
    with page.expect_download() as download:
        page.get_by_test_id("export").click()
    assert download.value.suggested_filename == "untitled-nav2.zip"
    saved = tmp_path / "export.zip"
    download.value.save_as(saved)
    with zipfile.ZipFile(io.BytesIO(saved.read_bytes())) as archive:
        assert "summary.json" in archive.namelist() and "schedule.json" not in archive.namelist()
    assert page.get_by_test_id("export-note").inner_text() == "the map's rule is static: one field, exported once"
