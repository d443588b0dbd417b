"""The WebSocket protocol against the live stack: schema, rate, bad input, tokens, origins."""

from __future__ import annotations

import json

import aiohttp
import numpy as np

from gcs.web.protocol import MAX_MESSAGE_BYTES, PROTOCOL
from gcs.web.server import WebServer

from web_helpers import N_VEHICLES, SPEED_FACTOR, Stack, next_of, wait_until

XR_RIGHT = {"type": "xr", "hands": {"left": None, "right": {"pos": [0.0, 1.1, -0.4], "quat": [0, 0, 0, 1],
                                                            "trigger": 0.0, "tracked": True}}}


def ws_url(port: int, token: str | None = None) -> str:
    return f"http://127.0.0.1:{port}/ws" + (f"?token={token}" if token else "")


async def test_scene_then_frames_with_every_vehicle_at_20_hz_or_more(stack: Stack):
    stack.swarm()
    async with aiohttp.ClientSession() as http, http.ws_connect(ws_url(stack.web.port)) as ws:
        scene = json.loads((await ws.receive(timeout=5.0)).data)
        assert scene["type"] == "scene" and scene["protocol"] == PROTOCOL
        assert scene["environment"]["walls"][0] == {"north_m": 80.0, "thickness_m": 4.0, "gap_east_min_m": 16.0,
                                                    "gap_east_max_m": 24.0}
        assert scene["environment"]["geofence"] == {"min_ned": [-60.0, -60.0, -40.0], "max_ned": [140.0, 60.0, 0.0]}
        assert scene["operator_kind"] == "webxr" and scene["control_needs_token"] is False and scene["authorised"]
        frames = [await next_of(ws, "frame") for _ in range(31)]
    f = frames[-1]
    v = f["vehicles"]
    assert v["sysid"] == list(range(1, N_VEHICLES + 1))
    assert all(p is not None and len(p) == 3 for p in v["pos_ned"])
    assert all(abs(np.linalg.norm(h) - 1.0) < 1e-2 for h in v["heading_ned"])
    # (on a busy machine a vehicle may miss heartbeats and sit out a while: members, not all 16)
    assert f["swarm_running"] and f["metrics"]["members"] == sum(v["member"]) >= N_VEHICLES // 2
    assert 0.0 <= f["metrics"]["p_group"] <= 1.0 and 0.0 <= f["metrics"]["m_group"] <= 1.0
    assert f["tuning"]["alpha"] == 2.0 and f["tuning"]["K"][0] == [1.0, 0.0, 0.0]
    assert f["link"]["vehicles"] == N_VEHICLES and 0 < f["link"]["ok"] <= N_VEHICLES
    # the centroid is the members' (all present vehicles' only when none is a member)
    centroid = np.mean(np.array(v["pos_ned"])[np.array(v["member"], dtype=bool)], axis=0)
    assert np.allclose(f["centroid_ned"], centroid, atol=0.02)
    assert f["operator"]["kind"] == "webxr" and f["operator"]["calibration"]["scale"] == 10.0
    # rate: frames are numbered as the server builds them; 30 Hz nominal, >= 20 Hz required
    seqs = [fr["seq"] for fr in frames]
    assert seqs == sorted(seqs)
    t0 = frames[0]["t_s"]
    t1 = frames[-1]["t_s"]  # the loop's clock runs SPEED_FACTOR times faster than the wall's
    wall_s = (t1 - t0) / SPEED_FACTOR
    assert wall_s > 0 and (seqs[-1] - seqs[0]) / wall_s >= 20.0, (seqs[-1] - seqs[0], wall_s)


async def test_malformed_messages_are_answered_and_counted_without_harm(stack: Stack):
    before = stack.web.stats()
    async with aiohttp.ClientSession() as http, http.ws_connect(ws_url(stack.web.port)) as ws:
        await next_of(ws, "scene")
        bad = ["not json", "[1]", '{"type": "bogus"}', '{"type": "xr", "hands": {"right": {"pos": [1]}}}',
               '{"type": "xr", "hands": 3}']
        codes = []
        for text in bad:
            await ws.send_str(text)
            codes.append((await next_of(ws, "error"))["code"])
        await ws.send_bytes(b"\x00\x01")
        codes.append((await next_of(ws, "error"))["code"])
        assert codes == ["malformed", "malformed", "unknown_type", "malformed", "malformed", "malformed"]
        await ws.send_str('{"type": "ping", "t_ms": 12}')
        assert (await next_of(ws, "pong"))["t_ms"] == 12
        seq = (await next_of(ws, "frame"))["seq"]
        assert (await next_of(ws, "frame"))["seq"] > seq  # still streaming
    after = stack.web.stats()
    assert after["malformed"] - before["malformed"] == 6 and after["xr_rejected"] - before["xr_rejected"] == 2


async def test_oversized_message_closes_only_that_page(stack: Stack):
    before = stack.web.stats()["oversized"]
    async with aiohttp.ClientSession() as http, http.ws_connect(ws_url(stack.web.port)) as other, \
            http.ws_connect(ws_url(stack.web.port)) as ws:
        await next_of(ws, "scene")
        await next_of(other, "scene")
        await ws.send_str(json.dumps({"type": "ping", "pad": "x" * (MAX_MESSAGE_BYTES + 10)}))
        closing = await ws.receive(timeout=5.0)
        while closing.type == aiohttp.WSMsgType.TEXT:  # frames already in flight
            closing = await ws.receive(timeout=5.0)
        assert closing.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.CLOSING)
        assert ws.close_code == aiohttp.WSCloseCode.MESSAGE_TOO_BIG
        seq = (await next_of(other, "frame"))["seq"]
        assert (await next_of(other, "frame"))["seq"] > seq  # the other page is unaffected
    await wait_until(lambda: stack.web.stats()["oversized"] > before, 5.0, "the oversized count")
    async with aiohttp.ClientSession() as http, http.ws_connect(ws_url(stack.web.port)) as ws:
        assert (await next_of(ws, "frame"))["vehicles"]["sysid"]  # and the server takes new pages


async def test_beyond_loopback_control_needs_the_token(stack: Stack):
    """A second server on the same GCS bound to all addresses (reached here over loopback only)."""

    async def start() -> WebServer:
        server = WebServer(stack.gcs, host="0.0.0.0", port=0, allow_remote=True, webxr=stack.source)
        await server.start()
        return server

    server = stack.call(start, 10.0)
    try:
        assert server.token and len(server.token) >= 20 and server.url.endswith(f"?token={server.token}")
        pushes = stack.source.pushes
        async with aiohttp.ClientSession() as http:
            async with http.ws_connect(ws_url(server.bound_port)) as ws:
                scene = await next_of(ws, "scene")
                assert scene["control_needs_token"] and not scene["authorised"]
                assert (await next_of(ws, "frame"))["vehicles"]["sysid"]  # viewing needs no token
                await ws.send_str(json.dumps(XR_RIGHT))
                assert (await next_of(ws, "error"))["code"] == "unauthorised"
                await ws.send_str(json.dumps({**XR_RIGHT, "token": "wrong"}))
                assert (await next_of(ws, "error"))["code"] == "unauthorised"
                await ws.send_str(json.dumps({"type": "auth", "token": "wrong"}))
                assert (await next_of(ws, "auth"))["ok"] is False
            assert server.stats.refused_control == 3 and stack.source.pushes == pushes
            async with http.ws_connect(ws_url(server.bound_port, server.token)) as ws:
                assert (await next_of(ws, "scene"))["authorised"]
                await ws.send_str(json.dumps(XR_RIGHT))
                await ws.send_str('{"type": "ping"}')
                await next_of(ws, "pong")  # messages are handled in order: the xr one is done
            assert server.stats.xr_accepted == 1 and stack.source.pushes == pushes + 1
            # a page from another origin is refused at the handshake
            r = await http.get(f"http://127.0.0.1:{server.bound_port}/ws", headers={
                "Origin": "http://evil.example", "Upgrade": "websocket", "Connection": "Upgrade",
                "Sec-WebSocket-Version": "13", "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="})
            assert r.status == 403 and server.stats.refused_origin == 1
    finally:
        stack.call(server.close, 10.0)


async def test_page_says_when_the_bundle_was_not_built(stack: Stack, tmp_path):
    async def start() -> WebServer:
        server = WebServer(stack.gcs, port=0, dist_dir=tmp_path)
        await server.start()
        return server

    server = stack.call(start, 10.0)
    try:
        async with aiohttp.ClientSession() as http:
            r = await http.get(f"http://127.0.0.1:{server.bound_port}/")
            assert r.status == 200 and "bundle was not built" in await r.text()
            assert (await http.get(f"http://127.0.0.1:{server.bound_port}/..%2Fconftest.py")).status == 404
            async with http.ws_connect(ws_url(server.bound_port)) as ws:
                assert (await next_of(ws, "frame"))["vehicles"]["sysid"]  # the WebSocket works regardless
    finally:
        stack.call(server.close, 10.0)
