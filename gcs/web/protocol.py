"""The 3-D view's WebSocket protocol: what the server sends and what it accepts (docs/web.md).

Pure functions on plain data: ``scene_message`` (sent once per connection), ``frame_message``
(sent at the server's rate), ``parse_client_message`` (every text message a page sends, which
raises ``ProtocolError`` with a one-line reason). JSON only, never NaN or Infinity: a value
that is not finite is sent as ``null``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.types import ControllerPair, ControllerPose, CouzinParams, Environment, Tuning

__all__ = [
    "CONTROL_TYPES",
    "MAX_MESSAGE_BYTES",
    "PROTOCOL",
    "ClientMessage",
    "ProtocolError",
    "frame_message",
    "parse_client_message",
    "scene_message",
]

PROTOCOL = "swarmgcs-web/1"
# LoopSnapshot's optional live figures a frame's metrics carry (None while the loop has none)
LIVE_METRICS = ("turn_agreement", "intrusion_median", "bound_bind_fraction")
MAX_MESSAGE_BYTES = 16 * 1024  # a client message longer than this closes its connection (1009)
CONTROL_TYPES = frozenset({"xr", "xr_release", "gamepad", "gamepad_release"})  # need the token when the server is bound beyond loopback
CLIENT_TYPES = CONTROL_TYPES | {"auth", "ping"}


class ProtocolError(ValueError):
    """A malformed client message; ``code`` is what the error reply carries."""

    def __init__(self, message: str, code: str = "malformed") -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True, slots=True)
class ClientMessage:
    type: str
    body: dict[str, Any]

    @property
    def is_control(self) -> bool:
        return self.type in CONTROL_TYPES


def parse_client_message(text: str | bytes) -> ClientMessage:
    """One text message from a page. Size is checked by the server before this."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError:
            raise ProtocolError("not UTF-8 text") from None
    try:
        body = json.loads(text, parse_constant=_no_constant)
    except (json.JSONDecodeError, ValueError, RecursionError) as exc:
        raise ProtocolError(f"not JSON ({str(exc).splitlines()[0][:80]})") from None
    if not isinstance(body, dict):
        raise ProtocolError("expected a JSON object")
    kind = body.get("type")
    if not isinstance(kind, str):
        raise ProtocolError("missing 'type'")
    if kind not in CLIENT_TYPES:
        raise ProtocolError(f"unknown type {kind[:40]!r} (expected one of {', '.join(sorted(CLIENT_TYPES))})",
                            "unknown_type")
    if kind == "auth" and not isinstance(body.get("token"), str):
        raise ProtocolError("auth.token: expected a string")
    return ClientMessage(kind, body)


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not allowed")


# ------------------------------------------------------------------------------------------ out
def _num(x: float, digits: int = 3) -> float | None:
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


def _rows(a: np.ndarray, digits: int) -> list[list[float] | None]:
    """(N,3) -> list of rows; a row with any non-finite value becomes null."""
    a = np.asarray(a, dtype=float)
    ok = np.isfinite(a).all(axis=1)
    r = np.round(np.where(np.isfinite(a), a, 0.0), digits).tolist()
    return [row if good else None for row, good in zip(r, ok.tolist(), strict=True)]


def _vec(a: np.ndarray | Sequence[float], digits: int = 3) -> list[float | None]:
    return [_num(v, digits) for v in np.asarray(a, dtype=float).ravel()]


def _mat(a: np.ndarray) -> list[list[float | None]]:
    return [_vec(row, 4) for row in np.asarray(a, dtype=float)]


def scene_message(environment: Environment, params: CouzinParams, *, operator_kind: str, control_needs_token: bool,
                  authorised: bool, rate_hz: float) -> dict[str, Any]:
    """The static part of the scene, sent once when a page connects."""
    env = environment
    return {
        "type": "scene",
        "protocol": PROTOCOL,
        "frame": "world NED, metres (the page maps north, east, down onto three.js -z, +x, -y)",
        "rate_hz": rate_hz,
        "max_message_bytes": MAX_MESSAGE_BYTES,
        "control_needs_token": control_needs_token,
        "authorised": authorised,
        "operator_kind": operator_kind,
        "environment": {
            "ground_d_m": _num(env.ground_d_m) if env.ground else None,
            "ground_clearance_m": _num(env.ground_clearance_m),
            "ceiling_d_m": None if env.ceiling_d_m is None else _num(env.ceiling_d_m),
            "geofence": None if not env.has_geofence else {"min_ned": _vec(env.geofence_min_ned),  # type: ignore[arg-type]
                                                           "max_ned": _vec(env.geofence_max_ned)},  # type: ignore[arg-type]
            "walls": [{"north_m": w.north_m, "thickness_m": w.thickness_m, "gap_east_min_m": w.gap_east_min_m,
                       "gap_east_max_m": w.gap_east_max_m} for w in env.walls],
            "min_separation_m": env.min_separation_m,
        },
        "params": {"r_r": params.r_r, "r_o": params.r_o, "r_a": params.r_a, "speed_m_s": params.speed_m_s,
                   "tau_s": params.tau_s},
    }


def _plane(p: ControllerPose | None) -> dict[str, Any] | None:
    if p is None or not p.valid:
        return None
    return {"pos": _vec(p.pos_ned, 2), "normal": _vec(p.normal_ned, 4), "vel": _vec(p.vel_ned, 2),
            "weight": _num(p.weight, 3), "engaged": bool(p.engaged)}


def _tuning(t: Tuning) -> dict[str, Any]:
    return {"alpha": _num(t.alpha, 4), "K": _mat(t.K), "B": _mat(t.B), "sign": str(t.sign)}


def frame_message(*, seq: int, snap: Any, fleet: Any, pair: ControllerPair | None, operator: Mapping[str, Any],
                  server: Mapping[str, Any]) -> dict[str, Any]:
    """One frame: the fleet as it is now (``fleet``: positions fresher than the loop's tick) and
    the loop's latest ``LoopSnapshot`` (``snap``: tuning, order parameters, members, headings).

    ``snap`` may be None before the loop's first tick; ``fleet`` is a ``gcs.link.Fleet``-like table.
    """
    n = int(fleet.n)
    sysids = [int(s) for s in fleet.sysid]
    heading = np.zeros((n, 3))
    yaw = np.nan_to_num(np.asarray(fleet.attitude_rpy_rad, dtype=float)[:, 2]) if n else np.zeros(0)
    heading[:, 0], heading[:, 1] = np.cos(yaw), np.sin(yaw)
    members = np.zeros(n, dtype=bool)
    if snap is not None and snap.fleet.n:
        where = {int(s): k for k, s in enumerate(snap.fleet.sysid)}
        for k, s in enumerate(sysids):
            j = where.get(s)
            if j is not None:
                h = np.asarray(snap.heading_ned[j], dtype=float)
                if np.isfinite(h).all() and float(np.linalg.norm(h)) > 0:
                    heading[k] = h / np.linalg.norm(h)
                members[k] = bool(snap.members[j])
    pos = np.asarray(fleet.pos_ned, dtype=float)
    present = np.isfinite(pos).all(axis=1) & np.asarray(fleet.aligned, dtype=bool) if n else np.zeros(0, dtype=bool)
    pick = members if members.any() else present
    centroid = _vec(pos[pick].mean(axis=0), 2) if pick.any() else None
    link_ok = np.asarray(fleet.link_ok, dtype=bool)
    loss = np.asarray(fleet.packet_loss, dtype=float)
    loss_ok = loss[np.isfinite(loss)]
    msg: dict[str, Any] = {
        "type": "frame",
        "seq": seq,
        "t_s": _num(fleet.t_s, 3),
        "tick": None if snap is None else int(snap.tick),
        "swarm_running": bool(snap.swarm_running) if snap is not None else False,
        "vehicles": {
            "sysid": sysids,
            "pos_ned": _rows(pos, 2),
            "vel_ned": _rows(np.asarray(fleet.vel_ned, dtype=float), 2),
            "heading_ned": _rows(heading, 3),
            "member": [int(m) for m in members],
            "link_ok": [int(x) for x in link_ok],
            "armed": [int(x) for x in np.asarray(fleet.armed, dtype=bool)],
        },
        "centroid_ned": centroid,
        "tuning": None if snap is None else _tuning(snap.tuning),
        "metrics": {
            "p_group": None if snap is None else _num(snap.polarisation, 3),
            "m_group": None if snap is None else _num(snap.milling, 3),
            "autonomy_share": None if snap is None else _num(snap.autonomy_share, 3),
            # the science's live figures (LoopSnapshot fields, gcs.loop.aids.live_figures), None
            # until the loop has them
            **{k: _num(v, 3) if (v := getattr(snap, k, None)) is not None else None for k in LIVE_METRICS},
            "min_separation_m": None if snap is None else _num(snap.min_separation_m, 2),
            "members": int(members.sum()),
        },
        "link": {
            "vehicles": n,
            "ok": int(link_ok.sum()),
            "packet_loss_mean": _num(float(loss_ok.mean()), 3) if loss_ok.size else None,
            "left_swarm": [] if snap is None else [int(s) for s in snap.left],
        },
        # the operator's aids, from the loop's tick (gcs.loop.aids): the mean push alpha*u at the
        # centroid (units of d_i) and how many members it pushes toward a wall's solid part
        "push_ned": None if snap is None else _vec(getattr(snap, "push_ned", np.zeros(3)), 3),
        "toward_solid": 0 if snap is None else len(getattr(snap, "pulled_toward_solid", ())),
        "planes": {"left": _plane(pair.left if pair is not None else None),
                   "right": _plane(pair.right if pair is not None else None)},
        "operator": dict(operator),
        "server": dict(server),
    }
    return msg


def calibration_message(calibration: Any, anchor_ned: np.ndarray) -> dict[str, Any]:
    """How the page places the world inside the XR space so the drawn planes sit in the hands:
    ``p_tracking = rest_tracking + rotation^T (p_ned - anchor_ned) / scale``."""
    return {"scale": _num(calibration.scale, 6), "rotation": _mat(calibration.rotation),
            "rest_tracking": _vec(calibration.reference_tracking, 4), "anchor_ned": _vec(anchor_ned, 3)}


def dumps(msg: Mapping[str, Any]) -> str:
    return json.dumps(msg, separators=(",", ":"), allow_nan=False)
