"""Outer guidance loops: the paper's classical PIDs, shared by route tracking and formation.

Loop structure (one :class:`Autopilot` per UAV, run at the guidance rate, 10-50 Hz):

* lateral: cross-track error -> course command (straight-line vector field), course error ->
  turn-rate command -> bank command ``phi_c = atan(V omega / g)`` -> roll-rate command by a
  bank-angle PI loop;
* longitudinal: altitude error -> climb-rate command -> flight-path command, flight-path error
  -> normal-overload command with the turn compensation ``nz = cos(gamma) / cos(phi)`` and an
  altitude integrator;
* speed: airspeed error -> throttle increment added to the trim throttle (PI with anti-windup)
  plus climb-power and acceleration feed-forwards; in moving air (:data:`AIR_MASS_GAINS`, on
  with an ``[environment]`` section) also a TECS-like coupling: airspeed error into the
  flight-path command, and throttle terms on the airspeed rate and the sensed vertical wind.

The altitude and airspeed commands are first shaped into references the airframe can follow
(rate limits on climb and acceleration; their rates are the feed-forwards), and the bank and
nz limits shrink near the stall (``nz <= margin (V_eas / V_stall)^2``, bank <= acos(1 / nz)).

:class:`RouteTracker` flies a waypoint route with fillet turns (a circular arc of the turn
radius tangent to both legs, entered a lead distance ``R tan(dchi / 2)`` before the corner) so
90-degree turns roll out on the next leg instead of overshooting it. Formation wingmen call
:meth:`Autopilot.track_line` on their induced guidance route: the same loops, no second autopilot.

Frames: local ENU [m], paper heading/course convention (0 = east, CCW +) [rad], SI units.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from math import asin as _asin
from math import atan as _atan
from math import cos as _cos
from math import isfinite as _isfinite
from math import sin as _sin
from math import sqrt as _sqrt
from typing import Any

import numpy as np

from uavsim.core.frames import G0_MPS2
from uavsim.core.state import Commands, UAVState
from uavsim.flight.schedule import GainSchedule, qbar_psf

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
_TWO_OVER_PI = 2.0 / math.pi
_MIN_BANK_RAD = math.radians(5.0)

#: Speed-loop couplings used in moving air (:class:`uavsim.flight.fleet.Fleet` applies them to
#: every autopilot when the scenario has an ``[environment]`` section; they are zero in the
#: defaults so still-air runs stay bit-identical). Chosen on route_demo in 10 m/s wind and light
#: MIL-F-8785C turbulence (worst airspeed RMS 2.9 -> 1.9 m/s, altitude RMS 0.4 -> 1.9 m over 8
#: wind directions); see ``aircraft/README.md`` "Speed hold in moving air".
AIR_MASS_GAINS: dict[str, float] = {
    "k_speed_gamma_per_mps": 0.01,  # 0.57 deg of flight path per m/s (0.02: 1.6 m/s but 4.4 m)
    "k_updraft_throttle_per_mps": 0.07,  # ~ m g / (V dT/dthrottle) at 40 m/s, 2000 m
    "k_vdot_throttle_per_mps2": 0.3,
}


@dataclass
class GuidanceGains:
    """Outer-loop gains and limits of one airframe type.

    Defaults come from the ``[guidance]`` table of ``aircraft/<type>/gains.toml`` (see
    :meth:`from_mapping`); limits from its ``[meta]`` table.

    Attributes
    ----------
    k_xtrack_per_m : float
        Straight-line vector field gain: course offset ``chi_inf * 2/pi * atan(k e)`` [1/m].
    chi_inf_rad : float
        Largest approach angle to a line far away [rad].
    k_orbit : float
        Orbit (fillet arc) vector field gain on the relative radius error [-].
    k_course_per_s : float
        Turn-rate command per course error [1/s].
    k_bank_per_s, ki_bank_per_s2 : float
        Bank-angle PI loop -> roll-rate command [1/s], [1/s^2].
    roll_rate_max_rps : float
        Roll-rate command limit [rad/s].
    k_alt_per_s : float
        Climb-rate command per altitude error [1/s].
    ki_alt_g_per_m_s : float
        Altitude integrator into nz [g / (m s)].
    alt_int_max_g : float
        Altitude integrator clip [g].
    k_gamma_per_s : float
        Flight-path loop gain: ``dnz = (V / g) k_gamma (gamma_c - gamma)`` [1/s].
    climb_rate_max_mps : float
        Climb / sink rate command limit [m/s].
    climb_ref_fraction : float
        The altitude reference moves at most at this fraction of ``climb_rate_max_mps`` (the
        rest of the climb-rate authority corrects errors) [-].
    accel_ref_mps2 : float
        The airspeed reference moves at most this fast [m/s^2].
    kp_speed_per_mps, ki_speed_per_m : float
        Speed PI -> throttle increment [1/(m/s)], [1/m].
    speed_int_max : float
        Clip of the speed integrator (throttle units).
    k_climb_throttle_per_mps : float
        Throttle feed-forward per commanded climb rate [1/(m/s)].
    k_accel_throttle_per_mps2 : float
        Throttle feed-forward per rate of the shaped airspeed reference [1/(m/s^2)].
    max_bank_rad : float
        Bank command limit [rad].
    turn_bank_rad : float
        Bank used to size fillet turns (below ``max_bank_rad`` to leave control margin) [rad].
    nz_min_g, nz_max_g : float
        Normal-overload command limits [g].
    settle_time_s : float
        Time after rolling out of a fillet before the leg counts as straight again [s].
    stall_speed_eas_mps : float
        1-g stall speed, equivalent airspeed [m/s]; 0 disables the manoeuvre limit below.
    stall_nz_margin : float
        Usable fraction of the load factor available before the stall,
        ``(V_eas / V_stall)^2``; nz commands and the bank limit (``acos(1 / nz)``) are capped
        by it, so slow flight never turns or pulls into a stall [-].
    alpha_protect_rad : float
        Angle of attack above which the nz command is cut below the measured nz [rad]
        (a second line of stall protection: the speed-based cap above uses the 1-g stall
        speed, which power, mass and dynamics move; alpha is what actually stalls).
    k_alpha_protect_g_per_rad : float
        nz cut per radian of alpha above ``alpha_protect_rad`` [g/rad].
    min_speed_stall_factor : float
        Airspeed commands are floored at this multiple of the 1-g stall speed (as true
        airspeed at the current altitude) [-]; 0 disables the floor.
    k_speed_gamma_per_mps : float
        Flight-path command per airspeed excess over the reference: too fast
        climbs, too slow dives, trading height for speed as a TECS energy-distribution loop
        does (the throttle alone is too slow and saturates against MIL-spec gusts) [rad s/m].
    k_updraft_throttle_per_mps : float
        Throttle decrement per m/s of sensed vertical wind (inertial climb rate minus the
        air-relative one, ``V sin(gamma_air)`` from attitude, alpha and beta): holding height
        in an updraft is a descent through the air, which feeds the airspeed [1/(m/s)].
    k_vdot_throttle_per_mps2 : float
        Throttle decrement per m/s^2 of filtered airspeed rate (kinetic-energy-rate damping,
        the TECS throttle path's rate term) [s^2/m].
    air_filter_tau_s : float
        Time constant of the first-order filters on the airspeed rate and the vertical wind [s].
    """

    k_xtrack_per_m: float = 0.012
    chi_inf_rad: float = math.radians(60.0)
    k_orbit: float = 2.0
    k_course_per_s: float = 0.5
    k_bank_per_s: float = 3.0
    ki_bank_per_s2: float = 0.3
    roll_rate_max_rps: float = 0.8
    k_alt_per_s: float = 0.25
    ki_alt_g_per_m_s: float = 0.004
    alt_int_max_g: float = 0.15
    k_gamma_per_s: float = 1.5
    climb_rate_max_mps: float = 3.0
    climb_ref_fraction: float = 0.7
    accel_ref_mps2: float = 0.4
    kp_speed_per_mps: float = 0.15
    ki_speed_per_m: float = 0.05
    speed_int_max: float = 0.4
    k_climb_throttle_per_mps: float = 0.05
    k_accel_throttle_per_mps2: float = 0.2
    max_bank_rad: float = math.radians(35.0)
    turn_bank_rad: float = math.radians(28.0)
    nz_min_g: float = 0.0
    nz_max_g: float = 2.5
    settle_time_s: float = 5.0
    stall_speed_eas_mps: float = 0.0
    stall_nz_margin: float = 0.85
    alpha_protect_rad: float = math.radians(11.0)
    k_alpha_protect_g_per_rad: float = 10.0
    min_speed_stall_factor: float = 1.2
    k_speed_gamma_per_mps: float = 0.0
    k_updraft_throttle_per_mps: float = 0.0
    k_vdot_throttle_per_mps2: float = 0.0
    air_filter_tau_s: float = 0.5

    @classmethod
    def from_mapping(cls, guidance: Mapping[str, Any] | None = None, meta: Any = None) -> GuidanceGains:
        """Build from a ``[guidance]`` table (keys = field names) and optional airframe metadata.

        Parameters
        ----------
        guidance : mapping, optional
            Field overrides.
        meta : object, optional
            Anything with ``max_bank_rad``, ``nz_min_g``, ``nz_max_g``, ``stall_speed_eas_mps``
            (e.g. :class:`uavsim.flight.airframe.AirframeMeta`); sets the limits.

        Raises
        ------
        ValueError
            On an unknown key or a non-positive gain where one is required.
        """
        names = {f.name for f in fields(cls)}
        kwargs: dict[str, float] = {}
        if meta is not None:
            kwargs.update(
                max_bank_rad=float(meta.max_bank_rad),
                nz_min_g=float(meta.nz_min_g),
                nz_max_g=float(meta.nz_max_g),
                stall_speed_eas_mps=float(meta.stall_speed_eas_mps),
            )
        for key, value in (guidance or {}).items():
            if key not in names:
                raise ValueError(f"unknown guidance gain {key!r}; known: {sorted(names)}")
            kwargs[key] = float(value)
        gains = cls(**kwargs)
        gains.validate()
        return gains

    def validate(self) -> None:
        """Raise ValueError if a limit or gain is out of its meaningful range."""
        if not (0.0 < self.turn_bank_rad <= self.max_bank_rad < math.radians(80.0)):
            raise ValueError("need 0 < turn_bank_rad <= max_bank_rad < 80 deg")
        if not (self.nz_min_g < 1.0 < self.nz_max_g):
            raise ValueError("need nz_min_g < 1 < nz_max_g")
        for name in (
            "k_xtrack_per_m",
            "k_course_per_s",
            "k_bank_per_s",
            "roll_rate_max_rps",
            "k_alt_per_s",
            "k_gamma_per_s",
            "climb_rate_max_mps",
            "kp_speed_per_mps",
            "accel_ref_mps2",
        ):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"guidance gain {name} must be positive")
        if not (0.0 < self.chi_inf_rad <= math.pi / 2):
            raise ValueError("chi_inf_rad must be in (0, pi/2]")
        if not (0.0 < self.climb_ref_fraction <= 1.0):
            raise ValueError("climb_ref_fraction must be in (0, 1]")
        if self.stall_speed_eas_mps < 0.0 or not (0.0 < self.stall_nz_margin <= 1.0):
            raise ValueError("need stall_speed_eas_mps >= 0 and 0 < stall_nz_margin <= 1")
        for name in ("k_speed_gamma_per_mps", "k_updraft_throttle_per_mps", "k_vdot_throttle_per_mps2"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"guidance gain {name} must be >= 0")
        if self.air_filter_tau_s <= 0.0:
            raise ValueError("air_filter_tau_s must be positive")


class Autopilot:
    """Outer loops of one UAV; keeps the PI integrator states.

    Parameters
    ----------
    gains : GuidanceGains
    trim_throttle : float
        Throttle at the trim point [0, 1]; the speed loop adds its increment to it.
    trim_nz_g : float
        Body-axis load factor measured in trimmed level flight [g] (JSBSim's ``Nz`` is a little
        below 1 at non-zero alpha); the nz command is offset by ``trim_nz_g - 1``.
    schedule : GainSchedule, optional
        Gain schedule (issue 18): every tick, the ``schedule.guidance`` gains are interpolated
        at the ISA dynamic pressure of the measured true airspeed and altitude and replace
        those of ``gains``.

    Attributes
    ----------
    gains : GuidanceGains
        May be replaced in flight (integrators are kept). A :class:`RouteTracker` sizes its
        fillets when its route is set, so call ``set_route`` after changing ``turn_bank_rad``.
    h_ref_m, v_ref_mps : float
        Shaped altitude [m] and airspeed [m/s] references actually flown: they follow the
        commands at most at ``climb_ref_fraction * climb_rate_max_mps`` and
        ``accel_ref_mps2``. NaN before the first call.
    last_course_cmd_rad, last_bank_cmd_rad : float
        Course command [rad, paper convention] and bank command [rad, right wing down +] of
        the last call.
    """

    def __init__(
        self,
        gains: GuidanceGains,
        trim_throttle: float,
        trim_nz_g: float = 1.0,
        schedule: GainSchedule | None = None,
    ) -> None:
        if not (0.0 <= trim_throttle <= 1.0):
            raise ValueError(f"trim_throttle must be in [0, 1], got {trim_throttle}")
        if not (0.8 <= trim_nz_g <= 1.2):
            raise ValueError(f"trim_nz_g must be close to 1, got {trim_nz_g}")
        self.nz_offset_g = float(trim_nz_g) - 1.0
        names = {f.name for f in fields(GuidanceGains)}
        if schedule is not None and not set(schedule.guidance) <= names:
            raise ValueError(f"schedule has unknown guidance gains {sorted(set(schedule.guidance) - names)}")
        self._schedule = schedule
        self.gains = gains
        self.trim_throttle = float(trim_throttle)
        self.reset()

    @property
    def gains(self) -> GuidanceGains:
        """The outer-loop gains; assigning new gains validates them."""
        return self._gains

    @gains.setter
    def gains(self, gains: GuidanceGains) -> None:
        gains.validate()
        self._gains = gains
        # The scheduled gains are written into this copy each tick (no allocation per tick).
        self._sched_gains = replace(gains) if self._schedule is not None else gains
        # Bank beyond the limit (transients) must not blow up the 1/cos(phi) compensation.
        self._cos_phi_floor = math.cos(gains.max_bank_rad + math.radians(10.0))

    @classmethod
    def for_airframe(cls, airframe: Any) -> Autopilot:
        """Autopilot with the airframe type's gains file and its current trim (throttle, nz)."""
        cfg = airframe.config
        return cls(
            GuidanceGains.from_mapping(cfg.guidance, cfg.meta),
            airframe.trim_throttle,
            airframe.trim_nz_g,
            schedule=cfg.active_schedule,
        )

    def scheduled_gains(self, qbar: float) -> GuidanceGains:
        """The gains flown at dynamic pressure ``qbar`` [lbf/ft^2] (the constants without a schedule).

        The returned object is reused by the next call; copy it to keep it.
        """
        sched = self._schedule
        if sched is None:
            return self._gains
        i, w = sched.segment(qbar)
        g = self._sched_gains
        for name, v in sched.guidance.items():
            setattr(g, name, (1.0 - w) * v[i] + w * v[i + 1])
        return g

    def reset(self) -> None:
        """Zero the integrators and forget the shaped references (e.g. after a re-trim)."""
        self._i_bank = 0.0
        self._i_alt = 0.0
        self._i_speed = 0.0
        self._v_prev = math.nan
        self._vdot_f = 0.0
        self._wg_f = 0.0
        self.last_course_cmd_rad = 0.0
        self.last_bank_cmd_rad = 0.0
        self.h_ref_m = math.nan
        self.v_ref_mps = math.nan

    def manoeuvre_limits(self, v_tas_mps: float, alt_msl_m: float) -> tuple[float, float]:
        """Largest nz command [g] and bank [rad] at a true airspeed and altitude.

        ``nz_max = min(nz_max_g, margin (V_eas / V_stall)^2)`` (ISA density for the EAS) and
        ``bank_max = min(max_bank_rad, acos(1 / nz_max))``, at least 5 deg.
        """
        t = 1.0 - 2.25577e-5 * (alt_msl_m if alt_msl_m > 0.0 else 0.0)
        return self._limits(v_tas_mps, t**4.2559 if t > 0.05 else 0.0)

    def _limits(self, v_tas_mps: float, sigma: float) -> tuple[float, float]:
        """:meth:`manoeuvre_limits` for a given ISA density ratio ``sigma`` (0 above ~42 km)."""
        g = self._gains
        nz_hi, bank = g.nz_max_g, g.max_bank_rad
        if g.stall_speed_eas_mps > 0.0:
            nz_avail = g.stall_nz_margin * v_tas_mps * v_tas_mps * sigma / (g.stall_speed_eas_mps**2)
            if nz_avail < nz_hi:
                nz_hi = nz_avail if nz_avail > 1.0 else 1.0
                b = math.acos(1.0 / nz_hi) if nz_avail > 1.0 else 0.0
                b = b if b > _MIN_BANK_RAD else _MIN_BANK_RAD
                bank = b if b < bank else bank
        return nz_hi, bank

    # ------------------------------------------------------------------ primitives
    def track_line(
        self, state: UAVState, a_enu_m, b_enu_m, h_cmd_m: float, v_cmd_mps: float, dt_s: float
    ) -> Commands:
        """Commands to fly along the infinite line through ``a`` and ``b`` (direction a -> b).

        Parameters
        ----------
        state : UAVState
        a_enu_m, b_enu_m : array_like, shape (2,) or (3,)
            Two points of the line in ENU [m] (only east/north are used).
        h_cmd_m : float
            Altitude command, ENU up [m].
        v_cmd_mps : float
            True airspeed command [m/s].
        dt_s : float
            Guidance period [s].

        Raises
        ------
        ValueError
            If a and b coincide horizontally.
        """
        chi_path, e_left = line_geometry(state.pos_enu_m, a_enu_m, b_enu_m)
        return self._track_line_geom(state, chi_path, e_left, h_cmd_m, v_cmd_mps, dt_s)

    def _track_line_geom(
        self, state: UAVState, chi_path: float, e_left: float, h_cmd_m: float, v_cmd_mps: float, dt_s: float
    ) -> Commands:
        # Straight-line vector field (Nelson et al. 2007): approach angle grows with the
        # cross-track error up to chi_inf, so the course converges without overshoot.
        g = self._gains
        chi_c = chi_path - g.chi_inf_rad * _TWO_OVER_PI * _atan(g.k_xtrack_per_m * e_left)
        return self._fly(state, chi_c, 0.0, h_cmd_m, v_cmd_mps, dt_s)

    def track_orbit(
        self,
        state: UAVState,
        center_enu_m,
        radius_m: float,
        ccw: bool,
        h_cmd_m: float,
        v_cmd_mps: float,
        dt_s: float,
    ) -> Commands:
        """Commands to fly a circle (used for fillet turns and loiter).

        Parameters
        ----------
        center_enu_m : array_like, shape (2,) or (3,)
            Circle centre, ENU [m].
        radius_m : float
            Radius [m] (> 0).
        ccw : bool
            True for a counter-clockwise (left) circle seen from above.
        """
        if radius_m <= 0.0:
            raise ValueError(f"orbit radius must be positive, got {radius_m}")
        lam = 1.0 if ccw else -1.0
        pos = state.pos_enu_m
        dx = float(pos[0]) - float(center_enu_m[0])
        dy = float(pos[1]) - float(center_enu_m[1])
        d = math.hypot(dx, dy)
        g = self.gains
        chi_c = math.atan2(dy, dx) + lam * (_HALF_PI + math.atan(g.k_orbit * (d - radius_m) / radius_m))
        v = state.groundspeed_mps if state.groundspeed_mps > 1.0 else 1.0
        return self._fly(state, chi_c, lam * v / radius_m, h_cmd_m, v_cmd_mps, dt_s)

    def hold(
        self, state: UAVState, course_rad: float, h_cmd_m: float, v_cmd_mps: float, dt_s: float
    ) -> Commands:
        """Commands to hold a course [rad, paper convention], altitude [m] and airspeed [m/s]."""
        return self._fly(state, course_rad, 0.0, h_cmd_m, v_cmd_mps, dt_s)

    # ------------------------------------------------------------------ loops
    def _fly(
        self, s: UAVState, chi_c: float, turn_rate_ff: float, h_cmd_m: float, v_cmd_mps: float, dt_s: float
    ) -> Commands:
        # Runs per UAV per guidance tick: the state and gains are read into locals once, and
        # every expression keeps the operation order of the loop equations (bit-identical).
        if not dt_s > 0.0:
            raise ValueError(f"guidance dt_s must be positive, got {dt_s}")
        if not (_isfinite(h_cmd_m) and _isfinite(v_cmd_mps) and v_cmd_mps > 0.0):
            raise ValueError(f"bad altitude / speed command {h_cmd_m}, {v_cmd_mps}")
        g = self._gains
        v_tas = s.airspeed_mps
        h = float(s.pos_enu_m[2])
        # ISA density ratio, computed once for the speed floor and the manoeuvre limits.
        alt = s.alt_msl_m
        t = 1.0 - 2.25577e-5 * (alt if alt > 0.0 else 0.0)
        sigma = t**4.2559 if t > 0.05 else 0.0
        if self._schedule is not None:
            g = self.scheduled_gains(qbar_psf(v_tas, sigma))
        if g.stall_speed_eas_mps > 0.0 and g.min_speed_stall_factor > 0.0:
            v_floor = g.min_speed_stall_factor * g.stall_speed_eas_mps / _sqrt(sigma if t > 0.05 else 0.05)
            if v_cmd_mps < v_floor:
                v_cmd_mps = v_floor
        # Reference shaping: the flown references move towards the commands no faster than
        # the airframe can follow (climb / acceleration limits), so a step or an infeasibly
        # steep route becomes a feasible ramp; its rate is the climb feed-forward.
        h_ref = self.h_ref_m
        if h_ref != h_ref:  # NaN: first call, start from where we are
            h_ref = h
        step = h_cmd_m - h_ref
        lim = g.climb_ref_fraction * g.climb_rate_max_mps * dt_s
        step = lim if step > lim else (-lim if step < -lim else step)
        h_ref += step
        climb_ff = step / dt_s
        v_ref = self.v_ref_mps
        if v_ref != v_ref:
            v_ref = v_tas if v_tas > 1.0 else v_cmd_mps
        step = v_cmd_mps - v_ref
        lim = g.accel_ref_mps2 * dt_s
        step = lim if step > lim else (-lim if step < -lim else step)
        v_ref += step
        accel_ff = step / dt_s
        self.h_ref_m = h_ref
        self.v_ref_mps = v_ref
        v_air = v_tas if v_tas > 1.0 else 1.0
        v_gnd = s.groundspeed_mps if s.groundspeed_mps > 1.0 else 1.0
        phi = s.roll_rad

        # Lateral: course -> turn rate -> bank -> roll rate. The paper's heading is CCW
        # positive and JSBSim's bank right-wing-down positive: a left turn needs negative bank.
        dchi = (chi_c - s.course_rad + _PI) % _TWO_PI - _PI
        omega_c = g.k_course_per_s * dchi + turn_rate_ff
        phi_c = -_atan(v_gnd * omega_c / G0_MPS2)
        nz_hi, lim = self._limits(v_tas, sigma)
        phi_c = lim if phi_c > lim else (-lim if phi_c < -lim else phi_c)
        e_phi = phi_c - phi
        i_bank = self._i_bank
        p_c = g.k_bank_per_s * e_phi + i_bank
        p_max = g.roll_rate_max_rps
        if -p_max < p_c < p_max or p_c * e_phi < 0.0:
            ib = i_bank + g.ki_bank_per_s2 * e_phi * dt_s
            self._i_bank = 0.2 if ib > 0.2 else (-0.2 if ib < -0.2 else ib)
        p_c = p_max if p_c > p_max else (-p_max if p_c < -p_max else p_c)

        # Longitudinal: altitude -> climb rate -> flight path -> nz, with nz = cos(gamma)/cos(phi)
        # holding the vertical lift component in a banked turn.
        e_h = h_ref - h
        hdot_c = climb_ff + g.k_alt_per_s * e_h
        lim = g.climb_rate_max_mps
        hdot_c = lim if hdot_c > lim else (-lim if hdot_c < -lim else hdot_c)
        sg_c = hdot_c / v_air
        sg_c = 0.5 if sg_c > 0.5 else (-0.5 if sg_c < -0.5 else sg_c)
        sg = float(s.vel_enu_mps[2]) / v_air
        sg = 0.9 if sg > 0.9 else (-0.9 if sg < -0.9 else sg)
        gamma_c = _asin(sg_c)
        cos_phi = _cos(phi)
        if cos_phi < self._cos_phi_floor:
            cos_phi = self._cos_phi_floor
        nz_offset = self.nz_offset_g
        i_alt = self._i_alt
        if g.k_speed_gamma_per_mps != 0.0:  # too fast: climb; too slow: dive (energy trade)
            gamma_c += g.k_speed_gamma_per_mps * (v_tas - v_ref)
        nz_c = (
            nz_offset
            + _cos(gamma_c) / cos_phi
            + (v_air / G0_MPS2) * g.k_gamma_per_s * (gamma_c - _asin(sg))
            + i_alt
        )
        nz_hi += nz_offset
        a_excess = s.alpha_rad - g.alpha_protect_rad
        if a_excess > 0.0:  # unload: pull no more than the nz we have, minus the excess
            cap = s.nz_g - g.k_alpha_protect_g_per_rad * a_excess
            nz_hi = cap if cap < nz_hi else nz_hi
        nz_min = g.nz_min_g
        nz = nz_hi if nz_c > nz_hi else (nz_min if nz_c < nz_min else nz_c)
        if nz == nz_c or (nz_c - nz) * e_h < 0.0:
            ia = i_alt + g.ki_alt_g_per_m_s * e_h * dt_s
            lim = g.alt_int_max_g
            self._i_alt = lim if ia > lim else (-lim if ia < -lim else ia)

        # Speed: airspeed -> throttle increment about trim, plus climb-power feed-forward.
        e_v = v_ref - v_tas
        i_speed = self._i_speed
        thr_c = (
            self.trim_throttle
            + g.kp_speed_per_mps * e_v
            + i_speed
            + g.k_climb_throttle_per_mps * hdot_c
            + g.k_accel_throttle_per_mps2 * accel_ff
        )
        if g.k_vdot_throttle_per_mps2 != 0.0 or g.k_updraft_throttle_per_mps != 0.0:
            thr_c += self._air_energy_terms(s, dt_s)
        thr = 1.0 if thr_c > 1.0 else (0.0 if thr_c < 0.0 else thr_c)
        if thr == thr_c or (thr_c - thr) * e_v < 0.0:
            iv = i_speed + g.ki_speed_per_m * e_v * dt_s
            lim = g.speed_int_max
            self._i_speed = lim if iv > lim else (-lim if iv < -lim else iv)

        self.last_course_cmd_rad = chi_c
        self.last_bank_cmd_rad = phi_c
        return Commands(nz, p_c, thr)

    def _air_energy_terms(self, s: UAVState, dt_s: float) -> float:
        """Throttle increment from the filtered airspeed rate and vertical wind (moving air only)."""
        g = self._gains
        a = dt_s / (g.air_filter_tau_s + dt_s)
        v = s.airspeed_mps
        vp = self._v_prev
        self._v_prev = v
        if vp == vp:  # not the first call
            self._vdot_f += a * ((v - vp) / dt_s - self._vdot_f)
        # Vertical wind = inertial climb rate - air-relative climb rate V sin(gamma_air), with
        # the air-relative flight path from attitude and the air data (alpha, beta).
        a_, b_, p_, t_ = s.alpha_rad, s.beta_rad, s.roll_rad, s.pitch_rad
        sa, ca = _sin(a_), _cos(a_)
        sb, cb = _sin(b_), _cos(b_)
        sp, cp = _sin(p_), _cos(p_)
        st, ct = _sin(t_), _cos(t_)
        sg_air = ca * cb * st - (sp * sb + cp * sa * cb) * ct
        wg = float(s.vel_enu_mps[2]) - v * sg_air
        self._wg_f += a * (wg - self._wg_f)
        return -g.k_vdot_throttle_per_mps2 * self._vdot_f - g.k_updraft_throttle_per_mps * self._wg_f


def line_geometry(pos_enu_m, a_enu_m, b_enu_m) -> tuple[float, float]:
    """Course of the line a -> b and the signed cross-track distance left of it.

    Returns
    -------
    chi_path_rad : float
        Course of a -> b, paper convention [rad].
    e_left_m : float
        Horizontal distance of ``pos`` from the line, positive to the left of a -> b [m].

    Raises
    ------
    ValueError
        If a and b coincide horizontally.
    """
    ax, ay = float(a_enu_m[0]), float(a_enu_m[1])
    dx = float(b_enu_m[0]) - ax
    dy = float(b_enu_m[1]) - ay
    length = math.hypot(dx, dy)
    if length < 1e-6:
        raise ValueError("line points a and b coincide horizontally")
    rx = float(pos_enu_m[0]) - ax
    ry = float(pos_enu_m[1]) - ay
    return math.atan2(dy, dx), (dx * ry - dy * rx) / length


@dataclass(frozen=True)
class _Leg:
    """Precomputed geometry of one leg a -> b (plain floats: this runs at guidance rate)."""

    ax: float
    ay: float
    az: float
    bz: float
    ux: float  # unit direction a -> b
    uy: float
    length_m: float
    chi_rad: float  # course of the leg, paper convention
    v_mps: float  # airspeed command on the leg


@dataclass(frozen=True)
class _Fillet:
    """Turn from one leg into the next: an arc tangent to both legs."""

    lead_m: float  # the arc starts lead_m before the corner and ends lead_m after it
    cx: float  # arc centre, ENU [m]
    cy: float
    radius_m: float
    ccw: bool


class RouteTracker:
    """Fly a waypoint route with fillet turns using one :class:`Autopilot`.

    Parameters
    ----------
    autopilot : Autopilot
    waypoints : array_like, shape (K, 3)
        Waypoints in ENU [m] (``u`` = altitude command at the waypoint); K >= 2.
    speeds_mps : float or array_like, shape (K,)
        Airspeed command of the leg that *starts* at each waypoint [m/s].
    loop : bool
        After the last waypoint fly back to the first (closed route).

    Attributes
    ----------
    leg_index : int
        Current leg (from waypoint ``leg_index`` to ``leg_index + 1``).
    done : bool
        Open route: passed the last waypoint (then holds the last leg's line).
    cross_track_m : float
        Signed distance from the current leg's line, left positive [m] (also during turns).
    along_track_m : float
        Distance along the current leg from its start waypoint [m].
    on_straight : bool
        On a leg's line (not in a fillet turn), at least ``settle_time_s`` of flight past the
        last roll-out, and not past the end of an open route.
    in_turn : bool
        Flying a fillet arc.
    h_route_m, v_route_mps : float
        The route's altitude [m] and airspeed [m/s] at the current position: on a leg the
        altitude ramps linearly from the start waypoint's altitude, beginning at the roll-out
        point of the previous turn, to the end waypoint's, reached where the next turn begins;
        in a turn it is the corner waypoint's altitude and the next leg's speed.
    h_cmd_m, v_cmd_mps : float
        The references actually flown (:attr:`Autopilot.h_ref_m`, :attr:`Autopilot.v_ref_mps`):
        the route values, rate-limited to the airframe's climb and acceleration capability.
        Measure tracking errors against these (NaN before the first update).

    Notes
    -----
    A fillet's radius is ``R = V^2 / (g tan(turn_bank_rad))`` at the leg's commanded speed; the
    arc starts ``R tan(dchi / 2)`` before the corner (turn anticipation), so the aircraft rolls
    out tangent to the next leg. On legs shorter than twice that lead the arc is shrunk.
    """

    def __init__(self, autopilot: Autopilot, waypoints, speeds_mps, loop: bool = False) -> None:
        self.autopilot = autopilot
        self.loop = bool(loop)
        #: Airspeed command replacing every leg's speed [m/s] when set (None: the route's).
        self.speed_override_mps: float | None = None
        self.set_route(waypoints, speeds_mps)

    def set_route(self, waypoints, speeds_mps, loop: bool | None = None) -> None:
        """Replace the route (re-planning); starts at its first leg.

        Raises
        ------
        ValueError
            On a malformed route (shape, NaN, repeated waypoints, non-positive speeds).
        """
        wp = np.asarray(waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 3 or wp.shape[0] < 2:
            raise ValueError(f"waypoints must have shape (K >= 2, 3), got {wp.shape}")
        if not np.all(np.isfinite(wp)):
            raise ValueError("waypoints must be finite")
        sp = np.asarray(speeds_mps, dtype=float)
        if sp.ndim == 0:
            sp = np.full(wp.shape[0], float(sp))
        if sp.shape != (wp.shape[0],):
            raise ValueError(f"speeds must be a float or shape ({wp.shape[0]},), got {sp.shape}")
        if not np.all(np.isfinite(sp)) or np.any(sp <= 0.0):
            raise ValueError("speeds must be finite and positive")
        if loop is not None:
            self.loop = bool(loop)
        k = wp.shape[0]
        n_legs = k if self.loop else k - 1
        legs = []
        for i in range(n_legs):
            a, b = wp[i], wp[(i + 1) % k]
            dx, dy = float(b[0] - a[0]), float(b[1] - a[1])
            length = math.hypot(dx, dy)
            if length < 1.0:
                raise ValueError(f"waypoints {i} and {(i + 1) % k} are less than 1 m apart horizontally")
            legs.append(
                _Leg(
                    float(a[0]),
                    float(a[1]),
                    float(a[2]),
                    float(b[2]),
                    dx / length,
                    dy / length,
                    length,
                    math.atan2(dy, dx),
                    float(sp[i]),
                )
            )
        self.waypoints = wp
        self.speeds = sp
        self._legs = legs
        self._fillets = [self._make_fillet(i) for i in range(n_legs)]
        self.leg_index = 0
        self.done = False
        self.in_turn = False
        self.cross_track_m = 0.0
        self.along_track_m = 0.0
        self.on_straight = True
        self.h_route_m = float(wp[0, 2])
        self.v_route_mps = float(sp[0])
        self.h_cmd_m = self.autopilot.h_ref_m
        self.v_cmd_mps = self.autopilot.v_ref_mps
        self._straight_from_m = -math.inf
        self._ramp_start_m = 0.0

    def refit_turns(self) -> None:
        """Size the turns again after the autopilot's ``turn_bank_rad`` changed.

        The progress along the route is kept, and so is a turn being flown (its arc is not
        moved under the aircraft); the others get the new radius.
        """
        new = [self._make_fillet(i) for i in range(self.n_legs)]
        if self.in_turn:
            new[self.leg_index] = self._fillets[self.leg_index]
        self._fillets = new

    @property
    def n_legs(self) -> int:
        """Number of legs (K for a closed route, K - 1 for an open one)."""
        return len(self._legs)

    def _make_fillet(self, i: int) -> _Fillet | None:
        if not self.loop and i >= self.n_legs - 1:
            return None
        l1 = self._legs[i]
        l2 = self._legs[(i + 1) % self.n_legs]
        turn = math.atan2(l1.ux * l2.uy - l1.uy * l2.ux, l1.ux * l2.ux + l1.uy * l2.uy)  # + = left
        if abs(turn) < math.radians(2.0):
            return None
        g = self.autopilot.gains
        # Turn bank: the design value, or less where the manoeuvre limit is lower (slow / high).
        _, bank_lim = self.autopilot.manoeuvre_limits(l1.v_mps, max(l1.az, l1.bz))
        bank = min(g.turn_bank_rad, 0.8 * bank_lim)
        radius = l1.v_mps**2 / (G0_MPS2 * math.tan(bank))
        lead = radius * math.tan(0.5 * abs(turn))
        cap = 0.5 * min(l1.length_m, l2.length_m)
        if lead > cap:
            radius *= cap / lead
            lead = cap
        ccw = turn > 0.0
        nx, ny = (-l1.uy, l1.ux) if ccw else (l1.uy, -l1.ux)
        bx = l1.ax + l1.length_m * l1.ux
        by = l1.ay + l1.length_m * l1.uy
        return _Fillet(lead, bx - lead * l1.ux + radius * nx, by - lead * l1.uy + radius * ny, radius, ccw)

    def update(self, state: UAVState, dt_s: float) -> Commands:
        """Commands for this guidance tick; advances legs / fillet turns as they are passed."""
        pos = state.pos_enu_m
        x, y = float(pos[0]), float(pos[1])
        legs, fillets = self._legs, self._fillets
        n_legs = len(legs)
        for _ in range(n_legs + 1):  # at most one pass over the route per tick
            i = self.leg_index
            leg = legs[i]
            rx, ry = x - leg.ax, y - leg.ay
            along = leg.ux * rx + leg.uy * ry
            self.along_track_m = along
            self.cross_track_m = leg.ux * ry - leg.uy * rx
            f = fillets[i]
            if self.in_turn:
                assert f is not None  # a turn is entered only on a leg with a fillet
                nxt = legs[(i + 1) % n_legs]
                # Roll out once past the arc's tangent point on the next leg.
                if nxt.ux * (x - nxt.ax) + nxt.uy * (y - nxt.ay) >= f.lead_m:
                    self._advance_leg(state, f.lead_m)
                    continue
                v_c = self._leg_speed(nxt)
                self.h_route_m, self.v_route_mps = leg.bz, v_c
                cmd = self.autopilot.track_orbit(state, (f.cx, f.cy), f.radius_m, f.ccw, leg.bz, v_c, dt_s)
                self.h_cmd_m, self.v_cmd_mps = self.autopilot.h_ref_m, self.autopilot.v_ref_mps
                return cmd
            if not self.done:
                if f is not None and along >= leg.length_m - f.lead_m:
                    self.in_turn = True
                    self.on_straight = False
                    continue
                if f is None and along >= leg.length_m:
                    if not self.loop and i >= n_legs - 1:
                        self.done = True
                    else:
                        self._advance_leg(state, 0.0)
                        continue
            break
        # Straight leg: the route altitude ramps linearly from waypoint a's altitude, starting
        # where the previous turn rolled out (no jump), to b's, reached where the next turn
        # begins. The autopilot's reference shaping limits the ramp to a feasible climb rate.
        dh = leg.bz - leg.az
        ramp = along - self._ramp_start_m
        if self.done or dh == 0.0:
            h_c = leg.bz
        elif ramp <= 0.0:
            h_c = leg.az
        else:
            run = leg.length_m - self._ramp_start_m - (f.lead_m if f is not None else 0.0)
            h_c = leg.az + dh * ramp / run if run > 1.0 else leg.bz
            if (h_c - leg.bz) * dh >= 0.0:
                h_c = leg.bz
        self.on_straight = along >= self._straight_from_m and not self.done
        v_override = self.speed_override_mps  # _leg_speed(leg), inlined on this per-tick path
        v_c = leg.v_mps if v_override is None else v_override
        self.h_route_m, self.v_route_mps = h_c, v_c
        ap = self.autopilot
        cmd = ap._track_line_geom(state, leg.chi_rad, self.cross_track_m, h_c, v_c, dt_s)
        self.h_cmd_m, self.v_cmd_mps = ap.h_ref_m, ap.v_ref_mps
        return cmd

    def _leg_speed(self, leg: _Leg) -> float:
        """The leg's airspeed, or the override (a coordinated-arrival speed schedule)."""
        v = self.speed_override_mps
        return leg.v_mps if v is None else v

    def _advance_leg(self, state: UAVState, entry_lead_m: float) -> None:
        self.leg_index = (self.leg_index + 1) % self.n_legs
        self.in_turn = False
        settle = self.autopilot.gains.settle_time_s * max(state.groundspeed_mps, 1.0)
        self._straight_from_m = entry_lead_m + settle
        self._ramp_start_m = entry_lead_m
        self.on_straight = False
