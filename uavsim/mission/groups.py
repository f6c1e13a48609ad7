"""Formation groups in the mission: transit in formation, open onto layers, split at the IP.

The formation controller itself (eqs. 7-10) is reached only through
:class:`~uavsim.mission.interfaces.FormationGroup`; :func:`formation_group` is the default
:class:`~uavsim.mission.interfaces.FormationFactory` (the only place this package names
:mod:`uavsim.formation.controller`). :class:`GroupFlight` builds each group (transit route
planned by the planner, tasks, altitude layers), flies it each tick and calls the
mission's split when the leader reaches the IP.

Frames and units: ENU metres, sim seconds, radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from uavsim.core.state import Commands, UAVState
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.interfaces import FormationFactory, FormationGroup, RoutePlanner
from uavsim.mission.state import LAYER_M, GroupState, MissionContext, Task

#: The formation opens vertically onto the post-split layers (slot heights D_h, eq. 9) when
#: its leader is this much farther than the split radius from the IP [m], so every
#: aircraft is on its layer before the group fans out.
OPEN_DIST_M = 7000.0
#: ... or, when the slot heights change at a bounded rate (moving air), farther: the time
#: the largest height change takes at that rate, at the leader's ground speed, times this.
#: At the fixed distance a tailwind (45 m/s over the ground) left 280 m at 1.25 m/s a quarter
#: undone at the split, and wingmen fanning out at close heights met (1.2 m).
OPEN_MARGIN = 1.3

#: The formation splits when its leader is this close to the IP [m].
SPLIT_RADIUS_M = 1200.0


class _FormationAdapter:
    """A :class:`uavsim.formation.controller.FormationController` as a FormationGroup."""

    def __init__(self, ctl: Any):
        self._ctl = ctl

    @property
    def leader(self) -> int:
        return int(self._ctl.leader)

    @property
    def phase(self) -> str:
        return str(self._ctl.phase)

    @property
    def slots(self) -> Mapping[int, Any]:
        return self._ctl.slots

    @property
    def tracker(self) -> Any:
        return self._ctl.tracker

    @property
    def slot_height_rate_mps(self) -> float | None:
        return self._ctl.slot_height_rate_mps

    def commands(self, t_s: float, states: Mapping[int, UAVState], dt_s: float) -> dict[int, Commands]:
        return self._ctl.commands(t_s, states, dt_s)

    def set_slot_heights(self, t_s: float, d_h_m: Mapping[int, float], detail: str) -> None:
        self._ctl.set_slot_heights(t_s, d_h_m, detail)

    def release(self, uid: int) -> None:
        self._ctl.release(uid)

    def summary(self) -> dict[str, Any]:
        from uavsim.formation.controller import formation_summary

        return formation_summary(self._ctl.log, self._ctl.monitor)


def formation_group(
    formation: Any,
    autopilots: Mapping[int, Any],
    tracker: RouteTracker,
    kill: Callable[[int, str], None],
    link: Any = None,
) -> FormationGroup:
    """The default FormationFactory: the project's formation controller (eqs. 7-10), its
    wingmen forming over ``link`` (a :class:`~uavsim.flight.datalink.Datalink`; None = perfect)."""
    from uavsim.formation.controller import FormationController, route_hand_over, route_next_waypoint

    aps = dict(autopilots)
    return _FormationAdapter(
        FormationController(
            formation,
            aps,
            tracker,
            hand_over=route_hand_over(aps),
            next_waypoint=route_next_waypoint,
            kill=kill,
            link=link,
        )
    )


class GroupFlight:
    """Builds the mission's formation groups and flies them until they split.

    Parameters
    ----------
    ctx : MissionContext
    planner : RoutePlanner
        Plans each group's transit route.
    factory : FormationFactory
        Builds each group's formation controller.
    kill : callable
        ``kill(uid, why)``: the formation lost a member (collision, scripted).
    link : Datalink, optional
        The scenario's ``[datalink]``: the wingmen follow what they hear over it.
    """

    def __init__(
        self,
        ctx: MissionContext,
        planner: RoutePlanner,
        factory: FormationFactory,
        kill: Callable[[int, str], None],
        link: Any = None,
    ):
        self.ctx, self.planner, self.factory, self.kill = ctx, planner, factory, kill
        self.link = link

    def build(self) -> None:
        """Transit route, formation controller, tasks and altitude layers of every group."""
        ctx = self.ctx
        for gi in ctx.inputs.groups:
            lead = ctx.member(gi.leader)
            start, ip = gi.start_enu_m, gi.ip_enu_m
            heading = math.atan2(ip[1] - start[1], ip[0] - start[0])
            route = self.planner.plan(lead, start, heading, ip, why=f"transit route of group {gi.name}")
            wps = route.waypoints if route is not None else np.array([start, ip])
            tracker = RouteTracker(lead.autopilot, wps, ctx.spec.transit_speed_mps)
            aps = {u: ctx.member(u).autopilot for u in gi.members}
            # the link only when the scenario has one: factories need not know of it otherwise
            extra = {"link": self.link} if self.link is not None else {}
            ctl = self.factory(gi.formation, aps, tracker, self.kill, **extra)
            members = list(gi.members)
            ctx.groups[gi.name] = GroupState(gi.name, members, ip, gi.base_enu_m, ctl, transit_route=route)
            order = [gi.leader] + [u for u in members if u != gi.leader]
            for k, u in enumerate(order):
                ctx.layer_alt[u] = float(ip[2]) + LAYER_M * ((k + 1) // 2) * (1.0 if k % 2 else -1.0)
            for u in members:
                cls = ctx.inputs.uav_class[u]
                ctx.tasks[u] = Task(
                    u,
                    cls,
                    gi.name,
                    np.asarray(gi.base_enu_m, float),
                    munitions=gi.munitions if cls == "B" else 0,
                )
                ctx.on_route(u, wps)

    def fly(
        self,
        t_s: float,
        states: dict[int, UAVState],
        dt_s: float,
        split: Callable[[GroupState, float, dict[int, UAVState]], None],
    ) -> dict[int, Commands]:
        """Commands of every group still in formation; opens and splits them on the way."""
        ctx = self.ctx
        out: dict[int, Commands] = {}
        for g in ctx.groups.values():
            if g.phase != "formation":
                continue
            alive = [u for u in g.members if ctx.alive(u)]
            if not alive:
                g.phase = "split"
                continue
            out.update(g.controller.commands(t_s, states, dt_s))
            lead = states.get(g.controller.leader)
            if g.opened or (
                lead is not None
                and g.controller.phase == "route"
                and g.controller.slots
                and np.hypot(*(lead.pos_enu_m[:2] - g.ip[:2]))
                < SPLIT_RADIUS_M + self.open_distance_m(g, lead)
            ):
                self.open_vertically(g)
            if (
                lead is not None
                and g.controller.phase == "route"
                and (np.hypot(*(lead.pos_enu_m[:2] - g.ip[:2])) < SPLIT_RADIUS_M or g.controller.tracker.done)
            ):
                split(g, t_s, states)
        return out

    def open_distance_m(self, g: GroupState, lead: UAVState) -> float:
        """How far before the split radius group ``g`` opens onto its layers [m].

        :data:`OPEN_DIST_M`; with a bounded slot-height rate (moving air), at least
        :data:`OPEN_MARGIN` times the distance the leader flies while the largest height
        change is made at that rate.
        """
        rate = g.controller.slot_height_rate_mps
        if rate is None:
            return OPEN_DIST_M
        alt = self.ctx.layer_alt
        h0 = alt.get(g.controller.leader)
        if h0 is None:
            return OPEN_DIST_M
        span = max((abs(alt[m] - h0) for m in g.controller.slots if m in alt), default=0.0)
        return max(OPEN_DIST_M, OPEN_MARGIN * span / rate * lead.groundspeed_mps)

    def open_vertically(self, g: GroupState) -> None:
        """Give every wingman's slot the height of its post-split layer (D_h of eq. 9).

        Re-applied every tick once open: a re-layout after a loss must not undo it.
        """
        ctx = self.ctx
        ctl = g.controller
        h0 = ctx.layer_alt[ctl.leader]
        ctl.set_slot_heights(
            ctx.t_s,
            {m: ctx.layer_alt[m] - h0 for m in ctl.slots if m in ctx.layer_alt},
            "open onto the post-split altitude layers",
        )
        if not g.opened:
            g.opened = True
            ctx.log(
                "open",
                f"group {g.name} opens vertically onto its altitude layers before the split",
                None,
                {"layers_m": {str(u): ctx.layer_alt[u] for u in g.members}},
            )
