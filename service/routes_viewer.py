"""The web viewer at ``GET /``: the page that ``viewer/`` builds into ``service/static/`` (``make viewer``).

Served from disk on every request, so a viewer built after the service started shows up
on reload; without a build, ``/`` says how to make one (the API works either way).
"""
from __future__ import annotations

import re
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse

from service.errors import ApiError

STATIC_DIR = Path(__file__).resolve().parent / "static"
ASSET_NAME = re.compile(r"^[A-Za-z0-9_.-]+\.(js|css|svg|png|woff2?)$")
MEDIA_TYPES = {"js": "text/javascript", "css": "text/css", "svg": "image/svg+xml", "png": "image/png",
               "woff": "font/woff", "woff2": "font/woff2"}

NOT_BUILT = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>quadfield: viewer not built</title></head>
<body style="font-family: system-ui, sans-serif; max-width: 40em; margin: 3em auto; line-height: 1.5">
<h1>quadfield</h1>
<p>The service is running, but its web viewer has not been built.</p>
<p>Build it with <code>make viewer</code> (needs Node.js 20 or newer and npm; it runs
<code>npm ci &amp;&amp; npm run build</code> in <code>viewer/</code>) and reload this page.</p>
<p>The API works without it: see <a href="/docs">/docs</a>.</p>
</body></html>
"""

router = APIRouter(include_in_schema=False)


@router.get("/", response_class=HTMLResponse)
def index():
    page = STATIC_DIR / "index.html"
    if not page.is_file():
        return HTMLResponse(NOT_BUILT, status_code=503)
    return FileResponse(page, media_type="text/html", headers={"Cache-Control": "no-cache"})


@router.get("/assets/{name}")
def asset(name: str):
    path = STATIC_DIR / "assets" / name
    if not ASSET_NAME.match(name) or not path.is_file():
        raise ApiError(404, "not_found", f"There is no viewer asset '{name}'.")
    # file names carry a content hash, so a browser may keep them for good
    return FileResponse(path, media_type=MEDIA_TYPES[name.rsplit(".", 1)[1]],
                        headers={"Cache-Control": "public, max-age=31536000, immutable"})
