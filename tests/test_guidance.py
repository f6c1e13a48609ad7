"""Guidance tests: geometry against hand-computed cases, loop signs and limits on synthetic
states, and closed-loop route / line tracking on the nonlinear JSBSim models."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uavsim.core.frames import G0_MPS2, Origin
from uavsim.core.state import UAVState
from uavsim.flight.airframe import Airframe
from uavsim.flight.guidance import Autopilot, GuidanceGains, RouteTracker, line_geometry

ORIGIN = Origin(30.0, 110.0, 0.0)
DT_G = 0.05  # 20 Hz guidance
STEPS = 6  # JSBSim steps per guidance period at 120 Hz


def synthetic(x=0.0, y=0.0, h=1000.0, course=0.0, v=40.0, roll=0.0, vz=0.0) -> UAVState:
    return UAVState(
        pos_enu_m=np.array([x, y, h]),
        vel_enu_mps=np.array([v * math.cos(course), v * math.sin(course), vz]),
        roll_rad=roll,
        course_rad=course,
        yaw_rad=course,
        airspeed_mps=v,
        groundspeed_mps=v,
    )


def fly(af: Airframe, guide, seconds: float, record=None) -> None:
    for _ in range(int(round(seconds / DT_G))):
        s = af.state()
        af.set_commands(guide(s))
        assert af.run(STEPS) == "ok", af.crash_reason
        if record is not None:
            record(af.state())


# ----------------------------------------------------------------------------- geometry
def test_line_geometry_hand_cases():
    chi, e = line_geometry([5.0, 3.0, 0.0], [0.0, 0.0], [10.0, 0.0])
    assert chi == pytest.approx(0.0) and e == pytest.approx(3.0)  # left of an eastward line
    chi, e = line_geometry([5.0, 3.0], [0.0, 0.0], [0.0, 10.0])
    assert chi == pytest.approx(math.pi / 2) and e == pytest.approx(-5.0)  # right of a northward line
    with pytest.raises(ValueError):
        line_geometry([0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 50.0])


def test_refit_turns_resizes_the_fillets_to_a_new_bank_and_keeps_the_progress():
    ap = Autopilot(GuidanceGains(), 0.5)
    rt = RouteTracker(ap, [[0, 0, 1000], [8000, 0, 1000], [8000, 8000, 1000], [0, 8000, 1000]], 40.0)
    rt.leg_index = 1
    ap.gains = dataclasses.replace(ap.gains, turn_bank_rad=math.radians(5.0))
    rt.refit_turns()
    r = 40.0**2 / (G0_MPS2 * math.tan(math.radians(5.0)))
    assert rt._fillets[0].radius_m == pytest.approx(r) and rt._fillets[1].radius_m == pytest.approx(r)
    assert rt.leg_index == 1
    # a turn being flown keeps its arc
    rt.in_turn = True
    flown = rt._fillets[1]
    ap.gains = dataclasses.replace(ap.gains, turn_bank_rad=math.radians(20.0))
    rt.refit_turns()
    assert rt._fillets[1] is flown
    assert rt._fillets[0].radius_m == pytest.approx(40.0**2 / (G0_MPS2 * math.tan(math.radians(20.0))))


def test_fillet_is_tangent_to_both_legs():
    gains = GuidanceGains()
    rt = RouteTracker(Autopilot(gains, 0.5), [[0, 0, 1000], [3000, 0, 1000], [3000, 3000, 1000]], 40.0)
    f = rt._fillets[0]
    r = 40.0**2 / (G0_MPS2 * math.tan(gains.turn_bank_rad))
    assert f.radius_m == pytest.approx(r) and f.ccw
    assert f.lead_m == pytest.approx(r)  # tan(90 deg / 2) = 1
    assert (f.cx, f.cy) == pytest.approx((3000.0 - r, r))  # r from both legs
    assert rt._fillets[1] is None  # open route end


def test_short_legs_shrink_the_fillet():
    rt = RouteTracker(
        Autopilot(GuidanceGains(), 0.5),
        [[0, 0, 1000], [200, 0, 1000], [200, 200, 1000], [0, 200, 1000]],
        40.0,
        loop=True,
    )
    for f in rt._fillets:
        assert f.lead_m == pytest.approx(100.0)


def test_route_validation():
    ap = Autopilot(GuidanceGains(), 0.5)
    with pytest.raises(ValueError):
        RouteTracker(ap, [[0, 0, 1000]], 40.0)
    with pytest.raises(ValueError):
        RouteTracker(ap, [[0, 0, 1000], [0, 0.5, 1200]], 40.0)
    with pytest.raises(ValueError):
        RouteTracker(ap, [[0, 0, 1000], [100, 0, 1000]], [40.0, -1.0])
    with pytest.raises(ValueError):
        RouteTracker(ap, [[0, 0, 1000], [100, 0, np.nan]], 40.0)


def test_gains_validation():
    with pytest.raises(ValueError, match="unknown"):
        GuidanceGains.from_mapping({"k_nonsense": 1.0})
    with pytest.raises(ValueError):
        GuidanceGains.from_mapping({"k_course_per_s": 0.0})
    with pytest.raises(ValueError):
        Autopilot(GuidanceGains(), 1.5)


# ----------------------------------------------------------------------------- loop signs
def test_right_of_line_turns_left():
    ap = Autopilot(GuidanceGains(), 0.5)
    c = ap.track_line(synthetic(y=-100.0), [0, 0], [1000, 0], 1000.0, 40.0, DT_G)
    assert ap.last_course_cmd_rad > 0.0  # course command rotated CCW, towards the line
    assert c.roll_rate_rps < 0.0  # left wing down


def test_far_from_line_approaches_at_chi_inf():
    g = GuidanceGains()
    ap = Autopilot(g, 0.5)
    ap.track_line(synthetic(y=-1e6), [0, 0], [1000, 0], 1000.0, 40.0, DT_G)
    assert ap.last_course_cmd_rad == pytest.approx(g.chi_inf_rad, rel=1e-3)


def test_bank_command_is_limited():
    g = GuidanceGains()
    ap = Autopilot(g, 0.5)
    ap.hold(synthetic(course=0.0), math.pi * 0.9, 1000.0, 40.0, DT_G)
    assert abs(ap.last_bank_cmd_rad) == pytest.approx(g.max_bank_rad)


def test_turn_compensation_nz_is_one_over_cos_bank():
    ap = Autopilot(GuidanceGains(), 0.5)
    phi = math.radians(30.0)
    c = ap.hold(synthetic(roll=phi), 0.0, 1000.0, 40.0, DT_G)
    assert c.nz_g == pytest.approx(1.0 / math.cos(phi), rel=1e-6)


def test_manoeuvre_limits_follow_the_stall_speed():
    g = GuidanceGains(stall_speed_eas_mps=25.0, stall_nz_margin=0.85)
    ap = Autopilot(g, 0.5)
    nz, bank = ap.manoeuvre_limits(50.0, 0.0)  # 2 Vs at sea level
    assert nz == g.nz_max_g and bank == g.max_bank_rad  # 0.85 x 4 = 3.4 g > 2.5 g
    nz, bank = ap.manoeuvre_limits(28.0, 0.0)  # 1.12 Vs
    assert nz == pytest.approx(0.85 * 1.12**2)
    assert bank == pytest.approx(math.acos(1.0 / (0.85 * 1.12**2)))
    # Same TAS at 1000 m is a lower EAS (ISA density ratio 0.9075): less load factor.
    nz_hi, _ = ap.manoeuvre_limits(30.0, 1000.0)
    assert nz_hi == pytest.approx(0.85 * 1.44 * 0.9075, rel=1e-3)
    nz, bank = ap.manoeuvre_limits(25.0, 0.0)  # at the stall: wings level
    assert nz == 1.0 and bank == pytest.approx(math.radians(5.0))


def test_trim_nz_offset_is_applied():
    ap = Autopilot(GuidanceGains(), 0.5, trim_nz_g=0.98)
    assert ap.hold(synthetic(), 0.0, 1000.0, 40.0, DT_G).nz_g == pytest.approx(0.98)


def test_speed_loop_sign_and_anti_windup():
    g = GuidanceGains()
    ap = Autopilot(g, 0.5)
    slow = synthetic(v=30.0)
    c = ap.hold(slow, 0.0, 1000.0, 40.0, DT_G)
    assert c.throttle > 0.5
    for _ in range(10000):  # 500 s of an unreachable speed
        c = ap.hold(slow, 0.0, 1000.0, 80.0, DT_G)
    assert c.throttle == 1.0
    assert ap._i_speed <= g.speed_int_max
    # Once the speed is reached the integrator has not wound up: throttle drops at once.
    c = ap.hold(synthetic(v=80.0), 0.0, 1000.0, 80.0, DT_G)
    assert c.throttle < 1.0


def test_altitude_loop_climbs_when_low_and_nz_is_limited():
    g = GuidanceGains()
    ap = Autopilot(g, 0.5)
    c = ap.hold(synthetic(h=900.0), 0.0, 1000.0, 40.0, DT_G)
    assert c.nz_g > 1.0
    c = ap.hold(synthetic(h=900.0, vz=-30.0), 0.0, 1000.0, 40.0, DT_G)
    assert c.nz_g == g.nz_max_g


def test_route_switching_logic_on_synthetic_states():
    ap = Autopilot(GuidanceGains(), 0.5)
    wps = [[0, 0, 1000], [2000, 0, 1000], [2000, 2000, 1060]]
    rt = RouteTracker(ap, wps, 40.0)
    lead = rt._fillets[0].lead_m
    rt.update(synthetic(x=2000.0 - lead - 1.0), DT_G)
    assert rt.leg_index == 0 and not rt.in_turn and rt.on_straight
    rt.update(synthetic(x=2000.0 - lead + 1.0), DT_G)
    assert rt.in_turn and not rt.on_straight
    rt.update(synthetic(x=2000.0, y=lead + 1.0, course=math.pi / 2), DT_G)
    assert rt.leg_index == 1 and not rt.in_turn and not rt.on_straight  # settling
    rt.update(synthetic(x=2000.0, y=1900.0, course=math.pi / 2), DT_G)
    assert rt.on_straight
    # Ramp from the roll-out point (lead past the corner) to the end of this last leg.
    assert rt.h_route_m == pytest.approx(1000.0 + 60.0 * (1900.0 - lead) / (2000.0 - lead))
    rt.update(synthetic(x=2000.0, y=2100.0, course=math.pi / 2), DT_G)
    assert rt.done and not rt.on_straight


def test_reference_shaping_limits_climb_and_acceleration():
    g = GuidanceGains()
    ap = Autopilot(g, 0.5)
    for _ in range(100):  # 5 s of a 500 m / 10 m/s command step
        ap.hold(synthetic(h=1000.0, v=40.0), 0.0, 1500.0, 50.0, DT_G)
    assert ap.h_ref_m == pytest.approx(1000.0 + g.climb_ref_fraction * g.climb_rate_max_mps * 5.0)
    assert ap.v_ref_mps == pytest.approx(40.0 + g.accel_ref_mps2 * 5.0)
    # A reachable command is taken exactly.
    ap.hold(synthetic(h=1000.0, v=40.0), 0.0, ap.h_ref_m + 0.01, ap.v_ref_mps - 0.01, DT_G)
    assert ap.h_ref_m == pytest.approx(1000.0 + g.climb_ref_fraction * g.climb_rate_max_mps * 5.0 + 0.01)


# ----------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("type_name", ["ew_uav", "strike_uav"])
def test_closed_route_with_climb_and_square_turns(type_name):
    """Shortened route_demo: 4 legs of 2.5 km, 90-degree turns, a 150 m climb and descent."""
    af = Airframe(type_name, ORIGIN)
    af.trim([-400.0, -200.0, 1980.0], 0.3, 40.0)
    wps = np.array([[0, 0, 2000], [2500, 0, 2000], [2500, 2500, 2150], [0, 2500, 2150]], float)
    rt = RouteTracker(Autopilot.for_airframe(af), wps, [40.0, 45.0, 40.0, 42.0], loop=True)
    xt, dh, dv, legs = [], [], [], set()

    def record(s):
        legs.add(rt.leg_index)
        if rt.on_straight and s.t_s > 30.0:
            xt.append(rt.cross_track_m)
            dh.append(s.pos_enu_m[2] - rt.h_cmd_m)
            dv.append(s.airspeed_mps - rt.v_cmd_mps)

    fly(af, lambda s: rt.update(s, DT_G), 330.0, record)
    assert legs == {0, 1, 2, 3}
    assert len(xt) > 2000

    def rms(a):
        return float(np.sqrt(np.mean(np.square(a))))

    assert rms(xt) <= 10.0
    assert rms(dh) <= 5.0
    assert rms(dv) <= 1.5


def test_square_turn_does_not_overshoot_the_next_leg():
    af = Airframe("ew_uav", ORIGIN)
    af.trim([0.0, 0.0, 2000.0], 0.0, 45.0)
    wps = np.array([[0, 0, 2000], [2000, 0, 2000], [2000, 3000, 2000]], float)
    rt = RouteTracker(Autopilot.for_airframe(af), wps, 45.0)
    east_of_leg2 = []
    fly(
        af,
        lambda s: rt.update(s, DT_G),
        90.0,
        lambda s: east_of_leg2.append(s.pos_enu_m[0] - 2000.0) if rt.leg_index == 1 else None,
    )
    assert rt.leg_index == 1
    assert max(east_of_leg2) < 10.0  # overshoot beyond the new leg's line


def test_track_line_converges_from_an_offset_like_a_wingman():
    """The formation primitive: join a line 300 m to the left, then hold it."""
    af = Airframe("strike_uav", ORIGIN)
    af.trim([0.0, 0.0, 2000.0], 0.0, 40.0)
    ap = Autopilot.for_airframe(af)
    a, b = np.array([0.0, 300.0]), np.array([1000.0, 300.0])
    e = []
    fly(
        af,
        lambda s: ap.track_line(s, a, b, 2050.0, 44.0, DT_G),
        90.0,
        lambda s: e.append(s.pos_enu_m[1] - 300.0),
    )
    e = np.array(e)
    assert np.max(e) < 15.0  # no large overshoot past the line
    assert np.all(np.abs(e[-400:]) < 2.0)  # the last 20 s on the line
    s = af.state()
    assert s.pos_enu_m[2] == pytest.approx(2050.0, abs=2.0)
    assert s.airspeed_mps == pytest.approx(44.0, abs=0.5)


@pytest.mark.parametrize("type_name", ["ew_uav", "strike_uav"])
def test_slow_banked_flight_never_stalls(type_name):
    """Commanded below the stall speed in a steep orbit (a wingman told to slow down in a
    turn): the speed floor and the alpha protection keep the wing flying; no deep stall,
    no altitude lost."""
    af = Airframe(type_name, ORIGIN)
    af.trim([0.0, 0.0, 2000.0], 0.0, 40.0)
    ap = Autopilot.for_airframe(af)
    alphas, heights = [], []

    def rec(s):
        alphas.append(s.alpha_rad)
        heights.append(s.pos_enu_m[2])

    fly(af, lambda s: ap.track_orbit(s, [0.0, 300.0], 250.0, True, 2000.0, 24.0, DT_G), 90.0, rec)
    assert max(alphas) < math.radians(14.0)  # CLmax is at about 14 deg
    assert min(heights) > 1970.0
    stall = af.stall_speed_mps / math.sqrt(0.822)  # 1-g stall TAS at 2000 m (sigma 0.822)
    assert af.state().airspeed_mps > 1.15 * stall
