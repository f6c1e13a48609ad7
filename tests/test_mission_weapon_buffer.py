"""``mission.planner.weapon_buffer_m``: routes planned on weapon sites reaching that much
farther keep off the true envelope's edge, which the cheapest route otherwise rides (the
weapon cost falls to zero at r_max). Checked against the geometry of the planned routes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from mission_fakes import FakeMember, make_ctx, mini_spec

from decision.threats import ThreatField, WeaponSite
from uavsim.mission.planner import MissionPlanner

W = WeaponSite((10000.0, 0.0, 0.0), 300.0, 3000.0, 5000.0, 0.5, id="W5")


def _ctx(buffer_m: float):
    spec = mini_spec(threats=ThreatField(weapons=(W,)), targets=())
    spec = dataclasses.replace(spec, planner=dataclasses.replace(spec.planner, weapon_buffer_m=buffer_m))
    ctx, _, _ = make_ctx([FakeMember(1, [0.0, 500.0, 2000.0], fuel_kg=50.0)], {1: "A"}, spec)
    ctx.field = spec.threats
    return ctx


def _closest_m(route) -> float:
    """Least horizontal distance [m] from W5 to the route's polyline, finely sampled."""
    wp = np.asarray(route.waypoints, float)[:, :2]
    pts = np.concatenate([np.linspace(a, b, 200) for a, b in zip(wp[:-1], wp[1:])])
    return float(np.min(np.hypot(*(pts - np.asarray(W.pos_enu_m[:2])).T)))


def _route(buffer_m: float):
    ctx = _ctx(buffer_m)
    m = ctx.member(1)
    return ctx, MissionPlanner(ctx, lambda: None).plan(
        m, np.array([0.0, 500.0, 2000.0]), 0.0, np.array([20000.0, 500.0, 2000.0]), why="test"
    )


def test_no_buffer_is_the_true_field_itself():
    ctx = _ctx(0.0)
    assert ctx.planning_field() is ctx.field


def test_buffered_field_widens_only_the_planning_view_and_follows_pop_ups():
    ctx = _ctx(1500.0)
    f = ctx.planning_field()
    assert f is not ctx.field and [w.r_max_m for w in f.weapons] == [4500.0]
    assert [w.r_max_m for w in ctx.field.weapons] == [3000.0]  # the engagement's field is untouched
    assert ctx.planning_field() is f  # one copy per field
    ctx.field = ctx.field.with_added(weapons=[dataclasses.replace(W, pos_enu_m=(0.0, 9000.0, 0.0), id="W6")])
    assert [w.r_max_m for w in ctx.planning_field().weapons] == [4500.0, 4500.0]


def test_a_buffered_route_keeps_off_the_envelope_edge_the_unbuffered_one_rides():
    # Start and goal 500 m off the site's centre line: the straight leg would cross the
    # envelope, so both routes go round it.
    _, plain = _route(0.0)
    _, buffered = _route(1500.0)
    assert plain is not None and buffered is not None
    d_plain, d_buf = _closest_m(plain), _closest_m(buffered)
    assert d_plain < W.r_max_m + 100.0  # rides the edge (measured 2997 m: just inside)
    assert d_buf > W.r_max_m + 1400.0  # rides the buffered edge instead (measured 4497 m)
    assert d_buf > d_plain + 800.0
    assert buffered.length_m > plain.length_m  # the price: a longer way round


def test_buffer_key_validated_and_settable(tmp_path):
    from conftest import SCENARIOS

    from uavsim.core.scenario import ScenarioError, load_scenario

    sc = load_scenario(SCENARIOS / "mini_raid.toml", {"mission.planner.weapon_buffer_m": 750.0})
    assert sc.section("mission").planner.weapon_buffer_m == 750.0
    with pytest.raises(ScenarioError, match="weapon_buffer_m"):
        load_scenario(SCENARIOS / "mini_raid.toml", {"mission.planner.weapon_buffer_m": -1.0})
