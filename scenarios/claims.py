"""The paper's claims as measured: ``claims.json`` (written by ``swarmgcs reproduce``) rendered
as the Markdown tables of docs/reproduction.md.

``render(claims)`` is a pure function of the JSON: every number on the page comes from a run,
and the words that judge it come from the rules below, not from a person. Each claim is quoted
in the paper's terms and gets one of three verdicts: **reproduced** (every criterion met),
**not reproduced** (which criterion fails, in which arm), or **underdetermined by the paper**
(the paper gives no figure to test against). A criterion whose threshold is ours, not the
paper's, is marked *(ours)*. Every result is read against the α = 0 twin of the same seed.

Rules, stated before any run (issue 18):

- **Fig. 5b** ("manipulate the swarm during milling, alter its aggregate orientation, fly it
  through the gap; agent-agent interactions at the microscopic level not significantly
  altered"), per arm over the seeds: traversed as an event (N − 1 agents at once beyond the far
  face ≤ 180 s after engaging) in ≥ 80 % of the seeds; 0 wall contacts in every seed; cohesion
  ``largest_group_share`` ≥ 0.95 and one group at the end in ≥ 80 %; each retention criterion
  (``gcs.loop.retention.retention_verdict``) met in ≥ 80 %; the aggregate orientation
  (p, m before/during/after) reported, not judged. Controls: the same operator with α = 0
  traverses in none; a mill settled before the gap, alone, is reported.
- **autonomy figures** (``autonomy_share_during``, ``turn_agreement``) are withheld for a run
  whose ``bound_bind_fraction`` exceeds 0.5: they would then say what the bound is set to.
- **the α curve** ("influence grows monotonically with α"): the Spearman rank correlation of
  the median goal-directed centroid speed with α, per arm; reproduced when ρ ≥ 0.8 in the arm.
- **Fig. 7** ("the average yaw hovers around zero without influence, and departs under it;
  roll and pitch stay nearly identical"): autonomous mill |arithmetic mean yaw| ≤ 15° and
  resultant ≤ 0.3; under a sustained push toward ±90° both signs in ≥ 80 % of the seeds:
  circular mean within 30° of the target, resultant ≥ 0.25, arithmetic mean ≥ 30° on the
  target's side — and in the same runs the bank KS ≤ 0.2 (kinematic) or ATTITUDE roll and
  pitch KS ≤ 0.2 and |Δ mean| ≤ 2° (MAVLink). Reported as a frontier over the push.
- **walls**: 0 agent-steps inside a solid in every trial.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from scenarios.schema_doc import embed

__all__ = ["BIND_WITHHOLD", "SHARE", "block_markers", "block_name", "embed_in_doc", "fig5b_criteria", "fig7_criteria",
           "load", "render", "run_summary", "slim", "spearman", "stroke_choice"]

SHARE = 0.8  # the fraction of seeds a criterion must hold in (8 of 10)
BIND_WITHHOLD = 0.5  # above this bound_bind_fraction no autonomy figure is a result
COHESION = 0.95
ALPHA_RHO = 0.8
YAW_AUTO_DEG, YAW_AUTO_RESULTANT = 15.0, 0.3
YAW_TARGET_DEG, YAW_RESULTANT, YAW_ARITH_DEG = 30.0, 0.25, 30.0
BANK_KS, ATTITUDE_KS, ATTITUDE_DELTA_DEG = 0.2, 0.2, 2.0
RETENTION_NAMES = ("NN-distance KS ≤ twin's null q95 + 0.10", "median NN within ±20 % of the twin's",
                   "local alignment within ±0.05 of the twin's", "close encounters ≤ 1.5× the twin's rate")
RUN_KEYS = ("seed", "traversed", "traverse_time_s", "agents_passed_fraction", "agents_breached_wall",
            "autonomy_share_during", "m_group_before", "m_group_during", "m_group_after", "p_group_during",
            "n_groups_max", "n_groups_final", "nn_ks_during", "settled_at_s", "vehicles_lost",
            "centroid_start_ned", "centroid_end_ned")


def run_summary(metrics: Mapping[str, Any], seed: int | None = None) -> dict[str, Any]:
    """The keys of one run's metrics that the Fig. 4 / Fig. 5 rows use."""
    out = {k: metrics.get(k) for k in RUN_KEYS}
    if seed is not None:
        out["seed"] = seed
    return out


# the per-run figures the page reads (slim() keeps only these in the copy saved beside the docs)
RUN_FIGURES = frozenset((
    "seed", "traversed", "traverse_after_engage_s", "wall_contact_agent_steps", "largest_group_share", "n_groups_final",
    "retention_met", "retention_all", "bound_bind_fraction", "turn_agreement", "intrusion_median", "autonomy_share_during",
    "nn_ks_during", "nn_ks_null_q95", "nn_median_ratio", "local_order_change", "close_per_agent_min",
    "close_per_agent_min_twin", "zone_ks_during", "zone_ks_null_q95", "m_group_before", "m_group_during", "m_group_after",
    "m_group_mean", "p_group_during", "centroid_start_ned", "centroid_end_ned", "goal_speed_m_s", "yaw_circular_mean_deg",
    "yaw_resultant", "yaw_resultant_twin", "yaw_arithmetic_mean_deg", "bank_ks_during", "m_group_window",
    "m_group_window_twin", "auto_arithmetic_mean_deg", "auto_resultant", "roll_ks_during", "pitch_ks_during",
    "roll_mean_delta_deg", "pitch_mean_delta_deg", "vehicles_lost", "traverse_time_s", "agents_passed_fraction",
    "agents_breached_wall", "n_groups_max", "settled_at_s"))


def slim(claims: Any) -> Any:
    """claims.json with every run record cut to RUN_FIGURES (what render reads): the copy kept
    in docs/figures renders the same page at a fraction of the size."""
    if isinstance(claims, dict):
        if "seed" in claims and ("traversed" in claims or "yaw_resultant" in claims or "roll_ks_during" in claims):
            return {k: slim(v) for k, v in claims.items() if k in RUN_FIGURES}
        return {k: slim(v) for k, v in claims.items()}
    if isinstance(claims, list):
        return [slim(v) for v in claims]
    if isinstance(claims, float) and math.isfinite(claims):
        return float(f"{claims:.6g}")  # six significant digits: more than any table prints
    return claims


def block_name(meta: Mapping[str, Any]) -> str:
    """The page's block for these claims: kinematic, sitl-<model>, and -tuning for the seeds
    where parameters are chosen (101-110)."""
    name = "kinematic" if meta["backend"] == "kinematic" else f"sitl-{meta.get('model') or 'scenario-model'}"
    return name + ("-tuning" if meta.get("tuning_seeds") else "")


def block_markers(name: str) -> tuple[str, str]:
    return (f"<!-- claims:{name}:begin (generated by swarmgcs reproduce --docs; do not edit) -->",
            f"<!-- claims:{name}:end -->")


# -- small pure helpers ------------------------------------------------------------------------
def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _f(value: Any, fmt: str = ".2f", unit: str = "") -> str:
    return f"{value:{fmt}}{unit}" if _num(value) else "—"


def _median(values: Sequence[Any]) -> float | None:
    xs = sorted(float(v) for v in values if _num(v))
    if not xs:
        return None
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def _med_range(values: Sequence[Any], fmt: str = ".2f") -> str:
    xs = [float(v) for v in values if _num(v)]
    if not xs:
        return "—"
    return f"{_median(xs):{fmt}} [{min(xs):{fmt}}, {max(xs):{fmt}}]"


def _count(flags: Sequence[Any]) -> tuple[int, int]:
    return sum(1 for x in flags if x is True), len(flags)


def _share_ok(k: int, n: int) -> bool:
    return n > 0 and k >= math.ceil(SHARE * n - 1e-9)


def _ranks(xs: Sequence[float]) -> list[float]:
    order = sorted(range(len(xs)), key=lambda i: xs[i])
    ranks = [0.0] * len(xs)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and xs[order[j + 1]] == xs[order[i]]:
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def spearman(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Spearman's rank correlation (average ranks for ties); None with fewer than 3 pairs or
    a constant series."""
    pairs = [(a, b) for a, b in zip(x, y) if _num(a) and _num(b)]
    if len(pairs) < 3:
        return None
    rx, ry = _ranks([a for a, _ in pairs]), _ranks([b for _, b in pairs])
    mx, my = sum(rx) / len(rx), sum(ry) / len(ry)
    sxy = sum((a - mx) * (b - my) for a, b in zip(rx, ry))
    sx = math.sqrt(sum((a - mx) ** 2 for a in rx))
    sy = math.sqrt(sum((b - my) ** 2 for b in ry))
    return None if sx == 0 or sy == 0 else sxy / (sx * sy)


def _verdict(rows: Sequence[tuple[str, str, bool | None]]) -> str:
    judged = [ok for _, _, ok in rows if ok is not None]
    if not judged:
        return "underdetermined by the paper"
    return "**reproduced**" if all(judged) else "**not reproduced**"


def _seeds(runs: Sequence[Mapping[str, Any]]) -> str:
    seeds = [r.get("seed") for r in runs]
    if not seeds:
        return "no runs"
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"seeds {seeds[0]}–{seeds[-1]}"
    return "seeds " + ", ".join(str(s) for s in seeds)


# -- Fig. 5b -----------------------------------------------------------------------------------
def fig5b_criteria(runs: Sequence[Mapping[str, Any]]) -> list[tuple[str, str, bool | None]]:
    """(criterion, measured, met) for one arm's runs; met None where nothing was measured."""
    n = len(runs)
    rows: list[tuple[str, str, bool | None]] = []
    k, _ = _count([r.get("traversed") for r in runs])
    times = [r.get("traverse_after_engage_s") for r in runs if r.get("traversed")]
    rows.append(("flown through the gap: N − 1 agents beyond the far face ≤ 180 s after engaging, in ≥ 80 % of the seeds (ours: the thresholds)",
                 f"{k}/{n}, {_med_range(times, '.0f')} s after engaging", _share_ok(k, n)))
    contacts = [int(r.get("wall_contact_agent_steps") or 0) for r in runs]
    rows.append(("0 agent-steps inside a wall in every seed (ours: safety)", f"{sum(contacts)} in all", sum(contacts) == 0))
    coh = [(r.get("largest_group_share") or 0.0) >= COHESION and r.get("n_groups_final") == 1 for r in runs]
    k, _ = _count(coh)
    rows.append((f"one swarm: largest group ≥ N − 1 in ≥ {COHESION:.0%} of the ticks to the traversal, one group at the end, in ≥ 80 % (ours)",
                 f"{k}/{n} (share {_med_range([r.get('largest_group_share') for r in runs])})", _share_ok(k, n)))
    for i, name in enumerate(RETENTION_NAMES):
        flags = [(r.get("retention_met") or [None] * 4)[i] for r in runs]
        measured = [x for x in flags if x is not None]
        k = sum(1 for x in measured if x)
        rows.append((f"interactions not significantly altered: {name}, in ≥ 80 % (ours: the thresholds)",
                     f"{k}/{len(measured)}", None if not measured else _share_ok(k, len(measured))))
    return rows


def _retention_figures(runs: Sequence[Mapping[str, Any]]) -> str:
    return (f"NN KS {_med_range([r.get('nn_ks_during') for r in runs])} (null q95 {_med_range([r.get('nn_ks_null_q95') for r in runs])}); "
            f"NN ratio {_med_range([r.get('nn_median_ratio') for r in runs])}; local order Δ {_med_range([r.get('local_order_change') for r in runs], '+.3f')}; "
            f"close encounters {_med_range([r.get('close_per_agent_min') for r in runs])} vs twin {_med_range([r.get('close_per_agent_min_twin') for r in runs])} per agent-min; "
            f"zone KS {_med_range([r.get('zone_ks_during') for r in runs])} (null {_med_range([r.get('zone_ks_null_q95') for r in runs])})")


def _autonomy(runs: Sequence[Mapping[str, Any]]) -> str:
    bind = _median([r.get("bound_bind_fraction") for r in runs])
    if bind is not None and bind > BIND_WITHHOLD:
        return f"autonomy figures withheld (a bound binds in {bind:.0%} of the agent-ticks)"
    return (f"bound binds {_f(bind, '.0%')}; turn_agreement {_med_range([r.get('turn_agreement') for r in runs])}; "
            f"intrusion {_med_range([r.get('intrusion_median') for r in runs])}; autonomy_share_during "
            f"{_med_range([r.get('autonomy_share_during') for r in runs])}")


def _orientation(runs: Sequence[Mapping[str, Any]]) -> str:
    return (f"m before {_med_range([r.get('m_group_before') for r in runs])}, during {_med_range([r.get('m_group_during') for r in runs])}, "
            f"after {_med_range([r.get('m_group_after') for r in runs])}; p during {_med_range([r.get('p_group_during') for r in runs])}")


ARM_TITLES = {"shipped": "as shipped (`canyon_milling.toml`)", "paper_literal": "paper-literal (raw sums of eqs. 1–4, eq. 9 unbounded)",
              "B0": "B = 0", "centroid_damping": "damper on the centroid's velocity", "gate_repulsion": "influence off in the repulsion zone"}


def _fig5b_section(f5: Mapping[str, Any]) -> list[str]:
    out = ["### Fig. 5b: the milling swarm through the gap", "",
           "> Paper: the supervisor manipulates the swarm *during milling*, alters its aggregate orientation and flies it "
           "through the gap, while agent-agent interactions at the microscopic level are not significantly altered.", ""]
    arms = f5.get("arms", {})
    for arm, runs in arms.items():
        rows = fig5b_criteria(runs)
        out += [f"**{ARM_TITLES.get(arm, arm)}**, {_seeds(runs)}: {_verdict(rows)}", "",
                "| criterion | measured | met |", "|---|---|---|"]
        out += [f"| {c} | {m} | {'yes' if ok else '—' if ok is None else '**no**'} |" for c, m, ok in rows]
        out += [f"| aggregate orientation (reported, not judged) | {_orientation(runs)} | |",
                f"| retention figures | {_retention_figures(runs)} | |",
                f"| autonomy (emergent, not a setting) | {_autonomy(runs)} | |", ""]
    controls = f5.get("controls", {})
    if "alpha0" in controls:
        runs = controls["alpha0"]
        k, n = _count([r.get("traversed") for r in runs])
        out += [f"Control, the same operator with α = 0 ({_seeds(runs)}): traversed {k}/{n} — "
                f"{'as expected: the operator alone does not fly it through' if k == 0 else '**the mill gets through without influence: the task does not test the influence**'}.", ""]
    if "centred" in controls:
        runs = controls["centred"]
        k, n = _count([r.get("traversed") for r in runs])
        moved = [None if not r.get("centroid_start_ned") or not r.get("centroid_end_ned") else r["centroid_end_ned"][0] - r["centroid_start_ned"][0]
                 for r in runs]
        out += [f"What the mill does alone, settled about 10 m before the gap and centred on it (`canyon_milling_centred.toml`, "
                f"{_seeds(runs)}): traversed {k}/{n}; its centroid moved {_med_range(moved, '+.1f')} m north; "
                f"m {_med_range([r.get('m_group_mean') for r in runs])}.", ""]
    return out


# -- the alpha curve ---------------------------------------------------------------------------
def alpha_rows(curve: Mapping[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """Per arm, per alpha: the medians the curve is drawn from."""
    out: dict[str, list[dict[str, Any]]] = {}
    for row in curve.get("rows", []):
        runs = row["runs"]
        k, n = _count([r.get("traversed") for r in runs])
        out.setdefault(row["arm"], []).append({
            "alpha": row["alpha"], "goal_speed_m_s": _median([r.get("goal_speed_m_s") for r in runs]),
            "turn_agreement": _median([r.get("turn_agreement") for r in runs]),
            "intrusion": _median([r.get("intrusion_median") for r in runs]),
            "nn_ks": _median([r.get("nn_ks_during") for r in runs]), "nn_ratio": _median([r.get("nn_median_ratio") for r in runs]),
            "bind": _median([r.get("bound_bind_fraction") for r in runs]), "traversed": k, "runs": n,
            "contacts": sum(int(r.get("wall_contact_agent_steps") or 0) for r in runs)})
    return out


def _alpha_section(curve: Mapping[str, Any]) -> list[str]:
    out = ["### The α curve", "", "> Paper: the influence grows with α (the gain of eq. 9).", "",
           f"`{curve.get('scenario')}`: the canyon operator holds its planes where the centroid and the gap put them, whatever α is. "
           "Goal speed: how fast the centroid closes on the gap's far side from engagement to traversal (or 180 s). "
           "Medians over the seeds; the x-axis of the figure is the emergent turn_agreement, not α.", "",
           "| arm | α | goal speed (m/s) | turn_agreement | intrusion | NN KS | NN ratio | bound binds | traversed | wall contacts |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    verdicts = []
    for arm, rows in alpha_rows(curve).items():
        for r in rows:
            out.append(f"| {arm} | {r['alpha']:g} | {_f(r['goal_speed_m_s'])} | {_f(r['turn_agreement'])} | {_f(r['intrusion'])} | "
                       f"{_f(r['nn_ks'])} | {_f(r['nn_ratio'])} | {_f(r['bind'], '.0%')} | {r['traversed']}/{r['runs']} | {r['contacts']} |")
        rho = spearman([r["alpha"] for r in rows], [r["goal_speed_m_s"] for r in rows])
        verdicts.append(f"{arm}: Spearman ρ(α, goal speed) = {_f(rho)} → "
                        f"{'**reproduced**' if rho is not None and rho >= ALPHA_RHO else '**not reproduced**'} (ours: ρ ≥ {ALPHA_RHO:g})")
    return out + ["", *[f"- {v}" for v in verdicts], ""]


# -- Fig. 7 ------------------------------------------------------------------------------------
def fig7_criteria(runs: Sequence[Mapping[str, Any]], target_deg: float) -> dict[str, int]:
    """How many runs meet each of Fig. 7's criteria under a push toward target_deg, and both."""
    def near(r: Mapping[str, Any]) -> bool:
        c = r.get("yaw_circular_mean_deg")
        return _num(c) and abs(((c - target_deg + 180.0) % 360.0) - 180.0) <= YAW_TARGET_DEG

    def yaw(r: Mapping[str, Any]) -> bool:
        a = r.get("yaw_arithmetic_mean_deg")
        return (near(r) and (r.get("yaw_resultant") or 0.0) >= YAW_RESULTANT and _num(a)
                and a * math.copysign(1.0, target_deg) >= YAW_ARITH_DEG)

    def bank(r: Mapping[str, Any]) -> bool:
        ks = r.get("bank_ks_during")
        return _num(ks) and ks <= BANK_KS

    return {"yaw": sum(yaw(r) for r in runs), "bank": sum(bank(r) for r in runs),
            "both": sum(yaw(r) and bank(r) for r in runs), "runs": len(runs)}


def _fig7_section(f7: Mapping[str, Any]) -> list[str]:
    out = ["### Fig. 7: the average yaw departs, roll stays alike", "",
           "> Paper: without influence the swarm's average yaw hovers around zero; under influence it departs, while roll "
           "and pitch remain nearly identical.", ""]
    rows = f7.get("rows", [])
    if rows:
        auto = [r for r in rows[0]["runs"]]
        ok_auto = [abs(r.get("auto_arithmetic_mean_deg") or 99) <= YAW_AUTO_DEG and (r.get("auto_resultant") or 1) <= YAW_AUTO_RESULTANT
                   for r in auto]
        k, n = _count(ok_auto)
        out += [f"Autonomous mill (the α = 0 twins, settled run; {_seeds(auto)}): arithmetic mean yaw "
                f"{_med_range([r.get('auto_arithmetic_mean_deg') for r in auto], '+.1f')}°, resultant "
                f"{_med_range([r.get('auto_resultant') for r in auto])}: |mean| ≤ {YAW_AUTO_DEG:g}° and resultant ≤ "
                f"{YAW_AUTO_RESULTANT:g} in {k}/{n} (ours) → {'**reproduced**' if _share_ok(k, n) else '**not reproduced**'}.", "",
                "Sustained push (25 s, plane riding ahead of the centroid, every agent beyond the stroke gets |α·u| = push), "
                "window from 5 s into the push to its end, against the twin's same ticks:", "",
                "| toward | push α·u | circular mean yaw | resultant (twin) | arithmetic mean | bank KS | m (twin) | NN ratio | yaw met | bank met | both |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        best: dict[str, int] = {}
        for row in rows:
            target = 90.0 if row["sign"] == "east" else -90.0
            runs = row["runs"]
            c = fig7_criteria(runs, target)
            best[row["sign"]] = max(best.get(row["sign"], 0), c["both"])
            out.append(f"| {target:+.0f}° | {row['push']:g} | {_med_range([r.get('yaw_circular_mean_deg') for r in runs], '+.0f')} | "
                       f"{_med_range([r.get('yaw_resultant') for r in runs])} ({_f(_median([r.get('yaw_resultant_twin') for r in runs]))}) | "
                       f"{_med_range([r.get('yaw_arithmetic_mean_deg') for r in runs], '+.0f')} | {_med_range([r.get('bank_ks_during') for r in runs])} | "
                       f"{_f(_median([r.get('m_group_window') for r in runs]))} ({_f(_median([r.get('m_group_window_twin') for r in runs]))}) | "
                       f"{_f(_median([r.get('nn_median_ratio') for r in runs]))} | {c['yaw']}/{c['runs']} | {c['bank']}/{c['runs']} | {c['both']}/{c['runs']} |")
        n = len(rows[0]["runs"])
        joint = all(_share_ok(v, n) for v in best.values()) and len(best) == 2
        out += ["", f"Joint claim (yaw departs toward the target, both signs, *and* bank KS ≤ {BANK_KS:g} in the same runs, in ≥ 80 %; "
                f"ours: the thresholds): {'**reproduced**' if joint else '**not reproduced**'} — the table is the measured frontier: "
                "the push that turns the average yaw is the push that stops the circulation.", ""]
    if f7.get("sitl"):
        runs = f7["sitl"]
        ok = [all(_num(r.get(f"{ax}_ks_during")) and r[f"{ax}_ks_during"] <= ATTITUDE_KS and _num(r.get(f"{ax}_mean_delta_deg"))
                  and abs(r[f"{ax}_mean_delta_deg"]) <= ATTITUDE_DELTA_DEG for ax in ("roll", "pitch")) for r in runs]
        k, n = _count(ok)
        out += [f"Over MAVLink ({_seeds(runs)}): roll KS {_med_range([r.get('roll_ks_during') for r in runs])}, Δ mean "
                f"{_med_range([r.get('roll_mean_delta_deg') for r in runs], '+.1f')}°; pitch KS {_med_range([r.get('pitch_ks_during') for r in runs])}, "
                f"Δ mean {_med_range([r.get('pitch_mean_delta_deg') for r in runs], '+.1f')}°; yaw resultant {_med_range([r.get('yaw_resultant') for r in runs])}; "
                f"KS ≤ {ATTITUDE_KS:g} and |Δ| ≤ {ATTITUDE_DELTA_DEG:g}° in {k}/{n} → {'**reproduced**' if k == n and n >= 3 else '**not reproduced**'}.", ""]
    return out


# -- the stroke's default ------------------------------------------------------------------------
def stroke_choice(choice: Mapping[str, Any]) -> tuple[list[dict[str, Any]], list[float] | None]:
    """Per stroke: how many seeds met every Fig. 5b criterion at once (traversed, no wall
    contact, one swarm, all four retention criteria); and the stroke the rule picks: the most
    such seeds, ties to the longer stroke (the law nearer to the paper's)."""
    rows = []
    for row in choice.get("rows", []):
        runs = row["runs"]
        every = [bool(r.get("traversed")) and not r.get("wall_contact_agent_steps") and (r.get("largest_group_share") or 0) >= COHESION
                 and r.get("n_groups_final") == 1 and r.get("retention_all") is True for r in runs]
        rows.append({"stroke": [row["stroke_m"], row["stroke_speed_m_s"]], "every": sum(every), "runs": len(runs),
                     "traversed": sum(bool(r.get("traversed")) for r in runs),
                     "retention": sum(r.get("retention_all") is True for r in runs),
                     "contacts": sum(int(r.get("wall_contact_agent_steps") or 0) for r in runs),
                     "bind": _median([r.get("bound_bind_fraction") for r in runs]),
                     "nn_ratio": _median([r.get("nn_median_ratio") for r in runs]),
                     "intrusion": _median([r.get("intrusion_median") for r in runs])})
    linear_last = sorted(rows, key=lambda r: (r["every"], r["stroke"][0] if r["stroke"][0] > 0 else -1.0))
    return rows, (linear_last[-1]["stroke"] if rows else None)


def _stroke_section(choice: Mapping[str, Any]) -> list[str]:
    rows, pick = stroke_choice(choice)
    seeds = choice["rows"][0]["runs"] if choice.get("rows") else []
    shipped = choice.get("shipped")
    out = ["### Choosing the spring's stroke (tuning seeds)", "",
           f"`canyon_milling.toml` with each stroke l and stroke speed v_s, {_seeds(seeds)}; 0 is eq. 9 as printed. "
           "Rule (ours): the default is the stroke under which the most seeds meet every Fig. 5b criterion at once.", "",
           "| l (m) | v_s (m/s) | every criterion | traversed | retention (all four) | wall contacts | bound binds | NN ratio | intrusion |",
           "|---|---|---|---|---|---|---|---|---|"]
    out += [f"| {r['stroke'][0]:g} | {r['stroke'][1]:g} | {r['every']}/{r['runs']} | {r['traversed']}/{r['runs']} | {r['retention']}/{r['runs']} | "
            f"{r['contacts']} | {_f(r['bind'], '.0%')} | {_f(r['nn_ratio'])} | {_f(r['intrusion'])} |" for r in rows]
    agree = pick is not None and shipped is not None and [float(x) for x in pick] == [float(x) for x in shipped]
    out += ["", f"The rule picks l = {pick[0]:g} m, v_s = {pick[1]:g} m/s; the shipped default is l = {shipped[0]:g} m, v_s = {shipped[1]:g} m/s"
            f"{'' if agree else ' — **they differ: the default is stale**'}." if pick and shipped else "", ""]
    return out


# -- walls, Fig. 4 / 5a --------------------------------------------------------------------------
def _walls_section(w: Mapping[str, Any]) -> list[str]:
    rows = w.get("rows", [])
    total = sum(sum(r["contact_agent_steps"]) for r in rows)
    runs = sum(r["runs"] for r in rows)
    out = ["### Walls no agent enters", "",
           f"A milling group pulled at a wall by a plane held beyond it (`walls.toml`), {_seeds([{'seed': s} for s in w.get('seeds', [])])}, "
           f"{_f(rows[0].get('duration_s') if rows else None, '.0f')} s each: {runs} trials, {total} agent-steps inside a solid → "
           f"{'**0 in every trial**' if total == 0 else '**agents entered walls**'}.", "",
           "| geometry | law | α | agent-steps inside | closest pair (m) |", "|---|---|---|---|---|"]
    out += [f"| {r['geometry']} | {r['law']} | {r['alpha']:g} | {sum(r['contact_agent_steps'])} | {_f(r.get('min_separation_m'))} |" for r in rows]
    return [*out, ""]


def _fig45_section(claims: Mapping[str, Any]) -> list[str]:
    out: list[str] = []
    if "fig4" in claims:
        f4 = claims["fig4"]
        resp = "; ".join(f"pulse {a:+g} m: centroid {d:+.1f} m" for a, d in f4["pulses"])
        resp0 = ", ".join(f"{d:+.1f} m" for _, d in f4["pulses_alpha0"])
        signs = all((d > 0) == (a > 0) for a, d in f4["pulses"])
        bigger = sum(abs(d) for _, d in f4["pulses"]) > 2 * sum(abs(d) for _, d in f4["pulses_alpha0"])
        out += ["### Fig. 4: pulses", "", "> Paper: a pulse of the plane along one axis moves the centroid along that axis.", "",
                f"`pulse.toml`, α = 5: {resp} (α = 0 twin: {resp0}) → "
                f"{'**reproduced**' if signs and bigger else '**not reproduced**'} (ours: every pulse's sign, and twice the twin's motion).", ""]
    if "fig5a" in claims:
        runs = claims["fig5a"]["runs"]
        k, n = _count([r.get("traversed") for r in runs])
        out += ["### Fig. 5a: the autonomous swarm", "", "> Paper: the autonomous swarm (α = 0) does not pass the gap.", "",
                f"`canyon.toml` at α = 0, {_seeds(runs)}: traversed {k}/{n} → {'**reproduced**' if k <= n // 5 else '**not reproduced**'} (ours: ≤ 20 %).", ""]
    if "fig5_parallel" in claims:
        runs = claims["fig5_parallel"]["runs"]
        k, n = _count([r.get("traversed") for r in runs])
        out += [f"The same cohesive swarm guided (α = 5; not the paper's Fig. 5b, which was milling): traversed {k}/{n}.", ""]
    return out


# -- the page -------------------------------------------------------------------------------------
def render(claims: Mapping[str, Any]) -> str:
    meta = claims["meta"]
    backend = meta["backend"]
    where = "kinematic backend (the model alone)" if backend == "kinematic" else (
        f"sitl backend: `{meta.get('model') or 'scenario-model'}` vehicles over MAVLink, speed factor {_f(meta.get('speed_factor'), 'g')}")
    out = [f"Measured on the {where}; `{meta.get('command', 'swarmgcs reproduce')}`, {meta.get('generated_utc', '?')}, "
           f"commit {meta.get('commit') or '?'} (load average {meta.get('load_average', '?')}; wall time {_f(meta.get('wall_time_s'), '.0f', ' s')}).", ""]
    stamps = []
    out += _fig45_section(claims)
    for key, fn in (("walls", _walls_section), ("fig5b", _fig5b_section), ("alpha_curve", _alpha_section), ("fig7", _fig7_section),
                    ("stroke_choice", _stroke_section)):
        if key in claims:
            out += fn(claims[key])
            st = claims[key].get("stamp")
            if st:
                stamps.append(f"{key}: commit {st.get('commit')}, code {str(st.get('code_hash'))[:12]}, scenarios {st.get('config_hash')}, "
                              f"version {st.get('version')}, {_f(st.get('wall_time_s'), '.0f', ' s')}")
    if stamps:
        out += ["Computed at: " + "; ".join(stamps) + ".", ""]
    return "\n".join(out).rstrip() + "\n"


def embed_in_doc(doc: Path, claims: Mapping[str, Any]) -> None:
    """Replace this backend's block of ``doc`` (its markers must be there) with ``render(claims)``."""
    begin, end = block_markers(block_name(claims["meta"]))
    text = doc.read_text(encoding="utf-8")
    doc.write_text(embed(text, begin, end, render(claims).rstrip()), encoding="utf-8")


def load(path: Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text(encoding="utf-8"))
