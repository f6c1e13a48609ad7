"""Decision-layer benchmark: planner, re-planner, allocator. Prints figures side by side.

Run: ``/work/venv/bin/python bench/bench_decision.py [--cases N] [--seed S] [--clock cpu|wall]
[--repeats R]``. Times are per call; by default CPU time of this process
(``time.process_time``), which is robust to other jobs sharing the machine; ``--clock wall``
uses ``time.perf_counter``. Ratios are measured in the same run on the same inputs: the
re-plan after a pop-up and the fresh plan from the same state are timed alternately ``R``
times per case (default 3) and each takes its median, so that one disturbed call does not
decide a case's ratio (repeating them does the same work: neither call caches anything the
next one reuses).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

# This script is called decision.py: drop its own folder from the path so that
# ``import decision`` finds the package, not this file.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.getcwd()) != _HERE]

import numpy as np  # noqa: E402

from decision.allocation import (  # noqa: E402
    UAV,
    AllocationProblem,
    SatisficingWeights,
    Target,
    allocate,
    allocate_planned,
    build_problem,
    planner_estimator,
    satisficing_sets,
    solve_assignment,
    solve_greedy,
    solve_milp,
)
from decision.gridref import build_grid, grid_shortest_path  # noqa: E402
from decision.planning import (  # noqa: E402
    PlannerConfig,
    PlatformLimits,
    plan_route,
    planning_bounds,
    replan,
    route_violations,
)
from decision.threats import NoFlyZone, Radar, ThreatField, WeaponSite  # noqa: E402

SIZE = 100_000.0
ALT = 1000.0


def scenario(rng: np.random.Generator) -> ThreatField:
    """100 km x 100 km: 10 radars, 3 weapon sites, 2 no-fly zones (ENU metres)."""
    radars = tuple(
        Radar(
            (rng.uniform(15e3, 85e3), rng.uniform(10e3, 90e3), 0.0),
            rng.uniform(8e3, 14e3),
            weight=rng.uniform(0.5, 1.5),
            id=f"radar{i}",
        )
        for i in range(10)
    )
    weapons = tuple(
        WeaponSite(
            (rng.uniform(25e3, 75e3), rng.uniform(20e3, 80e3), 0.0),
            1000.0,
            rng.uniform(6e3, 10e3),
            6000.0,
            rng.uniform(0.4, 0.8),
        )
        for _ in range(3)
    )
    nfz = (
        NoFlyZone([(40e3, 40e3), (55e3, 40e3), (55e3, 55e3), (40e3, 55e3)]),
        NoFlyZone([(20e3, 62e3), (32e3, 60e3), (26e3, 76e3)], 0.0, 8000.0),
    )
    return ThreatField(radars, weapons, nfz)


def _point_along(route, frac):
    cum = np.concatenate([[0.0], np.cumsum(route.leg_length_m)])
    d = frac * route.length_m
    k = int(np.searchsorted(cum, d, side="right") - 1)
    W = route.waypoints
    return (
        W[k] + (d - cum[k]) / route.leg_length_m[k] * (W[k + 1] - W[k]),
        float(route.leg_headings_rad[k]),
        d,
    )


CLOCK = time.process_time


def _timed(fn, *a, **kw):
    t = CLOCK()
    out = fn(*a, **kw)
    return out, CLOCK() - t


def bench_planner(n_cases: int, rng: np.random.Generator, repeats: int = 3) -> None:
    import networkx as nx

    field = scenario(rng)
    lim = PlatformLimits(min_leg_m=2000.0, max_turn_rad=math.radians(60), z_min_m=300.0, z_max_m=5000.0)
    cfg = PlannerConfig(leg_m=5000.0, n_climb=1)
    # the reference covers the planner's whole map (every threat footprint plus padding)
    whole = planning_bounds(field, [(0.0, 0.0, ALT), (SIZE, SIZE, ALT)], cfg)
    grid, t_grid = _timed(
        build_grid,
        field,
        whole,
        1000.0,
        ALT,
        w_len=cfg.w_len,
        w_threat=cfg.w_threat,
        connectivity=16,
    )
    G, t_nxg = _timed(nx.from_scipy_sparse_array, grid.graph)
    xy = grid.xy

    def h(a, b):
        return cfg.w_len * float(np.hypot(*(xy[a] - xy[b])))

    plan_rf(field, lim, cfg)  # warm-up (imports)
    t_plan, t_rep, t_scr, ratio_rep, c_ratio, c_rep, t_dij, t_nx, n_viol, reuse = ([] for _ in range(10))
    pop_before, pop_after = [], []
    for _ in range(n_cases):
        s = np.array([2000.0, 1000.0 * rng.integers(5, 95), ALT])
        g = np.array([98_000.0, 1000.0 * rng.integers(5, 95), ALT])
        psi = math.atan2(g[1] - s[1], g[0] - s[0])
        r, dt = _timed(plan_route, field, s, psi, g, lim, cfg)
        t_plan.append(dt)
        n_viol.append(len(route_violations(r, field, lim)))
        (pts, _), dt = _timed(grid_shortest_path, grid, s[:2], g[:2])
        t_dij.append(dt)
        pc = field.evaluate_path(pts)
        c_ratio.append(r.total_cost / (cfg.w_len * pc.length_m + cfg.w_threat * pc.exposure))
        _, dt = _timed(nx.astar_path, G, grid.node(s[:2]), grid.node(g[:2]), heuristic=h, weight="weight")
        t_nx.append(dt)
        # pop-up radar on the route ahead, UAV 15 % along
        pos, hd, flown = _point_along(r, 0.15)
        c, _, _ = _point_along(r, 0.55)
        pop = Radar((c[0], c[1], 0.0), 7000.0, weight=3.0, id="popup")
        f2 = field.with_added(radars=[pop])
        reps_r, reps_s = [], []
        for _ in range(max(1, repeats)):  # alternated, median of each
            r2, dt = _timed(replan, r, f2, pos, hd, lim, cfg, flown_m=flown)
            reps_r.append(dt)
            r3, dt = _timed(plan_route, f2, pos, hd, g, lim, cfg)
            reps_s.append(dt)
        dt_r, dt_s = statistics.median(reps_r), statistics.median(reps_s)
        t_rep.append(dt_r)
        t_scr.append(dt_s)
        ratio_rep.append(dt_r / dt_s)
        c_rep.append(r2.total_cost / r3.total_cost)
        reuse.append(r2.reuse)
        n_viol.append(len(route_violations(r2, f2, lim)))
        only = ThreatField((pop,))
        rem = np.vstack([pos, r.waypoints[np.searchsorted(np.cumsum(r.leg_length_m), flown) + 1 :]])
        pop_before.append(only.evaluate_path(rem).exposure)
        pop_after.append(only.evaluate_path(r2.waypoints).exposure)
    med = statistics.median
    ms = 1e3
    print(f"Planner, 100 km x 100 km, 10 radars, 3 weapon sites, 2 NFZ, {n_cases} start/goal pairs")
    print(
        f"  reference grid build (whole map {(whole[1] - whole[0]) / 1e3:.0f} x {(whole[3] - whole[2]) / 1e3:.0f} km,"
        f" 1 km, 16-connected, {grid.nx * grid.ny} nodes): {t_grid * ms:.0f} ms"
    )
    print(
        f"  SAS plan time           median {med(t_plan) * ms:6.1f} ms   p90 {np.percentile(t_plan, 90) * ms:6.1f} ms"
        f"   (goal <= 50 ms)"
    )
    print(
        f"  replan after pop-up     median {med(t_rep) * ms:6.1f} ms   p90 {np.percentile(t_rep, 90) * ms:6.1f} ms"
        f"   (goal <= 20 ms)"
    )
    print(f"  from scratch, same case median {med(t_scr) * ms:6.1f} ms")
    print(
        f"  replan / scratch time   median {med(ratio_rep):6.2f}      p90 {np.percentile(ratio_rep, 90):6.2f}"
        f"        (goal <= 0.30)"
    )
    print(
        f"  replan cost / scratch   median {med(c_rep):6.3f}     max {max(c_rep):6.3f}; reuse: "
        + ", ".join(f"{k} {reuse.count(k)}" for k in sorted(set(reuse)))
    )
    print(
        f"  pop-up exposure         old route median {med(pop_before):.0f} -> replanned median {med(pop_after):.1f}"
    )
    print(
        f"  cost SAS / grid Dijkstra median {med(c_ratio):6.3f}     max {max(c_ratio):6.3f}   (goal <= 1.05)"
    )
    print(f"  scipy Dijkstra query    median {med(t_dij) * ms:6.1f} ms")
    print(
        f"  networkx A* on grid     median {med(t_nx) * ms:6.1f} ms per query (graph given)  -> SAS/nx time"
        f" {med(t_plan) / med(t_nx):.2f}"
    )
    t_full = t_grid + t_nxg + med(t_nx)
    print(
        f"  networkx incl. grid costing + graph build {t_full * ms:6.0f} ms (needed again whenever threats change)"
        f" -> SAS is {t_full / med(t_plan):.0f}x faster"
    )
    print(f"  constraint violations   {sum(n_viol)} (over all plans and replans)")


def plan_rf(field, lim, cfg):
    plan_route(field, (2000.0, 50_000.0, ALT), 0.0, (98_000.0, 50_000.0, ALT), lim, cfg)


def _alloc_instance(rng, n, m, max_mun, max_dem, density=0.8):
    U = rng.uniform(0, 1, (n, m))
    allowed = rng.random((n, m)) < density
    return U, allowed, rng.integers(1, max_mun + 1, n), rng.integers(1, max_dem + 1, m)


def _violations(x, allowed, mun, dem):
    return int(
        np.sum(x & ~allowed) + np.sum(np.maximum(x.sum(1) - mun, 0)) + np.sum(np.maximum(x.sum(0) - dem, 0))
    )


def bench_allocation(rng: np.random.Generator) -> None:
    med = statistics.median
    print("Allocation (exact transportation LP / expanded LSA vs scipy.optimize.milp reference)")
    solve_assignment(*_alloc_instance(rng, 8, 7, 2, 2))  # warm-up
    for label, n, m, mun, dem in (
        ("8 x 7, 1 munition, demand <= 2", 8, 7, 1, 2),
        ("8 x 7, munitions <= 2, demand <= 2", 8, 7, 2, 2),
    ):
        ts, gaps = [], []
        for _ in range(20):
            U, A, mu, de = _alloc_instance(rng, n, m, mun, dem)
            (x, obj, meth), dt = _timed(solve_assignment, U, A, mu, de)
            _, ref = solve_milp(U, A, mu, de)
            ts.append(dt)
            gaps.append((ref - obj) / max(ref, 1e-12))
        print(
            f"  {label:38s} median {med(ts) * 1e3:6.2f} ms  ({meth})  max gap vs MILP {max(gaps):.2e}   (goal <= 10 ms)"
        )
    ts = []
    for _ in range(20):
        n, m = 8, 7
        prob = AllocationProblem(
            tuple(f"u{i}" for i in range(n)),
            tuple(f"t{j}" for j in range(m)),
            rng.uniform(0.3, 0.95, (n, m)),
            rng.uniform(1, 10, m),
            rng.uniform(0.2, 1, (n, m)),
            rng.uniform(10e3, 90e3, (n, m)),
            rng.uniform(0, 5e3, (n, m)),
            rng.uniform(0, 1, (n, m)),
            np.ones((n, m), bool),
            rng.integers(1, 3, n),
            rng.integers(1, 3, m),
        )
        res, dt = _timed(allocate, prob, SatisficingWeights(boldness=0.8))
        ts.append(dt)
    print(
        f"  8 x 7 full allocate() (satisficing sets + exact solve) median {med(ts) * 1e3:6.2f} ms ({res.method})"
    )
    field = scenario(rng)
    lim = PlatformLimits(min_leg_m=2000.0, max_turn_rad=math.radians(60), z_min_m=300.0, z_max_m=5000.0)
    uavs = [UAV(f"B{i}", "B", (2000.0, 10_000.0 + 10_000.0 * i, ALT), munitions=1) for i in range(8)]
    targets = [
        Target(f"T{j}", (90_000.0, 8000.0 + 13_000.0 * j, ALT), value=1.0 + j % 3, demand=1 + j % 2)
        for j in range(7)
    ]
    est = planner_estimator(field, lim, PlannerConfig(leg_m=5000.0, n_climb=1), pk=lambda u, t: 0.8)
    (prob, _), dt_p = _timed(build_problem, uavs, targets, est)
    res, dt_a = _timed(allocate, prob, SatisficingWeights(boldness=0.8))
    print(
        f"  8 x 7 with planner-costed pairs: 56 routes {dt_p * 1e3:.0f} ms + allocate {dt_a * 1e3:.2f} ms;"
        f" {len(res.pairs)} pairs on {int(res.x.any(axis=0).sum())} targets"
    )
    t_full = dt_p + dt_a
    w = SatisficingWeights(boldness=0.8)
    for n, m in ((8, 7), (32, 7), (100, 50)):
        uavs_n = [
            UAV(f"B{i}", "B", (2000.0, 5000.0 + 90_000.0 * i / (n - 1), ALT), munitions=1 + i % 2)
            for i in range(n)
        ]
        tg = [
            Target(
                f"T{j}", (90_000.0, 6000.0 + 88_000.0 * j / (m - 1), ALT), value=1.0 + j % 3, demand=1 + j % 2
            )
            for j in range(m)
        ]
        if n == 8:
            uavs_n, tg = uavs, targets
        sets_full = None
        if n <= 32:  # the answer on fully planned costs, to score the lazy answers against
            full = planner_estimator(field, lim, PlannerConfig(leg_m=5000.0, n_climb=1), pk=lambda u, t: 0.8)
            full.prepare(uavs_n, tg)
            p_full, _ = build_problem(uavs_n, tg, full)
            r_full = allocate(p_full, w)
            sets_full = satisficing_sets(p_full, w)
        for rows in (False, True) if n <= 32 else (False,):
            est_n = planner_estimator(field, lim, PlannerConfig(leg_m=5000.0, n_climb=1), pk=lambda u, t: 0.8)
            (_, r_n, _), dt_n = _timed(allocate_planned, uavs_n, tg, est_n, w, exact_rows=rows)
            extra = f"; vs all {n * m} routes planned {dt_n / t_full:.2f}" if n == 8 else ""
            if sets_full is not None:
                val = float(np.sum(sets_full.utility[r_n.x & sets_full.satisficing]))
                same = sorted(r_n.pairs) == sorted(r_full.pairs)
                extra += (
                    f"; objective on fully planned costs {100 * (r_full.objective - val) / r_full.objective:.1f} %"
                    f" below the full-planning optimum ({'same' if same else 'different'} pairs)"
                )
            print(
                f"  {n} x {m} planner-costed allocation{' (exact rows)' if rows else ''}: {dt_n * 1e3:6.0f} ms,"
                f" {est_n.planned} exact routes of {n * m} pairs, {len(r_n.pairs)} pairs chosen{extra}"
                f"   (goal {'<= 200 ms' if n == 32 else '<= 2 s' if n == 100 else '-'})"
            )
    for n, m, reps in ((100, 50, 5),):
        ts, tm, gaps, ggaps = [], [], [], []
        for _ in range(reps):
            U, A, mu, de = _alloc_instance(rng, n, m, 3, 4)
            (x, obj, meth), dt = _timed(solve_assignment, U, A, mu, de)
            (xr, ref), dtm = _timed(solve_milp, U, A, mu, de)
            _, og = solve_greedy(U, A, mu, de)
            ts.append(dt)
            tm.append(dtm)
            gaps.append((ref - obj) / ref)
            ggaps.append((ref - og) / ref)
        print(
            f"  {n} x {m}, munitions <= 3, demand <= 4     median {med(ts) * 1e3:6.1f} ms ({meth}); MILP {med(tm) * 1e3:.1f} ms;"
            f" gap vs MILP max {max(gaps):.1e} (goal <= 1 %); greedy gap median {med(ggaps) * 100:.2f} %"
        )
    U, A, mu, de = _alloc_instance(rng, 500, 250, 3, 4, density=0.5)
    (x, obj, meth), dt = _timed(solve_assignment, U, A, mu, de)
    print(
        f"  500 x 250, munitions <= 3, demand <= 4   {dt * 1e3:6.0f} ms ({meth}); violations {_violations(x, A, mu, de)}"
        f"   (goal <= 10 s)"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    ap.add_argument("--repeats", type=int, default=3, help="alternated timings per re-plan case (median)")
    args = ap.parse_args()
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    print(f"clock: {args.clock} time per call")
    rng = np.random.default_rng(args.seed)
    bench_planner(args.cases, rng, args.repeats)
    bench_allocation(rng)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
