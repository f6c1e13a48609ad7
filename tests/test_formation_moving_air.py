"""Formation decisions in moving air: the speed of eq. 10 as a ground speed, low-passed
decision errors, sticky capture of the layered join; all off (bit-identical) in still air."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from uavsim.core.scenario import load_scenario
from uavsim.core.state import UAVState
from uavsim.formation.geometry import FormationParams, GuidanceRoute, Slot
from uavsim.formation.group import FormationState, GroupSpec
from uavsim.formation.join import LayeredJoin
from uavsim.formation.shapes import ShapeSpec
from uavsim.formation.spec import (
    MOVING_AIR_DECISION_FILTER_S,
    MOVING_AIR_GROUND_SPEED_TAU_S,
    MOVING_AIR_K1_PER_S,
    moving_air_overrides,
    parse_formations,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "ov",
    [{}, {"environment.turbulence": "light"}, {"environment.wind_speed_mps": 10.0}],
)
def test_moving_air_guidance_is_opt_in(ov):
    # Off by default, also in wind and turbulence (paper scenario 1 in wind lost separation
    # with it on); moving_air_overrides switches it on, as --set would.
    sc = ROOT / "scenarios" / "formation_demo.toml"
    (g,) = parse_formations(load_scenario(sc, overrides=ov))
    assert g.params.ground_speed_tau_s == 0.0 and g.params.decision_filter_s == 0.0
    assert g.params.k1_per_s == FormationParams().k1_per_s
    (g,) = parse_formations(load_scenario(sc, overrides={**ov, **moving_air_overrides()}))
    assert g.params.ground_speed_tau_s == MOVING_AIR_GROUND_SPEED_TAU_S > 0.0
    assert g.params.decision_filter_s == MOVING_AIR_DECISION_FILTER_S > 0.0
    assert g.params.k1_per_s == MOVING_AIR_K1_PER_S


def _fs(params: FormationParams) -> FormationState:
    group = GroupSpec("g", 1, {m: "ew_uav" for m in (1, 2, 3)}, ShapeSpec("line_abreast", 80.0, 60.0), params)
    return FormationState(group, params, group.shape, 1, group.members, None, "route")


def _route(h: float) -> GuidanceRoute:
    return GuidanceRoute(np.array([0.0, 0.0, h]), np.array([100.0, 0.0, h]), h, 40.0, "near", 1.0, 0.0)


def _capture_after_swing(filter_s: float) -> bool:
    """Captured flag of wingman 2 after 10 s on its slot and a 2 s swing to 1.5 capture radii."""
    fs = _fs(FormationParams())
    fs.slots.update({1: Slot(0, 0, 0), 2: Slot(80, 0, 0), 3: Slot(-80, 0, 0)})
    slot_world = np.array([[0.0, -80.0, 1000.0], [0.0, 80.0, 1000.0]])
    j = LayeredJoin(30.0, enabled=True, filter_s=filter_s)
    states = {
        1: UAVState(pos_enu_m=np.array([0.0, 0.0, 1000.0])),
        2: UAVState(pos_enu_m=np.array([0.0, -80.0, 1000.0])),
        3: UAVState(pos_enu_m=np.array([0.0, 80.0, 1000.0])),
    }
    j.on_relayout(fs, states)
    for k in range(240):
        err = 0.0 if k < 200 else 1.5 * j.capture_m
        states[2] = UAVState(pos_enu_m=np.array([err, -80.0, 1000.0]))
        routes = {2: _route(1000.0), 3: _route(1000.0)}
        if filter_s > 0.0:
            j.apply(fs, [2, 3], states, routes, slot_world, dt_s=0.05)
        else:
            j.apply(fs, [2, 3], states, routes, slot_world)
        if k == 199:
            assert j._captured[2]
    return j._captured[2]


def test_capture_survives_a_gust_swing_with_the_filter_and_not_without():
    assert _capture_after_swing(0.0) is False  # still air: released at once (unchanged)
    assert _capture_after_swing(8.0) is True


def _guide(params: FormationParams):
    from uavsim.formation.wingmen import InducedRoutes

    return InducedRoutes(params, [1, 2, 3], {})


def test_airspeed_command_is_the_wind_triangle_of_the_low_passed_wind_estimate():
    g = _guide(FormationParams(v_min_mps=28.0, v_max_mps=60.0, ground_speed_tau_s=2.0))
    # 10 m/s tailwind: flying east at 40 m/s airspeed, 50 m/s over the ground.
    tail = UAVState(vel_enu_mps=np.array([50.0, 0.0, 0.0]), airspeed_mps=40.0, groundspeed_mps=50.0)
    assert g._update_wind(2, tail, 0.05) == pytest.approx((10.0, 0.0))
    # A ground speed of 45 m/s east asks for 35 m/s airspeed.
    assert g.airspeed_command(2, tail, 45.0) == pytest.approx(35.0)
    # A one-tick gust of +5 m/s ground speed moves the estimate by only dt / (tau + dt) of it.
    gust = dataclasses.replace(tail, vel_enu_mps=np.array([55.0, 0.0, 0.0]), groundspeed_mps=55.0)
    g._update_wind(2, gust, 0.05)
    assert g.airspeed_command(2, tail, 45.0) == pytest.approx(35.0 - 5.0 * 0.05 / 2.05)
    # Saturated to the envelope (an airspeed).
    assert g.airspeed_command(2, tail, 30.0) == 28.0
    # No estimate yet: the speed itself (saturated).
    assert g.airspeed_command(3, tail, 45.0) == 45.0


def test_airspeed_command_in_a_cross_wind_adds_the_crab():
    g = _guide(FormationParams(v_min_mps=28.0, v_max_mps=60.0, ground_speed_tau_s=2.0))
    # Wind 10 m/s to the east; the wingman tracks north at 40 m/s over the ground, crabbed
    # into the wind: air velocity (-10, 40), airspeed sqrt(1700), heading atan2(40, -10).
    va = float(np.hypot(10.0, 40.0))
    st = UAVState(
        vel_enu_mps=np.array([0.0, 40.0, 0.0]),
        airspeed_mps=va,
        groundspeed_mps=40.0,
        yaw_rad=float(np.arctan2(40.0, -10.0)),
        course_rad=float(np.pi / 2),
    )
    assert g._update_wind(2, st, 0.05) == pytest.approx((10.0, 0.0))
    assert g.airspeed_command(2, st, 40.0) == pytest.approx(va)
    # 30 m/s over the ground across the same wind: sqrt(30^2 + 10^2).
    assert g.airspeed_command(2, st, 30.0) == pytest.approx(float(np.hypot(30.0, 10.0)))


def test_turn_rate_is_the_course_rate_in_moving_air_and_the_bank_rate_in_still_air():
    from uavsim.formation.preview import leader_turn_rate

    # Heading east into a 10 m/s headwind, 42 m/s airspeed, 32 m/s over the ground, 20 deg bank.
    st = UAVState(
        vel_enu_mps=np.array([32.0, 0.0, 0.0]),
        airspeed_mps=42.0,
        groundspeed_mps=32.0,
        roll_rad=float(np.radians(20.0)),
    )
    psi_dot = leader_turn_rate(st)
    assert _guide(FormationParams()).turn_rate(st) == psi_dot
    # The ground velocity V_a e_psi + w turns at psi_dot V_a / V_g with the heading aligned.
    assert _guide(FormationParams(ground_speed_tau_s=2.0)).turn_rate(st) == pytest.approx(
        psi_dot * 42.0 / 32.0
    )


def test_decision_filter_restarts_on_new_slots():
    from uavsim.formation.controller import FormationController

    ctl = FormationController.__new__(FormationController)
    ctl.fs = _fs(FormationParams(decision_filter_s=8.0))
    ctl.fs.slots.update({1: Slot(0, 0, 0), 2: Slot(80, 0, 0), 3: Slot(-80, 0, 0)})
    ctl._err_f, ctl._err_slots, ctl._err_leader = {}, {}, -1
    for _ in range(200):
        ctl._decision_errors([2, 3], [1.0, 1.0], 0.05)
    # A step to 100 m on the same slots is low-passed: 0.05 / 8.05 of it in one tick.
    f = ctl._decision_errors([2, 3], [100.0, 1.0], 0.05)
    assert f[0] == pytest.approx(1.0 + 99.0 * 0.05 / 8.05)
    # The same step because the slots moved (a re-slotting) is seen as it is.
    ctl.fs.slots[2] = Slot(160, 0, 0)
    f = ctl._decision_errors([2, 3], [100.0, 1.0], 0.05)
    assert f.tolist() == [100.0, 1.0]


class _NearGuide:
    def mode(self, uid: int) -> str:
        return "near"


def _yields(params: FormationParams, gap_m: float) -> bool:
    from uavsim.formation.deconflict import RightOfWay

    fs = _fs(params)
    ids = [1, 2, 3]
    pos = np.array([[0.0, 0.0, 1000.0], [0.0, -gap_m, 1000.0], [0.0, 500.0, 1000.0]])
    vel = np.array([40.0, 0.0, 0.0])
    states = {m: UAVState(pos_enu_m=pos[i], vel_enu_mps=vel) for i, m in enumerate(ids)}
    routes = {2: _route(1000.0), 3: _route(1000.0)}
    RightOfWay(params, 48.0, 30.0).apply(fs, _NearGuide(), ids, pos, states, routes, {2: 5.0, 3: 0.0}, 0.0)
    return routes[2].h_cmd_m != 1000.0


def test_formed_pairs_yield_only_near_the_threshold_in_moving_air():
    still, moving = FormationParams(), FormationParams(decision_filter_s=8.0)
    # 40 m apart: inside the 48 m radius, outside 30 + 0.3 (48 - 30) = 35.4 m.
    assert _yields(still, 40.0) and not _yields(moving, 40.0)
    assert _yields(still, 34.0) and _yields(moving, 34.0)


def _captured_descent_h(filter_s: float) -> float:
    """Height command of a captured wingman 40 m above its slot, 35 m sideways from another
    captured one at its slot height (slots 35 m apart: capture radius 2.5 m)."""
    fs = _fs(FormationParams())
    fs.slots.update({1: Slot(0, 0, 0), 2: Slot(35, 0, 0), 3: Slot(70, 0, 0)})
    slot_world = np.array([[0.0, -35.0, 1000.0], [0.0, -70.0, 1000.0]])
    states = {
        1: UAVState(pos_enu_m=np.array([0.0, 0.0, 1000.0])),
        2: UAVState(pos_enu_m=np.array([0.0, -35.0, 1000.0])),
        3: UAVState(pos_enu_m=np.array([0.0, -70.0, 1040.0])),
    }
    return _captured_pair_routes(fs, filter_s, states, slot_world, (1.0, 1.0))[3].h_cmd_m


def _captured_pair_routes(fs, filter_s: float, states, slot_world, sides) -> dict:
    """One layered-join tick of wingmen 2 and 3 (given ``sides``), both captured; their routes."""
    j = LayeredJoin(30.0, enabled=True, filter_s=filter_s)
    j.on_relayout(fs, states)
    j.side = {2: sides[0], 3: sides[1]}
    routes = {2: _route(1000.0), 3: _route(1000.0)}
    if filter_s > 0.0:
        j.apply(fs, [2, 3], states, routes, slot_world, dt_s=0.05)
    else:
        j.apply(fs, [2, 3], states, routes, slot_world)
    assert j._captured[2] and j._captured[3]
    return routes


def test_captured_pair_too_close_sideways_does_not_close_in_height_in_moving_air():
    assert _captured_descent_h(0.0) == pytest.approx(1000.0)  # still air: onto its slot at once
    assert _captured_descent_h(8.0) == pytest.approx(1040.0)  # moving air: holds its height


def _yield_route(params: FormationParams) -> GuidanceRoute:
    from uavsim.formation.deconflict import RightOfWay

    fs = _fs(params)
    ids = [1, 2, 3]
    pos = np.array([[0.0, 0.0, 1000.0], [0.0, -33.0, 1000.0], [0.0, 500.0, 1000.0]])
    states = {
        m: UAVState(pos_enu_m=pos[i], vel_enu_mps=np.array([40.0, 0.0, 0.0])) for i, m in enumerate(ids)
    }
    routes = {2: _route(1000.0), 3: _route(1000.0)}
    RightOfWay(params, 48.0, 30.0).apply(fs, _NearGuide(), ids, pos, states, routes, {2: 5.0, 3: 0.0}, 0.0)
    return routes[2]


def test_near_mode_yielder_keeps_its_route_sideways_in_moving_air():
    still = _yield_route(FormationParams())
    moving = _yield_route(FormationParams(decision_filter_s=8.0))
    # Both yield in height (the leader's height plus the 48 m radius, on its side: equal -> up).
    assert still.h_cmd_m == moving.h_cmd_m == pytest.approx(1048.0)
    # Still air freezes the route along the heading through the yielder; moving air keeps it.
    assert still.a_enu_m[:2].tolist() == [0.0, -33.0]
    assert moving.a_enu_m[:2].tolist() == [0.0, 0.0] and moving.b_enu_m[:2].tolist() == [100.0, 0.0]
    # Both drop back DROP_BACK_MPS (6 m/s) below the other's 40 m/s.
    assert still.v_cmd_mps == moving.v_cmd_mps == pytest.approx(34.0)


def _cross_side_descent_h(filter_s: float, closing_mps: float, sides=(-1.0, 1.0)) -> float:
    """Height command of captured wingman 3, 56 m above its slot height, 41 m sideways from
    captured wingman 2 at that height and closing on it at ``closing_mps`` (slots 60 m
    apart; capture radius 15 m, both within it). ``sides`` are those of 2 and 3."""
    fs = _fs(FormationParams())
    fs.slots.update({1: Slot(0, 0, 0), 2: Slot(60, 0, 0), 3: Slot(120, 0, 0)})
    slot_world = np.array([[0.0, -60.0, 1000.0], [0.0, -110.0, 1000.0]])
    v = np.array([40.0, 0.0, 0.0])
    states = {
        1: UAVState(pos_enu_m=np.array([0.0, 0.0, 1000.0]), vel_enu_mps=v),
        2: UAVState(pos_enu_m=np.array([0.0, -60.0, 1000.0]), vel_enu_mps=v),
        3: UAVState(pos_enu_m=np.array([0.0, -101.0, 1056.0]), vel_enu_mps=v + [0.0, closing_mps, 0.0]),
    }
    routes = _captured_pair_routes(fs, filter_s, states, slot_world, sides)
    assert routes[2].h_cmd_m == pytest.approx(1000.0)  # the one at its slot height stays there
    return routes[3].h_cmd_m


def test_captured_pair_of_opposite_sides_closing_sideways_holds_its_height_gap_in_moving_air():
    """Paper scenario 1, 10 m/s from 60 deg: an upper-side wingman descending onto its slot
    met a lower-side one 41 m away and closing at 2 m/s (29.7 m). Now it holds until clear."""
    assert _cross_side_descent_h(0.0, 2.0) == pytest.approx(1000.0)  # still air: unchanged
    assert _cross_side_descent_h(8.0, 2.0) == pytest.approx(1056.0)  # closing: holds
    assert _cross_side_descent_h(8.0, -2.0) == pytest.approx(1000.0)  # opening: descends
    assert _cross_side_descent_h(8.0, 0.0) == pytest.approx(1000.0)  # 41 m and steady: clear


def test_captured_pair_of_one_side_is_clear_only_if_it_stays_apart_in_moving_air():
    # the same pair on one side: the look-ahead (closest approach within 15 s) decides too
    assert _cross_side_descent_h(8.0, 2.0, sides=(1.0, 1.0)) == pytest.approx(1056.0)
    assert _cross_side_descent_h(8.0, 0.0, sides=(1.0, 1.0)) == pytest.approx(1000.0)


def _slot_height_commands(params: FormationParams, ticks: int) -> list[float]:
    """Wingman 2's route height on its slot while its D_h drops from 0 to -200 m at tick 1
    (as when a group opens onto its post-split layers); leader at 2000 m, all formed."""
    g = _guide(params)
    fs = _fs(params)
    fs.phase = "assembling"  # no turn preview (no route tracker here)
    fs.slots.update({1: Slot(0, 0, 0), 2: Slot(60, 0, 0), 3: Slot(-60, 0, 0)})
    v = np.array([40.0, 0.0, 0.0])
    states = {
        1: UAVState(
            pos_enu_m=np.array([0.0, 0.0, 2000.0]), vel_enu_mps=v, groundspeed_mps=40.0, airspeed_mps=40.0
        ),
        2: UAVState(
            pos_enu_m=np.array([0.0, -60.0, 2000.0]), vel_enu_mps=v, groundspeed_mps=40.0, airspeed_mps=40.0
        ),
        3: UAVState(
            pos_enu_m=np.array([0.0, 60.0, 2000.0]), vel_enu_mps=v, groundspeed_mps=40.0, airspeed_mps=40.0
        ),
    }
    g.set_transit_heights(1, fs.slots)
    out = []
    for k in range(ticks):
        if k == 1:
            fs.slots[2] = Slot(60, 0, -200.0)
        routes, slot_world, _ = g.routes(fs, 0.05 * k, states, [2, 3], 0.05)
        out.append(routes[2].h_cmd_m)
        assert slot_world[0][2] == pytest.approx(2000.0 if k == 0 else 1800.0)  # the figures' slot
    return out


def test_a_new_slot_height_is_flown_at_a_bounded_rate_in_moving_air():
    from uavsim.formation.wingmen import SLOT_HEIGHT_RATE_MPS

    still = _slot_height_commands(FormationParams(turn_feedforward=False), 4)
    assert still[1:] == pytest.approx([1800.0] * 3)  # still air: at once (unchanged)
    n = int(200.0 / (SLOT_HEIGHT_RATE_MPS * 0.05)) + 3
    moving = _slot_height_commands(FormationParams(ground_speed_tau_s=2.0, turn_feedforward=False), n)
    steps = np.diff(moving)
    assert moving[0] == pytest.approx(2000.0)
    assert np.all(steps <= 0.0) and np.all(-steps <= SLOT_HEIGHT_RATE_MPS * 0.05 + 1e-9)
    assert moving[1] == pytest.approx(2000.0 - SLOT_HEIGHT_RATE_MPS * 0.05)
    assert moving[-1] == pytest.approx(1800.0)
