"""The web inspector: static HTML, CSS and JavaScript modules served at /ui (no build step, no
request leaving the server; the page uses the public HTTP API only)."""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import RedirectResponse
from fastapi.staticfiles import StaticFiles

PAGES = Path(__file__).resolve().parent.parent / "ui"


def mount(app: FastAPI) -> None:
    @app.get("/ui", include_in_schema=False)
    async def ui() -> RedirectResponse:
        return RedirectResponse("/ui/")

    app.mount("/ui/", StaticFiles(directory=PAGES, html=True), name="ui")
