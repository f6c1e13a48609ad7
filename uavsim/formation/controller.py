"""Formation controller for one group: assembly, induced-route guidance, reconfiguration.

Each guidance tick :meth:`FormationController.commands` turns the group's states into
inner-loop commands. The leader flies the route with its :class:`~uavsim.flight.guidance.RouteTracker`
(or, while assembling, an orbit of the assembly point, ``Autopilot.track_orbit``); every
wingman flies its induced route (eqs. 7-10, :mod:`uavsim.formation.geometry`) through
``Autopilot.track_line`` -- the same route-tracking loops as the leader, no second autopilot.

The controller is a composition of parts with declared interfaces
(:mod:`uavsim.formation.parts`), each replaceable through the constructor:

=======================  ==============================================  ===========================
part                     concern                                         default
=======================  ==============================================  ===========================
``guide``                wingmen's induced routes, eqs. 7-10, relay       :class:`~uavsim.formation.wingmen.InducedRoutes`
``joiner``               first join in altitude layers                    :class:`~uavsim.formation.join.LayeredJoin`
``deconflictor``         right-of-way between close members               :class:`~uavsim.formation.deconflict.RightOfWay`
``reslot``               re-slotting, shape changes, slot heights         :class:`~uavsim.formation.reconfig.Reslotting`
``succession``           losses, releases, leader election                :class:`~uavsim.formation.reconfig.LeaderSuccession`
``assembly``             assembly orbit, roll-out, "assembled"            :class:`~uavsim.formation.assembly.OrbitAssembly`
``monitor``              separation monitor                               :class:`~uavsim.formation.separation.SeparationMonitor`
=======================  ==============================================  ===========================

Phases:

``assembling``
    The leader orbits the assembly point at the assembly speed; wingmen chase their slots.
    The group is *assembled* once every wingman has been within ``formed_tol_m`` of its
    slot for ``hold_s``; the leader then rolls out of the orbit onto the route as soon
    as its heading points at the route's next waypoint. Until then (and on a first join
    without assembly) wingmen join in altitude layers (:mod:`uavsim.formation.join`):
    separation while converging comes from the height order, the look-ahead
    deconfliction only backs it up with speed.
``route``
    The leader flies the route; wingmen hold their slots.

Reconfiguration (scheduled shape change, member lost, leader lost) re-slots the
survivors with least total motion (:func:`uavsim.formation.shapes.layout`); a lost leader
is replaced by the survivor nearest its slot, who takes over the route where it was.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from uavsim.core.state import Commands, UAVState
from uavsim.formation.assembly import OrbitAssembly
from uavsim.formation.deconflict import CONFLICT_HORIZON_S, DROP_BACK_MPS, RightOfWay
from uavsim.formation.geometry import FormationError, GuidanceRoute, Slot, WingmanGuidance
from uavsim.formation.group import (
    AssemblySpec,
    FormationLog,
    FormationState,
    GroupSpec,
    Reconfig,
    ShapeChange,
)
from uavsim.formation.join import LAYER_RADIUS_M, LayeredJoin
from uavsim.formation.parts import (
    AssemblyPhase,
    Deconflictor,
    Joiner,
    LineTracker,
    LinkView,
    Reconfigurer,
    RouteFollower,
    SeparationWatch,
    Succession,
    WingmanGuide,
)
from uavsim.formation.preview import (
    leader_turn_rate,
    min_feasible_orbit_radius,
    orbit_slot_speed_range,
    turn_rate_preview,
)
from uavsim.formation.reconfig import LeaderSuccession, Reslotting
from uavsim.formation.separation import SeparationMonitor
from uavsim.formation.shapes import ShapeSpec, span_turn_bank_rad
from uavsim.formation.wingmen import SLOT_HEIGHT_RATE_MPS, InducedRoutes

__all__ = [
    "CONFLICT_HORIZON_S",
    "DROP_BACK_MPS",
    "LAYER_RADIUS_M",
    "TURN_BANK_RAD",
    "TURN_SETTLE_S",
    "AssemblySpec",
    "FormationController",
    "FormationLog",
    "GroupSpec",
    "LineTracker",
    "Reconfig",
    "RouteFollower",
    "ShapeChange",
    "formation_summary",
    "leader_turn_rate",
    "min_feasible_orbit_radius",
    "orbit_slot_speed_range",
    "route_hand_over",
    "route_next_waypoint",
    "turn_rate_preview",
]

#: Leader bank above which the formation counts as turning [rad].
TURN_BANK_RAD = math.radians(5.0)
#: Time after a turn that still counts as the turn (roll-out transient) [s].
TURN_SETTLE_S = 15.0


class FormationController:
    """Induced-route formation guidance for one group (the fleet loop's ``Controller``).

    Parameters
    ----------
    group : GroupSpec
        Membership, shape, tuning, assembly and scheduled changes.
    autopilots : mapping id -> autopilot
        Each member's autopilot (an object with ``track_line``, normally
        :class:`uavsim.flight.guidance.Autopilot`); the same ones the route trackers use.
    route_tracker : route follower
        The leader's route tracker (``update(state, dt) -> Commands``).
    hand_over : callable, optional
        ``hand_over(old_tracker, leader_id, start_enu_m) -> tracker``: a route tracker for
        ``leader_id`` that flies the old tracker's remaining route, its current leg
        starting at ``start_enu_m`` (the leader's position) so the leader heads straight
        for the next waypoint. Called when a new leader takes over (required to survive
        the loss of a leader) and when the leader leaves the assembly orbit (optional
        there: without it the tracker is used as it is).
    next_waypoint : callable, optional
        ``next_waypoint(tracker) -> ndarray (3,)``: the waypoint the tracker is heading to
        (used to time the roll-out from the assembly orbit). Without it the leader leaves
        the orbit as soon as the group is assembled.
    monitor : SeparationMonitor, optional
        Shared monitor (e.g. one for the whole fleet); a private one by default, updated
        by this controller every tick.
    kill : callable, optional
        ``kill(id, reason)`` ends an aircraft (e.g. ``lambda u, r: fleet.mark(u, "lost", r)``);
        required when the group has scripted ``losses``. The loss itself is seen, as any
        other, when the aircraft's state stops being ``ok``.
    guide, joiner, deconflictor, reslot, succession, assembly : parts, optional
        Replacements for the default parts (see the module docstring and
        :mod:`uavsim.formation.parts`); each one omitted is built from ``group``.
    link : LinkView, optional
        The datalink the wingmen hear the leader and each other over (None: a perfect
        link, the true states); see :class:`uavsim.formation.wingmen.InducedRoutes`.
    """

    def __init__(
        self,
        group: GroupSpec,
        autopilots: Mapping[int, LineTracker],
        route_tracker: RouteFollower,
        hand_over: Callable[[Any, int, np.ndarray], RouteFollower] | None = None,
        next_waypoint: Callable[[Any], np.ndarray] | None = None,
        monitor: SeparationWatch | None = None,
        kill: Callable[[int, str], None] | None = None,
        *,
        guide: WingmanGuide | None = None,
        joiner: Joiner | None = None,
        deconflictor: Deconflictor | None = None,
        reslot: Reconfigurer | None = None,
        succession: Succession | None = None,
        assembly: AssemblyPhase | None = None,
        link: LinkView | None = None,
    ):
        missing = [m for m in group.members if m not in autopilots]
        if missing:
            raise FormationError(f"group {group.name!r}: no autopilot for members {missing}")
        if group.losses and kill is None:
            raise FormationError(f"group {group.name!r} has scripted losses but no kill callback was given")
        self.group = group
        self.autopilots = autopilots
        self.link = link
        self.fs = FormationState(
            group=group,
            params=group.params,
            shape=group.shape,
            leader=group.leader,
            alive=group.members,
            tracker=route_tracker,
            phase="assembling" if group.assembly is not None else "route",
        )
        thr = group.separation_m if group.separation_m is not None else 0.5 * group.shape.nominal_spacing_m
        self.monitor: Any = monitor or SeparationMonitor(thr)
        self._own_monitor = monitor is None
        avoid_m = group.avoid_m if group.avoid_m is not None else 1.6 * thr
        self.guide: WingmanGuide = guide or InducedRoutes(group.params, group.members, autopilots, link)
        self.joiner: Joiner = joiner or LayeredJoin(
            thr, group.layered_join and avoid_m > 0.0, group.params.decision_filter_s
        )
        self.deconflictor: Deconflictor = deconflictor or RightOfWay(group.params, avoid_m, thr)
        rs = Reslotting(self.guide, self.joiner, list(group.changes), clear_m=avoid_m)
        self.reslot: Reconfigurer = reslot or rs
        self.succession: Succession = succession or LeaderSuccession(
            rs if reslot is None else reslot,  # type: ignore[arg-type]
            self.guide,
            self.joiner,
            hand_over,
            self._apply_gains,
            kill,
            list(group.losses),
        )
        self.assembly: AssemblyPhase = assembly or OrbitAssembly(autopilots, hand_over, next_waypoint)
        self._last_turn_t = -math.inf
        self._err_f: dict[int, float] = {}  # decision_filter_s
        self._err_slots: dict[int, Slot] = {}  # the slots _err_f was filtered on
        self._err_leader = -1
        self.last_routes: dict[int, GuidanceRoute] = {}
        #: Moving air: the leader's turn bank the slots' span allows (span_turn_bank_rad), the
        #: slots it was computed for, and each autopilot's own turn bank before any limit.
        self._span_bank_rad: float | None = None
        self._span_slots: dict[int, Slot] = {}
        self._base_bank_rad: dict[int, float] = {}
        self._apply_gains()
        note = OrbitAssembly.orbit_note(self.fs)
        if note is not None:
            self.fs.log.notes.append(note)
        if isinstance(self.joiner, LayeredJoin):
            self.joiner.raise_climb_limits(self.fs, autopilots, group.wingman_join_climb_mps)

    # ------------------------------------------------------------------ the group's state

    @property
    def log(self) -> FormationLog:
        return self.fs.log

    @property
    def leader(self) -> int:
        return self.fs.leader

    @property
    def alive(self) -> list[int]:
        return self.fs.alive

    @property
    def slots(self) -> dict[int, Slot]:
        return self.fs.slots

    @property
    def phase(self) -> str:
        return self.fs.phase

    @property
    def tracker(self) -> Any:
        return self.fs.tracker

    @property
    def shape(self) -> ShapeSpec:
        return self.fs.shape

    @property
    def params(self) -> Any:
        return self.fs.params

    @property
    def guidance(self) -> dict[int, WingmanGuidance]:
        return self.guide.guidance

    @property
    def avoid_m(self) -> float:
        return self.deconflictor.avoid_m

    @property
    def layer_m(self) -> float:
        return self.joiner.layer_m

    @property
    def capture_m(self) -> float:
        return self.joiner.capture_m

    @property
    def slot_height_rate_mps(self) -> float | None:
        """Fastest change of a wingman's slot height [m/s] (moving air); None: at once."""
        return SLOT_HEIGHT_RATE_MPS if self.fs.params.ground_speed_tau_s > 0.0 else None

    @property
    def _side(self) -> dict[int, float]:
        return self.joiner.side

    @_side.setter
    def _side(self, value: dict[int, float]) -> None:
        self.joiner.side = value

    def _relayout(self, states: Mapping[int, UAVState]) -> None:
        self.reslot.relayout(self.fs, states)

    def _layering(self) -> bool:
        return self.joiner.active(self.fs)

    def _limit_turn_bank(self, lead: UAVState) -> None:
        """Moving air: the leader turns no steeper than its widest slot can follow.

        A 16-ship wedge spans +-480 m: at the 15 deg a 180 m box turns with, its outer slot
        would need 68 m/s (band 32-55). :func:`~uavsim.formation.shapes.span_turn_bank_rad`
        gives the bank, re-applied after every re-slotting (a shape change, a loss).
        """
        self._span_slots = dict(self.fs.slots)
        p = self.fs.params
        self._span_bank_rad = span_turn_bank_rad(
            self.fs.slots.values(), max(lead.airspeed_mps, p.v_min_mps), p.v_min_mps, p.v_max_mps
        )
        self._apply_gains()
        refit = getattr(self.fs.tracker, "refit_turns", None)
        if refit is not None:
            refit()

    def _apply_gains(self) -> None:
        """Give the leader's and wingmen's autopilots the group's bank settings.

        Each autopilot gets its own modified copy of its gains (``dataclasses.replace``),
        so no gains object shared with other aircraft is changed.
        """
        g = self.group
        for m in self.fs.alive:
            ap: Any = self.autopilots[m]
            found = getattr(ap, "gains", None)
            if found is None or not dataclasses.is_dataclass(found):
                continue
            gains: Any = found
            kw: dict[str, float] = {}
            if g.wingman_max_bank_rad is not None:
                kw["max_bank_rad"] = max(g.wingman_max_bank_rad, gains.turn_bank_rad)
            if (
                m != self.fs.leader
                and g.wingman_accel_ref_mps2 is not None
                and hasattr(gains, "accel_ref_mps2")
            ):
                kw["accel_ref_mps2"] = g.wingman_accel_ref_mps2
            base = self._base_bank_rad.setdefault(m, gains.turn_bank_rad)
            if m == self.fs.leader and g.leader_turn_bank_rad is not None:
                kw["turn_bank_rad"] = g.leader_turn_bank_rad
                kw["max_bank_rad"] = max(kw.get("max_bank_rad", gains.max_bank_rad), g.leader_turn_bank_rad)
            span = self._span_bank_rad
            if m == self.fs.leader and span is not None and span < kw.get("turn_bank_rad", base):
                kw["turn_bank_rad"] = span
            elif span is not None and "turn_bank_rad" not in kw and gains.turn_bank_rad != base:
                kw["turn_bank_rad"] = base  # a former leader, or a span that grew again
            if kw:
                new = dataclasses.replace(gains, **kw)
                new.validate()
                ap.gains = new

    # ------------------------------------------------------------------ the mission's calls

    def set_slot_heights(self, t_s: float, d_h_m: Mapping[int, float], detail: str) -> None:
        """Move members' slots to new heights D_h [m] (eq. 9) as a reconfiguration: the group
        counts as re-forming (out of the formed-flight statistics) until every slot error is
        back within tolerance. Re-applied heights that are already set change nothing."""
        self.reslot.set_slot_heights(self.fs, t_s, d_h_m, detail)

    def release(self, uid: int) -> None:
        """Let member ``uid`` leave the group (e.g. a GCS RTL): from the next tick the group
        re-forms without it, as after a loss, and no longer commands it."""
        self.succession.release(self.fs, uid)

    # ------------------------------------------------------------------ the tick

    def commands(self, t_s: float, states: Mapping[int, UAVState], dt_s: float) -> dict[int, Commands]:
        """Commands for every live member of the group for this guidance tick.

        Parameters
        ----------
        t_s : float
            Sim time [s].
        states : mapping id -> UAVState
            Latest states (may hold other aircraft too; a member absent or not ``ok`` is lost).
        dt_s : float
            Guidance period [s].

        Returns
        -------
        dict id -> Commands
            One command per live member (empty when none is left).
        """
        fs = self.fs
        if self.link is not None:
            self.link.exchange(t_s, states)
        self.succession.scripted_losses(fs, t_s, states)
        if not fs.slots:
            fs.log.leaders.append((t_s, fs.leader))
            self.succession.handle_losses(fs, t_s, states)
            if fs.alive:
                self.reslot.relayout(fs, states)
        else:
            self.succession.handle_losses(fs, t_s, states)
        if not fs.alive:
            return {}
        self.reslot.scheduled_changes(fs, t_s, states)
        if fs.params.ground_speed_tau_s > 0.0 and fs.slots != self._span_slots:
            self._limit_turn_bank(states[fs.leader])

        lead = states[fs.leader]
        out: dict[int, Commands] = {fs.leader: self.assembly.leader_command(fs, t_s, lead, dt_s)}
        ids = list(fs.alive)
        pos = np.array([states[m].pos_enu_m for m in ids])
        wing = [m for m in ids if m != fs.leader]
        routes, _slot_world, errs = self.guide.routes(fs, t_s, states, wing, dt_s)
        layering = self.joiner.active(fs)
        if not layering:
            self.joiner.end()
        errs_by_id = dict(zip(wing, errs))
        if layering:
            if fs.params.decision_filter_s > 0.0:
                self.joiner.apply(fs, wing, states, routes, _slot_world, dt_s=dt_s)
            else:
                self.joiner.apply(fs, wing, states, routes, _slot_world)
            # Backstop while a layer gap is still opening: the horizontal part of the
            # look-ahead deconfliction (no height changes, the layers own the heights).
            self.deconflictor.apply(
                fs, self.guide, ids, pos, states, routes, errs_by_id, lead.course_rad, vertical=False
            )
        else:
            self.deconflictor.apply(fs, self.guide, ids, pos, states, routes, errs_by_id, lead.course_rad)
        tau = fs.params.ground_speed_tau_s
        for m in wing:
            r = routes[m]
            self.last_routes[m] = r
            # Moving air: eq. 10's speed is a ground speed; the guide's wind triangle gives the airspeed.
            v_cmd = r.v_cmd_mps if tau <= 0.0 else self.guide.airspeed_command(m, states[m], r.v_cmd_mps)
            out[m] = self.autopilots[m].track_line(states[m], r.a_enu_m, r.b_enu_m, r.h_cmd_m, v_cmd, dt_s)
        self._record(t_s, lead, np.array(errs), self._decision_errors(wing, errs, dt_s))
        if self._own_monitor:
            self.monitor.update(t_s, ids, pos)
        return out

    def _decision_errors(self, wing: list[int], errs: list[float], dt_s: float) -> np.ndarray | None:
        """Slot errors low-passed over ``decision_filter_s`` [m] for "assembled" and "re-formed"
        (None without the filter: those read the raw errors). The summary's figures stay raw."""
        tau = self.fs.params.decision_filter_s
        if tau <= 0.0:
            return None
        if self.fs.slots != self._err_slots or self.fs.leader != self._err_leader:
            # New slots (a shape change, a loss, a new leader): the filter restarts from the
            # raw errors, or the step in error a re-slotting makes would read as "re-formed"
            # for the filter's time and the jump itself would count as formed flight.
            self._err_f = {}
            self._err_slots = dict(self.fs.slots)
            self._err_leader = self.fs.leader
        a = dt_s / (tau + dt_s)
        out = []
        for m, e in zip(wing, errs):
            prev = self._err_f.get(m)
            f = e if prev is None else prev + a * (e - prev)
            self._err_f[m] = f
            out.append(f)
        return np.array(out)

    def _record(self, t_s: float, lead: UAVState, errs: np.ndarray, decide: np.ndarray | None = None) -> None:
        fs = self.fs
        log = fs.log
        d = errs if decide is None else decide
        worst = float(d.max()) if d.size else 0.0
        self.assembly.record(fs, t_s, worst)
        settled = self.reslot.check_done(fs, t_s, worst)
        if abs(lead.roll_rad) > TURN_BANK_RAD:
            self._last_turn_t = t_s
        log.t_s.append(t_s)
        log.errors_m.append(errs)
        log.formed.append(log.assembly_time_s is not None and fs.phase == "route" and settled)
        log.turning.append(t_s - self._last_turn_t <= TURN_SETTLE_S)


def formation_summary(log: FormationLog, monitor: SeparationMonitor | None = None) -> dict[str, Any]:
    """The ``formation`` block of ``summary.json``.

    Parameters
    ----------
    log : FormationLog
        A controller's log (``controller.log``).
    monitor : SeparationMonitor, optional
        The separation monitor that watched the group.

    Returns
    -------
    dict
        ``assembly_time_s`` (first time all slot errors held below the formed tolerance),
        ``rms_slot_error_m`` (straight flight, formed), ``max_slot_error_m`` (formed, any
        flight), ``rms_slot_error_turns_m`` (formed, leader turning or within
        :data:`TURN_SETTLE_S` of a turn), ``reconfig_time_s`` (longest completed
        reconfiguration; None if none completed), ``reconfigs`` (each one), ``min_separation_m``
        and ``separation_events``, ``relay_switches`` (per wingman). Slot errors are 3-D
        distances between a wingman and its slot [m]; None where no sample qualifies.
    """
    straight: list[np.ndarray] = []
    turns: list[np.ndarray] = []
    for e, f, tr in zip(log.errors_m, log.formed, log.turning):
        if f and e.size:
            (turns if tr else straight).append(e)

    def rms(chunks: list[np.ndarray]) -> float | None:
        if not chunks:
            return None
        v = np.concatenate(chunks)
        return round(float(np.sqrt(np.mean(v * v))), 3)

    formed_all = straight + turns
    done = [r.duration_s for r in log.reconfigs if r.duration_s is not None]
    out: dict[str, Any] = {
        "assembly_time_s": None if log.assembly_time_s is None else round(log.assembly_time_s, 3),
        "route_start_s": None if log.route_start_s is None else round(log.route_start_s, 3),
        "rms_slot_error_m": rms(straight),
        "max_slot_error_m": round(float(np.concatenate(formed_all).max()), 3) if formed_all else None,
        "rms_slot_error_turns_m": rms(turns),
        "reconfig_time_s": round(max(done), 3) if done else None,
        "reconfigs": [
            {
                "kind": r.kind,
                "t_start_s": round(r.t_start_s, 3),
                "duration_s": None if r.duration_s is None else round(r.duration_s, 3),
                "detail": r.detail,
            }
            for r in log.reconfigs
        ],
        "leaders": [[round(t, 3), uid] for t, uid in log.leaders],
        "relay_switches": {str(k): v for k, v in sorted(log.switches.items())},
        "avoidance_ticks": log.avoidances,
        "samples_straight": int(sum(c.size for c in straight)),
        "samples_turns": int(sum(c.size for c in turns)),
        "notes": list(log.notes),
    }
    if monitor is not None:
        sm = monitor.summary()
        out["min_separation_m"] = sm["min_separation_m"]
        out["separation_threshold_m"] = sm["threshold_m"]
        out["separation_events"] = sm["events"]
    else:
        out["min_separation_m"] = None
    return out


def route_hand_over(autopilots: Mapping[int, Any]) -> Callable[[Any, int, np.ndarray], Any]:
    """A ``hand_over`` for :class:`uavsim.flight.guidance.RouteTracker` routes.

    The new tracker belongs to the new leader's autopilot and flies the old tracker's
    remaining waypoints; on an open route its first leg starts at ``start_enu_m`` (the
    leader's position, at the height of the next waypoint) and ends at the next
    waypoint. A closed route keeps its waypoints and continues on the same leg.
    """
    from uavsim.flight.guidance import RouteTracker

    def hand_over(old: Any, leader: int, start_enu_m: np.ndarray) -> Any:
        wp = np.asarray(old.waypoints, dtype=float)
        k = len(wp)
        nxt = (old.leg_index + 1) % k
        if old.loop:
            tr = RouteTracker(autopilots[leader], wp, old.speeds, loop=True)
            tr.leg_index = old.leg_index
            return tr
        if old.done:
            nxt = k - 1
        rest = wp[nxt:]
        start = np.array([start_enu_m[0], start_enu_m[1], rest[0, 2]])
        if float(np.hypot(*(rest[0, :2] - start[:2]))) < 1.0:  # standing on the waypoint
            rest = rest[1:] if len(rest) > 1 else rest
        pts = np.vstack([start, rest])
        speeds = np.concatenate([[old.speeds[max(nxt - 1, 0)]], old.speeds[nxt : nxt + len(rest)]])
        return RouteTracker(autopilots[leader], pts, speeds[: len(pts)], loop=False)

    return hand_over


def route_next_waypoint(tracker: Any) -> np.ndarray:
    """The waypoint a :class:`uavsim.flight.guidance.RouteTracker` is flying to, ENU [m]."""
    wp = np.asarray(tracker.waypoints, dtype=float)
    return (
        wp[min(tracker.leg_index + 1, len(wp) - 1)]
        if not tracker.loop
        else wp[(tracker.leg_index + 1) % len(wp)]
    )
