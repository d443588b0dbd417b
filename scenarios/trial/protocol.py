"""The protocol: one practice run, then N trials on seeds drawn in order from a fixed list.

The list is the same for every subject and operator, so trial k of one subject and trial k of
another (and of the scripted baseline) fly the same spawn and the same noise draw: differences
between them are the operator's. The practice run's seed is not in the list, so nobody practises
on a trial's swarm. Lists longer than ``TRIAL_SEEDS`` are refused rather than repeated.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PRACTICE_SEED", "TRIAL_SEEDS", "TrialPlan", "plan_trials"]

PRACTICE_SEED = 900
TRIAL_SEEDS: tuple[int, ...] = (1101, 1102, 1103, 1104, 1105, 1106, 1107, 1108, 1109, 1110,
                                1111, 1112, 1113, 1114, 1115, 1116, 1117, 1118, 1119, 1120)


@dataclass(frozen=True, slots=True)
class TrialPlan:
    index: int  # 0: the practice run, then 1..N
    seed: int
    practice: bool

    @property
    def name(self) -> str:
        return f"trial-{self.index:02d}-{'practice-' if self.practice else ''}seed{self.seed}"


def plan_trials(trials: int, practice: bool = True) -> list[TrialPlan]:
    if not 1 <= trials <= len(TRIAL_SEEDS):
        raise ValueError(f"--trials: expected 1..{len(TRIAL_SEEDS)} (the documented seed list), got {trials}")
    out = [TrialPlan(0, PRACTICE_SEED, True)] if practice else []
    return out + [TrialPlan(k + 1, seed, False) for k, seed in enumerate(TRIAL_SEEDS[:trials])]
