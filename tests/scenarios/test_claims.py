"""The claims page: rendered from claims.json alone, verdicts by the rules in scenarios.claims
(not by wording), docs/reproduction.md's blocks current with the claims files the runs saved."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import pytest

from scenarios.claims import block_markers, block_name, embed_in_doc, fig5b_criteria, fig7_criteria, render, spearman

ROOT = Path(__file__).resolve().parents[2]


def _run(seed: int, **over) -> dict:
    run = {"seed": seed, "traversed": True, "traverse_after_engage_s": 25.0, "wall_contact_agent_steps": 0,
           "largest_group_share": 1.0, "n_groups_final": 1, "retention_met": [True, True, True, True],
           "bound_bind_fraction": 0.0, "turn_agreement": 0.5, "intrusion_median": 0.9, "autonomy_share_during": 0.2,
           "nn_ks_during": 0.2, "nn_ks_null_q95": 0.25, "nn_median_ratio": 0.9, "m_group_before": 0.7, "m_group_during": 0.3,
           "m_group_after": 0.2, "goal_speed_m_s": 2.0}
    run.update(over)
    return run


@pytest.fixture
def claims() -> dict:
    seeds = list(range(1, 11))
    return {
        "meta": {"backend": "kinematic", "command": "swarmgcs reproduce", "generated_utc": "2026-12-24 22:00 UTC",
                 "commit": "abc1234", "load_average": "1.00, 1.00, 1.00", "wall_time_s": 60.0},
        "walls": {"seeds": seeds, "rows": [{"geometry": "straight", "law": "linear", "alpha": 20.0, "runs": 10,
                                            "contact_agent_steps": [0] * 10, "min_separation_m": 0.3, "duration_s": 300.0}]},
        "fig5b": {"arms": {"shipped": [_run(s) for s in seeds]},
                  "controls": {"alpha0": [_run(s, traversed=False) for s in seeds]}},
        "alpha_curve": {"scenario": "canyon_milling_canyon_op.toml", "rows": [
            {"arm": "shipped", "alpha": a, "runs": [_run(s, goal_speed_m_s=0.1 + a) for s in seeds]} for a in (0.0, 1.0, 5.0)]},
        "fig7": {"rows": [{"sign": sign, "push": 1.0, "runs": [
            {"seed": s, "yaw_circular_mean_deg": target, "yaw_resultant": 0.9, "yaw_arithmetic_mean_deg": target * 0.8,
             "bank_ks_during": 0.9, "auto_arithmetic_mean_deg": 2.0, "auto_resultant": 0.05} for s in seeds]}
            for sign, target in (("east", 90.0), ("west", -90.0))]},
    }


def test_render_states_where_and_every_verdict(claims) -> None:
    text = render(claims)
    assert "kinematic backend" in text and "commit abc1234" in text and "load average 1.00" in text
    assert "10 trials, 0 agent-steps inside a solid → **0 in every trial**" in text
    assert "**as shipped (`canyon_milling.toml`)**, seeds 1–10: **reproduced**" in text
    assert "traversed 0/10 — as expected" in text
    assert "shipped: Spearman ρ(α, goal speed) = 1.00 → **reproduced**" in text
    # the yaw departs in every run, the bank does not stay: the joint claim fails, and says so
    assert "| +90° | 1 |" in text and "| 10/10 | 0/10 | 0/10 |" in text
    assert "Joint claim" in text and "**not reproduced** — the table is the measured frontier" in text


def test_fig5b_verdicts_follow_the_rules(claims) -> None:
    runs = claims["fig5b"]["arms"]["shipped"]
    assert all(ok for _, _, ok in fig5b_criteria(runs))
    broken = copy.deepcopy(runs)
    broken[0]["wall_contact_agent_steps"] = 1  # one agent-step in one seed fails the safety row
    rows = fig5b_criteria(broken)
    assert [ok for c, _, ok in rows if "inside a wall" in c] == [False]
    few = copy.deepcopy(runs)
    for r in few[:3]:
        r["traversed"] = False  # 7/10 < 80 %
    assert not fig5b_criteria(few)[0][2]
    two = copy.deepcopy(runs)
    for r in two[:2]:
        r["traversed"] = False  # 8/10: met
    assert fig5b_criteria(two)[0][2]
    ours = [c for c, _, _ in fig5b_criteria(runs)]
    assert all("(ours" in c for c in ours)  # every threshold here is ours, and marked so


def test_a_binding_bound_withholds_the_autonomy_figures(claims) -> None:
    for r in claims["fig5b"]["arms"]["shipped"]:
        r["bound_bind_fraction"] = 0.9
    text = render(claims)
    assert "autonomy figures withheld (a bound binds in 90% of the agent-ticks)" in text
    assert "autonomy_share_during 0.20" not in text


def test_fig7_joint_claim_needs_both_in_the_same_runs(claims) -> None:
    runs = claims["fig7"]["rows"][0]["runs"]
    assert fig7_criteria(runs, 90.0) == {"yaw": 10, "bank": 0, "both": 0, "runs": 10}
    for r in runs:
        r["bank_ks_during"] = 0.1
    assert fig7_criteria(runs, 90.0)["both"] == 10
    assert fig7_criteria(runs, -90.0)["yaw"] == 0  # a departure toward the other side is not this one
    for row in claims["fig7"]["rows"][1:]:
        for r in row["runs"]:
            r["bank_ks_during"] = 0.1
    assert "**reproduced** — the table" in render(claims)


def test_spearman() -> None:
    assert spearman([0, 1, 2, 3], [1, 2, 3, 10]) == pytest.approx(1.0)
    assert spearman([0, 1, 2, 3], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert spearman([0, 1, 2], [1, 1, 1]) is None and spearman([0, 1], [0, 1]) is None
    assert spearman([0, 1, 2, 3], [1, 1, 2, 2]) == pytest.approx(0.894427, rel=1e-5)  # ties: average ranks


def test_embed_replaces_only_its_own_block(tmp_path: Path, claims) -> None:
    doc = tmp_path / "page.md"
    k_begin, k_end = block_markers("kinematic")
    s_begin, s_end = block_markers("sitl-f450")
    doc.write_text(f"intro\n{k_begin}\nSTALE BLOCK\n{k_end}\nmiddle\n{s_begin}\nkeep me\n{s_end}\nend\n")
    embed_in_doc(doc, claims)
    text = doc.read_text()
    assert "STALE BLOCK" not in text and "keep me" in text and text.startswith("intro\n") and text.endswith("end\n")
    assert render(claims).strip() in text
    claims["meta"]["backend"] = "sitl"
    claims["meta"]["model"] = "point"
    with pytest.raises(ValueError, match="claims:sitl-point"):
        embed_in_doc(doc, claims)  # no markers for it: an error, never a silently unchanged page


def test_reproduction_page_blocks_are_the_saved_runs() -> None:
    """docs/reproduction.md's claims blocks are exactly what the saved claims files render."""
    text = (ROOT / "docs" / "reproduction.md").read_text(encoding="utf-8")
    found = re.findall(r"<!-- claims:([\w-]+):begin", text)
    assert "kinematic" in found
    for name in found:
        saved = ROOT / "docs" / "figures" / f"claims_{name}.json"
        begin, end = block_markers(name)
        embedded = text.split(begin, 1)[1].split(end, 1)[0].strip()
        if not embedded and name != "kinematic":  # not measured yet: then no numbers may be claimed for it
            assert not saved.exists(), f"{saved} exists but its block is empty: rerun with --docs"
            continue
        assert saved.exists(), f"{saved} missing: rerun swarmgcs reproduce --figures docs/figures --docs docs/reproduction.md"
        claims = json.loads(saved.read_text())
        assert block_name(claims["meta"]) == name
        assert embedded == render(claims).strip(), f"docs/reproduction.md block {name} is stale"


def test_the_stroke_rule_picks_the_most_seeds_meeting_everything_and_says_when_the_default_is_stale() -> None:
    from scenarios.claims import stroke_choice

    good, bad = _run(1), _run(1, retention_all=False)
    for r in (good, bad):
        r["retention_all"] = r.get("retention_all", True)
    choice = {"shipped": [3.0, 3.0], "rows": [
        {"stroke_m": 0.0, "stroke_speed_m_s": 0.0, "runs": [good, good]},
        {"stroke_m": 1.0, "stroke_speed_m_s": 1.0, "runs": [good, bad]},
        {"stroke_m": 3.0, "stroke_speed_m_s": 3.0, "runs": [good, good]}]}
    rows, pick = stroke_choice(choice)
    assert [r["every"] for r in rows] == [2, 1, 2]
    assert pick == [3.0, 3.0]  # a tie goes to the longer stroke, never to the unbounded law
    choice["shipped"] = [1.0, 1.0]
    text = render({"meta": {"backend": "kinematic", "tuning_seeds": True}, "stroke_choice": choice})
    assert "the default is stale" in text
    assert block_name({"backend": "kinematic", "tuning_seeds": True}) == "kinematic-tuning"
