"""The gamepad operator: sticks, triggers, shoulders, stick presses, a silent pad, the message
format, recording and bit-identical replay, and the evdev reader against a fake device."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from gcs.types import Environment, SwarmView
from vr_input import Recorder, ReplaySource, make_source
from vr_input.base import OperatorConfigError, SourceUnavailableError
from vr_input.gamepad import GamepadMessageError, GamepadSource, pad_state, parse_gamepad_message
from vr_input.gamepad_evdev import EV_ABS, EV_KEY, EvdevReader, map_event, standard_codes

ENV = Environment()
TAU = 0.1


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def view(t_s: float, centroid=(0.0, 0.0, -10.0)) -> SwarmView:
    pos = np.array([centroid]) + np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    return SwarmView(t_s, pos, np.zeros_like(pos), ENV)


def fixed_source(**kw) -> tuple[GamepadSource, Clock]:
    from vr_input.calibration import CentroidAnchor
    from vr_input.fading import FadeSettings

    clock = Clock()
    src = GamepadSource(anchor=CentroidAnchor("fixed", np.array([0.0, 0.0, -10.0])), fade=FadeSettings(0.2, 0.4),
                        monotonic=clock, stale_s=0.25, **kw)
    return src, clock


def run(src: GamepadSource, clock: Clock, pad, seconds: float, t0: float):
    """Push ``pad`` and sample every tick for ``seconds`` (loop and wall time move together)."""
    t, pair = t0, None
    for _ in range(round(seconds / TAU)):
        clock.t = t
        if pad is not None:
            src.push(pad)
        pair = src.sample(t, view(t))
        t += TAU
    return pair, t


SHOULDER_R = pad_state(buttons=[0, 0, 0, 0, 0, 1])
REST = pad_state()


def test_shoulder_toggles_the_hand_in_with_the_fade_and_the_stick_moves_it_north_east():
    src, clock = fixed_source(hand_speed_m_s=4.0, deadzone=0.1)
    pair, t = run(src, clock, REST, 0.3, 0.0)
    assert pair.right.valid and not pair.right.engaged and pair.right.weight == 0.0
    pair, t = run(src, clock, SHOULDER_R, 0.1, t)  # press once: engaged (toggle)
    assert 0.0 < pair.right.weight < 1.0  # fading in over 0.2 s
    pair, t = run(src, clock, REST, 0.3, t)
    assert pair.right.weight == 1.0 and pair.right.engaged and pair.left.weight == 0.0
    assert np.allclose(pair.right.pos_ned, [0, 0, -10]) and np.allclose(pair.right.normal_ned, [1, 0, 0])
    # right stick full up (y = -1) for 1 s: 4 m north; then full right: east
    pair, t = run(src, clock, pad_state(axes=[0, 0, 0, -1.0]), 1.0, t)
    assert np.allclose(pair.right.pos_ned, [4.0, 0, -10])
    north = pair.right.pos_ned[0]
    assert pair.right.vel_ned[0] > 1.0  # the plane reports that it moves
    pair, t = run(src, clock, pad_state(axes=[0, 0, 0.5, 0]), 1.0, t)  # half right: (0.5-0.1)/0.9 of 4 m/s
    assert pair.right.pos_ned[0] == pytest.approx(north)
    assert pair.right.pos_ned[1] == pytest.approx(4.0 * 0.4 / 0.9 * 0.9, abs=4.0 * 0.4 / 0.9 * 0.1 + 1e-9)
    # released stick: the plane stays where it is; the left stick moved nothing of the right hand
    held = pair.right.pos_ned.copy()
    pair, t = run(src, clock, pad_state(axes=[1.0, 0, 0, 0.05]), 0.5, t)  # right stick inside the dead zone
    assert np.allclose(pair.right.pos_ned, held)
    assert pair.left.pos_ned[1] > 0  # the left stick moved the left plane east


def test_trigger_sets_height_and_a_stick_press_turns_the_normal():
    src, clock = fixed_source(height_span_m=10.0)
    pair, t = run(src, clock, pad_state(buttons=[0] * 7 + [0.5]), 0.3, 0.0)
    assert pair.right.pos_ned[2] == pytest.approx(-15.0)  # half pressed: 5 m above the swarm
    assert np.allclose(pair.right.normal_ned, [1, 0, 0]) and np.allclose(pair.left.normal_ned, [0, 1, 0])
    press = pad_state(buttons=[0] * 11 + [1])  # right stick press
    pair, t = run(src, clock, press, 0.5, t)  # held down for 5 readings: one edge, one turn
    assert np.allclose(pair.right.normal_ned, [0, 1, 0])
    pair, t = run(src, clock, REST, 0.1, t)
    pair, t = run(src, clock, press, 0.1, t)
    assert np.allclose(pair.right.normal_ned, [0, 0, 1])  # north -> east -> down
    assert src.hand_state("right")["normal"] == "down"


def test_a_silent_pad_fades_the_hands_from_where_they_were_and_lets_go():
    src, clock = fixed_source()
    pair, t = run(src, clock, SHOULDER_R, 0.1, 0.0)
    pair, t = run(src, clock, pad_state(axes=[0, 0, 1.0, 0]), 0.5, t)
    assert pair.right.weight == 1.0
    weights, held = [], None
    for _ in range(10):  # no pushes any more: the last reading counts for stale_s, then lost
        clock.t = t
        pair = src.sample(t, view(t))
        weights.append(pair.right.weight)
        if pair.right.weight < 1.0:
            held = pair.right.pos_ned.copy() if held is None else held
            assert np.allclose(pair.right.pos_ned, held), "the plane jumped while fading out"
        t += TAU
    assert weights[-1] == 0.0 and weights == sorted(weights, reverse=True) and any(0 < w < 1 for w in weights)
    pair, t = run(src, clock, REST, 0.5, t)  # the pad comes back: the clutch was let go
    assert pair.right.weight == 0.0 and not src.hand_state("right")["clutch"]


def test_a_second_owner_is_refused_while_the_first_is_live():
    src, clock = fixed_source()
    a, b = object(), object()
    assert src.push(REST, owner=a)
    assert not src.push(REST, owner=b) and src.refused_busy == 1
    clock.t = 1.0  # a went quiet
    assert src.push(REST, owner=b)
    src.release(owner=a)  # not the owner any more: nothing happens
    assert src.live
    src.release(owner=b)
    assert not src.live


def test_hold_clutch_and_recentre():
    src, clock = fixed_source(clutch="hold")
    pair, t = run(src, clock, pad_state(axes=[0, 0, 1.0, 0], buttons=[0, 0, 0, 0, 0, 1]), 1.0, 0.0)
    assert pair.right.weight == 1.0 and pair.right.pos_ned[1] > 3.0
    pair, t = run(src, clock, REST, 0.5, t)
    assert pair.right.weight == 0.0  # let go of the shoulder
    pair, t = run(src, clock, pad_state(buttons=[1]), 0.1, t)  # A: both planes back onto the swarm
    assert np.allclose(pair.right.pos_ned, [0, 0, -10])


@pytest.mark.parametrize("msg, field", [
    ({"mapping": "", "axes": [0] * 4, "buttons": [0] * 17}, "gamepad.mapping"),
    ({"mapping": "standard", "axes": [0] * 3, "buttons": [0] * 17}, "gamepad.axes"),
    ({"mapping": "standard", "axes": [0, 0, 2, 0], "buttons": [0] * 17}, "gamepad.axes"),
    ({"mapping": "standard", "axes": [0] * 4, "buttons": [0] * 17 + [True]}, "gamepad.buttons"),
    ({"mapping": "standard", "axes": [0] * 4, "buttons": [-0.1] + [0] * 16}, "gamepad.buttons"),
    ({"mapping": "standard", "axes": [0] * 4, "buttons": [0] * 17, "id": 3}, "gamepad.id"),
])
def test_bad_messages_name_the_field(msg, field):
    with pytest.raises(GamepadMessageError, match=field.replace(".", r"\.")):
        parse_gamepad_message(msg)


def test_a_good_message_is_padded_to_the_standard_lengths():
    s = parse_gamepad_message({"mapping": "standard", "id": "pad", "axes": [0.5, -0.5, 0, 0, 0.1],
                               "buttons": [0, 1] + [0] * 10})
    assert s.axes == (0.5, -0.5, 0.0, 0.0) and len(s.buttons) == 17 and s.buttons[1] == 1.0 and s.pad_id == "pad"


def test_config_keys_are_checked():
    with pytest.raises(OperatorConfigError, match="operator.normal_cycle"):
        make_source({"kind": "gamepad", "normal_cycle": "north,up"}, environment=ENV, seed=0)
    with pytest.raises(OperatorConfigError, match="operator.clutch"):
        make_source({"kind": "gamepad", "clutch": "press"}, environment=ENV, seed=0)
    assert isinstance(make_source({"kind": "gamepad"}, environment=ENV, seed=0), GamepadSource)


def test_recorded_and_replayed_bit_identically(tmp_path):
    src, clock = fixed_source()
    path = tmp_path / "pad.jsonl"
    rec = Recorder(src, path)
    script = [SHOULDER_R] + [pad_state(axes=[0.3, -0.7, 0.9, -0.2], buttons=[0] * 6 + [0.3, 0.8])] * 20 + [
        pad_state(buttons=[0] * 11 + [1])] + [REST] * 5 + [None] * 8
    times, pairs = [], []
    for k, pad in enumerate(script):
        t = k * TAU
        clock.t = t
        if pad is not None:
            src.push(pad)
        pairs.append(rec.sample(t, view(t, centroid=(0.5 * k, 0.0, -10.0))))
        times.append(t)
    rec.close()
    replay = ReplaySource(path)
    for t, want in zip(times, pairs, strict=True):
        got = replay.sample(t, view(t))
        for g, w in zip(got, want, strict=True):
            for name in ("pos_ned", "normal_ned", "vel_ned"):
                assert np.array_equal(getattr(g, name), getattr(w, name))
            assert (g.valid, g.engaged, g.t_s, g.weight) == (w.valid, w.engaged, w.t_s, w.weight)
    assert any(p.right.weight == 1.0 for p in pairs)


# ------------------------------------------------------------------ evdev, at the device boundary
ECODES = SimpleNamespace(BTN_SOUTH=304, BTN_EAST=305, BTN_NORTH=307, BTN_WEST=308, BTN_TL=310, BTN_TR=311,
                         BTN_TL2=312, BTN_TR2=313, BTN_SELECT=314, BTN_START=315, BTN_MODE=316, BTN_THUMBL=317,
                         BTN_THUMBR=318, ABS_X=0, ABS_Y=1, ABS_Z=2, ABS_RX=3, ABS_RY=4, ABS_RZ=5)


def test_map_event_follows_the_kernel_gamepad_layout():
    codes = standard_codes(ECODES)
    ranges = {0: (-32768, 32767), 4: (-32768, 32767), 5: (0, 255)}
    s = pad_state()
    s = map_event(s, EV_KEY, ECODES.BTN_TR, 1, codes, ranges.__getitem__)
    s = map_event(s, EV_ABS, ECODES.ABS_RY, -32768, codes, ranges.__getitem__)
    s = map_event(s, EV_ABS, ECODES.ABS_RZ, 255, codes, ranges.__getitem__)
    s = map_event(s, EV_ABS, ECODES.ABS_X, 32767, codes, ranges.__getitem__)
    s = map_event(s, EV_KEY, ECODES.BTN_THUMBL, 1, codes, ranges.__getitem__)
    assert s.buttons[5] == 1.0 and s.buttons[7] == 1.0 and s.buttons[10] == 1.0
    assert s.axes == (1.0, 0.0, 0.0, -1.0)
    assert map_event(s, 0, 0, 0, codes, ranges.__getitem__) is s  # a SYN report changes nothing


class FakeDevice:
    """python-evdev's InputDevice, as far as the reader uses it; events are queued by the test."""

    def __init__(self) -> None:
        import os

        self._r, self._w = os.pipe()
        self.fd = self._r
        self.queue: list[SimpleNamespace] = []
        self.lock = threading.Lock()
        self.name = "fake pad"
        self.closed = False

    def feed(self, *events: tuple[int, int, int]) -> None:
        import os

        with self.lock:
            self.queue.extend(SimpleNamespace(type=t, code=c, value=v) for t, c, v in events)
        os.write(self._w, b"x")

    def read_one(self):
        import os

        with self.lock:
            if not self.queue:
                os.read(self._r, 4096) if self._has_bytes() else None
                return None
            return self.queue.pop(0)

    def _has_bytes(self) -> bool:
        import select

        return bool(select.select([self._r], [], [], 0)[0])

    def absinfo(self, code: int):
        return SimpleNamespace(min=-32768, max=32767) if code in (0, 1, 3, 4) else SimpleNamespace(min=0, max=255)

    def close(self) -> None:
        self.closed = True


def test_evdev_reader_pushes_the_pad_into_the_source_and_keeps_it_live():
    dev = FakeDevice()
    fake = SimpleNamespace(InputDevice=lambda path: dev, ecodes=ECODES, list_devices=lambda: [])
    src = GamepadSource()
    reader = EvdevReader(src, "/dev/input/event7", evdev_module=fake)
    try:
        dev.feed((EV_KEY, ECODES.BTN_TR, 1), (EV_ABS, ECODES.ABS_RX, 32767))
        import time

        deadline = time.monotonic() + 5.0
        while (src.hand_state("right")["clutch"] is False or reader.events < 2) and time.monotonic() < deadline:
            time.sleep(0.01)  # bounded poll of the reader thread's effect
        assert src.hand_state("right")["clutch"] and reader.events >= 2
        pushes = src.pushes
        deadline = time.monotonic() + 5.0
        while src.pushes < pushes + 3 and time.monotonic() < deadline:  # a pad at rest is still pushed
            time.sleep(0.01)
        assert src.pushes >= pushes + 3 and src.live
        pair = reader.sample(1.0, view(1.0))
        assert pair.right.valid and reader.last_pair is pair
    finally:
        reader.close()
    assert dev.closed and reader.local_input


def test_evdev_missing_is_one_line():
    import vr_input.gamepad_evdev as ge

    real = ge.import_evdev
    with pytest.raises(SourceUnavailableError, match=r"\[gamepad\] extra"):
        import builtins

        orig = builtins.__import__

        def no_evdev(name, *a, **k):
            if name == "evdev":
                raise ModuleNotFoundError("No module named 'evdev'", name="evdev")
            return orig(name, *a, **k)

        builtins.__import__ = no_evdev
        try:
            real()
        finally:
            builtins.__import__ = orig


def test_the_web_server_finds_the_browser_pad_behind_the_consoles_tap_but_not_a_local_one(tmp_path):
    from gcs.console.port_config import SourceTap
    from gcs.web.inputs import InputRouter, find_input
    from gcs.web.policy import RateBucket
    from gcs.web.stats import WebStats

    pad = GamepadSource()
    tap = SourceTap(pad, "gamepad", record=tmp_path / "inputs.jsonl")  # what console --web builds
    assert find_input(tap, "gamepad") is pad and find_input(tap, "webxr") is None
    local = SimpleNamespace(name="gamepad", local_input=True, source=GamepadSource())  # as an EvdevReader
    assert find_input(SourceTap(local, "gamepad"), "gamepad") is None
    tap.close()
    stats = WebStats()
    router = InputRouter(stats, "gamepad", {"gamepad": pad})
    body = {"type": "gamepad", "mapping": "standard", "axes": [0] * 4, "buttons": [0] * 17}
    assert router.handle("page", "gamepad", body, RateBucket()) is None and stats.pad_accepted == 1 and pad.live
    assert router.handle("other", "gamepad", body, RateBucket()) == ("busy", "another page holds the gamepad input")
    assert router.handle("page", "gamepad", {**body, "mapping": "xr-standard"}, RateBucket())[0] == "malformed"
    assert router.handle("page", "xr", {"hands": {}}, RateBucket())[0] == "no_webxr_operator"
    router.handle("page", "gamepad_release", {}, RateBucket())
    assert not pad.live and (stats.pad_busy, stats.pad_rejected, stats.xr_unavailable) == (1, 1, 1)
