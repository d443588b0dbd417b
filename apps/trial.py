"""``swarmgcs trial run | report``: trials an HSI study can run (docs/trials.md).

    swarmgcs trial run SCENARIO --operator KIND --subject ID --trials N [--out DIR] [--tlx]
    swarmgcs trial report DIR... --out DIR [--no-baseline]

``run``: one practice run, then N trials on the documented seed list, each in its own directory
(``scenarios.trial.runner``); a scripted operator flies headless, a person flies in the console.
``report``: a CSV (one row per trial), a summary per subject and operator with the scripted
baseline, and a figure. Bad input exits 2 with one line.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from gcs.logs import run_log


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="trial_command", metavar="ACTION")
    sub.required = True
    r = sub.add_parser("run", help="run a subject's protocol: a practice run, then N trials")
    r.add_argument("scenario", help="scenario TOML file or a shipped scenario's name (canyon_milling, ...)")
    r.add_argument("--operator", nargs="+", required=True, metavar="KIND",
                   help="who flies: keyboard, gamepad, webxr, openvr (a person, in the console) or canyon, "
                        "shepherd, pulse, hold, none (scripted, headless); replay FILE")
    r.add_argument("--subject", required=True, help="the subject's ID (a plain name)")
    r.add_argument("--trials", type=int, required=True, help="trials after the practice run (at most 20)")
    r.add_argument("--out", type=Path, default=Path("runs") / "trials", help="where the trials go (default runs/trials)")
    r.add_argument("--no-practice", action="store_true", help="skip the practice run")
    r.add_argument("--tlx", action="store_true", help="ask the NASA-TLX (six 0-100 scales) after each run")
    r.add_argument("--backend", choices=["kinematic", "mavlink"], default="kinematic",
                   help="a person's trial: the console on the scenario's model (kinematic, default; its recording "
                        "replays to the same flight) or on embedded point vehicles (mavlink; always for gamepad/webxr)")
    r.add_argument("--speed-factor", type=float, default=1.0, help="a person's trial: simulated per real second")
    r.add_argument("--vehicles", type=int, default=16, help="mavlink console trials: how many embedded point vehicles")
    p = sub.add_parser("report", help="a CSV per trial, a summary per subject and operator, a figure")
    p.add_argument("dirs", nargs="+", type=Path, help="folders holding trials (searched recursively)")
    p.add_argument("--out", type=Path, required=True, help="where trials.csv, summary.csv and summary.png go")
    p.add_argument("--no-baseline", action="store_true", help="no scripted baseline row")


def _operator(tokens: list[str]) -> dict[str, str]:
    kind, rest = tokens[0], tokens[1:]
    if kind == "replay":
        if len(rest) != 1:
            raise ValueError("--operator replay: expected one FILE (a .jsonl recording)")
        return {"kind": "replay", "file": str(Path(rest[0]).resolve())}
    if rest:
        raise ValueError(f"--operator {kind}: takes no further value, got {' '.join(rest)!r}")
    return {"kind": kind}


BROWSER_KINDS = ("gamepad", "webxr")


def console_runner(vehicles: int, backend: str, speed_factor: float) -> Callable[[Path, str, Path], int]:
    """Flies one trial in the real console, in this terminal; returns its exit status. ``kinematic``
    (keyboard, openvr): the scenario's model itself, so the trial's recording replays to the very
    flight; ``mavlink`` (and always for a browser operator, whose page the view serves): embedded
    point vehicles, the swarm started for the subject."""
    def fly(scenario_file: Path, kind: str, run_dir: Path) -> int:
        cmd = [sys.executable, "-m", "apps.cli", "console", "--scenario", str(scenario_file), "--operator", kind,
               "--out", str(run_dir), "--speed-factor", str(speed_factor)]
        if backend == "kinematic" and kind not in BROWSER_KINDS:
            cmd += ["--backend", "kinematic"]
        else:
            cmd += ["--embedded", str(vehicles), "--model", "point", "--autostart"]
            cmd += ["--web"] if kind in BROWSER_KINDS else []
        print(f"trial: fly the run, then quit the console with ctrl+q ({' '.join(cmd[3:])})", flush=True)
        return subprocess.call(cmd)
    return fly


def run(args: argparse.Namespace) -> int:
    from scenarios.trial import TlxError, TrialError, run_protocol, write_report

    try:
        if args.trial_command == "run":
            operator = _operator(args.operator)
            if not args.speed_factor > 0:
                raise ValueError(f"--speed-factor: expected a number > 0, got {args.speed_factor}")
            if args.vehicles < 1 or args.vehicles > 254:
                raise ValueError(f"--vehicles: expected 1..254, got {args.vehicles}")
            args.out.mkdir(parents=True, exist_ok=True)
            with run_log(args.out):
                written = run_protocol(args.scenario, operator=operator, subject=args.subject, trials=args.trials,
                                       out=args.out, practice=not args.no_practice, tlx=args.tlx,
                                       fly=console_runner(args.vehicles, args.backend, args.speed_factor))
            print(f"trial: {len(written)} runs in {args.out / args.subject / operator['kind']}/")
            return 0
        result = write_report(args.dirs, args.out, baseline=not args.no_baseline)
        print(f"trial report: {len(result['rows'])} trials, {len(result['summary'])} subject/operator rows: "
              f"{args.out}/trials.csv, summary.csv" + (", summary.png" if result["figure"] else ""))
        return 0
    except (TrialError, TlxError, ValueError, EOFError) as exc:
        print(f"swarmgcs trial: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
