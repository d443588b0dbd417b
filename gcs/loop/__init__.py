"""The composition root: the fixed-rate loop, group actions, logging and the ``Gcs`` facade.

The console and the scenario runner use ``Gcs`` (see ``api``) and read ``LoopSnapshot``s."""

from gcs.link import Fleet, LinkConfig, LinkEvent
from gcs.loop.actions import ActionRow, GroupResult, KillMethod
from gcs.loop.api import Gcs, GcsConfig
from gcs.loop.preflight import PreflightPolicy, PreflightReport, Verdict
from gcs.loop.runner import LoopConfig, LoopEvent, LoopSnapshot, SwarmLoop

__all__ = ["ActionRow", "Fleet", "Gcs", "GcsConfig", "GroupResult", "KillMethod", "LinkConfig", "LinkEvent",
           "PreflightPolicy", "PreflightReport", "Verdict",
           "LoopConfig", "LoopEvent", "LoopSnapshot", "SwarmLoop"]
