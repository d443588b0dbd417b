"""The claims page: rendered from claims.json alone, verdicts by rule, docs/reproduction.md's
blocks current with the claims files the runs saved beside the figures."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import pytest

from scenarios.claims import block_markers, block_name, embed_in_doc, fig5b_verdict, render

ROOT = Path(__file__).resolve().parents[2]
SMALL = Path(__file__).resolve().parent / "data" / "claims_small.json"


@pytest.fixture
def claims() -> dict:
    return json.loads(SMALL.read_text())


def test_render_states_backend_seeds_and_every_measured_number(claims) -> None:
    text = render(claims)
    assert "kinematic backend" in text and "`swarmgcs reproduce --seeds 2`" in text and "load average 1.00" in text
    assert "traversed in 0/2, seeds 1, 2" in text  # Fig. 5a
    assert "pulse +8 m: centroid +7.5 m; pulse -8 m: centroid -6.0 m" in text
    assert "n_groups_max = 1 (one group throughout): 1, 2 (**not met**)" in text  # measured per run, not n_groups_final
    assert "0 wall breaches: 3 (**not met**)" in text
    assert "traversed in ≥ 2/2: 1/2 (**not met**)" in text
    assert "contradicts the paper: not every target met" in text
    assert re.search(r"\| 5 \| 0\.3 \| 50% \| 61\.0 s \| 0\.77 ± 0\.00 \| 0\.53 ± 0\.10 \|", text)  # the trade-off row
    assert "pulse toward +90°: arithmetic mean +75°" in text and "| agrees |" in text
    assert "no attitude" in text  # kinematic: roll and pitch are not claimed


def test_verdicts_follow_the_rules_not_the_wording(claims) -> None:
    good = copy.deepcopy(claims)
    for r in good["fig5b"]["runs"]:
        r.update(traversed=True, m_group_during=0.5, n_groups_max=1, agents_breached_wall=0)
    assert all(ok for _, _, ok in fig5b_verdict(good["fig5b"]["runs"], "kinematic"))
    assert "| agrees |" in render(good).split("Fig. 5b")[1].split("\n")[0]
    sitl = copy.deepcopy(good)
    sitl["meta"].update(backend="sitl", model="f450", speed_factor=2.0)
    for r in sitl["fig5b"]["runs"]:
        r["vehicles_lost"] = 1
    verdict = fig5b_verdict(sitl["fig5b"]["runs"], "sitl")
    assert verdict[-1][0] == "vehicles_lost = 0" and not verdict[-1][2]
    assert "16 `f450` vehicles over MAVLink, speed factor 2" in render(sitl)
    # the yaw row judges by YAW_DEPART_DEG: a window that stays near 0 does not depart
    still = copy.deepcopy(claims)
    still["fig7"]["yaw_pulses"][0]["guided_arith_deg"] = 5.0
    assert "contradicts the paper" in render(still).split("Fig. 7")[1].split("\n")[0]


def test_embed_replaces_only_its_own_block(tmp_path: Path, claims) -> None:
    doc = tmp_path / "page.md"
    k_begin, k_end = block_markers("kinematic")
    s_begin, s_end = block_markers("sitl-f450")
    doc.write_text(f"intro\n{k_begin}\nold\n{k_end}\nmiddle\n{s_begin}\nkeep me\n{s_end}\nend\n")
    embed_in_doc(doc, claims)
    text = doc.read_text()
    assert "old" not in text and "keep me" in text and text.startswith("intro\n") and text.endswith("end\n")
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
