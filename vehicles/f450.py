"""JSBSim's bundled F450 quadrotor as a batch backend.

Each vehicle is one ``jsbsim.FGFDMExec`` at the physics rate (250 Hz by default). The attitude
P loop, the body-rate PIDs and the quad-X mixer run *inside* JSBSim, as an FCS system of ours
(``jsbsim/swarmgcs_fcs.xml``) evaluated in C++ every physics step; Python only writes the
attitude/thrust setpoints once per outer-loop period and reads the state back. The bundled
airframe files (metrics, mass, gear, propulsion, effectors, aerodynamics, engines) are used as
shipped: a private aircraft directory links them in beside our top-level file and FCS.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import math
import os
import shutil
import sys
import tempfile
from importlib.resources import files
from pathlib import Path

import numpy as np

from vehicles.backend import Backend, MotorState

OUR_XML = files("vehicles").joinpath("jsbsim")  # package data: our airframe and FCS files
FT = 0.3048
MODEL = "F450_swarmgcs"
BUNDLED_FILES = ("Metrics.xml", "Mass.xml", "Gear.xml", "Propulsion.xml", "Effectors.xml", "Aero.xml")
THRUST_SCALE = 0.33   # fcs/swarm/thrust-scale: esc = sqrt(THRUST_SCALE * thrust_sp)
IDLE_THRUST = 0.1     # thrust_sp armed on the ground (props turning slowly)
_ROOT: Path | None = None
FLY, IDLE = int(MotorState.FLY), int(MotorState.IDLE)


def _jsbsim_root() -> Path:
    """A private JSBSim root: aircraft/F450_swarmgcs with our files plus the bundled airframe."""
    global _ROOT
    if _ROOT is not None:
        return _ROOT
    import jsbsim

    bundled = Path(jsbsim.get_default_root_dir())
    root = Path(tempfile.mkdtemp(prefix="swarmgcs-jsbsim-"))
    atexit.register(shutil.rmtree, root, True)
    ac = root / "aircraft" / MODEL
    ac.mkdir(parents=True)
    for name in BUNDLED_FILES:
        os.symlink(bundled / "aircraft" / "F450" / name, ac / name)
    for name in (f"{MODEL}.xml", "swarmgcs_fcs.xml"):
        (ac / name).write_bytes(OUR_XML.joinpath(name).read_bytes())
    os.symlink(bundled / "engine", root / "engine")
    os.symlink(bundled / "systems", root / "systems")
    _ROOT = root
    return root


@contextlib.contextmanager
def _quiet_stdout():
    """JSBSim's Python module prints its banner and load messages through ``sys.stdout`` (and
    the C++ side may write to fd 1); keep both off our stdout, where the launcher's ready line
    goes."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class F450Backend(Backend):
    name = "f450"
    nominal_hover_thrust = 0.5   # measured: see docs/vehicles.md

    def __init__(self, origins: list[tuple[float, float, float]], physics_hz: float = 250.0) -> None:
        import jsbsim

        super().__init__(len(origins))
        root = _jsbsim_root()
        self.physics_dt = 1.0 / physics_hz
        self.fdms = []
        self._in = []     # per vehicle: property nodes for inputs
        self._out = []    # per vehicle: property nodes for outputs
        self._ground_z = np.zeros(self.n)
        self._raw = np.zeros((self.n, 14))
        for lat, lon, alt in origins:
            with _quiet_stdout():
                fdm = jsbsim.FGFDMExec(str(root), None)
                fdm.set_debug_level(0)
                fdm.set_engine_path("engine")
                fdm.set_systems_path("systems")
                loaded = fdm.load_model(MODEL)
            if not loaded:
                raise RuntimeError("JSBSim could not load the F450 model")
            fdm.set_dt(self.physics_dt)
            fdm["ic/terrain-elevation-ft"] = alt / FT
            fdm["ic/lat-geod-deg"] = lat
            fdm["ic/long-gc-deg"] = lon
            fdm["ic/h-agl-ft"] = 0.05 / FT
            fdm["ic/psi-true-deg"] = 0.0
            fdm["ic/u-fps"] = 0.0
            with _quiet_stdout():
                fdm.run_ic()
            for k in range(4):
                fdm[f"propulsion/engine[{k}]/set-running"] = 1
            pm = fdm.get_property_manager()
            node = lambda name: pm.get_node(name, False)  # noqa: E731
            self._in.append(tuple(node("fcs/swarm/" + p) for p in (
                "roll-sp-rad", "pitch-sp-rad", "yaw-sp-rad", "thrust-sp", "armed", "int-trigger")))
            self._out.append(tuple(node(p) for p in (
                "position/lat-geod-deg", "position/long-gc-deg", "position/h-sl-meters",
                "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
                "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
                "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
                "position/h-agl-ft", "fcs/swarm/collective")))
            self.fdms.append(fdm)
        # settle on the gear, then take the boot point as the EKF origin
        for fdm in self.fdms:
            for _ in range(int(1.0 / self.physics_dt)):
                fdm.run()
        self._read()
        s = self.state
        s.origin_lat_deg[:] = s.lat_deg
        s.origin_lon_deg[:] = s.lon_deg
        s.origin_alt_m[:] = s.alt_amsl_m
        self._ground_z[:] = s.agl_m
        self._read()

    def _read(self) -> None:
        s = self.state
        raw = self._raw
        for i, out in enumerate(self._out):
            raw[i] = [n.get_double_value() for n in out]
        s.lat_deg[:], s.lon_deg[:], s.alt_amsl_m[:] = raw[:, 0], raw[:, 1], raw[:, 2]
        s.vel_ned[:] = raw[:, 3:6] * FT
        s.att_rad[:] = raw[:, 6:9]
        s.att_rad[:, 2] = np.where(raw[:, 8] > math.pi, raw[:, 8] - 2 * math.pi, raw[:, 8])
        s.rates_rad_s[:] = raw[:, 9:12]
        s.thrust[:] = raw[:, 13] ** 2 / THRUST_SCALE
        lat0 = np.radians(s.origin_lat_deg)
        s.pos_ned[:, 0] = np.radians(s.lat_deg - s.origin_lat_deg) * 6_378_137.0
        s.pos_ned[:, 1] = np.radians(s.lon_deg - s.origin_lon_deg) * 6_378_137.0 * np.cos(lat0)
        s.pos_ned[:, 2] = s.origin_alt_m - s.alt_amsl_m
        s.agl_m[:] = raw[:, 12] * FT - self._ground_z

    def step(self, dt_s, roll_sp, pitch_sp, yaw_sp, thrust_sp, motor) -> None:
        steps = max(1, int(round(dt_s / self.physics_dt)))
        for i, fdm in enumerate(self.fdms):
            roll_n, pitch_n, yaw_n, thr_n, armed_n, trig_n = self._in[i]
            m = motor[i]
            if m == FLY:
                roll_n.set_double_value(float(roll_sp[i]))
                pitch_n.set_double_value(float(pitch_sp[i]))
                yaw_n.set_double_value(float(yaw_sp[i]))
                thr_n.set_double_value(float(thrust_sp[i]))
                armed_n.set_double_value(1.0)
                trig_n.set_double_value(0.0)
            else:
                roll_n.set_double_value(0.0)
                pitch_n.set_double_value(0.0)
                yaw_n.set_double_value(float(self.state.att_rad[i, 2]))
                thr_n.set_double_value(IDLE_THRUST if m == IDLE else 0.0)
                armed_n.set_double_value(1.0 if m == IDLE else 0.0)
                trig_n.set_double_value(-1.0)
            run = fdm.run
            for _ in range(steps):
                run()
        self._read()
