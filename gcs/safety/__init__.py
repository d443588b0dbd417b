"""The safety layer: pure filters on velocity setpoints, applied after Couzin and influence.

No I/O, no asyncio: arrays in, arrays out (see ``filters``)."""

from gcs.safety.filters import (
    SafetyConfig,
    SafetyResult,
    apply_safety,
    apply_safety_reference,
    clamp_speed,
    dead_reckon,
    fence_clamp,
    loss_margin,
    separation_filter,
    wall_bounds,
)

__all__ = ["SafetyConfig", "SafetyResult", "apply_safety", "apply_safety_reference", "clamp_speed", "dead_reckon", "fence_clamp", "loss_margin",
           "separation_filter", "wall_bounds"]
