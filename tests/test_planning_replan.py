"""Incremental re-planning (issue 15 item 2) against fresh plans and a whole-map Dijkstra.

The cost-to-go repair is checked against a full Dijkstra on the same grid; re-planned routes
against a fresh plan from the same state on the same field and against the independent
whole-map 16-connected Dijkstra of ``test_planning_complete`` (no turn or leg limits); the
constraints are restated here, not taken from the planner.
"""

import math

import numpy as np
import pytest
from test_planning import _check_constraints
from test_planning_complete import ALT, _reference

from decision.costmap import CostGrid, repair_cost_to_go
from decision.planning import PlannerConfig, PlatformLimits, plan_route, planning_bounds, replan
from decision.threats import NoFlyZone, Radar, ThreatField, WeaponSite

LIM = PlatformLimits(min_leg_m=1000.0, max_turn_rad=math.radians(60), z_min_m=300.0, z_max_m=4000.0)
CFG = PlannerConfig(leg_m=2000.0, n_climb=1)


def _field(rng, n_radars=6, size=40e3):
    radars = tuple(
        Radar(
            (rng.uniform(5e3, size - 5e3), rng.uniform(-size / 2, size / 2), 0.0),
            rng.uniform(3e3, 6e3),
            id=f"r{i}",
        )
        for i in range(n_radars)
    )
    weapons = (
        WeaponSite((rng.uniform(10e3, 30e3), rng.uniform(-10e3, 10e3), 0.0), 500.0, 3500.0, 6000.0, 0.6),
    )
    x = rng.uniform(12e3, 28e3)
    y = rng.uniform(-14e3, 4e3)
    nfz = (NoFlyZone([(x, y), (x + 2500.0, y), (x + 2500.0, y + 9000.0), (x, y + 9000.0)]),)
    return ThreatField(radars, weapons, nfz)


def _state_along(route, frac):
    cum = np.r_[0.0, np.cumsum(route.leg_length_m)]
    s = frac * route.length_m
    k = int(np.searchsorted(cum, s, side="right")) - 1
    pos = route.waypoints[k] + (s - cum[k]) / route.leg_length_m[k] * (
        route.waypoints[k + 1] - route.waypoints[k]
    )
    return pos, float(route.leg_headings_rad[k]), s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_repaired_cost_to_go_equals_a_full_dijkstra(seed):
    rng = np.random.default_rng(seed)
    field = _field(rng)
    grid = CostGrid.build(field, (-10e3, 50e3, -30e3, 30e3), 1000.0, ALT, field.radar_ranges(1.0), 1.0, 5.0)
    goal = (rng.uniform(30e3, 40e3), rng.uniform(-10e3, 10e3), ALT)
    ctg, succ = grid.cost_to_go_tree([(goal, 0.0)])
    c = rng.uniform(5e3, 30e3, 2)
    pop = ThreatField(
        (Radar((c[0], c[1], 0.0), 5000.0, weight=3.0, id="pop"),),
        (),
        (NoFlyZone([(c[0] + 6e3, c[1]), (c[0] + 8e3, c[1]), (c[0] + 8e3, c[1] + 6e3)]),),
    )
    new = grid.with_added(pop, pop.radar_ranges(1.0))
    rep, rsucc, n_solved = repair_cost_to_go(new, grid, ctg, succ)
    full, _ = new.cost_to_go_tree([(goal, 0.0)])
    assert 0 < n_solved < grid.nx * grid.ny  # local: not every node was solved again
    fin = np.isfinite(full)
    assert np.array_equal(fin, np.isfinite(rep))
    np.testing.assert_allclose(rep[fin], full[fin], rtol=1e-12)
    # the repaired tree is a shortest-path tree: every node's value is its tree edge plus the
    # value of its successor (edge costs restated: w_len + w_threat * mean density, x50 no-fly)
    v = rep.ravel()
    P = new.points()
    k = np.nonzero((rsucc >= 0) & np.isfinite(v))[0]
    L = np.linalg.norm(P[k, :2] - P[rsucc[k], :2], axis=1)
    dens = 0.5 * (new.rho[k] + new.rho[rsucc[k]])
    edge = L * (1.0 + 5.0 * dens) * np.where(new.blocked[k] | new.blocked[rsucc[k]], 50.0, 1.0)
    np.testing.assert_allclose(v[k], edge + v[rsucc[k]], rtol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_replan_after_popup_matches_a_fresh_plan_and_the_whole_map_optimum(seed):
    rng = np.random.default_rng(100 + seed)
    field = _field(rng)
    s = np.array([0.0, rng.uniform(-8e3, 8e3), ALT])
    g = np.array([40e3, rng.uniform(-8e3, 8e3), ALT])
    r = plan_route(field, s, math.atan2(g[1] - s[1], g[0] - s[0]), g, LIM, CFG)
    pos, hd, flown = _state_along(r, 0.2)
    c, _, _ = _state_along(r, 0.6)
    f2 = field.with_added(radars=[Radar((c[0], c[1], 0.0), 4000.0, weight=3.0, id="popup")])
    r2 = replan(r, f2, pos, hd, LIM, CFG, flown_m=flown)
    assert r2.reuse in ("repaired", "scratch")
    repaired = r2.reuse == "repaired"
    assert np.allclose(r2.waypoints[0], pos) and np.allclose(r2.waypoints[-1], g)
    _check_constraints(r2, f2, LIM, allow_partial_first=True)
    fresh = plan_route(f2, pos, hd, g, LIM, CFG)
    ref = _reference(f2, planning_bounds(f2, [pos, g], CFG), 500.0, pos, g)
    assert r2.total_cost <= 1.03 * fresh.total_cost, (r2.total_cost, fresh.total_cost)
    # the reference has no heading constraint at the start: allow a fresh plan's own excess
    assert r2.total_cost <= max(1.05 * ref, 1.02 * fresh.total_cost), (r2.total_cost, ref)
    # and the pop-up costs the re-planned route far less than it would the old one
    only = ThreatField(f2.radars[-1:])
    old_rest = np.vstack([pos, r.waypoints[np.searchsorted(np.cumsum(r.leg_length_m), flown) + 1 :]])
    assert only.evaluate_path(r2.waypoints).exposure < 0.5 * only.evaluate_path(old_rest).exposure
    assert repaired  # these cases all take the repair, not the fresh-plan fallback


def test_successive_popups_repair_the_repaired_field():
    rng = np.random.default_rng(7)
    field = _field(rng)
    s, g = np.array([0.0, 0.0, ALT]), np.array([40e3, 2e3, ALT])
    r = plan_route(field, s, 0.0, g, LIM, CFG)
    f, route, flown = field, r, 0.0
    for frac, k in ((0.15, 0), (0.3, 1)):
        pos, hd, d = _state_along(route, frac)
        c, _, _ = _state_along(route, 0.6)
        f = f.with_added(radars=[Radar((c[0], c[1], 0.0), 3500.0, weight=3.0, id=f"pop{k}")])
        route = replan(route, f, pos, hd, LIM, CFG, flown_m=flown + d)
        flown += d
        assert route.reuse == "repaired" and route.expansions == 0  # no search was needed
        _check_constraints(route, f, LIM, allow_partial_first=True)
        fresh = plan_route(f, pos, hd, g, LIM, CFG)
        assert route.total_cost <= 1.03 * fresh.total_cost
    # the second re-plan found the first one's repaired field in its cache and repaired it
    # again (same result as a field built from scratch on the final threats)
    cache = route.search_cache
    full, _ = cache.grid.cost_to_go_tree([(g, 0.0)])
    np.testing.assert_allclose(cache.heuristic.ctg[np.isfinite(full)], full[np.isfinite(full)], rtol=1e-12)
