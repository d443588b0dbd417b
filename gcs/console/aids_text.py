"""The words beside the aids: which way a plane faces, what each hand key does to it, which way
the loop is pushing the swarm. Pure: vectors in, short strings out; no physics (the push itself
is the loop's, ``LoopSnapshot.push_ned``).

The influence is a spring across each plane (docs/maths.md): moving a plane *along its normal*
changes its pull; sliding it within itself changes nothing. So a hand key matters exactly when it
moves the plane along its normal, and the labels say so.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["COMPASS", "direction_name", "hand_key_help", "plane_offset_text", "push_text"]

COMPASS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
# the keyboard hand keys (gcs/console/keymap.py) and the operator-frame axis each moves along
_KEY_AXES = (("w/s", "forward"), ("a/d", "right"), ("r/f", "up"))


def direction_name(v_ned: np.ndarray, vertical_above: float = 0.7) -> str:
    """A compass point for a mostly horizontal vector, 'up'/'down' for a mostly vertical one."""
    n, e, d = (float(x) for x in v_ned)
    norm = math.sqrt(n * n + e * e + d * d)
    if not math.isfinite(norm) or norm < 1e-9:
        return "-"
    if abs(d) / norm >= vertical_above:
        return "down" if d > 0 else "up"
    return COMPASS[int(((math.degrees(math.atan2(e, n)) % 360.0) + 22.5) // 45.0) % 8]


def _axes_ned(yaw_deg: float) -> dict[str, np.ndarray]:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return {"forward": np.array([c, s, 0.0]), "right": np.array([-s, c, 0.0]), "up": np.array([0.0, 0.0, -1.0])}


def hand_key_help(normal_ned: np.ndarray, yaw_deg: float = 0.0) -> str:
    """E.g. 'faces E: a/d move it across (pull changes); w/s r/f slide it (no effect)'."""
    axes = _axes_ned(yaw_deg)
    n = np.asarray(normal_ned, dtype=float)
    across, along = [], []
    for keys, axis in _KEY_AXES:
        (across if abs(float(np.dot(axes[axis], n))) > 0.2 else along).append(keys)
    text = f"faces {direction_name(n)}: "
    text += f"{' '.join(across)} move it across (pull changes)" if across else "no key moves it across"
    if along:
        text += f"; {' '.join(along)} slide it (no effect)"
    return text


def plane_offset_text(normal_ned: np.ndarray, pos_ned: np.ndarray, centroid_ned: np.ndarray) -> str:
    """Where the plane stands from the swarm's centroid along its normal: 'plane 5.4 m N of the
    swarm' ('at the swarm' within 5 cm, '' without a centroid). Across the plane is what pulls."""
    n = np.asarray(normal_ned, dtype=float)
    ahead = float(np.dot(n, np.asarray(pos_ned, dtype=float) - np.asarray(centroid_ned, dtype=float)))
    if not math.isfinite(ahead):
        return ""
    if abs(ahead) < 0.05:
        return "plane at the swarm"
    return f"plane {abs(ahead):.1f} m {direction_name(n if ahead > 0 else -n)} of the swarm"


def push_text(push_ned: np.ndarray | None) -> str:
    """'swarm pushed NE, |α·ū| 0.30' (units of d_i), or 'no push'."""
    if push_ned is None:
        return "no push"
    p = np.asarray(push_ned, dtype=float)
    mag = float(np.linalg.norm(p))
    if not math.isfinite(mag) or mag < 1e-3:
        return "no push"
    return f"swarm pushed {direction_name(p)}, |α·ū| {mag:.2f}"
