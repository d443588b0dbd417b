"""The [operator] schema and factory, the keyboard source, and the ControllerSource contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.types import ControllerPair, Environment, SwarmView, Wall
from vr_input import (
    OPERATOR_KINDS,
    ControllerSource,
    OperatorConfigError,
    make_source,
    operator_schema,
    validate_operator,
)
from vr_input.keyboard import KeyboardSource

ENV = Environment(walls=(Wall(north_m=30.0),))
VIEW = SwarmView(0.0, np.array([[0.0, 0.0, -10.0], [2.0, 0.0, -10.0]]), np.zeros((2, 3)), ENV)


def test_schema_lists_every_kind_with_typed_defaults():
    schema = operator_schema()
    assert set(schema) == {"none", "hold", "pulse", "canyon", "shepherd", "replay", "openvr", "keyboard", "webxr",
                           "gamepad"}
    assert set(schema) == set(OPERATOR_KINDS)
    for kind, keys in schema.items():
        for key, (typ, default, description) in keys.items():
            assert typ in (float, int, bool, str, list) and description, (kind, key)
            if default is not None:
                validate_operator({"kind": kind, key: default, **({"times_s": [1.0]} if kind == "pulse" else {}),
                                   **({"file": "x"} if kind == "replay" else {})})
    assert schema["pulse"]["times_s"][1] is None  # required
    assert schema["canyon"]["latency_s"][:2] == (float, 0.3)


def test_validate_fills_defaults_and_names_the_bad_key():
    cfg = validate_operator({"kind": "pulse", "times_s": [1, 2]})
    assert cfg["times_s"] == [1.0, 2.0] and cfg["axis"] == "north" and cfg["ramp_s"] == 0.2
    assert validate_operator({}) == {"kind": "none"}
    cases = [
        ({"kind": "telepathy"}, "operator.kind: expected one of"),
        ({"kind": "pulse"}, "operator.times_s: required"),
        ({"kind": "pulse", "times_s": [1], "axiz": "east"}, "operator.axiz: unknown key"),
        ({"kind": "pulse", "times_s": [1], "axis": "sideways"}, "operator.axis"),
        ({"kind": "pulse", "times_s": "soon"}, "operator.times_s"),
        ({"kind": "hold", "pos_ned": [1, 2]}, "expected 3 numbers"),
        ({"kind": "canyon", "latency_s": -1.0}, "expected >= 0"),
        ({"kind": "canyon", "latency_s": True}, "expected float"),
        ({"kind": "replay", "file": "x", "loop": "yes"}, "expected true or false"),
        ({"kind": "hold", "normal_ned": [math.nan, 0, 0]}, "finite"),
    ]
    for cfg, message in cases:
        with pytest.raises(OperatorConfigError) as info:
            validate_operator(cfg)
        assert message in str(info.value) and "\n" not in str(info.value), cfg


@pytest.mark.parametrize("cfg", [{"kind": "none"}, {"kind": "hold"}, {"kind": "pulse", "times_s": [0.0]},
                                 {"kind": "canyon"}, {"kind": "keyboard"}])
def test_every_kind_honours_the_contract(cfg):
    src = make_source(cfg, environment=ENV, seed=0)
    assert isinstance(src, ControllerSource) and isinstance(src.name, str)
    for k in range(5):
        pair = src.sample(0.1 * k, VIEW)
        assert isinstance(pair, ControllerPair)
        for hand in pair:
            assert 0.0 <= hand.active_weight <= 1.0
            assert np.linalg.norm(hand.normal_ned) == pytest.approx(1.0)
    src.close()
    src.close()


def test_keyboard_moves_rotates_and_engages_through_calibration_and_fading():
    kb = make_source({"kind": "keyboard", "anchor": "fixed", "anchor_ned": [0, 0, -10], "fade_in_s": 0.2,
                      "step_m": 0.1}, environment=ENV, seed=0)
    assert isinstance(kb, KeyboardSource)
    pair = kb.sample(0.0, VIEW)
    assert pair.left.active_weight == 0.0 and pair.right.active_weight == 0.0
    assert pair.left.normal_ned == pytest.approx([0, 1, 0]) and pair.right.normal_ned == pytest.approx([1, 0, 0])
    kb.engage("right")
    kb.move("right", forward=2)  # 0.2 m of hand -> 2 m north at scale 10
    assert kb.sample(0.1, VIEW).right.weight == pytest.approx(0.5)
    p = kb.sample(0.2, VIEW).right
    assert p.weight == 1.0 and p.pos_ned == pytest.approx([2.0, 0.0, -10.0])
    assert p.vel_ned[0] > 0  # moving north: finite-difference velocity, filtered
    kb.rotate("right", yaw=-18)  # 18 steps of 5 deg to the right: 90 deg
    assert kb.sample(0.3, VIEW).right.normal_ned == pytest.approx([0, 1, 0], abs=1e-9)
    kb.move("left", right=1, up=1)
    kb.toggle("both")
    # both toggled: the right hand fades out at fade_out_s = 0.5 s (0.3 s later: 1 - 0.3/0.5), the
    # left one fades in at fade_in_s = 0.2 s (fully in after 0.3 s)
    pair = kb.sample(0.6, VIEW)
    assert pair.right.weight == pytest.approx(0.4) and pair.right.active_weight == pytest.approx(0.4)
    assert pair.left.weight == 1.0 and pair.left.engaged
    assert pair.left.pos_ned == pytest.approx([0.0, 1.0, -11.0])
    pair = kb.sample(0.8, VIEW)  # 0.2 s more: faded out completely, and no longer contributing
    assert pair.right.weight == 0.0 and pair.right.active_weight == 0.0 and not pair.right.engaged
    with pytest.raises(ValueError, match="third"):
        kb.move("third")


def test_docs_describe_every_kind_and_key():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "vr_input.md").read_text(encoding="utf-8")
    for kind, keys in operator_schema().items():
        assert f"`{kind}`" in text, kind
        for key in keys:
            assert f"`{key}`" in text, (kind, key)
