"""``swarmgcs console --web``: the loop that flies the vehicles also serves the 3-D view."""

from __future__ import annotations

import argparse
import asyncio
import urllib.request
from pathlib import Path

import pytest

from apps import console as cli
from gcs.console.proc_port import ProcessPort

def _args(tmp_path: Path, offset: int, *extra: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return parser.parse_args(["--embedded", "2", "--model", "point", "--speed-factor", "2", "--port-offset",
                              str(offset), "--out", str(tmp_path), *extra])


def test_remote_web_host_needs_allow_remote(tmp_path: Path) -> None:
    with pytest.raises(cli.BadInput, match="--allow-remote"):
        cli.build(_args(tmp_path, 0, "--web", "--web-host", "0.0.0.0"))


@pytest.mark.slow
async def test_console_serves_the_view_from_its_loop(tmp_path: Path, port_offset: int) -> None:
    cfg, _settings, run_dir = cli.build(_args(tmp_path, port_offset, "--web", "--web-port", "0"))
    port = ProcessPort(cfg)
    port.start()
    try:
        await port.wait_ready(90.0)
        url = (run_dir / "web.url").read_text().split()[0]  # written before the loop reports ready
        assert url.startswith("http://127.0.0.1:")
        page = await asyncio.to_thread(lambda: urllib.request.urlopen(url, timeout=10).read().decode())
        assert "<html" in page.lower()
        assert any("3-D view at " + url in str(e) for e in port.drain_events())  # shown in the event log
    finally:
        await port.aclose(timeout_s=60.0)
    assert port.closed
