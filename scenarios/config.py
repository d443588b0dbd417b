"""Scenario files: TOML, every key with a default, validated into a frozen ``Scenario``.

``SCHEMA`` below is the single source of truth for the keys; docs/scenarios.md lists it and
``swarmgcs run --list-keys`` prints it. Bad input raises ``ScenarioError`` whose message is one
line ``FILE: KEY: what was expected`` (the CLI prints it and exits with status 2).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.types import NOISE_ORDERS, CouzinParams, DampingOn, Environment, InfluenceSign, Tuning, Wall
from gcs.targets import Groups, TargetError

__all__ = [
    "SCHEMA",
    "Scenario",
    "ScenarioError",
    "Key",
    "load_scenario",
    "read_text_file",
    "parse_overrides",
    "scenario_from_mapping",
]

PX4_SITL_HOME = (47.397742, 8.545594, 488.0)


class ScenarioError(ValueError):
    """A scenario file or value is wrong; ``str(err)`` is the one line to show the user."""


@dataclass(frozen=True)
class Key:
    """One scenario key: its kind, default, a range check and what it means."""

    kind: str  # "float" "int" "bool" "str" "vec3" "matrix3" "walls" "optional_float" "optional_vec3"
    default: Any
    help: str
    check: Callable[[Any], bool] | None = None
    expect: str = ""  # how to describe a valid value when check fails
    choices: tuple[str, ...] = ()


def _pos(x: float) -> bool:
    return x > 0


def _nonneg(x: float) -> bool:
    return x >= 0


SCHEMA: dict[str, Key] = {
    # run
    "run.duration_s": Key("float", 60.0, "simulated duration (s)", _pos, "> 0"),
    "run.seed": Key("int", 0, "random seed (spawn, noise, scripted operators)", _nonneg, ">= 0"),
    "run.record_trajectories": Key("bool", True, "store every agent's path in trajectories.npz (N <= 512)"),
    # swarm (Couzin 2002 / seed eqs. 1-4)
    "swarm.r_r": Key("float", 1.0, "radius of the zone of repulsion (m)", _pos, "> 0"),
    "swarm.dr_o": Key("float", 2.0, "width of the zone of orientation, Δr_o (m)", _nonneg, ">= 0"),
    "swarm.dr_a": Key("float", 14.0, "width of the zone of attraction, Δr_a (m)", _nonneg, ">= 0"),
    "swarm.fov_deg": Key("float", 270.0, "field of perception (deg); the rest is the blind cone behind", lambda x: 0 < x <= 360, "in (0, 360]"),
    "swarm.turn_rate_deg_s": Key("float", 40.0, "maximum turning rate θ (deg/s)", _pos, "> 0"),
    "swarm.speed": Key("float", 3.0, "constant speed s (m/s)", _nonneg, ">= 0"),
    "swarm.noise_sd": Key("float", 0.05, "s.d. of the wrapped Gaussian angular noise (rad)", _nonneg, ">= 0"),
    "swarm.tau": Key("float", 0.1, "time step τ (s)", lambda x: 0 < x <= 1, "in (0, 1]"),
    "swarm.include_self": Key("bool", True, "the focal agent's own heading is part of the orientation sum (Couzin 2002: j = 1..n_o)"),
    "swarm.normalise_desired": Key("bool", True, "d_i as a unit vector (Couzin 2002) or the raw sums of the seed's eqs. 1-4, which grow with the neighbours and so weaken α·u in dense groups (docs/maths.md)"),
    "swarm.noise_order": Key("str", "before_turn", "angular noise on the desired direction before the turn limit (Couzin 2002) or on the heading after it", choices=NOISE_ORDERS),
    # vehicles
    "vehicles.count": Key("int", 16, "number of agents / vehicles", lambda x: 1 <= x <= 100_000, "in [1, 100000]"),
    "vehicles.model": Key("str", "f450", "vehicle model on the sitl backend", choices=("f450", "point")),
    "vehicles.spacing_m": Key("float", 5.0, "launcher grid spacing on the sitl backend (m)", _pos, "> 0"),
    # spawn
    "spawn.center_ned": Key("vec3", [0.0, 0.0, -20.0], "centre of the spawn sphere [n, e, d] (m)"),
    "spawn.density": Key("optional_float", None, "agents per m³ in the spawn sphere (default 0.03 if radius_m is unset)", _pos, "> 0"),
    "spawn.radius_m": Key("optional_float", None, "radius of the spawn sphere (m); exclusive with density", _pos, "> 0"),
    "spawn.heading_ned": Key("optional_vec3", None, "initial heading of every agent (default: random)"),
    "spawn.heading_spread_deg": Key("float", 0.0, "random spread around spawn.heading_ned (deg)", lambda x: 0 <= x <= 180, "in [0, 180]"),
    # environment
    "environment.ground": Key("bool", False, "a ground plane at ground_d_m (false: free space as in Couzin 2002)"),
    "environment.ground_d_m": Key("float", 0.0, "down coordinate of the ground (m)"),
    "environment.ground_clearance_m": Key("float", 2.0, "agents keep at least this far above ground (m)", _nonneg, ">= 0"),
    "environment.ceiling_d_m": Key("optional_float", None, "down coordinate of a ceiling (m; e.g. -60)"),
    "environment.geofence_min_ned": Key("optional_vec3", None, "geofence box lower corner [n, e, d] (m)"),
    "environment.geofence_max_ned": Key("optional_vec3", None, "geofence box upper corner [n, e, d] (m)"),
    "environment.walls": Key("walls", [], "walls across the path: tables with north_m, thickness_m, gap_east_min_m, gap_east_max_m"),
    "environment.min_separation_m": Key("float", 0.5, "closer than this to another agent is a safety event (m)", _nonneg, ">= 0"),
    "environment.wall_margin_m": Key("float", 1.0, "an obstacle is a repulsion neighbour within this margin plus R·cos β, what a full-rate turn of radius R still closes on it (m; docs/swarm.md)", _nonneg, ">= 0"),
    # influence (seed eqs. 5-7)
    "influence.alpha": Key("float", 0.0, "gain α: how much control is taken from the swarm", _nonneg, ">= 0"),
    "influence.K": Key("matrix3", [1.0, 1.0, 1.0], "stiffness K (1/m): 3-list = diagonal, or 3x3"),
    "influence.B": Key("matrix3", [0.5, 0.5, 0.5], "damping B (s/m): 3-list = diagonal, or 3x3"),
    "influence.u_max": Key("optional_float", None, "our addition, not the paper's: largest norm of α·u_i per agent (units of d_i); unset or 0: no limit (eq. 7 as printed)", _nonneg, ">= 0"),
    "influence.sign": Key("str", "restoring", "sign of eq. 7: restoring (-, default) or literal (+, as printed)", choices=("restoring", "literal")),
    "influence.stroke_m": Key("optional_float", 3.0, "our bound, not the paper's: the spring's stroke l (m); f_K = l·tanh(n·(x_i − x_c)/l); 0: linear (eq. 7 as printed); default chosen on seeds 101-110 (docs/maths.md)", _nonneg, ">= 0"),
    "influence.stroke_speed_m_s": Key("optional_float", 3.0, "our bound, not the paper's: the damper's stroke speed v_s (m/s); f_B = v_s·tanh(n·Δv/v_s); 0: linear; default: the swarm's speed", _nonneg, ">= 0"),
    "influence.damping_on": Key("str", "agent", "the damper compares each agent's velocity with the plane's (agent, eq. 7) or the swarm's mean velocity (centroid: a uniform damper)", choices=("agent", "centroid")),
    "influence.gate_repulsion": Key("bool", False, "no influence on an agent with a neighbour in its zone of repulsion (Couzin's repulsion priority kept under influence)"),
    # world reference (sitl backend: where world NED's origin is on Earth)
    "world.ref_lat_deg": Key("float", PX4_SITL_HOME[0], "latitude of the world NED origin (deg)", lambda x: -90 <= x <= 90, "in [-90, 90]"),
    "world.ref_lon_deg": Key("float", PX4_SITL_HOME[1], "longitude of the world NED origin (deg)", lambda x: -180 <= x <= 180, "in [-180, 180]"),
    "world.ref_alt_m": Key("float", PX4_SITL_HOME[2], "altitude AMSL of the world NED origin (m)"),
    # failsafe (sitl backend and console): what each vehicle does on its own, set by the GCS's
    # pre-flight check before the swarm starts (PX4 parameters; gcs/loop/preflight.py refuses to
    # start a vehicle that would not fail safe: none, warning, terminate, disarm, or > 2 s)
    "failsafe.offboard_loss_timeout_s": Key("float", 1.0, "COM_OF_LOSS_T: setpoints missing this long is offboard loss (s)", lambda x: 0 < x <= 60, "in (0, 60]"),
    "failsafe.offboard_loss_action": Key("str", "hold", "COM_OBL_RC_ACT: then hold, return, land, terminate or disarm", choices=("hold", "return", "land", "terminate", "disarm")),
    "failsafe.datalink_loss_timeout_s": Key("int", 10, "COM_DL_LOSS_T: no GCS heartbeat this long is data-link loss (s)", lambda x: 5 <= x <= 300, "in [5, 300]"),
    "failsafe.datalink_loss_action": Key("str", "hold", "NAV_DLL_ACT: then none, hold, return, land, terminate or disarm", choices=("none", "hold", "return", "land", "terminate", "disarm")),
    "failsafe.geofence_action": Key("str", "hold", "GF_ACTION: on a fence breach none, warning, hold, return, land or terminate", choices=("none", "warning", "hold", "return", "land", "terminate")),
    # operator: the kind here; each kind's own keys come from vr_input's schema
    "operator.kind": Key("str", "none", "who steers: none, or a vr_input source kind"),
}

SECTIONS = sorted({k.split(".")[0] for k in SCHEMA} | {"groups"})  # [groups]: name = [sysids] (gcs.targets)
WALL_KEYS = {"north_m": 0.0, "thickness_m": 2.0, "gap_east_min_m": -4.0, "gap_east_max_m": 4.0}


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: typed objects for the model plus the resolved flat key table."""

    name: str
    source: str  # file path, or "<mapping>"
    values: Mapping[str, Any]  # every SCHEMA key (and operator.*) resolved to its value
    couzin: CouzinParams
    environment: Environment
    tuning: Tuning
    operator: Mapping[str, Any] = field(default_factory=dict)  # {"kind": ..., **kind keys}
    groups: Groups = field(default_factory=Groups)  # [groups]: named sets of sysids for fleet actions and waves
    named: frozenset[str] = frozenset()  # the keys the file or --set gave (the rest are defaults)

    @property
    def n_agents(self) -> int:
        return int(self.values["vehicles.count"])

    @property
    def duration_s(self) -> float:
        return float(self.values["run.duration_s"])

    @property
    def seed(self) -> int:
        return int(self.values["run.seed"])

    @property
    def spawn_center_ned(self) -> np.ndarray:
        return np.array(self.values["spawn.center_ned"], dtype=float)

    @property
    def spawn_radius_m(self) -> float:
        radius = self.values["spawn.radius_m"]
        if radius is not None:
            return float(radius)
        density = self.values["spawn.density"] or 0.03
        return float((3.0 * self.n_agents / (4.0 * math.pi * density)) ** (1.0 / 3.0))

    @property
    def has_walls(self) -> bool:
        return bool(self.environment.walls)


def _fail(source: str, key: str, message: str) -> ScenarioError:
    return ScenarioError(f"{source}: {key}: {message}")


def _suggest(name: str, candidates: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _flatten(table: Mapping[str, Any], source: str) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for section, body in table.items():
        if section not in SECTIONS:
            raise _fail(source, section, f"unknown section{_suggest(section, SECTIONS)}; sections: {', '.join(SECTIONS)}")
        if not isinstance(body, Mapping):
            raise _fail(source, section, "expected a table")
        for key, value in body.items():
            flat[f"{section}.{key}"] = value
    return flat


def _as_float(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    out = float(value)
    return out if math.isfinite(out) else None


def _coerce(key: str, spec: Key, value: Any, source: str) -> Any:
    kind = spec.kind
    if kind in ("optional_float", "optional_vec3") and value is None:
        return None
    if kind in ("float", "optional_float"):
        number = _as_float(value)
        if number is None:
            raise _fail(source, key, f"expected a finite number, got {value!r}")
        if spec.check and not spec.check(number):
            raise _fail(source, key, f"expected a value {spec.expect}, got {value!r}")
        return number
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(source, key, f"expected an integer, got {value!r}")
        if spec.check and not spec.check(value):
            raise _fail(source, key, f"expected an integer {spec.expect}, got {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise _fail(source, key, f"expected true or false, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise _fail(source, key, f"expected a string, got {value!r}")
        if spec.choices and value not in spec.choices:
            raise _fail(source, key, f"expected one of {', '.join(spec.choices)}, got {value!r}{_suggest(value, spec.choices)}")
        return value
    if kind in ("vec3", "optional_vec3"):
        if not isinstance(value, (list, tuple)) or len(value) != 3 or any(_as_float(v) is None for v in value):
            raise _fail(source, key, f"expected a list of 3 finite numbers [n, e, d], got {value!r}")
        return [float(v) for v in value]
    if kind == "matrix3":
        if _as_float(value) is not None:
            return [float(value)] * 3
        if isinstance(value, (list, tuple)) and len(value) == 3 and all(_as_float(v) is not None for v in value):
            return [float(v) for v in value]
        if (
            isinstance(value, (list, tuple))
            and len(value) == 3
            and all(isinstance(r, (list, tuple)) and len(r) == 3 and all(_as_float(v) is not None for v in r) for r in value)
        ):
            return [[float(v) for v in r] for r in value]
        raise _fail(source, key, f"expected a number, a 3-list (diagonal) or a 3x3 list of finite numbers, got {value!r}")
    if kind == "walls":
        if not isinstance(value, (list, tuple)):
            raise _fail(source, key, "expected a list of tables ([[environment.walls]])")
        walls = []
        for index, wall in enumerate(value):
            where = f"{key}[{index}]"
            if not isinstance(wall, Mapping):
                raise _fail(source, where, "expected a table")
            for wkey in wall:
                if wkey not in WALL_KEYS:
                    raise _fail(source, f"{where}.{wkey}", f"unknown key{_suggest(wkey, list(WALL_KEYS))}; keys: {', '.join(WALL_KEYS)}")
            resolved = {}
            for wkey, default in WALL_KEYS.items():
                number = _as_float(wall.get(wkey, default))
                if number is None:
                    raise _fail(source, f"{where}.{wkey}", f"expected a finite number, got {wall.get(wkey)!r}")
                resolved[wkey] = number
            if "north_m" not in wall:
                raise _fail(source, f"{where}.north_m", "required: where the wall stands (m north of the origin)")
            if resolved["thickness_m"] <= 0:
                raise _fail(source, f"{where}.thickness_m", f"expected a value > 0, got {resolved['thickness_m']!r}")
            if resolved["gap_east_max_m"] <= resolved["gap_east_min_m"]:
                raise _fail(source, f"{where}.gap_east_max_m", "expected a value greater than gap_east_min_m")
            walls.append(resolved)
        return walls
    raise AssertionError(f"unknown key kind {kind}")  # a SCHEMA bug, not user input


def _resolve_operator(flat: dict[str, Any], source: str) -> dict[str, Any]:
    """The ``[operator]`` table, checked against vr_input's kinds (which own its keys)."""
    kind = flat.get("operator.kind", "none")
    config = {k.removeprefix("operator."): v for k, v in flat.items() if k.startswith("operator.")}
    if kind == "none" and set(config) <= {"kind"}:
        return {"kind": "none"}  # no operator: vr_input need not even be imported
    from vr_input.base import OPERATOR_KINDS, OperatorConfigError, validate_operator

    if not isinstance(kind, str) or kind not in OPERATOR_KINDS:
        raise _fail(source, "operator.kind",
                    f"expected one of {', '.join(OPERATOR_KINDS)}, got {kind!r}{_suggest(str(kind), list(OPERATOR_KINDS))}")
    allowed = list(OPERATOR_KINDS[kind].keys)
    for sub in config:
        if sub != "kind" and sub not in allowed:
            raise _fail(source, f"operator.{sub}",
                        f"not a key of operator kind {kind!r}{_suggest(sub, allowed)}; its keys: {', '.join(allowed) or 'none'}")
    try:
        return validate_operator(config)
    except OperatorConfigError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def scenario_from_mapping(table: Mapping[str, Any], *, source: str = "<mapping>", name: str = "scenario",
                          overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Validate a parsed TOML table (plus dotted-key overrides) into a ``Scenario``."""
    flat = _flatten(table, source)
    origin = dict.fromkeys(flat, source)  # key -> where its value came from, for error messages
    for key, value in (overrides or {}).items():
        section = key.split(".")[0]
        if section not in SECTIONS or "." not in key:
            raise _fail("--set", key, f"unknown key{_suggest(key, list(SCHEMA))}")
        flat[key] = value
        origin[key] = "--set"
    values: dict[str, Any] = {}
    for key, value in flat.items():
        if key.startswith(("operator.", "groups.")):
            continue
        if key not in SCHEMA:
            raise _fail(origin[key], key, f"unknown key{_suggest(key, list(SCHEMA))}")
        values[key] = _coerce(key, SCHEMA[key], value, origin[key])
    for key, spec in SCHEMA.items():
        if key not in values and not key.startswith("operator."):
            values[key] = spec.default
    groups = _resolve_groups(flat, origin)
    if values["spawn.density"] is not None and values["spawn.radius_m"] is not None:
        raise _fail(source, "spawn.radius_m", "set either spawn.density or spawn.radius_m, not both")
    operator = _resolve_operator(flat, source)
    values.update({f"operator.{k}": v for k, v in operator.items()})

    try:
        couzin = CouzinParams(
            r_r=values["swarm.r_r"], dr_o=values["swarm.dr_o"], dr_a=values["swarm.dr_a"],
            fov_deg=values["swarm.fov_deg"], turn_rate_deg_s=values["swarm.turn_rate_deg_s"],
            speed_m_s=values["swarm.speed"], noise_sd_rad=values["swarm.noise_sd"], tau_s=values["swarm.tau"],
            include_self_in_orientation=values["swarm.include_self"],
            normalise_desired=values["swarm.normalise_desired"], noise_order=values["swarm.noise_order"],
        )
    except ValueError as exc:
        raise _fail(source, "swarm", str(exc)) from exc
    gf_min, gf_max = values["environment.geofence_min_ned"], values["environment.geofence_max_ned"]
    if (gf_min is None) != (gf_max is None):
        raise _fail(source, "environment.geofence_max_ned", "a geofence needs both geofence_min_ned and geofence_max_ned")
    if gf_min is not None and not all(hi > lo for lo, hi in zip(gf_min, gf_max)):
        raise _fail(source, "environment.geofence_max_ned", "expected every component greater than geofence_min_ned")
    ceiling = values["environment.ceiling_d_m"]
    if ceiling is not None and values["environment.ground"] and ceiling >= values["environment.ground_d_m"]:
        raise _fail(source, "environment.ceiling_d_m", "expected the ceiling above the ground (a smaller down value)")
    environment = Environment(
        ground=values["environment.ground"], ground_d_m=values["environment.ground_d_m"],
        ground_clearance_m=values["environment.ground_clearance_m"], ceiling_d_m=ceiling,
        geofence_min_ned=None if gf_min is None else np.array(gf_min),
        geofence_max_ned=None if gf_max is None else np.array(gf_max),
        walls=tuple(Wall(**w) for w in values["environment.walls"]),
        min_separation_m=values["environment.min_separation_m"],
        wall_margin_m=values["environment.wall_margin_m"],
    )
    tuning = Tuning(alpha=values["influence.alpha"], K=values["influence.K"], B=values["influence.B"],
                    sign=InfluenceSign(values["influence.sign"]), u_max=values["influence.u_max"] or None,
                    stroke_m=values["influence.stroke_m"], stroke_speed_m_s=values["influence.stroke_speed_m_s"],
                    damping_on=DampingOn(values["influence.damping_on"]), gate_repulsion=values["influence.gate_repulsion"])
    return Scenario(name=name, source=source, values=values, couzin=couzin, environment=environment,
                    tuning=tuning, operator=operator, groups=groups, named=frozenset(flat))


def _resolve_groups(flat: Mapping[str, Any], origin: Mapping[str, str]) -> Groups:
    """The ``[groups]`` table (name = [sysids] or "1-4,7"), in file order; one line on a bad entry."""
    table = {k.removeprefix("groups."): v for k, v in flat.items() if k.startswith("groups.")}
    if not table:
        return Groups()
    first = next(k for k in flat if k.startswith("groups."))
    try:
        return Groups.from_table(table, where=f"{origin[first]}: groups")
    except TargetError as exc:
        raise ScenarioError(str(exc)) from None


def parse_overrides(pairs: Sequence[str]) -> dict[str, Any]:
    """``["swarm.dr_o=2", "operator.kind=pulse"]`` -> dotted keys with TOML values.

    A value that is not valid TOML is taken as a bare string (so ``operator.kind=pulse`` works).
    """
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set: {pair!r}: expected KEY=VALUE, e.g. swarm.dr_o=2")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        out[key] = value
    return out


def read_text_file(path: Path, context: str = "") -> str:
    """A text file's contents, or a one-line ``ScenarioError`` naming it (missing, unreadable,
    a directory, not UTF-8, or a name the OS cannot take)."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found{context}") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a file{context}") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}{context}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start}){context}") from None
    except ValueError as exc:  # e.g. a NUL in the name
        raise ScenarioError(f"{ascii(str(path))}: not a usable file name ({exc}){context}") from None


def _read_table(path: Path, chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """Parse ``path``; if it has a top-level ``extends = "base.toml"``, merge it over its base.

    Merging is per section and key: the file's keys replace the base's (lists such as
    ``environment.walls`` are replaced whole). An ``[operator]`` table that names a ``kind``
    replaces the base's operator table whole, since each kind has its own keys.
    """
    text = read_text_file(path, f" (extended by {chain[-1]})" if chain else "")
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    base_name = table.pop("extends", None)
    if base_name is None:
        return table
    if not isinstance(base_name, str) or not base_name.strip() or "\0" in base_name:
        raise _fail(str(path), "extends", f"expected the name of a scenario file, got {base_name!r}")
    base_path = (path.parent / base_name).resolve()
    if base_path in chain or base_path == path.resolve():
        raise _fail(str(path), "extends", f"{base_name!r} extends itself (a cycle)")
    merged = _read_table(base_path, (*chain, path.resolve()))
    for section, body in table.items():
        if not isinstance(body, Mapping) or not isinstance(merged.get(section), Mapping):
            merged[section] = body
        elif section == "operator" and "kind" in body:
            merged[section] = dict(body)
        else:
            merged[section] = {**merged[section], **body}
    return merged


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file; raises ``ScenarioError`` with one line on bad input."""
    from scenarios.catalog import resolve_scenario

    try:
        p = resolve_scenario(path)  # a path, or the name of a shipped scenario ("canyon")
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    table = _read_table(p)
    return scenario_from_mapping(table, source=str(p), name=p.stem, overrides=overrides)
