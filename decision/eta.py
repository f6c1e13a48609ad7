"""ETA coordination of several UAVs on one target (paper eqs. 1-6).

Cost model (explicit; units are the caller's cost units "cu"):

* eq. 1, fuel cost ``J_fi = C_fi * L_i`` -- ``C_fi`` [cu/m], ``L_i`` route length [m];
* eq. 2, threat cost ``J_ti = C_i (L_i - L_hi) / v_i + C_hi L_hi / v_i`` -- ``C_i``, ``C_hi``
  [cu/s] in low / high threat, ``L_hi`` high-threat length [m], ``v_i`` speed [m/s];
* eq. 3, ``J_i = J_fi + J_ti``; eq. 4, team cost ``J = sum_i J_i``;
* eq. 5, constraints ``v_min,i <= v_i <= v_max,i``, ``J_fi <= F_i``, ``J_ti <= Th_i``,
  ``t_a <= T_s``;
* eq. 6, ``t_a = max_i t_amin(i)``.

A UAV flying route ``r`` at constant speed arrives at ``t = L / v``, so
``J_t(t) = (C (L - L_h) + C_h L_h) t / L``: threat cost grows linearly with arrival time
(slower = longer exposure) and ``J_f`` does not depend on it. Each (UAV, route) therefore
offers an arrival interval ``[L / v_max, min(L / v_min, t_Th)]`` with ``t_Th`` from
``J_t <= Th``, on which its cost is linear and increasing. With one route per UAV the team
cost rises with ``t_a`` and the cheapest common time is eq. 6; with alternative routes
(e.g. a longer but safer one that becomes reachable later) a later ``t_a`` can be cheaper,
and :func:`coordinate` with ``rule="min_cost"`` finds it exactly: the team cost is
piecewise linear increasing between the points where an interval opens, so the optimum is
at one of the interval start points (or the earliest common time).

A UAV whose arrival set misses ``t_a`` (or is empty) drops out and is sent to its return
waypoint. The coordinator first maximises the number of participants, then the rule.

Wind (the mission's forecast, plain data): with ``wind_enu_mps`` = (east, north) [m/s] and a
route whose legs carry their ground-track courses (``RouteOption.leg_course_rad``, ENU angle
from east, counter-clockwise), the time on leg k at airspeed ``v`` is ``L_k / g_k(v)`` with
the ground speed along the track ``g = w_a + sqrt(v^2 - w_c^2)`` (``w_a``, ``w_c`` the wind
components along and across the track: the aircraft crabs to hold the track). The arrival
interval is then ``[T(v_max), T(v_min)]`` with ``T(v) = sum_k L_k / g_k(v)`` (decreasing in
``v``) and the schedule's airspeed solves ``T(v) = t_a``. A leg whose course is NaN is an
orbit (holding turns): its time is averaged over all headings. The threat cost keeps its
form ``J_t = w t / L`` (exposure split by length). Zero wind, or a route without courses,
gives exactly the still-air numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInput, NoFeasibleArrival

_TOL = 1e-9


@dataclass(frozen=True)
class RouteOption:
    """One route a UAV may fly to the target.

    Parameters
    ----------
    length_m : float
        Route length ``L`` [m].
    high_threat_length_m : float
        Length inside high-threat areas ``L_h`` [m].
    leg_length_m : tuple of float, optional
        Per-leg lengths for the speed schedule [m] (sum = ``length_m``).
    label : str
        Name.
    leg_course_rad : tuple of float, optional
        Ground-track course of each leg [rad, ENU angle from east, CCW] (NaN = an orbit leg),
        for ground-speed times in wind; needs ``leg_length_m``.
    """

    length_m: float
    high_threat_length_m: float = 0.0
    leg_length_m: tuple[float, ...] | None = None
    label: str = ""
    leg_course_rad: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0):
            raise InvalidInput(f"RouteOption.length_m must be finite and > 0, got {self.length_m!r}")
        if not (0.0 <= self.high_threat_length_m <= self.length_m + 1e-9):
            raise InvalidInput(
                f"RouteOption.high_threat_length_m {self.high_threat_length_m} must be in [0, L={self.length_m}]"
            )
        if self.leg_length_m is not None:
            legs = np.asarray(self.leg_length_m, dtype=float)
            if (
                legs.ndim != 1
                or legs.size == 0
                or np.any(legs < 0)
                or abs(legs.sum() - self.length_m) > 1e-6 * self.length_m + 1e-6
            ):
                raise InvalidInput("RouteOption.leg_length_m must be non-negative and sum to length_m")
        if self.leg_course_rad is not None:
            if self.leg_length_m is None or len(self.leg_course_rad) != len(self.leg_length_m):
                raise InvalidInput("RouteOption.leg_course_rad needs leg_length_m, one course per leg")
            if any(math.isinf(c) for c in self.leg_course_rad):
                raise InvalidInput("RouteOption.leg_course_rad must be finite (or NaN for an orbit leg)")

    @classmethod
    def from_route(cls, route, label: str = "") -> RouteOption:
        """From a :class:`decision.planning.Route` (uses its L, L_h and legs).

        Parameters
        ----------
        route : Route
            A planned route (lengths [m]).
        label : str
            Name of the option.

        Returns
        -------
        RouteOption
        """
        return cls(
            float(route.length_m),
            float(min(route.high_threat_length_m, route.length_m)),
            tuple(float(x) for x in route.leg_length_m),
            label,
        )


@dataclass(frozen=True)
class EtaUAV:
    """A UAV taking part in a coordinated arrival.

    Parameters
    ----------
    id : name; routes : its route options (>= 1).
    v_min_mps, v_max_mps : speed limits [m/s] (eq. 5).
    c_fuel : ``C_fi`` [cu/m]; c_low : ``C_i`` [cu/s]; c_high : ``C_hi`` [cu/s] (eqs. 1-2).
    fuel_limit : ``F_i`` [cu]; threat_limit : ``Th_i`` [cu] (eq. 5).
    return_waypoint : (3,) ENU [m] to fly to if it drops out.
    """

    id: str
    routes: tuple[RouteOption, ...]
    v_min_mps: float
    v_max_mps: float
    c_fuel: float = 1.0
    c_low: float = 1.0
    c_high: float = 10.0
    fuel_limit: float = math.inf
    threat_limit: float = math.inf
    return_waypoint: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "routes", tuple(self.routes))
        if not self.routes:
            raise InvalidInput(f"UAV {self.id!r} has no route option")
        for name in ("v_min_mps", "v_max_mps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InvalidInput(
                    f"UAV {self.id!r}: {name} must be finite and > 0 (negative or zero speed), got {v!r}"
                )
        if self.v_min_mps > self.v_max_mps:
            raise InvalidInput(f"UAV {self.id!r}: v_min_mps {self.v_min_mps} > v_max_mps {self.v_max_mps}")
        for name in ("c_fuel", "c_low", "c_high"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InvalidInput(f"UAV {self.id!r}: {name} must be finite and >= 0, got {v!r}")
        for name in ("fuel_limit", "threat_limit"):
            if not getattr(self, name) >= 0:
                raise InvalidInput(f"UAV {self.id!r}: {name} must be >= 0")


def fuel_cost(u: EtaUAV, r: RouteOption) -> float:
    """Eq. 1: ``J_f = C_f L`` [cu].

    Parameters
    ----------
    u : EtaUAV
        The UAV (fuel cost per metre ``c_fuel`` [cu/m]).
    r : RouteOption
        The route (length [m]).

    Returns
    -------
    float
        Fuel cost [cu].
    """
    return u.c_fuel * r.length_m


def threat_cost(u: EtaUAV, r: RouteOption, v_mps: float) -> float:
    """Eq. 2: ``J_t = C (L - L_h) / v + C_h L_h / v`` [cu].

    Parameters
    ----------
    u : EtaUAV
        The UAV (threat cost rates ``c_low``, ``c_high`` [cu/s]).
    r : RouteOption
        The route (``L``, ``L_h`` [m]).
    v_mps : float
        Speed [m/s] (> 0).

    Returns
    -------
    float
        Threat cost [cu].
    """
    if not v_mps > 0:
        raise InvalidInput(f"speed must be > 0, got {v_mps!r}")
    return (u.c_low * (r.length_m - r.high_threat_length_m) + u.c_high * r.high_threat_length_m) / v_mps


@dataclass(frozen=True)
class ArrivalInterval:
    """Arrival times ``[t_lo_s, t_hi_s]`` reachable on route ``route_index``.

    The cost there is ``J(t) = j_fuel + slope * t`` [cu] (eqs. 1-3 at ``v = L / t``).

    Parameters
    ----------
    route_index : int
        Index into the UAV's routes.
    t_lo_s, t_hi_s : float
        Earliest and latest arrival time from now [s].
    j_fuel : float
        Fuel cost on this route [cu].
    slope : float
        Threat cost per second of arrival time [cu/s].
    """

    route_index: int
    t_lo_s: float
    t_hi_s: float
    j_fuel: float
    slope: float

    def cost(self, t_s: float) -> float:
        """Cost of arriving at ``t_s`` on this route.

        Parameters
        ----------
        t_s : float
            Arrival time from now [s].

        Returns
        -------
        float
            ``j_fuel + slope * t_s`` [cu].
        """
        return self.j_fuel + self.slope * t_s


#: Headings sampled to average the ground speed around an orbit leg.
_ORBIT_SAMPLES = 72


def ground_speed_mps(v_air_mps: float, course_rad: float, wind_enu_mps: Sequence[float]) -> float:
    """Ground speed along a track flown with a crab angle.

    The aircraft crabs so that its ground velocity lies on the track: ``g = w_a + sqrt(v^2 - w_c^2)``.

    Parameters
    ----------
    v_air_mps : float
        True airspeed [m/s].
    course_rad : float
        Track (ground course) [rad], ENU angle from east, counter-clockwise.
    wind_enu_mps : sequence of float
        Wind (east, north) [m/s], the direction the air moves to.

    Returns
    -------
    float
        Ground speed along the track [m/s]; 0 when the wind cannot be overcome
        (``|w_c| >= v`` or ``g <= 0``).
    """
    we, wn = float(wind_enu_mps[0]), float(wind_enu_mps[1])
    c, s = math.cos(course_rad), math.sin(course_rad)
    wa = we * c + wn * s
    wc = -we * s + wn * c
    d = v_air_mps * v_air_mps - wc * wc
    if d <= 0.0:
        return 0.0
    g = wa + math.sqrt(d)
    return g if g > 0.0 else 0.0


def airspeed_for_ground_speed(g_mps: float, course_rad: float, wind_enu_mps: Sequence[float]) -> float:
    """Airspeed that gives a ground speed along a track (the inverse of :func:`ground_speed_mps`).

    Parameters
    ----------
    g_mps : float
        Ground speed wanted along the track [m/s].
    course_rad : float
        Track [rad], ENU angle from east, counter-clockwise.
    wind_enu_mps : sequence of float
        Wind (east, north) [m/s].

    Returns
    -------
    float
        True airspeed [m/s], ``|g d - w|`` with ``d`` the track's unit vector.
    """
    we, wn = float(wind_enu_mps[0]), float(wind_enu_mps[1])
    c, s = math.cos(course_rad), math.sin(course_rad)
    wa = we * c + wn * s
    wc = -we * s + wn * c
    return math.hypot(g_mps - wa, wc)


def _windy(r: RouteOption, wind: Sequence[float] | None) -> bool:
    return wind is not None and r.leg_course_rad is not None and (wind[0] != 0.0 or wind[1] != 0.0)


def leg_times_s(r: RouteOption, v_air_mps: float, wind_enu_mps: Sequence[float]) -> np.ndarray:
    """Time on each leg of a route at one airspeed in the wind.

    Parameters
    ----------
    r : RouteOption
        Route with ``leg_length_m`` and ``leg_course_rad`` (NaN course = an orbit leg).
    v_air_mps : float
        True airspeed [m/s].
    wind_enu_mps : sequence of float
        Wind (east, north) [m/s].

    Returns
    -------
    np.ndarray
        Time on each leg [s]; inf where the aircraft cannot make way against the wind.
    """
    assert r.leg_length_m is not None and r.leg_course_rad is not None
    out = np.empty(len(r.leg_length_m))
    for k, (length, course) in enumerate(zip(r.leg_length_m, r.leg_course_rad)):
        if length <= 0.0:
            out[k] = 0.0
            continue
        if math.isnan(course):  # orbit: mean time per metre over all headings
            inv = 0.0
            for j in range(_ORBIT_SAMPLES):
                g = ground_speed_mps(v_air_mps, 2.0 * math.pi * j / _ORBIT_SAMPLES, wind_enu_mps)
                inv += math.inf if g <= 0.0 else 1.0 / g
            out[k] = length * inv / _ORBIT_SAMPLES
        else:
            g = ground_speed_mps(v_air_mps, course, wind_enu_mps)
            out[k] = math.inf if g <= 0.0 else length / g
    return out


def travel_time_s(r: RouteOption, v_air_mps: float, wind_enu_mps: Sequence[float] | None = None) -> float:
    """Time to fly a route at one airspeed, from the ground speed along each leg.

    Parameters
    ----------
    r : RouteOption
        The route; without leg courses (or in zero wind) the time is ``L / v``.
    v_air_mps : float
        True airspeed [m/s].
    wind_enu_mps : sequence of float, optional
        Wind (east, north) [m/s]; None = still air.

    Returns
    -------
    float
        Flight time [s] (inf if some leg cannot be flown against the wind).
    """
    if not _windy(r, wind_enu_mps):
        return r.length_m / v_air_mps
    assert wind_enu_mps is not None
    return float(np.sum(leg_times_s(r, v_air_mps, wind_enu_mps)))


def path_time_s(
    points_xy_m: Sequence[Sequence[float]] | np.ndarray,
    v_air_mps: float,
    wind_enu_mps: Sequence[float] | None = None,
) -> float:
    """Time to fly a polyline at one airspeed, from the ground speed along each leg.

    The planner-side time estimate: each leg ``k`` of length ``L_k`` on course ``chi_k`` takes
    ``L_k / g_k`` with ``g_k = w_a + sqrt(v^2 - w_c^2)`` (:func:`ground_speed_mps`, the aircraft
    crabs to hold the track). In still air (``wind_enu_mps`` None or zero) it is exactly
    ``L / v`` with ``L`` the summed horizontal length, the number the still-air code computes.

    Parameters
    ----------
    points_xy_m : (n, >=2) array_like
        Polyline vertices, ENU [m] (only east and north are used), n >= 1.
    v_air_mps : float
        True airspeed [m/s] (> 0).
    wind_enu_mps : sequence of float, optional
        The forecast wind (east, north) [m/s]; None = still air.

    Returns
    -------
    float
        Flight time [s]; inf if some leg cannot be flown against the wind.
    """
    pts = np.asarray(points_xy_m, dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 1 or pts.shape[1] < 2:
        raise InvalidInput(f"path_time_s needs an (n, 2+) array of points, got shape {pts.shape}")
    if not v_air_mps > 0:
        raise InvalidInput(f"airspeed must be > 0, got {v_air_mps!r}")
    d = np.diff(pts[:, :2], axis=0)
    lengths = np.hypot(d[:, 0], d[:, 1])
    if wind_enu_mps is None or (wind_enu_mps[0] == 0.0 and wind_enu_mps[1] == 0.0):
        return float(np.sum(lengths)) / v_air_mps
    t = 0.0
    for (dx, dy), length in zip(d, lengths):
        if length <= 0.0:
            continue
        g = ground_speed_mps(v_air_mps, math.atan2(float(dy), float(dx)), wind_enu_mps)
        if g <= 0.0:
            return math.inf
        t += float(length) / g
    return t


def mean_ground_speed_mps(v_air_mps: float, wind_enu_mps: Sequence[float] | None = None) -> float:
    """Ground speed averaged over all track courses (distance / time: the harmonic mean).

    What a leg of unknown direction, or a route whose legs point every way evenly, makes
    good: the same average :func:`leg_times_s` uses for an orbit leg.

    Parameters
    ----------
    v_air_mps : float
        True airspeed [m/s].
    wind_enu_mps : sequence of float, optional
        Wind (east, north) [m/s]; None or zero = still air (returns ``v_air_mps``).

    Returns
    -------
    float
        Mean ground speed [m/s]; 0 if some course cannot be flown against the wind.
    """
    if wind_enu_mps is None or (wind_enu_mps[0] == 0.0 and wind_enu_mps[1] == 0.0):
        return v_air_mps
    inv = 0.0
    for j in range(_ORBIT_SAMPLES):
        g = ground_speed_mps(v_air_mps, 2.0 * math.pi * j / _ORBIT_SAMPLES, wind_enu_mps)
        if g <= 0.0:
            return 0.0
        inv += 1.0 / g
    return _ORBIT_SAMPLES / inv


def ground_range_m(
    air_range_m: float,
    v_air_mps: float,
    wind_enu_mps: Sequence[float] | None = None,
    course_rad: float | None = None,
) -> float:
    """Ground distance the fuel covers, from the still-air range at one airspeed.

    The fuel buys flight time ``air_range / v``; along course ``chi`` that time covers
    ``air_range * g(chi) / v`` of ground (:func:`ground_speed_mps`); with no course, the
    course-averaged :func:`mean_ground_speed_mps`. Still air returns ``air_range_m`` itself.

    Parameters
    ----------
    air_range_m : float
        Still-air range at ``v_air_mps`` [m] (may be inf).
    v_air_mps : float
        True airspeed the range is flown at [m/s].
    wind_enu_mps : sequence of float, optional
        Forecast wind (east, north) [m/s]; None = still air.
    course_rad : float, optional
        Track [rad], ENU angle from east, counter-clockwise; None = any course.

    Returns
    -------
    float
        Ground range [m].
    """
    if wind_enu_mps is None or (wind_enu_mps[0] == 0.0 and wind_enu_mps[1] == 0.0):
        return air_range_m
    if not math.isfinite(air_range_m):
        return air_range_m
    g = (
        mean_ground_speed_mps(v_air_mps, wind_enu_mps)
        if course_rad is None
        else ground_speed_mps(v_air_mps, course_rad, wind_enu_mps)
    )
    return air_range_m * g / v_air_mps


def _airspeed_for_time(r: RouteOption, t_s: float, v_lo: float, v_hi: float, wind: Sequence[float]) -> float:
    """Bisection for ``T(v) = t_s`` on ``[v_lo, v_hi]`` (T decreases with v)."""
    lo, hi = v_lo, v_hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if travel_time_s(r, mid, wind) > t_s:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def airspeed_for_time(
    r: RouteOption, t_s: float, v_lo_mps: float, v_hi_mps: float, wind_enu_mps: Sequence[float] | None = None
) -> float:
    """The constant airspeed that flies route ``r`` in ``t_s``, within ``[v_lo, v_hi]``.

    Solves ``T(v) = t_s`` with ``T(v) = sum_k L_k / g_k(v)`` (:func:`travel_time_s`, ground
    speed along each leg in the wind), ``T`` decreasing in ``v``; an unreachable time gives the
    nearer bound (``v_hi`` when even it is too slow, ``v_lo`` when even it is too fast). Still
    air (or no leg courses): ``L / t_s`` clipped to the band.

    Parameters
    ----------
    r : RouteOption
        The route (leg lengths [m] and courses [rad, ENU from east, CCW] for wind).
    t_s : float
        Time to take [s] (> 0).
    v_lo_mps, v_hi_mps : float
        Airspeed band [m/s], ``0 < v_lo <= v_hi``.
    wind_enu_mps : sequence of float, optional
        Forecast wind (east, north) [m/s].

    Returns
    -------
    float
        True airspeed [m/s].
    """
    if not (t_s > 0 and 0 < v_lo_mps <= v_hi_mps):
        raise InvalidInput(
            f"airspeed_for_time needs t > 0 and 0 < v_lo <= v_hi, got {t_s}, {v_lo_mps}, {v_hi_mps}"
        )
    if not _windy(r, wind_enu_mps):
        return min(max(r.length_m / t_s, v_lo_mps), v_hi_mps)
    assert wind_enu_mps is not None
    if travel_time_s(r, v_hi_mps, wind_enu_mps) >= t_s:
        return v_hi_mps
    if travel_time_s(r, v_lo_mps, wind_enu_mps) <= t_s:
        return v_lo_mps
    lo, hi = v_lo_mps, v_hi_mps
    for _ in range(_HOLD_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if travel_time_s(r, mid, wind_enu_mps) > t_s:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


#: Bisections of :func:`airspeed_for_time`: a 20 m/s band to 1e-6 m/s (it runs every
#: guidance step of every striker in wind).
_HOLD_BISECTIONS = 25


def arrival_set(
    u: EtaUAV, t_s_max: float = math.inf, wind_enu_mps: Sequence[float] | None = None
) -> list[ArrivalInterval]:
    """The UAV's arrival-time set ``S_ta,i`` (eq. 5 constraints applied).

    Parameters
    ----------
    u : EtaUAV
        The UAV, its route options and limits.
    t_s_max : float
        ``T_s`` [s]: arrival times are capped here.
    wind_enu_mps : sequence of float, optional
        The forecast wind (east, north) [m/s]; times then use the ground speed along each leg
        of routes that carry leg courses (see the module docstring). None = still air.

    Returns
    -------
    list of ArrivalInterval
        One interval per feasible route option.
    """
    out = []
    for k, r in enumerate(u.routes):
        jf = fuel_cost(u, r)
        if jf > u.fuel_limit + _TOL:
            continue
        w = u.c_low * (r.length_m - r.high_threat_length_m) + u.c_high * r.high_threat_length_m
        if _windy(r, wind_enu_mps):
            lo = travel_time_s(r, u.v_max_mps, wind_enu_mps)
            hi = travel_time_s(r, u.v_min_mps, wind_enu_mps)
            if not math.isfinite(lo):
                continue  # the wind is stronger than the fastest airspeed on some leg
        else:
            lo = r.length_m / u.v_max_mps
            hi = r.length_m / u.v_min_mps
        if w > 0 and math.isfinite(u.threat_limit):
            hi = min(hi, u.threat_limit / w * r.length_m)  # J_t(t) = w t / L <= Th
        hi = min(hi, t_s_max)
        if lo <= hi + _TOL:
            out.append(ArrivalInterval(k, lo, max(lo, hi), jf, w / r.length_m))
    return out


def cost_at(u: EtaUAV, t_s: float, intervals: Sequence[ArrivalInterval] | None = None) -> tuple[float, int]:
    """Cheapest cost of arriving at ``t_s`` and the route index.

    Parameters
    ----------
    u : EtaUAV
        The UAV.
    t_s : float
        Arrival time from now [s].
    intervals : sequence of ArrivalInterval, optional
        Precomputed :func:`arrival_set` (computed when omitted).

    Returns
    -------
    cost : float
        Cheapest cost [cu] (``inf`` if the time cannot be met).
    route_index : int
        Route achieving it (``-1`` if impossible).
    """
    best, idx = math.inf, -1
    for iv in arrival_set(u) if intervals is None else intervals:
        if iv.t_lo_s - _TOL * max(1.0, iv.t_lo_s) <= t_s <= iv.t_hi_s + _TOL * max(1.0, iv.t_hi_s):
            c = iv.cost(t_s)
            if c < best:
                best, idx = c, iv.route_index
    return best, idx


@dataclass(frozen=True, eq=False)
class SpeedSchedule:
    """What a participating UAV flies: route ``route_index`` at ``speed_mps`` on every leg.

    Parameters
    ----------
    uav_id : str
        UAV name.
    route_index : int
        Route flown.
    speed_mps : float
        Commanded speed [m/s].
    leg_speeds_mps : ndarray, (legs,)
        Speed per leg [m/s].
    leg_end_times_s : ndarray, (legs,)
        Time at the end of each leg from now [s].
    j_fuel, j_threat, j_total : float
        Costs of eqs. 1-3 [cu].
    """

    uav_id: str
    route_index: int
    speed_mps: float
    leg_speeds_mps: np.ndarray
    leg_end_times_s: np.ndarray
    j_fuel: float
    j_threat: float
    j_total: float


@dataclass(frozen=True)
class Dropout:
    """A UAV that cannot meet ``t_a``: why, and where it goes instead.

    Parameters
    ----------
    uav_id : str
        UAV name.
    reason : str
        Why it cannot take part.
    return_waypoint : tuple of 3 float or None
        Where it goes instead, ENU [m].
    """

    uav_id: str
    reason: str
    return_waypoint: tuple[float, float, float] | None


@dataclass(frozen=True)
class EtaPlan:
    """Coordinator output (eqs. 4-6).

    Parameters
    ----------
    t_a_s : float
        Common arrival time from now [s].
    rule : str
        Rule used (``"earliest"`` or ``"min_cost"``).
    schedules : list of SpeedSchedule
        Per-participant schedules.
    dropouts : list of Dropout
        UAVs that cannot meet ``t_a``.
    total_cost : float
        Team cost (eq. 4) [cu].
    t_amin_s : dict of str -> float
        Each UAV's earliest arrival ``t_amin`` [s] (``inf`` if it has none).
    """

    t_a_s: float
    rule: str
    schedules: list[SpeedSchedule]
    dropouts: list[Dropout]
    total_cost: float
    t_amin_s: dict[str, float]


def _schedule(u: EtaUAV, k: int, t_a: float, wind: Sequence[float] | None = None) -> SpeedSchedule:
    r = u.routes[k]
    if _windy(r, wind):
        assert wind is not None
        v = _airspeed_for_time(r, t_a, u.v_min_mps, u.v_max_mps, wind)
        legs_t = leg_times_s(r, v, wind)
        jf = fuel_cost(u, r)
        # J_t = w t / L at the arrival time (exposure split by length, module docstring)
        w = u.c_low * (r.length_m - r.high_threat_length_m) + u.c_high * r.high_threat_length_m
        jt = w * t_a / r.length_m
        return SpeedSchedule(u.id, k, v, np.full(legs_t.size, v), np.cumsum(legs_t), jf, jt, jf + jt)
    v = r.length_m / t_a
    # speeds are clipped into [v_min, v_max] against round-off only (t_a is inside the set)
    v = min(max(v, u.v_min_mps), u.v_max_mps)
    legs = np.asarray(r.leg_length_m if r.leg_length_m is not None else (r.length_m,), dtype=float)
    speeds = np.full(legs.size, v)
    jf, jt = fuel_cost(u, r), threat_cost(u, r, v)
    return SpeedSchedule(u.id, k, v, speeds, np.cumsum(legs) / v, jf, jt, jf + jt)


def coordinate(
    uavs: Sequence[EtaUAV],
    t_s_limit: float = math.inf,
    *,
    rule: str = "min_cost",
    wind_enu_mps: Sequence[float] | None = None,
) -> EtaPlan:
    """Choose the team's arrival time ``t_a`` and each UAV's speed schedule.

    Parameters
    ----------
    uavs : participants (>= 1).
    t_s_limit : ``T_s`` [s], latest allowed ``t_a`` (eq. 5).
    rule : ``"earliest"`` -- eq. 6, ``t_a = max_i t_amin(i)`` over the participants;
        ``"min_cost"`` -- the ``t_a`` minimising the team cost (eq. 4); equals eq. 6 when
        every UAV's cost rises with time (single route each).
    wind_enu_mps : (east, north) [m/s], optional -- the mission's forecast wind; schedules then
        give airspeeds and times from the ground speed along each leg (None / zero: still air).

    Returns
    -------
    EtaPlan
        Arrival time ``t_a`` [s], schedules (speeds [m/s]), dropouts and team cost [cu].

    Raises
    ------
    InvalidInput : empty list, duplicate ids, bad T_s or rule.
    NoFeasibleArrival : no UAV can arrive by ``T_s`` within its limits.
    """
    if len(uavs) == 0:
        raise InvalidInput("coordinate needs at least one UAV")
    ids = [u.id for u in uavs]
    if len(set(ids)) != len(ids):
        raise InvalidInput(f"UAV ids must be unique, got {ids}")
    if not t_s_limit > 0:
        raise InvalidInput(f"T_s must be > 0, got {t_s_limit!r}")
    if rule not in ("earliest", "min_cost"):
        raise InvalidInput(f"rule must be 'earliest' or 'min_cost', got {rule!r}")
    if wind_enu_mps is not None and not all(math.isfinite(float(x)) for x in wind_enu_mps[:2]):
        raise InvalidInput(f"wind must be finite, got {wind_enu_mps!r}")
    sets = [arrival_set(u, t_s_limit, wind_enu_mps) for u in uavs]
    t_amin = {}
    for u in uavs:
        full = arrival_set(u, wind_enu_mps=wind_enu_mps)
        t_amin[u.id] = min((iv.t_lo_s for iv in full), default=math.inf)
    cands = sorted({t for s in sets for iv in s for t in (iv.t_lo_s, iv.t_hi_s)})
    if not cands:
        reasons = "; ".join(f"{u.id}: t_amin {t_amin[u.id]:.1f} s" for u in uavs)
        raise NoFeasibleArrival(f"no UAV can arrive by T_s = {t_s_limit} s within its limits ({reasons})")
    best: tuple | None = None  # (-count, cost or t, t, choice)
    for t in cands:
        choice = [cost_at(u, t, s) for u, s in zip(uavs, sets)]
        count = sum(1 for c, _ in choice if c < math.inf)
        total = sum(c for c, _ in choice if c < math.inf)
        key = (-count, total if rule == "min_cost" else t, t)
        if best is None or key < best[0]:
            best = (key, t, choice)
    assert best is not None  # cands is not empty
    _, t_a, choice = best
    schedules, dropouts = [], []
    for u, (c, k) in zip(uavs, choice):
        if c < math.inf:
            schedules.append(_schedule(u, k, t_a, wind_enu_mps))
        else:
            why = (
                "no feasible arrival (speed, fuel or threat limit)"
                if t_amin[u.id] == math.inf
                else f"cannot arrive at t_a = {t_a:.1f} s (its feasible set misses it; t_amin {t_amin[u.id]:.1f} s)"
            )
            dropouts.append(Dropout(u.id, why, u.return_waypoint))
    return EtaPlan(float(t_a), rule, schedules, dropouts, float(sum(s.j_total for s in schedules)), t_amin)
