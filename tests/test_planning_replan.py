"""Incremental re-planning (issue 15 item 2) against fresh plans and a whole-map Dijkstra.

The cost-to-go repair is checked against a full Dijkstra on the same grid; re-planned routes
against a fresh plan from the same state on the same field and against the independent
whole-map 16-connected Dijkstra of ``test_planning_complete`` (no turn or leg limits); the
constraints are restated here, not taken from the planner.
"""

import dataclasses
import math

import numpy as np
import pytest
from test_planning import _check_constraints
from test_planning_complete import ALT, _reference

from decision import costmap, planning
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


def _popup_grid(seed, spacing=1000.0):
    """A random field's grid, a goal, and the grid with a pop-up radar and no-fly zone."""
    rng = np.random.default_rng(seed)
    field = _field(rng)
    grid = CostGrid.build(field, (-10e3, 50e3, -30e3, 30e3), spacing, ALT, field.radar_ranges(1.0), 1.0, 5.0)
    goal = (rng.uniform(30e3, 40e3), rng.uniform(-10e3, 10e3), ALT)
    c = rng.uniform(5e3, 30e3, 2)
    pop = ThreatField(
        (Radar((c[0], c[1], 0.0), 5000.0, weight=3.0, id="pop"),),
        (),
        (NoFlyZone([(c[0] + 6e3, c[1]), (c[0] + 8e3, c[1]), (c[0] + 8e3, c[1] + 6e3)]),),
    )
    return grid, goal, grid.with_added(pop, pop.radar_ranges(1.0))


@pytest.mark.parametrize("seed, mode", [(0, "guide"), (1, "guide"), (2, "guide"), (3, "hard"), (4, "hard")])
def test_repaired_cost_to_go_equals_a_full_dijkstra(seed, mode):
    grid, goal, new = _popup_grid(seed)
    ctg, succ = grid.cost_to_go_tree([(goal, 0.0)], mode)
    rep, rsucc, n_solved = repair_cost_to_go(new, grid, ctg, succ, mode)
    full, _ = new.cost_to_go_tree([(goal, 0.0)], mode)
    assert 0 < n_solved < grid.nx * grid.ny  # local: not every node was solved again
    fin = np.isfinite(full)
    assert np.array_equal(fin, np.isfinite(rep))
    np.testing.assert_allclose(rep[fin], full[fin], rtol=1e-12)
    # the repaired tree is a shortest-path tree: every node's value is its tree edge plus the
    # value of its successor (edge costs restated: w_len + w_threat * mean density; a no-fly
    # end costs x50 in "guide" and removes the edge in "hard")
    v = rep.ravel()
    P = new.points()
    k = np.nonzero((rsucc >= 0) & np.isfinite(v))[0]
    L = np.linalg.norm(P[k, :2] - P[rsucc[k], :2], axis=1)
    assert np.all(L <= 1.5 * grid.spacing_m)  # tree edges join neighbours
    dens = 0.5 * (new.rho[k] + new.rho[rsucc[k]])
    bad = new.blocked[k] | new.blocked[rsucc[k]]
    if mode == "hard":
        assert not np.any(bad)
    edge = L * (1.0 + 5.0 * dens) * np.where(bad, 50.0, 1.0)
    np.testing.assert_allclose(v[k], edge + v[rsucc[k]], rtol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_repair_subgraph_from_neighbours_equals_the_edge_list_one(seed):
    """The repair builds its subgraph from each affected node's 8 neighbours; the grid's own
    edge list (filtered to the affected nodes) must give the same CSR graph entry for entry
    and the same exits (equal trees, not only equal costs: ties are broken alike)."""
    grid, goal, new = _popup_grid(seed, spacing=(750.0, 1000.0, 1250.0, 2000.0)[seed])
    for mode in ("guide", "hard"):
        ctg, succ = grid.cost_to_go_tree([(goal, 0.0)], mode)
        val = ctg.ravel()
        n = grid.nx * grid.ny
        changed = (new.rho > grid.rho) | (new.blocked & ~grid.blocked)
        nxt = np.where(succ < 0, np.arange(n), succ)
        # dependants: a tree walk node by node (not the pointer jumping of the repair)
        aff = np.zeros(n, dtype=bool)
        for u in np.nonzero(np.isfinite(val) & (succ >= 0))[0]:
            w = u
            while succ[w] >= 0 and not (changed[w] or changed[nxt[w]]):
                w = succ[w]
            aff[u] = succ[w] >= 0
        nodes = np.flatnonzero(aff)
        loc = np.full(n, -1)
        loc[nodes] = np.arange(nodes.size)
        a = costmap._local_graph_edges(new, aff, nodes, loc, val, mode)
        b = costmap._local_graph_nb(new, aff, nodes, loc, val, mode)
        assert nodes.size > 0
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_array_equal(a[2].indptr, b[2].indptr)
        np.testing.assert_array_equal(a[2].indices, b[2].indices)
        assert a[2].data.tobytes() == b[2].data.tobytes()
        # and the repair's own dependant set is this one
        _, _, k = repair_cost_to_go(new, grid, ctg, succ, mode)
        assert k == nodes.size


def _planned_with_popup_point(seed):
    """A random field, a 40 km route across it, the state 20 % along it (position, heading,
    flown distance) and the point 60 % along it where a pop-up appears."""
    rng = np.random.default_rng(100 + seed)
    field = _field(rng)
    s = np.array([0.0, rng.uniform(-8e3, 8e3), ALT])
    g = np.array([40e3, rng.uniform(-8e3, 8e3), ALT])
    r = plan_route(field, s, math.atan2(g[1] - s[1], g[0] - s[0]), g, LIM, CFG)
    pos, hd, flown = _state_along(r, 0.2)
    c, _, _ = _state_along(r, 0.6)
    return field, g, r, pos, hd, flown, c


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_replan_after_popup_matches_a_fresh_plan_and_the_whole_map_optimum(seed):
    field, g, r, pos, hd, flown, c = _planned_with_popup_point(seed)
    f2 = _popup(field, "radar", c)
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


def _popup(field, kind, c):
    if kind == "radar":
        return field.with_added(radars=[Radar((c[0], c[1], 0.0), 4000.0, weight=3.0, id="popup")])
    if kind == "weapon":
        return field.with_added(weapons=[WeaponSite((c[0], c[1], 0.0), 300.0, 3000.0, 6000.0, 0.8)])
    sq = [(c[0] - 1500.0, c[1] - 1500.0), (c[0] + 1500.0, c[1] - 1500.0), (c[0] + 1500.0, c[1] + 1500.0)]
    return field.with_added(no_fly=[NoFlyZone([*sq, (c[0] - 1500.0, c[1] + 1500.0)])])


@pytest.mark.parametrize("seed, kind", [(4, "weapon"), (5, "nfz"), (6, "radar"), (7, "weapon"), (8, "nfz")])
def test_replan_with_and_without_the_routes_cache_costs_a_fresh_plan(seed, kind):
    """Pop-up radars, weapon sites and no-fly zones: the re-plan reusing the route's grid and
    cost-to-go field (its cache) and one from the old field alone (no cache: the grid is
    rebuilt and the old legs costed up front) both cost what a fresh plan from the same state
    costs (within 3 %) and stay near the whole-map Dijkstra; constraints restated here."""
    field, g, r, pos, hd, flown, c = _planned_with_popup_point(seed)
    f2 = _popup(field, kind, c)
    fresh = plan_route(f2, pos, hd, g, LIM, CFG)
    ref = _reference(f2, planning_bounds(f2, [pos, g], CFG), 500.0, pos, g)
    bare = dataclasses.replace(r, search_cache=None)
    for r2 in (
        replan(r, f2, pos, hd, LIM, CFG, flown_m=flown),
        replan(bare, f2, pos, hd, LIM, CFG, flown_m=flown, previous_field=field),
    ):
        assert r2.reuse in ("repaired", "scratch")
        assert np.allclose(r2.waypoints[0], pos) and np.allclose(r2.waypoints[-1], g)
        _check_constraints(r2, f2, LIM, allow_partial_first=True)
        assert r2.total_cost <= 1.03 * fresh.total_cost, (r2.reuse, r2.total_cost, fresh.total_cost)
        assert r2.total_cost <= max(1.05 * ref, 1.02 * fresh.total_cost), (r2.total_cost, ref)
        # the reported cost is the route's own on the new field
        pc = f2.evaluate_path(r2.waypoints)
        assert r2.total_cost == pytest.approx(CFG.w_len * pc.length_m + CFG.w_threat * pc.exposure, rel=1e-12)


def _detours(n, seed):
    """Random short polylines (a re-plan detour's size) on a random field, with headings."""
    rng = np.random.default_rng(seed)
    field = _field(rng)
    for _ in range(n):
        K = int(rng.integers(3, 10))
        x = np.cumsum(rng.uniform(1500.0, 3500.0, K))
        y = np.cumsum(rng.uniform(-1200.0, 1200.0, K))
        z = ALT + np.cumsum(rng.uniform(-150.0, 150.0, K)) * (rng.random() < 0.5)
        W = np.column_stack([x, y - y[0], z])
        d = np.diff(W, axis=0)
        psi_in = math.atan2(d[0, 1], d[0, 0]) + rng.uniform(-0.5, 0.5)
        psi_out = None if rng.random() < 0.5 else math.atan2(d[-1, 1], d[-1, 0]) + rng.uniform(-0.5, 0.5)
        yield field, W, psi_in, psi_out, bool(rng.random() < 0.3)


def test_detour_post_optimisation_equals_the_general_one():
    """The re-plan's detour smoothing and one-sweep refinement are leaner implementations of
    the fresh plan's (:func:`_smooth`, :func:`_refine` with one sweep): the same waypoints bit
    for bit on random detours (up to 9 points, where the shortcut span does not bind)."""
    lim = PlatformLimits(min_leg_m=1000.0, max_turn_rad=math.radians(45), z_min_m=300.0, z_max_m=4000.0)
    moved = 0
    for field, W, psi_in, psi_out, free in _detours(40, 3):
        ctx = planning._Ctx(field, CFG, lim, None)
        sm = planning._smooth_pairs(ctx, W, psi_in, psi_out, free)
        assert sm.tobytes() == planning._smooth(ctx, W, psi_in, psi_out, free).tobytes()
        a = planning._refine(ctx, W, psi_in, psi_out, free, 500.0, 250.0, max_sweeps=1)
        b = planning._refine_once(ctx, W, psi_in, psi_out, free, 500.0, 250.0)
        assert a.tobytes() == b.tobytes()
        moved += int(not np.array_equal(b, W))
    assert moved >= 10  # the refinement did move waypoints (the comparison is not vacuous)
