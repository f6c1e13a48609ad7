"""Bare-airframe linear model about a trim point, from ``jsbsim.FGLinearization``.

The airframe is trimmed in straight, level flight with :meth:`uavsim.flight.airframe.Airframe.trim`,
the inner loops of ``aircraft/systems/uav_fcs.xml`` are disengaged (``ap/engaged = 0``: the
surfaces then follow ``fcs/*-cmd-norm`` directly) and JSBSim's numerical linearisation gives
the bare airframe with the normalised surface / throttle commands as inputs. During the
linearisation JSBSim runs its FCS in trim mode, where actuators pass their input straight
through, so the actuator lags are *not* in this model; :mod:`uavsim.tuning.design` adds them back from
the values in the system XML (:func:`fcs_actuator_lags`).

States (SI, JSBSim sign conventions: body axes, NED, psi clockwise from north)::

    V [m/s], alpha [rad], theta [rad], q [rad/s], beta [rad], phi [rad], p [rad/s],
    r [rad/s], psi [rad], h [m]

Inputs (normalised): ``throttle``, ``aileron`` (+ = right wing down moment), ``elevator``
(+ = trailing edge down, nose-down moment), ``rudder`` (+ = nose-left moment).

JSBSim's engine-speed state is dropped: its linearisation holds the engine at steady state for
every perturbation, so no other state depends on it and thrust reaches ``V`` through the
throttle column of ``B`` as the *steady-state* thrust change. The engine and propeller do take
seconds to spool up, so the thrust dynamics are identified separately from a small throttle
step on the nonlinear model (:func:`identify_engine_lag`: a double real pole
``1 / (tau s + 1)^2`` fitted to the thrust response) and added in :mod:`uavsim.tuning.design`.
Latitude / longitude are dropped (position along the path does not feed back into the
dynamics).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import optimize

from uavsim.core.errors import TuningError
from uavsim.core.frames import FT_TO_M, G0_MPS2, Origin
from uavsim.flight.airframe import AIRCRAFT_DIR, Airframe

#: State names of :class:`LinearAirframe` (SI).
STATES = ("V", "alpha", "theta", "q", "beta", "phi", "p", "r", "psi", "h")
#: Input names of :class:`LinearAirframe` (normalised commands).
INPUTS = ("throttle", "aileron", "elevator", "rudder")
#: Longitudinal / lateral-directional state subsets used by the loops and the mode analysis.
LON_STATES = ("V", "alpha", "theta", "q")
LAT_STATES = ("beta", "phi", "p", "r")

# JSBSim FGLinearization names -> (our name, factor to SI).
_JSB_STATES = {
    "Vt": ("V", FT_TO_M),
    "Alpha": ("alpha", 1.0),
    "Theta": ("theta", 1.0),
    "Q": ("q", 1.0),
    "Beta": ("beta", 1.0),
    "Phi": ("phi", 1.0),
    "P": ("p", 1.0),
    "R": ("r", 1.0),
    "Psi": ("psi", 1.0),
    "Alt": ("h", FT_TO_M),
}
_JSB_INPUTS = {"ThtlCmd": "throttle", "DaCmd": "aileron", "DeCmd": "elevator", "DrCmd": "rudder"}

#: Default origin of the tuning runs (the flight condition does not depend on it).
TUNING_ORIGIN = Origin(45.0, 0.0, 0.0)


class LinearizationError(TuningError, RuntimeError):
    """The JSBSim linearisation did not give the expected states / inputs or is not finite."""


@dataclass(frozen=True)
class LinearAirframe:
    """Bare-airframe linear model ``dx/dt = A x + B u`` about a level trim.

    Attributes
    ----------
    type_name : str
        Airframe type.
    alt_m : float
        Trim height above ground (= above MSL for the tuning origin) [m].
    airspeed_mps : float
        Trim true airspeed ``V0`` [m/s].
    alpha0_rad, theta0_rad : float
        Trim angle of attack and pitch [rad].
    qbar_psf : float
        Trim dynamic pressure [lbf/ft^2] (the FCS gain schedule uses it in these units).
    trim_throttle, trim_elevator : float
        Trim commands (normalised).
    dt_s : float
        JSBSim step, the inner-loop sample time [s].
    bi2vel_s : float
        ``b / (2 V0)`` [s] (JSBSim ``aero/bi2vel``, used by the roll-rate feed-forward).
    engine_tau_s : float
        Time constant of the double-pole thrust response to throttle [s] (0 = instantaneous).
    a : ndarray, shape (10, 10)
    b : ndarray, shape (10, 4)
        In the order of :data:`STATES` / :data:`INPUTS`.
    """

    type_name: str
    alt_m: float
    airspeed_mps: float
    alpha0_rad: float
    theta0_rad: float
    qbar_psf: float
    trim_throttle: float
    trim_elevator: float
    dt_s: float
    bi2vel_s: float
    a: np.ndarray
    b: np.ndarray
    engine_tau_s: float = 0.0

    def sub(self, states: tuple[str, ...], inputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` restricted to the named states and inputs (in the order given)."""
        ix = [STATES.index(s) for s in states]
        iu = [INPUTS.index(u) for u in inputs]
        return self.a[np.ix_(ix, ix)], self.b[np.ix_(ix, iu)]

    def nz_output(self, states: tuple[str, ...], inputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Rows ``(C, D)`` of the normal load factor ``Nz`` [g] (JSBSim ``accelerations/Nz``).

        JSBSim's ``Nz = -f_z / g0``, with the body specific force ``f_z = dw/dt - q u + p v -
        g cos(theta) cos(phi)``. About a wings-level trim (``q0 = p0 = v0 = phi0 = 0``) with
        ``w = V sin(alpha)``::

            dNz = -(sin(alpha0) dV' + V0 cos(alpha0) dalpha' - V0 cos(alpha0) dq
                    + g sin(theta0) dtheta) / g0

        where ``dV'`` and ``dalpha'`` are rows of ``A x + B u``. The states must include
        ``V, alpha, theta, q``.
        """
        for s in LON_STATES:
            if s not in states:
                raise ValueError(f"nz_output needs state {s!r}")
        a, b = self.sub(states, inputs)
        iv, ia = states.index("V"), states.index("alpha")
        sa, ca = math.sin(self.alpha0_rad), math.cos(self.alpha0_rad)
        v0 = self.airspeed_mps
        c = -(sa * a[iv] + v0 * ca * a[ia]) / G0_MPS2
        d = -(sa * b[iv] + v0 * ca * b[ia]) / G0_MPS2
        c[states.index("q")] += v0 * ca / G0_MPS2
        c[states.index("theta")] -= math.sin(self.theta0_rad)
        return c, d


def linearize_airframe(
    type_name: str,
    alt_m: float | None = None,
    speed_mps: float | None = None,
    gains=None,
    origin: Origin = TUNING_ORIGIN,
    fuel_fraction: float = 1.0,
    mass_factor: float = 1.0,
    cg_shift_mac: float = 0.0,
    engine_tau_s: float | None = None,
) -> tuple[LinearAirframe, Airframe]:
    """Trim an airframe in level flight and linearise the bare airframe there.

    Parameters
    ----------
    type_name : str
        Airframe type (folder of ``aircraft/``).
    alt_m : float, optional
        Height above ground [m]; default 2000 m.
    speed_mps : float, optional
        True airspeed [m/s]; default the type's cruise speed.
    gains : dict, Path or None
        Gains override passed to :class:`~uavsim.flight.airframe.Airframe`.
    origin : Origin
        Local frame origin (ground level).
    fuel_fraction : float
        Fuel load as a fraction of full tanks [0, 1].
    mass_factor, cg_shift_mac : float
        Mass scale [-] and aft CG shift [fraction of the MAC] of the uncertainty sweep
        (:meth:`~uavsim.flight.airframe.Airframe.set_mass_perturbation`).
    engine_tau_s : float, optional
        Engine lag [s] to use instead of identifying it (:func:`identify_engine_lag`).

    Returns
    -------
    model : LinearAirframe
    airframe : Airframe
        The trimmed instance, inner loops re-engaged (usable for nonlinear runs).

    Raises
    ------
    uavsim.flight.airframe.AirframeError
        Unknown type.
    uavsim.flight.airframe.TrimError
        No trim at that point.
    LinearizationError
        JSBSim returned an unexpected or non-finite model.
    """
    af = Airframe(type_name, origin, gains=gains)
    if fuel_fraction != 1.0:
        af.set_fuel_fraction(fuel_fraction)
    if mass_factor != 1.0 or cg_shift_mac != 0.0:
        af.set_mass_perturbation(mass_factor, cg_shift_mac * af.get_property("metrics/cbarw-ft") * FT_TO_M)
    alt = 2000.0 if alt_m is None else float(alt_m)
    v = af.cruise_speed_mps if speed_mps is None else float(speed_mps)
    af.trim(np.array([0.0, 0.0, alt]), yaw_rad=0.0, airspeed_mps=v)
    alpha0 = af.get_property("aero/alpha-rad")
    theta0 = af.get_property("attitude/theta-rad")
    qbar = af.get_property("aero/qbar-psf")
    vt = af.get_property("velocities/vt-fps") * FT_TO_M
    bi2vel = af.get_property("aero/bi2vel")
    # Bare airframe: the inner loops are bypassed while JSBSim perturbs the commands.
    af.set_property("ap/engaged", 0.0)
    try:
        a_j, b_j, _c, _d, names = af.linearize()
    finally:
        af.set_property("ap/engaged", 1.0)
    a, b = _to_si(np.asarray(a_j, float), np.asarray(b_j, float), names)
    tau = (
        identify_engine_lag(type_name, alt, v, gains=gains, origin=origin, fuel_fraction=fuel_fraction)
        if engine_tau_s is None
        else float(engine_tau_s)
    )
    model = LinearAirframe(
        type_name=type_name,
        alt_m=alt,
        airspeed_mps=vt,
        alpha0_rad=alpha0,
        theta0_rad=theta0,
        qbar_psf=qbar,
        trim_throttle=af.trim_throttle,
        trim_elevator=af.trim_elevator,
        dt_s=af.dt_s,
        bi2vel_s=bi2vel,
        a=a,
        b=b,
        engine_tau_s=tau,
    )
    return model, af


def identify_engine_lag(
    type_name: str,
    alt_m: float,
    speed_mps: float,
    gains=None,
    origin: Origin = TUNING_ORIGIN,
    step: float = 0.05,
    window_s: float = 5.0,
    fuel_fraction: float = 1.0,
) -> float:
    """Time constant ``tau`` of the thrust response to throttle, ``K / (tau s + 1)^2`` [s].

    A fresh instance is trimmed, the inner loops are disengaged and the throttle lever is
    stepped by ``step``; ``K`` and ``tau`` are fitted by least squares to the thrust change
    (``propulsion/engine/thrust-lbs``) over ``window_s``. A double pole matches the S-shaped
    spool-up of JSBSim's piston engine and propeller (engine lag, then propeller inertia).

    Raises
    ------
    LinearizationError
        If the thrust does not respond to the throttle.
    """
    af = Airframe(type_name, origin, gains=gains)
    if fuel_fraction != 1.0:
        af.set_fuel_fraction(fuel_fraction)
    af.trim(np.array([0.0, 0.0, alt_m]), yaw_rad=0.0, airspeed_mps=speed_mps)
    af.set_property("ap/engaged", 0.0)
    t0 = af.get_property("propulsion/engine/thrust-lbs")
    af.set_property("fcs/throttle-cmd-norm", af.get_property("fcs/throttle-cmd-norm") + step)
    n = int(round(window_s / af.dt_s))
    t = np.arange(1, n + 1) * af.dt_s
    y = np.empty(n)
    for i in range(n):
        af.run(1)
        y[i] = af.get_property("propulsion/engine/thrust-lbs") - t0
    if not (np.all(np.isfinite(y)) and abs(y[-1]) > 1e-6):
        raise LinearizationError(f"{type_name}: thrust does not respond to the throttle")

    def residual(tau: float) -> float:
        shape = 1.0 - (1.0 + t / tau) * np.exp(-t / tau)
        k = float(shape @ y / (shape @ shape))  # best gain for this tau
        return float(np.sum((y - k * shape) ** 2))

    res = optimize.minimize_scalar(residual, bounds=(0.01, 0.5 * window_s), method="bounded")
    return float(res.x)


def _to_si(a_j: np.ndarray, b_j: np.ndarray, names: dict) -> tuple[np.ndarray, np.ndarray]:
    xn, un = list(names["x"]), list(names["u"])
    try:
        ix = [xn.index(j) for j in _JSB_STATES]
        iu = [un.index(j) for j in _JSB_INPUTS]
    except ValueError as exc:
        raise LinearizationError(f"FGLinearization states {xn} / inputs {un} lack {exc}") from exc
    order = [STATES.index(_JSB_STATES[j][0]) for j in _JSB_STATES]
    scale = np.array([_JSB_STATES[j][1] for j in _JSB_STATES])
    a = np.empty((len(STATES), len(STATES)))
    b = np.empty((len(STATES), len(INPUTS)))
    sub_a = a_j[np.ix_(ix, ix)]
    sub_b = b_j[np.ix_(ix, iu)]
    # x_si = S x_jsb  =>  A_si = S A S^-1, B_si = S B.
    sub_a = scale[:, None] * sub_a / scale[None, :]
    sub_b = scale[:, None] * sub_b
    in_order = [INPUTS.index(_JSB_INPUTS[j]) for j in _JSB_INPUTS]
    a[np.ix_(order, order)] = sub_a
    b[np.ix_(order, in_order)] = sub_b
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise LinearizationError("FGLinearization returned non-finite matrices")
    return a, b


def fcs_actuator_lags(system_file: Path | None = None) -> dict[str, float]:
    """First-order actuator lag constants ``a`` of ``a / (s + a)`` [1/s] per surface.

    Read from the ``<actuator>`` components of the inner-loop system XML, so the linear loops
    follow whatever the XML holds.

    Returns
    -------
    dict
        ``{"elevator": a, "aileron": a, "rudder": a}`` (only the actuators found).

    Raises
    ------
    LinearizationError
        If the file cannot be read or an actuator lacks a ``<lag>``.
    """
    path = system_file or (AIRCRAFT_DIR / "systems" / "uav_fcs.xml")
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise LinearizationError(f"cannot read inner-loop system {path}: {exc}") from exc
    lags: dict[str, float] = {}
    for act in root.iter("actuator"):
        name = act.get("name", "")
        if "servo" in name:
            # The optional servo models ([airframe_model] actuators = "servo") are not the
            # design plant: the loops are designed on the ideal actuators and checked with
            # the servos on the nonlinear model (tests/test_airframe_models.py).
            continue
        for surface in ("elevator", "aileron", "rudder"):
            if surface in name:
                lag = act.find("lag")
                if lag is None or not (lag.text or "").strip():
                    raise LinearizationError(f"{path}: actuator {name} has no <lag>")
                lags[surface] = float(lag.text or "")
    return lags


__all__ = [
    "fcs_actuator_lags",
    "identify_engine_lag",
    "INPUTS",
    "LAT_STATES",
    "LinearAirframe",
    "LinearizationError",
    "linearize_airframe",
    "LON_STATES",
    "STATES",
    "TUNING_ORIGIN",
]
