"""The page itself: ``index.html`` and the bundle's assets from the built folder (package data
``gcs/web/static``); a plain page saying how to build the bundle when it is missing. Which files
may be served and the headers every answer carries are the security policy's
(``gcs.web.policy.asset_path``, ``response_headers``): this module only serves."""

from __future__ import annotations

from pathlib import Path

from aiohttp import web

from .policy import asset_path, response_headers

__all__ = ["NOT_BUILT_PAGE", "StaticFiles"]

NOT_BUILT_PAGE = """<!doctype html><html><head><meta charset="utf-8"><title>swarmgcs view: not built</title></head>
<body style="font-family:sans-serif;max-width:40em;margin:3em auto">
<h1>The 3-D view's bundle was not built</h1>
<p>The server is running (its WebSocket at <code>/ws</code> works), but <code>{dist}</code> holds no
<code>index.html</code>. Building it needs Node.js and npm: run <code>make test</code> or
<code>make demo</code> (they build it when npm is there), or by hand
<code>cd web &amp;&amp; npm ci &amp;&amp; npm run build</code>.</p>
<p id="swarmgcs-not-built">bundle missing</p></body></html>
"""


class StaticFiles:
    def __init__(self, dist_dir: Path) -> None:
        self.dist_dir = dist_dir

    @property
    def built(self) -> bool:
        return (self.dist_dir / "index.html").is_file()

    def add_routes(self, app: web.Application) -> None:
        app.router.add_get("/", self.index)
        app.router.add_get("/{name}", self.asset)

    async def index(self, request: web.Request) -> web.StreamResponse:
        page = self.dist_dir / "index.html"
        if not page.is_file():
            return web.Response(text=NOT_BUILT_PAGE.format(dist=self.dist_dir), content_type="text/html",
                                headers=response_headers())
        return web.FileResponse(page, headers=response_headers())

    async def asset(self, request: web.Request) -> web.StreamResponse:
        path = asset_path(self.dist_dir, request.match_info["name"])
        if path is None:
            raise web.HTTPNotFound()
        return web.FileResponse(path, headers=response_headers())
