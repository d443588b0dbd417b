"""The NASA Task Load Index after a trial: six scales, each a whole number from 0 to 100
(Hart & Staveland 1988; the raw-TLX form, without the pairwise weighting), saved beside the trial
as ``tlx.json`` with the keys mental, physical, temporal, performance, effort, frustration."""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["TLX_KEYS", "TLX_QUESTIONS", "TlxError", "ask_tlx", "check_tlx"]

TLX_KEYS = ("mental", "physical", "temporal", "performance", "effort", "frustration")
TLX_QUESTIONS = {
    "mental": "Mental demand: how mentally demanding was the task?",
    "physical": "Physical demand: how physically demanding was the task?",
    "temporal": "Temporal demand: how hurried or rushed was the pace of the task?",
    "performance": "Performance: how unsuccessful (100) or successful (0) were you?",
    "effort": "Effort: how hard did you have to work to reach your level of performance?",
    "frustration": "Frustration: how insecure, discouraged, irritated, stressed or annoyed were you?",
}


class TlxError(ValueError):
    """A TLX answer that is not a whole number in 0..100; the text names the scale."""


def check_tlx(values: dict[str, object]) -> dict[str, int]:
    if set(values) != set(TLX_KEYS):
        raise TlxError(f"tlx: expected exactly the keys {', '.join(TLX_KEYS)}")
    out = {}
    for key in TLX_KEYS:
        v = values[key]
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 100:
            raise TlxError(f"tlx.{key}: expected a whole number 0..100, got {v!r}")
        out[key] = v
    return out


def ask_tlx(ask: Callable[[str], str], say: Callable[[str], None] = print, tries: int = 3) -> dict[str, int]:
    """Ask the six scales with ``ask`` (``input``); an answer that is not 0..100 is asked again
    (at most ``tries`` times, then ``TlxError``)."""
    say("NASA-TLX: rate each scale from 0 (very low) to 100 (very high).")
    out: dict[str, int] = {}
    for key in TLX_KEYS:
        for _ in range(tries):
            text = ask(f"  {TLX_QUESTIONS[key]} [0-100] ").strip()
            try:
                value = int(text)
            except ValueError:
                value = -1
            if 0 <= value <= 100:
                out[key] = value
                break
            say(f"  {text!r} is not a whole number from 0 to 100")
        else:
            raise TlxError(f"tlx.{key}: no whole number 0..100 after {tries} tries")
    return check_tlx(out)  # type: ignore[arg-type]
