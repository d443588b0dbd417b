"""``swarmgcs reproduce --out DIR``: the paper's experiments, their figures and a claims table.

Runs, on the chosen backend:

- Fig. 4: ``pulse.toml`` — pulses against the centroid along the pulse axis;
- Fig. 5: ``canyon.toml`` at α = 0 and α = 5, side by side, plus the traverse rate over seeds;
- Fig. 6: ``milling_guided.toml`` — influence against centroid motion;
- Fig. 7: ``milling.toml`` beside ``milling_guided.toml`` — the swarm's average yaw.

and writes ``DIR/claims.md``: each claim of the paper with what we measured.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from gcs.extras import require
from gcs.resources import data_path

SCENARIOS = data_path("scenarios")  # the shipped scenario files (package data)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="where runs, figures and claims.md go")
    parser.add_argument("--backend", choices=("kinematic", "sitl"), default="kinematic")
    parser.add_argument("--seeds", type=int, default=10, help="seeds for the canyon traverse rate")
    parser.add_argument("--speed-factor", type=float, default=1.0, help="sitl backend: simulated time speed-up")
    parser.add_argument("--port-offset", type=int, default=0, help="sitl backend: add this to every port (beside other SITL runs)")
    parser.add_argument("--model", choices=("f450", "point"), help="sitl backend: the vehicle model (default: the scenarios')")
    parser.add_argument("--claims-only", action="store_true",
                        help="run nothing: rebuild claims.md (and figures) from the runs already in --out")
    parser.add_argument("--figures", type=Path, help="also copy the figures (PNG) here, e.g. docs/figures")


def _run(name: str, out: Path, backend: str, overrides: dict[str, Any], speed_factor: float,
         port_offset: int = 0) -> dict[str, Any]:
    from scenarios.cli_run import execute

    options = None
    if backend == "sitl" and port_offset:
        from gcs.loop.sitl_backend import SitlOptions

        options = SitlOptions(port_offset=port_offset)
    return execute(SCENARIOS / f"{name}.toml", backend=backend, out_dir=out, overrides=overrides,
                   speed_factor=speed_factor, quiet=True, sitl_options=options)


def _pulse_response(run_dir: Path, axis_col: int, times: list[float], widths: list[float], amps: list[float]) -> list[tuple[float, float]]:
    data = np.genfromtxt(run_dir / "timeseries.csv", delimiter=",", names=True)
    t = data["t"]
    centroid = data[("centroid_n", "centroid_e", "centroid_d")[axis_col]]
    out = []
    for start, width, amp in zip(times, widths * len(times) if len(widths) == 1 else widths, amps * len(times) if len(amps) == 1 else amps):
        i0, i1 = np.searchsorted(t, start), min(np.searchsorted(t, start + width), len(t) - 1)
        out.append((amp, float(centroid[i1] - centroid[i0])))
    return out


def _num(value: Any, unit: str = "", fmt: str = ".1f") -> str:
    return "—" if value is None else f"{value:{fmt}}{unit}"


def _yaw_spread(run_dir: Path) -> tuple[float, float]:
    """(mean, sd) over time of the swarm's average-yaw rate of change (deg/s) from trajectories."""
    from scenarios.plots import swarm_yaw_deg

    traj = np.load(run_dir / "trajectories.npz")
    yaw = np.unwrap(np.radians(swarm_yaw_deg(traj["heading_ned"])))
    rate = np.degrees(np.diff(yaw) / np.diff(traj["t"]))
    return float(np.mean(np.abs(rate))), float(np.std(rate))


def run(args: argparse.Namespace) -> int:
    require("matplotlib")  # the figures are the point: say so before an hour of runs
    try:
        return _reproduce(args)
    except RuntimeError as exc:
        from gcs.loop.sitl_backend import SitlBringUpError  # only the sitl backend raises it

        if not isinstance(exc, SitlBringUpError):
            raise
        print(f"swarmgcs reproduce: the fleet could not be brought up: {exc}", file=sys.stderr)
        return 1


def _reproduce(args: argparse.Namespace) -> int:
    from scenarios.plots import plot_compare

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    be, sf, po = args.backend, args.speed_factor, args.port_offset
    base: dict[str, Any] = {"vehicles.model": args.model} if args.model else {}
    print(f"reproduce: backend {be}, results in {out}/", flush=True)

    def metrics_of(name: str) -> dict[str, Any]:
        return json.loads((out / name / "metrics.json").read_text())

    if not args.claims_only:
        _run("pulse", out / "pulse", be, base, sf, po)
        _run("pulse", out / "pulse_alpha0", be, {**base, "influence.alpha": 0.0}, sf, po)
        _run("canyon", out / "canyon_alpha0", be, {**base, "influence.alpha": 0.0}, sf, po)
        _run("canyon", out / "canyon_alpha5", be, base, sf, po)
        _run("milling", out / "milling", be, base, sf, po)
        _run("milling_guided", out / "milling_guided", be, base, sf, po)
        rates: dict[float, list[tuple[bool, Any]]] = {}
        for alpha in (0.0, 5.0):
            passed = []
            for seed in range(1, args.seeds + 1):
                if be == "kinematic":
                    from scenarios.config import load_scenario
                    from scenarios.kinematic import run_kinematic

                    m = run_kinematic(load_scenario(SCENARIOS / "canyon.toml",
                                                    {"influence.alpha": alpha, "run.seed": seed})).metrics
                else:
                    m = _run("canyon", out / f"canyon_a{alpha:g}_s{seed}", be,
                             {**base, "influence.alpha": alpha, "run.seed": seed}, sf, po)
                passed.append((bool(m["traversed"]), m.get("traverse_time_s")))
            rates[alpha] = passed
        (out / "rates.json").write_text(json.dumps({str(k): v for k, v in rates.items()}))
    rates = {float(k): [tuple(r) for r in v] for k, v in json.loads((out / "rates.json").read_text()).items()}
    pulse, canyon_auto, canyon = metrics_of("pulse"), metrics_of("canyon_alpha0"), metrics_of("canyon_alpha5")
    mill, mill_guided = metrics_of("milling"), metrics_of("milling_guided")
    plot_compare(out / "canyon_alpha0", out / "canyon_alpha5", out / "fig5")
    plot_compare(out / "milling", out / "milling_guided", out / "fig7")

    from scenarios.config import load_scenario

    op = load_scenario(SCENARIOS / "pulse.toml").operator
    col = {"north": 0, "south": 0, "east": 1, "west": 1, "down": 2, "up": 2}[op["axis"]]
    resp = _pulse_response(out / "pulse", col, op["times_s"], op["widths_s"], op["amplitudes_m"])
    resp0 = _pulse_response(out / "pulse_alpha0", col, op["times_s"], op["widths_s"], op["amplitudes_m"])
    yaw_auto, yaw_guided = _yaw_spread(out / "milling"), _yaw_spread(out / "milling_guided")

    def frac(rows: list[tuple[bool, Any]]) -> str:
        ok = [t for p, t in rows if p]
        mean_t = f" (mean traverse time {np.mean(ok):.1f} s)" if ok else ""
        return f"{len(ok)}/{len(rows)} seeds{mean_t}"

    lines = [
        f"# Claims, measured ({be} backend)",
        "",
        "| claim (paper) | measured here |",
        "|---|---|",
        f"| Fig. 5a: autonomous swarm (α = 0) does not traverse the canyon | traversed in {frac(rates[0.0])}; seed 1: {_num(canyon_auto.get('agents_passed_fraction'), fmt='.0%')} of agents through |",
        f"| Fig. 5b: with α = 5, B = 0.5 I, K = I the guided swarm traverses | traversed in {frac(rates[5.0])}; seed 1 at {_num(canyon['traverse_time_s'], ' s')}, {canyon['agents_breached_wall']} wall breaches, {canyon['n_groups_final']} group(s) at the end |",
        "| Fig. 4: a pulse along one axis moves the centroid along that axis, in its direction | "
        + "; ".join(f"pulse {a:+g} m: centroid {d:+.1f} m" for a, d in resp)
        + " (α = 0: " + ", ".join(f"{d:+.1f} m" for _, d in resp0) + ") |",
        f"| influence without destroying the swarm (milling retained) | milling_guided: m_group before {_num(mill_guided.get('m_group_before'), fmt='.2f')}, during {_num(mill_guided.get('m_group_during'), fmt='.2f')}, after {_num(mill_guided.get('m_group_after'), fmt='.2f')} (autonomous mean {_num(mill.get('m_group_mean'), fmt='.2f')}); groups at the end: {mill_guided['n_groups_final']} |",
        f"| pulse.toml's stronger pulses | m_group before {_num(pulse.get('m_group_before'), fmt='.2f')}, after {_num(pulse.get('m_group_after'), fmt='.2f')}; groups at the end: {pulse['n_groups_final']} |",
        f"| Fig. 7: average yaw departs from its milling pattern under influence | mean absolute rate of the average yaw {yaw_auto[0]:.1f} deg/s autonomous vs {yaw_guided[0]:.1f} deg/s guided (s.d. {yaw_auto[1]:.1f} vs {yaw_guided[1]:.1f}) |",
    ]
    if be == "kinematic":
        lines.append("| Fig. 7: roll and pitch nearly identical | needs vehicle attitude: run with `--backend sitl` |")
    else:
        def att(m: dict[str, Any], axis: str) -> str:
            return f"{_num(m.get(f'{axis}_mean_deg'), '°')} ± {_num(m.get(f'{axis}_sd_deg'), '°')}"

        lines.append(
            "| Fig. 7: yaw departs under influence while roll and pitch stay alike (ATTITUDE telemetry) | "
            f"autonomous mill: roll {att(mill, 'roll')}, pitch {att(mill, 'pitch')}, yaw s.d. {_num(mill.get('yaw_sd_deg'), '°')}; "
            f"guided: roll {att(mill_guided, 'roll')}, pitch {att(mill_guided, 'pitch')}, yaw s.d. {_num(mill_guided.get('yaw_sd_deg'), '°')} |")
    (out / "claims.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (out / "claims.json").write_text(json.dumps({"canyon_rates": {str(k): v for k, v in rates.items()},
                                                 "pulse_response": resp, "pulse_response_alpha0": resp0,
                                                 "yaw_rate_auto": yaw_auto, "yaw_rate_guided": yaw_guided}, indent=2))
    print("\n".join(lines))
    if args.figures:
        args.figures.mkdir(parents=True, exist_ok=True)
        for src, dst in ((out / "pulse" / "influence_centroid.png", "fig4_pulse_influence_centroid.png"),
                         (out / "fig5" / "compare_trajectories3d.png", "fig5_canyon_trajectories.png"),
                         (out / "milling_guided" / "influence_centroid.png", "fig6_influence_centroid.png"),
                         (out / "fig7" / "compare_yaw.png", "fig7_yaw.png"),
                         (out / "milling_guided" / "order.png", "milling_guided_order.png")):
            shutil.copyfile(src, args.figures / dst)
        print(f"reproduce: figures copied to {args.figures}/", file=sys.stderr)
    return 0
