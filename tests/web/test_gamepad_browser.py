"""A gamepad in a real browser steers the swarm: Debian's Chromium, headless, with a standard-
mapping pad supplied to the page by an init script (``navigator.getGamepads``), against a small
live stack of its own (4 point vehicles flying as a swarm, the ``gamepad`` operator, the view's
server): the page's polls reach the source, a shoulder press engages the right hand, the right
stick moves its plane north of the swarm, the loop's influence pulls the agents north, and an
unplugged pad fades the hand out from where it was."""

from __future__ import annotations

import asyncio
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from gcs.frames import GeoPoint
from gcs.loop import Gcs, GcsConfig, LinkConfig, LoopConfig
from gcs.loop.preflight import PreflightPolicy
from gcs.loop.vehicles_proc import VehiclesProcess, VehicleSpec
from gcs.types import CouzinParams, Tuning
from gcs.web.server import start_web
from px4_contract import DEFAULT_HOME
from vr_input import make_source
from web_helpers import ENV, stop_all, wait_until

from test_browser import FLAGS

pytestmark = pytest.mark.slow  # run early (tests/conftest.py orders the slow files first)

SHOT = Path(__file__).resolve().parents[2] / "runs" / "tests" / "web" / "gamepad.png"
N = 4
SPEED = 3.0  # simulated seconds per wall second: a quicker take-off, slack left for a busy box
PAD_SCRIPT = """
window.__pad = {id: "test pad (STANDARD GAMEPAD)", index: 0, connected: true, mapping: "standard", timestamp: 0,
  axes: [0, 0, 0, 0], buttons: Array.from({length: 17}, () => ({pressed: false, touched: false, value: 0}))};
window.__padOn = true;
Object.defineProperty(Navigator.prototype, "getGamepads",
  {configurable: true, value: function () { return window.__padOn ? [window.__pad] : []; }});
window.__button = (i, v) => { window.__pad.buttons[i] = {pressed: v >= 0.5, touched: v > 0, value: v}; };
"""


class SmallStack:
    def __init__(self) -> None:
        self.gcs = self.web = self.vehicles = self.source = None
        self.tmp = Path(tempfile.mkdtemp(prefix="swarmgcs-pad-test-"))

    async def up(self, offset: int) -> None:
        self.source = make_source({"kind": "gamepad", "anchor_smoothing_s": 0.2, "fade_out_s": 0.4,
                                   "stale_s": 2.0},  # a busy box pauses the page's polls
                                  environment=ENV, seed=0)
        ref = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)
        # the vehicles' offboard-loss time kept at 5 s (the default policy sets 1 s): a busy box
        # starves the loop for longer than that, and a swarm that keeps dropping out is not this test
        policy = PreflightPolicy(values={**PreflightPolicy().values, "COM_OF_LOSS_T": 5.0}, max_offboard_loss_s=5.0)
        config = GcsConfig(link=LinkConfig(host="127.0.0.1", port_offset=offset), loop=LoopConfig(seed=0),
                           reference=ref, speed_factor=SPEED, preflight=policy)
        self.gcs = Gcs.open(config, params=CouzinParams(dr_o=6.0, dr_a=14.0), environment=ENV,
                            tuning=Tuning(2.0, 1.0, 0.5), source=self.source)
        await self.gcs.start()
        self.web = await start_web(self.gcs, "127.0.0.1", 0, environment=ENV)
        self.vehicles = VehiclesProcess(VehicleSpec(count=N, model="point", speed_factor=SPEED, port_offset=offset,
                                                    params=(("COM_OF_LOSS_T", 5.0),)),
                                        stderr_path=self.tmp / "vehicles.stderr")
        await self.vehicles.start()
        await self.gcs.wait_for_vehicles(N, timeout_s=60.0)
        for verb in (self.gcs.arm_all, lambda: self.gcs.takeoff_all(4.0, timeout_s=60.0), self.gcs.start_swarm):
            result = await verb()
            assert result.ok, result.describe()

    async def keep_swarm(self) -> None:
        """A busy box can starve the stack past the vehicles' offboard-loss time (they hold and
        leave the swarm; the source is sampled only while it has members): start it again."""
        async for snap in self.gcs.snapshots():
            if snap.swarm_running is False or not snap.members.any():
                await self.gcs.start_swarm()

    async def down(self) -> None:
        await stop_all(self.web, self.gcs, self.vehicles)
        shutil.rmtree(self.tmp, ignore_errors=True)




async def test_a_browser_gamepad_moves_the_plane_and_the_swarm_answers(port_offset: int, chromium_path: str):
    playwright_api = pytest.importorskip("playwright.async_api")
    stack = SmallStack()
    profile = tempfile.mkdtemp(prefix="swarmgcs-chromium-")
    errors: list[str] = []
    try:
        await asyncio.wait_for(stack.up(port_offset), 120.0)
        src = stack.source
        keeper = asyncio.ensure_future(stack.keep_swarm())
        pair = lambda: stack.gcs.loop.last_pair  # noqa: E731 - what the loop sampled last
        async with playwright_api.async_playwright() as pw:
            ctx = await pw.chromium.launch_persistent_context(profile, executable_path=chromium_path, headless=True,
                                                              args=FLAGS, viewport={"width": 1024, "height": 640},
                                                              bypass_csp=True)
            try:
                await ctx.add_init_script(PAD_SCRIPT)
                page = ctx.pages[0] if ctx.pages else await ctx.new_page()
                page.on("pageerror", lambda e: errors.append(str(e)))
                await page.goto(stack.web.url, timeout=20_000)
                await page.wait_for_function("window.swarmgcs && swarmgcs.connected && swarmgcs.sentPad > 10",
                                             timeout=60_000)  # the bundle and WebGL start slowly when busy
                assert await page.text_content("#hud-pad") == "sending"
                await wait_until(lambda: src.live and src.pushes > 10, 10.0, "the page's polls at the source")
                # right shoulder: press and let go once (toggle): the right hand fades in
                await page.evaluate("__button(5, 1)")
                await wait_until(lambda: src.hand_state("right")["clutch"], 5.0, "the shoulder press")
                await page.evaluate("__button(5, 0)")
                await wait_until(lambda: (p := pair()) is not None and p.right.weight == 1.0, 30.0, "the fade-in")
                assert pair().left.weight == 0.0
                # right stick up: the plane moves north of the swarm, the agents are pulled north
                await page.evaluate("__pad.axes[3] = -1")
                await wait_until(lambda: src.hand_state("right")["offset_ne_m"][0] > 6.0, 20.0, "the plane to move north")
                await page.evaluate("__pad.axes[3] = 0")
                snap = await wait_until(lambda: (s := stack.gcs.snapshot()) is not None and s.members.any()
                                        and s.u_ned[s.members, 0].mean() > 0.5 and s, 30.0, "a pull to the north")
                p = pair().right
                centroid = snap.fleet.pos_ned[snap.members].mean(axis=0)
                assert np.allclose(p.normal_ned, [1, 0, 0]) and p.pos_ned[0] - centroid[0] > 3.0
                assert abs(snap.u_ned[snap.members, 1].mean()) < 0.5 * snap.u_ned[snap.members, 0].mean()
                # the aids: the right plane drawn, the loop's push as an arrow at the centroid, the HUD
                # naming a northerly push. N, NE or NW: the HUD's compass point N covers 22.5 deg each
                # side, while the pull asserted above allows 26.6 deg (east under half of north), and
                # the swarm moves on between that snapshot and the frame the page draws (run 25 of
                # docs/reliability.md waited 10 s for 'N ' and failed). 30 s: a liveness bound for
                # Chromium's software WebGL on a busy box
                await page.wait_for_function("""() => swarmgcs.scene.getObjectByName('plane-right').visible
                    && swarmgcs.scene.getObjectByName('push-arrow').visible
                    && /^(N|NE|NW) /.test(document.getElementById('hud-push').textContent)""", timeout=30_000)
                assert (await page.text_content("#hud-right")).startswith("faces N · w 1.00")
                SHOT.parent.mkdir(parents=True, exist_ok=True)
                await page.screenshot(path=str(SHOT))
                # unplugged: gamepad_release, the hand fades out from where it was
                offset = src.hand_state("right")["offset_ne_m"]
                await page.evaluate("window.__padOn = false")
                await wait_until(lambda: pair().right.weight == 0.0, 10.0, "the fade-out")
                assert not src.live and src.hand_state("right")["offset_ne_m"] == offset
            finally:
                await ctx.close()
                keeper.cancel()
    finally:
        await asyncio.wait_for(stack.down(), 60.0)
        shutil.rmtree(profile, ignore_errors=True)
    assert not errors, errors
