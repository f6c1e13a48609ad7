"""Induced-route formation guidance for one wingman (paper section 2.4, eqs. 7-10).

The wingman's command is a *guidance route*: two reference points, an altitude and a
speed, which it flies with the same route-tracking loops as the leader
(:meth:`uavsim.flight.guidance.Autopilot.track_line`). This module computes that route; it is
pure (no JSBSim) so every equation can be checked against analytic cases.

Frames and conventions: local ENU [m]; heading in the paper's convention (0 = east,
counter-clockwise positive) [rad]. A slot is given relative to the leader as ``D_w``
(lateral, positive to the leader's right), ``D_f`` (longitudinal, positive *backward*)
and ``D_h`` (height, positive up), exactly as in eq. 9.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavsim.core.errors import ModelError
from uavsim.core.frames import wrap_pi

#: Guidance-route strategies: ``far`` = oriented route wingman -> slot (Figure 7a);
#: ``near`` = route through the slot parallel to the leader's heading (Figure 7b, eqs. 7-8).
MODES = ("far", "near")


class FormationError(ModelError, ValueError):
    """Invalid formation input (bad parameter, unknown shape, inconsistent membership)."""


@dataclass(frozen=True)
class Slot:
    """Expected position of a wingman relative to its leader (eq. 9).

    Attributes
    ----------
    d_w_m : float
        Lateral distance D_w [m], positive to the leader's right.
    d_f_m : float
        Longitudinal distance D_f [m], positive *behind* the leader.
    d_h_m : float
        Height difference D_h [m], positive above the leader.
    """

    d_w_m: float
    d_f_m: float
    d_h_m: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.d_w_m, self.d_f_m, self.d_h_m])


def slot_position(leader_pos_enu_m: np.ndarray, leader_heading_rad: float, slot: Slot) -> np.ndarray:
    """Expected wingman position (x_e, y_e, h_e) from the leader's pose, eq. 9.

    Parameters
    ----------
    leader_pos_enu_m : ndarray (3,)
        Leader position (x_L, y_L, h_L), ENU [m].
    leader_heading_rad : float
        Leader heading phi_L, paper convention (0 = east, CCW +) [rad].
    slot : Slot
        D_w (right +), D_f (back +), D_h (up +) [m].

    Returns
    -------
    ndarray (3,)
        Slot position ENU [m].

    Notes
    -----
    With heading 0 = east and CCW positive, the leader's forward unit vector is
    (cos phi, sin phi) and its right unit vector is (sin phi, -cos phi); eq. 9 is
    ``p_e = p_L + D_w * right - D_f * forward + D_h * up``.
    """
    c, s = math.cos(leader_heading_rad), math.sin(leader_heading_rad)
    return np.array(
        [
            leader_pos_enu_m[0] + slot.d_w_m * s - slot.d_f_m * c,
            leader_pos_enu_m[1] - slot.d_w_m * c - slot.d_f_m * s,
            leader_pos_enu_m[2] + slot.d_h_m,
        ]
    )


def slot_positions(leader_pos_enu_m: np.ndarray, leader_heading_rad: float, slots: np.ndarray) -> np.ndarray:
    """Vectorised eq. 9 for an (N, 3) array of ``[D_w, D_f, D_h]`` rows -> (N, 3) ENU [m]."""
    slots = np.asarray(slots, dtype=float).reshape(-1, 3)
    c, s = math.cos(leader_heading_rad), math.sin(leader_heading_rad)
    out = np.empty_like(slots)
    out[:, 0] = leader_pos_enu_m[0] + slots[:, 0] * s - slots[:, 1] * c
    out[:, 1] = leader_pos_enu_m[1] - slots[:, 0] * c - slots[:, 1] * s
    out[:, 2] = leader_pos_enu_m[2] + slots[:, 2]
    return out


def slot_error_components(
    pos_enu_m: np.ndarray, slot_enu_m: np.ndarray, leader_heading_rad: float
) -> tuple[float, float, float]:
    """Slot error ``slot - pos`` resolved along the leader's axes [m].

    Returns
    -------
    (along, lateral, up) : tuple of float
        ``along`` > 0: the slot is ahead of the wingman (along the leader's heading);
        ``lateral`` > 0: the slot is to the left of the wingman (CCW normal of the heading);
        ``up`` > 0: the slot is above.
    """
    d = slot_enu_m - pos_enu_m
    c, s = math.cos(leader_heading_rad), math.sin(leader_heading_rad)
    return float(d[0] * c + d[1] * s), float(-d[0] * s + d[1] * c), float(d[2])


def desired_speed(
    d_l1_m: float,
    v_leader_mps: float,
    v_wingman_mps: float,
    wingman_course_rad: float,
    leader_heading_rad: float,
    k1_per_s: float,
    k2: float,
) -> float:
    """Desired wingman speed v_e, eq. 10 (unsaturated) [m/s].

    ``v_e = k_1 d_L1 + v_L + k_2 (v_L - v_1 cos(phi_1 - phi_L))``

    Parameters
    ----------
    d_l1_m : float
        Relative distance from the wingman to its slot along the induced route [m]
        (positive: the slot is ahead, the wingman must speed up).
    v_leader_mps, v_wingman_mps : float
        Leader and wingman speeds v_L, v_1 [m/s].
    wingman_course_rad, leader_heading_rad : float
        phi_1 and phi_L, paper convention [rad].
    k1_per_s : float
        Gain on the along-route distance k_1 [1/s].
    k2 : float
        Gain on the speed difference k_2 [-].
    """
    return (
        k1_per_s * d_l1_m
        + v_leader_mps
        + k2 * (v_leader_mps - v_wingman_mps * math.cos(wingman_course_rad - leader_heading_rad))
    )


def wind_estimate(vel_enu_mps: np.ndarray, airspeed_mps: float, yaw_rad: float) -> tuple[float, float]:
    """Horizontal wind from the wind triangle: ground velocity minus air velocity, ENU [m/s].

    Parameters
    ----------
    vel_enu_mps : ndarray (3,)
        Ground (inertial) velocity, ENU [m/s] (a navigation estimate: GNSS velocity).
    airspeed_mps : float
        True airspeed V_a [m/s] (pitot).
    yaw_rad : float
        Heading psi, paper convention (0 = east, CCW +) [rad]: the air velocity's direction
        (sideslip neglected).

    Returns
    -------
    (w_e, w_n) : tuple of float
        Wind east and north [m/s] (the direction the air moves *to*).

    Notes
    -----
    The air velocity's horizontal part is ``sqrt(V_a^2 - v_u^2)`` along the heading, with the
    vertical ground speed ``v_u`` standing in for the vertical air speed (the vertical wind is
    small against the climb rates that matter here).
    """
    vu = float(vel_enu_mps[2])
    va_h = math.sqrt(max(airspeed_mps * airspeed_mps - vu * vu, 0.0))
    return (
        float(vel_enu_mps[0]) - va_h * math.cos(yaw_rad),
        float(vel_enu_mps[1]) - va_h * math.sin(yaw_rad),
    )


def airspeed_for_ground_speed(
    ground_speed_mps: float, course_rad: float, wind_en_mps: tuple[float, float]
) -> float:
    """Airspeed that flies ``ground_speed_mps`` along ``course_rad`` in the wind (wind triangle) [m/s].

    Parameters
    ----------
    ground_speed_mps : float
        Wanted ground speed along the course [m/s].
    course_rad : float
        Course of the ground velocity, paper convention (0 = east, CCW +) [rad].
    wind_en_mps : (float, float)
        Horizontal wind east, north [m/s] (:func:`wind_estimate`).

    Returns
    -------
    float
        ``|v_g (cos chi, sin chi) - w|`` [m/s]: the air velocity's magnitude (the crab angle
        follows from the course loop).
    """
    return math.hypot(
        ground_speed_mps * math.cos(course_rad) - wind_en_mps[0],
        ground_speed_mps * math.sin(course_rad) - wind_en_mps[1],
    )


def ground_speed_for_airspeed(
    airspeed_mps: float, course_rad: float, wind_en_mps: tuple[float, float]
) -> float:
    """Ground speed along ``course_rad`` flown at ``airspeed_mps`` in the wind (wind triangle) [m/s].

    ``v_g = w_par + sqrt(V_a^2 - w_perp^2)``, with ``w_par`` / ``w_perp`` the wind along / across
    the course; the inverse of :func:`airspeed_for_ground_speed` for ``v_g >= w_par``. A cross
    wind stronger than the airspeed (no course can be held) gives ``w_par``.

    Parameters
    ----------
    airspeed_mps : float
        True airspeed [m/s].
    course_rad : float
        Course, paper convention [rad].
    wind_en_mps : (float, float)
        Horizontal wind east, north [m/s].

    Returns
    -------
    float
        Ground speed along the course [m/s].
    """
    c, s = math.cos(course_rad), math.sin(course_rad)
    w_par = wind_en_mps[0] * c + wind_en_mps[1] * s
    w_perp = -wind_en_mps[0] * s + wind_en_mps[1] * c
    return w_par + math.sqrt(max(airspeed_mps * airspeed_mps - w_perp * w_perp, 0.0))


def parallel_route(
    wingman_pos_enu_m: np.ndarray,
    slot_enu_m: np.ndarray,
    leader_heading_rad: float,
    d_k: float,
    delta_l_m: float,
    k_h: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The two reference points of the parallel guidance route, eqs. 7-8.

    Parameters
    ----------
    wingman_pos_enu_m : ndarray (3,)
        Wingman position (x_1, y_1, h_1) [m].
    slot_enu_m : ndarray (3,)
        Expected position (x_e, y_e, h_e) [m] from eq. 9.
    leader_heading_rad : float
        phi_L [rad].
    d_k : float
        Route translation factor in [0, 1]: 0 puts the route through the wingman,
        1 through the slot.
    delta_l_m : float
        Fixed distance between the reference points, Δl [m].
    k_h : float
        Altitude blending gain: the second point's height is ``h_1 + k_h (h_e - h_1)``.

    Returns
    -------
    (l1, l2) : tuple of ndarray (3,)
        Reference points ENU [m]; ``l1`` has height h_1 (eq. 7), ``l2`` the blended height (eq. 8).
    """
    if not 0.0 <= d_k <= 1.0:
        raise FormationError(f"d_k must be within [0, 1], got {d_k}")
    # Plain floats: this runs for every wingman every tick, numpy's per-call cost dominates.
    fx, fy = delta_l_m * math.cos(leader_heading_rad), delta_l_m * math.sin(leader_heading_rad)
    x1, y1, h1 = float(wingman_pos_enu_m[0]), float(wingman_pos_enu_m[1]), float(wingman_pos_enu_m[2])
    xl1 = x1 + d_k * (float(slot_enu_m[0]) - x1) + fx  # eq. 7
    yl1 = y1 + d_k * (float(slot_enu_m[1]) - y1) + fy
    l1 = np.array([xl1, yl1, h1])
    l2 = np.array([xl1 + fx, yl1 + fy, h1 + k_h * (float(slot_enu_m[2]) - h1)])  # eq. 8
    return l1, l2


@dataclass(frozen=True)
class FormationParams:
    """Tuning of the induced-route guidance (one set per group).

    Attributes
    ----------
    near_enter_m : float
        Relay: switch far -> near when the horizontal slot error falls below this [m].
    far_enter_m : float
        Relay: switch near -> far when the horizontal slot error exceeds this [m]
        (must be larger than ``near_enter_m``: the hysteresis band).
    delta_l_m : float
        Δl of eqs. 7-8 [m].
    dk_rate_per_s : float
        d_k ramp rate while forming [1/s] (d_k goes 0 -> 1 in ``1 / dk_rate_per_s`` s).
    k1_per_s, k2 : float
        Speed gains of eq. 10 [1/s], [-].
    k_h : float
        Altitude blending gain of eq. 8 [-].
    v_min_mps, v_max_mps : float
        Saturation of the desired speed [m/s] (the airframe's safe envelope).
    turn_feedforward : bool
        Use the slot point's own velocity (leader velocity plus turn rate cross the slot
        offset) as the v_L and phi_L of eqs. 7-8 and 10, so wingmen on the outside of a
        turn are not left behind; identical to the paper's in straight flight.
    speed_preview_s, lateral_preview_s : float
        With ``turn_feedforward`` and a leader on a route, the slot speed of eq. 10 and the
        turn lead angle use the leader's turn rate this far ahead on its route [s], so
        wingmen change speed (thrust-limited) and roll before the leader's turn.
    far_lead_s : float
        The far (oriented) route ends where the slot will be this long ahead, at the
        reference speed (lead pursuit) [s]; 0 ends it at the slot itself (Figure 7a).
    transit_height_step_m : float
        On the far (oriented) route each wingman flies at its slot height plus a distinct
        offset (multiples of this step, alternating above and below) so that converging
        routes cross at different heights [m]; 0 flies at the slot height (the paper).
    ground_speed_tau_s : float
        0 (the paper, still air): the speed of eq. 10 is commanded as the airspeed. > 0: it is
        a ground speed (what keeps a wingman on a slot moving with the leader's ground
        track) and the airspeed command adds the wingman's own airspeed minus ground
        speed, low-passed with this time constant [s]. In moving air an airspeed hold lets
        the ground speed follow every gust and the wind: eq. 10's k_1 d_L1 then settles a
        gust of u m/s at u / k_1 of along-track error (12 m per m/s at k_1 = 0.08).
    decision_filter_s : float
        The slot errors that decide (the layered join's capture, "assembled", a
        reconfiguration's end) are low-passed over this time [s]; 0 reads the raw errors
        (still air). Gusts swing wingmen about their slots for seconds: a raw worst-of-N
        error seldom stays under a tolerance of metres for the hold time.
    """

    near_enter_m: float = 60.0
    far_enter_m: float = 150.0
    delta_l_m: float = 150.0
    dk_rate_per_s: float = 0.1
    k1_per_s: float = 0.08
    k2: float = 0.8
    k_h: float = 1.0
    v_min_mps: float = 28.0
    v_max_mps: float = 50.0
    turn_feedforward: bool = True
    speed_preview_s: float = 4.0
    lateral_preview_s: float = 0.5
    transit_height_step_m: float = 40.0
    far_lead_s: float = 8.0
    ground_speed_tau_s: float = 0.0
    decision_filter_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("near_enter_m", "far_enter_m", "delta_l_m", "dk_rate_per_s", "v_min_mps", "v_max_mps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise FormationError(f"FormationParams.{name} must be finite and > 0, got {v!r}")
        for name in (
            "k1_per_s",
            "k2",
            "k_h",
            "transit_height_step_m",
            "speed_preview_s",
            "lateral_preview_s",
            "far_lead_s",
            "ground_speed_tau_s",
            "decision_filter_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise FormationError(f"FormationParams.{name} must be finite and >= 0, got {v!r}")
        if self.far_enter_m <= self.near_enter_m:
            raise FormationError(
                f"relay thresholds need far_enter_m > near_enter_m (hysteresis), got "
                f"near_enter_m={self.near_enter_m}, far_enter_m={self.far_enter_m}"
            )
        if self.v_max_mps <= self.v_min_mps:
            raise FormationError(f"v_max_mps ({self.v_max_mps}) must exceed v_min_mps ({self.v_min_mps})")
        if self.k_h > 1.0:
            raise FormationError(f"k_h must be within [0, 1], got {self.k_h}")


class RelaySwitch:
    """Two-threshold relay between the far and near strategies (no chattering).

    Far -> near when the error drops below ``near_enter_m``; near -> far only when it
    rises above ``far_enter_m``. Inside the band the mode holds.
    """

    def __init__(self, near_enter_m: float, far_enter_m: float, mode: str = "far"):
        if far_enter_m <= near_enter_m:
            raise FormationError(f"far_enter_m ({far_enter_m}) must exceed near_enter_m ({near_enter_m})")
        if mode not in MODES:
            raise FormationError(f"mode must be one of {MODES}, got {mode!r}")
        self.near_enter_m = near_enter_m
        self.far_enter_m = far_enter_m
        self.mode = mode
        self.switches = 0

    def update(self, error_m: float) -> str:
        """Feed the current horizontal slot error [m]; returns the mode."""
        if self.mode == "far" and error_m < self.near_enter_m:
            self.mode = "near"
            self.switches += 1
        elif self.mode == "near" and error_m > self.far_enter_m:
            self.mode = "far"
            self.switches += 1
        return self.mode


@dataclass
class GuidanceRoute:
    """A wingman's guidance route for one tick: what it hands to ``Autopilot.track_line``.

    Attributes
    ----------
    a_enu_m, b_enu_m : ndarray (3,)
        Start and end reference points [m] (the route runs a -> b).
    h_cmd_m : float
        Commanded height [m] (ENU up).
    v_cmd_mps : float
        Commanded speed [m/s], saturated to the envelope.
    mode : str
        ``far`` or ``near``.
    d_k : float
        Current route translation factor.
    error_m : float
        Horizontal distance to the slot [m].
    """

    a_enu_m: np.ndarray
    b_enu_m: np.ndarray
    h_cmd_m: float
    v_cmd_mps: float
    mode: str
    d_k: float
    error_m: float

    def set_height(self, h_m: float) -> None:
        """Fly this route at height ``h_m`` [m, ENU up]: the command and both reference points."""
        self.h_cmd_m = h_m
        self.a_enu_m = np.array([self.a_enu_m[0], self.a_enu_m[1], h_m])
        self.b_enu_m = np.array([self.b_enu_m[0], self.b_enu_m[1], h_m])


class WingmanGuidance:
    """Per-wingman induced-route generator: relay, d_k ramp, eqs. 7-10.

    Parameters
    ----------
    params : FormationParams
        Group tuning.
    """

    def __init__(self, params: FormationParams):
        self.params = params
        self.relay = RelaySwitch(params.near_enter_m, params.far_enter_m)
        self.d_k = 0.0

    @property
    def mode(self) -> str:
        return self.relay.mode

    def reset(self) -> None:
        """Start forming again (new slot or new leader): far mode, d_k = 0."""
        self.relay = RelaySwitch(self.params.near_enter_m, self.params.far_enter_m)
        self.d_k = 0.0

    def update(
        self,
        pos_enu_m: np.ndarray,
        speed_mps: float,
        course_rad: float,
        slot_enu_m: np.ndarray,
        ref_heading_rad: float,
        ref_speed_mps: float,
        dt_s: float,
        transit_dh_m: float = 0.0,
        lead_angle_rad: float = 0.0,
        speed_band_mps: tuple[float, float] | None = None,
    ) -> GuidanceRoute:
        """Guidance route for this tick.

        Parameters
        ----------
        pos_enu_m : ndarray (3,)
            Wingman position [m].
        speed_mps : float
            Wingman speed v_1 [m/s] (ground speed; the paper does not distinguish).
        course_rad : float
            Wingman course phi_1 [rad].
        slot_enu_m : ndarray (3,)
            Slot position from eq. 9 [m].
        ref_heading_rad, ref_speed_mps : float
            The phi_L and v_L of eqs. 7-8 and 10 [rad, m/s]: the leader's heading and
            speed, or, with ``turn_feedforward``, the course and speed of the slot point
            itself (:func:`slot_velocity`), which equal the leader's in straight flight.
        dt_s : float
            Guidance period [s] (d_k ramp).
        transit_dh_m : float
            Height offset from the slot on the far route [m] (see
            ``FormationParams.transit_height_step_m``).
        lead_angle_rad : float
            Rotation of the parallel route's direction about its base point
            ``x_1 + d_k (x_e - x_1)`` (CCW +) [rad]. While the leader turns at omega, a
            course loop ``omega_c = k_chi (chi_c - chi)`` lags a rotating line by
            omega / k_chi; leading the line by that angle makes the tracked course turn
            with the slot (a turn-rate feed-forward expressed in the route itself).
        speed_band_mps : (float, float), optional
            Ground-speed band eq. 10 is saturated to [m/s]: in moving air the airspeed band
            ``(v_min_mps, v_max_mps)`` mapped through the wind along the wingman's course
            (:func:`ground_speed_for_airspeed`). None: the airspeed band itself (still air).
        """
        p = self.params
        d = (float(slot_enu_m[0]) - float(pos_enu_m[0]), float(slot_enu_m[1]) - float(pos_enu_m[1]))
        err = math.hypot(d[0], d[1])
        prev = self.relay.mode
        mode = self.relay.update(err)
        overrun = False
        if mode == "near":
            if prev == "far":
                self.d_k = 0.0
            self.d_k = min(1.0, self.d_k + p.dk_rate_per_s * dt_s)
            a, b = parallel_route(
                pos_enu_m, slot_enu_m, ref_heading_rad + lead_angle_rad, self.d_k, p.delta_l_m, p.k_h
            )
            # The near route is parallel to the reference heading: along-route distance is
            # the slot error's component along that heading.
            d_l1 = d[0] * math.cos(ref_heading_rad) + d[1] * math.sin(ref_heading_rad)
        else:
            self.d_k = 0.0
            h_t = float(slot_enu_m[2]) + transit_dh_m
            along = d[0] * math.cos(ref_heading_rad) + d[1] * math.sin(ref_heading_rad)
            overrun = along < 0.0 and math.cos(course_rad - ref_heading_rad) > 0.0
            if overrun:
                # The slot is behind a wingman flying the formation's way: turning back on
                # the oriented route would cross the formation head-on. Fly the parallel
                # route through the slot instead (d_k = 1) and let eq. 10 slow it down
                # until the slot comes back to it.
                a, b = parallel_route(
                    pos_enu_m,
                    np.array([slot_enu_m[0], slot_enu_m[1], h_t]),
                    ref_heading_rad,
                    1.0,
                    p.delta_l_m,
                    p.k_h,
                )
                d_l1 = along
            else:
                # Oriented route from the wingman to where the slot will be far_lead_s ahead
                # (lead pursuit): a slot abeam is joined at a cut angle, not flown at
                # broadside through the aircraft in between.
                lead = p.far_lead_s * ref_speed_mps
                a = np.array([pos_enu_m[0], pos_enu_m[1], pos_enu_m[2]], dtype=float)
                h_b = float(pos_enu_m[2]) + p.k_h * (h_t - float(pos_enu_m[2]))
                b = np.array(
                    [
                        slot_enu_m[0] + lead * math.cos(ref_heading_rad),
                        slot_enu_m[1] + lead * math.sin(ref_heading_rad),
                        h_b,
                    ]
                )
                d_l1 = far_route_distance(d, ref_heading_rad)
        # Eq. 10's damping term compares speeds along the route being flown: the leader's
        # heading on the parallel route, the oriented route's bearing on the far one (a
        # wingman flying against the leader's heading towards its slot must not be told
        # to speed up by the leader-heading projection, which assumes alignment).
        ref = ref_heading_rad if (mode == "near" or overrun) else math.atan2(b[1] - a[1], b[0] - a[0])
        v = desired_speed(d_l1, ref_speed_mps, speed_mps, course_rad, ref, p.k1_per_s, p.k2)
        lo, hi = (p.v_min_mps, p.v_max_mps) if speed_band_mps is None else speed_band_mps
        v = min(hi, max(lo, v))
        return GuidanceRoute(a, b, float(b[2]), v, mode, self.d_k, err)


def closest_approach(dp_m: np.ndarray, dv_mps: np.ndarray, horizon_s: float) -> np.ndarray:
    """Relative positions at the straight-line closest approach within ``horizon_s``.

    Parameters
    ----------
    dp_m, dv_mps : ndarray (P, k)
        Relative positions [m] and velocities [m/s] of P pairs (k = 2 or 3 axes).
    horizon_s : float
        Look-ahead [s]: the approach time is clipped to [0, horizon_s] (0 when diverging).

    Returns
    -------
    ndarray (P, k)
        ``dp + dv t*`` [m], ``t* = clip(-dp.dv / |dv|^2, 0, horizon_s)``.
    """
    t_star = np.clip(
        -np.einsum("ij,ij->i", dp_m, dv_mps) / np.maximum(np.einsum("ij,ij->i", dv_mps, dv_mps), 1e-9),
        0.0,
        horizon_s,
    )
    return dp_m + dv_mps * t_star[:, None]


def far_route_distance(d_xy_m, leader_heading_rad: float) -> float:
    """The d_L1 of eq. 10 on the far (oriented) route [m].

    The along-heading gap plus the lateral gap still to close: a slot abeam or ahead
    asks for speed (the oriented route is longer than the along-heading gap), a slot
    behind asks for less, so a wingman ahead of its slot slows instead of racing head-on
    through the formation. Continuous in the error.
    """
    c, s = math.cos(leader_heading_rad), math.sin(leader_heading_rad)
    along = float(d_xy_m[0] * c + d_xy_m[1] * s)
    lateral = float(abs(-d_xy_m[0] * s + d_xy_m[1] * c))
    return along + lateral


def slot_velocity(
    leader_speed_mps: float, leader_heading_rad: float, leader_turn_rate_rps: float, slot: Slot
) -> tuple[float, float]:
    """Horizontal velocity of a slot point rigidly attached to a turning leader.

    Parameters
    ----------
    leader_speed_mps : float
        Leader speed along its heading [m/s].
    leader_heading_rad : float
        phi_L [rad].
    leader_turn_rate_rps : float
        d phi_L / dt, CCW positive [rad/s].
    slot : Slot

    Returns
    -------
    (course_rad, speed_mps) : tuple of float
        Course and ground speed of the slot point.

    Notes
    -----
    ``v_slot = v_L + omega x r``; with r resolved in the leader's (forward, left) axes as
    (-D_f, -D_w), the velocity in those axes is (v_L + omega D_w, -omega D_f): a slot on
    the outside of a turn moves faster, a slot behind swings outward.
    """
    fwd = leader_speed_mps + leader_turn_rate_rps * slot.d_w_m
    left = -leader_turn_rate_rps * slot.d_f_m
    return wrap_pi(leader_heading_rad + math.atan2(left, fwd)), float(math.hypot(fwd, left))


def slot_ground_speed(leader_speed_mps: float, leader_turn_rate_rps: float, slot: Slot) -> float:
    """Ground speed of a slot point on a turning leader [m/s] (see :func:`slot_velocity`)."""
    return slot_velocity(leader_speed_mps, 0.0, leader_turn_rate_rps, slot)[1]
