"""The operator fault: the right hand's tracking drops out and comes back; the influence must
fade out and in at the clutch's rate, never jump."""

from __future__ import annotations

import numpy as np

from gcs.chaos.recorder import classify, fill_outcome, recorder_for
from gcs.chaos.rig import (FaultOutcome, Rig, bring_up, land, lockstep_clock, loop_failure, open_gcs,
                           running_vehicles)
from gcs.types import ControllerPair, SwarmView, Tuning, idle_pose

__all__ = ["FlakyHand", "vr_dropout"]


class FlakyHand:
    """A right hand through the shared clutch/fade code (``vr_input.fading.HandFader``) whose
    tracking drops out between ``drop_s`` and ``back_s`` (loop clock). The plane stands
    ``offset_m`` north of the swarm's centroid at the first sample, normal pointing north."""

    def __init__(self, drop_s: float, back_s: float, *, offset_m: float = 12.0) -> None:
        from vr_input.calibration import Calibration
        from vr_input.fading import HandFader
        self.calibration = Calibration(scale=1.0)
        self.fader = HandFader()
        self.drop_s, self.back_s, self.offset_m = drop_s, back_s, offset_m
        self.anchor: np.ndarray | None = None
        z = self.calibration.direction_to_tracking(np.array([1.0, 0.0, 0.0]))
        x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        self.rot = np.stack([x, np.cross(z, x), z], axis=1)
        self.weights: list[tuple[float, float]] = []

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        from vr_input.calibration import RawSample
        if self.anchor is None:
            self.anchor = np.asarray(view.pos_ned, float).mean(axis=0) + np.array([self.offset_m, 0.0, 0.0])
        tracked = not (self.drop_s <= t_s < self.back_s)
        raw = RawSample(np.zeros(3), self.rot, np.zeros(3), tracked, True, t_s)
        pose = self.fader.pose(t_s, raw, self.calibration, self.anchor, np.zeros(3))
        self.weights.append((t_s, pose.weight))
        return ControllerPair(idle_pose(t_s), pose)

    def close(self) -> None:
        pass


async def vr_dropout(o: FaultOutcome, rig: Rig, offset: int) -> None:
    async with lockstep_clock(rig) as clock, running_vehicles(rig, offset, clock=clock):
        async with open_gcs(rig, offset, clock=clock) as gcs:
            rec = recorder_for(gcs)
            gcs.loop.tick_listeners.append(rec)
            sysids = await bring_up(gcs, None, rig.n)
            t0 = gcs.clock.now()
            hand = FlakyHand(t0 + 5.0, t0 + 8.0)
            us: list[tuple[float, np.ndarray]] = []
            gcs.loop.tick_listeners.append(lambda snap, out: us.append((snap.t_s, np.array(snap.u_ned))))
            gcs.loop.tuning = Tuning(1.0, 0.2, 0.2)
            gcs.set_source(hand)
            await gcs.clock.sleep(12.0)
            o.flown_s = gcs.clock.now() - t0
            if loop_failure(gcs):
                o.extra["loop"] = loop_failure(gcs)
            state = classify(gcs)
            rec.enabled = False
            fill_outcome(o, rec, state)
            tw = np.array([t for t, _ in hand.weights])
            w = np.array([x for _, x in hand.weights])
            rate = np.abs(np.diff(w)) / np.maximum(np.diff(tw), 1e-6) if len(w) > 1 else np.zeros(0)
            ts = np.array([t for t, _ in us])
            u = np.stack([x for _, x in us]) if us else np.zeros((0, rig.n, 3))
            du = np.linalg.norm(np.diff(u, axis=0), axis=2).max(axis=1) if len(u) > 1 else np.zeros(0)
            umax = float(np.linalg.norm(u, axis=2).max()) if len(u) else 0.0
            around = (ts[1:] >= t0 + 4.5) & (ts[1:] <= t0 + 9.5)
            dropped = (tw >= t0 + 6.0) & (tw < t0 + 8.0)
            fastest = 1.0 / min(hand.fader.settings.fade_in_s, hand.fader.settings.fade_out_s)
            o.extra["weight_min_during_drop"] = round(float(w[dropped].min()), 3) if dropped.any() else None
            o.extra["weight_after_return"] = round(float(w[-1]), 3) if len(w) else None
            o.extra["max_weight_rate_per_s"] = round(float(rate.max()), 2) if rate.size else None
            o.extra["weight_rate_bound_per_s"] = round(fastest, 2)
            o.extra["max_u_step_per_tick"] = round(float(du[around].max()), 3) if around.any() else None
            o.extra["max_u"] = round(umax, 3)
            o.extra["lockstep_processes"] = len(clock.members) if clock is not None else None
            o.extra["landed"] = await land(gcs, sysids)
            o.ok = (len(state["flying"]) == rig.n and rate.size > 0 and float(rate.max()) <= fastest * 1.001
                    and o.extra["weight_min_during_drop"] == 0.0 and o.extra["weight_after_return"] == 1.0
                    and o.separation_breaches == 0)
