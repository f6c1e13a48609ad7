"""Who does what, and what happens when it changes: the mission's task lifecycle.

:class:`Tasking` holds the decisions that follow events: the split at the IP (jammers to
stations, strikers to their targets, reserves hold), a UAV lost or aborted (its strike
re-allocated, its station handed to a reserve), a destroyed target (its strikers freed),
low fuel (home), the end of the strikes (jammers home). It decides through the injected
allocator, arrival coordinator and task flight; it plans nothing itself.

Frames and units: ENU metres, sim seconds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Protocol

import numpy as np

from uavsim.core.state import UAVState
from uavsim.flight.fleet import Member
from uavsim.mission.engagement import EngagementEvent
from uavsim.mission.flying import TaskFlight
from uavsim.mission.interfaces import Allocator, ArrivalCoordinator, Candidate
from uavsim.mission.planner import flight_time_s
from uavsim.mission.state import GroupState, MissionContext, Task


class RemoteFlight(Protocol):
    """What the decision node does to another UAV's flight (TaskFlight or LinkedFlight)."""

    def send(self, task: Task, m: Member, st: UAVState, goal: np.ndarray, why: str, phase: str) -> None:
        """Plan a route for ``task``'s UAV to ``goal`` and put it in ``phase`` (now, or on receipt).

        Parameters
        ----------
        task : Task
            The UAV's task.
        m : Member
            The UAV.
        st : UAVState
            Its state when the decision is taken.
        goal : ndarray, shape (3,)
            Where the route ends, ENU [m].
        why : str
            The reason, for the planner's log.
        phase : str
            The task phase on the new route (``"hold_until_eta"``: orbit until ``t_a``).
        """
        ...

    def go_home(self, task: Task, m: Member, st: UAVState, why: str) -> None:
        """Send ``task``'s UAV home (now, or on receipt).

        Parameters
        ----------
        task : Task
            The UAV's task.
        m : Member
            The UAV.
        st : UAVState
            Its state when the decision is taken.
        why : str
            The reason, logged.
        """
        ...


class Tasking:
    """The mission's task lifecycle.

    Parameters
    ----------
    ctx : MissionContext
    allocator : Allocator
    arrival : ArrivalCoordinator
    flight : TaskFlight
    rearm : callable, optional
        ``rearm(uid)``: the engagement model lets ``uid`` release again.
    remote : TaskFlight or LinkedFlight, optional
        How the decision node's orders reach the UAVs (default ``flight``: at once).
    """

    def __init__(
        self,
        ctx: MissionContext,
        allocator: Allocator,
        arrival: ArrivalCoordinator,
        flight: TaskFlight,
        rearm: Callable[[int], None] | None = None,
        remote: RemoteFlight | None = None,
    ):
        self.ctx, self.allocator, self.arrival, self.flight = ctx, allocator, arrival, flight
        #: The decision node's orders to other UAVs (re-allocations, hand-overs, recalls):
        #: over the datalink when there is one (:class:`~uavsim.mission.orders.LinkedFlight`),
        #: else the task flight itself. A UAV's own decisions (split, abort) use ``flight``.
        self.remote: RemoteFlight = remote if remote is not None else flight
        #: ``rearm(uid)``: the engagement model lets ``uid`` release again (re-attack).
        self.rearm = rearm or (lambda uid: None)

    # ------------------------------------------------------------------ start and split
    def allocate_initial(self) -> None:
        """Satisficing allocation of strikers to targets and jammers to radars, from the IPs."""
        ctx = self.ctx
        # jammers first: the strikers' routes are costed in the jammed radar picture
        self.allocator.allocate_jammers(ctx.ip_positions("A"), reason="initial allocation")
        self.allocator.allocate_strikers(ctx.ip_positions("B"), reason="initial allocation")

    def split(self, g: GroupState, t_s: float, states: dict[int, UAVState]) -> None:
        """Group ``g`` reaches its IP: every member leaves on its own task."""
        ctx = self.ctx
        g.phase, g.split_t = "split", t_s
        ctx.log("split", f"group {g.name} splits at the IP", None, {"group": g.name})
        self.allocator.rematch(g, states)
        for u in g.members:
            m = ctx.member(u)
            if not m.alive:
                continue
            task = ctx.tasks[u]
            st = states[u]
            if task.role == "jammer":
                assert task.station is not None
                task.station = np.array([task.station[0], task.station[1], ctx.layer_alt[u]])
                self.flight.send(task, m, st, task.station, f"to jamming station of {task.radar}", "ingress")
            elif task.role == "striker":
                self.flight.send(
                    task, m, st, self.flight.aim(task), f"to target {task.target}", "hold_until_eta"
                )
            else:
                task.phase = "hold"
                task.hold_point = np.array([st.pos_enu_m[0], st.pos_enu_m[1], ctx.layer_alt[u]])
                ctx.log("hold", f"UAV {u} holds at the IP in reserve", u)
        for tid in sorted({t for u in g.members if (t := ctx.tasks[u].target)}):
            self.arrival.coordinate(tid)

    # ------------------------------------------------------------------ engagement outcomes
    def on_engagement(self, t_s: float, events: list[EngagementEvent]) -> None:
        """Act on (and log) the engagement model's events of this step."""
        ctx = self.ctx
        for ev in events:
            if ev.kind == "uav_lost":
                assert ev.uav_id is not None
                self.lose(ev.uav_id, ev.text, t_s, log=False)
            elif ev.kind == "weapon_released":
                assert ev.uav_id is not None
                task = ctx.tasks[ev.uav_id]
                task.released = True
                task.munitions -= 1
                if ctx.spec.reattack and ev.target_id is not None:  # assess, then maybe re-attack
                    ctx.targets[ev.target_id].bda_at = t_s + ctx.spec.bda_delay_s
            elif ev.kind == "target_destroyed":
                assert ev.target_id is not None
                ctx.targets[ev.target_id].destroyed_t = t_s
            ctx.log_fn(t_s, ev.kind, ev.text, ev.uav_id, dict(ev.data))
            if ev.kind == "target_destroyed":
                assert ev.target_id is not None
                self.free_strikers(ev.target_id)

    # ------------------------------------------------------------------ losses and aborts
    def lose(self, uid: int, cause: str, t_s: float, log: bool = True) -> None:
        """``uid`` is lost: record it and give up its task."""
        ctx = self.ctx
        ctx.fleet.mark(uid, "lost", cause)
        ctx.losses.append({"uav": uid, "cause": cause, "t_s": round(t_s, 3)})
        if log:
            ctx.log("uav_lost", f"UAV {uid} lost: {cause}", uid)
        ctx.tasks[uid].phase = "done"
        self.relinquish(uid, "lost")

    def abort(self, uid: int, why: str) -> None:
        """``uid`` leaves its task and flies home; a strike it owed is re-allocated to others."""
        ctx = self.ctx
        task, m = ctx.tasks[uid], ctx.member(uid)
        if task.phase == "formation":
            ctx.groups[task.group].controller.release(uid)
        # marked as leaving before the re-allocation its abort causes, so that the strike
        # goes to another striker (issue 13: it was given its own target again)
        task.leaving = True
        self.relinquish(uid, f"aborted ({why})")
        self.flight.go_home(task, m, m.state, why)

    def relinquish(self, uid: int, what: str) -> None:
        """``uid`` gives up its task (``what`` happened to it): a strike it still owed is
        re-allocated, a jamming station handed to the nearest reserve."""
        ctx = self.ctx
        task = ctx.tasks[uid]
        if task.role == "striker" and task.target and not task.released:
            tgt = ctx.targets[task.target]
            if uid in tgt.assigned:
                tgt.assigned.remove(uid)
            task.target, task.role = None, "reserve"
            if tgt.destroyed_t is None:
                self.reallocate(f"UAV {uid} {what} before striking {tgt.id}")
        elif task.role == "jammer" and task.radar:
            self.replace_jammer(uid)
            task.role, task.radar = "reserve", None

    def replace_jammer(self, uid: int) -> None:
        """The nearest reserve class-A UAV takes over the station of jammer ``uid``."""
        ctx = self.ctx
        task = ctx.tasks[uid]
        assert task.station is not None
        reserves = [
            (u, ctx.member(u).state.pos_enu_m)
            for u, t in ctx.tasks.items()
            if t.cls == "A" and t.role == "reserve" and t.phase == "hold" and u != uid and ctx.alive(u)
        ]
        if not reserves:
            ctx.log("reallocation", f"no reserve jammer to replace UAV {uid} on {task.radar}")
            return
        station = task.station
        u, _ = min(reserves, key=lambda r: float(np.hypot(*(r[1][:2] - station[:2]))))
        rt = ctx.tasks[u]
        rt.role, rt.radar = "jammer", task.radar
        rt.station = np.array([station[0], station[1], ctx.layer_alt[u]])
        ctx.log("reallocation", f"UAV {u} takes over jamming {task.radar} from UAV {uid}", u)
        m = ctx.member(u)
        self.remote.send(rt, m, m.state, rt.station, f"to jamming station of {rt.radar}", "ingress")

    # ------------------------------------------------------------------ re-allocation
    def strikers_free(self) -> list[Candidate]:
        """Live strikers that have not released and are not leaving: re-allocation candidates."""
        ctx = self.ctx
        out = []
        for u, t in ctx.tasks.items():
            m = ctx.member(u)
            if (
                t.cls == "B"
                and m.alive
                and not t.released
                and not t.leaving
                and t.phase not in ("formation", "egress", "done")
            ):
                out.append((u, m.state.pos_enu_m.copy(), m.state.course_rad))
        return out

    def committed(self, cands: list[Candidate]) -> dict[int, str]:
        """Strikers among ``cands`` that keep their targets in a re-allocation: uid -> target.

        A target is held when one of its strikers is within ``commit_window_s`` of its
        coordinated arrival; every striker of a held target keeps it. Why: a pair re-allocated
        seconds before t_a cannot be re-coordinated (eqs. 1-6) in the time left, and a
        striker brought in from farther away then arrives tens of seconds after the one that
        stayed (issue 11, paper scenario 1 in wind: 40.6 s at one target).
        """
        ctx = self.ctx
        window_s = ctx.spec.commit_window_s
        if window_s <= 0.0:
            return {}
        held = {
            t.target
            for u, _, _ in cands
            if (t := ctx.tasks[u]).role == "striker"
            and t.target in ctx.targets
            and ctx.targets[t.target].destroyed_t is None
            and t.t_a is not None
            and t.t_a - ctx.t_s <= window_s
        }
        return {u: t.target for u, _, _ in cands if (t := ctx.tasks[u]).target in held and t.target}

    def reallocate(self, reason: str) -> None:
        """Re-allocate the free strikers to the standing targets; re-coordinate what changed.

        Targets held by :meth:`committed` strikers are left out and keep their strikers.
        """
        ctx = self.ctx
        cands = self.strikers_free()
        if not cands:
            ctx.log("reallocation", f"{reason}: no striker left to re-allocate")
            return
        pinned = self.committed(cands)
        targets = None
        if pinned:
            held = sorted(set(pinned.values()))
            targets = [t for t in ctx.targets.values() if t.destroyed_t is None and t.id not in held]
            cands = [c for c in cands if c[0] not in pinned]
            ctx.log(
                "reallocation",
                f"{reason}: UAVs {sorted(pinned)} are within {ctx.spec.commit_window_s:g} s of their "
                f"arrival and keep {', '.join(held)}",
                None,
                {"held_targets": held},
            )
        before = {u: ctx.tasks[u].target for u, _, _ in cands}
        if cands and (targets is None or targets):
            result = self.allocator.allocate_strikers(cands, reason=reason, targets=targets)
        else:
            result = {}
            for u, _, _ in cands:
                self.unassign(u)
        changed = sorted(
            {t for u, t in result.items() if before.get(u) != t}
            | {t for u, t in before.items() if t and result.get(u) != t}
        )
        ctx.log(
            "reallocation",
            f"{reason}: "
            + (", ".join(f"UAV {u} -> {t}" for u, t in sorted(result.items())) or "no assignment"),
            None,
            {"changed_targets": changed},
        )
        for u, _, _ in cands:
            task, m = ctx.tasks[u], ctx.member(u)
            if before.get(u) == task.target:
                continue
            if task.target is None:  # nothing left for it: a striker does not loiter in the threat area
                task.t_a = None
                self.remote.go_home(task, m, m.state, "no target left for it")
                continue
            self.remote.send(
                task, m, m.state, self.flight.aim(task), f"re-allocated to {task.target}", "hold_until_eta"
            )
        for tid in changed:
            if tid in ctx.targets and ctx.targets[tid].destroyed_t is None:
                self.arrival.coordinate(tid)

    def unassign(self, uid: int) -> None:
        """Striker ``uid`` is left without a target (none is open to it): held in reserve."""
        ctx = self.ctx
        task = ctx.tasks[uid]
        if task.target in ctx.targets and uid in ctx.targets[task.target].assigned:
            ctx.targets[task.target].assigned.remove(uid)
        task.role, task.target = "reserve", None

    def free_strikers(self, tid: str) -> None:
        """A destroyed target frees strikers still flying to it: re-allocate them."""
        ctx = self.ctx
        freed = [u for u in ctx.targets[tid].assigned if ctx.alive(u) and not ctx.tasks[u].released]
        for u in freed:  # its arrival there is still looked for, for the summary's spread
            task = ctx.tasks[u]
            if task.target == tid and task.phase == "ingress":
                task.freed_from = (tid, task.wave, task.coordination, ctx.t_s)
        if freed:
            self.reallocate(f"{tid} destroyed; UAVs {freed} freed")

    # ------------------------------------------------------------------ periodic checks
    def check_fuel(self, states: Mapping[int, UAVState]) -> None:
        """Send home every UAV whose fuel would no longer get it home with the reserve."""
        ctx = self.ctx
        for u, task in ctx.tasks.items():
            m = ctx.member(u)
            if not m.alive or task.phase in ("egress", "done"):
                continue
            st = states[u]
            used = m.fuel0_kg - st.fuel_kg
            if st.t_s < 60.0 or used <= 0.0:
                continue
            rate = used / st.t_s  # kg/s, averaged over the flight so far
            # time home at the ground speed along the way home in the forecast wind
            need = flight_time_s(ctx, u, [st.pos_enu_m, task.base], ctx.spec.transit_speed_mps) * rate
            if st.fuel_kg < ctx.spec.fuel_reserve_factor * need:
                ctx.log("low_fuel", f"UAV {u}: {st.fuel_kg:.2f} kg left, {need:.2f} kg needed to get home", u)
                self.abort(u, "low fuel")

    def end_of_phase_checks(self) -> None:
        """Send the jammers home once no strike is pending and every live striker is clear
        of the weapon envelopes (jamming covers the strikers' egress too)."""
        ctx = self.ctx
        if any(g.phase == "formation" for g in ctx.groups.values()):
            return
        for t in ctx.targets.values():
            if t.destroyed_t is None and any(ctx.alive(u) and not ctx.tasks[u].released for u in t.assigned):
                return
            if t.destroyed_t is None and t.bda_at is not None:  # a re-attack may follow
                return
        for u, task in ctx.tasks.items():
            m = ctx.member(u)
            if task.cls == "B" and m.alive and ctx.in_envelope(m.state.pos_enu_m, margin_m=1000.0):
                return
        for u, task in ctx.tasks.items():
            m = ctx.member(u)
            if m.alive and task.phase in ("station", "hold", "ingress"):
                self.remote.go_home(task, m, m.state, "strikes complete, strikers clear")

    # ------------------------------------------------------------------ re-attack (issue 15)
    def check_bda(self, t_s: float) -> None:
        """Battle-damage assessment: a target still standing ``bda_delay_s`` after a release,
        with no striker of its own still inbound, is re-attacked (:meth:`reattack`)."""
        ctx = self.ctx
        for tid, tgt in ctx.targets.items():
            if tgt.bda_at is None or t_s < tgt.bda_at - 1e-9:
                continue
            tgt.bda_at = None
            if tgt.destroyed_t is not None:
                continue
            if any(ctx.alive(u) and not ctx.tasks[u].released for u in tgt.assigned):
                continue  # a striker of this wave is still inbound; its release re-assesses
            self.reattack(tid)

    def reattack(self, tid: str) -> None:
        """Re-allocate missed target ``tid`` among strikers with munitions left that are not
        committed elsewhere, and re-coordinate their arrival (eqs. 1-6); the others fly on home."""
        ctx = self.ctx
        tgt = ctx.targets[tid]
        cands = []
        for u, t in ctx.tasks.items():
            m = ctx.member(u)
            committed = t.role == "striker" and not t.released and t.target is not None
            if (
                t.cls == "B"
                and m.alive
                and not t.leaving
                and t.munitions > 0
                and not committed
                and t.phase not in ("formation", "done")
            ):
                cands.append((u, m.state.pos_enu_m.copy(), m.state.course_rad))
        if not cands:
            ctx.log(
                "reattack",
                f"{tid} missed: no striker with munitions left to re-attack",
                None,
                {"target": tid},
            )
            return
        old = {u: ctx.tasks[u].target for u, _, _ in cands}
        result = self.allocator.allocate_strikers(cands, reason=f"re-attack of {tid}", targets=[tgt])
        chosen = sorted(u for u, t in result.items() if t == tid)
        for u, _, _ in cands:  # who is not chosen keeps its record and its course (home, holding)
            if u not in result and old[u] is not None and ctx.tasks[u].phase == "egress":
                ctx.tasks[u].role, ctx.tasks[u].target = "striker", old[u]
        if not chosen:
            ctx.log("reattack", f"{tid} missed: no striker can re-attack it", None, {"target": tid})
            return
        tgt.wave += 1
        ctx.log(
            "reattack",
            f"{tid} missed: wave {tgt.wave} by UAVs {chosen}",
            None,
            {"target": tid, "wave": tgt.wave, "uavs": chosen},
        )
        for u in chosen:
            task, m = ctx.tasks[u], ctx.member(u)
            task.released, task.wave, task.t_a = False, tgt.wave, None
            self.rearm(u)
            self.remote.send(task, m, m.state, self.flight.aim(task), f"re-attack {tid}", "hold_until_eta")
        self.arrival.coordinate(tid)
