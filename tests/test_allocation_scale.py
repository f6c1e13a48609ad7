"""Planner-costed allocation at scale (issue 15 item 3): the relaxed pair bound against full
planning, on fields with radars, weapon sites and no-fly zones (not only walls)."""

import math

import numpy as np
import pytest
from decision_fields import random_field

from decision.allocation import UAV, SatisficingWeights, Target, allocate_planned, planner_estimator
from decision.planning import PlannerConfig, PlatformLimits, plan_route

ALT = 1000.0
LIM = PlatformLimits(min_leg_m=1000.0, max_turn_rad=math.radians(60), z_min_m=300.0, z_max_m=4000.0)
CFG = PlannerConfig(leg_m=2500.0, n_climb=1)


def _instance(seed, n, m):
    rng = np.random.default_rng(seed)
    field = random_field(rng, 2)
    uavs = [UAV(f"u{i}", "B", (0.0, rng.uniform(-18e3, 18e3), ALT), heading_rad=0.0) for i in range(n)]
    targets = [Target(f"t{j}", (60e3, rng.uniform(-18e3, 18e3), ALT), value=1.0 + j % 3) for j in range(m)]
    return field, uavs, targets


@pytest.mark.parametrize("seed", [3, 4])
def test_relaxed_bound_below_the_planned_cost_of_every_pair(seed):
    field, uavs, targets = _instance(seed, 5, 4)
    est = planner_estimator(field, LIM, CFG, pk=lambda u, t: 0.8)
    est.prepare(uavs, targets)
    lb, _ = est.lower_bounds(uavs, targets)
    for i, u in enumerate(uavs):
        for j, t in enumerate(targets):
            r = plan_route(field, u.pos_enu_m, u.heading_rad, t.pos_enu_m, LIM, CFG)
            assert lb[i, j] <= r.total_cost + 1e-6, (i, j, lb[i, j], r.total_cost)
            straight = float(np.linalg.norm(np.subtract(u.pos_enu_m, t.pos_enu_m)))
            assert lb[i, j] >= CFG.w_len * straight - 1e-6


def test_shared_grid_leaves_exact_routes_unchanged():
    # lower bounds and exact routes share one grid through the estimator's cache; the routes
    # are those a stand-alone plan_route gives (same map)
    field, uavs, targets = _instance(5, 3, 2)
    est = planner_estimator(field, LIM, CFG, pk=lambda u, t: 0.8)
    est.prepare(uavs, targets)
    est.lower_bounds(uavs, targets)
    assert len(est.cache.grids) == 1
    for u in uavs:
        for t in targets:
            e = est(u, t)
            cfg = PlannerConfig(leg_m=CFG.leg_m, n_climb=1, map_xy=est.map_xy)
            r = plan_route(field, u.pos_enu_m, u.heading_rad, t.pos_enu_m, LIM, cfg)
            np.testing.assert_array_equal(e.route.waypoints, r.waypoints)
            assert e.path_length_m == r.length_m and e.path_threat == r.exposure
    assert len(est.cache.grids) == 1  # the routes reused the bound's grid


def test_lazy_allocation_plans_only_what_it_chooses_and_those_exactly():
    field, uavs, targets = _instance(6, 12, 5)
    est = planner_estimator(field, LIM, CFG, pk=lambda u, t: 0.8)
    prob, res, pairs = allocate_planned(uavs, targets, est, SatisficingWeights(boldness=0.8))
    chosen = list(zip(*np.nonzero(res.x)))
    assert chosen and est.planned < len(uavs) * len(targets)
    for i, j in chosen:
        r = plan_route(
            field,
            uavs[i].pos_enu_m,
            uavs[i].heading_rad,
            targets[j].pos_enu_m,
            LIM,
            PlannerConfig(leg_m=CFG.leg_m, n_climb=1, map_xy=est.map_xy),
        )
        assert pairs[(i, j)].path_length_m == r.length_m
        assert prob.path_threat[i, j] == r.exposure
