"""Top-down plan of the swarm as text: Braille dots for lines (walls, gap, geofence, controller
planes) and one arrow glyph per agent pointing along its heading (a digit where several agents share a cell). North is up, east is right.

A terminal cell is about twice as tall as it is wide and holds 2 x 4 Braille dots, so one dot is
square: ``m_per_dot`` metres in both directions. Pure: arrays in, ``rich.text.Text`` out.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from rich.text import Text

from gcs.types import ControllerPair, Environment

__all__ = ["MapLayers", "MapView", "PUSH_STYLE", "fit_zoom_index", "heading_glyph", "render_map"]

_BITS = ((0x01, 0x08), (0x02, 0x10), (0x04, 0x20), (0x40, 0x80))  # [row][col] within a cell
_ARROWS = "↑↗→↘↓↙←↖"  # by bearing from north, 45° sectors

ZOOMS_M_PER_DOT = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0)


def heading_glyph(north: float, east: float) -> str:
    if not (math.isfinite(north) and math.isfinite(east)) or math.hypot(north, east) < 1e-6:
        return "•"
    bearing = math.degrees(math.atan2(east, north)) % 360.0
    return _ARROWS[int(((bearing + 22.5) % 360.0) // 45.0)]


@dataclass(slots=True)
class MapView:
    """What part of the world the map shows. ``follow``: centre on the swarm's centroid.
    ``auto``: pick the zoom each draw so the swarm and the nearest wall are on screen
    (``fit_zoom_index``), until the operator zooms by hand."""

    zoom_index: int = 2
    follow: bool = True
    center_ne: tuple[float, float] = (0.0, 0.0)
    auto: bool = True

    @property
    def m_per_dot(self) -> float:
        return ZOOMS_M_PER_DOT[self.zoom_index]

    def zoom(self, delta: int) -> None:
        self.auto = False
        self.zoom_index = min(max(self.zoom_index + delta, 0), len(ZOOMS_M_PER_DOT) - 1)


MARGIN_M = 6.0  # beyond the nearest wall's far face and the swarm's farthest agent


def fit_zoom_index(cols: int, rows: int, center_ne: tuple[float, float], pos_ned: np.ndarray,
                   environment: Environment) -> int:
    """The closest zoom at which, centred on ``center_ne``, every agent and the nearest wall
    (its far face, the whole gap) fit on a ``cols`` x ``rows`` map with ``MARGIN_M`` to spare."""
    cn, ce = center_ne
    need_n, need_e = MARGIN_M, MARGIN_M
    pos = np.asarray(pos_ned, dtype=float)
    pos = pos[np.isfinite(pos).all(axis=1)] if len(pos) else pos
    if len(pos):
        need_n = max(need_n, float(np.abs(pos[:, 0] - cn).max()) + MARGIN_M)
        need_e = max(need_e, float(np.abs(pos[:, 1] - ce).max()) + MARGIN_M)
    if environment.walls:
        wall = min(environment.walls, key=lambda w: abs(w.north_m - cn))
        need_n = max(need_n, max(abs(wall.north_min_m - cn), abs(wall.north_max_m - cn)) + MARGIN_M)
        need_e = max(need_e, max(abs(wall.gap_east_min_m - ce), abs(wall.gap_east_max_m - ce)) + MARGIN_M)
    half_n_dots, half_e_dots = max(rows, 2) * 2, max(cols, 4)  # 4 dots a row, 2 a column
    for k, m in enumerate(ZOOMS_M_PER_DOT):
        if half_n_dots * m >= need_n and half_e_dots * m >= need_e:
            return k
    return len(ZOOMS_M_PER_DOT) - 1


@dataclass(frozen=True, slots=True, eq=False)
class MapLayers:
    pos_ned: np.ndarray  # (N,3) world NED
    heading_ned: np.ndarray  # (N,3)
    style: tuple[str, ...]  # per agent
    pair: ControllerPair | None
    environment: Environment
    push_ned: np.ndarray | None = None  # (3,) the loop's mean alpha*u over members (units of d_i)


class _Canvas:
    def __init__(self, cols: int, rows: int) -> None:
        self.cols, self.rows = cols, rows
        self.mask = [[0] * cols for _ in range(rows)]
        self.style = [[""] * cols for _ in range(rows)]
        self.glyph: dict[tuple[int, int], tuple[str, str]] = {}

    def dot(self, x: int, y: int, style: str) -> None:
        if 0 <= x < self.cols * 2 and 0 <= y < self.rows * 4:
            r, c = y // 4, x // 2
            self.mask[r][c] |= _BITS[y % 4][x % 2]
            self.style[r][c] = style

    def line(self, x0: float, y0: float, x1: float, y1: float, style: str) -> None:
        # clip coarsely: skip segments far outside
        lim = 4 * (self.cols + self.rows) * 4
        if max(abs(x0), abs(x1), abs(y0), abs(y1)) > 10 * lim:
            return
        if round(y0) == round(y1):  # horizontal (walls, fences): no per-dot rounding
            y = round(y0)
            if 0 <= y < self.rows * 4:
                for x in range(max(round(min(x0, x1)), 0), min(round(max(x0, x1)), self.cols * 2 - 1) + 1):
                    self.dot(x, y, style)
            return
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        for i in range(n + 1):
            t = i / n
            self.dot(round(x0 + (x1 - x0) * t), round(y0 + (y1 - y0) * t), style)

    def put(self, col: int, row: int, ch: str, style: str) -> None:
        if 0 <= col < self.cols and 0 <= row < self.rows:
            self.glyph[(row, col)] = (ch, style)

    def text(self) -> Text:
        out = Text(no_wrap=True, overflow="crop")
        for r in range(self.rows):
            run, run_style = [], None
            for c in range(self.cols):
                if (r, c) in self.glyph:
                    ch, st = self.glyph[(r, c)]
                else:
                    m = self.mask[r][c]
                    ch, st = (chr(0x2800 + m), self.style[r][c]) if m else (" ", "")
                if st != run_style and run:
                    out.append("".join(run), style=run_style or None)
                    run = []
                run_style = st
                run.append(ch)
            if run:
                out.append("".join(run), style=run_style or None)
            if r < self.rows - 1:
                out.append("\n")
        return out


HAND_STYLE = {"left": "bold cyan", "right": "bold magenta"}
PUSH_STYLE = "bold yellow"


def render_map(cols: int, rows: int, layers: MapLayers, view: MapView) -> Text:
    cols, rows = max(cols, 4), max(rows, 2)
    canvas = _Canvas(cols, rows)
    pos = np.asarray(layers.pos_ned, dtype=float)
    finite = np.isfinite(pos).all(axis=1) if len(pos) else np.zeros(0, dtype=bool)
    if view.follow and finite.any():
        c = pos[finite].mean(axis=0)
        view.center_ne = (float(c[0]), float(c[1]))
    if view.auto and finite.any():
        view.zoom_index = fit_zoom_index(cols, rows, view.center_ne, pos[finite], layers.environment)
    cn, ce = view.center_ne
    m = view.m_per_dot
    w_dots, h_dots = cols * 2, rows * 4

    def xy(n: float, e: float) -> tuple[float, float]:
        return (e - ce) / m + w_dots / 2, (cn - n) / m + h_dots / 2

    half_e, half_n = w_dots / 2 * m, h_dots / 2 * m
    e_lo, e_hi = ce - half_e, ce + half_e
    env = layers.environment
    if env.has_geofence:
        lo, hi = env.geofence_min_ned, env.geofence_max_ned
        corners = [(lo[0], lo[1]), (lo[0], hi[1]), (hi[0], hi[1]), (hi[0], lo[1]), (lo[0], lo[1])]
        for (a_n, a_e), (b_n, b_e) in itertools.pairwise(corners):
            canvas.line(*xy(a_n, max(min(a_e, e_hi + m), e_lo - m)), *xy(b_n, max(min(b_e, e_hi + m), e_lo - m)),
                        "yellow")
    for wall in env.walls:
        for n in np.arange(wall.north_min_m, wall.north_max_m + m / 2, m):
            for a, b in ((e_lo - m, min(wall.gap_east_min_m, e_hi + m)), (max(wall.gap_east_max_m, e_lo - m), e_hi + m)):
                if b > a:
                    canvas.line(*xy(n, a), *xy(n, b), "red")
        for e in (wall.gap_east_min_m, wall.gap_east_max_m):
            canvas.line(*xy(wall.north_min_m, e), *xy(wall.north_max_m, e), "bold red")
    if layers.pair is not None:
        half_len = 0.3 * min(half_e, half_n)
        for hand, pose in zip(("left", "right"), layers.pair, strict=True):
            if not pose.valid:
                continue
            nrm = pose.normal_ned
            h = math.hypot(nrm[0], nrm[1])
            style = HAND_STYLE[hand] if pose.active_weight > 0 else "dim " + HAND_STYLE[hand].split()[-1]
            pn, pe = float(pose.pos_ned[0]), float(pose.pos_ned[1])
            if h > 0.1:
                dn, de = -nrm[1] / h, nrm[0] / h  # along the plane's horizontal trace
                canvas.line(*xy(pn - dn * half_len, pe - de * half_len), *xy(pn + dn * half_len, pe + de * half_len), style)
                tick = (0.1 + 0.25 * pose.weight) * half_len  # the normal: longer as the hand fades in
                canvas.line(*xy(pn, pe), *xy(pn + nrm[0] / h * tick, pe + nrm[1] / h * tick), style)
            x, y = xy(pn, pe)
            canvas.put(int(x // 2), int(y // 4), "L" if hand == "left" else "R", style)
    cells: dict[tuple[int, int], list[int]] = {}
    for k in np.flatnonzero(finite):
        x, y = xy(pos[k, 0], pos[k, 1])
        cells.setdefault((int(x // 2), int(y // 4)), []).append(int(k))
    for (col, row), ks in cells.items():
        if len(ks) == 1:  # one agent: an arrow along its heading
            k = ks[0]
            hd = layers.heading_ned[k] if k < len(layers.heading_ned) else (math.nan, math.nan, 0.0)
            canvas.put(col, row, heading_glyph(float(hd[0]), float(hd[1])), layers.style[k])
        else:  # several in one cell: how many (zoom in to see them), red if any is unsafe
            styles = [layers.style[k] for k in ks]
            style = next((st for st in styles if "red" in st), styles[0])
            canvas.put(col, row, str(len(ks)) if len(ks) < 10 else "*", style)
    if finite.any():
        c = pos[finite].mean(axis=0)
        push = layers.push_ned
        if push is not None and np.isfinite(push).all() and math.hypot(push[0], push[1]) > 1e-3:
            # the mean push alpha*u, from the swarm's edge on the centroid's side it points to (drawn
            # from the centroid it hid under the agents): a full d_i (1) is half the map's half-height
            mag = math.hypot(push[0], push[1])
            un, ue = push[0] / mag, push[1] / mag
            ahead = (pos[finite, 0] - c[0]) * un + (pos[finite, 1] - c[1]) * ue
            edge = max(float(ahead.max()), 0.0) + 2 * m
            length = max(min(mag, 1.0) * 0.5 * min(half_e, half_n), 4 * m)
            start = (c[0] + un * edge, c[1] + ue * edge)
            tip = (start[0] + un * length, start[1] + ue * length)
            canvas.line(*xy(*start), *xy(*tip), PUSH_STYLE)
            tx, ty = xy(*tip)
            canvas.put(int(tx // 2), int(ty // 4), heading_glyph(float(push[0]), float(push[1])), PUSH_STYLE)
        x, y = xy(c[0], c[1])
        key = (int(y // 4), int(x // 2))
        if key not in canvas.glyph:
            canvas.put(key[1], key[0], "+", "bold white")
    return canvas.text()
