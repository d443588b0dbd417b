"""Recorded sessions: the JSONL format, ``Recorder`` (wraps any source) and ``ReplaySource``.

Format (one JSON object per line, UTF-8, see docs/vr_input.md):

* line 1, the header: ``{"format": "swarmgcs-vr-recording", "version": 1, "source": NAME,
  "created_utc": ISO-8601}``;
* then one line per ``sample()`` call: ``{"t_s": loop time, "wall_s": seconds since the
  recording started (monotonic), "left": POSE, "right": POSE}`` with
  ``POSE = {"pos_ned": [n, e, d], "normal_ned": [...], "vel_ned": [...], "valid": bool,
  "engaged": bool, "t_s": float, "weight": float}``.

Floats are written with Python's shortest round-trip repr, so replaying a recording at the
recorded times gives bit-identical poses. Samples are in non-decreasing ``t_s``.
"""

from __future__ import annotations

import bisect
import datetime as _dt
import json
import math
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from gcs.types import ControllerPair, ControllerPose, Environment, SwarmView, frozen_array

from .base import ControllerSource, OperatorConfigError, SourceUnavailableError

__all__ = ["FORMAT", "VERSION", "Recorder", "ReplaySource", "load_recording", "make_replay",
           "pair_from_json", "pair_to_json"]

FORMAT = "swarmgcs-vr-recording"
VERSION = 1


def _pose_to_json(p: ControllerPose) -> dict[str, Any]:
    return {"pos_ned": p.pos_ned.tolist(), "normal_ned": p.normal_ned.tolist(), "vel_ned": p.vel_ned.tolist(),
            "valid": bool(p.valid), "engaged": bool(p.engaged), "t_s": float(p.t_s), "weight": float(p.weight)}


def pair_to_json(pair: ControllerPair) -> dict[str, Any]:
    return {"left": _pose_to_json(pair.left), "right": _pose_to_json(pair.right)}


def _pose_from_json(d: Mapping[str, Any], t_shift_s: float = 0.0) -> ControllerPose:
    pose = ControllerPose(np.array(d["pos_ned"], float), np.array(d["normal_ned"], float), np.array(d["vel_ned"], float),
                          bool(d["valid"]), bool(d["engaged"]), float(d["t_s"]) + t_shift_s, float(d["weight"]))
    normal = np.array(d["normal_ned"], float)
    if abs(float(np.linalg.norm(normal)) - 1.0) < 1e-9:
        # keep the recorded unit normal bit for bit (normalising twice can move the last bit)
        object.__setattr__(pose, "normal_ned", frozen_array(normal, (3,), "ControllerPose.normal_ned"))
    return pose


def pair_from_json(d: Mapping[str, Any], t_shift_s: float = 0.0) -> ControllerPair:
    return ControllerPair(_pose_from_json(d["left"], t_shift_s), _pose_from_json(d["right"], t_shift_s))


def load_recording(path: str | os.PathLike[str]) -> tuple[dict[str, Any], list[float], list[float], list[ControllerPair]]:
    """(header, t_s list, wall_s list, pairs). Raises ``SourceUnavailableError`` (missing file)
    or ``OperatorConfigError`` (bad content) with one line naming the file and line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise SourceUnavailableError(f"replay: cannot read {p}: {exc.strerror or exc}") from exc
    lines = text.splitlines()
    if not lines:
        raise OperatorConfigError(f"{p}: empty recording (expected a {FORMAT} header line)")
    try:
        header = json.loads(lines[0])
    except json.JSONDecodeError as exc:
        raise OperatorConfigError(f"{p}:1: not JSON ({exc.msg})") from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT or header.get("version") != VERSION:
        raise OperatorConfigError(f"{p}:1: expected header with format {FORMAT!r} and version {VERSION}")
    times: list[float] = []
    walls: list[float] = []
    pairs: list[ControllerPair] = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            t = float(d["t_s"])
            pair = pair_from_json(d)
            wall = float(d.get("wall_s", t))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise OperatorConfigError(f"{p}:{lineno}: bad sample ({exc})") from exc
        if not math.isfinite(t) or (times and t < times[-1]):
            raise OperatorConfigError(f"{p}:{lineno}: t_s must be finite and non-decreasing, got {t!r}")
        times.append(t)
        walls.append(wall)
        pairs.append(pair)
    if not pairs:
        raise OperatorConfigError(f"{p}: recording has a header but no samples")
    return header, times, walls, pairs


class ReplaySource:
    """Plays a recording back: zero-order hold of the latest sample at or before the
    recording time. ``clock='sim'``: recording time = ``t_s - offset_s``, scaled by ``speed``
    about the first sample; ``clock='real'``: wall time since the first ``sample()`` call times
    ``speed``, against the recorded ``wall_s``. Before the first sample the pair is idle; past the
    last one it holds the last (``after_end='hold'``), goes idle, or starts again (``loop``).
    """

    def __init__(self, path: str | os.PathLike[str], *, clock: str = "sim", speed: float = 1.0,
                 offset_s: float = 0.0, loop: bool = False, after_end: str = "hold",
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.path = Path(path)
        self.header, times, walls, self.pairs = load_recording(self.path)
        self.keys = walls if clock == "real" else times
        self.clock, self.speed, self.offset_s, self.loop, self.after_end = clock, speed, offset_s, loop, after_end
        self._monotonic = monotonic
        self._wall0: float | None = None
        self.name = f"replay:{self.path.name}"

    def _recording_time(self, t_s: float) -> float:
        first = self.keys[0]
        if self.clock == "real":
            now = self._monotonic()
            if self._wall0 is None:
                self._wall0 = now
            return first + (now - self._wall0) * self.speed
        return first + (t_s - self.offset_s - first) * self.speed

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        rec_t = self._recording_time(t_s)
        first, last = self.keys[0], self.keys[-1]
        shift = 0.0
        if self.loop and rec_t > last:
            n = len(self.keys)
            period = (last - first) * n / (n - 1) if n > 1 and last > first else 1.0
            k = math.floor((rec_t - first) / period)
            rec_t -= k * period
            shift = k * period / self.speed
        i = bisect.bisect_right(self.keys, rec_t) - 1
        if i < 0:
            return ControllerPair.idle(t_s)
        if not self.loop and rec_t > last and self.after_end == "idle":
            return ControllerPair.idle(t_s)
        pair = self.pairs[i]
        return pair if shift == 0.0 else ControllerPair(*(_shifted(p, shift) for p in pair))

    def close(self) -> None:
        pass


def _shifted(p: ControllerPose, dt: float) -> ControllerPose:
    out = ControllerPose(p.pos_ned, p.normal_ned, p.vel_ned, p.valid, p.engaged, p.t_s + dt, p.weight)
    object.__setattr__(out, "normal_ned", p.normal_ned)
    return out


def make_replay(cfg: Mapping[str, Any], *, environment: Environment, seed: int) -> ReplaySource:
    return ReplaySource(cfg["file"], clock=cfg["clock"], speed=cfg["speed"], offset_s=cfg["offset_s"],
                        loop=cfg["loop"], after_end=cfg["after_end"])


class Recorder:
    """Wraps any source and writes every sample it returns to a JSONL recording.

    The file is written to ``PATH.part`` and renamed to ``PATH`` on ``close()``, so a crash never
    leaves a half-written recording under the final name.
    """

    def __init__(self, source: ControllerSource, path: str | os.PathLike[str], *,
                 monotonic: Callable[[], float] = time.monotonic, header: Mapping[str, Any] | None = None) -> None:
        self.source = source
        self.name = source.name
        self.path = Path(path)
        self._part = self.path.with_name(self.path.name + ".part")
        self._monotonic = monotonic
        self._wall0 = monotonic()
        self._file: IO[str] | None = open(self._part, "w", encoding="utf-8")  # noqa: SIM115 (closed in close())
        # ``header``: more fields for line 1 (what was flown: scenario, seed, ...); the format's own win
        line = {**(header or {}), "format": FORMAT, "version": VERSION, "source": source.name,
                "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        self._file.write(json.dumps(line) + "\n")
        self.count = 0

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        pair = self.source.sample(t_s, view)
        if self._file is not None:
            line = {"t_s": float(t_s), "wall_s": self._monotonic() - self._wall0, **pair_to_json(pair)}
            self._file.write(json.dumps(line) + "\n")
            self.count += 1
        return pair

    def close(self) -> None:
        try:
            self.source.close()
        finally:
            if self._file is not None:
                self._file.close()
                self._file = None
                os.replace(self._part, self.path)
