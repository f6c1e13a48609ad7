"""Linear loop design of the inner and outer autopilot loops with python-control.

The bare-airframe model of :mod:`uavsim.tuning.linmodel` is closed with linear copies of

* the inner loops of ``aircraft/systems/uav_fcs.xml`` (names as in the ``[inner]`` table of
  ``gains.toml``): nz PI + pitch-rate damping + command feed-forward -> elevator, roll-rate PI
  + steady-roll feed-forward -> aileron, yaw damper with the coordinated-turn yaw rate ->
  rudder, the feedback scaled by ``gain-scale = qbar_ref / qbar``;
* the outer loops of :class:`uavsim.flight.guidance.Autopilot` (names as in ``[guidance]``):
  altitude -> climb rate -> flight path -> nz with an altitude integrator, airspeed PI ->
  throttle with the climb feed-forward, bank PI -> roll rate, course -> bank and the
  cross-track vector field -> course.

Sampled-data effects are approximated by Pade delays: half a JSBSim step at each actuator input
(zero-order hold), one JSBSim step on the measured Nz (JSBSim computes ``accelerations/Nz`` after
the FCS ran, so the FCS sees the previous step's value), one guidance period on every outer-loop
output. Each actuator is the first-order lag of its ``<actuator>``; thrust follows the throttle
through the engine spool-up lag identified by :func:`uavsim.tuning.linmodel.identify_engine_lag`.

Each loop is broken at the input of the block it drives (the actuator input for the inner loops,
the inner-loop command for the outer loops) with every loop it encloses closed; gain and phase
margins come from :func:`control.stability_margins` of that loop transfer, bandwidth from the
closed loop's frequency response (:func:`command_bandwidth`), step figures from
:func:`control.step_info`.

Longitudinal and lateral-directional dynamics are treated as decoupled: the cross terms of the
bare-airframe model are small (the largest, propeller torque on roll, is about 1/20 of the
aileron's roll authority per unit input and is a constant the roll-rate integrator trims out).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import control as ct
import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize
from scipy.linalg import block_diag

from uavsim.core.frames import G0_MPS2
from uavsim.tuning.linmodel import LinearAirframe, fcs_actuator_lags

#: Default guidance period of the outer loops [s] (the fleet loop's 20 Hz).
DEFAULT_GUIDANCE_DT_S = 0.05

# Gain-schedule clip of ap/gain-scale in uav_fcs.xml.
_SCALE_MIN, _SCALE_MAX = 0.3, 3.0


@dataclass(frozen=True)
class Targets:
    """Design targets of every loop (issue #7 defaults).

    Attributes
    ----------
    gm_db : float
        Minimum gain margin [dB], up or down.
    pm_deg : float
        Minimum phase margin [deg].
    overshoot_pct : float
        Maximum step overshoot [%].
    """

    gm_db: float = 6.0
    pm_deg: float = 45.0
    overshoot_pct: float = 15.0


@dataclass
class LoopMetrics:
    """Linear figures of one loop.

    Attributes
    ----------
    name : str
        Loop name (see :data:`LOOPS`).
    gm_db : float
        Gain margin [dB]: the smallest gain change, up or down, that destabilises the loop
        (``inf`` when the phase never crosses -180 deg).
    pm_deg : float
        Phase margin [deg] (``inf`` without a gain crossover).
    wc_rps : float
        Gain-crossover frequency [rad/s] (``nan`` without one).
    bandwidth_rps : float
        Closed-loop -3 dB bandwidth of the command response [rad/s].
    step : dict
        :func:`control.step_info` of the command step (unit step, final value = command):
        ``RiseTime`` (10-90 %) [s], ``SettlingTime`` [s], ``Overshoot`` [%], ...
    t90_s : float
        First time the step response reaches 90 % of the command [s].
    stable : bool
        Closed loop has no unstable pole outside the slow modes the outer loops hold.
    min_damping : float
        Smallest damping ratio of the oscillatory closed-loop poles (the yaw damper's figure).
    """

    name: str
    gm_db: float
    pm_deg: float
    wc_rps: float
    bandwidth_rps: float
    step: dict
    t90_s: float
    stable: bool
    min_damping: float = 1.0

    def meets(self, targets: Targets) -> bool:
        """True when stable and inside the margin and overshoot targets."""
        return (
            self.stable
            and self.gm_db >= targets.gm_db - 1e-9
            and self.pm_deg >= targets.pm_deg - 1e-9
            and self.step["Overshoot"] <= targets.overshoot_pct + 1e-9
        )

    @property
    def rise_time_s(self) -> float:
        """10-90 % rise time [s]."""
        return float(self.step["RiseTime"])


@dataclass(frozen=True)
class LoopSpec:
    """What one loop is: break point, command, output, its gains and the step window.

    Attributes
    ----------
    name : str
    axis : str
        ``"lon"`` or ``"lat"``.
    joint : str
        Break point (see :class:`LoopBuilder`).
    encloses : tuple of str
        Joints of the loops closed inside this one.
    command, output : str
        Signals of the step response.
    gains : tuple of (table, key, lower, upper)
        Tuned gains with their search bounds.
    window_s : float
        Step-response window [s].
    min_damping : float
        Required damping ratio of every oscillatory closed-loop pole (0 = no requirement).
    overshoot_cap_pct : float
        Design overshoot limit of this loop when tighter than the target [%].
    paced_by : str
        Loop whose crossover caps this one's at a third (time-scale separation); empty for
        the inner loops, whose cap is a quarter of the actuator lag.
    """

    name: str
    axis: str
    joint: str
    encloses: tuple[str, ...]
    command: str
    output: str
    gains: tuple[tuple[str, str, float, float], ...]
    window_s: float
    min_damping: float = 0.0
    overshoot_cap_pct: float = math.inf
    paced_by: str = ""


#: The loops, inner first (the design order). Integrator gains have a positive lower bound:
#: the step-response cost alone would trade integral action away, but the loops need it to
#: remove steady disturbances (trim shift as fuel burns, propeller torque, turn compensation).
LOOPS: tuple[LoopSpec, ...] = (
    LoopSpec(
        "nz",
        "lon",
        "de",
        (),
        "nzc_in",
        "nz",
        (
            ("inner", "nz-kp", 0.01, 2.0),
            ("inner", "nz-ki", 0.05, 10.0),
            ("inner", "pitch-kq", 0.0, 2.0),
            ("inner", "nz-kff", 0.0, 1.0),
        ),
        3.0,
        # The nonlinear nz step overshoots 2-3 points more than the linear model (the
        # speed bleeds off in the pull-up); 12 % keeps it clear of the 20 % acceptance limit.
        overshoot_cap_pct=12.0,
    ),
    # The yaw damper's figures are its margins at the rudder and the closed-loop damping; its
    # step row is the roll-rate step with the damper closed.
    LoopSpec(
        "yaw", "lat", "dr", ("da",), "pc_in", "p", (("inner", "yaw-kr", 0.0, 3.0),), 3.0, min_damping=0.4
    ),
    LoopSpec(
        "roll_rate",
        "lat",
        "da",
        ("dr",),
        "pc_in",
        "p",
        (("inner", "roll-kp", 0.01, 2.0), ("inner", "roll-ki", 0.1, 10.0)),
        1.5,
    ),
    LoopSpec(
        "bank",
        "lat",
        "pc",
        ("da", "dr"),
        "phic_in",
        "phi",
        (("guidance", "k_bank_per_s", 0.2, 10.0), ("guidance", "ki_bank_per_s2", 0.02, 3.0)),
        6.0,
        paced_by="roll_rate",
    ),
    LoopSpec(
        "track",
        "lat",
        "phic",
        ("da", "dr", "pc"),
        "y_cmd",
        "y",
        (("guidance", "k_course_per_s", 0.05, 2.0), ("guidance", "k_xtrack_per_m", 0.001, 0.05)),
        80.0,
        paced_by="bank",
    ),
    LoopSpec(
        "altitude",
        "lon",
        "nzc",
        ("de",),
        "h_cmd",
        "h",
        (
            ("guidance", "k_gamma_per_s", 0.1, 5.0),
            ("guidance", "k_alt_per_s", 0.02, 1.0),
            ("guidance", "ki_alt_g_per_m_s", 0.0005, 0.02),
        ),
        40.0,
        paced_by="nz",
    ),
    LoopSpec(
        "speed",
        "lon",
        "thr",
        ("de", "nzc"),
        "v_cmd",
        "V",
        (("guidance", "kp_speed_per_mps", 0.005, 0.5), ("guidance", "ki_speed_per_m", 0.002, 0.2)),
        60.0,
        paced_by="altitude",
    ),
)
_LOOP_BY_NAME = {spec.name: spec for spec in LOOPS}


def _pade(delay_s: float, name: str, inp: str, out: str) -> ct.StateSpace:
    num, den = ct.pade(delay_s, 2)
    return ct.ss(ct.tf(num, den), inputs=inp, outputs=out, name=name)


def _gain_block(
    d: ArrayLike,
    inputs: list[str],
    output: str,
    name: str,
    integ: ArrayLike | None = None,
    c_int: float = 0.0,
) -> ct.StateSpace:
    """Static gains ``y = d u`` plus an optional integrator ``xi' = integ u``, ``y += c_int xi``."""
    d = np.atleast_2d(np.asarray(d, float))
    if integ is None:
        return ct.ss(
            np.zeros((0, 0)),
            np.zeros((0, len(inputs))),
            np.zeros((1, 0)),
            d,
            inputs=inputs,
            outputs=[output],
            name=name,
        )
    return ct.ss(
        np.zeros((1, 1)),
        np.atleast_2d(np.asarray(integ, float)),
        np.array([[c_int]]),
        d,
        inputs=inputs,
        outputs=[output],
        name=name,
    )


class LoopBuilder:
    """Linear block diagrams of one airframe's loops about a trim point.

    Joints (break points; ``X_c`` is the controller output, ``X_in`` the driven input):
    ``de`` elevator, ``da`` aileron, ``dr`` rudder (actuator inputs, normalised); ``nzc`` nz
    command [g], ``pc`` roll-rate command [rad/s], ``phic`` bank command [rad], ``thr``
    throttle (outer-loop outputs).

    Signals: ``nz`` [g], ``q`` [rad/s], ``V`` [m/s], ``h`` [m], ``gamma`` [rad], ``p``, ``r``
    [rad/s], ``phi``, ``beta``, ``chi`` (course, clockwise like JSBSim's psi) [rad], ``y``
    cross-track position, right of the path [m]; commands ``h_cmd``, ``v_cmd``, ``y_cmd``.

    Parameters
    ----------
    model : LinearAirframe
    inner, guidance : dict
        Gains (keys of the ``[inner]`` / ``[guidance]`` tables).
    guidance_dt_s : float
        Outer-loop period [s].
    lags : dict, optional
        Actuator lags [1/s]; default from the system XML.
    """

    def __init__(
        self,
        model: LinearAirframe,
        inner: dict[str, float],
        guidance: dict[str, float],
        guidance_dt_s: float = DEFAULT_GUIDANCE_DT_S,
        lags: dict[str, float] | None = None,
    ) -> None:
        self.model = model
        self.inner = dict(inner)
        self.guidance = dict(guidance)
        self.guidance_dt_s = float(guidance_dt_s)
        self.lags = dict(lags) if lags is not None else fcs_actuator_lags()
        for surface in ("elevator", "aileron", "rudder"):
            if surface not in self.lags:
                raise ValueError(f"no actuator lag for {surface}")
        self._plants = {"lon": self._lon_plant(), "lat": self._lat_plant()}
        self._fixed = {"lon": self._lon_fixed(), "lat": self._lat_fixed()}

    # ------------------------------------------------------------------ plant blocks
    @property
    def gain_scale(self) -> float:
        """``ap/gain-scale`` at the trim point: ``clip(qbar_ref / qbar, 0.3, 3)``."""
        ref = self.inner.get("qbar-ref-psf", 20.0)
        return min(max(ref / max(self.model.qbar_psf, 1.0), _SCALE_MIN), _SCALE_MAX)

    def _lon_plant(self) -> ct.StateSpace:
        m = self.model
        states, inputs = ("V", "alpha", "theta", "q", "h"), ("elevator", "throttle")
        a, b = m.sub(states, inputs)
        c_nz, d_nz = m.nz_output(states, inputs)
        n = len(states)
        eye = np.eye(n)
        c = np.vstack([c_nz, eye[3], eye[0], eye[4], a[4] / m.airspeed_mps])
        d = np.vstack([d_nz, np.zeros((3, 2)), b[4] / m.airspeed_mps])
        return ct.ss(
            a,
            b,
            c,
            d,
            inputs=list(inputs),
            outputs=["nz", "q", "V", "h", "gamma"],
            states=list(states),
            name="lon",
        )

    def _lat_plant(self) -> ct.StateSpace:
        m = self.model
        states, inputs = ("beta", "phi", "p", "r", "psi"), ("aileron", "rudder")
        a4, b4 = m.sub(states, inputs)
        # Course of the velocity, linearised about wings level: chi = psi + beta - sin(alpha0) phi.
        chi = np.array([1.0, -math.sin(m.alpha0_rad), 0.0, 0.0, 1.0])
        a = np.zeros((6, 6))
        a[:5, :5] = a4
        a[5, :5] = m.airspeed_mps * chi  # y' = V chi (cross-track, right of the path)
        b = np.vstack([b4, np.zeros((1, 2))])
        eye = np.eye(6)
        c = np.vstack([eye[2], eye[3], eye[1], eye[0], np.append(chi, 0.0), eye[5]])
        return ct.ss(
            a,
            b,
            c,
            np.zeros((6, 2)),
            inputs=list(inputs),
            outputs=["p", "r", "phi", "beta", "chi", "y"],
            states=[*states, "y"],
            name="lat",
        )

    def _actuator(self, surface: str, inp: str, out: str) -> ct.StateSpace:
        lag = self.lags[surface]
        act = ct.tf([lag], [1.0, lag]) * ct.tf(*ct.pade(0.5 * self.model.dt_s, 2))
        return ct.ss(act, inputs=inp, outputs=out, name=f"act_{surface}")

    def _lon_fixed(self) -> list[ct.StateSpace]:
        return [
            self._plants["lon"],
            self._actuator("elevator", "de_in", "elevator"),
            _pade(self.model.dt_s, "nz_sensor", "nz", "nz_m"),
            self._engine(),
        ]

    def _engine(self) -> ct.StateSpace:
        """Throttle lever -> thrust: guidance sample delay and the identified spool-up lag."""
        engine = ct.tf(*ct.pade(self.guidance_dt_s, 2))
        tau = self.model.engine_tau_s
        if tau > 0.0:
            engine = engine * ct.tf([1.0], [tau * tau, 2.0 * tau, 1.0])
        return ct.ss(engine, inputs="thr_in", outputs="throttle", name="engine")

    def _lat_fixed(self) -> list[ct.StateSpace]:
        return [
            self._plants["lat"],
            self._actuator("aileron", "da_in", "aileron"),
            self._actuator("rudder", "dr_in", "rudder"),
        ]

    # ------------------------------------------------------------------ controllers
    def _controller(self, joint: str) -> list[ct.StateSpace]:
        try:
            return self._controller_blocks(joint)
        except KeyError as exc:
            raise ValueError(f"gain {exc} is needed for the {joint!r} loop but missing") from None

    def _controller_blocks(self, joint: str) -> list[ct.StateSpace]:
        g, k, s = self.guidance, self.inner, self.gain_scale
        m = self.model
        v0 = m.airspeed_mps
        if joint == "de":
            # Elevator = -scale (kp e + ki int e + kff dnz_c - kq q), e = nz_c - nz_m (uav_fcs.xml).
            kp, ki, kff, kq = k["nz-kp"], k["nz-ki"], k.get("nz-kff", 0.0), k["pitch-kq"]
            return [
                _gain_block(
                    [[-s * (kp + kff), s * kp, s * kq]],
                    ["nzc_in", "nz_m", "q"],
                    "de_c",
                    "c_nz",
                    integ=[[ki, -ki, 0.0]],
                    c_int=-s,
                )
            ]
        if joint == "da":
            # Aileron = scale (kp e + ki int e) + kff p_c b/2V (the feed-forward is not scheduled).
            kp, ki = k["roll-kp"], k["roll-ki"]
            ff = k.get("roll-kff", 0.0) * m.bi2vel_s
            return [
                _gain_block(
                    [[s * kp + ff, -s * kp]], ["pc_in", "p"], "da_c", "c_roll", integ=[[ki, -ki]], c_int=s
                )
            ]
        if joint == "dr":
            # Rudder = scale (kr (r - g cos(theta0) sin(phi) / V) - kbeta beta).
            kr, kb = k["yaw-kr"], k.get("yaw-kbeta", 0.0)
            r_coord = G0_MPS2 * math.cos(m.theta0_rad) / v0
            return [
                _gain_block([[s * kr, -s * kr * r_coord, -s * kb]], ["r", "phi", "beta"], "dr_c", "c_yaw")
            ]
        if joint == "pc":
            kb, kib = g["k_bank_per_s"], g["ki_bank_per_s2"]
            return [
                _gain_block(
                    [[kb, -kb]], ["phic_in", "phi"], "pc_u", "g_bank", integ=[[kib, -kib]], c_int=1.0
                ),
                _pade(self.guidance_dt_s, "pc_zoh", "pc_u", "pc_c"),
            ]
        if joint == "phic":
            # phi_c = (V/g) k_course (chi_c - chi), chi_c = -chi_inf (2/pi) k_xtrack (y - y_cmd).
            kc = g["k_course_per_s"]
            kx = g.get("chi_inf_rad", math.radians(60.0)) * (2.0 / math.pi) * g["k_xtrack_per_m"]
            kv = v0 / G0_MPS2 * kc
            return [
                _gain_block([[kv * kx, -kv * kx, -kv]], ["y_cmd", "y", "chi"], "phic_u", "g_track"),
                _pade(self.guidance_dt_s, "phic_zoh", "phic_u", "phic_c"),
            ]
        if joint == "nzc":
            # nz_c = (V/g) k_gamma (k_alt e_h / V - gamma) + ki_alt int e_h.
            kg, ka, kia = g["k_gamma_per_s"], g["k_alt_per_s"], g["ki_alt_g_per_m_s"]
            kv = v0 / G0_MPS2 * kg
            # hdot_ff is the climb feed-forward of the guidance's reference shaping.
            return [
                _gain_block(
                    [[kv * ka / v0, -kv * ka / v0, -kv, kv / v0]],
                    ["h_cmd", "h", "gamma", "hdot_ff"],
                    "nzc_u",
                    "g_alt",
                    integ=[[kia, -kia, 0.0, 0.0]],
                    c_int=1.0,
                ),
                _pade(self.guidance_dt_s, "nzc_zoh", "nzc_u", "nzc_c"),
            ]
        if joint == "thr":
            # throttle = kp e_v + ki int e_v + k_climb (hdot_ff + k_alt e_h) + k_accel a_ff.
            kp, ki = g["kp_speed_per_mps"], g["ki_speed_per_m"]
            kc = g.get("k_climb_throttle_per_mps", 0.0)
            kcl = kc * g["k_alt_per_s"]
            kac = g.get("k_accel_throttle_per_mps2", 0.0)
            return [
                _gain_block(
                    [[kp, -kp, kcl, -kcl, kc, kac]],
                    ["v_cmd", "V", "h_cmd", "h", "hdot_ff", "a_ff"],
                    "thr_u",
                    "g_speed",
                    integ=[[ki, -ki, 0.0, 0.0, 0.0, 0.0]],
                    c_int=1.0,
                ),
                _pade(self.guidance_dt_s, "thr_zoh2", "thr_u", "thr_c"),
            ]
        raise ValueError(f"unknown joint {joint!r}")

    # ------------------------------------------------------------------ assembly
    def system(
        self,
        axis: str,
        closed: tuple[str, ...],
        inputs: list[str],
        outputs: list[str],
        open_at: str | None = None,
    ) -> ct.StateSpace:
        """Interconnection of one axis with the loops ``closed`` and optionally one open.

        A closed joint ``X`` connects ``X_c`` to ``X_in``; the open joint makes ``X_in`` an
        input and ``X_c`` an output; a joint without its controller leaves ``X_in`` as a
        command input.
        """
        blocks = list(self._fixed[axis])
        joints = list(closed) + ([open_at] if open_at else [])
        for j in joints:
            blocks.extend(self._controller(j))
        for j in closed:
            blocks.append(_gain_block([[1.0]], [f"{j}_c"], f"{j}_in", f"join_{j}"))
        return linear_interconnect(blocks, inputs, outputs)

    def loop_transfer(self, spec: LoopSpec) -> ct.StateSpace:
        """Loop transfer ``L`` broken at the loop's joint (negative-feedback convention)."""
        return self.loop_and_closed(spec)[0]

    def closed_loop(self, spec: LoopSpec) -> ct.StateSpace:
        """Command -> output of the loop with itself and its inner loops closed."""
        return self.loop_and_closed(spec)[1]

    def loop_and_closed(self, spec: LoopSpec) -> tuple[ct.StateSpace, ct.StateSpace]:
        """``(L, T)`` from one interconnection: the joint open, then closed by unit feedback."""
        j = spec.joint
        sys = self.system(
            spec.axis, spec.encloses, [f"{j}_in", spec.command], [f"{j}_c", spec.output], open_at=j
        )
        loop = -sys[0, 0]
        # Close the joint (X_in = X_c): positive unit feedback from output 0 to input 0.
        closed = ct.feedback(sys, np.array([[1.0, 0.0], [0.0, 0.0]]), sign=1)
        return loop, closed[1, 1]

    def reference_response(self, t_s: np.ndarray, refs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Linear response of the closed longitudinal loops to shaped references.

        Parameters
        ----------
        t_s : ndarray
            Time [s], uniformly spaced.
        refs : dict
            Deviations from trim of ``h_cmd`` [m], ``hdot_ff`` [m/s], ``v_cmd`` [m/s] and
            ``a_ff`` [m/s^2] (missing ones are zero), as the guidance computes them.

        Returns
        -------
        dict
            ``{"h": ..., "V": ...}`` deviations [m], [m/s].
        """
        names = ["h_cmd", "hdot_ff", "v_cmd", "a_ff"]
        sys = self.system("lon", ("de", "nzc", "thr"), names, ["h", "V"])
        u = np.vstack([np.asarray(refs.get(n, np.zeros_like(t_s)), float) for n in names])
        resp = ct.forced_response(sys, T=t_s, U=u)
        y = np.asarray(resp.outputs)
        return {"h": y[0], "V": y[1]}


def linear_interconnect(blocks: list[ct.StateSpace], inputs: list[str], outputs: list[str]) -> ct.StateSpace:
    """Interconnection of LTI blocks by signal name, solved in closed form.

    Same result as ``control.interconnect(blocks, inputs=..., outputs=..., check_unused=False)``
    (tests/test_gain_schedule.py compares them), about fifty times faster: that function
    linearises the interconnection numerically, this one eliminates the algebraic loop
    ``y = C x + D (K y + E r)`` directly. A block input named like another block's output is
    driven by it; one named in ``inputs`` is an external input; any other input is zero.
    ``outputs`` name block outputs.
    """
    a_l, b_l, c_l, d_l = [], [], [], []
    in_names: list[str] = []
    out_names: list[str] = []
    for blk in blocks:
        a_l.append(np.asarray(blk.A, float))
        b_l.append(np.asarray(blk.B, float))
        c_l.append(np.asarray(blk.C, float))
        d_l.append(np.asarray(blk.D, float))
        in_names.extend(blk.input_labels)
        out_names.extend(blk.output_labels)
    a = block_diag(*a_l) if any(x.size for x in a_l) else np.zeros((0, 0))
    nx = a.shape[0]
    nu, ny = len(in_names), len(out_names)
    b = np.zeros((nx, nu))
    c = np.zeros((ny, nx))
    d = np.zeros((ny, nu))
    ix = iu = iy = 0
    for ab, bb, cb, db in zip(a_l, b_l, c_l, d_l):
        n, m, p = ab.shape[0], bb.shape[1], cb.shape[0]
        b[ix : ix + n, iu : iu + m] = bb
        c[iy : iy + p, ix : ix + n] = cb
        d[iy : iy + p, iu : iu + m] = db
        ix, iu, iy = ix + n, iu + m, iy + p
    out_at = {name: i for i, name in enumerate(out_names)}
    k = np.zeros((nu, ny))
    e = np.zeros((nu, len(inputs)))
    ext_at = {name: i for i, name in enumerate(inputs)}
    for i, name in enumerate(in_names):
        if name in out_at:
            k[i, out_at[name]] = 1.0
        elif name in ext_at:
            e[i, ext_at[name]] = 1.0
    # y = C x + D K y + D E r  ->  y = M (C x + D E r)
    m_inv = np.linalg.solve(np.eye(ny) - d @ k, np.eye(ny))
    cy = m_inv @ c
    dy = m_inv @ d @ e
    a_cl = a + b @ k @ cy
    b_cl = b @ k @ dy + b @ e
    sel = np.zeros((len(outputs), ny))
    for i, name in enumerate(outputs):
        sel[i, out_at[name]] = 1.0
    return ct.ss(a_cl, b_cl, sel @ cy, sel @ dy, inputs=list(inputs), outputs=list(outputs))


# ---------------------------------------------------------------------- metrics
def margins(loop: ct.StateSpace) -> tuple[float, float, float]:
    """Gain margin [dB] (smallest up/down change to instability), phase margin [deg], crossover [rad/s].

    Uses every crossing returned by :func:`control.stability_margins` (``returnall=True``):
    ``GM = min |20 log10 gm_i|`` over the phase crossovers, ``PM = min |pm_i|`` over the gain
    crossovers, and the highest gain-crossover frequency.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, _wg, wp, _ws = ct.stability_margins(loop, returnall=True)
    gm = np.atleast_1d(np.asarray(gm, float))
    pm = np.atleast_1d(np.asarray(pm, float))
    wp = np.atleast_1d(np.asarray(wp, float))
    gm = gm[np.isfinite(gm) & (gm > 0)]
    gm_db = float(np.min(np.abs(20.0 * np.log10(gm)))) if gm.size else math.inf
    ok = np.isfinite(pm)
    pm_deg = float(np.min(np.abs(pm[ok]))) if ok.any() else math.inf
    wc = float(np.max(wp[ok])) if ok.any() else math.nan
    return gm_db, pm_deg, wc


def step_figures(
    sys: ct.StateSpace, window_s: float, n: int = 400
) -> tuple[dict, float, np.ndarray, np.ndarray]:
    """:func:`control.step_info` of a unit command step (final value = command) and t90.

    Returns
    -------
    info : dict
    t90_s : float
        First time the output reaches 0.9 [s] (``inf`` if never).
    t, y : ndarray
        The response.
    """
    t = np.linspace(0.0, window_s, n)
    resp = ct.step_response(sys, T=t)
    y = np.asarray(resp.outputs, float).reshape(-1)
    if not np.all(np.isfinite(y)):
        y = np.nan_to_num(y, nan=1e6, posinf=1e6, neginf=-1e6)
    try:
        info = ct.step_info(y, T=t, yfinal=1.0)
    except IndexError:  # never reached 90 %: step_info has no rise time to report
        peak = float(np.max(y))
        info = {
            "RiseTime": math.inf,
            "SettlingTime": math.inf,
            "SettlingMin": float(np.min(y)),
            "SettlingMax": peak,
            "Overshoot": max(0.0, 100.0 * (peak - 1.0)),
            "Undershoot": 0.0,
            "Peak": peak,
            "PeakTime": float(t[int(np.argmax(y))]),
            "SteadyStateValue": 1.0,
        }
    above = np.nonzero(y >= 0.9)[0]
    t90 = float(t[above[0]]) if above.size else math.inf
    return info, t90, t, y


def command_bandwidth(sys: ct.StateSpace, w_min: float = 1e-3, w_max: float = 1e3) -> float:
    """Lowest frequency where ``|T(jw)|`` falls below -3 dB of the unit command [rad/s].

    Referenced to the command (gain 1) rather than to ``T(0)``, because the loops that leave a
    slow mode to an outer loop (bank drift under the roll-rate loop) have no meaningful DC gain.
    Returns ``nan`` if the response never drops below -3 dB in ``[w_min, w_max]``.
    """
    w = np.logspace(math.log10(w_min), math.log10(w_max), 300)
    mag = np.abs(np.asarray(sys(1j * w), complex).reshape(-1))
    # Start above the slow-mode region so a drifting low-frequency gain is not counted.
    below = np.nonzero((mag < 1.0 / math.sqrt(2.0)) & (w > 0.05))[0]
    return float(w[below[0]]) if below.size else math.nan


def min_damping(sys: ct.StateSpace, w_min: float = 0.05) -> float:
    """Smallest damping ratio of the closed-loop oscillatory poles faster than ``w_min`` [rad/s]."""
    poles = np.linalg.eigvals(sys.A) if sys.nstates else np.array([])
    osc = poles[(np.abs(poles.imag) > 1e-6) & (np.abs(poles) > w_min)]
    return float(np.min(-osc.real / np.abs(osc))) if osc.size else 1.0


def closed_loop_stable(sys: ct.StateSpace, slow_rps: float = 0.1) -> bool:
    """No closed-loop pole in the right half plane, except slow real ones (|s| < ``slow_rps``).

    The slow exception covers the spiral-like drift of bank, heading and speed that an outer
    loop closes; the inner-loop check must not fail on them.
    """
    poles = np.linalg.eigvals(sys.A) if sys.nstates else np.array([])
    bad = (poles.real > 1e-6) & ~((np.abs(poles) < slow_rps) & (np.abs(poles.imag) < 1e-9))
    return not bool(np.any(bad))


def loop_metrics(builder: LoopBuilder, spec: LoopSpec, bandwidth: bool = True) -> LoopMetrics:
    """Margins, bandwidth (unless ``bandwidth`` is False: ``nan``) and step figures of one loop."""
    loop, cl = builder.loop_and_closed(spec)
    gm_db, pm_deg, wc = margins(loop)
    info, t90, _t, _y = step_figures(cl, spec.window_s)
    bw = command_bandwidth(cl) if bandwidth else math.nan
    return LoopMetrics(
        name=spec.name,
        gm_db=gm_db,
        pm_deg=pm_deg,
        wc_rps=wc,
        bandwidth_rps=bw,
        step={k: float(v) for k, v in info.items()},
        t90_s=t90,
        stable=closed_loop_stable(cl),
        min_damping=min_damping(cl),
    )


def analyse(builder: LoopBuilder) -> dict[str, LoopMetrics]:
    """:func:`loop_metrics` of every loop in :data:`LOOPS`."""
    return {spec.name: loop_metrics(builder, spec) for spec in LOOPS}


# ---------------------------------------------------------------------- optimisation
@dataclass
class TuningResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    inner, guidance : dict
        Tuned gains (rounded as written to the gains file).
    metrics : dict[str, LoopMetrics]
        Linear figures of every loop with the final gains at the design point.
    evaluations : int
        Number of loop evaluations the optimiser made.
    off_design : list of (LinearAirframe, dict[str, LoopMetrics])
        The same figures at the extra flight conditions of a multi-point design.
    """

    inner: dict[str, float]
    guidance: dict[str, float]
    metrics: dict[str, LoopMetrics]
    evaluations: int = 0
    off_design: list = field(default_factory=list)

    def meets(self, targets: Targets) -> bool:
        """True when every loop meets the targets at every design flight condition."""
        return all(m.meets(targets) for m in self.metrics.values()) and all(
            m.meets(targets) for _model, ms in self.off_design for m in ms.values()
        )


def _cost(m: LoopMetrics, targets: Targets, spec: LoopSpec, wc_max: float) -> float:
    if not m.stable:
        return 1e3
    deficit = (
        max(0.0, targets.gm_db - m.gm_db) / targets.gm_db
        + max(0.0, targets.pm_deg - m.pm_deg) / targets.pm_deg
        + max(0.0, m.step["Overshoot"] - targets.overshoot_pct) / targets.overshoot_pct
    )
    if spec.min_damping > 0.0 and m.min_damping < spec.min_damping:
        deficit += (spec.min_damping - m.min_damping) / spec.min_damping
    if math.isfinite(m.wc_rps) and m.wc_rps > wc_max:
        deficit += (m.wc_rps - wc_max) / wc_max
    settle = m.step["SettlingTime"]
    settle = spec.window_s if not math.isfinite(settle) else min(settle, spec.window_s)
    speed = min(m.t90_s, spec.window_s) + 0.5 * settle
    return 100.0 * deficit + speed / spec.window_s


def _round_gain(x: float) -> float:
    """Round to 3 significant digits (what the gains file holds)."""
    if x == 0.0 or not math.isfinite(x):
        return 0.0 if not math.isfinite(x) else x
    return float(f"{x:.3g}")


def tune(
    model: LinearAirframe,
    inner: dict[str, float],
    guidance: dict[str, float],
    targets: Targets = Targets(),
    guidance_dt_s: float = DEFAULT_GUIDANCE_DT_S,
    loops: tuple[str, ...] | None = None,
    max_evals_per_loop: int = 120,
    progress: Callable[[str], None] | None = None,
    extra_models: tuple[LinearAirframe, ...] = (),
    hold: tuple[str, ...] = (),
) -> TuningResult:
    """Optimise the loop gains, inner loops first, to the margin / overshoot targets.

    For each loop in :data:`LOOPS` order, a bounded Nelder-Mead search (scipy) over its gains
    minimises ``100 x (normalised target violations) + (t90 + settling / 2) / window``; the
    violations (against targets tightened by 0.5 dB, 1 deg and 0.5 %, so that rounding the
    gains to three significant digits cannot cross them) are the GM / PM deficits, the
    overshoot excess, a closed-loop damping below the loop's ``min_damping`` and a crossover
    above a cap (a quarter of the actuator lag for the inner loops, a third of the crossover of the loop
    named by ``paced_by`` for the outer loops, which keeps the loops' time scales apart). The
    gains of the loops already designed stay fixed while the next is tuned.

    Parameters
    ----------
    model : LinearAirframe
    inner, guidance : dict
        Starting gains (the current gains file); keys not tuned are kept.
    targets : Targets
    guidance_dt_s : float
        Outer-loop period [s].
    loops : tuple of str, optional
        Loop names to tune (default all); the others keep their gains.
    max_evals_per_loop : int
        Budget of loop evaluations per loop.
    progress : callable, optional
        Called with one line per designed loop.
    extra_models : tuple of LinearAirframe
        Further flight conditions (e.g. the ends of the speed band) designed for at the same
        time: each evaluation takes the worst cost over ``model`` and these, so one set of
        (qbar-scheduled) gains meets the targets at all of them.
    hold : tuple of str
        Gain keys kept at their starting values (not searched).

    Returns
    -------
    TuningResult
    """
    names = tuple(spec.name for spec in LOOPS) if loops is None else tuple(loops)
    for n in names:
        if n not in _LOOP_BY_NAME:
            raise ValueError(f"unknown loop {n!r}; loops: {[s.name for s in LOOPS]}")
    models = (model, *extra_models)
    gains = {"inner": dict(inner), "guidance": dict(guidance)}
    lags = fcs_actuator_lags()
    # Design a little inside the targets so rounding the gains for the file cannot cross them.
    design = Targets(
        gm_db=targets.gm_db + 0.5,
        pm_deg=targets.pm_deg + 1.0,
        overshoot_pct=max(targets.overshoot_pct - 0.5, 0.0),
    )
    evals = 0
    wc_of: list[dict[str, float]] = [{} for _ in models]

    def builders(g: dict) -> list[LoopBuilder]:
        return [LoopBuilder(m, g["inner"], g["guidance"], guidance_dt_s, lags) for m in models]

    for spec in LOOPS:
        if hold:
            spec = dataclasses.replace(spec, gains=tuple(g for g in spec.gains if g[1] not in hold))
        if spec.name not in names or not spec.gains:
            for i, b in enumerate(builders(gains)):
                wc_of[i][spec.name] = loop_metrics(b, spec, bandwidth=False).wc_rps
            continue
        wc_max = []
        for i in range(len(models)):
            paced = wc_of[i].get(spec.paced_by, math.nan) if spec.paced_by else math.nan
            wc_max.append(paced / 3.0 if math.isfinite(paced) else 0.25 * min(lags.values()))
        lo = np.array([g[2] for g in spec.gains])
        hi = np.array([g[3] for g in spec.gains])
        x0 = np.array([gains[t].get(k, 0.5 * (lo_k + hi_k)) for t, k, lo_k, hi_k in spec.gains], float)
        x0 = np.clip(x0, lo, hi)
        loop_design = Targets(design.gm_db, design.pm_deg, min(design.overshoot_pct, spec.overshoot_cap_pct))

        # The loop's values are bound as defaults: evaluate belongs to this iteration only.
        def evaluate(x: np.ndarray, spec=spec, lo=lo, hi=hi, loop_design=loop_design, wc_max=wc_max) -> float:
            nonlocal evals
            evals += 1
            trial = {"inner": dict(gains["inner"]), "guidance": dict(gains["guidance"])}
            for (table, key, _l, _h), value in zip(spec.gains, np.clip(x, lo, hi)):
                trial[table][key] = float(value)
            try:
                # Worst flight condition counts (a single one for a point design).
                return max(
                    _cost(loop_metrics(b, spec, bandwidth=False), loop_design, spec, w)
                    for b, w in zip(builders(trial), wc_max)
                )
            except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
                return 1e3

        # Coarse start: the current gains and a few scalings of them, then a local search.
        starts = [x0] + [np.clip(x0 * f, lo, hi) for f in (0.5, 2.0)]
        costs = [evaluate(x) for x in starts]
        best = starts[int(np.argmin(costs))]
        res = optimize.minimize(
            evaluate,
            best,
            method="Nelder-Mead",
            bounds=list(zip(lo, hi)),
            options={"maxfev": max_evals_per_loop, "xatol": 1e-3, "fatol": 1e-4},
        )
        x_best = res.x if res.fun <= min(costs) else best
        for (table, key, low, h), value in zip(spec.gains, np.clip(x_best, lo, hi)):
            # Search noise on a gain pinned at a zero lower bound is written as 0.
            pinned = low == 0.0 and abs(value) < 1e-3 * h
            gains[table][key] = 0.0 if pinned else _round_gain(float(value))
        ms = [loop_metrics(b, spec, bandwidth=False) for b in builders(gains)]
        for i, m in enumerate(ms):
            wc_of[i][spec.name] = m.wc_rps
        if progress is not None:
            m = ms[0]
            progress(
                f"  {spec.name:<10s} "
                + ", ".join(f"{k}={gains[t][k]:.3g}" for t, k, _l, _h in spec.gains)
                + f"  GM {m.gm_db:.1f} dB PM {m.pm_deg:.1f} deg OS {m.step['Overshoot']:.1f} %"
            )
    all_metrics = [analyse(b) for b in builders(gains)]
    return TuningResult(
        inner=gains["inner"],
        guidance=gains["guidance"],
        metrics=all_metrics[0],
        evaluations=evals,
        off_design=list(zip(extra_models, all_metrics[1:])),
    )


def tuned_keys() -> dict[str, set[str]]:
    """Gain names :func:`tune` may change, per table (``inner`` / ``guidance``)."""
    keys: dict[str, set[str]] = {"inner": set(), "guidance": set()}
    for spec in LOOPS:
        for table, key, _lo, _hi in spec.gains:
            keys[table].add(key)
    return keys


_TUNED_MARK = "# Tuned by uavsim tune:"


def _format_value(x: float) -> str:
    return repr(float(x))


def write_gains(path: Path, base: Path, result: TuningResult, header: str = "") -> None:
    """Write a gains file: ``base`` with the tuned ``[inner]`` / ``[guidance]`` values replaced.

    The file is edited line by line, so every other table, entry and comment of ``base`` stays
    as it is (a tuned value keeps its trailing comment); tuned keys missing from a table are
    appended to it. Only gains already in the table or tuned are written to ``[guidance]``, so
    its limits keep coming from ``[meta]``. ``header`` becomes one ``# Tuned by uavsim tune:``
    comment line at the top (replacing the previous one). The result is checked by reading it
    back with :mod:`tomllib`.

    Parameters
    ----------
    path : Path
        Output file (may equal ``base``).
    base : Path
        Existing gains file to start from.
    result : TuningResult
    header : str
        Text of the marker comment (one line).

    Raises
    ------
    OSError
        If ``base`` cannot be read or ``path`` written.
    ValueError
        If ``base`` is not valid TOML or the edited text does not read back to the new values.
    """
    text = Path(base).read_text()
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"gains file {base} is not valid TOML: {exc}") from exc
    keys = tuned_keys()
    # A point design is flown as constants: a [schedule] the base file may hold is switched off
    # (uavsim tune --envelope writes the schedule and switches it on again).
    inner_new = dict(result.inner)
    inner_new["schedule"] = 0.0
    base_data = tomllib.loads(text)
    if "schedule" in base_data.get("inner", {}) or "schedule" in base_data:
        keys["inner"].add("schedule")
    new = {
        "inner": {k: v for k, v in inner_new.items() if k in keys["inner"]},
        "guidance": {k: v for k, v in result.guidance.items() if k in keys["guidance"]},
    }
    lines = text.splitlines()
    if lines and lines[0].startswith(_TUNED_MARK):
        lines = lines[1:]
    out: list[str] = []
    table = None
    seen: dict[str, set[str]] = {"inner": set(), "guidance": set()}
    last_key_at: dict[str, int] = {}

    def flush_missing(tab: str | None) -> None:
        if tab in new:
            missing = [k for k in new[tab] if k not in seen[tab]]
            at = last_key_at.get(tab, len(out))
            for i, k in enumerate(missing):
                out.insert(
                    at + 1 + i if tab in last_key_at else at + i, f"{k} = {_format_value(new[tab][k])}"
                )
                seen[tab].add(k)

    for line in lines:
        stripped = line.strip()
        if stripped.startswith("[") and not stripped.startswith("[["):
            flush_missing(table)
            table = stripped[1 : stripped.index("]")].strip()
            out.append(line)
            continue
        if table in new and "=" in stripped and not stripped.startswith("#"):
            key_part, rest = line.split("=", 1)
            key = key_part.strip().strip('"')
            comment = ""
            if "#" in rest:
                comment = "   #" + rest.split("#", 1)[1].rstrip()
            if key in new[table]:
                line = f"{key_part.rstrip()} = {_format_value(new[table][key])}{comment}"
            seen[table].add(key)
            out.append(line)
            last_key_at[table] = len(out) - 1
            continue
        out.append(line)
    flush_missing(table)
    for tab in ("inner", "guidance"):
        if new[tab] and not any(ln.strip().startswith(f"[{tab}]") for ln in out):
            out.extend(["", f"[{tab}]"] + [f"{k} = {_format_value(v)}" for k, v in new[tab].items()])
    if header:
        out.insert(0, f"{_TUNED_MARK} {' '.join(header.split())}")
    edited = "\n".join(out) + "\n"
    data = tomllib.loads(edited)
    for tab in ("inner", "guidance"):
        for k, v in new[tab].items():
            if data.get(tab, {}).get(k) != float(v):
                raise ValueError(f"gains file edit failed for [{tab}] {k}")
    Path(path).write_text(edited)


__all__ = [
    "analyse",
    "closed_loop_stable",
    "command_bandwidth",
    "DEFAULT_GUIDANCE_DT_S",
    "loop_metrics",
    "LoopBuilder",
    "LoopMetrics",
    "LOOPS",
    "LoopSpec",
    "linear_interconnect",
    "margins",
    "min_damping",
    "step_figures",
    "Targets",
    "tune",
    "tuned_keys",
    "TuningResult",
    "write_gains",
]
