"""Land or RTL a swarm in waves: group by group, or by altitude layers, with a spacing between
waves (a time, a distance each vehicle of a wave has to cover, or until the wave is on the
ground), per-wave progress and abort. No autopilot staggers a swarm's return; this does it from
the ground: the swarm gives up one wave at a time (``send`` takes them out of the swarm set as
it commands them), and the next wave is commanded only once the spacing of the one before has
passed.

    plan = plan_layers(alt_m_by_sysid, layer_m=3.0)          # or plan_groups(groups, targets)
    progress = await run_waves("land", plan, send, spacing, clock=..., abort=event, wait_state=...)

The planning is pure; ``run_waves`` awaits only the injected ``send`` and ``wait_state`` (the
``Gcs`` verbs and ``Link.wait_for_state``) and the clock, so it knows nothing of MAVLink.
"""

from __future__ import annotations

import asyncio
import dataclasses
import enum
import math
from collections.abc import Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass

from gcs.clock import Clock, clock_timeout
from gcs.loop.actions import ActionRow, GroupResult
from gcs.targets import Groups, selection_text

__all__ = ["Spacing", "SpacingKind", "WavePlan", "WaveProgress", "WaveState", "plan_groups", "plan_layers",
           "run_waves"]


class SpacingKind(enum.StrEnum):
    TIME = "time"  # the next wave goes ``value`` seconds (link clock) after this one was commanded
    DISTANCE = "distance"  # ... once every vehicle of this wave is ``value`` metres from where it was
    LANDED = "landed"  # ... once every vehicle of this wave is on the ground and disarmed


@dataclass(frozen=True, slots=True)
class Spacing:
    kind: SpacingKind = SpacingKind.LANDED
    value: float = 0.0
    timeout_s: float = 180.0  # the longest a wave's spacing is waited for (then: the wave failed)

    def __post_init__(self) -> None:
        if self.kind != SpacingKind.LANDED and not (self.value > 0 and math.isfinite(self.value)):
            raise ValueError(f"wave spacing {self.kind}: expected a value > 0, got {self.value}")
        if not self.timeout_s > 0:
            raise ValueError(f"wave spacing: timeout_s must be > 0, got {self.timeout_s}")

    def describe(self) -> str:
        return {SpacingKind.TIME: f"{self.value:g} s apart", SpacingKind.DISTANCE: f"each {self.value:g} m on",
                SpacingKind.LANDED: "each on the ground first"}[self.kind]


@dataclass(frozen=True, slots=True)
class WavePlan:
    names: tuple[str, ...]
    waves: tuple[tuple[int, ...], ...]

    def __post_init__(self) -> None:
        if len(self.names) != len(self.waves):
            raise ValueError("WavePlan: one name per wave")
        seen: set[int] = set()
        for w in self.waves:
            if not w:
                raise ValueError("WavePlan: an empty wave")
            if seen & set(w):
                raise ValueError(f"WavePlan: sysid {sorted(seen & set(w))[0]} is in two waves")
            seen.update(w)

    def describe(self) -> str:
        return "; ".join(f"{n}: sysid {selection_text(w)}" for n, w in zip(self.names, self.waves, strict=True))


def plan_groups(groups: Groups, targets: Sequence[int] | None = None) -> WavePlan:
    """One wave per group, in the groups' order, each holding its members among ``targets`` (None:
    all); targets in no group form a last wave ("rest")."""
    want = None if targets is None else {int(s) for s in targets}
    names, waves, used = [], [], set()
    for name, ids in groups.table:
        members = tuple(s for s in ids if (want is None or s in want) and s not in used)
        if members:
            names.append(name)
            waves.append(members)
            used.update(members)
    rest = tuple(sorted(want - used)) if want is not None else ()
    if rest:
        names.append("rest")
        waves.append(rest)
    if not waves:
        raise ValueError("no group holds any of the targets")
    return WavePlan(tuple(names), tuple(waves))


def plan_layers(alt_m: Mapping[int, float], layer_m: float, *, lowest_first: bool = True) -> WavePlan:
    """Altitude layers ``layer_m`` thick from the lowest vehicle up, one wave per non-empty layer,
    lowest first (landing: the lower ones clear the airspace the higher ones descend through)."""
    if not (layer_m > 0 and math.isfinite(layer_m)):
        raise ValueError(f"layer_m: expected > 0, got {layer_m}")
    known = {int(s): float(a) for s, a in alt_m.items() if math.isfinite(a)}
    if not known:
        raise ValueError("no vehicle with a known altitude")
    base = min(known.values())
    layers: dict[int, list[int]] = {}
    for s, a in known.items():
        layers.setdefault(int((a - base) // layer_m), []).append(s)
    order = sorted(layers, reverse=not lowest_first)
    names = tuple(f"layer {k + 1} ({base + k * layer_m:.0f}-{base + (k + 1) * layer_m:.0f} m)" for k in order)
    unknown = sorted(set(int(s) for s in alt_m) - set(known))
    waves = tuple(tuple(sorted(layers[k])) for k in order)
    if unknown:  # altitude unknown: last, on their own
        names, waves = names + ("altitude unknown",), waves + (tuple(unknown),)
    return WavePlan(names, waves)


class WaveState(enum.StrEnum):
    PENDING = "pending"
    SENT = "sent"  # commanded; its spacing is running
    DONE = "done"
    FAILED = "failed"  # a vehicle did not ACK, did not change state, or did not reach the spacing
    ABORTED = "aborted"  # never commanded: the operator aborted first


@dataclass(frozen=True, slots=True)
class Wave:
    name: str
    sysids: tuple[int, ...]
    state: WaveState = WaveState.PENDING
    rows: tuple[ActionRow, ...] = ()  # the command's per-vehicle proof, then the spacing's
    started_s: float = math.nan
    ended_s: float = math.nan


@dataclass(frozen=True, slots=True)
class WaveProgress:
    """Where a wave action stands; the snapshots carry the latest one to the console."""

    action: str
    spacing: Spacing
    waves: tuple[Wave, ...]
    aborted: bool = False
    finished: bool = False

    @property
    def current(self) -> int | None:
        """Index of the wave being flown (None: none yet, or all over)."""
        return next((k for k, w in enumerate(self.waves) if w.state == WaveState.SENT), None)

    @property
    def ok(self) -> bool:
        return self.finished and all(w.state == WaveState.DONE for w in self.waves)

    def describe(self) -> str:
        done = sum(w.state == WaveState.DONE for w in self.waves)
        head = f"{self.action} in {len(self.waves)} waves ({self.spacing.describe()}): {done}/{len(self.waves)} done"
        if self.aborted:
            head += ", aborted"
        parts = [f"{w.name} [{selection_text(w.sysids)}] {w.state}" for w in self.waves]
        return head + ": " + "; ".join(parts)

    def result(self) -> GroupResult:
        """Every vehicle's last row (aborted waves: ``aborted``, never sent)."""
        rows: list[ActionRow] = []
        for w in self.waves:
            if w.state == WaveState.ABORTED:
                rows.extend(ActionRow(s, False, "aborted", f"{w.name}: not sent, waves aborted") for s in w.sysids)
                continue
            last = {r.sysid: r for r in w.rows}
            rows.extend(last.get(s, ActionRow(s, False, "not_sent", w.name)) for s in w.sysids)
        return GroupResult(f"{self.action} waves", tuple(rows))


def _merge(sent: ActionRow, spaced: ActionRow | None) -> ActionRow:
    """The command's row (ACK and state change) followed by the spacing's (landed, distance)."""
    if spaced is None:
        return sent
    return dataclasses.replace(sent, ok=sent.ok and spaced.ok, outcome=spaced.outcome if sent.ok else sent.outcome,
                               detail=spaced.detail if not spaced.ok else sent.detail,
                               proof=f"{sent.proof}, then {spaced.proof}")


StateWait = Callable[[int, Callable[[object], bool], float], Awaitable[bool]]


async def _spacing(spacing: Spacing, sysids: tuple[int, ...], sent: GroupResult, *, clock: Clock,
                   wait_state: StateWait, position: Callable[[int], object], abort: asyncio.Event,
                   landed: Callable[[object], bool]) -> list[ActionRow]:
    """Wait out one wave's spacing; one row per vehicle that was commanded (the ones that failed to
    ACK are not waited for). An abort ends a time spacing early (the next wave is not sent anyway)."""
    ok_ids = [r.sysid for r in sent.rows if r.ok]
    if spacing.kind == SpacingKind.TIME:
        try:
            await clock_timeout(clock, abort.wait(), spacing.value)
        except TimeoutError:
            pass
        return []
    if spacing.kind == SpacingKind.LANDED:
        what, make = "on the ground, disarmed", (lambda s: landed)
    else:
        what = f"{spacing.value:g} m from where it was commanded"

        def make(s: int) -> Callable[[object], bool]:
            start = position(s)

            def far(rec: object) -> bool:
                p = position(rec.sysid)  # type: ignore[attr-defined]
                return start is not None and p is not None and math.dist(p, start) >= spacing.value  # type: ignore[arg-type]
            return far

    async def one(s: int) -> ActionRow:
        ok = await wait_state(s, make(s), spacing.timeout_s)
        t = clock.now()
        if ok:
            return ActionRow(s, True, "confirmed", what, proof_s=t, proof=what)
        return ActionRow(s, False, "not_confirmed", f"not {what} within {spacing.timeout_s:g} s", proof=what)
    return list(await asyncio.gather(*(one(s) for s in ok_ids)))


async def run_waves(action: str, plan: WavePlan, send: Callable[[list[int]], Awaitable[GroupResult]],
                    spacing: Spacing, *, clock: Clock, abort: asyncio.Event, wait_state: StateWait,
                    position: Callable[[int], object], landed: Callable[[object], bool],
                    on_progress: Callable[[WaveProgress], None] = lambda p: None) -> WaveProgress:
    """Command the waves one after the other; ``on_progress`` gets every change. A wave that fails
    (a vehicle refused, never changed state, or missed the spacing) does not stop the next: the
    operator sees it and can abort."""
    progress = WaveProgress(action, spacing, tuple(Wave(n, w) for n, w in zip(plan.names, plan.waves, strict=True)))

    def put(k: int, **changes: object) -> None:
        nonlocal progress
        waves = list(progress.waves)
        waves[k] = dataclasses.replace(waves[k], **changes)  # type: ignore[arg-type]
        progress = dataclasses.replace(progress, waves=tuple(waves))
        on_progress(progress)

    on_progress(progress)
    for k, wave in enumerate(plan.waves):
        if abort.is_set():
            for j in range(k, len(plan.waves)):
                put(j, state=WaveState.ABORTED)
            progress = dataclasses.replace(progress, aborted=True)
            break
        put(k, state=WaveState.SENT, started_s=clock.now())
        sent = await send(list(wave))
        put(k, rows=sent.rows)
        spaced = await _spacing(spacing, wave, sent, clock=clock, wait_state=wait_state, position=position,
                                abort=abort, landed=landed)
        after = {r.sysid: r for r in spaced}
        rows = tuple(_merge(r, after.get(r.sysid)) for r in sent.rows)
        all_ok = sent.ok and all(r.ok for r in rows)
        put(k, state=WaveState.DONE if all_ok else WaveState.FAILED, rows=rows, ended_s=clock.now())
    progress = dataclasses.replace(progress, finished=True)
    on_progress(progress)
    return progress
