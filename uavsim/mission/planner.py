"""Route planning and re-planning for the mission (sparse A*, :mod:`decision.planning`).

:class:`MissionPlanner` plans each UAV's route in the current threat picture (the mission
context's field, with the planned jamming when the mission jams), clamps start and goal
into the altitude band, and logs every route and re-plan with its reason.

Time and range estimates use the wind the mission knows -- the scenario's forecast mean
wind at the UAV's layer (:func:`forecast_wind_enu`), never the turbulence truth -- through
the ground speed along each leg (:func:`decision.eta.path_time_s`,
:func:`decision.eta.ground_range_m`); in still air they are the still-air numbers, bit for bit.

Frames and units: ENU metres, radians (paper heading), sim seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from decision import eta as eta_mod
from decision.errors import DecisionError
from decision.planning import PlannerConfig, PlatformLimits, Route, plan_route, replan
from decision.threats import ThreatField
from uavsim.core.state import UAVState
from uavsim.flight.fleet import Member
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.state import MissionContext

JamFn = Callable[[], "dict[str, float] | None"]


def remaining_points(tracker: RouteTracker, pos_enu_m: np.ndarray) -> np.ndarray:
    """The rest of a tracker's route from ``pos``: current position, then the waypoints ahead."""
    wp = np.asarray(tracker.waypoints, float)
    k = min(tracker.leg_index + 1, len(wp) - 1)
    if tracker.done:
        return np.array([pos_enu_m, wp[-1]])
    return np.vstack([np.asarray(pos_enu_m, float)[None, :], wp[k:]])


def remaining_length_m(tracker: RouteTracker, pos_enu_m: np.ndarray) -> float:
    """Horizontal length of the rest of the route from ``pos`` [m] (straight legs)."""
    pts = remaining_points(tracker, pos_enu_m)
    return float(np.sum(np.hypot(*np.diff(pts[:, :2], axis=0).T)))


def forecast_wind_enu(ctx: MissionContext, uid: int) -> tuple[float, float] | None:
    """The mission's forecast wind for ``uid``: the scenario's mean wind at its layer (or its
    altitude before layers are given), no gusts or turbulence; None in still air.

    Parameters
    ----------
    ctx : MissionContext
        Mission state (fleet with its wind field, layer altitudes [m]).
    uid : int
        The UAV.

    Returns
    -------
    (east, north) [m/s] or None
    """
    wind = ctx.fleet.wind
    if wind is None:
        return None
    alt = ctx.layer_alt.get(uid)
    if alt is None:
        alt = float(ctx.member(uid).state.pos_enu_m[2])
    e, n, _ = wind.mean_wind_enu(float(alt))
    return (e, n)


def flight_time_s(ctx: MissionContext, uid: int, points_enu_m: Any, v_air_mps: float) -> float:
    """Planner time to fly ``points`` at airspeed ``v_air_mps``: ground speed along each leg
    in the forecast wind (:func:`decision.eta.path_time_s`); still air: length / v.

    Parameters
    ----------
    ctx : MissionContext
        Mission state.
    uid : int
        The UAV (its forecast wind).
    points_enu_m : (n, 2+) array_like
        The path, ENU [m].
    v_air_mps : float
        True airspeed [m/s].

    Returns
    -------
    float
        Time [s] (inf if a leg cannot be flown against the wind).
    """
    return eta_mod.path_time_s(points_enu_m, v_air_mps, forecast_wind_enu(ctx, uid))


class MissionPlanner:
    """The mission's :class:`~uavsim.mission.interfaces.RoutePlanner`.

    Parameters
    ----------
    ctx : MissionContext
        Shared state (threat field, spec, log).
    jam_factors : callable
        ``jam_factors()``: radar range factors under the planned jamming, or None.
    """

    def __init__(self, ctx: MissionContext, jam_factors: JamFn):
        self.ctx = ctx
        self.jam_factors = jam_factors
        self.replans = 0

    def limits(self, m: Member, course_rad: float | None = None) -> PlatformLimits:
        """Platform limits of ``m``; the route cap is its range along ``course_rad`` (any
        course when None) in the forecast wind (:meth:`range_m`)."""
        p = self.ctx.spec.planner
        return PlatformLimits(
            min_leg_m=p.min_leg_m,
            max_turn_rad=p.max_turn_rad,
            max_climb_rad=p.max_climb_rad,
            max_dive_rad=p.max_climb_rad,
            z_min_m=p.z_min_m,
            z_max_m=p.z_max_m,
            max_route_m=self.range_m(m, course_rad),
        )

    def range_m(self, m: Member, course_rad: float | None = None) -> float:
        """Ground range on the fuel left at cruise, keeping the fuel reserve [m].

        The fuel buys ``fuel / (reserve * burn)`` seconds at the transit airspeed; in the
        forecast wind that covers ground at the ground speed along ``course_rad`` (ENU,
        from east, CCW), or the course-averaged ground speed when None
        (:func:`decision.eta.ground_range_m`). Still air: the still-air range.
        """
        burn = getattr(m.airframe.meta, "cruise_fuel_flow_kg_s", None)
        if not burn:
            return math.inf
        spec = self.ctx.spec
        air = m.state.fuel_kg / (spec.fuel_reserve_factor * burn) * spec.transit_speed_mps
        return eta_mod.ground_range_m(
            air, spec.transit_speed_mps, forecast_wind_enu(self.ctx, m.id), course_rad
        )

    @staticmethod
    def _course(a: Any, b: Any) -> float | None:
        d = np.asarray(b, float)[:2] - np.asarray(a, float)[:2]
        return math.atan2(float(d[1]), float(d[0])) if np.any(d != 0.0) else None

    def config(self) -> PlannerConfig:
        p = self.ctx.spec.planner
        return PlannerConfig(leg_m=p.leg_m, w_threat=p.w_threat, rcs_m2=self.ctx.spec.rcs_m2)

    def plan(
        self, m: Member, start: np.ndarray, heading: float, goal: np.ndarray, *, why: str, quiet: bool = False
    ) -> Route | None:
        """Plan ``start -> goal`` for ``m``; None (and a logged reason) when it cannot."""
        p = self.ctx.spec.planner
        # decision's planner is typed for sequences and converts arrays itself
        start_: Any = np.array(start, float)
        goal_: Any = np.array(goal, float)
        start_[2] = min(max(start_[2], p.z_min_m), p.z_max_m)
        goal_[2] = min(max(goal_[2], p.z_min_m), p.z_max_m)
        try:
            r = plan_route(
                self.ctx.planning_field(),
                start_,
                heading,
                goal_,
                self.limits(m, self._course(start_, goal_)),
                self.config(),
                jam_factors=self.jam_factors(),
            )
        except DecisionError as exc:
            self.ctx.log("plan_failed", f"UAV {m.id}: {why}: {exc}", m.id)
            return None
        if not quiet:
            self.ctx.log(
                "route",
                f"UAV {m.id}: {why}: {len(r.waypoints)} waypoints, "
                f"{r.length_m / 1000:.1f} km, exposure {r.exposure:.0f}",
                m.id,
                {"length_m": r.length_m, "exposure": r.exposure, "reuse": r.reuse},
            )
        return r

    def replan(self, m: Member, previous: Route | None, tracker: RouteTracker, why: str) -> Route | None:
        """Re-plan from ``m``'s position to the end of its route (re-using ``previous``)."""
        st = m.state
        goal: Any = tracker.waypoints[-1]
        pos: Any = st.pos_enu_m
        field = self.ctx.planning_field()
        limits = self.limits(m, self._course(pos, goal))
        try:
            jam = self.jam_factors()
            if previous is not None:
                r = replan(
                    previous,
                    field,
                    pos,
                    st.course_rad,
                    limits,
                    self.config(),
                    jam_factors=jam,
                )
            else:
                r = plan_route(field, pos, st.course_rad, goal, limits, self.config(), jam_factors=jam)
        except DecisionError as exc:
            self.ctx.log("replan_failed", f"UAV {m.id}: {why}: {exc}", m.id)
            return None
        self.replans += 1
        self.ctx.log(
            "replan",
            f"UAV {m.id}: {why}: {len(r.waypoints)} waypoints, {r.length_m / 1000:.1f} km ({r.reuse})",
            m.id,
            {"reuse": r.reuse, "length_m": r.length_m, "exposure": r.exposure},
        )
        return r

    def touches(self, old: ThreatField, tracker: RouteTracker, st: UAVState) -> bool:
        """Does the new threat add exposure to the rest of this route?"""
        pts = remaining_points(tracker, st.pos_enu_m)
        if len(pts) < 2:
            return False
        rcs = self.ctx.spec.rcs_m2
        before = old.evaluate_path(pts, rcs)
        after = self.ctx.field.evaluate_path(pts, rcs)
        return (after.exposure - before.exposure > 1e-6 or after.enters_no_fly) and not before.enters_no_fly
