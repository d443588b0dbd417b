"""End to end in a real browser: Debian's Chromium, headless, driven by Playwright (never its own
browser download), against the live stack with 16 point vehicles flying as a swarm.

The screenshot is kept at runs/tests/web/view.png (runs/ is ignored by git) to look at.
"""

from __future__ import annotations

import asyncio
import shutil
import tempfile
from pathlib import Path

import aiohttp
import numpy as np
import pytest

from web_helpers import N_VEHICLES, Hand, Stack, stream, wait_until

pytestmark = pytest.mark.slow  # run early (tests/conftest.py orders the slow files first)

SHOT = Path(__file__).resolve().parents[2] / "runs" / "tests" / "web" / "view.png"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]  # WebGL in software, no GPU


async def test_page_connects_draws_16_vehicles_and_sends_xr(stack: Stack, chromium_path: str):
    playwright_api = pytest.importorskip("playwright.async_api")
    profile = tempfile.mkdtemp(prefix="swarmgcs-chromium-")
    errors: list[str] = []
    try:
        async with playwright_api.async_playwright() as pw:
            ctx = await pw.chromium.launch_persistent_context(profile, executable_path=chromium_path, headless=True,
                                                              args=FLAGS, viewport={"width": 1024, "height": 640},
                                                              bypass_csp=True)  # lets Playwright evaluate test expressions
            try:
                page = ctx.pages[0] if ctx.pages else await ctx.new_page()
                page.on("pageerror", lambda e: errors.append(str(e)))
                await page.goto(stack.web.url, timeout=20_000)
                await page.wait_for_function(f"window.swarmgcs && swarmgcs.connected && swarmgcs.vehicleObjects === {N_VEHICLES}",
                                             timeout=60_000)
                seen = await page.evaluate("""() => ({
                    n: swarmgcs.vehicleObjects, webgl: swarmgcs.webgl,
                    meshes: swarmgcs.scene.getObjectByName('vehicles').children.filter(c => c.visible).length,
                    walls: swarmgcs.scene.getObjectByName('wall-0').children.length,
                    fence: !!swarmgcs.scene.getObjectByName('geofence'),
                    ground: !!swarmgcs.scene.getObjectByName('ground') })""")
                assert seen == {"n": N_VEHICLES, "webgl": True, "meshes": N_VEHICLES, "walls": 4, "fence": True,
                                "ground": True}
                # the HUD shows the loop's numbers
                await page.wait_for_function("document.getElementById('hud-link').textContent.endsWith('/16')",
                                             timeout=20_000)
                assert await page.text_content("#hud-alpha") == "2.00"
                frames = await page.evaluate("swarmgcs.frames")
                await page.wait_for_function(f"swarmgcs.frames >= {frames + 20}", timeout=30_000)  # still streaming
                # a (synthetic) operator engages the right hand: the page draws that plane
                await asyncio.to_thread(stack.swarm)
                async with aiohttp.ClientSession() as http, http.ws_connect(f"http://127.0.0.1:{stack.web.port}/ws") as ws:
                    hand = Hand()  # held so that the plane stands 10 m ahead (north) of the swarm, in view
                    fleet = stack.gcs.fleet()
                    centroid = np.nanmean(fleet.pos_ned, axis=0)
                    hand.pos = stack.source.calibration.position_to_tracking(
                        centroid + [10.0, 0.0, 0.0], stack.source.last_anchor_ned).tolist()
                    sender = asyncio.ensure_future(stream(ws, hand))
                    try:
                        await page.wait_for_function("""() => { const p = swarmgcs.scene.getObjectByName('plane-right');
                            return p.visible && !swarmgcs.scene.getObjectByName('plane-left').visible; }""", timeout=20_000)
                        SHOT.parent.mkdir(parents=True, exist_ok=True)
                        await page.screenshot(path=str(SHOT))
                    finally:
                        sender.cancel()
                        await asyncio.gather(sender, return_exceptions=True)
                assert SHOT.stat().st_size > 10_000
                # the page's own XR encoder, fed synthetic hands, reaches the loop's source
                pushes = stack.source.pushes
                sent = await page.evaluate("""() => swarmgcs.sendXrHands({right: {tracked: true, pos: [0, 1.1, -0.4],
                    quat: [0, 0, 0, 1], vel: null, trigger: 0, squeeze: 0}})""")
                assert sent is True
                await wait_until(lambda: stack.source.pushes > pushes, 10.0, "the page's xr message at the source")
            finally:
                await ctx.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    assert not errors, errors
