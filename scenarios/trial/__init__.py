"""Trials an HSI study can run: a protocol of runs per subject and operator, each in its own
directory and replayable, with an optional NASA-TLX after each, and a report across subjects
(``swarmgcs trial run`` / ``swarmgcs trial report``; docs/trials.md)."""

from .protocol import PRACTICE_SEED, TRIAL_SEEDS, TrialPlan, plan_trials
from .report import collect_trials, write_report
from .runner import SCRIPTED_KINDS, TrialError, run_protocol
from .tlx import TLX_KEYS, TlxError, ask_tlx

__all__ = ["PRACTICE_SEED", "SCRIPTED_KINDS", "TLX_KEYS", "TRIAL_SEEDS", "TlxError", "TrialError", "TrialPlan",
           "ask_tlx", "collect_trials", "plan_trials", "run_protocol", "write_report"]
