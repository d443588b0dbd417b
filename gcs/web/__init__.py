"""The 3-D view in the browser: the page's server and its WebSocket protocol (docs/web.md).

``start_web(gcs, host, port, token)`` serves the page and the WebSocket inside the asyncio loop
that runs the ``gcs.loop.Gcs``; ``swarmgcs view`` is the command around it. The page itself is
built from ``web/`` (three.js, esbuild) into ``gcs/web/static`` (package data) by the Makefile.
"""

from .server import WebServerHandle, start_web

__all__ = ["WebServerHandle", "start_web"]
