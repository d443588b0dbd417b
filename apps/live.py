"""What the two live front-ends (``swarmgcs console``, ``swarmgcs view``) share: where the vehicles
are, the scenario that sets the swarm, the operator, and the GCS configuration built from them.

One set of arguments and one set of defaults: both front-ends take the same ``--embedded N |
--connect``, ``--model`` (default f450, the design card's vehicle), ``--scenario``,
``--speed-factor``, ``--expect``, ``--takeoff-alt``, ``--autostart``, ``--on-quit``,
``--override-preflight``, ``--seed``, ``--port-offset`` and link options, and without
``--scenario`` fly the same swarm (:data:`DEFAULT_PARAMS`, :data:`DEFAULT_ENVIRONMENT`,
:data:`DEFAULT_TUNING`). What differs is theirs: the console's keyboard and the view's WebXR
page as the default operator, the view's HTTP options, the console's log directory.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.frames import GeoPoint
from gcs.loop import GcsConfig, LinkConfig
from gcs.loop.link_options import LinkOptions, add_link_arguments, add_ticklog_arguments, link_options, ticklog_options
from gcs.loop.preflight import PreflightPolicy
from gcs.loop.runner import LoopConfig
from gcs.loop.vehicles_proc import VehicleSpec
from gcs.targets import Groups
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import DEFAULT_HOME

__all__ = ["DEFAULT_ENVIRONMENT", "DEFAULT_MODEL", "DEFAULT_PARAMS", "DEFAULT_TUNING", "QUIT_POLICIES", "BadInput",
           "LiveScenario", "add_fleet_arguments", "check_fleet_arguments", "gcs_config", "load_live_scenario",
           "make_operator_source", "operator_config", "vehicle_spec"]

DEFAULT_MODEL = "f450"
DEFAULT_PARAMS = CouzinParams(dr_o=6.0, dr_a=14.0)
DEFAULT_ENVIRONMENT = Environment(ground=True, ceiling_d_m=-60.0, min_separation_m=1.0)
DEFAULT_TUNING = Tuning(5.0, 1.0, 0.5)
QUIT_POLICIES = ("land", "hold", "none")  # gcs.console.port.QuitPolicy's values


class BadInput(ValueError):
    """Bad command-line input: the front-end prints it as one line and exits 2."""


def add_fleet_arguments(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--embedded", type=int, metavar="N", default=None,
                       help="start N simulated vehicles (swarmgcs vehicles) and attach to them")
    where.add_argument("--connect", action="store_true",
                       help="attach to vehicles already running on PX4 SITL's ports (ours or PX4's)")
    parser.add_argument("--model", choices=["f450", "point"], default=DEFAULT_MODEL,
                        help=f"embedded vehicles' model (default {DEFAULT_MODEL})")
    parser.add_argument("--scenario", type=Path, default=None,
                        help="take the swarm parameters, environment (walls, geofence), tuning and operator from "
                             "this file (or a shipped scenario's name)")
    parser.add_argument("--speed-factor", type=float, default=1.0, help="simulated time per wall-clock time")
    parser.add_argument("--expect", type=int, default=None, metavar="N",
                        help="with --connect: wait (bounded) for N vehicles before reporting ready")
    parser.add_argument("--takeoff-alt", type=float, default=10.0, help="take-off height of the lowest vehicle (m)")
    parser.add_argument("--autostart", action="store_true", help="arm, take off and start the swarm once ready")
    parser.add_argument("--on-quit", choices=QUIT_POLICIES, default="land",
                        help="what quitting does to vehicles in the air (default land)")
    parser.add_argument("--override-preflight", action="store_true",
                        help="start the swarm even when a vehicle would not fail safe (pre-flight check refused it)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default the scenario's, or 0)")
    parser.add_argument("--port-offset", type=int, default=0, help="add this to every MAVLink port (tests)")
    add_link_arguments(parser)
    add_ticklog_arguments(parser.add_argument_group("tick log"))


def _ticklog_options(args: argparse.Namespace) -> tuple[float | None, float | None]:
    try:
        return ticklog_options(args)
    except ValueError as exc:
        raise BadInput(str(exc)) from None


LOG_SIZE_FLAGS = ("tlog_segment_mb", "tlog_budget_mb", "ticklog_segment_mb", "ticklog_budget_mb")


def refuse_log_sizes(args: argparse.Namespace, why: str) -> None:
    """:class:`BadInput` naming every log-size flag given, for a front-end that writes no logs
    (``why`` says so): a size it would not apply must not be taken silently."""
    given = [f"--{name.replace('_', '-')}" for name in LOG_SIZE_FLAGS if getattr(args, name, None) is not None]
    if given:
        raise BadInput(f"{', '.join(given)}: {why}")


def _link_options(args: argparse.Namespace) -> LinkOptions:
    try:
        return link_options(args)
    except ValueError as exc:
        raise BadInput(str(exc)) from None


def check_fleet_arguments(args: argparse.Namespace) -> None:
    """Bad fleet arguments as :class:`BadInput`, before anything starts."""
    if args.embedded is None and not args.connect:
        raise BadInput("say where the vehicles are: --embedded N (start them) or --connect (attach)")
    if args.embedded is not None and not 1 <= args.embedded <= 254:
        raise BadInput(f"--embedded: expected 1..254 vehicles, got {args.embedded}")
    if not args.speed_factor > 0:
        raise BadInput(f"--speed-factor: expected a number > 0, got {args.speed_factor}")
    _link_options(args)  # bad --mav-sysid/--mav-compid, tlog sizes
    _ticklog_options(args)


@dataclass(frozen=True, eq=False)
class LiveScenario:
    params: CouzinParams
    environment: Environment
    tuning: Tuning
    operator: dict[str, Any] | None  # the scenario's [operator] table, None without a scenario
    seed: int
    groups: Groups = field(default_factory=Groups)  # the scenario's [groups] (docs/scenarios.md)
    preflight: PreflightPolicy = field(default_factory=PreflightPolicy)  # its [failsafe] table (scenarios.sitl)


def load_live_scenario(path: Path | None, seed: int | None) -> LiveScenario:
    """The swarm a live front-end flies: ``path``'s (a file or a shipped name), or the defaults."""
    if path is None:
        return LiveScenario(DEFAULT_PARAMS, DEFAULT_ENVIRONMENT, DEFAULT_TUNING, None, 0 if seed is None else seed)
    from scenarios.config import ScenarioError, load_scenario

    try:
        sc = load_scenario(path)
    except ScenarioError as exc:
        raise BadInput(str(exc)) from None
    except FileNotFoundError:
        raise BadInput(f"{path}: no such scenario file") from None
    from scenarios.sitl import failsafe_policy

    return LiveScenario(sc.couzin, sc.environment, sc.tuning, dict(sc.operator),
                        seed if seed is not None else int(sc.values.get("run.seed", 0)), sc.groups,
                        failsafe_policy(sc))


def operator_config(tokens: list[str] | None, scenario_operator: dict[str, Any] | None, *,
                    kinds: tuple[str, ...], default: str) -> dict[str, Any]:
    """The operator table from ``--operator KIND [FILE]`` (``tokens``) and the scenario's: the
    scenario's table when it names the same kind (or, without ``--operator``, any kind but none),
    else ``{"kind": KIND}``; ``replay`` takes one FILE."""
    if tokens is None:
        if scenario_operator and scenario_operator.get("kind", "none") != "none":
            return dict(scenario_operator)
        return {"kind": default}
    kind, rest = tokens[0], tokens[1:]
    if kind not in kinds:
        raise BadInput(f"--operator: expected one of {', '.join(kinds)}, got {kind!r}")
    if kind == "replay":
        if len(rest) != 1:
            raise BadInput("--operator replay: expected one FILE (a .jsonl recording)")
        return {"kind": "replay", "file": rest[0]}
    extra: dict[str, Any] = {}
    if kind == "gamepad" and rest:  # gamepad evdev [DEVICE]: a pad on this host
        if rest[0] != "evdev" or len(rest) > 2:
            raise BadInput("--operator gamepad: expected nothing (the pad in the --web page) or 'evdev [DEVICE]'")
        extra = {"input": "evdev", "device": rest[1] if len(rest) == 2 else ""}
    elif rest:
        raise BadInput(f"--operator {kind}: takes no further value, got {' '.join(rest)!r}")
    if scenario_operator and scenario_operator.get("kind") == kind:
        return {**scenario_operator, **extra}
    return {"kind": kind, **extra}


def make_operator_source(config: dict[str, Any], environment: Environment, seed: int) -> Any:
    """The ControllerSource for ``config`` (None for kind none); a source that cannot start is BadInput."""
    if config["kind"] == "none":
        return None
    from vr_input import OperatorConfigError, SourceUnavailableError, make_source

    try:
        return make_source(config, environment=environment, seed=seed)
    except (OperatorConfigError, SourceUnavailableError) as exc:
        raise BadInput(f"--operator {config['kind']}: {exc}") from None


def gcs_config(args: argparse.Namespace, seed: int, *, run_dir: Path | None = None,
               preflight: PreflightPolicy | None = None) -> GcsConfig:
    """The GCS for these arguments: loopback and the simulated vehicles' home for ``--embedded``,
    every interface and the vehicles' own origins for ``--connect``; tlogs and the tick log under
    ``run_dir`` when given."""
    embedded = args.embedded is not None
    link = LinkConfig(host="127.0.0.1" if embedded else "0.0.0.0", port_offset=args.port_offset,
                      tlog_dir=run_dir / "tlogs" if run_dir is not None else None,
                      **_link_options(args).config_kwargs())  # type: ignore[arg-type]
    reference = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m) if embedded else None
    segment_mb, budget_mb = _ticklog_options(args)
    loop = LoopConfig(log_path=run_dir / "ticks.jsonl" if run_dir is not None else None, seed=seed,
                      log_segment_mb=segment_mb, log_budget_mb=budget_mb)
    return GcsConfig(link=link, loop=loop, reference=reference, speed_factor=args.speed_factor,
                     preflight=preflight or PreflightPolicy(), override_preflight=args.override_preflight)


def vehicle_spec(args: argparse.Namespace) -> VehicleSpec | None:
    """The embedded fleet to start (None with ``--connect``)."""
    if args.embedded is None:
        return None
    return VehicleSpec(count=args.embedded, model=args.model, speed_factor=args.speed_factor,
                       port_offset=args.port_offset)
