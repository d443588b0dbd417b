"""A real HTC Vive through SteamVR, via pyopenvr (the ``openvr`` package).

Boundary: everything this module asks of ``openvr`` goes through the module object it is given
(``openvr_module``; the real package by default), so tests hand it a fake with the same names:
``init``, ``shutdown``, ``OpenVRError``, ``VRApplication_Background``/``_Other``,
``TrackingUniverseStanding``, ``TrackedControllerRole_LeftHand``/``_RightHand``,
``k_unTrackedDeviceIndexInvalid``, ``k_unMaxTrackedDeviceCount``, ``TrackedDevicePose_t``,
``TrackingResult_Running_OK``, ``k_EButton_SteamVR_Trigger``, ``k_EButton_Grip`` and, on the
system object ``init`` returns, ``getTrackedDeviceIndexForControllerRole``,
``getDeviceToAbsoluteTrackingPose``, ``getControllerState``.

A background thread polls at ``rate_hz`` (>= 90) and publishes the latest filtered raw samples
of both hands into a one-slot handover (a tuple swapped under a lock: never a queue). The
loop's ``sample()`` takes that slot, maps it through the calibration and the shared fader, and
returns at once.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import math
import os
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from gcs.types import ControllerPair, Environment, SwarmView

from .base import OTHER_SOURCES_HINT, OperatorConfigError, SourceUnavailableError
from .calibration import Calibration, CentroidAnchor, PoseFilter, RawSample
from .fading import FadeSettings, HandFader

__all__ = ["CALIBRATION_FORMAT", "OpenVRSource", "PollStats", "load_calibration_file", "make_openvr",
           "matrix34_to_numpy", "open_system", "save_calibration_file"]

CALIBRATION_FORMAT = "swarmgcs-vr-calibration"


def matrix34_to_numpy(m: Any) -> np.ndarray:
    """An ``HmdMatrix34_t`` (``.m[row][col]``) as a (3, 4) float array."""
    return np.array([[float(m.m[r][c]) for c in range(4)] for r in range(3)])


@contextlib.contextmanager
def _native_stderr_captured() -> Iterator[list[bytes]]:
    """Collect what native code writes to file descriptor 2 (libopenvr_api prints its own
    complaints there); the caller decides whether to pass it on. Falls back to doing nothing
    when fd 2 cannot be duplicated."""
    out: list[bytes] = []
    try:
        saved = os.dup(2)
    except OSError:
        yield out
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read())


def open_system(ovr: ModuleType, app_type: str = "background") -> Any:
    """``openvr.init`` as a background/other application, or ``SourceUnavailableError``.

    On failure the runtime's own stderr chatter is dropped, so the user sees one line.
    """
    app = ovr.VRApplication_Background if app_type == "background" else ovr.VRApplication_Other
    failure: BaseException | None = None
    with _native_stderr_captured() as chatter:
        try:
            system = ovr.init(app)
        except ovr.OpenVRError as exc:
            failure = exc
    if failure is not None:
        detail = type(failure).__name__ + (f": {failure}" if str(failure) else "")
        raise SourceUnavailableError(
            f"openvr: SteamVR is not running or not reachable ({detail}); {OTHER_SOURCES_HINT}") from failure
    if chatter and chatter[0]:
        os.write(2, chatter[0])  # success: pass the runtime's messages on unchanged
    return system


def import_openvr() -> ModuleType:
    try:
        return importlib.import_module("openvr")
    except ModuleNotFoundError as exc:
        if exc.name != "openvr":
            raise
        raise SourceUnavailableError(
            f"openvr: not installed: needs the [vr] extra: pip install 'swarmgcs[vr]'; {OTHER_SOURCES_HINT}") from exc
    except (ImportError, OSError) as exc:
        raise SourceUnavailableError(f"openvr: the openvr package cannot be loaded ({exc}); {OTHER_SOURCES_HINT}") from exc


def save_calibration_file(path: str | Path, reference_tracking: np.ndarray, forward_yaw_deg: float, **extra: Any) -> None:
    """Write a calibration file atomically (temporary file, then rename)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".part")
    doc = {"format": CALIBRATION_FORMAT, "version": 1, "reference_tracking": [float(v) for v in reference_tracking],
           "forward_yaw_deg": float(forward_yaw_deg), **extra}
    tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    tmp.replace(p)


def load_calibration_file(path: str | Path) -> tuple[np.ndarray, float]:
    """(reference_tracking, forward_yaw_deg) from a file ``swarmgcs vr calibrate`` wrote."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise OperatorConfigError(f"operator.calibration_file: cannot read {p}: {exc.strerror or exc}") from exc
    except json.JSONDecodeError as exc:
        raise OperatorConfigError(f"{p}: not JSON ({exc.msg})") from exc
    try:
        if doc.get("format") != CALIBRATION_FORMAT:
            raise ValueError(f"format must be {CALIBRATION_FORMAT!r}")
        ref = np.array(doc["reference_tracking"], dtype=float)
        yaw = float(doc["forward_yaw_deg"])
        if ref.shape != (3,) or not np.isfinite(ref).all() or not math.isfinite(yaw):
            raise ValueError("reference_tracking must be 3 finite numbers and forward_yaw_deg finite")
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise OperatorConfigError(f"{p}: bad calibration file ({exc})") from exc
    return ref, yaw


@dataclass(frozen=True, slots=True)
class PollStats:
    polls: int
    rate_hz: float  # measured over the thread's life
    rejected: dict[str, int]
    errors: int  # polls that raised (device hiccups)


class OpenVRSource:
    name = "openvr"

    def __init__(self, *, openvr_module: ModuleType | None = None, app_type: str = "background",
                 rate_hz: float = 120.0, clutch: str = "trigger", calibration: Calibration | None = None,
                 anchor: CentroidAnchor | None = None, fade: FadeSettings | None = None,
                 connect_timeout_s: float = 2.0, stale_s: float = 0.1, max_hand_speed_m_s: float = 8.0,
                 start_thread: bool = True, monotonic: Callable[[], float] = time.monotonic) -> None:
        self.ovr = openvr_module if openvr_module is not None else import_openvr()
        self.rate_hz, self.clutch, self.stale_s = rate_hz, clutch, stale_s
        self.calibration = calibration or Calibration()
        self.anchor = anchor or CentroidAnchor("centroid")
        self._monotonic = monotonic
        self._faders = {h: HandFader(fade) for h in ("left", "right")}
        self._filters = {h: PoseFilter(max_speed_m_s=max_hand_speed_m_s) for h in ("left", "right")}
        self._roles = {"left": self.ovr.TrackedControllerRole_LeftHand, "right": self.ovr.TrackedControllerRole_RightHand}
        self._lock = threading.Lock()
        self._latest: tuple[float, RawSample | None, RawSample | None] | None = None
        self._stop = threading.Event()
        self._first_poll = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        self.polls = 0
        self.poll_errors = 0
        self._t_first: float | None = None
        self._t_last: float | None = None
        self._pose_array = (self.ovr.TrackedDevicePose_t * self.ovr.k_unMaxTrackedDeviceCount)()
        self.system = open_system(self.ovr, app_type)
        try:
            self._wait_for_controllers(connect_timeout_s)
        except BaseException:
            self.ovr.shutdown()
            raise
        if start_thread:
            self._thread = threading.Thread(target=self._run, name="openvr-poll", daemon=True)
            self._thread.start()

    # -- device side (background thread) ---------------------------------------------------------
    def _device_index(self, hand: str) -> int | None:
        idx = int(self.system.getTrackedDeviceIndexForControllerRole(self._roles[hand]))
        if idx == self.ovr.k_unTrackedDeviceIndexInvalid or not (0 <= idx < self.ovr.k_unMaxTrackedDeviceCount):
            return None
        return idx

    def _wait_for_controllers(self, timeout_s: float) -> None:
        deadline = self._monotonic() + timeout_s
        while True:
            if any(self._device_index(h) is not None for h in ("left", "right")):
                return
            if self._monotonic() >= deadline:
                raise SourceUnavailableError(
                    "openvr: SteamVR is running but no hand controllers were found (switch them on and pair them); "
                    + OTHER_SOURCES_HINT)
            self._stop.wait(0.05)  # pacing while we look again, bounded by the deadline

    def _clutch_pressed(self, idx: int) -> bool:
        if self.clutch == "always":
            return True
        ok, state = self.system.getControllerState(idx)
        if not ok:
            return False
        pressed = int(state.ulButtonPressed)
        trigger = bool(pressed & (1 << self.ovr.k_EButton_SteamVR_Trigger))
        grip = bool(pressed & (1 << self.ovr.k_EButton_Grip))
        return {"trigger": trigger, "grip": grip, "either": trigger or grip}[self.clutch]

    def _read_hand(self, hand: str, t: float, poses: Any) -> RawSample | None:
        idx = self._device_index(hand)
        f = self._filters[hand]
        if idx is None:
            f.reset()
            return None
        p = poses[idx]
        ok = bool(p.bDeviceIsConnected) and bool(p.bPoseIsValid) and int(p.eTrackingResult) == int(self.ovr.TrackingResult_Running_OK)
        if not bool(p.bDeviceIsConnected):
            f.reset()
            return None
        clutch = self._clutch_pressed(idx)
        if ok:
            m = matrix34_to_numpy(p.mDeviceToAbsoluteTracking)
            vel = np.array([float(p.vVelocity.v[k]) for k in range(3)])
            f.accept(t, m[:, 3], m[:, :3], vel if np.isfinite(vel).all() else None)
        if f.pos is None or f.rot is None or f.t_s is None:
            return None
        # a rejected (NaN, jumping) pose briefly holds the last good one; longer gaps count as lost
        tracked = ok and (t - f.t_s) <= self.stale_s
        return RawSample(f.pos.copy(), f.rot.copy(), f.vel.copy(), tracked, clutch, t)

    def poll_once(self) -> None:
        """One poll of both hands into the latest-value slot (the thread calls this)."""
        t = self._monotonic()
        poses = self.system.getDeviceToAbsoluteTrackingPose(self.ovr.TrackingUniverseStanding, 0.0, self._pose_array)
        if poses is None:
            poses = self._pose_array
        left, right = self._read_hand("left", t, poses), self._read_hand("right", t, poses)
        with self._lock:
            self._latest = (t, left, right)
            self.polls += 1
            self._t_first = t if self._t_first is None else self._t_first
            self._t_last = t
        self._first_poll.set()

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = self._monotonic()
        while not self._stop.is_set():
            try:
                self.poll_once()
            except Exception:  # a device hiccup must not kill the thread; the hands go stale and fade
                self.poll_errors += 1
            next_t += period
            delay = next_t - self._monotonic()
            if delay < -period:  # fell behind: do not try to catch up in a burst
                next_t = self._monotonic()
                delay = 0.0
            self._stop.wait(max(delay, 0.0))

    def wait_first_poll(self, timeout_s: float) -> bool:
        """Block until the first poll has landed (True) or ``timeout_s`` passed (False)."""
        return self._first_poll.wait(timeout_s)

    # -- loop side ------------------------------------------------------------------------------
    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        with self._lock:
            latest = self._latest
        raws: dict[str, RawSample | None] = {"left": None, "right": None}
        if latest is not None:
            t_poll, left, right = latest
            fresh = (self._monotonic() - t_poll) <= self.stale_s
            for h, raw in (("left", left), ("right", right)):
                if raw is not None and not fresh:  # the poller stopped: treat as lost
                    raw = RawSample(raw.pos_tracking, raw.rot_tracking, raw.vel_tracking, False, False, raw.t_s)
                raws[h] = raw
        anchor_ned, anchor_vel = self.anchor.update(t_s, view.centroid_ned if len(view.pos_ned) else None)
        return ControllerPair(*(self._faders[h].pose(t_s, raws[h], self.calibration, anchor_ned, anchor_vel)
                                for h in ("left", "right")))

    def stats(self) -> PollStats:
        with self._lock:
            polls, t0, t1 = self.polls, self._t_first, self._t_last
        rate = (polls - 1) / (t1 - t0) if polls > 1 and t0 is not None and t1 is not None and t1 > t0 else 0.0
        return PollStats(polls, rate, {h: f.rejected for h, f in self._filters.items()}, self.poll_errors)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.ovr.shutdown()


def make_openvr(cfg: Mapping[str, Any], *, environment: Environment, seed: int,
                openvr_module: ModuleType | None = None) -> OpenVRSource:
    ref, fwd_yaw = (np.zeros(3), 0.0)
    if cfg["calibration_file"]:
        ref, fwd_yaw = load_calibration_file(cfg["calibration_file"])
    calibration = Calibration(scale=cfg["scale"], yaw_deg=cfg["yaw_deg"], forward_yaw_deg=fwd_yaw, reference_tracking=ref)
    anchor = CentroidAnchor(cfg["anchor"], np.array(cfg["anchor_ned"]), cfg["anchor_smoothing_s"])
    return OpenVRSource(openvr_module=openvr_module, app_type=cfg["app_type"], rate_hz=cfg["rate_hz"],
                        clutch=cfg["clutch"], calibration=calibration, anchor=anchor,
                        fade=FadeSettings(cfg["fade_in_s"], cfg["fade_out_s"]),
                        connect_timeout_s=cfg["connect_timeout_s"], stale_s=cfg["stale_s"],
                        max_hand_speed_m_s=cfg["max_hand_speed_m_s"])
