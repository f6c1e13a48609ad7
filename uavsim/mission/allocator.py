"""Satisficing allocation for the mission (:mod:`decision.allocation`).

:class:`SatisficingAllocator` assigns jammers (class A) to radars and strikers (class B) to
targets from planner-costed pairs, checks each answer against the MILP reference on the
same model, keeps the task and target bookkeeping, and at the split re-matches a group's
members to its goals by least total distance (:meth:`SatisficingAllocator.rematch`).

Frames and units: ENU metres, radians, sim seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from decision import allocation as alloc
from decision.errors import DecisionError
from uavsim.core.state import UAVState
from uavsim.mission.interfaces import Candidate, RoutePlanner
from uavsim.mission.state import GroupState, MissionContext, TargetState
from uavsim.mission.stations import push_out_m

JamFn = Callable[[], "dict[str, float] | None"]


#: Above this many UAV x target pairs the mission costs pairs by planner lower bounds and plans
#: exact routes only for the pairs the allocator considers; at or below it every pair is planned
#: (the paper's scenarios: 8 strikers x 7 targets, 24 jammers x 6 radars). Kept at 400 so the
#: paper scenarios keep the answer on fully planned costs: the lazy answer is not provably the
#: same (see decision.allocation.allocate_planned) and measured 8-22 % below it on 8 x 7 and
#: 32 x 7 instances.
EXACT_PAIRS_MAX = 400


class SatisficingAllocator:
    """The mission's :class:`~uavsim.mission.interfaces.Allocator`.

    ``method`` (class attribute): the assignment solver of :func:`decision.allocation.allocate`
    (``"auto"``: exact; ``"greedy"`` for the baseline).

    Parameters
    ----------
    ctx : MissionContext
    planner : RoutePlanner
        Costs the pairs (platform limits and planner settings).
    jam_factors : callable
        ``jam_factors()``: the planned jamming picture strikers are costed in, or None.
    """

    method = "auto"

    def __init__(self, ctx: MissionContext, planner: RoutePlanner, jam_factors: JamFn):
        self.ctx, self.planner, self.jam_factors = ctx, planner, jam_factors
        self.info: dict[str, Any] = {}
        self.jammer_info: dict[str, Any] = {}
        #: Utility matrix of the last striker allocation (rows: uav ids, cols: target ids),
        #: to score the flown assignment after the split re-match on the same model.
        self._utility: tuple[tuple[str, ...], tuple[str, ...], np.ndarray] | None = None

    def _pk(self, u: alloc.UAV, t: alloc.Target) -> float:
        return self.ctx.spec.engagement.p_kill_weapon

    def _attack_threat(self, u: alloc.UAV, t: alloc.Target) -> float:
        """Threat density at the aim point: what the striker faces while attacking."""
        ctx = self.ctx
        return float(ctx.field.density(np.asarray(t.pos_enu_m, float)[None, :], ctx.spec.rcs_m2)[0])

    def allocate_strikers(
        self, cands: list[Candidate], *, reason: str, targets: list[TargetState] | None = None
    ) -> dict[int, str]:
        """Allocate ``cands`` (uid, position, heading) to standing targets; returns uid -> target."""
        ctx = self.ctx
        tlist = [t for t in (ctx.targets.values() if targets is None else targets) if t.destroyed_t is None]
        if not cands or not tlist:
            return {}
        alt = ctx.strike_alt()
        uavs = [
            alloc.UAV(
                str(u),
                "B",
                tuple(p),
                float(h),
                munitions=1,
                range_m=self.planner.range_m(ctx.member(u)),
                rcs_m2=ctx.spec.rcs_m2,
            )
            for u, p, h in cands
        ]
        targets_ = [
            alloc.Target(t.id, (float(t.pos[0]), float(t.pos[1]), alt), "ground", t.value, t.demand, ("B",))
            for t in tlist
        ]
        est = alloc.planner_estimator(
            ctx.planning_field(),
            self.planner.limits(ctx.member(cands[0][0])),
            self.planner.config(),
            self._pk,
            attack_threat=self._attack_threat,
            jam_factors=self.jam_factors(),
        )
        solved = self._solve(uavs, targets_, est, ctx.spec.boldness, f"strikers: {reason}")
        if solved is None:
            return {}
        result, info = solved
        self.info = {**info, "reason": reason, "t_s": round(ctx.t_s, 3)}
        if result.sets is not None:
            self._utility = (tuple(u.id for u in uavs), tuple(t.id for t in targets_), result.sets.utility)
        ctx.log(
            "allocation",
            f"strikers ({reason}): "
            + ", ".join(f"UAV {u} -> {t}" for u, t in result.pairs)
            + f"; objective {result.objective:.4f} (MILP {info['milp_objective']:.4f})",
            None,
            self.info,
        )
        out = {int(u): t for u, t in result.pairs}
        for u, _, _ in cands:
            task = ctx.tasks[u]
            new = out.get(u)
            if task.role == "striker" and task.target != new and task.target in ctx.targets:
                if u in ctx.targets[task.target].assigned:
                    ctx.targets[task.target].assigned.remove(u)
            task.role = "striker" if new else "reserve"
            task.target = new
            if new and u not in ctx.targets[new].assigned:
                ctx.targets[new].assigned.append(u)
            if new and u not in ctx.targets[new].ever_assigned:
                ctx.targets[new].ever_assigned.append(u)
        for u, _p, _h in cands:
            if u not in out:
                ctx.log(
                    "reserve", f"UAV {u}: no target in its satisficing set is left for it; held in reserve", u
                )
        return out

    def _solve(
        self, uavs: list, targets: list, est: Callable, boldness: float, what: str
    ) -> tuple[alloc.Allocation, dict[str, Any]] | None:
        """Satisficing sets and the exact global allocation, checked against the MILP
        reference on the same model; None (and a logged reason) when it cannot be solved."""
        try:
            weights = alloc.SatisficingWeights(boldness=boldness)
            if len(uavs) * len(targets) > EXACT_PAIRS_MAX:
                # At scale, plan exact routes only for the pairs the allocator considers
                # (whole-map lower bounds for the rest; decision.allocation.allocate_planned).
                problem, result, _ = alloc.allocate_planned(
                    uavs, targets, est, weights, method=self.method, exact_rows=True
                )
            else:  # every pair planned: the allocation is exact on the planner's costs
                problem, _ = alloc.build_problem(uavs, targets, est)
                result = alloc.allocate(problem, weights, method=self.method)
            ref = alloc.allocate(problem, weights, method="milp")
        except DecisionError as exc:
            self.ctx.log("allocation_failed", f"{what}: {exc}")
            return None
        gap = (ref.objective - result.objective) / abs(ref.objective) if ref.objective else 0.0
        return result, {
            "method": result.method,
            "objective": round(result.objective, 9),
            "milp_objective": round(ref.objective, 9),
            "gap": round(gap, 12),
            "pairs": [[int(u), t] for u, t in result.pairs],
        }

    def allocate_jammers(self, cands: list[Candidate], *, reason: str) -> dict[int, str]:
        """Jammers to radars; each gets a station (:meth:`station_center`) on its task."""
        ctx = self.ctx
        if not cands or not ctx.field.radars or ctx.spec.jammers_per_radar == 0:
            return {}
        alt = ctx.strike_alt()
        radars = alloc.radar_targets(ctx.field, altitude_m=alt, demand=ctx.spec.jammers_per_radar)
        stations = {t.id: self.station_center(t.id) for t in radars}
        radars = [replace(t, pos_enu_m=tuple(stations[t.id])) for t in radars]
        uavs = [
            alloc.UAV(str(u), "A", tuple(p), float(h), munitions=1, rcs_m2=ctx.spec.rcs_m2)
            for u, p, h in cands
        ]
        est = alloc.planner_estimator(
            ctx.planning_field(),
            self.planner.limits(ctx.member(cands[0][0])),
            self.planner.config(),
            lambda u, t: 1.0,
        )
        solved = self._solve(uavs, radars, est, ctx.spec.jammer_boldness, f"jammers: {reason}")
        if solved is None:
            return {}
        result, self.jammer_info = solved
        ctx.log(
            "jammer_allocation",
            f"jammers ({reason}): " + ", ".join(f"UAV {u} -> {r}" for u, r in result.pairs),
            None,
            self.jammer_info,
        )
        out = {int(u): r for u, r in result.pairs}
        per_radar: dict[str, int] = {}
        for u in sorted(out):
            task = ctx.tasks[u]
            task.role, task.radar = "jammer", out[u]
            k = per_radar.get(out[u], 0)
            per_radar[out[u]] = k + 1
            task.station = self.station_center(out[u], slot=k)
        return out

    def station_center(self, radar_id: str, slot: int = 0) -> np.ndarray:
        """Jamming station: ``jammer_standoff_m`` from the radar toward the blue IPs,
        fanned out by 12 degrees per jammer, pushed out of every weapon envelope."""
        ctx = self.ctx
        i = ctx.field.radar_ids.index(radar_id)
        rp = np.asarray(ctx.field.radars[i].pos_enu_m, float)
        ip_mean = np.mean([g.ip for g in ctx.groups.values()], axis=0)
        base = math.atan2(ip_mean[1] - rp[1], ip_mean[0] - rp[0])
        ang = base + math.radians(12.0) * ((slot + 1) // 2) * (1 if slot % 2 else -1)
        c = push_out_m(
            rp[:2], ang, ctx.spec.jammer_standoff_m, ctx.field.weapons, ctx.spec.jammer_orbit_radius_m
        )
        return np.array([c[0], c[1], ctx.strike_alt()])

    def _record_flown(self, moved: dict[int, str], group: str) -> None:
        """The flown assignment after a re-match, scored on the last allocation's model."""
        if not self.info or self._utility is None:
            return
        flown = self.info.get("flown") or {"pairs": [list(p) for p in self.info["pairs"]]}
        pairs = {int(u): t for u, t in flown["pairs"]}
        rows, cols, util = self._utility
        pairs.update((u, t) for u, t in moved.items() if u in pairs or str(u) in rows)
        obj = 0.0
        for u, t in pairs.items():
            if str(u) in rows and t in cols:
                obj += float(util[rows.index(str(u)), cols.index(t)])
        self.info = {
            **self.info,
            "flown": {
                "pairs": [[u, t] for u, t in sorted(pairs.items())],
                "objective": round(obj, 9),
                "rematched_groups": [*flown.get("rematched_groups", []), group],
            },
        }

    def rematch(self, g: GroupState, states: Mapping[int, UAVState]) -> None:
        """Re-match the group's jammers to its stations and strikers to its target slots by
        least total distance from where they are now ("uncross").

        The allocation was made for the whole group at the IP, so members of one class are
        interchangeable there; a minimum-total-length matching has no two crossing straight
        paths, so the fan-out from the formation does not cross tracks.
        """
        from scipy.optimize import linear_sum_assignment

        ctx = self.ctx
        live = [u for u in g.members if ctx.alive(u)]
        for role in ("jammer", "striker"):
            uids = [u for u in live if ctx.tasks[u].role == role]
            if len(uids) < 2:
                continue
            goals: list[Any]
            if role == "jammer":
                goals = [(ctx.tasks[u].radar, ctx.tasks[u].station) for u in uids]
                pts = np.array([st[:2] for _, st in goals])
            else:
                goals = [ctx.tasks[u].target for u in uids]
                pts = np.array([ctx.targets[t].pos[:2] for t in goals])
            here = np.array([states[u].pos_enu_m[:2] for u in uids])
            cost = np.linalg.norm(here[:, None, :] - pts[None, :, :], axis=2)
            rows, cols = linear_sum_assignment(cost)
            if np.all(cols == np.arange(len(uids))):
                continue
            for i, j in zip(rows, cols):
                task = ctx.tasks[uids[i]]
                if role == "jammer":
                    task.radar, task.station = goals[j][0], np.array(goals[j][1], float)
                else:
                    old, new = task.target, goals[j]
                    assert old is not None
                    if old != new:
                        ctx.targets[old].assigned.remove(task.uid)
                        if task.uid in ctx.targets[old].ever_assigned:
                            ctx.targets[old].ever_assigned.remove(task.uid)
                        task.target = new
            if role == "striker":
                for i, j in zip(rows, cols):
                    u, t = uids[i], goals[j]
                    for lst in (ctx.targets[t].assigned, ctx.targets[t].ever_assigned):
                        if u not in lst:
                            lst.append(u)
                self._record_flown({uids[i]: goals[j] for i, j in zip(rows, cols)}, g.name)
            ctx.log(
                "uncross",
                f"group {g.name}: {role}s re-matched to their goals by least total distance",
                None,
                {"uavs": uids, "goals": [str(goals[j][0] if role == "jammer" else goals[j]) for j in cols]},
            )
