"""The mission in wind (issue 11, item 4 and the acceptance figures).

Fast: the planner's ground-speed times and ranges against the analytic wind triangle (head,
tail and cross wind on a straight leg), still air bit-identical, the low-fuel check timing
the way home in the wind, ``uavsim batch --vary`` draws, and mini_raid with two strikers per
target in 10 m/s wind and light turbulence (arrival spread from the MCAP tracks).
The slow runs in wind (formation_demo, paper scenario 1) are in ``test_environment_slow.py``.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from mission_fakes import FakeMember, kinds, make_ctx, mini_spec
from wind_tracks import flown_arrivals, flown_spreads

from decision import eta
from decision.errors import InvalidInput
from decision.threats import ThreatField
from uavsim.batch.campaign import BatchError, ResultLog, draw_varied, parse_vary, plan_cases, run_batch
from uavsim.core.scenario import parse_scenario
from uavsim.io.mcap_read import read_states
from uavsim.mission.planner import MissionPlanner, flight_time_s, forecast_wind_enu
from uavsim.runner import run_scenario

ROOT = Path(__file__).resolve().parents[1]
WIND = {"wind_speed_mps": 10.0, "wind_from_deg": 60.0, "turbulence": "light"}
VA = 40.0
W = 10.0


def _raw(name: str) -> dict:
    with open(ROOT / "scenarios" / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def _wind(e: float, n: float):
    """A stand-in for Fleet.wind: the forecast (mean) wind is (e, n) at every height."""
    return SimpleNamespace(mean_wind_enu=lambda h: (e, n, 0.0))


# ----------------------------------------------------------------------------- analytic triangle

LEG = np.array([[0.0, 0.0, 2000.0], [12_000.0, 0.0, 2000.0]])  # 12 km due east


@pytest.mark.parametrize(
    "wind, gs",
    [
        ((-W, 0.0), VA - W),  # headwind: blowing west
        ((W, 0.0), VA + W),  # tailwind
        ((0.0, W), math.sqrt(VA**2 - W**2)),  # crosswind: crab, the along-track speed is the cosine leg
        ((0.0, -W), math.sqrt(VA**2 - W**2)),
        ((W * math.cos(math.radians(30)), W * math.sin(math.radians(30))), None),  # quartering
    ],
)
def test_straight_leg_time_is_length_over_the_wind_triangle_ground_speed(wind, gs):
    if gs is None:  # along = W cos 30, across = W sin 30
        gs = W * math.cos(math.radians(30)) + math.sqrt(VA**2 - (W * math.sin(math.radians(30))) ** 2)
    assert eta.path_time_s(LEG, VA, wind) == pytest.approx(12_000.0 / gs, rel=1e-12)
    # the same leg backwards: wind along the track changes sign, across does not matter
    back = eta.path_time_s(LEG[::-1], VA, wind)
    wa = wind[0]
    assert back == pytest.approx(12_000.0 / (-wa + math.sqrt(VA**2 - wind[1] ** 2)), rel=1e-12)


def test_polyline_time_sums_its_legs_and_skips_zero_legs():
    pts = [[0, 0], [3000, 0], [3000, 0], [3000, 4000]]  # east, a repeated point, north
    wind = (-W, W)
    want = 3000.0 / eta.ground_speed_mps(VA, 0.0, wind) + 4000.0 / eta.ground_speed_mps(VA, math.pi / 2, wind)
    assert eta.path_time_s(pts, VA, wind) == pytest.approx(want, rel=1e-12)
    assert eta.path_time_s([[5.0, 5.0]], VA, wind) == 0.0
    assert eta.path_time_s(LEG, 9.0, (0.0, W)) == math.inf  # the crosswind beats the airspeed
    with pytest.raises(InvalidInput):
        eta.path_time_s(LEG, 0.0)


def test_still_air_times_and_ranges_are_the_still_air_numbers_exactly():
    pts = np.array([[0.0, 0.0, 1.0], [1234.5, -987.6, 2.0], [-50.0, 4000.25, 3.0]])
    length = float(np.sum(np.hypot(*np.diff(pts[:, :2], axis=0).T)))
    for wind in (None, (0.0, 0.0)):
        assert eta.path_time_s(pts, 37.3, wind) == length / 37.3  # bit for bit
        assert eta.ground_range_m(123_456.7, 37.3, wind, 0.4) == 123_456.7
        assert eta.mean_ground_speed_mps(37.3, wind) == 37.3


def test_ground_range_along_a_course_and_averaged():
    air = 100_000.0
    assert eta.ground_range_m(air, VA, (-W, 0.0), 0.0) == pytest.approx(air * (VA - W) / VA)
    assert eta.ground_range_m(air, VA, (-W, 0.0), math.pi) == pytest.approx(air * (VA + W) / VA)
    # averaged over courses: the harmonic mean of g(chi); independent reference by quadrature
    chi = np.linspace(0.0, 2.0 * np.pi, 200_001)[:-1]
    g = -W * np.cos(chi) + np.sqrt(VA**2 - (W * np.sin(chi)) ** 2)
    assert eta.mean_ground_speed_mps(VA, (-W, 0.0)) == pytest.approx(1.0 / np.mean(1.0 / g), rel=1e-9)
    assert eta.mean_ground_speed_mps(VA, (-W, 0.0)) < VA  # wind always costs time on a round trip
    assert eta.ground_range_m(math.inf, VA, (-W, 0.0)) == math.inf


# ----------------------------------------------------------------------------- mission planner


def _ctx(wind=None, fuel_kg=5.0):
    spec = mini_spec(threats=ThreatField())
    m = FakeMember(1, [0.0, 0.0, 2000.0], fuel_kg=fuel_kg, burn=0.001)
    ctx, log, _ = make_ctx([m], {1: "B"}, spec)
    ctx.fleet.wind = wind
    return ctx, log, m


def test_planner_range_and_times_use_the_forecast_ground_speed():
    ctx0, _, m0 = _ctx()
    ctx, _, m = _ctx(_wind(-W, 0.0))  # blowing west
    v = ctx.spec.transit_speed_mps
    p0, p = MissionPlanner(ctx0, lambda: None), MissionPlanner(ctx, lambda: None)
    assert forecast_wind_enu(ctx0, 1) is None and forecast_wind_enu(ctx, 1) == (-W, 0.0)
    still = p0.range_m(m0)
    assert p0.range_m(m0, 0.3) == still  # still air: the course does not matter
    assert p.range_m(m, 0.0) == pytest.approx(still * (v - W) / v)  # east, into the wind
    assert p.range_m(m, math.pi) == pytest.approx(still * (v + W) / v)
    assert p.range_m(m) == pytest.approx(still * eta.mean_ground_speed_mps(v, (-W, 0.0)) / v)
    assert p.limits(m, 0.0).max_route_m == p.range_m(m, 0.0)
    assert flight_time_s(ctx, 1, LEG, v) == pytest.approx(12_000.0 / (v - W))
    assert flight_time_s(ctx0, 1, LEG, v) == 12_000.0 / v


def test_planning_into_the_wind_is_capped_by_the_ground_range():
    # 5 kg at 1 g/s with the 1.3 reserve: 3846 s of fuel = 146 km at 38 m/s in still air;
    # into a 10 m/s headwind it covers 108 km of ground, with it 185 km
    ctx, log, m = _ctx(_wind(-W, 0.0))
    p = MissionPlanner(ctx, lambda: None)
    east = p.range_m(m, 0.0)
    goal_e = np.array([east + 5000.0, 0.0, 2000.0])
    assert p.plan(m, m.state.pos_enu_m, 0.0, goal_e, why="upwind") is None
    assert kinds(log)[-1] == "plan_failed"
    goal_w = np.array([-(east + 5000.0), 0.0, 2000.0])
    assert p.plan(m, m.state.pos_enu_m, math.pi, goal_w, why="downwind") is not None


def test_low_fuel_check_times_the_way_home_at_the_ground_speed():
    from test_mission_tasking import _mission, _split_all

    def run(wind):
        ctx, log, tasking, _, _ = _mission(
            [[20_000.0, 0.0, 2000.0]], {1: "B"}, [("T1", [21_000.0, 0.0, 0.0], 1.0)]
        )
        ctx.fleet.wind = wind
        _split_all(ctx, tasking)
        st = ctx.member(1).state
        # 5 kg burnt in 100 s: home (20 km west at 38 m/s) takes 526 s still air = 26.3 kg,
        # x 1.3 reserve = 34.2 kg; into a 10 m/s headwind 714 s = 46.4 kg
        st.t_s, st.fuel_kg = 100.0, 40.0
        ctx.member(1).fuel0_kg = 45.0
        tasking.check_fuel({1: st})
        return "low_fuel" in kinds(log)

    assert not run(None)
    assert run(_wind(W, 0.0))  # blowing east: the way home is into the wind
    assert not run(_wind(-W, 0.0))


# ----------------------------------------------------------------------------- arrival hold in wind


def test_airspeed_for_time_inverts_the_leg_times():
    one = eta.RouteOption(6000.0, 0.0, (6000.0,), leg_course_rad=(0.0,))
    # headwind W on a straight leg: T(v) = L / (v - W)  ->  v = L / t + W
    assert eta.airspeed_for_time(one, 150.0, 30.0, 50.0, (-W, 0.0)) == pytest.approx(
        6000.0 / 150.0 + W, abs=1e-5
    )
    assert eta.airspeed_for_time(one, 100.0, 30.0, 50.0, (-W, 0.0)) == 50.0  # would need 70: the top
    assert eta.airspeed_for_time(one, 900.0, 30.0, 50.0, (-W, 0.0)) == 30.0
    two = eta.RouteOption(9000.0, 0.0, (6000.0, 3000.0), leg_course_rad=(0.0, math.pi))
    v = eta.airspeed_for_time(two, 200.0, 30.0, 50.0, (-W, 0.0))
    assert 6000.0 / (v - W) + 3000.0 / (v + W) == pytest.approx(200.0, rel=1e-6)
    assert eta.airspeed_for_time(two, 200.0, 30.0, 50.0) == 9000.0 / 200.0  # still air: L / t


def _striker_ctx(wind):
    from mission_fakes import FakeMember as FM

    from uavsim.flight.guidance import RouteTracker
    from uavsim.mission.arrival import EtaArrivalCoordinator

    spec = mini_spec(threats=ThreatField())
    m = FM(1, [0.0, 0.0, 2000.0])
    ctx, _, _ = make_ctx([m], {1: "B"}, spec)
    ctx.fleet.wind = wind
    task = ctx.tasks[1]
    task.role, task.target, task.phase = "striker", "T1", "ingress"
    # 6 km east, then 4 km back west to a point 250 m (the release range) short of the target
    wps = np.array([[0.0, 0.0, 2000.0], [6000.0, 0.0, 2000.0], [1750.0, 0.0, 2000.0]])
    task.tracker = RouteTracker(m.autopilot, wps, 38.0)
    return ctx, task, EtaArrivalCoordinator(ctx, lambda u, why: None)


def test_hold_speed_in_wind_is_one_airspeed_for_the_legs_left():
    ctx, task, arr = _striker_ctx(_wind(-W, 0.0))  # headwind out, tailwind back
    task.t_a = 100.0 + 270.0
    arr.hold_speed(task, task.tracker, ctx.member(1).state.pos_enu_m, 100.0)
    v = task.tracker.speed_override_mps
    # 6000 m into the wind, then 4250 - 250 = 4000 m with it, in 270 s
    assert 6000.0 / (v - W) + 4000.0 / (v + W) == pytest.approx(270.0, rel=1e-6)


def test_a_striker_fallen_behind_slips_the_team_t_a_and_the_other_slows():
    ctx, task, arr = _striker_ctx(_wind(-W, 0.0))
    ctx.targets["T1"].assigned[:] = [1]
    other = SimpleNamespace(t_a=None, wave=0, released=False)
    ctx.tasks[2] = other  # a second striker on T1 (only its schedule is read)
    ctx.targets["T1"].assigned.append(2)
    t_a = 100.0 + 200.0  # 6000 m into the wind + 4000 m with it in 200 s: beyond v_max - reserve
    for t in (task, other):
        t.t_a = t_a
    ctx.targets["T1"].t_a = ctx.targets["T1"].wave_t_a[0] = t_a
    arr.hold_speed(task, task.tracker, ctx.member(1).state.pos_enu_m, 100.0)
    v_top = ctx.spec.v_max_mps - (arr.speed_margin_mps() - 2.0)
    want = 100.0 + 6000.0 / (v_top - W) + 4000.0 / (v_top + W)
    assert task.t_a == pytest.approx(want, rel=1e-9) and other.t_a == task.t_a
    assert ctx.targets["T1"].t_a == task.t_a and ctx.targets["T1"].wave_t_a[0] == task.t_a
    assert task.tracker.speed_override_mps == pytest.approx(v_top, abs=1e-4)


def _orbit_time_s(radius_m: float, va: float, wind: tuple[float, float]) -> float:
    """A ground-fixed circle flown at airspeed ``va`` in a steady wind: the integral of
    ds / V_g over the circle, V_g along the tangent from the wind triangle (midpoint rule)."""
    th = (np.arange(20_000) + 0.5) * (2.0 * math.pi / 20_000)
    tx, ty = -np.sin(th), np.cos(th)
    along = wind[0] * tx + wind[1] * ty
    cross = wind[0] * ty - wind[1] * tx
    vg = along + np.sqrt(va**2 - cross**2)
    return float(np.sum(radius_m * (2.0 * math.pi / 20_000) / vg))


def test_a_striker_early_at_the_band_floor_holds_one_orbit_if_t_a_stays_in_reach():
    ctx, task, arr = _striker_ctx(_wind(-W, 0.0))
    spec = ctx.spec
    ctx.layer_alt[1] = 2000.0
    logged: list[str] = []
    ctx.log = lambda kind, *rest: logged.append(kind)  # type: ignore[method-assign]
    # 6000 m into the wind, 4000 m with it: 341 s at v_min, 217 s at v_max
    t_min = 6000.0 / (spec.v_min_mps - W) + 4000.0 / (spec.v_min_mps + W)
    t_top = 6000.0 / (spec.v_max_mps - W) + 4000.0 / (spec.v_max_mps + W)
    t_orbit = _orbit_time_s(spec.jammer_orbit_radius_m, spec.v_min_mps, (-W, 0.0))
    pos = ctx.member(1).state.pos_enu_m
    task.t_a = 100.0 + t_min + 1.0  # 1 s early at the floor: inside the tolerance, no orbit
    arr.hold_speed(task, task.tracker, pos, 100.0)
    assert task.loiter_until is None and task.tracker.speed_override_mps == spec.v_min_mps
    task.t_a = 100.0 + t_top + t_orbit - 1.0  # early, but an orbit would make it late
    arr.hold_speed(task, task.tracker, pos, 100.0)
    assert task.loiter_until is None and task.tracker.speed_override_mps == spec.v_min_mps
    task.t_a = 100.0 + t_top + t_orbit + 30.0  # early, and an orbit still leaves 30 s in hand
    arr.hold_speed(task, task.tracker, pos, 100.0)
    assert task.loiter_until == pytest.approx(100.0 + t_orbit, rel=1e-3)
    assert task.tracker.speed_override_mps == spec.v_min_mps
    # the orbit starts where the striker is: its centre one radius to the left, on its layer
    assert np.linalg.norm(task.hold_point[:2] - pos[:2]) == pytest.approx(spec.jammer_orbit_radius_m)
    assert task.hold_point[2] == 2000.0
    assert logged == ["loiter"]
    # after it, the speed hold brings it to the release circle at t_a from the same place
    task.loiter_until = None
    arr.hold_speed(task, task.tracker, pos, task.t_a - t_top - 30.0)
    v = task.tracker.speed_override_mps
    assert 6000.0 / (v - W) + 4000.0 / (v + W) == pytest.approx(t_top + 30.0, rel=1e-6)


def test_turn_back_is_the_arc_less_its_progress_along_the_leg():
    from uavsim.mission.arrival import TURN_BACK_MIN_RAD, turn_back_m

    r = 400.0
    for dchi in (math.radians(45.0), math.radians(90.0), math.radians(140.0), math.pi):
        # kinematic reference: fly the arc in small steps from heading dchi to the leg's (0)
        n = 100_000
        th = dchi - (np.arange(n) + 0.5) * (dchi / n)
        ds = r * dchi / n
        progress = float(np.sum(np.cos(th)) * ds)  # along the leg (east)
        assert turn_back_m(dchi, 0.0, r) == pytest.approx(r * dchi - progress, rel=1e-6)
        assert turn_back_m(-dchi + 2.0 * math.pi, 0.0, r) == pytest.approx(turn_back_m(dchi, 0.0, r))
    assert turn_back_m(TURN_BACK_MIN_RAD * 0.99, 0.0, r) == 0.0


def test_remaining_legs_count_the_turn_back_of_a_striker_heading_away():
    from uavsim.mission.arrival import remaining_legs, turn_back_m

    ctx, task, arr = _striker_ctx(_wind(-W, 0.0))
    pos = ctx.member(1).state.pos_enu_m
    plain, crs = remaining_legs(task.tracker, pos, 250.0)
    aligned, _ = remaining_legs(task.tracker, pos, 250.0, turn_from=(0.0, 300.0))
    assert aligned == plain  # on its way: nothing added
    away, crs_away = remaining_legs(task.tracker, pos, 250.0, turn_from=(math.pi, 300.0))
    assert away[1:] == plain and crs_away[1:] == crs and math.isnan(crs_away[0])
    assert away[0] == pytest.approx(turn_back_m(math.pi, crs[0], 300.0)) == pytest.approx(300.0 * math.pi)
    # the speed hold flies the turn too: heading away, it needs more airspeed for the same t_a
    task.t_a = 100.0 + 300.0
    arr.hold_speed(task, task.tracker, pos, 100.0)
    v_aligned = task.tracker.speed_override_mps
    ctx.member(1).state.course_rad = math.pi
    arr.hold_speed(task, task.tracker, pos, 100.0)
    assert task.tracker.speed_override_mps > v_aligned + 1.0


def test_flown_wind_learns_the_along_track_shortfall_and_ignores_turns():
    from uavsim.mission.arrival import FLOWN_WIND_TAU_S

    ctx, task, arr = _striker_ctx(_wind(-W, 0.0))
    st = ctx.member(1).state
    st.airspeed_mps = 45.0
    st.vel_enu_mps = np.array([45.0 - W - 2.0, 0.0, 0.0])  # 2 m/s slower over ground than forecast
    t = 0.0
    for _ in range(int(20 * FLOWN_WIND_TAU_S)):  # 20 time constants in 1 s steps
        w = arr.flown_wind(1, 0.0, (-W, 0.0), t)
        t += 1.0
    assert w == pytest.approx((-W - 2.0, 0.0), abs=1e-3)  # the forecast plus a 2 m/s headwind
    st.vel_enu_mps = np.array([0.0, 30.0, 0.0])  # turning onto the leg: not a sample
    assert arr.flown_wind(1, 0.0, (-W, 0.0), t + 1.0) == pytest.approx(w)
    ctx.fleet.wind = None  # still air: the hold never asks


def test_eta_margin_grows_with_the_declared_turbulence():
    from uavsim.mission.arrival import ETA_SPEED_MARGIN_MPS, TURBULENCE_ETA_MARGIN_MPS

    ctx, _, arr = _striker_ctx(None)
    assert arr.speed_margin_mps() == ETA_SPEED_MARGIN_MPS  # still air: as before
    for level in ("none", "light", "moderate", "severe"):
        w = _wind(-W, 0.0)
        w.spec = SimpleNamespace(turbulence=level)
        ctx.fleet.wind = w
        want = min(ETA_SPEED_MARGIN_MPS + TURBULENCE_ETA_MARGIN_MPS[level], 0.5 * (50.0 - 34.0) - 0.5)
        assert arr.speed_margin_mps() == want
    assert TURBULENCE_ETA_MARGIN_MPS["light"] > 0.0


# ----------------------------------------------------------------------------- batch --vary


def test_vary_parsing_and_one_line_errors():
    v = parse_vary("environment.wind_from_deg=uniform:0:360")
    assert (v.key, v.kind, v.args) == ("environment.wind_from_deg", "uniform", (0.0, 360.0))
    assert parse_vary("environment.turbulence=choice:light,moderate").args == ("light", "moderate")
    assert parse_vary("a.b=normal:10:2").args == (10.0, 2.0)
    for bad in (
        "x",
        "a=gauss:1:2",
        "a=uniform:5:1",
        "a=uniform:0",
        "a=normal:0:-1",
        "a=choice:",
        "a=uniform:x:1",
    ):
        with pytest.raises(BatchError) as e:
            parse_vary(bad)
        assert "\n" not in str(e.value)


def test_vary_draws_are_deterministic_per_case_seed_and_apart_from_the_run_stream():
    vary = [parse_vary("environment.wind_from_deg=uniform:0:360")]
    a = plan_cases(16, 5, {"duration_s": 10}, None, vary)
    b = plan_cases(16, 5, {"duration_s": 10}, None, vary)
    assert [c.overrides for c in a] == [c.overrides for c in b]
    dirs = [c.overrides["environment.wind_from_deg"] for c in a]
    assert all(0.0 <= d < 360.0 for d in dirs) and len(set(dirs)) == 16
    assert all(c.overrides["duration_s"] == 10 for c in a)
    # a second varied key does not change the first's draws (own stream per key)
    two = vary + [parse_vary("environment.wind_speed_mps=uniform:5:15")]
    assert [draw_varied(c.seed, two)["environment.wind_from_deg"] for c in a] == dirs
    # the draw is not the run's own first random number
    c = a[0]
    assert dirs[0] != round(float(np.random.default_rng(c.seed).uniform(0, 360)), 6)
    # common random numbers across sweep points, as the seeds
    sw = plan_cases(2, 5, None, [{"duration_s": 10}, {"duration_s": 20}], vary)
    assert sw[0].overrides["environment.wind_from_deg"] == sw[2].overrides["environment.wind_from_deg"]
    with pytest.raises(BatchError, match="both varied"):
        plan_cases(2, 5, {"environment.wind_from_deg": 3.0}, None, vary)


def test_batch_vary_route_demo_records_and_flies_the_drawn_wind(tmp_path):
    vary = [parse_vary("environment.wind_from_deg=uniform:0:360")]
    common = {"duration_s": 6.0, "environment.wind_speed_mps": 10.0, "environment.turbulence": "light"}
    res = run_batch(
        ROOT / "scenarios" / "route_demo.toml",
        runs=2,
        out_dir=tmp_path / "b",
        seed=3,
        overrides=common,
        vary=vary,
    )
    rows = sorted(ResultLog(tmp_path / "b" / "batch.csv").read().values(), key=lambda r: r["case"])
    assert [r["status"] for r in rows] == ["ok", "ok"]
    for r, c in zip(rows, plan_cases(2, 3, common, None, vary)):
        drawn = r["overrides"]["environment.wind_from_deg"]
        assert drawn == c.overrides["environment.wind_from_deg"]
        assert r["summary"]["environment"]["wind_from_deg"] == pytest.approx(drawn)  # what was flown
    (agg,) = res.aggregate
    assert "environment.wind_from_deg" not in agg["overrides"]
    got = agg["varied"]["environment.wind_from_deg"]
    ds = [r["overrides"]["environment.wind_from_deg"] for r in rows]
    assert got == {"min": min(ds), "max": max(ds)}
    assert json.loads((tmp_path / "b" / "batch.json").read_text())["vary"] == [vary[0].text()]
    with pytest.raises(BatchError, match="vary"):  # a resume with other draws is refused
        run_batch(
            ROOT / "scenarios" / "route_demo.toml",
            runs=2,
            out_dir=tmp_path / "b",
            seed=3,
            overrides=common,
            vary=[parse_vary("environment.wind_from_deg=uniform:0:90")],
            resume=True,
        )


# ----------------------------------------------------------------------------- acceptance runs


def _two_per_target(raw: dict) -> dict:
    for a in raw["aircraft"]:
        if a["type"] == "strike_uav":
            a["count"] = 4
    for t in raw["targets"]:
        t["demand"] = 2
    return raw


def test_mini_raid_two_strikers_per_target_in_wind_arrive_together(tmp_path):
    raw = _two_per_target(_raw("mini_raid"))
    raw["environment"] = dict(WIND)
    s = run_scenario(parse_scenario(raw, ROOT / "scenarios" / "mini_raid.toml"), out_dir=tmp_path)
    arrivals = flown_arrivals(tmp_path, raw, s)
    spreads = flown_spreads(tmp_path, raw, s)
    print("flown arrivals [s]:", arrivals, "spreads [s]:", spreads)
    assert all(u["status"] == "ok" for u in s["uavs"])
    assert set(spreads) == {"T1", "T2"}, arrivals  # both strikers of both targets accounted for
    assert max(spreads.values()) <= 2.0, spreads
    # The strikers of one target arrive together over one point: from the split on their
    # levels (each on its own layer, then its own stack level) keep them apart all the way,
    # checked on the flown tracks, not on the separation monitor. (The whole fleet's closest
    # pair is not checked here: right after mini_raid's early split a UAV still climbing from
    # the formation's join layer onto its own can cross another's path within 30 m.)
    states = read_states(tmp_path / "run.mcap")
    for tid, arr in arrivals.items():
        a, b = sorted(arr)
        n = min(len(states[a]["t_s"]), len(states[b]["t_s"]))
        d = np.linalg.norm(
            np.asarray(states[a]["pos_enu_m"])[:n] - np.asarray(states[b]["pos_enu_m"])[:n], axis=1
        )
        assert d.min() >= 30.0, (tid, a, b, float(d.min()))
