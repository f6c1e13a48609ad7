"""The flight state of one airframe from JSBSim's property values: SI, local ENU, paper heading.

:data:`STATE_PROPS` names the JSBSim properties the airframe reads once per block (bound
getters, one C++ call each); :class:`StateReadout` turns those values (ft, ft/s, deg, NED,
psi from north) into a :class:`~uavsim.core.state.UAVState` (m, m/s, ENU, yaw from east
counter-clockwise). Pure arithmetic apart from the wind nodes it is handed, so it is tested
without JSBSim.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields, replace
from math import atan2 as _atan2
from math import cos as _cos
from math import hypot as _hypot
from math import isfinite as _isfinite
from math import radians as _radians
from math import sin as _sin
from math import sqrt as _sqrt
from typing import Protocol

import numpy as np

from uavsim.core.frames import FT_TO_M, LBS_TO_KG, Origin, psi_to_yaw_enu
from uavsim.core.state import UAVState


class PropertyNode(Protocol):
    """A JSBSim property node (``FGPropertyNode``): what the airframe parts use of it."""

    def get_double_value(self) -> float:
        """The property's value (JSBSim units)."""
        ...

    def set_double_value(self, value: float) -> bool:
        """Write the property (JSBSim units)."""
        ...


class EnuConverter:
    """Geodetic (WGS-84) -> local ENU about an :class:`Origin`, in plain floats.

    Same transformation as :meth:`Origin.geodetic_to_enu` (pymap3d) at a fraction of its
    cost; ``state()`` runs it for every UAV at the guidance rate. Tested against pymap3d.
    """

    _A = 6378137.0
    _E2 = 6.69437999014e-3

    def __init__(self, origin: Origin) -> None:
        lat0 = math.radians(origin.lat_deg)
        lon0 = math.radians(origin.lon_deg)
        self._sl, self._cl = math.sin(lat0), math.cos(lat0)
        self._so, self._co = math.sin(lon0), math.cos(lon0)
        self._x0, self._y0, self._z0 = self._ecef(lat0, lon0, origin.h_m)

    def _ecef(self, lat: float, lon: float, h: float) -> tuple[float, float, float]:
        sl = math.sin(lat)
        cl = math.cos(lat)
        n = self._A / math.sqrt(1.0 - self._E2 * sl * sl)
        return ((n + h) * cl * math.cos(lon), (n + h) * cl * math.sin(lon), (n * (1.0 - self._E2) + h) * sl)

    def __call__(self, lat_deg: float, lon_deg: float, h_m: float) -> tuple[float, float, float]:
        # _ecef inlined (the same operations in the same order): this runs per UAV per tick.
        lat = _radians(lat_deg)
        lon = _radians(lon_deg)
        s = _sin(lat)
        n = self._A / _sqrt(1.0 - self._E2 * s * s)
        nhc = (n + h_m) * _cos(lat)
        dx = nhc * _cos(lon) - self._x0
        dy = nhc * _sin(lon) - self._y0
        dz = (n * (1.0 - self._E2) + h_m) * s - self._z0
        sl, cl, so, co = self._sl, self._cl, self._so, self._co
        t = co * dx + so * dy
        return (-so * dx + co * dy, -sl * t + cl * dz, cl * t + sl * dz)


# Properties read by state(), in this order (one node lookup each, cached per instance).
STATE_PROPS = (
    "simulation/sim-time-sec",  # 0
    "position/lat-geod-deg",  # 1
    "position/long-gc-deg",  # 2
    "position/geod-alt-ft",  # 3
    "position/h-agl-ft",  # 4
    "velocities/v-north-fps",  # 5
    "velocities/v-east-fps",  # 6
    "velocities/v-down-fps",  # 7
    "attitude/phi-rad",  # 8
    "attitude/theta-rad",  # 9
    "attitude/psi-rad",  # 10
    "velocities/p-rad_sec",  # 11
    "velocities/q-rad_sec",  # 12
    "velocities/r-rad_sec",  # 13
    "accelerations/Nz",  # 14
    "velocities/vt-fps",  # 15
    "aero/alpha-rad",  # 16
    "aero/beta-rad",  # 17
    "propulsion/total-fuel-lbs",  # 18
    "ap/throttle-lever-norm",  # 19 (the lever, same scale as Commands.throttle)
    "velocities/ve-fps",  # 20
)

# state() builds UAVState positionally (a third cheaper than by keyword, per UAV per tick);
# this guard turns a reordering of its fields into an import error instead of swapped values.
_UAVSTATE_FIELDS = (
    "t_s",
    "pos_enu_m",
    "vel_enu_mps",
    "lat_deg",
    "lon_deg",
    "alt_msl_m",
    "alt_agl_m",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "course_rad",
    "p_rps",
    "q_rps",
    "r_rps",
    "nz_g",
    "airspeed_mps",
    "groundspeed_mps",
    "alpha_rad",
    "beta_rad",
    "fuel_kg",
    "throttle",
    "status",
    "wind_enu_mps",
)
if tuple(f.name for f in fields(UAVState))[: len(_UAVSTATE_FIELDS)] != _UAVSTATE_FIELDS:
    raise ImportError(
        "uavsim.core.state.UAVState fields were reordered; update uavsim.flight.jsbsim_state.StateReadout.build()"
    )


class StateReadout:
    """Builds the :class:`UAVState` of one aircraft from the values of :data:`STATE_PROPS`.

    Parameters
    ----------
    origin : Origin
        Scenario origin of the local ENU frame.

    Attributes
    ----------
    wind_nodes : tuple of 3 PropertyNode or None
        JSBSim's total wind north / east / down [ft/s], once a wind or turbulence is applied;
        None: still air (``UAVState.wind_enu_mps`` is zero).
    last : UAVState or None
        The last state built (the last good one: a NaN builds none).
    """

    def __init__(self, origin: Origin) -> None:
        self._enu = EnuConverter(origin)
        self.wind_nodes: tuple[PropertyNode, PropertyNode, PropertyNode] | None = None
        self.last: UAVState | None = None

    def build(self, v: Sequence[float], status: str) -> UAVState | None:
        """The state from the values of :data:`STATE_PROPS` (JSBSim units), in their order.

        Parameters
        ----------
        v : sequence of float
            One value per entry of :data:`STATE_PROPS`.
        status : str
            ``UAVState.status`` of the result.

        Returns
        -------
        UAVState or None
            None on a NaN or infinity anywhere in ``v`` (the caller's crash); otherwise the
            state, also kept as :attr:`last`.
        """
        if not _isfinite(sum(v)):  # NaN or inf anywhere
            return None
        (
            t_s,
            lat,
            lon,
            h_ft,
            agl_ft,
            vn_fps,
            ve_fps,
            vd_fps,
            phi,
            theta,
            psi,
            p,
            q,
            r,
            nz,
            vt_fps,
            alpha,
            beta,
            fuel_lbs,
            throttle,
            _,
        ) = v
        h_m = h_ft * FT_TO_M
        e, n, u = self._enu(lat, lon, h_m)
        vn, ve, vd = vn_fps * FT_TO_M, ve_fps * FT_TO_M, vd_fps * FT_TO_M
        wn = self.wind_nodes
        if wn is None:
            wind = np.zeros(3)
        else:
            wind = np.array(
                (
                    wn[1].get_double_value() * FT_TO_M,
                    wn[0].get_double_value() * FT_TO_M,
                    -wn[2].get_double_value() * FT_TO_M,
                )
            )
        # Positional, in the order checked against _UAVSTATE_FIELDS at import.
        s = UAVState(
            t_s,
            np.array((e, n, u)),
            np.array((ve, vn, -vd)),
            lat,
            lon,
            h_m,
            agl_ft * FT_TO_M,
            phi,
            theta,
            psi_to_yaw_enu(psi),
            _atan2(vn, ve),
            p,
            q,
            r,
            nz,
            vt_fps * FT_TO_M,
            _hypot(vn, ve),
            alpha,
            beta,
            fuel_lbs * LBS_TO_KG,
            throttle,
            status,
            wind,
        )
        self.last = s
        return s

    def last_good(self, status: str) -> UAVState:
        """The last state built (an empty one if none), re-labelled with ``status``."""
        last = self.last if self.last is not None else UAVState()
        if last.status != status:
            last = replace(last, status=status)
            self.last = last
        return last


__all__ = ["STATE_PROPS", "EnuConverter", "PropertyNode", "StateReadout"]
