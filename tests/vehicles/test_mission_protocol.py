"""The vehicle's mission-protocol state machine, without sockets (vehicles.mission_protocol)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from px4_contract.mavlink_enums import MavCmd, MavMissionResult, MavMissionType
from vehicles.mission_protocol import (PROTOCOL_TIMEOUT_S, RETRY_TIMEOUT_S, MissionItem, MissionServer, OutAck,
                                       OutCount, OutItem, OutRequest, OutText, PlanChanged, State)

GCS = (245, 190)
OTHER = (246, 190)
FENCE = MavMissionType.FENCE
MISSION = MavMissionType.MISSION


def item(seq: int, mtype: int = MISSION, command: int = MavCmd.NAV_WAYPOINT) -> MissionItem:
    return MissionItem(command, 6, x=473977420 + seq, y=85455940, z=5.0, seq=seq, mission_type=mtype)


def upload(server: MissionServer, items: list[MissionItem], mtype: int = MISSION, t0: float = 0.0) -> list:
    out = server.on_count(GCS, len(items), mtype, t0)
    for it in items:
        out += server.on_item(GCS, it, t0)
    return out


def acks(out: list) -> list[MavMissionResult]:
    return [o.result for o in out if isinstance(o, OutAck)]


def test_upload_requests_each_item_in_turn_then_acks_and_replaces_the_plan() -> None:
    s = MissionServer()
    out = s.on_count(GCS, 3, MISSION, 0.0)
    assert out == [OutRequest(GCS, 0, MISSION)] and s.state == State.RECEIVING
    assert s.on_item(GCS, item(0), 0.1) == [OutRequest(GCS, 1, MISSION)]
    assert s.on_item(GCS, item(1), 0.2) == [OutRequest(GCS, 2, MISSION)]
    out = s.on_item(GCS, item(2), 0.3)
    assert out == [PlanChanged(MISSION), OutAck(GCS, MavMissionResult.ACCEPTED, MISSION)]
    assert [i.seq for i in s.plans[MISSION]] == [0, 1, 2] and s.state == State.IDLE
    assert s.plan_ids[MISSION] != 0


def test_download_sends_count_then_the_requested_items_with_the_current_one_marked() -> None:
    s = MissionServer()
    upload(s, [item(0), item(1)])
    assert s.on_request_list(GCS, MISSION, 1.0) == [OutCount(GCS, 2, MISSION)]
    first = s.on_request(GCS, 0, MISSION, 1.1)
    assert isinstance(first[0], OutItem) and first[0].item.seq == 0 and first[0].item.current == 1
    assert s.on_request(GCS, 1, MISSION, 1.2)[0].item.current == 0
    assert acks(s.on_request(GCS, 2, MISSION, 1.3)) == [MavMissionResult.INVALID_SEQUENCE]
    assert s.on_ack(GCS, MISSION) == [] and s.state == State.IDLE


def test_plans_of_the_three_types_are_kept_apart_and_clear_all_clears_all() -> None:
    s = MissionServer()
    upload(s, [item(0)])
    upload(s, [item(0, FENCE, MavCmd.NAV_FENCE_CIRCLE_INCLUSION)], FENCE)
    upload(s, [item(k, MavMissionType.RALLY, MavCmd.NAV_RALLY_POINT) for k in range(2)], MavMissionType.RALLY)
    assert [len(s.plans[t]) for t in (MISSION, FENCE, MavMissionType.RALLY)] == [1, 1, 2]
    out = s.on_clear_all(GCS, FENCE)
    assert acks(out) == [MavMissionResult.ACCEPTED] and s.plans[FENCE] == () and len(s.plans[MISSION]) == 1
    out = s.on_clear_all(GCS, MavMissionType.ALL)
    assert all(s.plans[t] == () for t in (MISSION, FENCE, MavMissionType.RALLY))
    assert {o.mission_type for o in out if isinstance(o, PlanChanged)} == {MISSION, FENCE, MavMissionType.RALLY}


def test_an_empty_upload_clears_that_plan() -> None:
    s = MissionServer()
    upload(s, [item(0), item(1)])
    assert acks(s.on_count(GCS, 0, MISSION, 1.0)) == [MavMissionResult.ACCEPTED]
    assert s.plans[MISSION] == ()


def test_a_refused_item_leaves_the_old_plan_in_place() -> None:
    def only_waypoints(it: MissionItem) -> MavMissionResult:
        return MavMissionResult.ACCEPTED if it.command == MavCmd.NAV_WAYPOINT else MavMissionResult.UNSUPPORTED
    s = MissionServer(only_waypoints)
    upload(s, [item(0)])
    old = s.plans[MISSION]
    out = upload(s, [item(0), item(1, command=31337)])
    assert acks(out) == [MavMissionResult.UNSUPPORTED] and s.plans[MISSION] == old and s.state == State.IDLE


def test_a_refused_plan_leaves_the_old_plan_in_place() -> None:
    s = MissionServer(check_plan=lambda t, items: MavMissionResult.INVALID if len(items) > 1 else
                      MavMissionResult.ACCEPTED)
    upload(s, [item(0)])
    assert acks(upload(s, [item(0), item(1)])) == [MavMissionResult.INVALID] and len(s.plans[MISSION]) == 1


def test_out_of_sequence_items_are_dropped_and_the_expected_one_requested_again() -> None:
    s = MissionServer()
    s.on_count(GCS, 3, MISSION, 0.0)
    assert s.on_item(GCS, item(2), 0.1) == [OutRequest(GCS, 0, MISSION)]
    s.on_item(GCS, item(0), 0.2)
    assert s.on_item(GCS, item(0), 0.3) == []  # a duplicate is ignored
    assert s.on_item(GCS, item(1), 0.4) == [OutRequest(GCS, 2, MISSION)]


def test_too_many_items_is_no_space() -> None:
    assert acks(MissionServer().on_count(GCS, 100_000, MISSION, 0.0)) == [MavMissionResult.NO_SPACE]


def test_an_unknown_mission_type_is_unsupported() -> None:
    s = MissionServer()
    assert acks(s.on_count(GCS, 1, 7, 0.0)) == [MavMissionResult.UNSUPPORTED]
    assert acks(s.on_request_list(GCS, 7, 0.0)) == [MavMissionResult.UNSUPPORTED]


def test_a_second_client_is_refused_while_an_upload_runs() -> None:
    s = MissionServer()
    s.on_count(GCS, 2, MISSION, 0.0)
    s.on_item(GCS, item(0), 0.1)
    out = s.on_count(OTHER, 2, MISSION, 0.2)
    assert acks(out) == [MavMissionResult.ERROR] and any(isinstance(o, OutText) for o in out)
    assert acks(s.on_item(OTHER, item(1), 0.3)) == [MavMissionResult.ERROR]
    assert s.on_item(GCS, item(1), 0.4)[-1] == OutAck(GCS, MavMissionResult.ACCEPTED, MISSION)


def test_a_repeated_count_before_any_item_re_sends_the_first_request() -> None:
    s = MissionServer()
    s.on_count(GCS, 2, MISSION, 0.0)
    assert s.on_count(GCS, 2, MISSION, 0.1) == [OutRequest(GCS, 0, MISSION)]


def test_requests_are_re_sent_after_the_retry_timeout_and_the_upload_given_up_after_the_protocol_timeout() -> None:
    s = MissionServer()
    s.on_count(GCS, 2, MISSION, 0.0)
    assert s.tick(RETRY_TIMEOUT_S * 0.5) == []
    assert s.tick(RETRY_TIMEOUT_S * 1.5) == [OutRequest(GCS, 0, MISSION)]
    assert s.tick(RETRY_TIMEOUT_S * 1.7) == []  # not again until another retry period
    out = s.tick(PROTOCOL_TIMEOUT_S + 0.01)
    assert out == [OutText("Operation timeout")] and s.state == State.IDLE and s.plans[MISSION] == ()


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 20), order=st.randoms(use_true_random=False),
       losses=st.lists(st.booleans(), min_size=0, max_size=200))
def test_an_upload_over_a_lossy_link_with_retries_ends_with_exactly_the_items_sent(n, order, losses) -> None:
    """Whatever the client's requests and items lose on the way (the server re-requests on its
    timer), the plan that is finally accepted is the one sent, in order."""
    s = MissionServer()
    sent = [item(k) for k in range(n)]
    loss = iter(losses)
    t = 0.0
    out = s.on_count(GCS, n, MISSION, t)
    for _ in range(10_000):
        acked = [o for o in out if isinstance(o, OutAck)]
        if acked:
            assert acked[0].result == MavMissionResult.ACCEPTED
            break
        reply: list = []
        for o in out:
            if isinstance(o, OutRequest) and not next(loss, False):  # request lost?
                if not next(loss, False):  # item lost?
                    reply += s.on_item(GCS, sent[o.seq], t)
        t += 0.1
        out = reply + s.tick(t)
    else:
        raise AssertionError("upload never finished")
    assert s.plans[MISSION] == tuple(sent)
