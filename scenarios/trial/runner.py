"""``swarmgcs trial run``: one subject's protocol with one operator, each run in its own directory.

    run_protocol(scenario, operator={"kind": "canyon"}, subject="S01", trials=3, out=Path("trials"))

writes, for every run of ``plan_trials`` (the practice run first),
``OUT/<subject>/<operator kind>/trial-<k>-[practice-]seed<S>/``:

* ``trial.json``: subject, operator, seed, index, practice, backend, start and end (UTC);
* ``scenario.toml``: the scenario for this run (``extends`` the given one, with the run's seed and
  the operator table), and ``replay.toml``: the same with ``operator.kind = "replay"`` on
  ``inputs.jsonl``: ``swarmgcs run replay.toml`` flies the trial again;
* ``inputs.jsonl``: every controller sample the operator produced (``vr_input``'s recording format);
* ``ticks.jsonl``: the tick log (one JSON object per tick); ``metrics.json``: the run's metrics
  (``swarmgcs run``'s: traversal, wall breaches, order, retention);
* ``events.jsonl``: the trial's event log: its start, the console's ``operator.jsonl`` for a
  console trial, its end;
* ``tlx.json`` when the NASA-TLX is asked (``tlx``), and ``run/``: the run directory itself.

Scripted operators (``SCRIPTED_KINDS``) fly the kinematic backend headless, as fast as the CPU
allows; a person (keyboard, gamepad, webxr, openvr) flies in the console (``swarmgcs console``, its
real UI in this terminal, after pressing Enter when ready) and quits it with ctrl+q when done.
Each trial directory is written under a hidden name and renamed when complete.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import shutil
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .protocol import TrialPlan, plan_trials
from .tlx import ask_tlx

__all__ = ["CONSOLE_KINDS", "SCRIPTED_KINDS", "ConsoleRunner", "TrialError", "metrics_from_ticklog", "run_one", "run_protocol",
           "ticks_from_timeseries"]

SCRIPTED_KINDS = ("canyon", "shepherd", "pulse", "hold", "none", "replay")
CONSOLE_KINDS = ("keyboard", "gamepad", "webxr", "openvr")
BROWSER_KINDS = ("gamepad", "webxr")


# flies one console trial: (scenario file, operator kind, run directory) -> exit status; the
# front-end (apps/trial.py) starts the real console in this terminal
ConsoleRunner = Callable[[Path, str, Path], int]


class TrialError(ValueError):
    """Bad input for a trial protocol; one line."""


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return "inf" if v == math.inf else "-inf" if v == -math.inf else repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TrialError(f"operator table: cannot write {v!r} as TOML")


def write_scenario(path: Path, base: Path, seed: int, operator: Mapping[str, Any]) -> None:
    """A scenario file that extends ``base`` with this run's seed and operator table."""
    lines = [f"extends = {json.dumps(str(base.resolve()))}", "", "[run]", f"seed = {seed}", "", "[operator]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in operator.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def ticks_from_timeseries(csv_path: Path, out: Path) -> int:
    """The kinematic run's per-tick rows (timeseries.csv) as the tick log, one JSON object a line."""
    lines = csv_path.read_text(encoding="utf-8").splitlines()
    header = lines[0].split(",")
    with out.open("w", encoding="utf-8") as f:
        for k, line in enumerate(lines[1:]):
            row = {name: (None if cell in ("", "nan") else float(cell)) for name, cell in zip(header, line.split(","), strict=True)}
            f.write(json.dumps({"tick": k, **row}, separators=(",", ":")) + "\n")
    return len(lines) - 1


def _event(f: Any, kind: str, **fields: Any) -> None:
    f.write(json.dumps({"wall_utc": _now(), "kind": kind, **fields}) + "\n")


def _run_kinematic(trial: Path, scenario_file: Path) -> dict[str, Any]:
    from scenarios.run import execute

    metrics = execute(scenario_file, backend="kinematic", out_dir=trial / "run", overrides={}, plots=False, quiet=True,
                      record_path=trial / "inputs.jsonl")
    ticks_from_timeseries(trial / "run" / "timeseries.csv", trial / "ticks.jsonl")
    shutil.copyfile(trial / "run" / "metrics.json", trial / "metrics.json")
    return metrics


def metrics_from_ticklog(scenario: Any, ticks: list[dict[str, Any]]) -> dict[str, Any]:
    """The run's metrics (``MetricsRecorder``, as ``swarmgcs run`` computes them) from the loop's
    tick log (``ticks.jsonl``: positions, velocities, members, u_i, tuning, the pair per tick).
    Ticks before every vehicle was heard are left out; headings are the velocities' directions."""
    from gcs.loop.metrics import make_recorder

    n = max((len(t["sysid"]) for t in ticks), default=0)
    if n == 0:
        raise ValueError("the tick log has no vehicles (nothing flew)")
    recorder = make_recorder(scenario, n)
    for t in ticks:
        if len(t["sysid"]) != n:
            continue
        pos, vel = np.array(t["pos_ned"], dtype=float), np.array(t["vel_ned"], dtype=float)
        active = np.array(t["member"], dtype=bool)
        speed = np.linalg.norm(vel, axis=1, keepdims=True)
        heading = np.where(speed > 1e-6, vel / np.where(speed > 0, speed, 1.0), [1.0, 0.0, 0.0])
        u = np.array(t["u_ned"], dtype=float)
        pair = t.get("pair") or {}
        engaged = (bool(pair.get("left", {}).get("engaged")), bool(pair.get("right", {}).get("engaged")))
        share = t.get("autonomy_share")
        recorder.record(t["t_s"], pos, heading, active, u[active].mean(axis=0) if active.any() else np.zeros(3),
                        float(t["tuning"]["alpha"]), engaged, autonomy_share=1.0 if share is None else float(share))
    steps = len(recorder.rows)
    return {"n_agents": n, **recorder.summary(steps=steps, duration_s=steps * scenario.couzin.tau_s)}


def _run_console(trial: Path, scenario_file: Path, kind: str, fly: ConsoleRunner | None) -> dict[str, Any]:
    from scenarios.config import load_scenario

    run_dir = trial / "run"
    if fly is None:
        raise TrialError(f"--operator {kind}: a person flies in the console; run it from swarmgcs trial run")
    code = fly(scenario_file, kind, run_dir)
    if code != 0:
        raise TrialError(f"the console for {trial.name} exited with status {code} (see {run_dir}/swarmgcs.log)")
    if (run_dir / "replay" / "timeseries.csv").exists():  # the console's kinematic backend: its flight, replayed
        metrics = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))
        metrics["backend"] = "console-kinematic"
        ticks_from_timeseries(run_dir / "replay" / "timeseries.csv", trial / "ticks.jsonl")
    else:
        scenario = load_scenario(scenario_file)
        ticks = [json.loads(line) for line in (run_dir / "ticks.jsonl").read_text(encoding="utf-8").splitlines() if line]
        try:
            summary = metrics_from_ticklog(scenario, ticks)
        except ValueError as exc:
            raise TrialError(f"{trial.name}: {exc}") from None
        metrics = {"scenario": scenario.name, "scenario_file": str(scenario_file), "backend": "console",
                   "seed": scenario.seed, "alpha": scenario.tuning.alpha, "operator": kind, **summary}
        shutil.copyfile(run_dir / "ticks.jsonl", trial / "ticks.jsonl")
    for name in ("inputs.jsonl",):
        if (run_dir / name).exists():
            shutil.copyfile(run_dir / name, trial / name)
    (trial / "metrics.json").write_text(json.dumps(metrics, indent=1, default=float) + "\n", encoding="utf-8")
    return metrics


def run_protocol(scenario: str | Path, *, operator: Mapping[str, Any], subject: str, trials: int, out: Path,
                 practice: bool = True, tlx: bool = False, ask: Callable[[str], str] = input,
                 say: Callable[[str], None] = print, fly: ConsoleRunner | None = None) -> list[Path]:
    """Run the protocol (``plan_trials``) and return the trial directories written."""
    from scenarios.catalog import resolve_scenario
    from scenarios.config import ScenarioError, load_scenario

    kind = str(operator.get("kind", "none"))
    if kind not in SCRIPTED_KINDS + CONSOLE_KINDS:
        raise TrialError(f"--operator: expected one of {', '.join(SCRIPTED_KINDS + CONSOLE_KINDS)}, got {kind!r}")
    if not subject or any(c in subject for c in "/\\\0") or subject.startswith("."):
        raise TrialError(f"--subject: expected a plain name (no '/', not starting with '.'), got {subject!r}")
    try:
        base = resolve_scenario(scenario)
        own = dict(load_scenario(base).operator)
    except (ValueError, ScenarioError) as exc:
        raise TrialError(str(exc)) from None
    if own.get("kind") == kind:  # the scenario's own table for this kind (as the console and the baseline take it)
        operator = {**own, **operator}
    try:
        plans = plan_trials(trials, practice)
    except ValueError as exc:
        raise TrialError(str(exc)) from None
    where = out / subject / kind
    where.mkdir(parents=True, exist_ok=True)
    written = []
    for plan in plans:
        written.append(run_one(plan, where, base, operator, subject, tlx=tlx, ask=ask, say=say, fly=fly))
    return written


def run_one(plan: TrialPlan, where: Path, base: Path, operator: Mapping[str, Any], subject: str, *,
            tlx: bool = False, ask: Callable[[str], str] = input, say: Callable[[str], None] = print,
            fly: ConsoleRunner | None = None) -> Path:
    """One run of the protocol into ``where/<plan.name>/`` (written under a hidden name first)."""
    from scenarios.config import ScenarioError

    kind = str(operator["kind"])
    final = where / plan.name
    if final.exists():
        raise TrialError(f"{final}: exists (a trial is never overwritten; use another --out or --subject)")
    stage = where / f".{plan.name}.part"
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir()
    scenario_file, replay_file = stage / "scenario.toml", stage / "replay.toml"
    write_scenario(scenario_file, base, plan.seed, operator)
    info = {"subject": subject, "operator": kind, "scenario": base.stem, "scenario_file": str(base), "seed": plan.seed,
            "trial": plan.index, "practice": plan.practice, "backend": "kinematic" if kind in SCRIPTED_KINDS else "console",
            "started_utc": _now()}
    say(f"trial: {subject} {kind} {plan.name}" + (" (practice)" if plan.practice else ""))
    with (stage / "events.jsonl").open("w", encoding="utf-8") as events:
        _event(events, "trial_start", **{k: info[k] for k in ("subject", "operator", "seed", "trial", "practice")})
        try:
            if kind in SCRIPTED_KINDS:
                metrics = _run_kinematic(stage, scenario_file)
            else:  # a person: a break between runs, and the console when they say so
                ask(f"trial: {plan.name}{' (practice)' if plan.practice else ''}: press Enter to start the console "
                    "(ctrl+q in it ends the run) ")
                metrics = _run_console(stage, scenario_file, kind, fly)
                oplog = stage / "run" / "operator.jsonl"
                if oplog.exists():  # the console's own event log, between the trial's start and end
                    lines = oplog.read_text(encoding="utf-8")
                    events.write(lines if lines.endswith("\n") or not lines else lines + "\n")
        except ScenarioError as exc:
            shutil.rmtree(stage, ignore_errors=True)
            raise TrialError(str(exc)) from None
        _event(events, "trial_end", traversed=metrics.get("traversed"), traverse_time_s=metrics.get("traverse_time_s"),
               agents_breached_wall=metrics.get("agents_breached_wall"))
    # flies this trial again: the same scenario and seed, the recorded samples as the operator
    write_scenario(replay_file, final / "scenario.toml", plan.seed,
                   {"kind": "replay", "file": str((final / "inputs.jsonl").resolve())})
    info["ended_utc"] = _now()
    if tlx:
        (stage / "tlx.json").write_text(json.dumps(ask_tlx(ask, say)) + "\n", encoding="utf-8")
    (stage / "trial.json").write_text(json.dumps(info, indent=1) + "\n", encoding="utf-8")
    os.replace(stage, final)
    say(f"trial: {final}: traversed={metrics.get('traversed')} time={metrics.get('traverse_time_s')}")
    return final
