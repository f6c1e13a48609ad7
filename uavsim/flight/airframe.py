"""One UAV's 6-DOF flight model: a JSBSim instance of an uavsim airframe.

:class:`Airframe` is a thin facade over the ``uavsim/flight/jsbsim_*.py`` family, the only
modules that call JSBSim: :mod:`~uavsim.flight.jsbsim_fdm` (loading, the property tree and the
set-up writes), :mod:`~uavsim.flight.jsbsim_trim` (initial conditions, trim, linearisation),
:mod:`~uavsim.flight.jsbsim_air` (wind, turbulence, seed), :mod:`~uavsim.flight.jsbsim_state`
(the state readout) and :mod:`~uavsim.flight.jsbsim_checks` (crash / loss-of-control checks);
the gains file is read by :mod:`~uavsim.flight.airframe_config`. Between them they convert
between JSBSim's units and frames (ft, slug, deg, NED, psi from north clockwise) and uavsim's
(SI, local ENU about a :class:`~uavsim.core.frames.Origin`, paper heading from east
counter-clockwise). The stepping (:meth:`Airframe.advance`, the fleet loop's hot path) stays
here, with every getter, setter and check bound once at construction.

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

from collections.abc import Callable
from pathlib import Path

import numpy as np

from uavsim.core.aircraft import AIRCRAFT_DIR
from uavsim.core.frames import Origin
from uavsim.core.state import Commands, UAVState
from uavsim.flight.airframe_config import (
    AirframeConfig,
    AirframeError,
    AirframeMeta,
    gains_path,
    load_config,
)
from uavsim.flight.jsbsim_air import AirMass
from uavsim.flight.jsbsim_checks import (  # noqa: F401 - re-exported: part of this module's API
    CRASH_AGL_M,
    LOC_ALPHA_RAD,
    LOC_ALPHA_TIME_S,
    LOC_OVERSPEED_FACTOR,
    LOC_RATE_TIME_S,
    LOC_ROLL_RAD,
    LOC_ROLL_RATE_RPS,
    LOC_ROLL_TIME_S,
    LOC_STALL_ALPHA_RAD,
    LOC_STALL_FRACTION,
    LOC_STALL_TIME_S,
    LOC_YAW_RATE_RPS,
    FlightCheck,
    LossOfControl,
)
from uavsim.flight.jsbsim_fdm import JSBSimError, Properties, available_types, load_fdm
from uavsim.flight.jsbsim_state import STATE_PROPS, StateReadout
from uavsim.flight.jsbsim_state import EnuConverter as _EnuConverter  # noqa: F401 - tests use it
from uavsim.flight.jsbsim_trim import TrimError, Trimmer, linearize_fdm

#: Default JSBSim step [s] (120 Hz; the inner loops run at this rate).
DEFAULT_DT_S = 1.0 / 120.0
#: Speed floor of the guidance with the post-stall model: this many 1-g stall speeds.
POST_STALL_SPEED_FLOOR_FACTOR = 1.25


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
    checks : FlightCheck, optional
        The crash / loss-of-control checks; default :class:`LossOfControl` with this type's
        stall speed and speed band.

    Attributes
    ----------
    set_wind_enu : callable
        ``set_wind_enu(east_mps, north_mps, up_mps)``: the steady wind at this aircraft, ENU
        [m/s], held until changed; :meth:`AirMass.set_wind_enu
        <uavsim.flight.jsbsim_air.AirMass.set_wind_enu>` bound once (the fleet loop calls it
        every tick). :meth:`state` then reports JSBSim's total wind in ``UAVState.wind_enu_mps``.

    Raises
    ------
    AirframeError
        Unknown type, bad gains file or a JSBSim load failure.
    ValueError
        Bad ``dt_s``.
    """

    set_wind_enu: Callable[[float, float, float], None]

    def __init__(
        self,
        type_name: str,
        origin: Origin,
        dt_s: float = DEFAULT_DT_S,
        gains: dict | Path | None = None,
        checks: FlightCheck | None = None,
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

        self._fdm = load_fdm(type_name, self.dt_s)
        self._props = props = Properties(self._fdm, type_name)
        self._readout = StateReadout(origin)
        self._air = AirMass(props, self._readout, type_name)
        if checks is None:
            checks = LossOfControl(self.meta.stall_speed_eas_mps, self.meta.max_speed_mps)
        self._checks = checks
        self._state_nodes = [props.node(p) for p in STATE_PROPS]
        # Bound once (the hot path of advance()): one C++ call per property and tick, no lookups.
        self._state_getters = [n.get_double_value for n in self._state_nodes]
        self._cmd_nz = props.node("ap/nz-cmd-g")
        self._cmd_p = props.node("ap/roll-rate-cmd-rps")
        self._cmd_thr = props.node("ap/throttle-cmd-norm")
        self._cmd_setters = (
            self._cmd_nz.set_double_value,
            self._cmd_p.set_double_value,
            self._cmd_thr.set_double_value,
        )
        self._check = self._checks.check
        self._build_state = self._readout.build
        self.set_wind_enu = self._air.set_wind_enu
        self._trimmer = Trimmer(self._fdm, origin, self.meta, (self._cmd_nz, self._cmd_p, self._cmd_thr))
        props.apply_inner_gains(self.config.inner)
        props.check_schedule(self.config)

    # ------------------------------------------------------------------ metadata
    @classmethod
    def available_types(cls) -> list[str]:
        """Airframe types found under ``aircraft/`` (folders holding ``<name>/<name>.xml``)."""
        return available_types()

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

    @property
    def _random_seed(self) -> int | None:
        """The seed given to :meth:`set_random_seed`, None before."""
        return self._air.random_seed

    # ------------------------------------------------------------------ properties
    def get_property(self, name: str) -> float:
        """Read a JSBSim property (JSBSim units) — for tests and tuning (:class:`AirframeError` if absent)."""
        return self._props.get(name)

    def set_property(self, name: str, value: float) -> None:
        """Write a JSBSim property (JSBSim units) — for tests, tuning and fault injection.

        Writing NaN to ``fcs/aileron-cmd-norm`` injects a NaN into the equations of motion
        (it reaches the aileron through the inner loop), which :meth:`run` then catches.
        """
        self._props.set(name, value)

    def set_fuel_fraction(self, fraction: float) -> None:
        """Fill every fuel tank to ``fraction`` of what it holds at load (full) [0, 1].

        Call before :meth:`trim`, so the trim sees the lighter aircraft.
        """
        self._props.set_fuel_fraction(fraction)

    def set_mass_perturbation(self, mass_factor: float = 1.0, cg_shift_m: float = 0.0) -> None:
        """Scale the mass by ``mass_factor`` [-] and move the CG aft by ``cg_shift_m`` [m], before :meth:`trim`.

        See :meth:`Properties.set_mass_perturbation <uavsim.flight.jsbsim_fdm.Properties.set_mass_perturbation>`.
        """
        self._props.set_mass_perturbation(mass_factor, cg_shift_m)

    def apply_inner_gains(self, inner: dict[str, float]) -> None:
        """Write inner-loop gains to ``ap/gains/<name>`` (:class:`AirframeError` on an unknown name)."""
        self._props.apply_inner_gains(inner)

    def set_models(self, servo: bool = False, post_stall: bool = False, alpha_limiter: bool = False) -> None:
        """Select the FCS / aerodynamic models (call before :meth:`trim`; all False = the defaults).

        See :meth:`Properties.set_models <uavsim.flight.jsbsim_fdm.Properties.set_models>`.
        """
        self._props.set_models(servo, post_stall, alpha_limiter)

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
        try:
            tp = self._trimmer.trim(pos, yaw_rad, airspeed_mps)
        except ValueError:
            raise  # bad inputs, checked before JSBSim was touched: the old trim stands
        except BaseException:
            self._trimmed = False
            raise
        self.trim_throttle = tp.throttle
        self.trim_elevator = tp.elevator
        self.trim_alpha_rad = tp.alpha_rad
        self.trim_nz_g = tp.nz_g
        self._trimmed = True
        self._last_trim = (pos.copy(), float(yaw_rad), float(airspeed_mps))
        self.status = "ok"
        self.crash_reason = ""
        self._checks.reset()
        self._air.forget_wind()  # write the wind again after a (re-)trim
        self._readout.last = None
        self._readout.last = self.state()

    # ------------------------------------------------------------------ air mass
    def set_random_seed(self, seed: int) -> None:
        """Seed JSBSim's generator (``simulation/randomseed``), once, after :meth:`trim`.

        The one writer of the seed: the generator feeds the turbulence (:meth:`set_turbulence`)
        and the inner-loop sensor noise alike. Raises :class:`AirframeError` if a different
        seed was already set.
        """
        self._air.set_random_seed(seed)

    def set_turbulence(self, jsbsim_type: int, w20_mps: float, severity: int) -> None:
        """Switch on JSBSim's Milspec turbulence (``atmosphere/turb-type`` 3 Dryden, 4 Tustin).

        Its noise comes from JSBSim's generator: seed it with :meth:`set_random_seed`. See
        :meth:`AirMass.set_turbulence <uavsim.flight.jsbsim_air.AirMass.set_turbulence>`.
        """
        self._air.set_turbulence(jsbsim_type, w20_mps, severity)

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
        except JSBSimError as exc:
            self._crash(f"JSBSim error: {exc}")
            return self.status
        nodes = self._state_nodes
        reason = self._check(
            nodes[4].get_double_value(),
            nodes[15].get_double_value(),
            nodes[20].get_double_value(),
            nodes[8].get_double_value(),
            nodes[12].get_double_value(),
            nodes[16].get_double_value(),
            nodes[11].get_double_value(),
            nodes[13].get_double_value(),
            n_steps * self.dt_s,
        )
        if reason:
            self._crash(reason)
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
        except JSBSimError as exc:
            self._crash(f"JSBSim error: {exc}")
            return self.state()
        v = [g() for g in self._state_getters]
        reason = self._check(v[4], v[15], v[20], v[8], v[12], v[16], v[11], v[13], n_steps * self.dt_s)
        if reason:
            self._crash(reason)
            return self._readout.last_good(self.status)
        s = self._build_state(v, "ok")
        if s is None:
            self._crash("NaN in the flight state")
            return self._readout.last_good(self.status)
        return s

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
            return self._readout.last_good(self.status)
        s = self._build_state([g() for g in self._state_getters], self.status)
        if s is None:
            self._crash("NaN in the flight state")
            return self._readout.last_good(self.status)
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
        try:
            return linearize_fdm(self._fdm, open_loop)
        finally:
            self._fdm.set_dt(self.dt_s)
            self.trim(*self._last_trim)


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
