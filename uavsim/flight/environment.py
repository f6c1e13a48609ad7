"""The air mass: mean wind with shear, discrete 1-cosine gusts, and the turbulence settings.

Pure model (no JSBSim): :class:`WindField` gives the deterministic wind at a point and time
(mean wind from the ``[environment]`` section, its height profile, and the gusts active
there); :func:`turbulence_setting` maps a MIL-F-8785C intensity to the parameters of
JSBSim's own Milspec turbulence model, which :class:`uavsim.flight.airframe.Airframe` writes
(the airframe wrapper is the only module that talks to JSBSim). The fleet loop sets each
aircraft's wind once per guidance block from this module.

Frames and conventions: ENU [m, m/s] about the scenario origin; height ``u`` is above the
(flat) ground. Scenario directions are meteorological (the direction the wind blows FROM,
clockwise from true north, degrees), converted here once into ENU vectors.

References
----------
MIL-F-8785C (1980), section 3.7 "Atmospheric disturbances", and MIL-HDBK-1797 (1997),
section 4.9.1 and appendix A: the low-altitude intensity is set by the wind speed at 20 ft,
W20 = 15 / 30 / 45 kt for light / moderate / severe turbulence, and at medium / high altitude
by the probability-of-exceedance curves of Fig. 7 (8785C), 1e-2 / 1e-3 / 1e-5 for light /
moderate / severe, which JSBSim indexes as severity 3 / 4 / 6 (``FGWinds``). Scale lengths
(Dryden: L_u = 2 L_v = 2 L_w = 1750 ft above 2000 ft; h / (0.177 + 0.000823 h)^1.2 below
1000 ft) are computed by JSBSim from the aircraft's height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavsim.flight.turbulence_field import SCALE_LENGTH_M, sigma_mps

_KT_TO_MPS = 0.514444444

#: MIL-F-8785C intensity -> (W20 [m/s], JSBSim severity = probability-of-exceedance index).
MILSPEC_TURBULENCE: dict[str, tuple[float, int]] = {
    "none": (0.0, 0),
    "light": (15.0 * _KT_TO_MPS, 3),  # W20 15 kt, P(exceed) 1e-2
    "moderate": (30.0 * _KT_TO_MPS, 4),  # W20 30 kt, P(exceed) 1e-3
    "severe": (45.0 * _KT_TO_MPS, 6),  # W20 45 kt, P(exceed) 1e-5
}

#: JSBSim ``atmosphere/turb-type`` values (FGWinds::tType: none, standard, culp, milspec, tustin).
JSBSIM_TURB_TYPE = {"dryden": 3, "tustin": 4}

#: ``turbulence_model`` of the one turbulence field shared by all aircraft.
FIELD_MODEL = "field"

#: The mean wind rises linearly from zero over this time [s] after the start: JSBSim trims
#: in still air, and a step of the full wind would jump the airspeed by the wind speed.
WIND_RAMP_S = 10.0


@dataclass(frozen=True)
class TurbulenceSetting:
    """Parameters of JSBSim's Milspec turbulence for one aircraft.

    Attributes
    ----------
    jsbsim_type : int
        ``atmosphere/turb-type`` (3 Dryden, 4 Tustin; 0 none).
    w20_mps : float
        Wind speed at 20 ft [m/s] (low-altitude intensity).
    severity : int
        Probability-of-exceedance index 0-7 (medium / high altitude intensity).

    Notes
    -----
    The noise comes from JSBSim's generator, seeded once per aircraft by the fleet
    (:func:`uavsim.flight.fleet.jsbsim_seed`), the one owner of ``simulation/randomseed``.
    """

    jsbsim_type: int
    w20_mps: float
    severity: int


def turbulence_setting(level: str, model: str) -> TurbulenceSetting | None:
    """JSBSim turbulence parameters for a MIL-F-8785C ``level``, or None for ``"none"``.

    None also for the shared ``"field"`` model (:mod:`uavsim.flight.turbulence_field`), which
    JSBSim does not fly: the fleet adds it to the wind it writes.

    Raises
    ------
    ValueError
        Unknown level or model.
    """
    if level not in MILSPEC_TURBULENCE:
        raise ValueError(f"unknown turbulence level {level!r}")
    if model not in JSBSIM_TURB_TYPE and model != FIELD_MODEL:
        raise ValueError(f"unknown turbulence model {model!r}")
    if level == "none" or model == FIELD_MODEL:  # the field is flown through the wind, not JSBSim
        return None
    w20, sev = MILSPEC_TURBULENCE[level]
    return TurbulenceSetting(JSBSIM_TURB_TYPE[model], w20, sev)


def from_direction_to_enu(from_deg: float) -> tuple[float, float]:
    """Unit ENU (east, north) vector a wind blowing FROM ``from_deg`` (clockwise from north) goes to."""
    a = math.radians(from_deg)
    return (-math.sin(a), -math.cos(a))


@dataclass(frozen=True)
class _Gust:
    t0: float
    dur: float
    e: float  # peak ENU components [m/s]
    n: float
    u: float
    cx: float | None
    cy: float | None
    r2: float


class WindField:
    """Mean wind (with shear) plus 1-cosine gusts, from an ``[environment]`` spec.

    Parameters
    ----------
    spec : EnvironmentSpec
        The scenario's ``[environment]`` section (:mod:`uavsim.core.specs.environment`).
    """

    def __init__(self, spec: Any) -> None:
        self.spec = spec
        self.speed_mps = float(spec.wind_speed_mps)
        self._dir = from_direction_to_enu(spec.wind_from_deg)
        prof = spec.wind_profile
        self._kind = prof.kind
        self._href = float(prof.reference_height_m)
        self._exp = float(prof.exponent)
        self._h = np.asarray(prof.heights_m, dtype=float)
        self._f = np.asarray(prof.factors, dtype=float)
        gusts = []
        for g in spec.gusts:
            de, dn = from_direction_to_enu(g.from_deg)
            cx, cy = (
                (None, None)
                if g.center_enu_m is None
                else (float(g.center_enu_m[0]), float(g.center_enu_m[1]))
            )
            gusts.append(
                _Gust(
                    g.start_s,
                    g.duration_s,
                    g.amplitude_mps * de,
                    g.amplitude_mps * dn,
                    g.vertical_mps,
                    cx,
                    cy,
                    g.radius_m * g.radius_m,
                )
            )
        self._gusts = tuple(gusts)
        #: From this sim time [s] on the wind is the same everywhere and at every later time
        #: (uniform profile, ramp over, every gust ended), so it need not be set again; inf when
        #: the profile makes it depend on height.
        self.steady_after_s = (
            max([WIND_RAMP_S] + [g.t0 + g.dur for g in self._gusts]) if self._kind == "uniform" else math.inf
        )

    def profile_factor(self, h_agl_m: float) -> float:
        """Wind speed at height ``h_agl_m`` [m] as a multiple of ``wind_speed_mps``."""
        if self._kind == "uniform":
            return 1.0
        if self._kind == "power":
            h = h_agl_m if h_agl_m > 0.5 else 0.5
            return (h / self._href) ** self._exp
        return float(np.interp(h_agl_m, self._h, self._f))

    def mean_wind_enu(self, h_agl_m: float) -> tuple[float, float, float]:
        """Mean (forecast) wind at a height above ground [m], ENU [m/s]; no gusts, no turbulence."""
        s = self.speed_mps * self.profile_factor(h_agl_m)
        return (s * self._dir[0], s * self._dir[1], 0.0)

    def gust_enu(self, t_s: float, e_m: float, n_m: float) -> tuple[float, float, float]:
        """Sum of the 1-cosine gusts active at time ``t_s`` [s] and point (east, north) [m], ENU [m/s]."""
        ge = gn = gu = 0.0
        for g in self._gusts:
            x = t_s - g.t0
            if x < 0.0 or x > g.dur:
                continue
            if g.cx is not None and (e_m - g.cx) ** 2 + (n_m - g.cy) ** 2 > g.r2:  # type: ignore[operator]
                continue
            k = 0.5 * (1.0 - math.cos(2.0 * math.pi * x / g.dur))
            ge += k * g.e
            gn += k * g.n
            gu += k * g.u
        return (ge, gn, gu)

    def wind_enu(self, t_s: float, pos_enu_m: Any) -> tuple[float, float, float]:
        """Deterministic wind (mean + gusts) at ``pos_enu_m`` [m] and ``t_s`` [s], ENU [m/s].

        The mean part ramps in over the first :data:`WIND_RAMP_S` seconds.
        """
        e, n, u = float(pos_enu_m[0]), float(pos_enu_m[1]), float(pos_enu_m[2])
        me, mn, mu = self.mean_wind_enu(u)
        if t_s < WIND_RAMP_S:
            k = t_s / WIND_RAMP_S if t_s > 0.0 else 0.0
            me, mn = k * me, k * mn
        if not self._gusts:
            return (me, mn, mu)
        ge, gn, gu = self.gust_enu(t_s, e, n)
        return (me + ge, mn + gn, mu + gu)

    def _field_summary(self) -> dict[str, Any]:
        """The shared field's scale and its intensity at 1000 m (only when it is flown)."""
        sp = self.spec
        if sp.turbulence_model != FIELD_MODEL or sp.turbulence == "none":
            return {}
        return {
            "turbulence_scale_m": round(SCALE_LENGTH_M, 3),
            "turbulence_sigma_at_1000m_mps": round(float(sigma_mps(sp.turbulence, 1000.0)), 4),
        }

    def summary(self) -> dict[str, Any]:
        """The ``environment`` block of ``summary.json``: what was flown."""
        sp = self.spec
        prof = sp.wind_profile
        w20, sev = MILSPEC_TURBULENCE[sp.turbulence]
        e, n = self._dir
        return {
            "wind_speed_mps": sp.wind_speed_mps,
            "wind_from_deg": sp.wind_from_deg,
            "wind_to_enu_unit": [round(e, 9), round(n, 9)],
            "wind_profile": {
                "kind": prof.kind,
                "reference_height_m": prof.reference_height_m,
                "exponent": prof.exponent,
                "heights_m": list(prof.heights_m),
                "factors": list(prof.factors),
            },
            "turbulence": sp.turbulence,
            "turbulence_model": sp.turbulence_model,
            "turbulence_w20_mps": round(w20, 6),
            "turbulence_severity": sev,
            **self._field_summary(),
            "gusts": [
                {
                    "start_s": g.start_s,
                    "duration_s": g.duration_s,
                    "amplitude_mps": g.amplitude_mps,
                    "from_deg": g.from_deg,
                    "vertical_mps": g.vertical_mps,
                    "center_enu_m": None if g.center_enu_m is None else list(g.center_enu_m),
                    "radius_m": g.radius_m,
                }
                for g in sp.gusts
            ],
        }


__all__ = [
    "FIELD_MODEL",
    "JSBSIM_TURB_TYPE",
    "MILSPEC_TURBULENCE",
    "TurbulenceSetting",
    "WindField",
    "from_direction_to_enu",
    "turbulence_setting",
]
