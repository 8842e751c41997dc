"""The editor and playback page (DESIGN §11): ``/`` serves ``web_assets/index.html``, ``/assets/*`` the rest.

Plain files, no build step; the page talks to the API routes with relative URLs, so it works
behind any prefix the service is mounted under. Neither route is part of the OpenAPI schema.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

INDEX = "index.html"
# The page is small and changes with the service: revalidate instead of caching stale copies.
_NO_STALE = {"Cache-Control": "no-cache"}


class _Assets(StaticFiles):
    def file_response(self, *args, **kwargs):
        response = super().file_response(*args, **kwargs)
        response.headers.update(_NO_STALE)
        return response


def add_editor(app: FastAPI, directory: Path) -> bool:
    """Serve the page from ``directory`` when it holds ``index.html``; returns whether it does.

    A missing folder (an install without the assets) leaves the API as it is rather than
    failing the start: the page is a convenience, the API is the service.
    """
    directory = Path(directory)
    index = directory / INDEX
    if not index.is_file():
        return False

    @app.get("/", include_in_schema=False)
    def editor() -> FileResponse:
        return FileResponse(index, media_type="text/html", headers=_NO_STALE)

    app.mount("/assets", _Assets(directory=directory), name="assets")
    return True
