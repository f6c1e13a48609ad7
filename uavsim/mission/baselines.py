"""Baseline parts to compare the paper's system against (issue 15 item 6).

``mission.allocator``: ``"satisficing"`` (the paper's: satisficing sets, exact global
assignment), ``"greedy"`` (the same satisficing sets, assigned greedily by utility) or
``"nearest"`` (each striker to the nearest reachable target, by planned route length,
ignoring values and threats). ``mission.coordination``: ``"eta"`` (coordinated arrival,
eqs. 1-6) or ``"none"`` (every striker flies its route at the transit speed and releases
when it gets there). :func:`mission_parts` picks the parts a spec asks for.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from decision import allocation as alloc
from decision.errors import DecisionError
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.allocator import SatisficingAllocator
from uavsim.mission.spec import MissionSpec
from uavsim.mission.state import MissionContext, Task


class GreedyAllocator(SatisficingAllocator):
    """Satisficing sets as the paper's, then a greedy assignment by utility (no global optimum)."""

    method = "greedy"


class NearestAllocator(SatisficingAllocator):
    """Each striker (jammer) to the nearest feasible goal by planned route length, while demand lasts."""

    def _solve(
        self, uavs: list, targets: list, est: Callable, boldness: float, what: str
    ) -> tuple[alloc.Allocation, dict[str, Any]] | None:
        try:
            problem, _ = alloc.build_problem(uavs, targets, est)
            weights = alloc.SatisficingWeights(boldness=boldness)
            sets = alloc.satisficing_sets(problem, weights)
            ref = alloc.allocate(problem, weights, method="milp")  # the optimum, for the gap
        except DecisionError as exc:
            self.ctx.log("allocation_failed", f"{what}: {exc}")
            return None
        length = np.where(problem.feasible, problem.path_length_m, np.inf)
        x = np.zeros(length.shape, bool)
        left = problem.demand.copy()
        mun = problem.munitions.copy()
        for flat in np.argsort(length, axis=None, kind="stable"):
            i, j = np.unravel_index(flat, length.shape)
            if not np.isfinite(length[i, j]):
                break
            if mun[i] > 0 and left[j] > 0 and not x[i].any():
                x[i, j] = True
                mun[i] -= 1
                left[j] -= 1
        obj = float(np.sum(sets.utility[x]))
        pairs = [(problem.uav_ids[i], problem.target_ids[j]) for i, j in zip(*np.nonzero(x))]
        result = alloc.Allocation(x, pairs, obj, "nearest", sets)
        return result, {
            "method": "nearest",
            "objective": round(obj, 9),
            "milp_objective": round(ref.objective, 9),
            "gap": round((ref.objective - obj) / abs(ref.objective), 12) if ref.objective else 0.0,
            "pairs": [[int(u), t] for u, t in pairs],
        }


class NoCoordination:
    """No arrival coordination: each striker flies its route at the transit speed."""

    def __init__(self, ctx: MissionContext, go_home: Callable[[int, str], None]):
        self.ctx = ctx

    def coordinate(self, tid: str) -> None:
        ctx = self.ctx
        tgt = ctx.targets[tid]
        strikers = [u for u in tgt.assigned if ctx.alive(u) and not ctx.tasks[u].released]
        if not strikers or any(ctx.tasks[u].phase == "formation" for u in strikers):
            return
        # numbered as the ETA coordinator numbers its coordinations, so that a spare sent
        # after a miss is a second strike in the summary, not a late arrival of the first
        tgt.coordinations += 1
        for u in strikers:
            task = ctx.tasks[u]
            assert task.tracker is not None
            task.coordination = tgt.coordinations
            task.phase, task.t_a, task.loiter_until = "ingress", None, None
            task.tracker.speed_override_mps = ctx.spec.transit_speed_mps
        ctx.log("eta", f"{tid}: no coordination; UAVs {strikers} fly at transit speed", None, {"target": tid})

    def hold_speed(self, task: Task, tracker: RouteTracker, pos_enu_m: np.ndarray, t_s: float) -> None:
        return


def mission_parts(spec: MissionSpec) -> Any:
    """The :class:`~uavsim.mission.controller.MissionParts` for ``spec.allocator`` and ``spec.coordination``."""
    from uavsim.mission.controller import MissionParts

    allocator = {"satisficing": SatisficingAllocator, "greedy": GreedyAllocator, "nearest": NearestAllocator}[
        spec.allocator
    ]
    if spec.coordination == "none":
        return MissionParts(allocator=allocator, arrival=NoCoordination)
    return MissionParts(allocator=allocator)
