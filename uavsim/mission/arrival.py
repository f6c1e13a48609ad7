"""Coordinated time of arrival over each target (eqs. 1-6, :mod:`decision.eta`).

:class:`EtaArrivalCoordinator` fixes ``t_a`` for a target among its live strikers (eq. 6,
or the team-cost minimum), gives each its speed and, when an early striker must wait, a
number of holding orbits; in flight :meth:`EtaArrivalCoordinator.hold_speed` holds the
speed that brings the striker to the release circle at ``t_a`` (remaining route length /
time left, clipped to ``v_min..v_max``), which closes the loop on tracking errors and turn
geometry.

Frames and units: ENU metres, sim seconds (``t_a`` absolute), m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from decision import eta as eta_mod
from decision.errors import DecisionError
from uavsim.core.frames import G0_MPS2
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.planner import forecast_wind_enu, remaining_length_m, remaining_points
from uavsim.mission.spec import MissionSpec
from uavsim.mission.state import MissionContext, Task

#: The ETA coordinator plans within the speed band shrunk by this on each side [m/s].
ETA_SPEED_MARGIN_MPS = 2.0

#: Extra ETA margin [m/s] per declared ``environment.turbulence`` level (the forecast the
#: mission knows, not the flown gusts): turbulence moves the airspeed by a few m/s (light:
#: SD 2-4 m/s on mini_raid's strikers near v_max, throttle saturated a fifth of the time), so a
#: striker planned 2 m/s under v_max has too little authority left and falls behind; about one
#: airspeed SD more keeps the hold off the band's edge. MIL-HDBK-1797's intensities double
#: from light to moderate and triple to severe.
TURBULENCE_ETA_MARGIN_MPS = {"none": 0.0, "light": 2.0, "moderate": 4.0, "severe": 6.0}

#: Time constant [s] of the striker's along-track wind correction (:meth:`EtaArrivalCoordinator.flown_wind`):
#: several correlation times of the MIL-spec turbulence at the operating altitudes
#: (scale length 1750 ft = 533 m, about 13 s at 40 m/s), so the gusts average out and the slow
#: part stays.
FLOWN_WIND_TAU_S = 30.0

#: Largest along-track correction the speed hold accepts [m/s].
FLOWN_WIND_MAX_MPS = 5.0

#: A ground-velocity sample counts only within about 25 deg of the leg's course.
FLOWN_WIND_ON_TRACK_COS = 0.9

#: ETA loiter options: up to this many holding orbits widen a striker's arrival-time set.
MAX_LOITER_ORBITS = 3

#: In wind: a striker whose course is more than this off its way to the next waypoint (the
#: end of a holding orbit, a re-plan behind it) counts the turn back onto it [rad].
TURN_BACK_MIN_RAD = math.radians(30.0)

#: In wind: a striker that would still be this early at the floor of its band (its team's
#: ``t_a`` slipped for a partner behind in the air) flies one holding orbit where it is, if
#: it can still make ``t_a`` after it [s].
EARLY_LOITER_S = 2.0


class EtaArrivalCoordinator:
    """The mission's :class:`~uavsim.mission.interfaces.ArrivalCoordinator`.

    Parameters
    ----------
    ctx : MissionContext
    go_home : callable
        ``go_home(uid, why)``: send a striker that cannot take part home.
    """

    def __init__(self, ctx: MissionContext, go_home: Callable[[int, str], None]):
        self.ctx, self.go_home = ctx, go_home
        #: Total in-flight slip of t_a per (target, wave) [s] (wind only, :meth:`slip`).
        self._slipped: dict[tuple[str, int], float] = {}
        #: Per striker: along-track ground-speed shortfall estimate [m/s] and its time [s].
        self._flown: dict[int, tuple[float, float]] = {}

    def coordinate(self, tid: str) -> None:
        """ETA coordination (eqs. 1-6) among the live strikers of ``tid`` once all have split."""
        ctx, spec = self.ctx, self.ctx.spec
        tgt = ctx.targets[tid]
        strikers = [u for u in tgt.assigned if ctx.alive(u) and not ctx.tasks[u].released]
        if not strikers or any(ctx.tasks[u].phase == "formation" for u in strikers):
            return
        t_now = ctx.t_s
        loop = 2.0 * math.pi * spec.jammer_orbit_radius_m
        margin = self.speed_margin_mps()
        options = []
        for u in strikers:
            task, m = ctx.tasks[u], ctx.member(u)
            assert task.tracker is not None
            rem = max(remaining_length_m(task.tracker, m.state.pos_enu_m) - spec.release_range_m, 1.0)
            high = 0.0
            if task.route is not None and task.route.length_m > 0:
                high = min(task.route.high_threat_length_m * rem / task.route.length_m, rem)
            # the planner's route, and the same route after 1..3 holding orbits here: the
            # alternative routes that let an early striker wait for a late one
            wind = self.forecast_wind(u)
            if wind is None:
                routes = tuple(
                    eta_mod.RouteOption(rem + k * loop, high, label=f"loiter {k}" if k else "direct")
                    for k in range(MAX_LOITER_ORBITS + 1)
                )
            else:  # legs with their courses, so eqs. 1-6 use the ground speed along each
                routes = windy_route_options(
                    task.tracker,
                    m.state.pos_enu_m,
                    spec.release_range_m,
                    high,
                    loop,
                    turn_from=(
                        m.state.course_rad,
                        turn_radius_m(task.tracker, _band(m.state.airspeed_mps, spec)),
                    ),
                )
            # plan inside the speed band by a margin, so the in-flight speed hold has the
            # authority to absorb turn geometry and acceleration time
            options.append(
                eta_mod.EtaUAV(
                    str(u),
                    routes,
                    spec.v_min_mps + margin,
                    spec.v_max_mps - margin,
                    spec.c_fuel,
                    spec.c_low,
                    spec.c_high,
                    return_waypoint=tuple(task.base),
                )
            )
        try:
            plan = eta_mod.coordinate(
                options,
                max(spec.strike_deadline_s - t_now, 1e-3),
                rule=spec.eta_rule,
                wind_enu_mps=self.forecast_wind(strikers[0]),
            )
        except DecisionError as exc:
            ctx.log("eta_failed", f"{tid}: {exc}; strikers go home")
            for u in strikers:
                self.go_home(u, "no feasible arrival")
            return
        tgt.t_a, tgt.eta_rule = t_now + plan.t_a_s, plan.rule
        tgt.wave_t_a[tgt.wave] = tgt.t_a
        ctx.log(
            "eta",
            f"{tid}: t_a = {tgt.t_a:.1f} s ({plan.rule}; "
            + ", ".join(f"UAV {s.uav_id} {s.speed_mps:.1f} m/s" for s in plan.schedules)
            + ")",
            None,
            {
                "target": tid,
                "t_a_s": tgt.t_a,
                "t_amin_s": {k: t_now + v for k, v in plan.t_amin_s.items()},
                "total_cost": plan.total_cost,
            },
        )
        tgt.coordinations += 1
        for s in plan.schedules:
            task = ctx.tasks[int(s.uav_id)]
            m = ctx.member(task.uid)
            assert task.tracker is not None
            task.t_a = tgt.t_a
            task.coordination = tgt.coordinations
            task.phase = "ingress"
            task.tracker.speed_override_mps = s.speed_mps
            task.loiter_until = None
            if s.route_index > 0:  # hold here for the chosen number of orbits first
                orbits_s = orbit_time_s(loop, s.route_index, s.speed_mps, self.forecast_wind(task.uid))
                task.loiter_until = t_now + orbits_s
                self._hold_here(task, m.state.pos_enu_m, m.state.course_rad)
                ctx.log(
                    "loiter",
                    f"UAV {task.uid} holds {s.route_index} orbit(s) before its run-in on {tid}",
                    task.uid,
                    {"orbits": s.route_index, "until_s": task.loiter_until},
                )
        for d in plan.dropouts:
            u = int(d.uav_id)
            ctx.log("dropout", f"UAV {u} drops out of the strike on {tid}: {d.reason}", u)
            if u in tgt.assigned:
                tgt.assigned.remove(u)
            task = ctx.tasks[u]
            task.role, task.target = "reserve", None
            self.go_home(u, "ETA dropout")

    def speed_margin_mps(self) -> float:
        """How far inside ``v_min..v_max`` the ETA plans [m/s]: :data:`ETA_SPEED_MARGIN_MPS`,
        plus :data:`TURBULENCE_ETA_MARGIN_MPS` for the scenario's declared turbulence, at most
        what leaves a 1 m/s band.

        Returns
        -------
        float
            Margin on each side of the band [m/s].
        """
        wind = self.ctx.fleet.wind
        if wind is None:
            return ETA_SPEED_MARGIN_MPS
        spec = self.ctx.spec
        level = getattr(getattr(wind, "spec", None), "turbulence", "none")
        extra = TURBULENCE_ETA_MARGIN_MPS.get(str(level), 0.0)
        cap = max(0.5 * (spec.v_max_mps - spec.v_min_mps) - 0.5, ETA_SPEED_MARGIN_MPS)
        return min(ETA_SPEED_MARGIN_MPS + extra, cap)

    def hold_speed(self, task: Task, tracker: RouteTracker, pos_enu_m: np.ndarray, t_s: float) -> None:
        """Speed to the release circle at ``t_a``: remaining length / time left, in the band.

        In wind: the one airspeed that flies the legs left in the time left at the ground
        speed along each (:func:`decision.eta.airspeed_for_time`, the forecast corrected by
        :meth:`flown_wind`); a striker that would need more than ``v_max`` less the turbulence
        reserve slips its team's ``t_a`` (:meth:`slip`).

        Parameters
        ----------
        task : Task
            The striker's task (``t_a`` [s]).
        tracker : RouteTracker
            Its route; ``speed_override_mps`` is set [m/s].
        pos_enu_m : ndarray (3,)
            Its position, ENU [m].
        t_s : float
            Sim time [s].
        """
        if task.t_a is None:
            return
        spec = self.ctx.spec
        rem = remaining_length_m(tracker, pos_enu_m) - spec.release_range_m
        left = task.t_a - t_s
        v = spec.v_max_mps if left <= 0.5 else rem / left
        wind = self.forecast_wind(task.uid)
        if wind is not None and left > 0.5:
            # one airspeed for the rest of the run, from the ground speed along each leg left
            # (as the ETA planned it): holding the time on the current leg's ground speed alone
            # would fly fast into a headwind leg and slow on the tailwind one after, and run
            # into the band's limits
            st = self.ctx.member(task.uid).state
            lengths, courses = remaining_legs(
                tracker,
                pos_enu_m,
                spec.release_range_m,
                turn_from=(st.course_rad, turn_radius_m(tracker, _band(st.airspeed_mps, spec))),
            )
            r = eta_mod.RouteOption(float(sum(lengths)), 0.0, tuple(lengths), leg_course_rad=tuple(courses))
            wind = self.flown_wind(task.uid, courses[0], wind, t_s)
            # a striker that would need more than v_max less the turbulence reserve has fallen
            # behind (the air is not the forecast): the team's t_a slips so that it needs just
            # that, and the others, well inside the band, slow to meet it together
            v_top = spec.v_max_mps - (self.speed_margin_mps() - ETA_SPEED_MARGIN_MPS)
            late = eta_mod.travel_time_s(r, v_top, wind) - left
            if late > 0.0 and math.isfinite(late):
                self.slip(task, late)
                left += late
            elif self._loiter_if_early(task, r, left, v_top, wind, pos_enu_m, t_s):
                return
            v = eta_mod.airspeed_for_time(r, left, spec.v_min_mps, spec.v_max_mps, wind)
        tracker.speed_override_mps = min(max(v, spec.v_min_mps), spec.v_max_mps)

    def _loiter_if_early(
        self,
        task: Task,
        r: eta_mod.RouteOption,
        left_s: float,
        v_top_mps: float,
        wind: tuple[float, float],
        pos_enu_m: np.ndarray,
        t_s: float,
    ) -> bool:
        """A striker early even at ``v_min`` flies one holding orbit, if ``t_a`` stays in reach.

        The speed hold cannot wait below the band's floor: after a partner slipped the team's
        ``t_a`` by 12.6 s, a striker already near the floor downwind arrived 15 s early and
        alone (paper scenario 1, 10 m/s from 50 deg). When the legs left ``r`` take more than
        :data:`EARLY_LOITER_S` less than the time left ``left_s`` [s] at ``v_min``, and one orbit
        at ``v_min`` plus the legs at ``v_top_mps`` [m/s] still fit in it, the striker orbits
        here (on its layer, as the ETA's loiter options do) and the speed hold takes over
        again after it. Returns whether it does.
        """
        spec = self.ctx.spec
        early = left_s - eta_mod.travel_time_s(r, spec.v_min_mps, wind)
        if not (early > EARLY_LOITER_S and math.isfinite(early)):
            return False
        t_orbit = orbit_time_s(2.0 * math.pi * spec.jammer_orbit_radius_m, 1, spec.v_min_mps, wind)
        if not eta_mod.travel_time_s(r, v_top_mps, wind) + t_orbit <= left_s:
            return False  # too close: it arrives early (nothing in reach can wait for the team)
        assert task.tracker is not None
        task.loiter_until = t_s + t_orbit
        task.tracker.speed_override_mps = spec.v_min_mps
        self._hold_here(task, pos_enu_m, self.ctx.member(task.uid).state.course_rad)
        self.ctx.log(
            "loiter",
            f"UAV {task.uid} holds 1 orbit: {early:.1f} s early for {task.target} at its band's floor",
            task.uid,
            {"orbits": 1, "until_s": task.loiter_until, "early_s": early},
        )
        return True

    def _hold_here(self, task: Task, pos_enu_m: np.ndarray, course_rad: float) -> None:
        """Put ``task``'s holding orbit where its UAV is: the centre one orbit radius to the left
        of its course [rad] from ``pos_enu_m`` [m], on its layer, so it starts on the circle."""
        spec = self.ctx.spec
        left = np.array([-math.sin(course_rad), math.cos(course_rad)])
        task.hold_point = np.array(
            [*(pos_enu_m[:2] + spec.jammer_orbit_radius_m * left), self.ctx.layer_alt[task.uid]]
        )

    def flown_wind(
        self, uid: int, course_rad: float, forecast: tuple[float, float], t_s: float
    ) -> tuple[float, float]:
        """The forecast corrected by what the striker itself measures along its track.

        The turbulence's slow part is not in the forecast and can cost a striker a couple of
        m/s of ground speed for minutes; the speed hold needs to know it to keep the team
        together. The UAV's own ground velocity (GPS) along the track, against the ground
        speed the forecast gives at its airspeed, is low-passed (:data:`FLOWN_WIND_TAU_S`,
        clipped to :data:`FLOWN_WIND_MAX_MPS`) into an along-track wind correction; samples
        off the track (turning onto a leg) are skipped. Plans (eqs. 1-6) keep the forecast.

        Parameters
        ----------
        uid : int
            The striker.
        course_rad : float
            Course of its current leg [rad, ENU from east, CCW].
        forecast : (east, north)
            The forecast wind [m/s].
        t_s : float
            Sim time [s].

        Returns
        -------
        (east, north)
            Wind for the speed hold [m/s].
        """
        st = self.ctx.member(uid).state
        c, s_ = math.cos(course_rad), math.sin(course_rad)
        ve, vn = float(st.vel_enu_mps[0]), float(st.vel_enu_mps[1])
        gs = math.hypot(ve, vn)
        est, t_prev = self._flown.get(uid, (0.0, t_s))
        if gs > 1.0 and (ve * c + vn * s_) > gs * FLOWN_WIND_ON_TRACK_COS:
            err = eta_mod.ground_speed_mps(float(st.airspeed_mps), course_rad, forecast) - (ve * c + vn * s_)
            a = min(max(t_s - t_prev, 0.0) / FLOWN_WIND_TAU_S, 1.0)
            est = min(max(est + a * (err - est), -FLOWN_WIND_MAX_MPS), FLOWN_WIND_MAX_MPS)
        self._flown[uid] = (est, t_s)
        return (forecast[0] - est * c, forecast[1] - est * s_)

    def slip(self, task: Task, late_s: float) -> None:
        """Move the coordinated ``t_a`` of ``task``'s target (its current wave) ``late_s`` later
        for every striker still running in on it; logged when the slip first passes each second.

        Parameters
        ----------
        task : Task
            The striker that has fallen behind.
        late_s : float
            By how much [s] (> 0).
        """
        ctx = self.ctx
        assert task.target is not None and task.t_a is not None
        tgt = ctx.targets[task.target]
        new = task.t_a + late_s
        for u in tgt.assigned:
            other = ctx.tasks[u]
            if other.t_a is not None and other.wave == task.wave and not other.released:
                other.t_a = max(other.t_a, new)
        if tgt.wave == task.wave:
            tgt.t_a = max(tgt.t_a or new, new)
        first = tgt.wave_t_a.get(task.wave, new)
        tgt.wave_t_a[task.wave] = max(first, new)
        before = self._slipped.get((task.target, task.wave), 0.0)
        total = before + late_s
        self._slipped[(task.target, task.wave)] = total
        if math.floor(total) > math.floor(before):
            ctx.log(
                "eta_slip",
                f"{task.target}: t_a slips to {new:.1f} s (UAV {task.uid} behind in the air; {total:.1f} s so far)",
                task.uid,
                {"target": task.target, "t_a_s": new, "slip_s": total},
            )

    def forecast_wind(self, uid: int) -> tuple[float, float] | None:
        """The mission's forecast wind at ``uid``'s layer (the scenario's mean wind, not the
        turbulence truth), ENU [m/s]; None in still air (:func:`~uavsim.mission.planner.forecast_wind_enu`).

        Parameters
        ----------
        uid : int
            The UAV.

        Returns
        -------
        (east, north) [m/s] or None
        """
        return forecast_wind_enu(self.ctx, uid)


def windy_route_options(
    tracker: RouteTracker,
    pos_enu_m: np.ndarray,
    release_m: float,
    high_m: float,
    loop_m: float,
    turn_from: tuple[float, float] | None = None,
) -> tuple[eta_mod.RouteOption, ...]:
    """The ETA route options of :meth:`EtaArrivalCoordinator.coordinate` with leg courses (for wind).

    Parameters
    ----------
    tracker : RouteTracker
        The striker's route.
    pos_enu_m : ndarray (3,)
        Its position, ENU [m].
    release_m : float
        Release range: the run ends this far before the target [m].
    high_m : float
        Length in the high-threat area, L_h (eq. 2) [m].
    loop_m : float
        Length of one holding orbit [m].
    turn_from : (course [rad], turn radius [m]), optional
        The striker's course and turn radius: the turn back onto the route is counted
        (:func:`remaining_legs`).

    Returns
    -------
    tuple of RouteOption
        The direct route and the same after 1..MAX_LOITER_ORBITS orbits.
    """
    lengths, courses = remaining_legs(tracker, pos_enu_m, release_m, turn_from=turn_from)
    rem = float(sum(lengths))
    high = min(high_m, rem)
    out = []
    for k in range(MAX_LOITER_ORBITS + 1):
        legs = tuple(lengths) + ((k * loop_m,) if k else ())
        crs = tuple(courses) + ((math.nan,) if k else ())
        out.append(
            eta_mod.RouteOption(sum(legs), high, legs, f"loiter {k}" if k else "direct", leg_course_rad=crs)
        )
    return tuple(out)


def orbit_time_s(loop_m: float, orbits: int, v_mps: float, wind: tuple[float, float] | None) -> float:
    """Time [s] of ``orbits`` holding orbits of ``loop_m`` [m] each at airspeed ``v_mps`` [m/s]:
    length / speed in still air, the ground-fixed circle's time in the wind (east, north) [m/s].

    Parameters
    ----------
    loop_m : float
        Length of one orbit [m].
    orbits : int
        How many.
    v_mps : float
        Airspeed [m/s].
    wind : (east, north) or None
        Wind [m/s]; None in still air.

    Returns
    -------
    float
    """
    if wind is None:
        return orbits * loop_m / v_mps
    orbit = eta_mod.RouteOption(orbits * loop_m, 0.0, (orbits * loop_m,), leg_course_rad=(math.nan,))
    return eta_mod.travel_time_s(orbit, v_mps, wind)


def _band(v_mps: float, spec: MissionSpec) -> float:
    """``v_mps`` clipped to the strikers' speed band ``spec.v_min_mps..v_max_mps`` [m/s]."""
    return min(max(float(v_mps), spec.v_min_mps), spec.v_max_mps)


def turn_radius_m(tracker: RouteTracker, v_mps: float) -> float:
    """Radius [m] of the route tracker's turns at ``v_mps`` [m/s]: ``V^2 / (g tan(bank))`` at its
    autopilot's turn bank (28 deg when the autopilot does not say)."""
    bank = float(getattr(getattr(tracker.autopilot, "gains", None), "turn_bank_rad", math.radians(28.0)))
    return v_mps * v_mps / (G0_MPS2 * math.tan(bank))


def turn_back_m(course_rad: float, leg_course_rad: float, radius_m: float) -> float:
    """Path lost turning from ``course_rad`` onto a leg of course ``leg_course_rad`` [rad] at
    radius ``radius_m`` [m]: the arc ``R dchi`` less its progress along the leg ``R sin dchi``
    (dchi the heading change, at most pi) [m]; 0 below :data:`TURN_BACK_MIN_RAD`.

    Parameters
    ----------
    course_rad, leg_course_rad : float
        The aircraft's and the leg's ground course [rad, ENU from east, CCW].
    radius_m : float
        Turn radius [m].

    Returns
    -------
    float
        Extra path [m] (>= 0).
    """
    dchi = abs(math.remainder(course_rad - leg_course_rad, 2.0 * math.pi))
    if dchi <= TURN_BACK_MIN_RAD:
        return 0.0
    return radius_m * (dchi - math.sin(dchi))


def remaining_legs(
    tracker: RouteTracker,
    pos_enu_m: np.ndarray,
    release_m: float,
    turn_from: tuple[float, float] | None = None,
) -> tuple[list[float], list[float]]:
    """Lengths [m] and ground courses [rad, ENU from east, CCW] of the legs left to the
    release circle: the rest of the route from ``pos``, its last legs shortened by the
    release range (at least 1 m is left).

    With ``turn_from`` (the aircraft's course [rad] and turn radius [m]), an aircraft heading
    well off its way to the next waypoint first flies the turn back onto it
    (:func:`turn_back_m`), a leg of no fixed course (ground speed averaged over headings): out
    of a holding orbit the wrong way round, a striker lost 15 s turning back, fell behind
    its partner and slipped the team's ``t_a`` (paper scenario 1, 10 m/s from 50 deg).

    Parameters
    ----------
    tracker : RouteTracker
        The striker's route.
    pos_enu_m : ndarray (3,)
        Its position, ENU [m].
    release_m : float
        Release range [m].
    turn_from : (course [rad], turn radius [m]), optional
        Count the turn back onto the route (above).

    Returns
    -------
    lengths, courses : list of float
    """
    pts = remaining_points(tracker, pos_enu_m)
    d = np.diff(pts[:, :2], axis=0)
    lengths = [float(x) for x in np.hypot(d[:, 0], d[:, 1])]
    courses = [math.atan2(float(y), float(x)) for x, y in d]
    if turn_from is not None and lengths and not tracker.in_turn:
        extra = turn_back_m(turn_from[0], courses[0], turn_from[1])
        if extra > 0.0:
            lengths.insert(0, extra)
            courses.insert(0, math.nan)
    cut = release_m  # the run ends at the release range: shorten the last legs by it
    while cut > 0.0 and lengths:
        if lengths[-1] > cut + 1.0:
            lengths[-1] -= cut
            cut = 0.0
        elif len(lengths) > 1:
            cut -= lengths.pop()
            courses.pop()
        else:
            lengths[-1], cut = 1.0, 0.0
    return lengths, courses
