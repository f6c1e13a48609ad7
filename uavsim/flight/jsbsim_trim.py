"""Initial conditions, level trim and linearisation of one JSBSim airframe.

Part of the ``uavsim/flight/jsbsim_*.py`` family that calls JSBSim for
:class:`~uavsim.flight.airframe.Airframe`. The position and heading come in local ENU / paper
convention (0 = east, CCW +) and go to JSBSim's geodetic ICs and psi (0 = north, CW +) here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import jsbsim
import numpy as np

from uavsim.core.errors import ModelError
from uavsim.core.frames import M_TO_FT, Origin, yaw_enu_to_psi
from uavsim.flight.airframe_config import AirframeMeta
from uavsim.flight.jsbsim_checks import CRASH_AGL_M
from uavsim.flight.jsbsim_state import PropertyNode

_KTS_TO_MPS = 0.514444444


class TrimError(ModelError, RuntimeError):
    """JSBSim could not trim the airframe at the requested flight condition."""


@dataclass(frozen=True)
class TrimPoint:
    """The trimmed straight, level flight.

    Attributes
    ----------
    throttle : float
        Throttle lever [0, 1].
    elevator : float
        Elevator plus pitch trim command, normalised [-1, 1].
    alpha_rad : float
        Angle of attack [rad].
    nz_g : float
        Body-axis load factor [g] (slightly below 1: thrust and drag have body-z components
        at non-zero alpha).
    """

    throttle: float
    elevator: float
    alpha_rad: float
    nz_g: float


class Trimmer:
    """Places one aircraft and trims it wings level, then closes the inner loops about the trim.

    Parameters
    ----------
    fdm : jsbsim.FGFDMExec
        The loaded instance.
    origin : Origin
        Scenario origin; the ground is at ``origin.h_m``.
    meta : AirframeMeta
        The type's metadata (its speed band for error messages).
    commands : tuple of 3 PropertyNode
        The inner-loop command nodes ``ap/nz-cmd-g``, ``ap/roll-rate-cmd-rps``,
        ``ap/throttle-cmd-norm``, set to the trim when the loops close.
    """

    def __init__(
        self,
        fdm: Any,
        origin: Origin,
        meta: AirframeMeta,
        commands: tuple[PropertyNode, PropertyNode, PropertyNode],
    ) -> None:
        self.fdm = fdm
        self.origin = origin
        self.meta = meta
        self._commands = commands

    def trim(self, pos: np.ndarray, yaw_rad: float, airspeed_mps: float) -> TrimPoint:
        """Trim at ENU position ``pos`` [m], heading ``yaw_rad`` [rad, paper], true airspeed [m/s].

        Leaves the loops engaged (``ap/engaged`` = 1) with the trim as their commands.

        Raises
        ------
        TrimError
            If JSBSim finds no trim, or one with throttle / elevator out of range.
        ValueError
            On non-finite or non-positive inputs, or a start too close to the ground.
        """
        type_name = self.meta.type_name
        if not (np.all(np.isfinite(pos)) and math.isfinite(yaw_rad) and math.isfinite(airspeed_mps)):
            raise ValueError("trim: position, yaw and airspeed must be finite")
        if airspeed_mps <= 0.0:
            raise ValueError(f"trim: airspeed must be positive, got {airspeed_mps}")
        if pos[2] <= 5.0 * CRASH_AGL_M:
            raise ValueError(f"trim: height above ground {pos[2]:.1f} m is too low to start airborne")
        fdm = self.fdm
        lat, lon, h = self.origin.enu_to_geodetic(pos[0], pos[1], pos[2])
        fdm["ap/engaged"] = 0.0
        fdm["ic/terrain-elevation-ft"] = self.origin.h_m * M_TO_FT
        fdm["ic/lat-geod-deg"] = lat
        fdm["ic/long-gc-deg"] = lon
        fdm["ic/h-sl-ft"] = h * M_TO_FT
        fdm["ic/psi-true-deg"] = math.degrees(yaw_enu_to_psi(yaw_rad))
        fdm["ic/vt-kts"] = airspeed_mps / _KTS_TO_MPS
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/phi-deg"] = 0.0
        fdm["ic/beta-deg"] = 0.0
        for p in ("ic/p-rad_sec", "ic/q-rad_sec", "ic/r-rad_sec"):
            fdm[p] = 0.0
        for p in (
            "fcs/elevator-cmd-norm",
            "fcs/pitch-trim-cmd-norm",
            "fcs/aileron-cmd-norm",
            "fcs/rudder-cmd-norm",
        ):
            fdm[p] = 0.0
        fdm["fcs/throttle-cmd-norm"] = 0.5
        fdm["propulsion/magneto_cmd"] = 3
        try:
            fdm.run_ic()
            fdm["propulsion/set-running"] = -1
            fdm["simulation/do_simple_trim"] = 1
        except jsbsim.TrimFailureError as exc:
            raise TrimError(
                f"{type_name}: no level trim at {airspeed_mps:.1f} m/s TAS, "
                f"{pos[2]:.0f} m above ground ({exc}); the airframe flies "
                f"{self.meta.min_speed_mps:.0f}-{self.meta.max_speed_mps:.0f} m/s"
            ) from exc
        except jsbsim.BaseError as exc:
            raise TrimError(f"{type_name}: JSBSim failed while trimming: {exc}") from exc
        tp = TrimPoint(
            throttle=float(fdm["fcs/throttle-cmd-norm"]),
            elevator=float(fdm["fcs/elevator-cmd-norm"] + fdm["fcs/pitch-trim-cmd-norm"]),
            alpha_rad=float(fdm["aero/alpha-rad"]),
            nz_g=float(fdm["accelerations/Nz"]),
        )
        if not (0.0 <= tp.throttle <= 1.0) or not (-1.0 < tp.elevator < 1.0):
            raise TrimError(
                f"{type_name}: trim at {airspeed_mps:.1f} m/s needs throttle "
                f"{tp.throttle:.2f} / elevator {tp.elevator:.2f} outside their range"
            )
        # Close the loops about the trim point: the trim stays in fcs/*-cmd-norm as feed-forward.
        nz, p_cmd, thr = self._commands
        nz.set_double_value(tp.nz_g)
        p_cmd.set_double_value(0.0)
        thr.set_double_value(tp.throttle)
        fdm["ap/engaged"] = 1.0
        return tp


def linearize_fdm(
    fdm: Any, open_loop: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, tuple[str, ...]]]:
    """``jsbsim.FGLinearization`` about the current (trimmed) state.

    Parameters
    ----------
    fdm : jsbsim.FGFDMExec
        A trimmed instance; its step is 0 afterwards and its state perturbed (the caller
        restores both, see :meth:`uavsim.flight.airframe.Airframe.linearize`).
    open_loop : bool
        Inner loops open (``ap/engaged`` = 0) or closed.

    Returns
    -------
    A, B, C, D : ndarray
        State-space matrices in JSBSim's units and names (ft, rad, s).
    names : dict
        ``{"x": state names, "u": input names, "y": output names}``.
    """
    fdm["ap/engaged"] = 0.0 if open_loop else 1.0
    lin = jsbsim.FGLinearization(fdm)
    a, b, c, d = (np.array(m) for m in lin.state_space)
    names = {"x": tuple(lin.x_names), "u": tuple(lin.u_names), "y": tuple(lin.y_names)}
    return a, b, c, d, names


__all__ = ["TrimError", "TrimPoint", "Trimmer", "linearize_fdm"]
