"""WebXR input at its boundary: synthetic ``xr`` messages in the documented format, over the real
WebSocket, move the planes the running loop sees; the clutch, tracking loss and a silent page."""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

import aiohttp
import numpy as np

from web_helpers import N_VEHICLES, WEBXR_CFG, Hand, Stack, next_of, stream, wait_until

ANCHOR = np.array([0.0, 0.0, -10.0])  # web_helpers.WEBXR_CFG's fixed anchor; the rest point maps onto it


def right(stack: Stack) -> Any:
    pair = stack.gcs.loop.last_pair
    return None if pair is None else pair.right


async def test_xr_messages_drive_the_loops_planes(stack: Stack):
    stack.swarm()  # the source is sampled only while the swarm has members
    hand = Hand()
    accepted = stack.web.stats()["xr_accepted"]
    async with aiohttp.ClientSession() as http, http.ws_connect(f"http://127.0.0.1:{stack.web.port}/ws") as ws:
        await next_of(ws, "scene")
        sender = asyncio.ensure_future(stream(ws, hand))
        try:
            # engaged: the trigger fades the hand in; the plane sits at the anchor, normal south
            p = await wait_until(lambda: (r := right(stack)) is not None and r.weight == 1.0 and r, 10.0, "engage")
            assert p.engaged and np.allclose(p.pos_ned, ANCHOR, atol=1e-6) and np.allclose(p.normal_ned, [-1, 0, 0])
            snap = stack.gcs.snapshot()
            assert snap.members.sum() >= N_VEHICLES // 2 and np.linalg.norm(snap.u_ned[snap.members], axis=1).max() > 0
            # the hand moves 20 cm right and 10 cm up: the plane moves 2 m east and 1 m up (scale 10)
            hand.pos = [0.2, 1.2, -0.4]
            p = await wait_until(lambda: (r := right(stack)) is not None and np.allclose(
                r.pos_ned, ANCHOR + [0.0, 2.0, -1.0], atol=1e-6) and r, 10.0, "the plane to follow the hand")
            frame = await next_of(ws, "frame")
            for _ in range(30):  # the frames show what the loop sees
                if frame["planes"]["right"] and np.allclose(frame["planes"]["right"]["pos"], p.pos_ned, atol=0.01):
                    break
                frame = await next_of(ws, "frame")
            assert np.allclose(frame["planes"]["right"]["pos"], p.pos_ned, atol=0.01)
            assert frame["planes"]["right"]["engaged"] and frame["planes"]["left"] is None
            assert frame["operator"]["xr_live"] is True

            # clutch released: the weight fades to zero and the plane stays where it was. Every
            # tick's weight is read by a tick listener: it falls no faster than the fade allows
            # (1 / fade_out_s = 2.5 per s), and so takes at least fade_out_s from full to nothing.
            # Values in between are seen only when ticks come faster than the fade: this stack's
            # loop runs on the wall clock, and a starved box put 0.41 s (more than fade_out_s,
            # 0.4 s) between two ticks, in which the weight went from 1 to 0 (run 25)
            held = p.pos_ned.copy()
            seen: list[tuple[float, float]] = []  # (t_s, weight) per tick

            def on_tick(snap: object, out: object) -> None:
                r = right(stack)
                if r is not None:
                    seen.append((snap.t_s, r.weight))  # type: ignore[attr-defined]
            stack.gcs.loop.tick_listeners.append(on_tick)

            def released() -> bool:
                r = right(stack)
                assert np.allclose(r.pos_ned, held, atol=1e-6), "the plane jumped while fading out"
                return bool(seen) and seen[-1][1] == 0.0 and not r.engaged

            async def engaged_tick() -> int:
                """Wait for a tick that saw the hand fully in; the index to fade from."""
                await wait_until(lambda: bool(seen) and seen[-1][1] == 1.0, 10.0, "a tick with the hand in")
                return len(seen) - 1

            def faded(what: str, start: int) -> None:
                t = np.array([x for x, _ in seen[start:]])
                w = np.array([x for _, x in seen[start:]])
                assert w[0] == 1.0 and w[-1] == 0.0, (what, seen[start:])
                assert (np.diff(w) <= 0).all(), (what, seen)  # never back up while fading out
                rate = -np.diff(w) / np.maximum(np.diff(t), 1e-9)
                fade_s = WEBXR_CFG["fade_out_s"]
                assert rate.max() <= 1.0 / fade_s + 1e-6, (what, seen)
                assert t[-1] - t[0] >= fade_s - 1e-6, (what, seen)  # full to nothing took the fade's time at least
                if np.diff(t).max() < fade_s:  # ticks faster than the fade: it was seen on its way down
                    assert ((w > 0.0) & (w < 1.0)).any(), (what, seen)

            start = await engaged_tick()
            hand.trigger = 0.0
            await wait_until(released, 10.0, "the clutch release to fade out")
            faded("clutch released", start)
            snap = await wait_until(lambda: (s := stack.gcs.snapshot()) and not np.abs(s.u_ned).any() and s, 5.0,
                                    "no influence once released")

            # tracking loss: re-engage, then the browser reports an emulated pose far away
            hand.trigger = 1.0
            await wait_until(lambda: right(stack).weight == 1.0, 10.0, "re-engage")
            held = right(stack).pos_ned.copy()
            start = await engaged_tick()
            hand.tracked, hand.pos = False, [3.0, 0.5, 2.0]
            await wait_until(released, 10.0, "tracking loss to fade out")
            faded("tracking lost", start)

            # a page that goes silent: lost after stale_s, then the same fade
            hand.tracked, hand.pos = True, [0.0, 1.1, -0.4]
            await wait_until(lambda: right(stack).weight == 1.0 and np.allclose(right(stack).pos_ned, ANCHOR),
                             10.0, "re-engage at the rest point")
            held = right(stack).pos_ned.copy()
            start = await engaged_tick()
            hand.sending = False
            await wait_until(released, 10.0, "a silent page to fade out")
            faded("page silent", start)
            stack.gcs.loop.tick_listeners.remove(on_tick)
        finally:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sender
    assert stack.web.stats()["xr_accepted"] > accepted + 20
    # the page closed: nothing is live any more
    await wait_until(lambda: not stack.source.live, 5.0, "the source to go idle")
