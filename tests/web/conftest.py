"""One live stack for the web tests: 16 point vehicles (their CLI, offset ports), a Gcs flying
them as a swarm with the ``webxr`` operator, and the 3-D view's server on a free port.

The stack runs on an asyncio loop of its own in a background thread (as the console runs it),
so each test can be a plain ``async def`` run in a fresh loop (the hook in tests/conftest.py) that talks to the
server over real sockets, and can read what the loop sees (``stack.gcs.loop.last_pair``).
Every wait is bounded; nothing sleeps to synchronise.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator

import pytest

from gcs.web.server import DEFAULT_DIST
from web_helpers import Stack


@pytest.fixture(scope="session")
def stack(session_port_offset: int) -> Iterator[Stack]:
    """The live stack, shared by every web test (bringing 16 vehicles up once is most of the cost),
    on a port block held for the session (tests/conftest.py)."""
    s = Stack()
    try:
        s.call(lambda: s.up(session_port_offset), 150.0)
        yield s
    finally:
        s.close()


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)
    if path is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but Debian's chromium is missing (scripts/ci-deps.sh should have installed it)")
        pytest.skip("Debian's chromium is not installed (apt-get install chromium); CI installs it")
    if not (DEFAULT_DIST / "index.html").is_file():
        if shutil.which("npm") is None and os.environ.get("CI") != "true":
            pytest.skip("gcs/web/static is not built and npm is missing here (make test builds it where npm exists)")
        pytest.fail("gcs/web/static/index.html is missing: run make test (it runs scripts/build-web.sh)")
    return path

