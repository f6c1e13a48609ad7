"""One UAV's 6-DOF flight model: a JSBSim instance of an uavsim airframe.

This is the only module that imports :mod:`jsbsim`. It converts between JSBSim's units and
frames (ft, slug, deg, NED, psi from north clockwise) and uavsim's (SI, local ENU about a
:class:`~uavsim.core.frames.Origin`, paper heading from east counter-clockwise).

The inner loops (nz -> elevator, roll rate -> aileron, yaw damper -> rudder, throttle) live in
``aircraft/systems/uav_fcs.xml`` and run at every JSBSim step; this wrapper writes their inputs
(``ap/nz-cmd-g``, ``ap/roll-rate-cmd-rps``, ``ap/throttle-cmd-norm``) and their gains
(``ap/gains/*`` from ``aircraft/<type>/gains.toml``).

Typical use::

    af = Airframe("ew_uav", origin)
    af.trim(np.array([0.0, 0.0, 2000.0]), yaw_rad=0.0, airspeed_mps=40.0)
    af.set_commands(Commands(nz_g=af.trim_nz_g, roll_rate_rps=0.0, throttle=af.trim_throttle))
    status = af.run(6)          # one 20 Hz guidance period at dt = 1/120 s
    s = af.state()
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from math import atan2 as _atan2
from math import cos as _cos
from math import hypot as _hypot
from math import isfinite as _isfinite
from math import radians as _radians
from math import sin as _sin
from math import sqrt as _sqrt
from pathlib import Path
from typing import Any

import jsbsim
import numpy as np

from uavsim.core.aircraft import AIRCRAFT_DIR
from uavsim.core.errors import ModelError
from uavsim.core.frames import FT_TO_M, LBS_TO_KG, M_TO_FT, Origin, psi_to_yaw_enu, yaw_enu_to_psi
from uavsim.core.state import Commands, UAVState
from uavsim.flight.schedule import GainSchedule

#: Default JSBSim step [s] (120 Hz; the inner loops run at this rate).
DEFAULT_DT_S = 1.0 / 120.0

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
#: Speed floor of the guidance with the post-stall model: this many 1-g stall speeds.
POST_STALL_SPEED_FLOOR_FACTOR = 1.25

_KTS_TO_MPS = 0.514444444
_SILENCED = False


class _EnuConverter:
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


class AirframeError(ModelError, RuntimeError):
    """An airframe type cannot be found or loaded, or its gains file is invalid."""


class TrimError(ModelError, RuntimeError):
    """JSBSim could not trim the airframe at the requested flight condition."""


@dataclass(frozen=True)
class AirframeMeta:
    """Per-type metadata from the ``[meta]`` table of ``aircraft/<type>/gains.toml``.

    Attributes
    ----------
    type_name : str
        Airframe type, e.g. ``"ew_uav"``.
    uav_class : str
        Mission class, ``"A"`` (electronic warfare) or ``"B"`` (strike).
    stall_speed_eas_mps : float
        1-g wings-level stall speed, equivalent airspeed at maximum gross mass [m/s].
    cruise_speed_mps : float
        Design cruise true airspeed at 2000 m [m/s].
    min_speed_mps, max_speed_mps : float
        Commandable true-airspeed band [m/s].
    max_bank_rad : float
        Bank limit of the guidance loops [rad].
    nz_min_g, nz_max_g : float
        Normal-overload command limits [g].
    cruise_fuel_flow_kg_s : float or None
        Fuel flow in level flight at ``cruise_speed_mps`` and 2000 m [kg/s] (for range
        estimates); None if the file does not state it.
    """

    type_name: str
    uav_class: str
    stall_speed_eas_mps: float
    cruise_speed_mps: float
    min_speed_mps: float
    max_speed_mps: float
    max_bank_rad: float
    nz_min_g: float
    nz_max_g: float
    cruise_fuel_flow_kg_s: float | None = None


@dataclass
class AirframeConfig:
    """Contents of one ``gains.toml``: metadata, inner-loop gains and guidance gains.

    Attributes
    ----------
    meta : AirframeMeta
    inner : dict[str, float]
        Inner-loop gains, written to ``ap/gains/<name>``.
    guidance : dict[str, float]
        Outer-loop gains (see :class:`uavsim.flight.guidance.GuidanceGains`).
    schedule : GainSchedule or None
        The ``[schedule]`` tables (issue 18), whether active or not.
    """

    meta: AirframeMeta
    inner: dict[str, float] = field(default_factory=dict)
    guidance: dict[str, float] = field(default_factory=dict)
    schedule: GainSchedule | None = None

    @property
    def active_schedule(self) -> GainSchedule | None:
        """The gain schedule when ``[inner] schedule = 1`` switches it on, else None."""
        return self.schedule if self.inner.get("schedule", 0.0) > 0.5 else None


def gains_path(type_name: str) -> Path:
    """Path of the gains / metadata file of an airframe type."""
    return AIRCRAFT_DIR / type_name / "gains.toml"


def load_config(type_name: str, gains: dict | Path | str | None = None) -> AirframeConfig:
    """Read an airframe's gains file.

    Parameters
    ----------
    type_name : str
        Airframe type.
    gains : dict, Path, str or None
        ``None`` reads ``aircraft/<type>/gains.toml``; a path reads that file; a dict with
        optional ``inner`` / ``guidance`` / ``meta`` tables overrides entries of the default file.

    Raises
    ------
    AirframeError
        If the file is missing or malformed.
    """
    base_file = gains_path(type_name)
    data = _read_toml(base_file, type_name)
    if isinstance(gains, (str, Path)):
        data = _read_toml(Path(gains), type_name)
    elif isinstance(gains, dict):
        for table in ("meta", "inner", "guidance"):
            if table in gains:
                if not isinstance(gains[table], dict):
                    raise AirframeError(f"{type_name}: gains override [{table}] must be a table")
                data.setdefault(table, {}).update(gains[table])
        unknown = set(gains) - {"meta", "inner", "guidance"}
        if unknown:
            raise AirframeError(f"{type_name}: unknown gains tables {sorted(unknown)}")
    elif gains is not None:
        raise AirframeError(f"{type_name}: gains must be a dict, a path or None, not {type(gains).__name__}")
    try:
        m = data["meta"]
        meta = AirframeMeta(
            type_name=type_name,
            uav_class=str(m["class"]),
            stall_speed_eas_mps=float(m["stall_speed_eas_mps"]),
            cruise_speed_mps=float(m["cruise_speed_mps"]),
            min_speed_mps=float(m["min_speed_mps"]),
            max_speed_mps=float(m["max_speed_mps"]),
            max_bank_rad=float(m["max_bank_rad"]),
            nz_min_g=float(m["nz_min_g"]),
            nz_max_g=float(m["nz_max_g"]),
            cruise_fuel_flow_kg_s=(
                float(m["cruise_fuel_flow_kg_s"]) if "cruise_fuel_flow_kg_s" in m else None
            ),
        )
        inner = {str(k): float(v) for k, v in data.get("inner", {}).items()}
        guidance = {str(k): float(v) for k, v in data.get("guidance", {}).items()}
        schedule = GainSchedule.from_mapping(data["schedule"]) if "schedule" in data else None
    except (KeyError, TypeError, ValueError) as exc:
        raise AirframeError(f"{type_name}: bad gains file {base_file}: {exc!r}") from exc
    if inner.get("schedule", 0.0) > 0.5 and schedule is None:
        raise AirframeError(f"{type_name}: [inner] schedule = 1 but the gains file has no [schedule] table")
    return AirframeConfig(meta=meta, inner=inner, guidance=guidance, schedule=schedule)


def _read_toml(path: Path, type_name: str) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise AirframeError(f"airframe {type_name!r}: gains file {path} not found") from exc
    except tomllib.TOMLDecodeError as exc:
        raise AirframeError(f"airframe {type_name!r}: gains file {path} is not valid TOML: {exc}") from exc


# Properties read by state(), in this order (one node lookup each, cached per instance).
_STATE_PROPS = (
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
        "uavsim.core.state.UAVState fields were reordered; update uavsim.flight.airframe.state()"
    )


class Airframe:
    """A JSBSim 6-DOF model of one uavsim airframe with its inner loops.

    Parameters
    ----------
    type_name : str
        Airframe type, a folder of ``aircraft/`` (see :meth:`available_types`).
    origin : Origin
        Scenario origin of the local ENU frame; the ground is at ``origin.h_m``.
    dt_s : float
        JSBSim step [s]; the inner loops run at ``1 / dt_s`` (>= 100 Hz).
    gains : dict, Path or None
        Gains override, see :func:`load_config`.

    Raises
    ------
    AirframeError
        Unknown type, bad gains file or a JSBSim load failure.
    ValueError
        Bad ``dt_s``.
    """

    def __init__(
        self, type_name: str, origin: Origin, dt_s: float = DEFAULT_DT_S, gains: dict | Path | None = None
    ) -> None:
        if not (0.0 < dt_s <= 0.01):
            raise ValueError(f"dt_s must be in (0, 0.01] s (inner loops need >= 100 Hz), got {dt_s}")
        types = self.available_types()
        if type_name not in types:
            raise AirframeError(f"unknown airframe type {type_name!r}; available: {types}")
        self.type_name = type_name
        self.origin = origin
        self.dt_s = float(dt_s)
        self.config = load_config(type_name, gains)
        self.meta = self.config.meta
        self.status = "ok"
        self.trim_throttle = 0.0
        self.trim_elevator = 0.0
        self.trim_alpha_rad = 0.0
        self.trim_nz_g = 1.0
        self.crash_reason = ""
        self._trimmed = False
        self._last_trim: tuple[np.ndarray, float, float] | None = None
        self._last_state: UAVState | None = None
        self._full_fuel_lbs: dict[int, float] = {}
        self._roll_excess_s = 0.0
        self._alpha_excess_s = 0.0
        self._stall_s = 0.0
        self._rate_excess_s = 0.0
        self._enu = _EnuConverter(origin)
        #: Set once a wind or turbulence is applied: state() then reports the total wind.
        self._wind_nodes: tuple[Any, Any, Any] | None = None
        self._wind_set_nodes: tuple[Any, Any, Any] | None = None
        self._wind_last: tuple[float, float, float] | None = None
        self._random_seed: int | None = None

        _silence_jsbsim()
        fdm = jsbsim.FGFDMExec(str(AIRCRAFT_DIR))
        fdm.set_aircraft_path(".")
        fdm.set_engine_path("engine")
        fdm.set_systems_path("systems")
        try:
            ok = fdm.load_model(type_name)
        except jsbsim.BaseError as exc:
            raise AirframeError(f"JSBSim could not load airframe {type_name!r}: {exc}") from exc
        if not ok:
            raise AirframeError(f"JSBSim could not load airframe {type_name!r} from {AIRCRAFT_DIR}")
        fdm.disable_output()
        fdm.set_dt(self.dt_s)
        self._fdm = fdm
        pm = fdm.get_property_manager()
        self._pm = pm
        self._nodes: dict[str, Any] = {}
        self._state_nodes = [self._node(p) for p in _STATE_PROPS]
        # The nodes' getters bound once: one C++ call per property and tick, no lookups.
        self._state_getters = [n.get_double_value for n in self._state_nodes]
        self._cmd_nz = self._node("ap/nz-cmd-g")
        self._cmd_p = self._node("ap/roll-rate-cmd-rps")
        self._cmd_thr = self._node("ap/throttle-cmd-norm")
        self._cmd_setters = (
            self._cmd_nz.set_double_value,
            self._cmd_p.set_double_value,
            self._cmd_thr.set_double_value,
        )
        self.apply_inner_gains(self.config.inner)
        self._check_schedule()

    def _check_schedule(self) -> None:
        """The JSBSim tables must be the ones generated from this gains file's ``[schedule]``."""
        sched = self.config.active_schedule
        if sched is None:
            return
        node = self._pm.get_node("ap/schedule/checksum", False)
        have = node.get_double_value() if node is not None else math.nan
        if have != sched.checksum():
            raise AirframeError(
                f"{self.type_name}: aircraft/{self.type_name}/gain_schedule.xml was not generated from "
                f"this gains file's [schedule] (checksum {have} != {sched.checksum()}); regenerate both "
                f"with `uavsim tune {self.type_name} --envelope --install` or set [inner] schedule = 0"
            )

    # ------------------------------------------------------------------ metadata
    @classmethod
    def available_types(cls) -> list[str]:
        """Airframe types found under ``aircraft/`` (folders holding ``<name>/<name>.xml``)."""
        return sorted(
            p.name for p in AIRCRAFT_DIR.iterdir() if p.is_dir() and (p / f"{p.name}.xml").is_file()
        )

    @property
    def stall_speed_mps(self) -> float:
        """1-g stall speed, equivalent airspeed at max gross mass [m/s] (from gains.toml)."""
        return self.meta.stall_speed_eas_mps

    @property
    def cruise_speed_mps(self) -> float:
        """Design cruise true airspeed [m/s] (from gains.toml)."""
        return self.meta.cruise_speed_mps

    @property
    def sim_time_s(self) -> float:
        """JSBSim sim time [s]."""
        return self._fdm.get_sim_time()

    # ------------------------------------------------------------------ properties
    def _node(self, name: str):
        node = self._nodes.get(name)
        if node is None:
            node = self._pm.get_node(name, False)
            if node is None:
                raise AirframeError(f"{self.type_name}: JSBSim property {name!r} does not exist")
            self._nodes[name] = node
        return node

    def get_property(self, name: str) -> float:
        """Read a JSBSim property (JSBSim units) — for tests and tuning.

        Raises
        ------
        AirframeError
            If the property does not exist.
        """
        return self._node(name).get_double_value()

    def set_property(self, name: str, value: float) -> None:
        """Write a JSBSim property (JSBSim units) — for tests, tuning and fault injection.

        Writing NaN to ``fcs/aileron-cmd-norm`` injects a NaN into the equations of motion
        (it reaches the aileron through the inner loop), which :meth:`run` then catches.
        """
        node = self._pm.get_node(name, False)
        if node is None:
            raise AirframeError(f"{self.type_name}: JSBSim property {name!r} does not exist")
        self._fdm.set_property_value(name, float(value))

    def set_fuel_fraction(self, fraction: float) -> None:
        """Fill every fuel tank to ``fraction`` of what it holds at load (full) [0, 1].

        Call before :meth:`trim`, so the trim sees the lighter aircraft.
        """
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"fuel fraction must be within [0, 1], got {fraction}")
        i = 0
        while (node := self._pm.get_node(f"propulsion/tank[{i}]/contents-lbs", False)) is not None:
            full = self._full_fuel_lbs.setdefault(i, node.get_double_value())
            node.set_double_value(fraction * full)
            i += 1

    def set_mass_perturbation(self, mass_factor: float = 1.0, cg_shift_m: float = 0.0) -> None:
        """Scale the mass and move the CG with the weightless ``uncertainty`` point mass.

        The point mass gets ``(mass_factor - 1)`` times the current weight (negative for a
        lighter aircraft) at the station that moves the CG aft by ``cg_shift_m``; the moments
        of inertia change only by that point mass's own share (the uncertainty sweep of issue
        18). Call after :meth:`set_fuel_fraction` and before :meth:`trim`.

        Parameters
        ----------
        mass_factor : float
            New mass / current mass [-], in (0.5, 2).
        cg_shift_m : float
            Aft CG shift (JSBSim structural +x) [m]; needs ``mass_factor != 1``.

        Raises
        ------
        AirframeError
            If the airframe XML has no point mass.
        ValueError
            On a factor out of range, or a CG shift without a mass change.
        """
        if not 0.5 < mass_factor < 2.0:
            raise ValueError(f"mass_factor must be in (0.5, 2), got {mass_factor}")
        w_node = self._pm.get_node("inertia/pointmass-weight-lbs[0]", False)
        x_node = self._pm.get_node("inertia/pointmass-location-X-inches[0]", False)
        if w_node is None or x_node is None:
            raise AirframeError(f"{self.type_name}: the airframe XML has no uncertainty point mass")
        w_node.set_double_value(0.0)
        self._fdm.run_ic()  # mass properties of the unperturbed aircraft
        w0 = self._fdm["inertia/weight-lbs"]
        x0 = self._fdm["inertia/cg-x-in"]
        dw = (mass_factor - 1.0) * w0
        if dw == 0.0:
            if cg_shift_m != 0.0:
                raise ValueError("a CG shift needs a mass change (the point mass moves the CG)")
            return
        # (w0 x0 + dw xp) / (w0 + dw) = x0 + shift
        x_node.set_double_value(x0 + cg_shift_m * M_TO_FT * 12.0 * (w0 + dw) / dw)
        w_node.set_double_value(dw)

    def apply_inner_gains(self, inner: dict[str, float]) -> None:
        """Write inner-loop gains to ``ap/gains/<name>``.

        Raises
        ------
        AirframeError
            If a name is not a gain declared by the inner-loop system.
        """
        for name, value in inner.items():
            prop = f"ap/gains/{name}"
            if self._pm.get_node(prop, False) is None:
                raise AirframeError(
                    f"{self.type_name}: unknown inner-loop gain {name!r} (no property {prop})"
                )
            self._fdm.set_property_value(prop, float(value))

    # ------------------------------------------------------------------ set-up
    def trim(self, pos_enu_m, yaw_rad: float, airspeed_mps: float) -> None:
        """Place the aircraft and trim it in straight, level, wings-level flight.

        Parameters
        ----------
        pos_enu_m : array_like, shape (3,)
            Position in local ENU [m]; ``u`` is height above the origin (= above ground).
        yaw_rad : float
            Heading, paper convention (0 = east, CCW +) [rad].
        airspeed_mps : float
            True airspeed [m/s].

        Raises
        ------
        TrimError
            If JSBSim finds no trim (too slow / fast for the airframe, or too low).
        ValueError
            On non-finite or non-positive inputs.
        """
        pos = np.asarray(pos_enu_m, dtype=float).reshape(3)
        if not (np.all(np.isfinite(pos)) and math.isfinite(yaw_rad) and math.isfinite(airspeed_mps)):
            raise ValueError("trim: position, yaw and airspeed must be finite")
        if airspeed_mps <= 0.0:
            raise ValueError(f"trim: airspeed must be positive, got {airspeed_mps}")
        if pos[2] <= 5.0 * CRASH_AGL_M:
            raise ValueError(f"trim: height above ground {pos[2]:.1f} m is too low to start airborne")
        fdm = self._fdm
        self._trimmed = False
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
                f"{self.type_name}: no level trim at {airspeed_mps:.1f} m/s TAS, "
                f"{pos[2]:.0f} m above ground ({exc}); the airframe flies "
                f"{self.meta.min_speed_mps:.0f}-{self.meta.max_speed_mps:.0f} m/s"
            ) from exc
        except jsbsim.BaseError as exc:
            raise TrimError(f"{self.type_name}: JSBSim failed while trimming: {exc}") from exc
        self.trim_throttle = float(fdm["fcs/throttle-cmd-norm"])
        self.trim_elevator = float(fdm["fcs/elevator-cmd-norm"] + fdm["fcs/pitch-trim-cmd-norm"])
        self.trim_alpha_rad = float(fdm["aero/alpha-rad"])
        # Body-axis load factor of the trimmed level flight: slightly below 1 because thrust
        # and drag have body-z components at non-zero alpha.
        self.trim_nz_g = float(fdm["accelerations/Nz"])
        if not (0.0 <= self.trim_throttle <= 1.0) or not (-1.0 < self.trim_elevator < 1.0):
            raise TrimError(
                f"{self.type_name}: trim at {airspeed_mps:.1f} m/s needs throttle "
                f"{self.trim_throttle:.2f} / elevator {self.trim_elevator:.2f} outside their range"
            )
        # Close the loops about the trim point: the trim stays in fcs/*-cmd-norm as feed-forward.
        self._cmd_nz.set_double_value(self.trim_nz_g)
        self._cmd_p.set_double_value(0.0)
        self._cmd_thr.set_double_value(self.trim_throttle)
        fdm["ap/engaged"] = 1.0
        self._trimmed = True
        self._last_trim = (pos.copy(), float(yaw_rad), float(airspeed_mps))
        self.status = "ok"
        self.crash_reason = ""
        self._roll_excess_s = 0.0
        self._alpha_excess_s = 0.0
        self._stall_s = 0.0
        self._rate_excess_s = 0.0
        self._wind_last = None  # write the wind again after a (re-)trim
        self._last_state = None
        self._last_state = self.state()

    # ------------------------------------------------------------------ models
    def set_models(self, servo: bool = False, post_stall: bool = False, alpha_limiter: bool = False) -> None:
        """Select the FCS / aerodynamic models (call before :meth:`trim`; all False = the defaults).

        Parameters
        ----------
        servo : bool
            Surfaces and throttle through the servo actuators of ``uav_fcs.xml`` (rate limit,
            lag, transport delay, backlash) instead of ideal 40 rad/s lags.
        post_stall : bool
            Post-stall aerodynamic increments (tables to +-90 deg alpha, pitch break,
            alpha-dependent roll damping and aileron power).
        alpha_limiter : bool
            The pitch loop's alpha limiter (``ap/gains/alpha-limit-rad``).
        """
        fdm = self._fdm
        fdm["ap/servo-model"] = 1.0 if servo else 0.0
        fdm["ap/post-stall"] = 1.0 if post_stall else 0.0
        fdm["ap/alpha-limiter"] = 1.0 if alpha_limiter else 0.0

    # ------------------------------------------------------------------ air mass
    def set_wind_enu(self, east_mps: float, north_mps: float, up_mps: float) -> None:
        """Set the steady wind of the air mass at this aircraft, ENU [m/s] (held until changed).

        JSBSim adds its own turbulence (:meth:`set_turbulence`) on top. After the first call,
        :meth:`state` reports JSBSim's total wind (as of the last step) in ``UAVState.wind_enu_mps``.
        :meth:`trim` trims in still air (JSBSim's trim ignores the wind), so a caller ramps the
        wind in after the trim (:class:`uavsim.flight.environment.WindField` does).
        """
        w = (east_mps, north_mps, up_mps)
        if w == self._wind_last:  # a steady wind: nothing to write
            return
        self._wind_last = w
        nodes = self._wind_set_nodes
        if nodes is None:
            nodes = self._wind_set_nodes = (
                self._node("atmosphere/wind-north-fps"),
                self._node("atmosphere/wind-east-fps"),
                self._node("atmosphere/wind-down-fps"),
            )
            self._enable_wind_report()
        nodes[0].set_double_value(north_mps * M_TO_FT)
        nodes[1].set_double_value(east_mps * M_TO_FT)
        nodes[2].set_double_value(-up_mps * M_TO_FT)

    def set_random_seed(self, seed: int) -> None:
        """Seed JSBSim's generator (``simulation/randomseed``), once, after :meth:`trim`.

        The one writer of the seed: the generator feeds the turbulence (:meth:`set_turbulence`)
        and the inner-loop sensor noise alike, so the same seed gives the same noise in both.

        Raises
        ------
        AirframeError
            If a different seed was already set.
        """
        seed = int(seed)
        if self._random_seed is not None and self._random_seed != seed:
            raise AirframeError(f"{self.type_name}: JSBSim's random seed is already {self._random_seed}")
        self._random_seed = seed
        self._fdm["simulation/randomseed"] = seed

    def set_turbulence(self, jsbsim_type: int, w20_mps: float, severity: int) -> None:
        """Switch on JSBSim's Milspec turbulence (``atmosphere/turb-type`` 3 Dryden, 4 Tustin).

        Its noise comes from JSBSim's generator: seed it with :meth:`set_random_seed`.

        Parameters
        ----------
        jsbsim_type : int
            ``atmosphere/turb-type``.
        w20_mps : float
            Wind speed at 20 ft [m/s], the MIL-F-8785C low-altitude intensity.
        severity : int
            Probability-of-exceedance index 0-7 (``atmosphere/turbulence/milspec/severity``).
        """
        fdm = self._fdm
        fdm["atmosphere/turb-type"] = int(jsbsim_type)
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w20_mps * M_TO_FT
        fdm["atmosphere/turbulence/milspec/severity"] = int(severity)
        self._enable_wind_report()

    def _enable_wind_report(self) -> None:
        if self._wind_nodes is None:
            self._wind_nodes = (
                self._node("atmosphere/total-wind-north-fps"),
                self._node("atmosphere/total-wind-east-fps"),
                self._node("atmosphere/total-wind-down-fps"),
            )

    # ------------------------------------------------------------------ stepping
    def set_commands(self, cmd: Commands) -> None:
        """Write inner-loop commands (held until the next call).

        Parameters
        ----------
        cmd : Commands
            nz [g], roll rate [rad/s], throttle [0, 1] (clipped by the FCS).
        """
        self._cmd_nz.set_double_value(cmd.nz_g)
        self._cmd_p.set_double_value(cmd.roll_rate_rps)
        self._cmd_thr.set_double_value(cmd.throttle)

    def run(self, n_steps: int) -> str:
        """Advance ``n_steps`` JSBSim steps (a no-op once crashed) and return the status.

        Crash checks (ground, NaN, loss of control) run once per call, so keep a block short
        (one guidance period). Physical faults end the aircraft as ``crashed``; they never raise.
        """
        if self.status != "ok":
            return self.status
        if not self._trimmed:
            raise AirframeError(f"{self.type_name}: call trim() before run()")
        run = self._fdm.run
        try:
            for _ in range(n_steps):
                run()
        except jsbsim.BaseError as exc:
            self._crash(f"JSBSim error: {exc}")
            return self.status
        self._check_block(n_steps * self.dt_s)
        return self.status

    def advance(self, n_steps: int, cmd: Commands | None = None) -> UAVState:
        """:meth:`set_commands` (if ``cmd``), :meth:`run` ``n_steps``, then :meth:`state`.

        The same result as those three calls, cheaper: the fleet loop's step, where the crash
        checks and the state share a single read of the JSBSim properties. A crashed or
        ended aircraft ignores ``cmd``.
        """
        if self.status != "ok" or not self._trimmed:
            self.run(n_steps)  # no-op / raises exactly as run() does
            return self.state()
        if cmd is not None:
            set_nz, set_p, set_thr = self._cmd_setters
            set_nz(cmd.nz_g)
            set_p(cmd.roll_rate_rps)
            set_thr(cmd.throttle)
        run = self._fdm.run
        try:
            for _ in range(n_steps):
                run()
        except jsbsim.BaseError as exc:
            self._crash(f"JSBSim error: {exc}")
            return self.state()
        v = [g() for g in self._state_getters]
        self._check_flight(v[4], v[15], v[20], v[8], v[12], n_steps * self.dt_s)
        if self.status == "ok":
            self._check_departure(v[16], v[11], v[13], n_steps * self.dt_s)
        if self.status != "ok":
            return self.state()
        return self._state_from(v)

    def _check_block(self, block_s: float) -> None:
        nodes = self._state_nodes
        self._check_flight(
            nodes[4].get_double_value(),
            nodes[15].get_double_value(),
            nodes[20].get_double_value(),
            nodes[8].get_double_value(),
            nodes[12].get_double_value(),
            block_s,
        )
        if self.status == "ok":
            self._check_departure(
                nodes[16].get_double_value(),
                nodes[11].get_double_value(),
                nodes[13].get_double_value(),
                block_s,
            )

    def _check_departure(self, alpha: float, p: float, r: float, block_s: float) -> None:
        """Loss of control from alpha [rad] and body rates [rad/s]: a held stall or a spin / departure."""
        if alpha > LOC_ALPHA_RAD or alpha < -LOC_ALPHA_RAD:
            self._alpha_excess_s += block_s
            if self._alpha_excess_s >= LOC_ALPHA_TIME_S:
                self._crash(
                    f"loss of control: stalled, alpha {math.degrees(alpha):.0f} deg for {self._alpha_excess_s:.1f} s"
                )
                return
        else:
            self._alpha_excess_s = 0.0
        if alpha > LOC_STALL_ALPHA_RAD or alpha < -LOC_STALL_ALPHA_RAD:
            self._stall_s += block_s
            if self._stall_s >= LOC_STALL_TIME_S:
                self._crash(
                    f"loss of control: stalled, alpha beyond {math.degrees(LOC_STALL_ALPHA_RAD):.0f} deg"
                )
                return
        elif self._stall_s > 0.0:
            self._stall_s = max(0.0, self._stall_s - 0.5 * block_s)
        if abs(r) > LOC_YAW_RATE_RPS or abs(p) > LOC_ROLL_RATE_RPS:
            self._rate_excess_s += block_s
            if self._rate_excess_s >= LOC_RATE_TIME_S:
                self._crash(
                    f"loss of control: departure / spin (p {p:.1f}, r {r:.1f} rad/s for {self._rate_excess_s:.1f} s)"
                )
        else:
            self._rate_excess_s = 0.0

    def _check_flight(
        self, agl_ft: float, vt_fps: float, ve_fps: float, phi: float, q: float, block_s: float
    ) -> None:
        """Crash checks on AGL [ft], true / equivalent airspeed [ft/s], bank, pitch rate [rad(/s)]."""
        agl_m = agl_ft * FT_TO_M
        vt_mps = vt_fps * FT_TO_M
        ve_mps = ve_fps * FT_TO_M
        if not (_isfinite(agl_m) and _isfinite(vt_mps) and _isfinite(phi) and _isfinite(q)):
            self._crash("NaN in the flight state")
        elif agl_m <= CRASH_AGL_M:
            self._crash(f"ground contact (AGL {agl_m:.1f} m)")
        elif ve_mps < LOC_STALL_FRACTION * self.meta.stall_speed_eas_mps:
            self._crash(
                f"loss of control: airspeed {ve_mps:.1f} m/s EAS below {LOC_STALL_FRACTION:.1f} x stall"
            )
        elif vt_mps > LOC_OVERSPEED_FACTOR * self.meta.max_speed_mps:
            self._crash(f"loss of control: airspeed {vt_mps:.1f} m/s")
        elif abs(phi) > LOC_ROLL_RAD:
            self._roll_excess_s += block_s
            if self._roll_excess_s >= LOC_ROLL_TIME_S:
                self._crash(
                    f"loss of control: |roll| > {math.degrees(LOC_ROLL_RAD):.0f} deg "
                    f"for {self._roll_excess_s:.1f} s"
                )
        else:
            self._roll_excess_s = 0.0

    def _crash(self, reason: str) -> None:
        self.status = "crashed"
        self.crash_reason = reason

    def state(self) -> UAVState:
        """Current state in SI / local ENU / paper heading.

        After a crash, returns the last good state (the last one built while ``ok``) with
        ``status = "crashed"``.
        """
        if not self._trimmed:
            raise AirframeError(f"{self.type_name}: call trim() before state()")
        if self.status != "ok":
            return self._last_good_state()
        return self._state_from([g() for g in self._state_getters])

    def _last_good_state(self) -> UAVState:
        last = self._last_state if self._last_state is not None else UAVState()
        if last.status != self.status:
            last = replace(last, status=self.status)
            self._last_state = last
        return last

    def _state_from(self, v: list[float]) -> UAVState:
        """The state from the values of :data:`_STATE_PROPS` (JSBSim units), or a crash on NaN."""
        if not _isfinite(sum(v)):  # NaN or inf anywhere
            self._crash("NaN in the flight state")
            return self._last_good_state()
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
        wn = self._wind_nodes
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
            self.status,
            wind,
        )
        self._last_state = s
        return s

    # ------------------------------------------------------------------ analysis
    def linearize(
        self, open_loop: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, tuple[str, ...]]]:
        """Linearise JSBSim about the trim point with ``jsbsim.FGLinearization``.

        Parameters
        ----------
        open_loop : bool
            True: inner loops open (``ap/engaged`` = 0), so the inputs ``ThtlCmd, DaCmd, DeCmd,
            DrCmd`` drive throttle and surfaces directly — the bare airframe, for designing the
            inner loops. False: loops closed, the same inputs act as feed-forward trims.

        Returns
        -------
        A, B, C, D : ndarray
            State-space matrices in JSBSim's units and names (ft, rad, s).
        names : dict
            ``{"x": state names, "u": input names, "y": output names}``.

        Raises
        ------
        AirframeError
            If the aircraft has not been trimmed.

        Notes
        -----
        A set-up tool, not for use in flight: FGLinearization perturbs the state and leaves the
        step at 0, so afterwards the step is restored and the last trim is flown again (sim
        time restarts at 0).
        """
        if not self._trimmed or self._last_trim is None:
            raise AirframeError(f"{self.type_name}: trim() before linearize()")
        self._fdm["ap/engaged"] = 0.0 if open_loop else 1.0
        try:
            lin = jsbsim.FGLinearization(self._fdm)
            a, b, c, d = (np.array(m) for m in lin.state_space)
            names = {"x": tuple(lin.x_names), "u": tuple(lin.u_names), "y": tuple(lin.y_names)}
        finally:
            self._fdm.set_dt(self.dt_s)
            self.trim(*self._last_trim)
        return a, b, c, d, names


def _silence_jsbsim() -> None:
    """Keep JSBSim quiet: no start-up banner, no console messages below FATAL.

    Trim failures ("Sorry, wdot doesn't appear to be trimmable") are logged by JSBSim at ERROR
    level and also raised as exceptions, which this module turns into :class:`TrimError` with
    a clear message; the console copy is noise in batch runs. The logger is thread-local in
    JSBSim, so it is set for every new instance.
    """
    global _SILENCED
    if not _SILENCED:
        jsbsim.FGJSBBase().debug_lvl = 0
        _SILENCED = True
    jsbsim.set_logger(jsbsim.DefaultLogger(jsbsim.LogLevel.FATAL))


__all__ = [
    "AIRCRAFT_DIR",
    "DEFAULT_DT_S",
    "Airframe",
    "AirframeConfig",
    "AirframeError",
    "AirframeMeta",
    "TrimError",
    "gains_path",
    "load_config",
]
