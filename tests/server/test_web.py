"""The editor page is served beside the API without shadowing it (the page itself: tests/web)."""

from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import PROJECT_ROOT, Settings


def _client(tmp_path, **overrides):
    values = dict(data_dir=tmp_path / "data", shipped_models_dir=tmp_path / "none", scenarios_root=tmp_path)
    return TestClient(create_app(Settings(**(values | overrides))))


def test_the_page_and_its_assets_are_served_and_the_api_is_not_shadowed(tmp_path):
    with _client(tmp_path) as c:
        page = c.get("/")
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        assert 'src="assets/app.js"' in page.text
        for name, kind in (("app.js", "javascript"), ("canvas.js", "javascript"), ("scenario.js", "javascript"),
                           ("style.css", "text/css")):
            r = c.get(f"/assets/{name}")
            assert r.status_code == 200 and kind in r.headers["content-type"], name
            assert r.headers["cache-control"] == "no-cache"
        assert c.get("/assets/%2e%2e/server/settings.py").status_code == 404  # no way out of the folder
        assert c.get("/health").json()["status"] == "ok"
        assert c.get("/docs").status_code == 200
        schema = c.get("/openapi.json").json()
        assert "/" not in schema["paths"] and not any(p.startswith("/assets") for p in schema["paths"])


def test_the_default_assets_dir_is_the_repositorys(tmp_path):
    assert Settings().web_assets_dir == PROJECT_ROOT / "web_assets"
    assert (Settings().web_assets_dir / "index.html").is_file()


def test_without_the_assets_the_api_still_starts(tmp_path):
    with _client(tmp_path, web_assets_dir=tmp_path / "missing") as c:
        assert c.get("/").status_code == 404
        assert c.get("/health").status_code == 200
