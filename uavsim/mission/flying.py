"""Each UAV's own flight after the split: route to its goal, orbits, arrival, home.

:class:`TaskFlight` turns a :class:`~uavsim.mission.state.Task` into commands each tick
(route tracking, holding and station orbits, the ETA speed hold through the arrival
coordinator, the return to base) and sends UAVs on new routes (:meth:`TaskFlight.send`,
:meth:`TaskFlight.go_home`).

Frames and units: ENU metres, sim seconds, m/s.
"""

from __future__ import annotations

import numpy as np

from decision.planning import Route
from uavsim.core.state import Commands, UAVState
from uavsim.flight.fleet import Member
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.interfaces import ArrivalCoordinator, RoutePlanner
from uavsim.mission.state import TARGET_STACK_M, MissionContext, Task

#: How long after its target fell a freed striker's crossing of the release circle still
#: counts as its arrival [s] (a wingman a few engagement steps behind the striker that hit).
FREED_ARRIVAL_WINDOW_S = 5.0


def hold_layer_until(waypoints_enu_m: np.ndarray, layer_m: float, join_m: float) -> np.ndarray:
    """A striker's route flown on its own layer until ``join_m`` before its end.

    Two strikers of one target converge on it, and each changes from its layer (unique in
    its group) to its stack level over the target (unique in the fleet, in the layers'
    order). Changed over the whole route, at the planner's gentle slope, the levels of two
    strikers whose routes began at different times (re-allocations) or ran side by side
    after the split crossed on the way: 12.3 m and 19.2 m in paper scenario 1's Monte
    Carlo. Held on the layers until a common distance before the targets, the two change
    level together and in order.

    Parameters
    ----------
    waypoints_enu_m : ndarray (K, 3)
        The route, ENU [m]; its first point on the layer, its last at the stack level.
    layer_m : float
        The striker's layer altitude [m].
    join_m : float
        Horizontal distance along the route before its end [m] from which the height ramps
        linearly to the last waypoint's (a waypoint is inserted there); a shorter route (a
        re-plan already inside it) ramps from its first point's height over its whole
        length. 0 returns the route unchanged.

    Returns
    -------
    ndarray (K or K+1, 3)
    """
    wps = np.array(waypoints_enu_m, float)
    if join_m <= 0.0 or len(wps) < 2:
        return wps
    d = np.hypot(*np.diff(wps[:, :2], axis=0).T)
    to_go = np.concatenate([np.cumsum(d[::-1])[::-1], [0.0]])  # along the route to its end [m]
    if to_go[0] > join_m:
        k = int(np.flatnonzero(to_go[:-1] > join_m)[-1])  # the leg the join point is on
        f = (to_go[k] - join_m) / d[k]
        if to_go[k] - join_m > 1.0 and join_m - to_go[k + 1] > 1.0:
            p = wps[k] + f * (wps[k + 1] - wps[k])
            wps = np.vstack([wps[: k + 1], p[None, :], wps[k + 1 :]])
            to_go = np.concatenate([to_go[: k + 1], [join_m], to_go[k + 1 :]])
        z0 = layer_m
    else:  # already inside the join distance (a re-plan on the way in): from where it is
        z0 = float(wps[0, 2])
    span = min(join_m, float(to_go[0]))
    z_end = float(wps[-1, 2])
    ramp = np.clip(1.0 - to_go / span, 0.0, 1.0)
    wps[:-1, 2] = z0 + (z_end - z0) * ramp[:-1]
    return wps


def striker_route(ctx: MissionContext, task: Task, waypoints_enu_m: np.ndarray) -> np.ndarray:
    """The waypoints a striker flies to its target: on its layer until ``mission.stack_join_m``
    before it (:func:`hold_layer_until`) when that is set; otherwise (and for every other
    UAV) the route as planned.

    Parameters
    ----------
    ctx : MissionContext
        For the key and the UAV's layer.
    task : Task
        The UAV's task (role striker).
    waypoints_enu_m : ndarray (K, 3)
        The planned route, ENU [m].

    Returns
    -------
    ndarray (K or K+1, 3)
    """
    join = ctx.spec.stack_join_m
    if join > 0.0 and task.role == "striker" and task.uid in ctx.layer_alt:
        return hold_layer_until(waypoints_enu_m, ctx.layer_alt[task.uid], join)
    return waypoints_enu_m


class TaskFlight:
    """Flies each UAV's task.

    Parameters
    ----------
    ctx : MissionContext
    planner : RoutePlanner
    arrival : ArrivalCoordinator, optional
        Holds the strikers' speed to ``t_a`` (set after construction when the coordinator
        itself needs :meth:`go_home_uid`).
    """

    def __init__(self, ctx: MissionContext, planner: RoutePlanner, arrival: ArrivalCoordinator | None = None):
        self.ctx, self.planner = ctx, planner
        self.arrival: ArrivalCoordinator | None = arrival

    def aim(self, task: Task) -> np.ndarray:
        """The striker's goal: over its target, at an altitude of its own. Strikers arrive
        together, possibly from both groups and after re-allocations, so every class-B UAV
        of the fleet has a fixed level ``TARGET_STACK_M`` from the others."""
        ctx = self.ctx
        assert task.target is not None
        tgt = ctx.targets[task.target]
        return np.array(
            [tgt.pos[0], tgt.pos[1], ctx.strike_alt() + TARGET_STACK_M * ctx.striker_rank[task.uid]]
        )

    def send(self, task: Task, m: Member, st: UAVState, goal: np.ndarray, why: str, phase: str) -> None:
        """Plan ``task``'s route from ``st`` to ``goal`` and put it in ``phase``
        (``"hold_until_eta"``: orbit here until the arrival coordination releases it)."""
        self.follow(task, m, st, self.plan(m, st, goal, why), phase)

    def plan(self, m: Member, st: UAVState, goal: np.ndarray, why: str) -> tuple[Route | None, np.ndarray]:
        """The planner's route from ``st`` to ``goal`` [ENU m] and its waypoints (the straight
        leg when the planner finds none): the decision half of :meth:`send`."""
        start = st.pos_enu_m
        layer = self.ctx.layer_alt.get(m.id)
        if layer is not None:
            # From where it is, but on its own layer: after the split a route keeps the
            # UAV's level (unique in its group) until the goal's, not whatever height the
            # formation's join left it at -- two strikers of one target converge on the
            # same point, and only their levels keep them apart on the way.
            start = np.array([start[0], start[1], layer])
        r = self.planner.plan(m, start, st.course_rad, goal, why=why)
        return r, (r.waypoints if r is not None else np.array([start, goal]))

    def follow(
        self, task: Task, m: Member, st: UAVState, plan: tuple[Route | None, np.ndarray], phase: str
    ) -> None:
        """Put ``task``'s UAV, now at ``st``, on a planned route (from :meth:`plan`) in ``phase``:
        the flying half of :meth:`send` (a UAV may get the route later, over the datalink)."""
        ctx = self.ctx
        r, wps = plan
        if phase == "hold_until_eta":
            wps = striker_route(ctx, task, wps)
        task.route = r
        task.flown_since_plan_m = 0.0
        if task.tracker is None:
            task.tracker = RouteTracker(m.autopilot, wps, ctx.spec.transit_speed_mps)
        else:
            task.tracker.set_route(wps, ctx.spec.transit_speed_mps)
        task.tracker.speed_override_mps = None
        task.loiter_until = None
        task.phase = "hold" if phase == "hold_until_eta" else phase
        if phase == "hold_until_eta":
            task.hold_point = np.array([st.pos_enu_m[0], st.pos_enu_m[1], ctx.layer_alt[task.uid]])
        ctx.on_route(task.uid, wps)

    def go_home(self, task: Task, m: Member, st: UAVState, why: str) -> None:
        """Route ``task``'s UAV to its base on its own layer; no-op when already on its way."""
        if task.phase == "egress":
            return
        self.send(task, m, st, self.home_goal(task), f"home ({why})", "egress")
        self.ctx.log("egress", f"UAV {task.uid} heads home: {why}", task.uid)

    def home_goal(self, task: Task) -> np.ndarray:
        """Where ``task``'s UAV flies home to: over its base on its own layer, ENU [m]."""
        ctx = self.ctx
        return np.array(
            [
                task.base[0],
                task.base[1],
                max(ctx.layer_alt.get(task.uid, task.base[2]), ctx.spec.planner.z_min_m),
            ]
        )

    def go_home_uid(self, uid: int, why: str) -> None:
        """:meth:`go_home` by id, from where the UAV is now."""
        m = self.ctx.member(uid)
        self.go_home(self.ctx.tasks[uid], m, m.state, why)

    def _note_arrival(
        self, task: Task, st: UAVState, tid: str, wave: int, coordination: int, t_s: float, t_a: float | None
    ) -> bool:
        """Record ``task``'s first crossing of ``tid``'s release circle at ``t_s`` [s], if
        ``st`` is inside it (summary only); whether it is inside."""
        ctx = self.ctx
        tgt = ctx.targets[tid]
        if float(np.hypot(*(st.pos_enu_m[:2] - tgt.pos[:2]))) > ctx.spec.release_range_m:
            return False
        arrivals = tgt.arrivals if wave == 0 else tgt.wave_arrivals.setdefault(wave, {})
        if task.uid in arrivals:
            return True
        arrivals[task.uid] = t_s
        if wave == 0:  # the first strike's arrivals only (re-attack waves are apart)
            tgt.arrival_coordination[task.uid] = coordination
        ctx.log(
            "arrival",
            f"UAV {task.uid} at {tid} (t_a {t_a:.1f} s)" if t_a else f"UAV {task.uid} at {tid}",
            task.uid,
            {"t_s": t_s, "t_a": t_a},
        )
        return True

    def _freed_arrival(self, task: Task, st: UAVState, t_s: float) -> None:
        """A striker freed when its target fell: is it at that target's release circle anyway?

        The engagement resolves a strike before the strikers fly their tick, so a wingman
        that reached the circle in the same engagement step as the striker whose hit
        destroyed the target was re-tasked before its arrival was seen, and a target's
        arrival spread went unmeasured whenever the first release hit (every coordinated
        two-striker strike in paper scenario 2). Its crossing within
        :data:`FREED_ARRIVAL_WINDOW_S` of being freed is its arrival; later it has turned away.
        """
        assert task.freed_from is not None
        tid, wave, coordination, t_freed = task.freed_from
        if t_s - t_freed > FREED_ARRIVAL_WINDOW_S:
            task.freed_from = None
            return
        if self._note_arrival(task, st, tid, wave, coordination, t_s, None):
            task.freed_from = None

    def fly(self, task: Task, m: Member, st: UAVState, t_s: float, dt_s: float) -> Commands:
        """This tick's commands for ``task``'s UAV (phase transitions on the way)."""
        if task.freed_from is not None:
            self._freed_arrival(task, st, t_s)
        ctx, spec = self.ctx, self.ctx.spec
        ap = m.autopilot
        if task.phase in ("hold", "station"):  # orbit the holding point / the jamming station
            c = task.hold_point if task.phase == "hold" else task.station
            assert c is not None
            return ap.track_orbit(st, c, spec.jammer_orbit_radius_m, True, c[2], spec.transit_speed_mps, dt_s)
        tr = task.tracker
        assert tr is not None
        if task.loiter_until is not None:
            if t_s < task.loiter_until:
                c = task.hold_point
                assert c is not None
                return ap.track_orbit(
                    st,
                    c,
                    spec.jammer_orbit_radius_m,
                    True,
                    c[2],
                    tr.speed_override_mps or spec.transit_speed_mps,
                    dt_s,
                )
            task.loiter_until = None
        if task.phase == "ingress" and task.role == "striker":
            assert task.target is not None
            tgt = ctx.targets[task.target]
            self._note_arrival(task, st, task.target, task.wave, task.coordination, t_s, task.t_a)
            if task.t_a is not None and self.arrival is not None:
                self.arrival.hold_speed(task, tr, st.pos_enu_m, t_s)
            if task.released or tgt.destroyed_t is not None:
                self.go_home(task, m, st, "target done" if task.released else f"{task.target} destroyed")
        elif task.phase == "ingress" and task.role == "jammer":
            assert task.station is not None
            if np.hypot(*(st.pos_enu_m[:2] - task.station[:2])) < spec.jammer_orbit_radius_m + 300.0:
                task.phase = "station"
                task.relocating = False
                ctx.log("on_station", f"UAV {task.uid} on station jamming {task.radar}", task.uid)
                return self.fly(task, m, st, t_s, dt_s)
        elif task.phase == "egress":
            if np.hypot(*(st.pos_enu_m[:2] - task.base[:2])) < spec.home_radius_m:
                task.phase = "done"
                ctx.fleet.mark(task.uid, "returned", "returned to base")
                ctx.log("returned", f"UAV {task.uid} returned to base", task.uid)
                return Commands(m.airframe.trim_nz_g, 0.0, m.autopilot.trim_throttle)
            if tr.done:  # at the end of a short route home: circle the base
                return ap.track_orbit(
                    st,
                    task.base,
                    spec.jammer_orbit_radius_m,
                    True,
                    task.base[2],
                    spec.transit_speed_mps,
                    dt_s,
                )
        return tr.update(st, dt_s)
