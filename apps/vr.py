"""``swarmgcs vr``: probe the Vive, record a calibration reference, record any operator.

* ``swarmgcs vr probe [--seconds S]``: list tracked devices, then print both hands' poses.
* ``swarmgcs vr calibrate --out FILE [--seconds S]``: stand facing the direction that should be
  the world's ``yaw_deg``, hands at rest in front of you; the headset's heading and the midpoint
  of the controllers (averaged over S seconds) become the reference.
* ``swarmgcs vr record --operator KIND [--set KEY=VALUE ...] --out FILE [--seconds S]``: run any
  source on the wall clock (with an empty swarm view) and write a JSONL recording.

Without SteamVR (or without controllers) these exit 2 with one line naming the problem.
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from types import ModuleType
from typing import Any

import numpy as np

from gcs.types import Environment, SwarmView

from vr_input.base import OPERATOR_KINDS, OperatorConfigError, SourceUnavailableError, make_source
from vr_input.calibration import forward_yaw_deg_of
from vr_input.openvr_source import import_openvr, matrix34_to_numpy, open_system, save_calibration_file
from vr_input.replay import Recorder

__all__ = ["add_arguments", "run"]

_CLASS_NAMES = {0: "invalid", 1: "hmd", 2: "controller", 3: "tracker", 4: "base station", 5: "redirect"}
_ROLE_NAMES = {0: "-", 1: "left hand", 2: "right hand", 3: "opt out", 4: "treadmill", 5: "stylus"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="vr_command", metavar="ACTION")
    sub.required = True
    p = sub.add_parser("probe", help="list tracked devices and print live poses")
    p.add_argument("--seconds", type=float, default=5.0, help="how long to print poses (default 5)")
    p.add_argument("--rate", type=float, default=5.0, help="lines per second (default 5)")
    c = sub.add_parser("calibrate", help="record a reference pose to a file")
    c.add_argument("--out", required=True, help="calibration file to write (JSON)")
    c.add_argument("--seconds", type=float, default=1.0, help="averaging time (default 1)")
    r = sub.add_parser("record", help="record any operator source to a JSONL file")
    r.add_argument("--operator", required=True, choices=sorted(OPERATOR_KINDS), help="operator kind")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="an operator key (TOML value), e.g. --set times_s=[1,5]")
    r.add_argument("--out", required=True, help="recording to write (.jsonl)")
    r.add_argument("--seconds", type=float, default=10.0, help="how long to record (default 10)")
    r.add_argument("--rate", type=float, default=50.0, help="samples per second (default 50)")


def _fail(message: str) -> int:
    print(f"swarmgcs vr: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace, *, openvr_module: ModuleType | None = None) -> int:
    try:
        if args.vr_command == "record":
            return _record(args)
        ovr = openvr_module if openvr_module is not None else import_openvr()
        if args.vr_command == "probe":
            return _probe(ovr, args)
        return _calibrate(ovr, args)
    except (SourceUnavailableError, OperatorConfigError) as exc:
        return _fail(str(exc))


def _poses(ovr: ModuleType, system: Any) -> Any:
    arr = (ovr.TrackedDevicePose_t * ovr.k_unMaxTrackedDeviceCount)()
    out = system.getDeviceToAbsoluteTrackingPose(ovr.TrackingUniverseStanding, 0.0, arr)
    return arr if out is None else out


def _hand_indices(ovr: ModuleType, system: Any) -> dict[str, int]:
    out = {}
    for hand, role in (("left", ovr.TrackedControllerRole_LeftHand), ("right", ovr.TrackedControllerRole_RightHand)):
        idx = int(system.getTrackedDeviceIndexForControllerRole(role))
        if 0 <= idx < ovr.k_unMaxTrackedDeviceCount:
            out[hand] = idx
    return out


def _probe(ovr: ModuleType, args: argparse.Namespace) -> int:
    system = open_system(ovr, "background")
    try:
        found = 0
        for idx in range(ovr.k_unMaxTrackedDeviceCount):
            cls = int(system.getTrackedDeviceClass(idx))
            if cls == 0:
                continue
            found += 1
            role = int(system.getControllerRoleForTrackedDeviceIndex(idx))
            connected = bool(system.isTrackedDeviceConnected(idx))
            print(f"device {idx:2d}: {_CLASS_NAMES.get(cls, cls)}, role {_ROLE_NAMES.get(role, role)}, "
                  f"{'connected' if connected else 'not connected'}")
        if not found:
            print("no tracked devices")
        hands = _hand_indices(ovr, system)
        if not hands:
            raise SourceUnavailableError("openvr: SteamVR is running but no hand controllers were found "
                                         "(switch them on and pair them)")
        end = time.monotonic() + args.seconds
        period = 1.0 / max(args.rate, 0.1)
        while time.monotonic() < end:
            poses = _poses(ovr, system)
            cells = []
            for hand, idx in hands.items():
                p = poses[idx]
                if not p.bPoseIsValid:
                    cells.append(f"{hand}: not tracked")
                    continue
                m = matrix34_to_numpy(p.mDeviceToAbsoluteTracking)
                z = m[:, 2]
                cells.append(f"{hand}: pos {np.array2string(m[:, 3], precision=3)} normal {np.array2string(z, precision=2)}")
            print(" | ".join(cells), flush=True)
            time.sleep(period)  # pacing the printout, not waiting for anything
        return 0
    finally:
        ovr.shutdown()


def _calibrate(ovr: ModuleType, args: argparse.Namespace) -> int:
    system = open_system(ovr, "background")
    try:
        hands = _hand_indices(ovr, system)
        if not hands:
            raise SourceUnavailableError("openvr: SteamVR is running but no hand controllers were found "
                                         "(switch them on and pair them)")
        refs, yaws = [], []
        end = time.monotonic() + args.seconds
        while True:
            poses = _poses(ovr, system)
            hmd = poses[0]
            pts = [matrix34_to_numpy(poses[i].mDeviceToAbsoluteTracking)[:, 3] for i in hands.values() if poses[i].bPoseIsValid]
            if pts and hmd.bPoseIsValid:
                refs.append(np.mean(pts, axis=0))
                yaws.append(forward_yaw_deg_of(matrix34_to_numpy(hmd.mDeviceToAbsoluteTracking)[:, :3]))
            if time.monotonic() >= end:
                break
            time.sleep(1.0 / 90.0)  # pacing the samples
        if not refs:
            raise SourceUnavailableError("openvr: no valid headset and controller poses during calibration "
                                         "(are they in view of the base stations?)")
        yaw_rad = np.radians(yaws)
        yaw_deg = float(np.degrees(np.arctan2(np.sin(yaw_rad).mean(), np.cos(yaw_rad).mean())))
        ref = np.mean(refs, axis=0)
        save_calibration_file(args.out, ref, yaw_deg, samples=len(refs))
        print(f"wrote {args.out}: reference {np.array2string(ref, precision=3)} m, forward yaw {yaw_deg:.1f} deg "
              f"({len(refs)} samples)")
        return 0
    finally:
        ovr.shutdown()


def _record(args: argparse.Namespace) -> int:
    config: dict[str, Any] = {"kind": args.operator}
    for pair in args.set:
        key, sep, raw = pair.partition("=")
        if not sep or not key.strip():
            raise OperatorConfigError(f"--set {pair!r}: expected KEY=VALUE, e.g. --set times_s=[1,5]")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        config[key.strip().removeprefix("operator.")] = value
    env = Environment()
    source = make_source(config, environment=env, seed=0)
    recorder = Recorder(source, args.out)
    t0 = time.monotonic()
    period = 1.0 / max(args.rate, 0.1)
    view = SwarmView(0.0, np.zeros((0, 3)), np.zeros((0, 3)), env)
    try:
        k = 0
        while True:
            t_s = k * period
            if t_s > args.seconds:
                break
            recorder.sample(t_s, SwarmView(t_s, view.pos_ned, view.vel_ned, env))
            k += 1
            delay = t0 + k * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)  # pacing on the wall clock
    finally:
        recorder.close()
    print(f"wrote {args.out}: {recorder.count} samples of {args.operator}")
    return 0
