"""GroupFlight without JSBSim, through the FormationGroup protocol (a stand-in group):
the altitude layers, the vertical opening (eq. 9 slot heights) and the split trigger."""

from __future__ import annotations

import numpy as np
import pytest
from mission_fakes import FakeMember, kinds, make_ctx

from uavsim.mission.groups import OPEN_DIST_M, SPLIT_RADIUS_M, GroupFlight
from uavsim.mission.state import LAYER_M, GroupInputs, MissionInputs


class StandInGroup:
    """Records what the mission asks of a formation group."""

    def __init__(self, leader, members, tracker):
        self.leader, self.phase, self.tracker = leader, "route", tracker
        self.slot_height_rate_mps = None  # new slot heights at once (still air)
        self.slots = {u: None for u in members if u != leader}
        self.heights: list[dict] = []
        self.released: list[int] = []

    def commands(self, t_s, states, dt_s):
        return {u: ("formation", u) for u in states}

    def set_slot_heights(self, t_s, d_h_m, detail):
        self.heights.append(dict(d_h_m))

    def release(self, uid):
        self.released.append(uid)

    def summary(self):
        return {}


class StubPlanner:
    replans = 0

    def plan(self, m, start, heading, goal, *, why, quiet=False):
        return None  # the group flies the straight line start -> IP


def _flight():
    members = [FakeMember(u, [-5000.0 - 90 * u, 0.0, 2000.0]) for u in (1, 2, 3, 4)]
    ctx, log, routes = make_ctx(members, {1: "A", 2: "A", 3: "B", 4: "B"})
    ctx.groups.clear()
    ctx.tasks.clear()
    ip = np.array([-2500.0, 0.0, 2000.0])
    gi = GroupInputs("blue", (1, 2, 3, 4), None, 1, np.array([-5000.0, 0.0, 2000.0]), ip, np.zeros(3))
    ctx.inputs = MissionInputs((gi,), {1: "A", 2: "A", 3: "B", 4: "B"}, 20.0, {}, 20.0)
    made: list[StandInGroup] = []

    def factory(formation, aps, tracker, kill):
        made.append(StandInGroup(1, sorted(aps), tracker))
        return made[-1]

    gf = GroupFlight(ctx, StubPlanner(), factory, lambda u, why: None)
    gf.build()
    return ctx, log, routes, gf, made[0]


def test_layers_alternate_above_and_below_the_ip_altitude_leader_on_it():
    ctx, _, routes, _, _ = _flight()
    assert [ctx.layer_alt[u] for u in (1, 2, 3, 4)] == [
        2000.0,
        2000.0 + LAYER_M,
        2000.0 - LAYER_M,
        2000.0 + 2 * LAYER_M,
    ]
    assert [ctx.tasks[u].cls for u in (1, 2, 3, 4)] == ["A", "A", "B", "B"]
    assert sorted(u for u, _ in routes) == [1, 2, 3, 4]  # everyone told its (group's) route


def test_opens_vertically_near_the_ip_and_splits_inside_the_split_radius():
    ctx, log, _, gf, grp = _flight()
    split: list[str] = []
    far = {u: ctx.member(u).state for u in (1, 2, 3, 4)}
    far[1].pos_enu_m = np.array([-2500.0 - SPLIT_RADIUS_M - OPEN_DIST_M - 100.0, 0.0, 2000.0])
    out = gf.fly(0.0, far, 0.05, lambda g, t, s: split.append(g.name))
    assert set(out) == {1, 2, 3, 4} and not grp.heights and not split
    far[1].pos_enu_m = np.array([-2500.0 - SPLIT_RADIUS_M - OPEN_DIST_M + 100.0, 0.0, 2000.0])
    gf.fly(1.0, far, 0.05, lambda g, t, s: split.append(g.name))
    assert grp.heights[-1] == {2: LAYER_M, 3: -LAYER_M, 4: 2 * LAYER_M} and "open" in kinds(log) and not split
    far[1].pos_enu_m = np.array([-2500.0 - SPLIT_RADIUS_M + 10.0, 0.0, 2000.0])
    gf.fly(2.0, far, 0.05, lambda g, t, s: split.append(g.name))
    assert split == ["blue"]


def test_a_bounded_slot_height_rate_opens_the_group_early_enough():
    """Moving air: the largest height change (2 layers) at the group's rate, flown at the
    leader's ground speed, with OPEN_MARGIN; never nearer than OPEN_DIST_M."""
    from uavsim.mission.groups import OPEN_MARGIN

    ctx, log, _, gf, grp = _flight()
    g = ctx.groups["blue"]
    lead = ctx.member(1).state
    lead.groundspeed_mps = 45.0
    assert gf.open_distance_m(g, lead) == OPEN_DIST_M  # still air: the fixed distance
    grp.slot_height_rate_mps = 0.1
    want = OPEN_MARGIN * 2 * LAYER_M / 0.1 * 45.0
    assert want > OPEN_DIST_M and gf.open_distance_m(g, lead) == pytest.approx(want)
    grp.slot_height_rate_mps = 100.0
    assert gf.open_distance_m(g, lead) == OPEN_DIST_M
    grp.slot_height_rate_mps = 0.1
    states = {u: ctx.member(u).state for u in (1, 2, 3, 4)}
    states[1].pos_enu_m = np.array([-2500.0 - SPLIT_RADIUS_M - want + 100.0, 0.0, 2000.0])
    gf.fly(0.0, states, 0.05, lambda *a: None)
    assert grp.heights and "open" in kinds(log)  # opened long before the fixed distance


def test_group_with_no_one_alive_is_over():
    ctx, _, _, gf, _ = _flight()
    for u in (1, 2, 3, 4):
        ctx.member(u).state.status = "lost"
    assert gf.fly(0.0, {u: ctx.member(u).state for u in (1, 2, 3, 4)}, 0.05, lambda *a: None) == {}
    assert ctx.groups["blue"].phase == "split"
