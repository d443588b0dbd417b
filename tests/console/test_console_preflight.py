"""Pilot test of the pre-flight panel and its override key (fake LoopPort, frozen snapshots)."""

from __future__ import annotations

import dataclasses

from console_fakes import FakePort, make_fleet, make_snapshot, wait_for

from gcs.console import make_console
from gcs.console.screens import ConsoleScreen
from gcs.console.screens.preflight_override import PreflightOverrideConfirm
from gcs.console.widgets.preflight_panel import PreflightPanel
from gcs.loop import PreflightReport, Verdict
from gcs.loop.preflight import FenceStatus

GOOD = (("COM_OF_LOSS_T", 1.0), ("COM_OBL_RC_ACT", 5.0), ("NAV_DLL_ACT", 1.0), ("GF_ACTION", 2.0))
BAD = (("COM_OF_LOSS_T", 1.0), ("COM_OBL_RC_ACT", 5.0), ("NAV_DLL_ACT", 0.0), ("GF_ACTION", 2.0))
REASON = "NAV_DLL_ACT=0: no action on data-link loss (PX4's default)"


def _panel_text(app) -> str:
    return str(app.screen.query_one(PreflightPanel).render())


async def test_the_panel_shows_each_vehicles_verdict_and_the_override_needs_the_typed_word() -> None:
    report = PreflightReport((Verdict(1, True, "", GOOD, fence=FenceStatus.UPLOADED),
                              Verdict(2, False, REASON, BAD, fence=FenceStatus.UPLOADED)))
    port = FakePort(dataclasses.replace(make_snapshot(make_fleet(2)), preflight=report))
    app = make_console(port)
    async with app.run_test(size=(140, 50)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        await wait_for(pilot, lambda: "swarm start refused" in _panel_text(app), what="preflight panel")
        text = _panel_text(app)
        assert "2 ✗" in text and "DLL_ACT 0" in text and REASON in text and "fence uploaded" in text
        await pilot.press("ctrl+g")
        await wait_for(pilot, lambda: isinstance(app.screen, PreflightOverrideConfirm), what="override dialog")
        await pilot.press("o", "k", "enter")  # not the word
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="dialog closed")
        await pilot.pause()
        assert port.actions == []
        await pilot.press("ctrl+g")
        await wait_for(pilot, lambda: isinstance(app.screen, PreflightOverrideConfirm), what="override dialog")
        await pilot.press(*"OVERRIDE", "enter")
        await wait_for(pilot, lambda: port.actions != [], what="override sent")
        assert port.actions == [("override_preflight", {"confirm": True})]
        port.snap = dataclasses.replace(port.snap, tick=port.snap.tick + 1,
                                        preflight=dataclasses.replace(report, override=True))
        await wait_for(pilot, lambda: "OVERRIDDEN" in _panel_text(app), what="override shown")


async def test_without_a_report_the_panel_says_not_checked() -> None:
    port = FakePort(make_snapshot(make_fleet(2)))
    app = make_console(port)
    async with app.run_test(size=(140, 50)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen), what="main screen")
        await wait_for(pilot, lambda: "not checked yet" in _panel_text(app), what="panel")
