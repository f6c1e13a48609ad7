"""[environment]: spec parsing, the pure wind / gust model, turbulence mapping, trim in wind,
ground-speed ETA (eqs. 1-6 in wind), and route_demo flown in wind and MIL-spec turbulence."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from decision import eta
from uavsim.core.frames import Origin
from uavsim.core.scenario import ScenarioError, load_scenario
from uavsim.core.sections import SectionError, parse_spec
from uavsim.core.specs.environment import EnvironmentSpec
from uavsim.flight.airframe import Airframe
from uavsim.flight.environment import MILSPEC_TURBULENCE, WindField, turbulence_setting
from uavsim.flight.fleet import jsbsim_seed
from uavsim.runner import run_scenario

ROOT = Path(__file__).resolve().parents[1]
ROUTE = ROOT / "scenarios" / "route_demo.toml"
KT = 0.514444444


def _env(**kw) -> EnvironmentSpec:
    return parse_spec(EnvironmentSpec, kw, "environment")


# ----------------------------------------------------------------------------- spec


def test_spec_defaults_and_set_when_section_omitted():
    assert load_scenario(ROUTE).section("environment") is None
    sc = load_scenario(ROUTE, {"environment.turbulence": "moderate", "environment.wind_from_deg": 90})
    env = sc.section("environment")
    assert env.turbulence == "moderate" and env.wind_from_deg == 90.0 and env.wind_speed_mps == 0.0


@pytest.mark.parametrize(
    "table, key, why",
    [
        ({"turbulence": "heavy"}, "environment.turbulence", "one of"),
        ({"wind_speed_mps": -1}, "environment.wind_speed_mps", ">= 0"),
        ({"wind_from_deg": 400}, "environment.wind_from_deg", "<= 360"),
        (
            {"wind_profile": {"kind": "table", "heights_m": [0, 10]}},
            "environment.wind_profile.heights_m",
            ">= 2",
        ),
        (
            {"gusts": [{"start_s": 1, "duration_s": 0, "amplitude_mps": 3}]},
            "environment.gusts[0].duration_s",
            "> 0",
        ),
        ({"gusts": [{"start_s": 1}]}, "environment.gusts[0].duration_s", "missing"),
    ],
)
def test_spec_bad_values_name_the_key(table, key, why):
    with pytest.raises(SectionError) as e:
        parse_spec(EnvironmentSpec, table, "environment")
    assert e.value.key == key and why in e.value.reason


def test_bad_set_is_a_one_line_scenario_error():
    with pytest.raises(ScenarioError) as e:
        load_scenario(ROUTE, {"environment.turbulence": "heavy"})
    assert "\n" not in str(e.value) and "environment.turbulence" in str(e.value)


# ----------------------------------------------------------------------------- wind model


@pytest.mark.parametrize(
    "from_deg, to_en",
    [(0.0, (0.0, -1.0)), (90.0, (-1.0, 0.0)), (180.0, (0.0, 1.0)), (270.0, (1.0, 0.0))],
)
def test_meteorological_direction(from_deg, to_en):
    # a wind FROM the north blows towards the south (METAR convention)
    w = WindField(_env(wind_speed_mps=10.0, wind_from_deg=from_deg)).mean_wind_enu(2000.0)
    assert w == pytest.approx((10 * to_en[0], 10 * to_en[1], 0.0), abs=1e-12)


def test_profiles_power_and_table():
    p = WindField(
        _env(wind_speed_mps=5.0, wind_profile={"kind": "power", "reference_height_m": 10, "exponent": 0.2})
    )
    assert p.mean_wind_enu(1000.0)[1] == pytest.approx(-5.0 * 100**0.2)
    t = WindField(
        _env(
            wind_speed_mps=4.0,
            wind_profile={"kind": "table", "heights_m": [0, 100, 1100], "factors": [0, 1, 3]},
        )
    )
    assert t.mean_wind_enu(600.0)[1] == pytest.approx(-4.0 * 2.0)
    assert t.mean_wind_enu(5000.0)[1] == pytest.approx(-12.0)


def test_one_minus_cosine_gust_shape_and_region():
    w = WindField(
        _env(
            gusts=[
                {
                    "start_s": 10.0,
                    "duration_s": 4.0,
                    "amplitude_mps": 6.0,
                    "from_deg": 270.0,
                    "vertical_mps": 2.0,
                    "center_enu_m": [0.0, 0.0],
                    "radius_m": 500.0,
                }
            ]
        )
    )
    assert w.wind_enu(9.0, (0, 0, 100)) == (0.0, 0.0, 0.0)
    assert w.wind_enu(12.0, (0, 0, 100)) == pytest.approx((6.0, 0.0, 2.0))  # peak at mid duration
    assert w.wind_enu(11.0, (0, 0, 100))[0] == pytest.approx(6.0 * 0.5 * (1 - math.cos(math.pi / 2)))
    assert w.wind_enu(12.0, (600, 0, 100)) == (0.0, 0.0, 0.0)  # outside the region
    assert w.wind_enu(14.5, (0, 0, 100)) == (0.0, 0.0, 0.0)


def test_turbulence_mapping_and_seeds():
    assert MILSPEC_TURBULENCE["light"] == (pytest.approx(15 * KT), 3)
    assert MILSPEC_TURBULENCE["moderate"] == (pytest.approx(30 * KT), 4)
    assert MILSPEC_TURBULENCE["severe"] == (pytest.approx(45 * KT), 6)
    assert turbulence_setting("none", "dryden") is None
    s = turbulence_setting("light", "tustin")
    assert s.jsbsim_type == 4 and s.severity == 3
    seeds = {jsbsim_seed(1, u) for u in range(1, 33)}
    assert len(seeds) == 32 and jsbsim_seed(1, 1) != jsbsim_seed(2, 1)


# ----------------------------------------------------------------------------- airframe in wind


def test_wind_reaches_jsbsim_air_relative_velocity():
    af = Airframe("ew_uav", Origin(40.1, 98.4, 0.0))
    af.trim(np.array([0.0, 0.0, 2000.0]), 0.0, 40.0)
    assert not af.state().wind_enu_mps.any()
    wind = np.array([6.0, -8.0, 0.0])  # ENU
    af.set_wind_enu(*wind)
    af.run(12)
    s = af.state()
    assert s.wind_enu_mps == pytest.approx(wind, abs=1e-9)
    # JSBSim's true airspeed is the speed relative to the air mass: |v_ground - wind|
    assert s.airspeed_mps == pytest.approx(float(np.linalg.norm(s.vel_enu_mps - wind)), rel=1e-6)


def test_mean_wind_ramps_in_after_trim():
    w = WindField(_env(wind_speed_mps=10.0, wind_from_deg=270.0))
    assert w.wind_enu(0.0, (0, 0, 100))[0] == 0.0
    assert w.wind_enu(5.0, (0, 0, 100))[0] == pytest.approx(5.0)
    assert w.wind_enu(30.0, (0, 0, 100))[0] == pytest.approx(10.0)


# ----------------------------------------------------------------------------- ETA in wind


def test_ground_speed_analytic():
    assert eta.ground_speed_mps(40.0, 0.0, (-10.0, 0.0)) == pytest.approx(30.0)  # headwind
    assert eta.ground_speed_mps(40.0, 0.0, (10.0, 0.0)) == pytest.approx(50.0)  # tailwind
    assert eta.ground_speed_mps(40.0, 0.0, (0.0, 10.0)) == pytest.approx(math.sqrt(40**2 - 10**2))  # crab
    assert eta.ground_speed_mps(5.0, 0.0, (0.0, 10.0)) == 0.0
    g = eta.ground_speed_mps(37.0, 0.7, (3.0, -9.0))
    assert eta.airspeed_for_ground_speed(g, 0.7, (3.0, -9.0)) == pytest.approx(37.0)


def _two_leg_uav(uid: str) -> eta.EtaUAV:
    r = eta.RouteOption(9000.0, 0.0, (6000.0, 3000.0), "r", leg_course_rad=(0.0, math.pi / 2))
    return eta.EtaUAV(uid, (r,), 30.0, 50.0)


def test_zero_wind_is_still_air():
    u = _two_leg_uav("a")
    p0 = eta.coordinate([u])
    p1 = eta.coordinate([u], wind_enu_mps=(0.0, 0.0))
    assert p0.t_a_s == p1.t_a_s and p0.total_cost == p1.total_cost
    assert np.array_equal(p0.schedules[0].leg_end_times_s, p1.schedules[0].leg_end_times_s)


def test_coordinate_in_wind_times_from_ground_speed():
    wind = (-10.0, 0.0)  # blowing towards the west: headwind on the east leg, crosswind on the north leg
    a = _two_leg_uav("a")
    b = eta.EtaUAV(
        "b", (eta.RouteOption(9000.0, 0.0, (9000.0,), "s", leg_course_rad=(math.pi,)),), 30.0, 50.0
    )
    plan = eta.coordinate([a, b], wind_enu_mps=wind, rule="earliest")
    # a at full speed 50 m/s: 6000/40 + 3000/sqrt(50^2-10^2); b (tailwind) can be earlier: t_a = a's
    t_a = 6000.0 / 40.0 + 3000.0 / math.sqrt(50.0**2 - 10.0**2)
    assert plan.t_a_s == pytest.approx(t_a, rel=1e-9)
    sb = next(s for s in plan.schedules if s.uav_id == "b")
    assert 9000.0 / (sb.speed_mps + 10.0) == pytest.approx(t_a, rel=1e-9)  # b's airspeed + tailwind
    sa = next(s for s in plan.schedules if s.uav_id == "a")
    assert sa.leg_end_times_s[-1] == pytest.approx(t_a, rel=1e-9)


def test_orbit_leg_averages_headings():
    r = eta.RouteOption(1000.0, 0.0, (1000.0,), leg_course_rad=(math.nan,))
    t = eta.travel_time_s(r, 40.0, (10.0, 0.0))
    th = np.linspace(0, 2 * np.pi, 20001)[:-1]
    wa, wc = 10 * np.cos(th), -10 * np.sin(th)
    brute = float(np.mean(1000.0 / (wa + np.sqrt(40.0**2 - wc**2))))
    assert (
        t == pytest.approx(brute, rel=1e-6) and t > 1000.0 / 40.0
    )  # a wind always costs time round an orbit


# ----------------------------------------------------------------------------- flown


def _route(dur: float, wind_from: float, turb: str, seed: int | None = None) -> dict:
    over = {
        "duration_s": dur,
        "environment.wind_speed_mps": 10.0,
        "environment.wind_from_deg": wind_from,
        "environment.turbulence": turb,
    }
    return run_scenario(ROUTE, overrides=over, seed=seed)


def _worst(s: dict, key: str) -> float:
    return max(u["tracking"][key] for u in s["uavs"])


@pytest.fixture(scope="module")
def light_runs() -> dict[float, dict]:
    return {d: _route(240.0, d, "light") for d in range(0, 360, 45)}


def test_route_demo_wind_8_directions_light_turbulence(light_runs):
    for d, s in light_runs.items():
        assert all(u["status"] == "ok" for u in s["uavs"]), d
        assert _worst(s, "cross_track_rms_m") <= 10.0, d
        assert _worst(s, "altitude_rms_m") <= 8.0, d
        assert s["environment"]["turbulence"] == "light" and s["environment"]["wind_from_deg"] == d


def test_route_demo_airspeed_rms_light_turbulence(light_runs):
    # True airspeed (air-relative, gusts included) minus the shaped command, straight legs:
    # 1.2-1.9 m/s worst per direction with the air-mass couplings (2.2-2.9 without them).
    for d, s in light_runs.items():
        assert _worst(s, "airspeed_rms_mps") <= 2.5, d


def test_speed_couplings_only_in_moving_air():
    from uavsim.flight.fleet import Fleet
    from uavsim.flight.guidance import AIR_MASS_GAINS

    still = Fleet(load_scenario(ROUTE, {"duration_s": 2.0}))
    windy = Fleet(load_scenario(ROUTE, {"duration_s": 2.0, "environment.wind_speed_mps": 5.0}))
    for m in still.members.values():  # zero: still air flies bit-identically
        assert all(getattr(m.autopilot.gains, k) == 0.0 for k in AIR_MASS_GAINS)
    for m in windy.members.values():
        assert all(getattr(m.autopilot.gains, k) == v for k, v in AIR_MASS_GAINS.items())


def test_route_demo_moderate_turbulence_no_loss():
    s = _route(240.0, 45.0, "moderate")
    assert all(u["status"] == "ok" for u in s["uavs"])
    assert _worst(s, "cross_track_rms_m") <= 20.0


def test_turbulence_deterministic_per_seed():
    a, b, c = (_route(40.0, 120.0, "moderate", seed) for seed in (5, 5, 6))

    def strip(s: dict) -> dict:
        return {k: v for k, v in s.items() if k not in ("wall_time_s", "setup_wall_s", "realtime_factor")}

    assert strip(a) == strip(b)
    assert a["uavs"][0]["final_position_enu_m"] != c["uavs"][0]["final_position_enu_m"]


def test_still_air_summary_has_no_environment_block():
    s = run_scenario(ROUTE, overrides={"duration_s": 2.0})
    assert "environment" not in s


def test_crosswind_leg_is_flown_with_the_analytic_crab_angle():
    # 10 m/s wind from the north on the first (eastbound) leg: heading = course + asin(w / V_a)
    # into the wind (paper heading, CCW +: a wind from the north needs a left = positive crab).
    crab, xt = [], []

    def on_tick(t_s, fleet):
        if 60.0 <= t_s <= 140.0:
            for m in fleet.members.values():
                st = m.state
                d = (st.yaw_rad - st.course_rad + math.pi) % (2 * math.pi) - math.pi
                crab.append((d, st.airspeed_mps, st.wind_enu_mps[1]))
                xt.append(abs(st.pos_enu_m[1]))

    over = {"duration_s": 140.0, "environment.wind_speed_mps": 10.0, "environment.wind_from_deg": 0.0}
    run_scenario(ROUTE, overrides=over, on_tick=on_tick)
    d, va, wn = (np.array(c) for c in zip(*crab))
    expect = np.arcsin(-wn / va)  # wind towards the south (wn < 0): nose north of the track
    assert np.mean(d) == pytest.approx(np.mean(expect), abs=math.radians(1.0))
    assert np.mean(d) > math.radians(12.0)
    assert max(xt) < 10.0  # on the track (the first leg runs along y = 0)


def test_one_jsbsim_seed_per_aircraft_shared_by_turbulence_and_sensors():
    from uavsim.flight.fleet import Fleet

    sc = load_scenario(
        ROUTE, {"environment.turbulence": "light", "sensors.profile": "tactical", "duration_s": 2.0}
    )
    fleet = Fleet(sc, seed=11)
    for uid, m in fleet.members.items():
        assert m.airframe.get_property("simulation/randomseed") == jsbsim_seed(11, uid)
    af = next(iter(fleet.members.values())).airframe
    af.set_random_seed(jsbsim_seed(11, 1))  # the same seed again: allowed
    with pytest.raises(Exception, match="already"):
        af.set_random_seed(jsbsim_seed(11, 1) + 1)
    # the sensors' set-up no longer re-seeds JSBSim
    from uavsim.flight.navigation import setup_navigation

    setup_navigation(sc, fleet, 11)
    for uid, m in fleet.members.items():
        assert m.airframe.get_property("simulation/randomseed") == jsbsim_seed(11, uid)


def test_still_air_leaves_the_jsbsim_seed_alone():
    from uavsim.flight.fleet import Fleet

    for m in Fleet(load_scenario(ROUTE, {"duration_s": 2.0})).members.values():
        assert m.airframe._random_seed is None


def test_wind_steady_after_ramp_and_gusts():
    assert WindField(_env(wind_speed_mps=5.0)).steady_after_s == 10.0
    g = {"start_s": 30.0, "duration_s": 4.0, "amplitude_mps": 3.0}
    assert WindField(_env(wind_speed_mps=5.0, gusts=[g])).steady_after_s == 34.0
    p = {"kind": "power", "reference_height_m": 10, "exponent": 0.2}
    assert WindField(_env(wind_speed_mps=5.0, wind_profile=p)).steady_after_s == math.inf
