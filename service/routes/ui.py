"""The web inspector: static HTML, CSS and JavaScript modules served at /ui (no build step, no
request leaving the server; the page uses the public HTTP API only), and the bundled examples
it can open (the event chain of kb/examples, the clip of perception/examples)."""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

from service.pipeline import EXAMPLE_CHAIN, example_clip

PAGES = Path(__file__).resolve().parent.parent / "ui"


def mount(app: FastAPI) -> None:
    @app.get("/ui", include_in_schema=False)
    async def ui() -> RedirectResponse:
        return RedirectResponse("/ui/")

    @app.get("/ui/examples/chain.json", include_in_schema=False)
    async def example_chain() -> FileResponse:
        from importlib import resources
        return FileResponse(str(resources.files("kb").joinpath("examples", EXAMPLE_CHAIN)),
                            media_type="application/json")

    @app.get("/ui/examples/clip.mp4", include_in_schema=False)
    async def example_video() -> FileResponse:
        return FileResponse(example_clip(), media_type="video/mp4")

    @app.get("/ui/examples/clip.profile.json", include_in_schema=False)
    async def example_profile() -> FileResponse:  # the colour profile the clip ships with
        return FileResponse(example_clip().with_suffix(".profile.json"), media_type="application/json")

    app.mount("/ui/", StaticFiles(directory=PAGES, html=True), name="ui")
