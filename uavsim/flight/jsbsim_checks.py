"""Crash and loss-of-control checks of one airframe, on JSBSim's flight-state values.

Pure arithmetic on the values the airframe reads once per guidance block (JSBSim units: ft,
ft/s, rad, rad/s), so it runs without JSBSim and is tested on its own. The thresholds below
are the airframe's crash rules; :class:`LossOfControl` keeps the timers of the held
conditions between blocks.
"""

from __future__ import annotations

import math
from math import isfinite as _isfinite
from typing import Protocol

from uavsim.core.frames import FT_TO_M

#: Crash when the aircraft is this close to the ground [m].
CRASH_AGL_M = 1.0
#: Crash when |roll| stays above this bank [rad] for :data:`LOC_ROLL_TIME_S`.
LOC_ROLL_RAD = math.radians(100.0)
LOC_ROLL_TIME_S = 2.0
#: Crash when the equivalent airspeed falls below this fraction of the stall speed.
LOC_STALL_FRACTION = 0.6
#: Crash when the true airspeed exceeds this many times the top of the cruise band.
LOC_OVERSPEED_FACTOR = 2.5
#: Loss of control from the flow and the rates, not only the airspeed: a stall held (|alpha|
#: beyond this, well past the CL peak at 14-15 deg) for :data:`LOC_ALPHA_TIME_S`, or a spin /
#: departure (|yaw rate| or |roll rate| beyond these) for :data:`LOC_RATE_TIME_S`.
LOC_ALPHA_RAD = math.radians(25.0)
LOC_ALPHA_TIME_S = 2.0
#: ... or flown past the CL peak (|alpha| beyond this) for :data:`LOC_STALL_TIME_S` of stalled
#: time, counted by a leaky accumulator (half-rate decay below it, so a stall that comes and
#: goes is caught too).
LOC_STALL_ALPHA_RAD = math.radians(17.0)
LOC_STALL_TIME_S = 5.0
LOC_YAW_RATE_RPS = 1.2
LOC_ROLL_RATE_RPS = 3.5
LOC_RATE_TIME_S = 1.5


class FlightCheck(Protocol):
    """What :class:`~uavsim.flight.airframe.Airframe` needs of its crash checks."""

    def reset(self) -> None:
        """Forget the timers of held conditions (a new trim)."""
        ...

    def check(
        self,
        agl_ft: float,
        vt_fps: float,
        ve_fps: float,
        phi: float,
        q: float,
        alpha: float,
        p: float,
        r: float,
        block_s: float,
    ) -> str:
        """The crash reason after one block, or ``""`` while the aircraft flies on."""
        ...


class LossOfControl:
    """Ground contact, NaN, speed limits and held bank / stall / spin conditions of one aircraft.

    Parameters
    ----------
    stall_speed_eas_mps : float
        1-g stall speed, equivalent airspeed [m/s].
    max_speed_mps : float
        Top of the commandable true-airspeed band [m/s].
    """

    def __init__(self, stall_speed_eas_mps: float, max_speed_mps: float) -> None:
        self.stall_speed_eas_mps = float(stall_speed_eas_mps)
        self.max_speed_mps = float(max_speed_mps)
        self.roll_excess_s = 0.0
        self.alpha_excess_s = 0.0
        self.stall_s = 0.0
        self.rate_excess_s = 0.0

    def reset(self) -> None:
        """Forget the timers of held conditions (a new trim)."""
        self.roll_excess_s = 0.0
        self.alpha_excess_s = 0.0
        self.stall_s = 0.0
        self.rate_excess_s = 0.0

    def check(
        self,
        agl_ft: float,
        vt_fps: float,
        ve_fps: float,
        phi: float,
        q: float,
        alpha: float,
        p: float,
        r: float,
        block_s: float,
    ) -> str:
        """Run every check on the state after a block of ``block_s`` [s].

        Parameters
        ----------
        agl_ft : float
            Height above ground [ft].
        vt_fps, ve_fps : float
            True and equivalent airspeed [ft/s].
        phi, q : float
            Bank [rad] and pitch rate [rad/s].
        alpha, p, r : float
            Angle of attack [rad], roll and yaw rate [rad/s].
        block_s : float
            Length of the block just flown [s] (the timers' increment).

        Returns
        -------
        str
            The crash reason, ``""`` when the aircraft flies on. The flight checks (ground,
            NaN, speed, bank) come first; the departure checks (alpha, rates) run only when
            those pass.
        """
        # One call per aircraft and block (the fleet loop's hot path): both groups inline.
        agl_m = agl_ft * FT_TO_M
        vt_mps = vt_fps * FT_TO_M
        ve_mps = ve_fps * FT_TO_M
        if not (_isfinite(agl_m) and _isfinite(vt_mps) and _isfinite(phi) and _isfinite(q)):
            return "NaN in the flight state"
        if agl_m <= CRASH_AGL_M:
            return f"ground contact (AGL {agl_m:.1f} m)"
        if ve_mps < LOC_STALL_FRACTION * self.stall_speed_eas_mps:
            return f"loss of control: airspeed {ve_mps:.1f} m/s EAS below {LOC_STALL_FRACTION:.1f} x stall"
        if vt_mps > LOC_OVERSPEED_FACTOR * self.max_speed_mps:
            return f"loss of control: airspeed {vt_mps:.1f} m/s"
        if abs(phi) > LOC_ROLL_RAD:
            self.roll_excess_s += block_s
            if self.roll_excess_s >= LOC_ROLL_TIME_S:
                return (
                    f"loss of control: |roll| > {math.degrees(LOC_ROLL_RAD):.0f} deg "
                    f"for {self.roll_excess_s:.1f} s"
                )
        else:
            self.roll_excess_s = 0.0
        if alpha > LOC_ALPHA_RAD or alpha < -LOC_ALPHA_RAD:
            self.alpha_excess_s += block_s
            if self.alpha_excess_s >= LOC_ALPHA_TIME_S:
                return f"loss of control: stalled, alpha {math.degrees(alpha):.0f} deg for {self.alpha_excess_s:.1f} s"
        else:
            self.alpha_excess_s = 0.0
        if alpha > LOC_STALL_ALPHA_RAD or alpha < -LOC_STALL_ALPHA_RAD:
            self.stall_s += block_s
            if self.stall_s >= LOC_STALL_TIME_S:
                return f"loss of control: stalled, alpha beyond {math.degrees(LOC_STALL_ALPHA_RAD):.0f} deg"
        elif self.stall_s > 0.0:
            self.stall_s = max(0.0, self.stall_s - 0.5 * block_s)
        if abs(r) > LOC_YAW_RATE_RPS or abs(p) > LOC_ROLL_RATE_RPS:
            self.rate_excess_s += block_s
            if self.rate_excess_s >= LOC_RATE_TIME_S:
                return f"loss of control: departure / spin (p {p:.1f}, r {r:.1f} rad/s for {self.rate_excess_s:.1f} s)"
        else:
            self.rate_excess_s = 0.0
        return ""


__all__ = [
    "CRASH_AGL_M",
    "FlightCheck",
    "LOC_ALPHA_RAD",
    "LOC_ALPHA_TIME_S",
    "LOC_OVERSPEED_FACTOR",
    "LOC_RATE_TIME_S",
    "LOC_ROLL_RAD",
    "LOC_ROLL_RATE_RPS",
    "LOC_ROLL_TIME_S",
    "LOC_STALL_ALPHA_RAD",
    "LOC_STALL_FRACTION",
    "LOC_STALL_TIME_S",
    "LOC_YAW_RATE_RPS",
    "LossOfControl",
]
