"""The pre-flight check keeps an operator's own safe failsafe choices and replaces unsafe ones."""

from __future__ import annotations

import math

import pytest

from gcs.loop.preflight import PreflightPolicy, already_safe
from px4_contract import DllAction, GeofenceAction, OffboardLossAction

POLICY = PreflightPolicy()


@pytest.mark.parametrize(("name", "value", "safe"), [
    ("COM_OBL_RC_ACT", float(OffboardLossAction.LAND), True),      # the operator chose Land: kept
    ("COM_OBL_RC_ACT", float(OffboardLossAction.RETURN), True),
    ("NAV_DLL_ACT", 0.0, False),                                    # PX4's default: no action
    ("NAV_DLL_ACT", float(DllAction.LAND), True),
    ("GF_ACTION", float(GeofenceAction.WARNING), False),
    ("GF_ACTION", float(GeofenceAction.RETURN), True),
    ("COM_OF_LOSS_T", 1.5, True),
    ("COM_OF_LOSS_T", 0.0, False),                                  # never noticed
    ("COM_OF_LOSS_T", 10.0, False),                                 # noticed too late
    ("COM_OF_LOSS_T", math.nan, False),
    ("GF_MAX_VER_DIST", 50.0, False),                               # not a failsafe choice: always set
])
def test_already_safe(name: str, value: float, safe: bool) -> None:
    assert already_safe(name, value, POLICY) is safe
