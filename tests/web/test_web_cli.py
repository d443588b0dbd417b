"""``swarmgcs view``'s bad input: one line on stderr, exit status 2, nothing started."""

from __future__ import annotations

import pytest

from apps.cli import main


@pytest.mark.parametrize(("args", "says"), [
    (["--embedded", "2", "--host", "0.0.0.0"], "--host 0.0.0.0: beyond loopback; add --allow-remote"),
    ([], "say where the vehicles are"),
    (["--embedded", "0"], "--embedded: expected 1..254"),
    (["--embedded", "2", "--rate-hz", "500"], "--rate-hz: expected 1..120"),
    (["--embedded", "2", "--scenario", "no/such.toml"], "no/such.toml"),
    (["--embedded", "2", "--ticklog-segment-mb", "8", "--tlog-segment-mb", "4"],
     "--tlog-segment-mb, --ticklog-segment-mb: the view writes no tlogs and no tick log"),
])
def test_bad_input_exits_2_with_one_line(args, says, capsys):
    assert main(["view", *args]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarmgcs view: ") and says in lines[0], err
    assert out == ""
