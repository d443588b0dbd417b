"""The offboard stream: the latest world-frame velocity + yaw setpoint of every streaming vehicle,
turned into its local frame and re-sent by the link's own timer at ``offboard_rate_hz`` (as
MAVSDK's offboard plugin does), so that a slow tick never starves PX4's offboard watchdog."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from gcs.link.codec import encode_setpoints_v2, mavlink
from gcs.link.core import LinkCore, tlog_time_us
from gcs.link.enums import VELOCITY_YAW_TYPEMASK, MavComponent, MavFrame
from gcs.link.fleet import VehicleRecord

__all__ = ["Offboard"]


class Offboard:
    def __init__(self, core: LinkCore) -> None:
        self._core = core
        self.setpoints_sent = 0
        self.ticks = 0
        self.late = 0
        self.send_hook: Callable[[int, float], None] | None = None  # (sysid, perf_counter) per setpoint

    def start_stream(self, sysid: int) -> bool:
        """Begin streaming setpoints to ``sysid`` (zero velocity, current heading until the loop
        sets one). Returns False for unknown or duplicate vehicles."""
        core = self._core
        rec, _ = core.commandable(sysid)
        if rec is None:
            return False
        if not rec.streaming:
            rec.streaming = True
            rec.stream_started_s = core.clock.now()
            rec.setpoint_vel_ned = (0.0, 0.0, 0.0)
            yaw = float(rec.attitude_rpy_rad[2])
            rec.setpoint_yaw_rad = yaw if math.isfinite(yaw) else 0.0
            rec.setpoint_set_s = core.clock.now()
        return True

    def stop_stream(self, sysid: int) -> None:
        rec = self._core.vehicles.get(sysid)
        if rec is not None:
            rec.streaming = False

    def streaming_for_s(self, sysid: int) -> float:
        rec = self._core.vehicles.get(sysid)
        if rec is None or not rec.streaming:
            return 0.0
        return self._core.clock.now() - rec.stream_started_s

    def set_velocity_setpoints(self, sysids: Sequence[int], vel_ned: np.ndarray, yaw_rad: np.ndarray, *,
                               send_now: bool = False) -> None:
        """Latest world-frame velocity (m/s) and yaw (rad) for streaming vehicles. With
        ``send_now`` they also go out at once (the timer then skips them this period)."""
        now = self._core.clock.now()
        vehicles = self._core.vehicles
        vel = np.asarray(vel_ned, dtype=float).reshape(-1, 3)
        yaw = np.asarray(yaw_rad, dtype=float).reshape(-1)
        vel_rows = vel.tolist()
        yaw_list = yaw.tolist()
        batch: list[VehicleRecord] = []
        rows: list[int] = []
        for k, sysid in enumerate(sysids):
            rec = vehicles.get(int(sysid))
            if rec is None or not rec.streaming:
                continue
            vx, vy, vz = vel_rows[k]
            rec.setpoint_vel_ned = (vx, vy, vz)
            rec.setpoint_yaw_rad = yaw_list[k]
            rec.setpoint_set_s = now
            batch.append(rec)
            rows.append(k)
        if send_now:
            self._send(batch, vel[rows], yaw[rows], now)

    def send_setpoints(self, recs: list[VehicleRecord], now: float) -> None:
        """Send the latest setpoint of each record."""
        self._send(recs, np.array([r.setpoint_vel_ned for r in recs], dtype=float).reshape(-1, 3),
                   np.array([r.setpoint_yaw_rad for r in recs], dtype=float), now)

    def _send(self, recs: list[VehicleRecord], vel_ned: np.ndarray, yaw_rad: np.ndarray, now: float) -> None:
        """Send these world-frame setpoints (rows as ``recs``, which hold the same values): one by
        one through pymavlink, or for larger unsigned batches through the vectorised encoder
        (byte-identical frames), turned into each vehicle's local frame with the link's table."""
        core = self._core
        cfg = core.config
        if cfg.signing is not None or len(recs) < 8:
            for rec in recs:
                self._send_one(rec, now)
            return
        lost_after = cfg.lost_after_s
        peers = [rec.primary_peer or rec.primary(now, lost_after) for rec in recs]
        keep = [k for k, (r, p) in enumerate(zip(recs, peers, strict=True)) if p is not None and not r.duplicate]
        if len(keep) != len(recs):
            recs = [recs[k] for k in keep]
            peers = [peers[k] for k in keep]
            vel_ned, yaw_rad = vel_ned[keep], yaw_rad[keep]
        if not recs:
            return
        table = core.table
        sysids = np.array([r.sysid for r in recs], dtype=np.intp)
        vel_local = np.einsum("nji,nj->ni", table.rot[sysids], vel_ned)  # R^T v
        yaw = yaw_rad + table.yaw_offset[sysids]
        yaw = np.where(np.isfinite(yaw), yaw, 0.0)
        codecs = [p.codec for p in peers]
        seqs = np.array([c.seq for c in codecs], dtype=np.int64)  # type: ignore[attr-defined]
        frames = encode_setpoints_v2(seqs, cfg.system_id, cfg.component_id, int(now * 1000), sysids, vel_local,
                                     yaw, int(VELOCITY_YAW_TYPEMASK), int(MavFrame.LOCAL_NED))
        t_us = tlog_time_us(now)
        hook = self.send_hook
        tlog = core.tlog
        for rec, peer, codec, frame in zip(recs, peers, codecs, frames, strict=True):
            codec.advance_seq()  # type: ignore[attr-defined]
            peer.endpoint.sendto(frame, peer.addr)
            if tlog is not None:
                tlog.write(rec.sysid, t_us, frame)
            rec.setpoint_sent_s = now
            rec.setpoints_sent += 1
            if hook is not None:
                hook(rec.sysid, time.perf_counter())
        self.setpoints_sent += len(recs)
        core.tx_messages += len(recs)

    def _send_one(self, rec: VehicleRecord, now: float) -> None:
        if rec.duplicate:
            return
        # world -> local: v_local = R^T v_world (R maps local to world), with plain floats
        wx, wy, wz = rec.setpoint_vel_ned
        r = rec.rot_flat
        vx = r[0] * wx + r[3] * wy + r[6] * wz
        vy = r[1] * wx + r[4] * wy + r[7] * wz
        vz = r[2] * wx + r[5] * wy + r[8] * wz
        yaw = rec.setpoint_yaw_rad + rec.yaw_offset_rad
        msg = mavlink.MAVLink_set_position_target_local_ned_message(
            int(now * 1000) & 0xFFFFFFFF, rec.sysid, MavComponent.AUTOPILOT1, MavFrame.LOCAL_NED,
            VELOCITY_YAW_TYPEMASK, 0.0, 0.0, 0.0, vx, vy, vz, 0.0, 0.0, 0.0,
            yaw if math.isfinite(yaw) else 0.0, 0.0)
        if self._core.send(rec, msg):
            rec.setpoint_sent_s = now
            rec.setpoints_sent += 1
            self.setpoints_sent += 1
            if self.send_hook is not None:
                self.send_hook(rec.sysid, time.perf_counter())

    async def run_timer(self) -> None:
        """Re-send each streaming vehicle's latest setpoint when it falls due.

        A vehicle the loop itself is feeding (its last send was the loop's, ``send_now``) falls
        due ``period + grain/2`` after that send, at that exact instant: the loop's next send,
        even a few milliseconds late, replaces the timer's instead of adding to it, and a loop
        that stops leaves a gap of 1.125 periods. A vehicle the timer feeds falls due
        ``period - grain/2`` after its last send, on the timer's grain (a quarter period), which
        holds it at ``offboard_rate_hz``. The timer sleeps until the next instant anything can
        fall due (at most one period: a stream started meanwhile waits that long for its first
        re-send), instead of waking every grain to find nothing to do.
        """
        core = self._core
        clock = core.clock
        period = 1.0 / core.config.offboard_rate_hz
        grain = period / 4.0
        due_free = period - grain / 2.0
        due_fed = period + grain / 2.0
        eps = 1e-9 * period  # a sleep that ends a hair early must not spin
        grid = clock.now()  # the grain points: grid + k * grain
        target = grid
        while core.running:
            now = clock.now()
            self.ticks += 1
            if now - target > grain:  # woke more than a grain late (a starved process)
                self.late += 1
            due: list[VehicleRecord] = []
            wake_fed = math.inf  # the earliest instant a fed vehicle falls due
            wake_free = math.inf  # ... and a timer-fed one
            for rec in list(core.vehicles.values()):
                if not rec.streaming:
                    continue
                sent = rec.setpoint_sent_s
                if sent == rec.setpoint_set_s and now - sent < due_fed - eps:
                    wake_fed = min(wake_fed, sent + due_fed)
                elif now - sent >= due_free - eps:
                    due.append(rec)
                else:
                    wake_free = min(wake_free, sent + due_free)
            if due:
                self.send_setpoints(due, now)
                wake_free = min(wake_free, now + due_free)
            after = clock.now()
            if grid <= after:  # the next grain point after now (never a burst to catch up)
                grid += grain * (math.floor((after - grid) / grain) + 1)
            limit = min(wake_free, after + period)
            while grid < limit - eps:  # skip the grain points at which nothing falls due
                grid += grain
            target = min(grid, wake_fed)
            await clock.sleep_until(target)
