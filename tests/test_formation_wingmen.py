"""Wingman guidance part (eqs. 7-10): slot placement, errors, transit heights, relay bookkeeping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.core.state import UAVState
from uavsim.formation.geometry import FormationParams, Slot
from uavsim.formation.group import FormationState, GroupSpec
from uavsim.formation.shapes import ShapeSpec
from uavsim.formation.wingmen import InducedRoutes

PARAMS = FormationParams(v_min_mps=30.0, v_max_mps=55.0, turn_feedforward=False)


def _fs(slots: dict[int, Slot]) -> FormationState:
    group = GroupSpec("g", 1, {m: "ew_uav" for m in slots}, ShapeSpec("wedge", 60.0, 60.0), PARAMS)
    return FormationState(group, PARAMS, group.shape, 1, sorted(slots), None, "route", slots=dict(slots))


def test_slots_in_the_world_follow_eq9_by_hand():
    """Leader heading north (pi/2) at the origin: the right wing is +east, back is -north."""
    slots = {1: Slot(0.0, 0.0, 0.0), 2: Slot(60.0, 40.0, 5.0), 3: Slot(-60.0, 40.0, -5.0)}
    fs = _fs(slots)
    guide = InducedRoutes(PARAMS, [1, 2, 3], {})
    guide.set_transit_heights(1, slots)
    lead = UAVState(pos_enu_m=np.array([0.0, 0.0, 1000.0]), course_rad=math.pi / 2, groundspeed_mps=40.0)
    w2 = UAVState(pos_enu_m=np.array([60.0, -40.0, 1005.0]), course_rad=math.pi / 2, groundspeed_mps=40.0)
    w3 = UAVState(pos_enu_m=np.array([-60.0, -40.0, 990.0]), course_rad=math.pi / 2, groundspeed_mps=40.0)
    routes, world, errs = guide.routes(fs, 0.0, {1: lead, 2: w2, 3: w3}, [2, 3], 0.1)
    np.testing.assert_allclose(world, [[60.0, -40.0, 1005.0], [-60.0, -40.0, 995.0]], atol=1e-9)
    assert errs == pytest.approx([0.0, 5.0])
    # Both start within the near-enter radius: one relay switch each, far -> near.
    assert set(routes) == {2, 3} and fs.log.switches == {2: 1, 3: 1}
    assert guide.mode(2) == guide.mode(3) == "near"
    # On its slot and flying the leader's course: the route runs along the leader's heading.
    d = routes[2].b_enu_m[:2] - routes[2].a_enu_m[:2]
    assert math.atan2(d[1], d[0]) == pytest.approx(math.pi / 2, abs=1e-6)


def test_transit_heights_alternate_by_slot_distance():
    p = FormationParams(v_min_mps=30.0, v_max_mps=55.0, transit_height_step_m=20.0)
    slots = {
        1: Slot(0, 0, 0),
        2: Slot(60, 60, 0),
        3: Slot(-60, 60, 0),
        4: Slot(120, 120, 0),
        5: Slot(-120, 120, 0),
    }
    guide = InducedRoutes(p, list(slots), {})
    guide.set_transit_heights(1, slots)
    assert guide.transit_dh == {1: 0.0, 2: 20.0, 3: -20.0, 4: 40.0, 5: -40.0}


def test_new_slot_restarts_ramp_and_reset_forgets_relay():
    guide = InducedRoutes(PARAMS, [1, 2], {})
    g = guide.guidance[2]
    g.d_k = 0.7
    g.relay.mode = "near"
    guide.new_slot(2)
    assert g.d_k == 0.0 and guide.mode(2) == "near"  # the relay keeps its mode
    guide.reset(2)
    assert guide.guidance[2].mode == "far"


class _Link:
    """Every link fresh except the pairs in ``dead`` (receiver, sender)."""

    def __init__(self):
        self.dead: set[tuple[int, int]] = set()
        self.notes: list[int] = []

    def fresh(self, r, s, t_s):
        return (r, s) not in self.dead

    def note_relay_switch(self, uid):
        self.notes.append(uid)


def test_reference_relays_to_nearest_heard_slot_towards_the_leader():
    # Column of 4 behind the leader: slots 60, 120, 180 m back.
    slots = {1: Slot(0, 0, 0), 2: Slot(0, 60, 0), 3: Slot(0, 120, 0), 4: Slot(0, 180, 0)}
    fs = _fs(slots)
    link = _Link()
    guide = InducedRoutes(PARAMS, list(slots), {}, link=link)
    assert guide._choose_reference(fs, 4, 0.0, link) == 1 and link.notes == []
    link.dead = {(4, 1)}
    # Nearer the leader than 4: 2 and 3; the nearest to 4's slot is 3.
    assert guide._choose_reference(fs, 4, 1.0, link) == 3 and link.notes == [4]
    link.dead = {(4, 1), (4, 3)}
    assert guide._choose_reference(fs, 4, 2.0, link) == 2 and link.notes == [4, 4]
    link.dead = set()
    assert guide._choose_reference(fs, 4, 3.0, link) == 1 and link.notes == [4, 4, 4]
    # The leader is lost and 2 succeeds it: forming on the new leader is no link switch.
    fs.alive = [2, 3, 4]
    fs.leader = 2
    assert guide._choose_reference(fs, 4, 4.0, link) == 2 and link.notes == [4, 4, 4]


def _reslot_case(tau_s: float, assembled: bool, z2: float, x3: float = -120.0):
    """Leader flying east at 40 m/s. Wingmen 2 and 3 swap sides: 2 from the right rear to a
    slot on the left (far mode), 3 from behind the leader to the right rear slot (near mode);
    their moves cross. Wingman 2 starts at height ``z2``, 3 at ``x3`` east."""
    p = FormationParams(
        v_min_mps=30.0,
        v_max_mps=55.0,
        turn_feedforward=False,
        ground_speed_tau_s=tau_s,
        near_enter_m=100.0,
        far_enter_m=150.0,
    )
    slots = {1: Slot(0.0, 0.0, 0.0), 2: Slot(-160.0, 60.0, 0.0), 3: Slot(60.0, 60.0, 0.0)}
    group = GroupSpec("g", 1, {m: "ew_uav" for m in slots}, ShapeSpec("wedge", 60.0, 60.0), p)
    fs = FormationState(group, p, group.shape, 1, [1, 2, 3], None, "route", slots=dict(slots))
    fs.log.assembly_time_s = 100.0 if assembled else None
    guide = InducedRoutes(p, [1, 2, 3], {})

    def st(x: float, y: float, z: float) -> UAVState:
        return UAVState(
            pos_enu_m=np.array([x, y, z]),
            vel_enu_mps=np.array([40.0, 0.0, 0.0]),
            course_rad=0.0,
            airspeed_mps=40.0,
            groundspeed_mps=40.0,
        )

    states = {1: st(0.0, 0.0, 1000.0), 2: st(-60.0, -60.0, z2), 3: st(x3, 0.0, 1000.0)}
    # formation frame [D_w, D_f] of where they are (leader heading east: right = south)
    starts = {1: np.zeros(2), 2: np.array([60.0, 60.0]), 3: np.array([0.0, -x3])}
    if tau_s > 0.0 and assembled:
        guide.set_transit_heights(1, slots, starts=starts, clear_m=48.0)
    else:
        guide.set_transit_heights(1, slots)
    routes, _, _ = guide.routes(fs, 0.0, states, [2, 3], 0.05)
    return guide, routes, fs, states


def _holds_place(route, x: float, y: float) -> bool:
    d = route.b_enu_m[:2] - route.a_enu_m[:2]
    return bool(
        np.allclose(route.a_enu_m[:2], [x, y])
        and abs(math.atan2(d[1], d[0])) < 1e-9
        and route.v_cmd_mps == 40.0
    )


def test_moving_air_reslot_flies_crossing_moves_on_layers_reached_before_moving():
    import dataclasses

    from uavsim.formation.wingmen import LAYER_ARRIVE_M

    guide, routes, fs, states = _reslot_case(2.0, True, 1000.0)
    assert guide.mode(2) == "far" and guide.mode(3) == "near"
    # 3 moves into the place 2 leaves: the longer move (2) keeps the slots' level, 3 gets +40 m
    assert guide.transit_dh == {1: 0.0, 2: 0.0, 3: 40.0}
    # 3 (near mode) flies at its slot's height + 40 m and keeps its place until there; 2,
    # whose move 3's crosses, keeps its place on the slots' level meanwhile
    assert routes[3].h_cmd_m == pytest.approx(1040.0) and _holds_place(routes[3], -120.0, 0.0)
    assert routes[2].h_cmd_m == 1000.0 and _holds_place(routes[2], -60.0, -60.0)
    # 3 on its layer: both move; within LAYER_ARRIVE_M of its slot 3 goes down to its height
    states[3] = dataclasses.replace(states[3], pos_enu_m=np.array([-120.0, 0.0, 1037.0]))
    routes, _, _ = guide.routes(fs, 1.0, states, [2, 3], 0.05)
    assert routes[3].h_cmd_m == pytest.approx(1040.0) and not _holds_place(routes[3], -120.0, 0.0)
    assert routes[2].h_cmd_m == 1000.0 and not _holds_place(routes[2], -60.0, -60.0)
    states[3] = dataclasses.replace(
        states[3], pos_enu_m=np.array([-60.0 - 0.8 * LAYER_ARRIVE_M, -60.0, 1040.0])
    )
    routes, _, _ = guide.routes(fs, 2.0, states, [2, 3], 0.05)
    assert routes[3].h_cmd_m == pytest.approx(1000.0)
    # still air, or the first join (assembly): the old transit heights, nobody holds
    for tau, assembled in ((0.0, True), (2.0, False)):
        guide, routes, _, _ = _reslot_case(tau, assembled, 1000.0)
        assert guide.transit_dh[2] != 0.0 and guide.transit_dh[3] != 0.0
        assert not _holds_place(routes[3], -120.0, 0.0) and routes[3].h_cmd_m == pytest.approx(1000.0)
