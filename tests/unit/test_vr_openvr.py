"""The OpenVR source and ``swarmgcs vr`` against a fake of the openvr module's API
(``vr_input.fake_openvr``: init/shutdown, the OpenVRError hierarchy, the pose struct with its
3x4 matrix, velocity, validity, connection and tracking result, controller roles, buttons)."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from gcs.types import Environment, SwarmView
from vr_input import SourceUnavailableError
from apps import vr as vr_cli
from vr_input.calibration import Calibration, CentroidAnchor, rot_tracking_y
from vr_input.fading import FadeSettings
from vr_input.fake_openvr import GRIP, TRIGGER, FakeSystem, fake_openvr
from vr_input.openvr_source import OpenVRSource, load_calibration_file


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def source(system, clock=None, **kw) -> OpenVRSource:
    kw.setdefault("calibration", Calibration(scale=10.0))
    kw.setdefault("anchor", CentroidAnchor("fixed", np.array([0.0, 0.0, -20.0])))
    kw.setdefault("fade", FadeSettings(0.0, 0.5))
    return OpenVRSource(openvr_module=fake_openvr(system), start_thread=False, connect_timeout_s=0.0,
                        monotonic=clock or Clock(), **kw)


EMPTY = SwarmView(0.0, np.zeros((0, 3)), np.zeros((0, 3)))


def step(src: OpenVRSource, clock: Clock, t: float):
    clock.t = t
    src.poll_once()
    return src.sample(t, EMPTY)


def test_init_failure_is_one_line_naming_the_problem_and_the_other_sources():
    with pytest.raises(SourceUnavailableError) as info:
        OpenVRSource(openvr_module=fake_openvr(init_error="InitError_Init_NoServerForBackgroundApp"), start_thread=False)
    msg = str(info.value)
    assert "\n" not in msg and "SteamVR is not running" in msg and "NoServerForBackgroundApp" in msg
    assert "replay" in msg and "keyboard" in msg


def test_no_controllers_is_an_error_and_shuts_openvr_down():
    system = FakeSystem()
    system.add(0, cls=1)  # a headset only
    mod = fake_openvr(system)
    with pytest.raises(SourceUnavailableError, match="no hand controllers"):
        OpenVRSource(openvr_module=mod, start_thread=False, connect_timeout_s=0.0)
    assert mod.calls == [("init", 3), ("shutdown",)]  # background application, cleaned up


def test_make_source_builds_openvr_through_an_injected_module():
    from vr_input.openvr_source import make_openvr
    from vr_input.base import validate_operator

    system = FakeSystem()
    system.add(1, role=1)
    cfg = validate_operator({"kind": "openvr", "app_type": "other", "connect_timeout_s": 0.0})
    src = make_openvr(cfg, environment=Environment(), seed=0, openvr_module=fake_openvr(system))
    try:
        assert src.wait_first_poll(5.0)  # the background thread is polling
        assert src.stats().polls >= 1
    finally:
        src.close()
    assert src.ovr.calls[0] == ("init", 0) and src.ovr.calls[-1] == ("shutdown",)
    src.close()  # idempotent
    assert src.ovr.calls.count(("shutdown",)) == 1


def test_pose_matrix_maps_to_world_and_normal_is_local_z():
    system = FakeSystem()
    turned = rot_tracking_y(90.0)  # controller turned 90 deg left: its local Z points along tracking +X
    system.add(3, role=2, pos=(0.1, 0.2, -0.3), rot=turned, vel=(0.0, 0.0, -1.0), buttons=TRIGGER)
    clock = Clock()
    src = source(system, clock)
    pair = step(src, clock, 0.0)
    right = pair.right
    assert right.valid and right.engaged and right.weight == 1.0
    assert right.pos_ned == pytest.approx([0.0 + 3.0, 1.0, -20.0 - 2.0], abs=1e-5)  # fwd 0.3 m, right 0.1, up 0.2 (x10)
    assert right.normal_ned == pytest.approx(Calibration().direction_to_world(turned[:, 2]), abs=1e-6)
    assert right.normal_ned == pytest.approx([0.0, 1.0, 0.0], abs=1e-6)  # tracking +X (right) -> east
    assert right.vel_ned == pytest.approx([10.0, 0.0, 0.0], abs=1e-5)  # device velocity, scaled
    assert pair.left.active_weight == 0.0 and not pair.left.valid  # no left controller


@pytest.mark.parametrize("clutch,buttons,engaged", [("trigger", TRIGGER, True), ("trigger", GRIP, False),
                                                    ("grip", GRIP, True), ("either", GRIP, True),
                                                    ("either", 0, False), ("always", 0, True)])
def test_clutch_buttons(clutch, buttons, engaged):
    system = FakeSystem()
    system.add(1, role=1, buttons=buttons)
    clock = Clock()
    src = source(system, clock, clutch=clutch)
    assert (step(src, clock, 0.0).left.active_weight == 1.0) is engaged


def test_invalid_pose_and_disconnect_fade_out_without_a_jump():
    system = FakeSystem()
    dev = system.add(1, role=1, pos=(0.0, 0.0, -0.5), buttons=TRIGGER)
    clock = Clock()
    src = source(system, clock, fade=FadeSettings(0.0, 0.5), stale_s=0.05)
    first = step(src, clock, 0.0).left
    assert first.weight == 1.0
    dev["valid"] = False
    dev["pos"] = np.array([5.0, 5.0, 5.0])  # garbage while not tracked must not show
    weights = []
    for k in range(1, 8):
        p = step(src, clock, k * 0.1).left
        weights.append(p.active_weight)
        if p.active_weight > 0:
            assert p.pos_ned == pytest.approx(first.pos_ned)
    assert weights[-1] == 0.0
    assert max(a - b for a, b in zip([1.0] + weights, weights)) <= 0.1 / 0.5 + 1e-9
    dev["valid"], dev["pos"] = True, np.array([0.0, 0.0, -0.5])
    assert step(src, clock, 1.0).left.weight == 1.0  # reacquired (fade_in 0)
    dev["connected"] = False
    assert step(src, clock, 1.1).left.weight == pytest.approx(0.8)
    del system.roles[1]  # controller switched off: role gone
    assert step(src, clock, 1.2).left.weight == pytest.approx(0.6)


def test_nan_and_jumping_poses_are_rejected_and_counted():
    system = FakeSystem()
    dev = system.add(1, role=1, pos=(0.0, 0.0, 0.0), buttons=TRIGGER)
    clock = Clock()
    src = source(system, clock, max_hand_speed_m_s=5.0, stale_s=0.05)
    good = step(src, clock, 0.0).left
    dev["pos"] = np.array([math.nan, 0.0, 0.0])
    assert step(src, clock, 0.01).left.pos_ned == pytest.approx(good.pos_ned)
    dev["pos"] = np.array([2.0, 0.0, 0.0])  # 2 m in 10 ms
    p = step(src, clock, 0.02).left
    assert p.pos_ned == pytest.approx(good.pos_ned) and p.weight == 1.0  # a glitch holds, no fade
    assert src.stats().rejected["left"] == 2
    assert src._filters["left"].rejected_nonfinite == 1 and src._filters["left"].rejected_jump == 1


def test_stale_poller_counts_as_tracking_loss():
    system = FakeSystem()
    system.add(1, role=1, buttons=TRIGGER)
    clock = Clock()
    src = source(system, clock, stale_s=0.1, fade=FadeSettings(0.0, 0.5))
    assert step(src, clock, 0.0).left.weight == 1.0
    clock.t = 0.35  # no poll since 0.0
    assert src.sample(0.25, EMPTY).left.weight == pytest.approx(0.5)


def test_calibration_file_sets_reference_and_forward(tmp_path):
    from vr_input.openvr_source import save_calibration_file

    path = tmp_path / "cal.json"
    save_calibration_file(path, np.array([0.5, 1.2, -0.1]), 90.0)
    system = FakeSystem()
    system.add(1, role=1, pos=(0.5 - 0.2, 1.2, -0.1), buttons=TRIGGER)  # 0.2 m along tracking -X of the reference
    ref, yaw = load_calibration_file(path)
    clock = Clock()
    src = source(system, clock, calibration=Calibration(scale=10.0, forward_yaw_deg=yaw, reference_tracking=ref),
                 anchor=CentroidAnchor("fixed", np.zeros(3)))
    # the operator faces tracking -X (yaw 90): a hand 0.2 m along -X is 0.2 m forward -> 2 m north
    assert step(src, clock, 0.0).left.pos_ned == pytest.approx([2.0, 0.0, 0.0], abs=1e-5)


# -- swarmgcs vr ------------------------------------------------------------------------------
def parse(argv):
    parser = argparse.ArgumentParser()
    vr_cli.add_arguments(parser)
    return parser.parse_args(argv)


def test_cli_without_steamvr_exits_2_with_one_line(capsys):
    mod = fake_openvr(init_error="InitError_Init_NoServerForBackgroundApp")
    for argv in (["probe", "--seconds", "0"], ["calibrate", "--out", "x.json"]):
        assert vr_cli.run(parse(argv), openvr_module=mod) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "SteamVR is not running" in err


def test_cli_probe_lists_devices_and_prints_poses(capsys):
    system = FakeSystem()
    system.add(0, cls=1)
    system.add(1, role=1, pos=(0.1, 1.0, -0.2))
    assert vr_cli.run(parse(["probe", "--seconds", "0.01", "--rate", "100"]), openvr_module=fake_openvr(system)) == 0
    out = capsys.readouterr().out
    assert "device  0: hmd" in out and "device  1: controller, role left hand" in out and "left: pos" in out


def test_cli_calibrate_writes_reference(tmp_path, capsys):
    system = FakeSystem()
    system.add(0, cls=1, pos=(0.0, 1.7, 0.0), rot=rot_tracking_y(30.0))
    system.add(1, role=1, pos=(-0.2, 1.0, -0.3))
    system.add(2, role=2, pos=(0.2, 1.0, -0.3))
    out = tmp_path / "cal.json"
    assert vr_cli.run(parse(["calibrate", "--out", str(out), "--seconds", "0"]), openvr_module=fake_openvr(system)) == 0
    doc = json.loads(out.read_text())
    assert doc["reference_tracking"] == pytest.approx([0.0, 1.0, -0.3], abs=1e-6)
    assert doc["forward_yaw_deg"] == pytest.approx(30.0, abs=1e-4)
    assert load_calibration_file(out)[1] == pytest.approx(30.0, abs=1e-4)


def test_cli_record_keyboard_and_bad_keys(tmp_path, capsys):
    out = tmp_path / "k.jsonl"
    assert vr_cli.run(parse(["record", "--operator", "keyboard", "--out", str(out), "--seconds", "0.05", "--rate", "100"])) == 0
    assert len(out.read_text().splitlines()) >= 2
    assert vr_cli.run(parse(["record", "--operator", "pulse", "--out", str(out), "--set", "axis=sideways"])) == 2
    assert "operator.axis" in capsys.readouterr().err


def test_runtime_chatter_on_fd2_is_dropped_when_init_fails(capfd):
    import os

    mod = fake_openvr(init_error="InitError_Init_NoServerForBackgroundApp")
    failing_init = mod.init

    def noisy_init(app_type, info=None):
        os.write(2, b"Unable to read VR Path Registry from /nowhere\n")  # as libopenvr_api does
        return failing_init(app_type, info)

    mod.init = noisy_init
    with pytest.raises(SourceUnavailableError, match="SteamVR is not running"):
        OpenVRSource(openvr_module=mod, start_thread=False)
    assert capfd.readouterr().err == ""
