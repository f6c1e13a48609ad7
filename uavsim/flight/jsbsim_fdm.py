"""Loading one JSBSim instance of an uavsim airframe, and its property tree.

With :mod:`uavsim.flight.jsbsim_trim` this is where uavsim calls JSBSim (the
``uavsim/flight/jsbsim_*.py`` family, composed by :class:`~uavsim.flight.airframe.Airframe`).
:class:`Properties` holds the node cache and the set-up writes (mass, fuel, inner-loop gains,
model switches); values are in JSBSim's units (ft, lbs, deg) as the property names say.
"""

from __future__ import annotations

import math
from typing import Any

import jsbsim

from uavsim.core.aircraft import AIRCRAFT_DIR
from uavsim.core.frames import M_TO_FT
from uavsim.flight.airframe_config import AirframeConfig, AirframeError
from uavsim.flight.jsbsim_state import PropertyNode

#: JSBSim's base exception (a failed step or load); the airframe turns it into a crash.
JSBSimError = jsbsim.BaseError

_SILENCED = False


def available_types() -> list[str]:
    """Airframe types found under ``aircraft/`` (folders holding ``<name>/<name>.xml``)."""
    return sorted(p.name for p in AIRCRAFT_DIR.iterdir() if p.is_dir() and (p / f"{p.name}.xml").is_file())


def load_fdm(type_name: str, dt_s: float) -> Any:
    """A silenced ``jsbsim.FGFDMExec`` with airframe ``type_name`` loaded, output off, step ``dt_s`` [s].

    Raises
    ------
    AirframeError
        If JSBSim cannot load the airframe.
    """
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
    fdm.set_dt(dt_s)
    return fdm


def _silence_jsbsim() -> None:
    """Keep JSBSim quiet: no start-up banner, no console messages below FATAL.

    Trim failures ("Sorry, wdot doesn't appear to be trimmable") are logged by JSBSim at ERROR
    level and also raised as exceptions, which :mod:`uavsim.flight.jsbsim_trim` turns into a
    ``TrimError`` with a clear message; the console copy is noise in batch runs. The logger is
    thread-local in JSBSim, so it is set for every new instance.
    """
    global _SILENCED
    if not _SILENCED:
        jsbsim.FGJSBBase().debug_lvl = 0
        _SILENCED = True
    jsbsim.set_logger(jsbsim.DefaultLogger(jsbsim.LogLevel.FATAL))


class Properties:
    """The property tree of one JSBSim instance: cached nodes and the set-up writes.

    Parameters
    ----------
    fdm : jsbsim.FGFDMExec
        The loaded instance (see :func:`load_fdm`).
    type_name : str
        Airframe type (for error messages).
    """

    def __init__(self, fdm: Any, type_name: str) -> None:
        self.fdm = fdm
        self.type_name = type_name
        self._pm = fdm.get_property_manager()
        self._nodes: dict[str, PropertyNode] = {}
        self._full_fuel_lbs: dict[int, float] = {}

    def node(self, name: str) -> PropertyNode:
        """The (cached) node of property ``name``.

        Raises
        ------
        AirframeError
            If the property does not exist.
        """
        node = self._nodes.get(name)
        if node is None:
            node = self._pm.get_node(name, False)
            if node is None:
                raise AirframeError(f"{self.type_name}: JSBSim property {name!r} does not exist")
            self._nodes[name] = node
        return node

    def get(self, name: str) -> float:
        """Read a JSBSim property (JSBSim units).

        Raises
        ------
        AirframeError
            If the property does not exist.
        """
        return self.node(name).get_double_value()

    def set(self, name: str, value: float) -> None:
        """Write a JSBSim property (JSBSim units), through the FDM (not the node cache).

        Raises
        ------
        AirframeError
            If the property does not exist.
        """
        if self._pm.get_node(name, False) is None:
            raise AirframeError(f"{self.type_name}: JSBSim property {name!r} does not exist")
        self.fdm.set_property_value(name, float(value))

    def set_fuel_fraction(self, fraction: float) -> None:
        """Fill every fuel tank to ``fraction`` [0, 1] of what it held the first time it was seen.

        Raises
        ------
        ValueError
            If ``fraction`` is outside [0, 1].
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
        18). Call after :meth:`set_fuel_fraction` and before the trim.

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
        self.fdm.run_ic()  # mass properties of the unperturbed aircraft
        w0 = self.fdm["inertia/weight-lbs"]
        x0 = self.fdm["inertia/cg-x-in"]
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
            self.fdm.set_property_value(prop, float(value))

    def check_schedule(self, config: AirframeConfig) -> None:
        """The JSBSim tables must be the ones generated from this gains file's ``[schedule]``.

        Raises
        ------
        AirframeError
            If the schedule is on and ``ap/schedule/checksum`` differs from the file's.
        """
        sched = config.active_schedule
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

    def set_models(self, servo: bool = False, post_stall: bool = False, alpha_limiter: bool = False) -> None:
        """Model switches ``ap/servo-model``, ``ap/post-stall``, ``ap/alpha-limiter`` (1 on, 0 off).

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
        fdm = self.fdm
        fdm["ap/servo-model"] = 1.0 if servo else 0.0
        fdm["ap/post-stall"] = 1.0 if post_stall else 0.0
        fdm["ap/alpha-limiter"] = 1.0 if alpha_limiter else 0.0


__all__ = ["JSBSimError", "Properties", "available_types", "load_fdm"]
