"""Mission logic: the paper's cooperative raid, from launch to return (sections 2 and 3).

Phases of each group: assemble at its assembly point and fly the transit route in
formation (the formation part, the leader on a route planned by sparse A*); split at the
group's initial point (IP). Then:

* class A (``ew_uav``) fly to jamming stations, assigned to radars by the satisficing
  allocator (radars are "targets" only jammers may take), orbit there and jam;
* class B (``strike_uav``) fly to the targets the allocator gave them (allocation ->
  route from the planner -> ETA coordination, eqs. 1-6 -> speed schedule), release,
  and egress;
* everyone flies home when done; a UAV within ``home_radius_m`` of its base has returned.

Re-planning on events, synchronously in the guidance tick the event happens:
a pop-up threat re-plans every route it touches; a UAV lost re-allocates its task; a
destroyed target frees its strikers; low fuel sends a UAV home. Every decision is logged
as an event with its reason.

:class:`MissionController` is assembled from parts with declared interfaces
(:mod:`uavsim.mission.interfaces`), injected through :class:`MissionParts`:

============================  ==============================================  =================================
part                          job                                             default
============================  ==============================================  =================================
planner                       routes and re-plans (decision.planning)         :class:`.planner.MissionPlanner`
allocator                     strikers/jammers to goals (decision.allocation) :class:`.allocator.SatisficingAllocator`
arrival                       coordinated arrival, eqs. 1-6 (decision.eta)    :class:`.arrival.EtaArrivalCoordinator`
engagement                    radars, weapons, strikes                        :func:`.combat.build_engagement`
formation                     one group's formation controller                :func:`.groups.formation_group`
============================  ==============================================  =================================

and from the mission's own pieces: :class:`.groups.GroupFlight` (formation phase, split
trigger), :class:`.flying.TaskFlight` (each UAV's flight), :class:`.tasking.Tasking`
(decisions on events), :class:`.events.WorldEvents` (scheduled events),
:class:`.commands.OperatorCommands` (GCS commands), :mod:`.report` (world and summary).

Frames and units: ENU metres about the scenario origin, sim seconds, m/s, paper heading.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from decision.threats import ThreatField
from uavsim.core.scenario import Scenario
from uavsim.core.state import Commands, UAVState
from uavsim.flight.datalink import scenario_datalink
from uavsim.flight.fleet import ControllerBase, Fleet
from uavsim.formation.separation import SeparationMonitor
from uavsim.mission.allocator import SatisficingAllocator
from uavsim.mission.arrival import EtaArrivalCoordinator
from uavsim.mission.combat import MissionEngagement, build_engagement
from uavsim.mission.commands import OperatorCommands
from uavsim.mission.events import WorldEvents
from uavsim.mission.flying import TaskFlight
from uavsim.mission.groups import GroupFlight, formation_group
from uavsim.mission.interfaces import (
    Allocator,
    ArrivalCoordinator,
    EngagementModel,
    FormationFactory,
    RoutePlanner,
)
from uavsim.mission.orders import LinkedArrival, LinkedFlight, scenario_orders
from uavsim.mission.planner import MissionPlanner, remaining_length_m, remaining_points
from uavsim.mission.report import mission_summary, world_update
from uavsim.mission.spec import MissionSpec
from uavsim.mission.state import (
    GroupState,
    LogFn,
    MissionContext,
    TargetState,
    Task,
    mission_inputs,
)
from uavsim.mission.stations import clear_stations
from uavsim.mission.tasking import Tasking

__all__ = [
    "GroupState",
    "MissionController",
    "MissionParts",
    "Task",
    "TargetState",
    "remaining_length_m",
    "remaining_points",
]

JamFn = Callable[[], "dict[str, float] | None"]


@dataclass(frozen=True)
class MissionParts:
    """Factories of the injected parts (each takes the shared :class:`MissionContext` first)."""

    planner: Callable[[MissionContext, JamFn], RoutePlanner] = MissionPlanner
    allocator: Callable[[MissionContext, RoutePlanner, JamFn], Allocator] = SatisficingAllocator
    arrival: Callable[[MissionContext, Callable[[int, str], None]], ArrivalCoordinator] = (
        EtaArrivalCoordinator
    )
    engagement: Callable[[MissionContext, np.random.Generator], EngagementModel] = build_engagement
    formation: FormationFactory = formation_group


class MissionController(ControllerBase):
    """Owns every aircraft of a mission scenario (the fleet loop's only controller).

    Parameters
    ----------
    sc : Scenario
    spec : MissionSpec
    fleet : Fleet
    rng : numpy.random.Generator
        The run's one generator (the engagement model draws from it).
    log : callable
        ``log(t_s, kind, text, uav_id, data)``: every decision and engagement event.
    on_route : callable, optional
        ``on_route(uav_id, waypoints)`` when a UAV's planned route changes (telemetry).
    parts : MissionParts, optional
        The parts to assemble (default: the paper's system).
    """

    def __init__(
        self,
        sc: Scenario,
        spec: MissionSpec,
        fleet: Fleet,
        rng: np.random.Generator,
        log: LogFn,
        on_route: Callable[[int, np.ndarray], None] | None = None,
        parts: MissionParts | None = None,
    ):
        if parts is None:
            from uavsim.mission.baselines import mission_parts

            parts = mission_parts(spec)
        self.sc, self.spec, self.fleet = sc, spec, fleet
        inputs = mission_inputs(sc, spec, fleet)  # the one place the scenario is read
        ctx = self.ctx = MissionContext(spec, inputs, fleet, log, on_route or (lambda uid, wp: None))
        self._tick = 0
        self._eng_every = max(1, round(inputs.guidance_hz / spec.engagement.rate_hz))
        self.mission_end_t: float | None = None
        self.monitor = SeparationMonitor(inputs.separation_threshold_m)
        self.engagement = MissionEngagement(ctx, parts.engagement(ctx, rng))
        jam = self.engagement.planned_jam_factors
        self.planner = parts.planner(ctx, jam)
        self.allocator = parts.allocator(ctx, self.planner, jam)
        self.flight = TaskFlight(ctx, self.planner)
        # [datalink] (issue 12): the wingmen form over it and the decision node's orders
        # travel over it; None = a perfect link (no draws, every decision acts at once)
        self.link = scenario_datalink(sc, fleet.members, rng)
        self.orders = scenario_orders(ctx, self.link)
        remote: TaskFlight | LinkedFlight = self.flight
        if self.orders is None:
            self.arrival = parts.arrival(ctx, self.flight.go_home_uid)
        else:
            remote = LinkedFlight(self.flight, self.orders)
            self.arrival = LinkedArrival(parts.arrival(ctx, remote.go_home_uid), ctx, self.orders)
        self.flight.arrival = self.arrival
        self.tasking = Tasking(
            ctx, self.allocator, self.arrival, self.flight, rearm=self.engagement.rearm, remote=remote
        )
        self.group_flight = GroupFlight(
            ctx,
            self.planner,
            parts.formation,
            lambda u, why: self.tasking.lose(u, why, ctx.t_s),
            link=self.link,
        )
        self.world_events = WorldEvents(
            ctx,
            self.planner,
            self.arrival,
            self.engagement,
            self.tasking.lose,
            lambda what: clear_stations(ctx, self.tasking.remote, what),
        )
        self.operator = OperatorCommands(ctx, self.tasking)
        self.group_flight.build()
        # Stack levels over the targets in the order of the strikers' layers, so that two
        # strikers descending or climbing from their layers onto their stack levels never
        # swap heights on the way in.
        ctx.striker_rank = {
            u: k
            for k, u in enumerate(
                sorted(
                    (u for u, t in ctx.tasks.items() if t.cls == "B"),
                    key=lambda u: (ctx.layer_alt.get(u, 0.0), u),
                )
            )
        }
        self.tasking.allocate_initial()

    # ------------------------------------------------------------------ views
    @property
    def t_s(self) -> float:
        return self.ctx.t_s

    @property
    def field(self) -> ThreatField:
        """The current threat picture (pop-up threats included)."""
        return self.ctx.field

    @property
    def tasks(self) -> dict[int, Task]:
        return self.ctx.tasks

    @property
    def targets(self) -> dict[str, TargetState]:
        return self.ctx.targets

    @property
    def groups(self) -> dict[str, GroupState]:
        return self.ctx.groups

    @property
    def losses(self) -> list[dict[str, Any]]:
        return self.ctx.losses

    @property
    def replans(self) -> int:
        return self.planner.replans

    @property
    def allocation_info(self) -> dict[str, Any]:
        """The last striker allocation (``summary.allocation``)."""
        return self.allocator.info

    @property
    def jammer_info(self) -> dict[str, Any]:
        return self.allocator.jammer_info

    @property
    def on_world_change(self) -> Callable[[], None]:
        """Called after the threat picture changes (pop-up threat); the runner re-logs the world."""
        return self.world_events.on_world_change

    @on_world_change.setter
    def on_world_change(self, fn: Callable[[], None]) -> None:
        self.world_events.on_world_change = fn

    # ------------------------------------------------------------------ runner hooks
    def commands(self, t_s: float, states: dict[int, UAVState], dt_s: float) -> dict[int, Commands]:
        """This tick: scheduled events, engagement, formation groups, every UAV's task, checks."""
        ctx = self.ctx
        ctx.t_s = t_s
        if self.orders is not None:
            self.orders.tick(t_s, states)
        self.world_events.due(t_s, states)
        if self._tick % self._eng_every == 0:
            self.tasking.on_engagement(t_s, self.engagement.step(t_s, states))
        self._tick += 1
        out = self.group_flight.fly(t_s, states, dt_s, self.tasking.split)
        for u, task in ctx.tasks.items():
            m = ctx.member(u)
            if not m.alive or task.phase in ("formation", "done"):
                continue
            out[u] = self.flight.fly(task, m, states[u], t_s, dt_s)
        if ctx.spec.reattack:
            self.tasking.check_bda(t_s)
        if self._tick % 20 == 0:
            self.tasking.check_fuel(states)
            self.tasking.end_of_phase_checks()
        ids = [u for u, s in states.items() if s.status == "ok"]
        if len(ids) >= 2:
            for ev in self.monitor.update(t_s, ids, np.array([states[u].pos_enu_m for u in ids])):
                ctx.log_fn(
                    t_s,
                    "separation",
                    f"UAVs {ev.id_a} and {ev.id_b} {ev.distance_m:.1f} m apart "
                    f"(threshold {self.monitor.threshold_m:.1f} m)",
                    ev.id_a,
                    {"id_b": ev.id_b, "distance_m": ev.distance_m},
                )
        if self.mission_end_t is None and not self.fleet.alive_ids():
            self.mission_end_t = t_s
        return out

    def operator_command(self, t_s: float, kind: str, uid: int, why: str, **params: Any) -> bool:
        """An operator command (:class:`~uavsim.mission.commands.OperatorCommands`); True when handled.

        The decisions it causes are stamped ``t_s``, the time the command arrived (the
        runner calls this before the tick's :meth:`commands`).
        """
        self.ctx.t_s = t_s
        return self.operator.handle(kind, uid, why, **params)

    def inject_event(self, ev: Any) -> bool:
        """Operator-console hook: queue a world change (a :class:`~uavsim.mission.spec.ScheduledEvent`,
        e.g. a pop-up weapon site) to fire on the next tick exactly as a scheduled one would.

        Parameters
        ----------
        ev : ScheduledEvent
            The change; its ``t_s`` orders it among the pending ones.

        Returns
        -------
        bool
            True (a mission always takes world changes).
        """
        pending = self.world_events._pending
        pending.append(ev)
        pending.sort(key=lambda e: e.t_s)  # stable: equal times keep their order
        return True

    def return_to_launch(self, uid: int, why: str) -> bool:
        """Abort ``uid``'s task and fly it home (GCS RTL) now; True when handled."""
        return self.operator.handle("rtl", uid, why)

    def world_update(self, world: dict[str, Any]) -> None:
        """Fill the telemetry world description with threats, targets and planned routes."""
        world_update(self.ctx, world)

    def end_of_phase_checks(self) -> None:
        """Send the jammers home once the strikes are over and the strikers clear."""
        self.tasking.end_of_phase_checks()

    def summary(self, sim_time_s: float) -> dict[str, Any]:
        """The mission's blocks of ``summary.json``."""
        out = mission_summary(
            self.ctx,
            sim_time_s,
            mission_end_t=self.mission_end_t,
            allocation=self.allocator.info,
            jammer_allocation=self.allocator.jammer_info,
            replans=self.planner.replans,
            monitor=self.monitor,
        )
        if self.link is not None:
            out["datalink"] = self.link.summary()
        if self.orders is not None:
            out["datalink"]["coordination"] = self.orders.summary()
        return out
