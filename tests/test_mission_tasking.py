"""Tasking and operator commands without JSBSim (real planner and allocator in an empty
threat field, a recording arrival coordinator): losses, jammer hand-over, fuel, and the
GCS RTL of a striker before its strike (issue 13 defect)."""

from __future__ import annotations

import numpy as np
import pytest
from mission_fakes import FakeMember, kinds, make_ctx, mini_spec

from decision.threats import ThreatField
from uavsim.mission.allocator import SatisficingAllocator
from uavsim.mission.commands import OperatorCommands
from uavsim.mission.flying import TaskFlight
from uavsim.mission.planner import MissionPlanner
from uavsim.mission.spec import TargetSpec
from uavsim.mission.tasking import Tasking


class RecordingArrival:
    def __init__(self) -> None:
        self.coordinated: list[str] = []

    def coordinate(self, tid):
        self.coordinated.append(tid)

    def hold_speed(self, task, tracker, pos, t_s):
        pass


def _mission(positions, classes, targets):
    spec = mini_spec(
        threats=ThreatField(),
        targets=tuple(TargetSpec(t, np.array(p, float), v, 1) for t, p, v in targets),
    )
    members = [FakeMember(k + 1, p) for k, p in enumerate(positions)]
    ctx, log, routes = make_ctx(members, classes, spec)
    planner = MissionPlanner(ctx, lambda: None)
    alloc = SatisficingAllocator(ctx, planner, lambda: None)
    flight = TaskFlight(ctx, planner)
    arrival = RecordingArrival()
    tasking = Tasking(ctx, alloc, arrival, flight)
    return ctx, log, tasking, alloc, arrival


def _split_all(ctx, tasking):
    """Allocate from where they are and leave formation (as at the split)."""
    cands = [(u, ctx.member(u).state.pos_enu_m, 0.0) for u, t in ctx.tasks.items() if t.cls == "B"]
    tasking.allocator.allocate_strikers(cands, reason="initial allocation")
    for u, t in ctx.tasks.items():
        m = ctx.member(u)
        if t.role == "striker":
            tasking.flight.send(t, m, m.state, tasking.flight.aim(t), "to target", "hold_until_eta")
        else:
            t.phase = "hold"
            t.hold_point = m.state.pos_enu_m.copy()


def test_gcs_rtl_of_a_striker_gives_its_target_to_another_striker():
    """Issue 13: 'UAV 6 aborted (GCS command) before striking T1: ... UAV 6 -> T1'. The UAV
    sent home must not be a candidate of the re-allocation its abort causes."""
    ctx, log, tasking, _, arrival = _mission(
        [[0.0, 0.0, 2000.0], [-3000.0, 0.0, 2000.0]], {1: "B", 2: "B"}, [("T1", [5000.0, 0.0, 0.0], 1.0)]
    )
    _split_all(ctx, tasking)
    assert ctx.tasks[1].target == "T1" and ctx.tasks[2].role == "reserve"  # the nearer one strikes
    ops = OperatorCommands(ctx, tasking)
    assert ops.handle("rtl", 1, "GCS command")
    assert ctx.tasks[1].phase == "egress" and ctx.tasks[1].target is None
    assert ctx.tasks[2].target == "T1" and ctx.targets["T1"].assigned == [2]
    realloc = [e for e in log if e[1] == "reallocation"]
    assert realloc and "UAV 1 ->" not in realloc[-1][2] and "UAV 2 -> T1" in realloc[-1][2]
    assert arrival.coordinated == ["T1"]


def test_operator_commands_unknown_or_dead_are_not_handled():
    ctx, _, tasking, _, _ = _mission([[0.0, 0.0, 2000.0]], {1: "B"}, [("T1", [5000.0, 0.0, 0.0], 1.0)])
    ops = OperatorCommands(ctx, tasking)
    assert not ops.handle("flip", 1, "x") and not ops.handle("rtl", 99, "x")
    ctx.member(1).state.status = "lost"
    assert not ops.handle("rtl", 1, "x")
    seen = []
    ops.register("loiter", lambda uid, why, **p: seen.append((uid, p)) or True)
    ctx.member(1).state.status = "ok"
    assert ops.handle("loiter", 1, "GCS", radius_m=500.0) and seen == [(1, {"radius_m": 500.0})]


def test_lost_striker_is_recorded_and_its_target_reallocated():
    ctx, log, tasking, _, _ = _mission(
        [[0.0, 0.0, 2000.0], [-3000.0, 0.0, 2000.0]], {1: "B", 2: "B"}, [("T1", [5000.0, 0.0, 0.0], 1.0)]
    )
    _split_all(ctx, tasking)
    ctx.t_s = 42.0
    tasking.lose(1, "shot down", 42.0)
    assert ctx.losses == [{"uav": 1, "cause": "shot down", "t_s": 42.0}]
    assert ctx.fleet.marked[-1] == (1, "lost", "shot down") and ctx.tasks[1].phase == "done"
    assert ctx.tasks[2].target == "T1"
    assert kinds(log).count("uav_lost") == 1


def test_nearest_reserve_jammer_takes_over_a_lost_jammers_station():
    ctx, log, tasking, _, _ = _mission(
        [[0.0, 0.0, 2000.0], [0.0, 1000.0, 2000.0], [0.0, 9000.0, 2000.0]],
        {1: "A", 2: "A", 3: "A"},
        [("T1", [5000.0, 0.0, 0.0], 1.0)],
    )
    t = ctx.tasks
    t[1].role, t[1].radar, t[1].station, t[1].phase = (
        "jammer",
        "R1",
        np.array([0.0, 500.0, 2000.0]),
        "station",
    )
    for u in (2, 3):
        t[u].phase = "hold"
    tasking.lose(1, "shot down", 1.0)
    assert t[2].role == "jammer" and t[2].radar == "R1" and t[3].role == "reserve"
    assert t[2].phase == "ingress" and t[2].station[2] == ctx.layer_alt[2]


def test_low_fuel_sends_the_uav_home_and_out_of_the_strike():
    ctx, log, tasking, _, _ = _mission(
        [[20_000.0, 0.0, 2000.0], [-3000.0, 0.0, 2000.0]],
        {1: "B", 2: "B"},
        [("T1", [21_000.0, 0.0, 0.0], 1.0)],
    )
    _split_all(ctx, tasking)
    assert ctx.tasks[1].target == "T1"
    st = ctx.member(1).state
    st.t_s, st.fuel_kg = 100.0, 0.1  # burnt 9.9 kg in 100 s, 20 km from home: cannot make it
    ctx.member(2).state.t_s = 100.0
    ctx.member(2).state.fuel_kg = 10.0
    tasking.check_fuel({u: ctx.member(u).state for u in (1, 2)})
    assert "low_fuel" in kinds(log) and ctx.tasks[1].phase == "egress"
    assert ctx.tasks[2].target == "T1"


def _released_miss(ctx, tasking, uid, tid, t_s):
    """The engagement model reports ``uid``'s release on ``tid`` and a miss."""
    from uavsim.mission.engagement import EngagementEvent

    tasking.on_engagement(
        t_s,
        [
            EngagementEvent(t_s, "weapon_released", uid, "rel", target_id=tid),
            EngagementEvent(t_s, "target_missed", uid, "miss", target_id=tid),
        ],
    )


def test_reattack_after_the_bda_delay_with_munitions_left():
    """Issue 15 item 5: two munitions; after a miss and bda_delay_s the same striker is sent
    back (wave 1), re-armed, and its arrival re-coordinated; with one munition it goes home."""
    import dataclasses

    for munitions, expect_wave in ((2, 1), (1, 0)):
        ctx, log, tasking, _, arrival = _mission(
            [[4000.0, 0.0, 2000.0]], {1: "B"}, [("T1", [5000.0, 0.0, 0.0], 1.0)]
        )
        ctx.spec = dataclasses.replace(ctx.spec, munitions=munitions, bda_delay_s=20.0)
        ctx.tasks[1].munitions = munitions
        rearmed: list[int] = []
        tasking.rearm = rearmed.append
        _split_all(ctx, tasking)
        _released_miss(ctx, tasking, 1, "T1", 100.0)
        assert ctx.tasks[1].released and ctx.tasks[1].munitions == munitions - 1
        tasking.flight.go_home_uid(1, "target done")  # what TaskFlight does after a release
        tasking.check_bda(119.9)
        assert ctx.targets["T1"].wave == 0
        tasking.check_bda(120.0)
        tgt = ctx.targets["T1"]
        assert tgt.wave == expect_wave
        if expect_wave:
            assert rearmed == [1] and not ctx.tasks[1].released and ctx.tasks[1].wave == 1
            assert ctx.tasks[1].target == "T1" and ctx.tasks[1].phase == "hold"  # waits for its t_a
            assert arrival.coordinated == ["T1"] and "reattack" in kinds(log)
        else:
            assert ctx.spec.reattack is False and ctx.tasks[1].phase == "egress" and not rearmed


def test_no_reattack_of_a_destroyed_target_or_while_a_striker_is_inbound():
    import dataclasses

    ctx, log, tasking, _, arrival = _mission(
        [[4000.0, 0.0, 2000.0], [0.0, 0.0, 2000.0]], {1: "B", 2: "B"}, [("T1", [5000.0, 0.0, 0.0], 1.0)]
    )
    ctx.spec = dataclasses.replace(ctx.spec, munitions=2)
    for u in (1, 2):
        ctx.tasks[u].munitions = 2
    ctx.targets["T1"].demand = 2
    _split_all(ctx, tasking)
    ctx.targets["T1"].assigned[:] = [1, 2]
    for u in (1, 2):
        ctx.tasks[u].role, ctx.tasks[u].target = "striker", "T1"
    _released_miss(ctx, tasking, 1, "T1", 100.0)
    tasking.check_bda(130.0)  # UAV 2 is still inbound: its own pass decides
    assert ctx.targets["T1"].wave == 0 and ctx.targets["T1"].bda_at is None
    ctx.targets["T1"].destroyed_t, ctx.targets["T1"].bda_at = 140.0, 150.0
    tasking.check_bda(150.0)
    assert ctx.targets["T1"].wave == 0 and "reattack" not in kinds(log)


def test_routes_after_the_split_start_on_each_uavs_own_layer():
    # Two strikers of one target, at the same height when the group splits (the join left
    # them there), get routes on their own layers (40 m apart in make_ctx) down to their own
    # stack levels over the target: never the same level on the way in.
    ctx, log, tasking, alloc, arrival = _mission(
        [(-3000.0, 0.0, 2119.0), (-3000.0, 120.0, 2119.0)],
        {1: "B", 2: "B"},
        [("T1", (4000.0, 0.0, 0.0), 1.0)],
    )
    for t in ctx.tasks.values():
        t.role, t.target = "striker", "T1"
    for u in (1, 2):
        m, t = ctx.member(u), ctx.tasks[u]
        tasking.flight.send(t, m, m.state, tasking.flight.aim(t), "to target", "ingress")
    w1, w2 = (ctx.tasks[u].route.waypoints for u in (1, 2))
    assert w1[0, 2] == ctx.layer_alt[1] and w2[0, 2] == ctx.layer_alt[2]
    # every waypoint of one at least 30 m below every waypoint of the other: no crossing
    assert w2[:, 2].min() - w1[:, 2].max() >= 30.0, (w1[:, 2], w2[:, 2])


def test_striker_within_the_commit_window_keeps_its_target_in_a_reallocation():
    """Issue 11 (paper scenario 1, wind from 105 deg): T1 destroyed at 1854.8 s re-allocated
    the pair of T4 4 s before its t_a, and T4 was struck 40.6 s apart. A striker within
    ``commit_window_s`` of its arrival keeps its target; with the window at 0 the freed
    striker takes T2 from it (the old behaviour, so this test can fail)."""
    import dataclasses

    for window_s in (60.0, 0.0):
        ctx, log, tasking, alloc, arrival = _mission(
            [[0.0, 0.0, 2000.0], [1000.0, 3000.0, 2000.0]],
            {1: "B", 2: "B"},
            [("T1", [5000.0, 0.0, 0.0], 1.0), ("T2", [5000.0, 3000.0, 0.0], 1.0)],
        )
        ctx.spec = dataclasses.replace(ctx.spec, commit_window_s=window_s)
        _split_all(ctx, tasking)
        assert ctx.tasks[1].target == "T1" and ctx.tasks[2].target == "T2"
        ctx.t_s = 1854.8
        ctx.tasks[2].t_a = ctx.targets["T2"].t_a = 1858.7
        ctx.tasks[1].t_a = 1854.8  # at its arrival too, but its target is gone: it is freed
        ctx.targets["T1"].destroyed_t = 1854.8
        phase2 = ctx.tasks[2].phase
        tasking.free_strikers("T1")
        if window_s:
            assert ctx.tasks[2].target == "T2" and ctx.targets["T2"].assigned == [2]
            assert ctx.tasks[2].phase == phase2 and arrival.coordinated == []
            held = [e for e in log if e[1] == "reallocation" and "keep T2" in e[2]]
            assert held and "UAVs [2]" in held[0][2]
        else:
            assert ctx.tasks[1].target == "T2" and ctx.tasks[2].target is None
            assert arrival.coordinated == ["T2"]
        assert ctx.tasks[int(window_s == 0.0) + 1].phase == "egress"


def _height_at(wps: np.ndarray, to_go_m: float) -> float:
    """Reference: the height of a waypoint route (linear in along-route distance between
    waypoints) ``to_go_m`` before its end, by walking the legs back from the end."""
    left = to_go_m
    for a, b in zip(wps[::-1][1:], wps[::-1][:-1]):
        leg = float(np.hypot(*(b[:2] - a[:2])))
        if left <= leg:
            return float(b[2] + (a[2] - b[2]) * left / leg)
        left -= leg
    return float(wps[0, 2])


def test_hold_layer_until_keeps_the_layer_then_ramps_over_the_last_join_distance():
    from uavsim.mission.flying import hold_layer_until

    # planner's profile: a steady climb from the layer (1720 m) to the stack level (2000 m)
    wps = np.array([[0.0, 0.0, 1720.0], [9000.0, 0.0, 1800.0], [9000.0, 7000.0, 2000.0]])
    out = hold_layer_until(wps, 1720.0, 8000.0)
    assert len(out) == 4 and np.allclose(out[:, :2], [[0, 0], [8000, 0], [9000, 0], [9000, 7000]])
    for to_go in (16000.0, 12000.0, 8000.0, 7000.0, 3000.0, 0.0):
        want = 1720.0 if to_go >= 8000.0 else 2000.0 - 280.0 * to_go / 8000.0
        assert _height_at(out, to_go) == pytest.approx(want, abs=1e-9)
    # a route shorter than the join distance (a re-plan on the way in) ramps from where it is
    short = np.array([[0.0, 0.0, 1900.0], [4000.0, 0.0, 2000.0]])
    np.testing.assert_allclose(hold_layer_until(short, 1720.0, 8000.0), short)
    np.testing.assert_allclose(hold_layer_until(wps, 1720.0, 0.0), wps)  # off: unchanged


def test_stack_join_flies_striker_routes_on_their_layers():
    import dataclasses

    ctx, log, tasking, _, _ = _mission(
        [[0.0, 0.0, 2000.0], [0.0, 100.0, 2040.0]], {1: "B", 2: "B"}, [("T1", [20000.0, 0.0, 0.0], 1.0)]
    )
    ctx.spec = dataclasses.replace(ctx.spec, stack_join_m=5000.0)
    ctx.layer_alt.update({1: 2000.0, 2: 2040.0})
    ctx.targets["T1"].demand = 2
    _split_all(ctx, tasking)
    for u in (1, 2):
        wps = np.asarray(ctx.tasks[u].tracker.waypoints)
        aim = tasking.flight.aim(ctx.tasks[u])
        assert wps[-1, 2] == pytest.approx(aim[2])
        d = np.hypot(*np.diff(wps[:, :2], axis=0).T)
        to_go = np.concatenate([np.cumsum(d[::-1])[::-1], [0.0]])
        assert np.all(wps[to_go >= 5000.0, 2] == ctx.layer_alt[u])  # on the layer until 5 km out
        assert _height_at(wps, 2500.0) == pytest.approx(0.5 * (ctx.layer_alt[u] + aim[2]), abs=1e-6)


def test_a_re_attack_arrival_keeps_the_first_strikes_coordination():
    """A striker's re-attack (wave 1) is recorded with its wave; the coordination its first
    strike flew (which groups the first strike's arrival spread) is not overwritten."""
    ctx, log, tasking, _, _ = _mission([[0.0, 0.0, 2000.0]], {1: "B"}, [("T1", [5000.0, 0.0, 0.0], 1.0)])
    _split_all(ctx, tasking)
    task, m = ctx.tasks[1], ctx.member(1)
    tgt = ctx.targets["T1"]
    task.phase, task.coordination = "ingress", 1
    m.state.pos_enu_m = np.array([5000.0 - 0.5 * ctx.spec.release_range_m, 0.0, 2000.0])
    tasking.flight.fly(task, m, m.state, 100.0, 0.05)
    assert tgt.arrivals == {1: 100.0} and tgt.arrival_coordination == {1: 1}
    task.wave, task.coordination, task.phase = 1, 2, "ingress"  # re-attack: a new coordination
    tasking.flight.fly(task, m, m.state, 300.0, 0.05)
    assert tgt.wave_arrivals == {1: {1: 300.0}}
    assert tgt.arrivals == {1: 100.0} and tgt.arrival_coordination == {1: 1}
    assert [e for e in log if e[1] == "arrival"][-1][3] == 1  # logged for UAV 1


def _pair_on_t1(offsets_m):
    """Two strikers of one demand-2 target T1 at (5000, 0), each ``offsets_m[k]`` outside
    its release circle (negative: inside), flying the same coordination."""
    spec = mini_spec(
        threats=ThreatField(),
        targets=(
            TargetSpec("T1", np.array([5000.0, 0.0, 0.0]), 3.0, 2),
            TargetSpec("T2", np.array([9000.0, 4000.0, 0.0]), 0.5, 1),  # where a freed one goes
        ),
    )
    members = [FakeMember(1, [0.0, 0.0, 2000.0]), FakeMember(2, [0.0, 300.0, 2000.0])]
    ctx, log, _ = make_ctx(members, {1: "B", 2: "B"}, spec)
    planner = MissionPlanner(ctx, lambda: None)
    flight = TaskFlight(ctx, planner)
    tasking = Tasking(ctx, SatisficingAllocator(ctx, planner, lambda: None), RecordingArrival(), flight)
    _split_all(ctx, tasking)
    r = ctx.spec.release_range_m
    for u, off in zip((1, 2), offsets_m):
        task, m = ctx.tasks[u], ctx.member(u)
        assert task.target == "T1"
        task.phase, task.coordination = "ingress", 1
        m.state.pos_enu_m = np.array([5000.0 - (r + off), 0.0, 2000.0])
    return ctx, log, tasking


def _strike_hits(ctx, tasking, t_s):
    """UAV 1 releases and destroys T1 in this engagement step (before anyone flies it)."""
    from uavsim.mission.engagement import EngagementEvent

    ctx.t_s = t_s
    tasking.on_engagement(
        t_s,
        [
            EngagementEvent(t_s, "weapon_released", 1, "UAV 1 releases", target_id="T1"),
            EngagementEvent(t_s, "target_destroyed", 1, "T1 destroyed", target_id="T1"),
        ],
    )


def _fly_both(ctx, tasking, t_s):
    for u in (1, 2):
        tasking.flight.fly(ctx.tasks[u], ctx.member(u), ctx.member(u).state, t_s, 0.05)


def test_a_wingman_at_the_circle_when_the_first_release_hits_still_arrives():
    """The engagement resolves a strike before the strikers fly the tick: the wingman that
    reached the circle in the same step was re-tasked unseen, and a coordinated pair whose
    first release hit reported no spread (paper scenario 2's T1 on every seed)."""
    from uavsim.mission.report import coordinated_spread

    ctx, log, tasking = _pair_on_t1([-1.0, -0.5])
    _strike_hits(ctx, tasking, 1241.6)
    assert ctx.tasks[2].target != "T1"  # freed and re-tasked by the destruction
    _fly_both(ctx, tasking, 1241.6)
    tgt = ctx.targets["T1"]
    assert tgt.arrivals == {1: 1241.6, 2: 1241.6}
    assert tgt.arrival_coordination == {1: 1, 2: 1}
    assert coordinated_spread(tgt.arrivals, tgt.arrival_coordination) == 0.0


def test_a_freed_wingman_arrives_if_it_crosses_soon_and_not_after_the_window():
    from uavsim.mission.flying import FREED_ARRIVAL_WINDOW_S

    ctx, _, tasking = _pair_on_t1([-1.0, 30.0])  # the wingman 1 s behind at 30 m/s
    _strike_hits(ctx, tasking, 100.0)
    _fly_both(ctx, tasking, 100.0)
    assert ctx.targets["T1"].arrivals == {1: 100.0}  # not there yet
    m2 = ctx.member(2)
    m2.state.pos_enu_m = m2.state.pos_enu_m + np.array([30.5, 0.0, 0.0])
    _fly_both(ctx, tasking, 101.0)
    assert ctx.targets["T1"].arrivals == {1: 100.0, 2: 101.0}
    assert ctx.tasks[2].freed_from is None  # looked for once

    ctx, _, tasking = _pair_on_t1([-1.0, 30.0])
    _strike_hits(ctx, tasking, 100.0)
    _fly_both(ctx, tasking, 100.0)
    m2 = ctx.member(2)
    m2.state.pos_enu_m = m2.state.pos_enu_m + np.array([30.5, 0.0, 0.0])
    _fly_both(ctx, tasking, 100.0 + FREED_ARRIVAL_WINDOW_S + 0.05)  # too late: it has turned away
    assert ctx.targets["T1"].arrivals == {1: 100.0}
    assert ctx.tasks[2].freed_from is None
