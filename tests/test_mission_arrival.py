"""EtaArrivalCoordinator without JSBSim: the schedules it sets against the arrival-time
arithmetic of eqs. 1-6 (distance / speed, plus holding orbits), the in-flight speed hold
against its formula, and an infeasible deadline sending the strikers home."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from mission_fakes import FakeMember, kinds, make_ctx, mini_spec

from decision.threats import ThreatField
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.arrival import ETA_SPEED_MARGIN_MPS, EtaArrivalCoordinator

TGT = np.array([2600.0, -1300.0, 0.0])


def _ctx(dists, **spec_changes):
    spec = mini_spec(threats=ThreatField(), **spec_changes)
    members = [FakeMember(k + 1, [TGT[0] - d, TGT[1], 2000.0]) for k, d in enumerate(dists)]
    ctx, log, _ = make_ctx(members, {m.id: "B" for m in members}, spec)
    for m in members:
        t = ctx.tasks[m.id]
        t.role, t.target, t.phase = "striker", "T1", "hold"
        t.tracker = RouteTracker(m.autopilot, np.array([m.state.pos_enu_m, [*TGT[:2], 2000.0]]), 38.0)
        ctx.targets["T1"].assigned.append(m.id)
    home: list[tuple[int, str]] = []
    return ctx, log, EtaArrivalCoordinator(ctx, lambda u, why: home.append((u, why))), home


def test_both_strikers_arrive_at_the_common_t_a():
    # arrival windows [len/v_max', len/v_min'] overlap: 3750 m -> 78-104 s, 4750 m -> 99-132 s
    ctx, log, arr, home = _ctx([4000.0, 5000.0])
    ctx.t_s = 100.0
    arr.coordinate("T1")
    spec = ctx.spec
    t_a = ctx.targets["T1"].t_a
    assert t_a is not None and not home
    loop = 2.0 * math.pi * spec.jammer_orbit_radius_m
    for u, d in ((1, 4000.0), (2, 5000.0)):
        task = ctx.tasks[u]
        assert task.phase == "ingress" and task.t_a == t_a
        v = task.tracker.speed_override_mps
        assert (
            spec.v_min_mps + ETA_SPEED_MARGIN_MPS - 1e-9 <= v <= spec.v_max_mps - ETA_SPEED_MARGIN_MPS + 1e-9
        )
        orbits = 0 if task.loiter_until is None else round((task.loiter_until - 100.0) * v / loop)
        # eq. 1-3: arrival = (route length to the release circle + orbits) / speed
        assert (d - spec.release_range_m + orbits * loop) / v == pytest.approx(t_a - 100.0, rel=1e-6)
    # eq. 6 ("earliest" or the team-cost minimum): no later than the far one at full band speed
    far = (5000.0 - spec.release_range_m) / (spec.v_max_mps - ETA_SPEED_MARGIN_MPS)
    assert t_a - 100.0 >= far - 1e-6
    assert "eta" in kinds(log)


def test_hold_speed_is_remaining_length_over_time_left_in_the_band():
    ctx, _, arr, _ = _ctx([4000.0])
    task = ctx.tasks[1]
    spec = ctx.spec
    task.t_a = 200.0
    pos = ctx.member(1).state.pos_enu_m
    arr.hold_speed(task, task.tracker, pos, 100.0)
    assert task.tracker.speed_override_mps == pytest.approx(min(max((4000.0 - 250.0) / 100.0, 34.0), 50.0))
    arr.hold_speed(task, task.tracker, pos, 199.8)  # late: full speed
    assert task.tracker.speed_override_mps == spec.v_max_mps
    task.t_a = 100.0 + 3750.0 / 20.0  # would need 20 m/s: clipped to v_min
    arr.hold_speed(task, task.tracker, pos, 100.0)
    assert task.tracker.speed_override_mps == spec.v_min_mps


def test_deadline_that_nobody_can_meet_sends_the_strikers_home():
    ctx, log, arr, home = _ctx([4000.0, 6000.0], strike_deadline_s=10.0)
    ctx.t_s = 5.0
    arr.coordinate("T1")
    assert "eta_failed" in kinds(log)
    assert sorted(u for u, _ in home) == [1, 2]


def test_no_coordination_while_a_striker_is_still_in_formation():
    ctx, log, arr, _ = _ctx([4000.0, 6000.0])
    ctx.tasks[2].phase = "formation"
    arr.coordinate("T1")
    assert ctx.targets["T1"].t_a is None and not log


def test_spec_margin_is_applied_to_both_ends():
    spec = dataclasses.replace(mini_spec(), v_min_mps=30.0, v_max_mps=60.0)
    assert spec.v_min_mps + ETA_SPEED_MARGIN_MPS < spec.v_max_mps - ETA_SPEED_MARGIN_MPS


def test_a_later_coordination_on_the_same_target_is_a_second_strike_not_a_late_arrival():
    """Paper scenario 1 in wind (case 1): UAVs 29 and 30 struck T2 together and missed; a
    spare striker re-tasked to T2 100 s later flew a new coordination. The summary said
    the arrival spread at T2 was 205.9 s; per coordination it is 0.0 s."""
    from uavsim.mission.report import coordinated_spread

    ctx, _, arr, _ = _ctx([4000.0, 5000.0])
    ctx.t_s = 100.0
    arr.coordinate("T1")
    assert [ctx.tasks[u].coordination for u in (1, 2)] == [1, 1]
    ctx.targets["T1"].assigned.remove(1)
    arr.coordinate("T1")  # the target's second coordination: only UAV 2 flies it
    assert ctx.tasks[1].coordination == 1 and ctx.tasks[2].coordination == 2
    arrivals = {29: 1905.5, 30: 1905.6, 13: 2111.4}
    assert coordinated_spread(arrivals, {29: 1, 30: 1, 13: 2}) == pytest.approx(0.1)
    assert coordinated_spread(arrivals, {29: 1, 30: 2, 13: 2}) == pytest.approx(205.8)
    assert coordinated_spread(arrivals, {}) == pytest.approx(205.9)  # one coordination: all of them
    assert coordinated_spread({29: 1.0}, {29: 1}) is None
