"""Reconfiguration and succession parts: re-slotting, shape changes, slot heights, new leader."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.core.state import UAVState
from uavsim.formation.geometry import FormationError, FormationParams, Slot
from uavsim.formation.group import FormationState, GroupSpec, ShapeChange
from uavsim.formation.join import LayeredJoin
from uavsim.formation.reconfig import LeaderSuccession, Reslotting
from uavsim.formation.shapes import ShapeSpec
from uavsim.formation.wingmen import InducedRoutes

PARAMS = FormationParams(v_min_mps=30.0, v_max_mps=55.0)


def _parts(changes=(), hand_over=None, kill=None, losses=()):
    kinds = {1: "ew_uav", 2: "ew_uav", 3: "ew_uav"}
    group = GroupSpec("g", 1, kinds, ShapeSpec("line_abreast", 60.0, 60.0), PARAMS, changes=tuple(changes))
    fs = FormationState(group, PARAMS, group.shape, 1, group.members, "T0", "route")
    guide = InducedRoutes(PARAMS, group.members, {})
    join = LayeredJoin(30.0, True)
    rs = Reslotting(guide, join, list(group.changes))
    calls = []
    succ = LeaderSuccession(rs, guide, join, hand_over, lambda: calls.append("gains"), kill, list(losses))
    return fs, guide, rs, succ, calls


def _states(pos, status=None):
    status = status or {}
    return {
        m: UAVState(pos_enu_m=np.array(p, float), course_rad=0.0, status=status.get(m, "ok"))
        for m, p in pos.items()
    }


# Leader 1 at the origin heading east; line abreast: slots 60 m right (-north) and left (+north).
ON_LINE = {1: (0, 0, 1000), 2: (0, -60, 1000), 3: (0, 60, 1000)}


def test_relayout_least_motion_and_shape_change():
    fs, guide, rs, _, _ = _parts(changes=[ShapeChange(10.0, ShapeSpec("column", 60.0, 60.0))])
    rs.relayout(fs, _states(ON_LINE))
    assert fs.slots[2] == Slot(60.0, 0.0, 0.0) and fs.slots[3] == Slot(-60.0, 0.0, 0.0)
    rs.scheduled_changes(fs, 5.0, _states(ON_LINE))
    assert fs.shape.shape == "line_abreast" and not fs.log.reconfigs
    rs.scheduled_changes(fs, 10.0, _states(ON_LINE))
    assert fs.shape.shape == "column" and fs.log.reconfigs[-1].kind == "shape_change"
    assert {s.d_f_m for m, s in fs.slots.items() if m != 1} == {60.0, 120.0}
    assert not rs.check_done(fs, 11.0, 50.0)
    assert rs.check_done(fs, 30.0, 1.0) and fs.log.reconfigs[-1].duration_s == pytest.approx(20.0)


def test_slot_heights_open_one_reconfiguration():
    fs, _, rs, _, _ = _parts()
    rs.relayout(fs, _states(ON_LINE))
    rs.set_slot_heights(fs, 1.0, {2: 40.0, 3: -40.0, 1: 99.0}, "open")
    rs.set_slot_heights(fs, 2.0, {2: 40.0, 3: -40.0}, "open")  # same heights: nothing new
    assert fs.slots[2].d_h_m == 40.0 and fs.slots[3].d_h_m == -40.0 and fs.slots[1].d_h_m == 0.0
    assert [r.kind for r in fs.log.reconfigs] == ["slot_heights"]


def test_leader_lost_nearest_slot_takes_over_the_route():
    got = []

    def hand_over(old, uid, start):
        got.append((old, uid, tuple(start)))
        return f"T{uid}"

    fs, guide, rs, succ, calls = _parts(hand_over=hand_over)
    pos = {1: (0, 0, 1000), 2: (0, -60, 1000), 3: (-10, 45, 1000)}
    rs.relayout(fs, _states(pos))
    guide.guidance[3].d_k = 0.5
    assert not succ.handle_losses(fs, 1.0, _states(pos))
    # Both wingmen's slots are 60 m from the leader's; the survivor nearest the lost leader's
    # slot (the origin) is 3 (distance 60 vs 60 -> tie broken by id) -- so make 2's farther.
    fs.slots[2] = Slot(80.0, 0.0, 0.0)
    assert succ.handle_losses(fs, 2.0, _states(pos, {1: "lost"}))
    assert fs.leader == 3 and fs.alive == [2, 3] and fs.tracker == "T3"
    assert got == [("T0", 3, (-10.0, 45.0, 1000.0))] and calls == ["gains"]
    assert guide.guidance[3].d_k == 0.0 and fs.log.leaders == [(2.0, 3)]
    assert fs.log.reconfigs[-1].kind == "leader_lost" and fs.slots[3] == Slot(0.0, 0.0, 0.0)


def test_release_scripted_loss_and_missing_hand_over():
    killed = []
    fs, _, rs, succ, _ = _parts(kill=lambda u, why: killed.append(u), losses=[(5.0, 2)])
    rs.relayout(fs, _states(ON_LINE))
    succ.scripted_losses(fs, 4.0, _states(ON_LINE))
    succ.scripted_losses(fs, 5.0, _states(ON_LINE))
    assert killed == [2]
    succ.release(fs, 3)
    assert succ.handle_losses(fs, 6.0, _states(ON_LINE)) and fs.alive == [1, 2]
    assert fs.log.reconfigs[-1].kind == "member_lost"
    with pytest.raises(FormationError, match="no hand_over"):
        succ.handle_losses(fs, 7.0, _states(ON_LINE, {1: "crashed"}))
    assert math.isfinite(fs.log.reconfigs[-1].t_start_s)


def _turning_parts(moving_air: bool, tracker):
    """A formed group with a shape change due at 10 s and the leader's tracker ``tracker``."""
    params = FormationParams(v_min_mps=30.0, v_max_mps=55.0, ground_speed_tau_s=2.0 if moving_air else 0.0)
    kinds = {1: "ew_uav", 2: "ew_uav", 3: "ew_uav"}
    change = ShapeChange(10.0, ShapeSpec("column", 60.0, 60.0))
    group = GroupSpec("g", 1, kinds, ShapeSpec("line_abreast", 60.0, 60.0), params, changes=(change,))
    fs = FormationState(group, params, group.shape, 1, group.members, tracker, "route")
    fs.log.assembly_time_s = 5.0
    rs = Reslotting(InducedRoutes(params, group.members, {}), LayeredJoin(30.0, True), list(group.changes))
    states = {
        m: UAVState(pos_enu_m=np.array(p, float), course_rad=0.0, groundspeed_mps=40.0, airspeed_mps=40.0)
        for m, p in ON_LINE.items()
    }
    rs.relayout(fs, states)
    return fs, rs, states


def _tracker(along_m: float, in_turn: bool = False):
    """A route-tracker stand-in: east 2000 m, then north (a 90 deg left corner), 30 deg turn bank."""
    from types import SimpleNamespace

    return SimpleNamespace(
        waypoints=np.array([[0.0, 0.0, 1000.0], [2000.0, 0.0, 1000.0], [2000.0, 2000.0, 1000.0]]),
        leg_index=0,
        loop=False,
        speeds=np.array([40.0, 40.0]),
        autopilot=SimpleNamespace(gains=SimpleNamespace(turn_bank_rad=math.radians(30.0))),
        in_turn=in_turn,
        along_track_m=along_m,
    )


# The corner's fillet: R = 40^2 / (g tan 30 deg) = 282.5 m, entered R tan 45 deg = 282.5 m
# before it, so at 40 m/s the turn begins (2000 - 282.5 - along) / 40 s ahead.
TURN_IN_20_S = 2000.0 - 282.5 - 800.0
TURN_IN_40_S = 2000.0 - 282.5 - 1600.0


@pytest.mark.parametrize(
    "moving_air, along_m, in_turn, deferred",
    [
        (True, TURN_IN_20_S, False, True),  # a turn within 30 s: wait
        (True, 0.0, True, True),  # in the turn: wait
        (True, TURN_IN_40_S, False, False),  # the turn is further: change now
        (False, TURN_IN_20_S, False, False),  # still air: as scheduled, whatever the turn
        (False, 0.0, True, False),
    ],
)
def test_moving_air_shape_change_waits_for_the_leaders_turn(moving_air, along_m, in_turn, deferred):
    fs, rs, states = _turning_parts(moving_air, _tracker(along_m, in_turn))
    rs.scheduled_changes(fs, 10.0, states)
    assert (fs.shape.shape == "line_abreast") is deferred
    fs.tracker = _tracker(TURN_IN_40_S)  # the turn is over (the next corner far ahead)
    rs.scheduled_changes(fs, 12.5, states)
    assert fs.shape.shape == "column"
    assert fs.log.reconfigs[-1].t_start_s == (12.5 if deferred else 10.0)
