"""Scheduled world changes: scripted losses and pop-up threats (re-planned in the same tick).

:class:`WorldEvents` applies each scenario event when its time comes. A pop-up threat is
added to the threat picture and to the engagement model, every route still to be flown
that it touches is re-planned, and every standing target's arrival is re-coordinated on
the new routes.

Frames and units: ENU metres, sim seconds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from uavsim.core.state import UAVState
from uavsim.mission.combat import MissionEngagement
from uavsim.mission.flying import striker_route
from uavsim.mission.interfaces import ArrivalCoordinator, RoutePlanner
from uavsim.mission.state import MissionContext


class WorldEvents:
    """Applies the mission spec's scheduled events.

    Parameters
    ----------
    ctx : MissionContext
    planner : RoutePlanner
    arrival : ArrivalCoordinator
    engagement : MissionEngagement
    lose : callable
        ``lose(uid, cause, t_s)``: a scripted loss.
    clear_stations : callable
        ``clear_stations(what)``: after a pop-up weapon site, moves the jamming stations its
        envelope reaches (:func:`~uavsim.mission.stations.clear_stations`).
    """

    def __init__(
        self,
        ctx: MissionContext,
        planner: RoutePlanner,
        arrival: ArrivalCoordinator,
        engagement: MissionEngagement,
        lose: Callable[[int, str, float], None],
        clear_stations: Callable[[str], None],
    ):
        self.ctx, self.planner, self.arrival, self.engagement, self.lose = (
            ctx,
            planner,
            arrival,
            engagement,
            lose,
        )
        #: ``clear_stations(what)``: moves the jamming stations a pop-up weapon site reaches.
        self.clear_stations = clear_stations
        self._pending = list(ctx.spec.events)
        #: Called after the threat picture changes; the runner re-logs the world.
        self.on_world_change: Callable[[], None] = lambda: None

    def due(self, t_s: float, states: Mapping[int, UAVState]) -> None:
        """Apply every event due by ``t_s``."""
        while self._pending and self._pending[0].t_s <= t_s + 1e-9:
            ev = self._pending.pop(0)
            if ev.kind == "kill":
                assert ev.uav is not None
                if self.ctx.alive(ev.uav):
                    self.lose(ev.uav, "scripted loss", t_s)
            elif ev.kind == "popup_threat":
                self.popup(ev)

    def popup(self, ev: Any) -> None:
        """A pop-up radar, weapon site or no-fly zone: re-plan what it touches."""
        ctx = self.ctx
        old = ctx.field
        radars = [ev.radar] if ev.radar is not None else []
        weapons = [ev.weapon] if ev.weapon is not None else []
        nfz = [ev.no_fly] if ev.no_fly is not None else []
        ctx.field = old.with_added(radars=radars, weapons=weapons, no_fly=nfz)
        if radars or weapons:
            self.engagement.add_threats(radars, weapons)
        what = (
            f"radar {ev.radar.id}"
            if ev.radar is not None
            else f"weapon site {ev.weapon.id}"
            if ev.weapon is not None
            else f"no-fly zone {ev.no_fly.id}"
        )
        ctx.log("popup_threat", f"pop-up {what}", None, {"threat": what})
        self.on_world_change()
        speed = ctx.spec.transit_speed_mps
        # every route still to be flown that the new threat touches is re-planned now
        for g in ctx.groups.values():
            if g.phase == "formation" and g.controller.phase == "route":
                lead = ctx.member(g.controller.leader)
                tr = g.controller.tracker
                if self.planner.touches(old, tr, lead.state):
                    r = self.planner.replan(
                        lead, g.transit_route, tr, f"group {g.name} transit: pop-up {what}"
                    )
                    if r is not None:
                        g.transit_route = r
                        tr.set_route(r.waypoints, speed)
                        for u in g.members:
                            ctx.on_route(u, r.waypoints)
        for u, task in ctx.tasks.items():
            m = ctx.member(u)
            if not m.alive or task.tracker is None or task.phase not in ("ingress", "egress", "hold"):
                continue
            if task.phase == "hold" and task.route is None:
                continue
            if self.planner.touches(old, task.tracker, m.state):
                r = self.planner.replan(m, task.route, task.tracker, f"pop-up {what}")
                if r is not None:
                    task.route = r
                    keep = task.tracker.speed_override_mps
                    wps = r.waypoints if task.phase == "egress" else striker_route(ctx, task, r.waypoints)
                    task.tracker.set_route(wps, speed)
                    task.tracker.speed_override_mps = keep
                    ctx.on_route(u, wps)
        if weapons:
            self.clear_stations(what)
        for tid, tgt in ctx.targets.items():  # new routes, new arrival sets
            if tgt.t_a is not None and tgt.destroyed_t is None:
                self.arrival.coordinate(tid)
