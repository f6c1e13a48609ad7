"""What the mission tells the outside: the telemetry world and the summary blocks.

Frames and units: ENU metres, sim seconds.
"""

from __future__ import annotations

import math
from typing import Any

from uavsim.formation.separation import SeparationMonitor
from uavsim.mission.state import MissionContext


def world_update(ctx: MissionContext, world: dict[str, Any]) -> None:
    """Fill the telemetry world description with threats, targets, planned routes and bases."""
    f = ctx.field
    threats: list[dict[str, Any]] = []
    for rid, r in zip(f.radar_ids, f.radars):
        threats.append(
            {
                "kind": "radar",
                "id": rid,
                "pos_enu_m": list(map(float, r.pos_enu_m)),
                "range_m": r.detection_range_m(ctx.spec.rcs_m2),
            }
        )
    for i, w in enumerate(f.weapons):
        threats.append(
            {
                "kind": "weapon",
                "id": w.id or f"weapon{i}",
                "pos_enu_m": list(map(float, w.pos_enu_m)),
                "r_min_m": w.r_min_m,
                "r_max_m": w.r_max_m,
                "alt_max_m": w.alt_max_m,
            }
        )
    for i, z in enumerate(f.no_fly):
        threats.append(
            {
                "kind": "nfz",
                "id": z.id or f"nfz{i}",
                "polygon_enu_m": [list(map(float, p)) for p in z.polygon_xy],
                "z_min_m": float(max(z.z_min_m, -1e5)),
                "z_max_m": float(min(z.z_max_m, 1e5)),
            }
        )
    world["threats"] = threats
    world["targets"] = [
        {"id": t.id, "pos_enu_m": t.pos.tolist(), "value": t.value} for t in ctx.targets.values()
    ]
    routes: dict[str, list] = {}
    for g in ctx.groups.values():  # every UAV's current plan: its own route, else its group's
        transit = g.controller.tracker.waypoints.tolist()
        for u in g.members:
            tr = ctx.tasks[u].tracker
            routes[str(u)] = tr.waypoints.tolist() if tr is not None else transit
    world["routes"] = routes
    world["bases"] = {str(u): t.base.tolist() for u, t in ctx.tasks.items()}


def _spread(arrivals: dict[int, float]) -> float | None:
    vals = list(arrivals.values())
    return round(max(vals) - min(vals), 3) if len(vals) >= 2 else None


def coordinated_spread(arrivals: dict[int, float], coordination: dict[int, int]) -> float | None:
    """Worst arrival spread [s] among strikers that flew the same coordination (eqs. 1-6).

    A striker re-tasked to a target after an earlier strike on it missed flies a new
    coordination with a new t_a: its arrival is a second strike, not a late arrival of the
    first (a mission that re-sent a spare striker 200 s later reported a 206 s spread).

    Parameters
    ----------
    arrivals : dict
        uid -> arrival time [s].
    coordination : dict
        uid -> the coordination it flew (uids missing from it count as coordination 0).

    Returns
    -------
    float or None
        Largest ``max - min`` [s] over the coordinations with at least two arrivals, rounded
        to 1 ms; None when no coordination had two.
    """
    groups: dict[int, dict[int, float]] = {}
    for u, t in arrivals.items():
        groups.setdefault(coordination.get(u, 0), {})[u] = t
    spreads = [s for s in map(_spread, groups.values()) if s is not None]
    return max(spreads) if spreads else None


def mission_summary(
    ctx: MissionContext,
    sim_time_s: float,
    *,
    mission_end_t: float | None,
    allocation: dict[str, Any],
    jammer_allocation: dict[str, Any],
    replans: int,
    monitor: SeparationMonitor,
) -> dict[str, Any]:
    """The mission's blocks of ``summary.json``."""
    targets, eta = [], {}
    for t in ctx.targets.values():
        arrivals = {str(u): round(a, 3) for u, a in sorted(t.arrivals.items())}
        targets.append(
            {
                "id": t.id,
                "value": t.value,
                "demand": t.demand,
                "assigned_uavs": list(t.ever_assigned),
                "destroyed": t.destroyed_t is not None,
                "time_destroyed_s": None if t.destroyed_t is None else round(t.destroyed_t, 3),
                "arrival_times_s": arrivals,
            }
        )
        if t.wave:  # re-attacks: each wave's coordinated t_a and flown arrivals
            targets[-1]["reattacks"] = [
                {
                    "wave": k,
                    "planned_t_a_s": None if k not in t.wave_t_a else round(t.wave_t_a[k], 3),
                    "arrival_times_s": {
                        str(u): round(a, 3) for u, a in sorted(t.wave_arrivals.get(k, {}).items())
                    },
                    "arrival_spread_s": _spread(t.wave_arrivals.get(k, {})),
                }
                for k in range(1, t.wave + 1)
            ]
        vals = list(t.arrivals.values())
        t_a0 = t.wave_t_a.get(0, t.t_a)  # the first strike's t_a (re-attacks are reported apart)
        eta[t.id] = {
            "planned_t_a_s": None if t_a0 is None else round(t_a0, 3),
            "rule": t.eta_rule,
            "n_arrived": len(vals),
            "arrival_spread_s": coordinated_spread(t.arrivals, t.arrival_coordination),
        }
    spreads = [e["arrival_spread_s"] for e in eta.values() if e["arrival_spread_s"] is not None]
    if "pairs" in allocation and "flown" not in allocation:  # no re-match moved anyone
        allocation = {
            **allocation,
            "flown": {
                "pairs": allocation["pairs"],
                "objective": allocation["objective"],
                "rematched_groups": [],
            },
        }
    return {
        # the raid succeeded when every target was destroyed
        "success": all(t.destroyed_t is not None for t in ctx.targets.values()),
        "arrival_spread_s": max(spreads) if spreads else None,
        "mission_time_s": round(mission_end_t if mission_end_t is not None else sim_time_s, 3),
        "targets": targets,
        "eta": eta,
        "allocation": allocation,
        "jammer_allocation": jammer_allocation,
        "losses": ctx.losses,
        "replans": replans,
        "formation": {g.name: g.controller.summary() for g in ctx.groups.values()},
        "separation": {
            "threshold_m": monitor.threshold_m,
            "events": monitor.count,
            "min_separation_m": None
            if not math.isfinite(monitor.min_distance_m)
            else round(monitor.min_distance_m, 3),
        },
    }
