"""A navigation estimate per UAV, which guidance, formation and mission fly on (issue 12).

The fleet hands each controller the output of one injected :class:`Navigator` per aircraft
(:meth:`uavsim.flight.fleet.Fleet.estimates`) instead of the JSBSim truth; the truth stays in
``Member.state`` for scoring, the engagement model and the logs.

* :class:`IdentityNavigator` (profile ``ideal``) returns the truth object itself: bit-identical.
* :class:`KalmanNavigator` (profile ``tactical``) is a loosely coupled GNSS / IMU / baro filter:
  per ENU axis a two-state ``[position, velocity]`` Kalman filter whose prediction is driven by
  the measured acceleration (:class:`uavsim.flight.sensors.Accelerometer`) and which is updated
  by every GNSS fix (position and velocity, the fix propagated over its latency with the
  estimated velocity) and, on the vertical axis, by the barometer every tick. Attitude and
  heading come from the AHRS, airspeed from the pitot. The GNSS and barometer biases are not
  observable from these measurements and stay in the estimate, as on a real aircraft.

The filter of one axis is :class:`AxisKF`; its steady-state covariance is the solution of the
discrete algebraic Riccati equation (``tests/test_navigation.py`` checks it against
``scipy.linalg.solve_discrete_are``).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from uavsim.core.state import UAVState
from uavsim.flight.sensors import (
    IDEAL,
    Accelerometer,
    Ahrs,
    Baro,
    Gnss,
    Normals,
    Pitot,
    SensorParams,
    aircraft_streams,
    gm_coefficients,
    inner_loop_biases,
    resolve,
)


class Navigator(Protocol):
    """What a UAV believes its state is at sim time ``t_s``, given the truth."""

    def estimate(self, truth: UAVState, t_s: float) -> UAVState:
        """The navigation estimate at ``t_s`` (called once per guidance tick, in time order)."""
        ...


class IdentityNavigator:
    """Perfect knowledge: the estimate is the truth (the same object)."""

    def estimate(self, truth: UAVState, t_s: float) -> UAVState:
        return truth


class AxisKF:
    """Kalman filter of one axis, state ``[p, v]`` [m, m/s], input the measured acceleration.

    Model: ``p' = p + v dt + a dt^2 / 2``, ``v' = v + a dt`` with the acceleration measured
    with white noise of variance ``q`` [m^2/s^4] per step, so that the process noise is
    ``Q = q G G^T``, ``G = [dt^2/2, dt]``. The covariance is held as three floats (plain Python
    arithmetic: far cheaper than numpy for a 2 x 2).

    Parameters
    ----------
    p0, v0 : float
        Initial estimate [m, m/s].
    var_p0, var_v0 : float
        Its variances [m^2, m^2/s^2].
    q : float
        Acceleration noise variance per step [m^2/s^4].
    """

    __slots__ = ("p", "v", "p11", "p12", "p22", "q")

    def __init__(self, p0: float, v0: float, var_p0: float, var_v0: float, q: float) -> None:
        self.p, self.v = p0, v0
        self.p11, self.p12, self.p22 = var_p0, 0.0, var_v0
        self.q = q

    def predict(self, a: float, dt: float) -> None:
        """Propagate over ``dt`` [s] with measured acceleration ``a`` [m/s^2]."""
        dt2 = dt * dt
        self.p += self.v * dt + 0.5 * a * dt2
        self.v += a * dt
        q = self.q
        p11, p12, p22 = self.p11, self.p12, self.p22
        self.p11 = p11 + 2.0 * dt * p12 + dt2 * p22 + 0.25 * q * dt2 * dt2
        self.p12 = p12 + dt * p22 + 0.5 * q * dt2 * dt
        self.p22 = p22 + q * dt2

    def update_position(self, z: float, r: float) -> None:
        """Measurement of the position ``z`` [m] with noise variance ``r`` [m^2]."""
        s = self.p11 + r
        k1, k2 = self.p11 / s, self.p12 / s
        y = z - self.p
        self.p += k1 * y
        self.v += k2 * y
        p11, p12, p22 = self.p11, self.p12, self.p22
        self.p11 = (1.0 - k1) * p11
        self.p12 = (1.0 - k1) * p12
        self.p22 = p22 - k2 * p12

    def update_velocity(self, z: float, r: float) -> None:
        """Measurement of the velocity ``z`` [m/s] with noise variance ``r`` [m^2/s^2]."""
        s = self.p22 + r
        k1, k2 = self.p12 / s, self.p22 / s
        y = z - self.v
        self.p += k1 * y
        self.v += k2 * y
        p11, p12, p22 = self.p11, self.p12, self.p22
        self.p11 = p11 - k1 * p12
        self.p12 = (1.0 - k2) * p12
        self.p22 = (1.0 - k2) * p22

    @property
    def cov(self) -> np.ndarray:
        """The 2 x 2 covariance [m^2, m^2/s, m^2/s^2]."""
        return np.array([[self.p11, self.p12], [self.p12, self.p22]])


#: Floors of the measurement variances, so that a profile with a zero noise stays well posed.
_MIN_VAR = 1e-6


class KalmanNavigator:
    """GNSS / IMU / baro / AHRS / pitot navigation of one UAV (see the module docstring).

    Parameters
    ----------
    params : SensorParams
        Resolved sensor numbers.
    rng : numpy.random.Generator
        This aircraft's sensor stream.
    """

    def __init__(self, params: SensorParams, rng: np.random.Generator) -> None:
        self.params = params
        self.normals = n = Normals(rng)
        self.gnss = Gnss(params, n)
        self.baro = Baro(params, n)
        self.pitot = Pitot(params, n)
        self.ahrs = Ahrs(params, n)
        self.imu = Accelerometer(params, n)
        p = params
        self.r_pos = (max(p.gnss_pos_noise_m**2, _MIN_VAR),) * 2 + (max(p.gnss_vert_noise_m**2, _MIN_VAR),)
        self.r_vel = max(p.gnss_vel_noise_mps**2, _MIN_VAR)
        self.r_baro = max(p.baro_noise_m**2 + p.baro_bias_sigma_m**2, _MIN_VAR)
        q = max(p.imu_accel_noise_mps2**2 + p.imu_accel_bias_sigma_mps2**2, _MIN_VAR)
        self.q = q
        self.axes: list[AxisKF] | None = None
        self.t_prev: float | None = None
        #: Running sums of the squared horizontal and vertical position errors [m^2], samples.
        self.err2_h = 0.0
        self.err2_v = 0.0
        self.n_err = 0

    def _init(self, pos: list[float], vel: list[float]) -> None:
        p = self.params
        var_p = max(p.gnss_pos_noise_m**2 + p.gnss_bias_sigma_m**2, _MIN_VAR)
        var_v = max(p.gnss_vel_noise_mps**2, _MIN_VAR)
        # The aircraft starts from a fix of its receiver: truth + the receiver's bias.
        b = self.gnss.bias_now()
        self.axes = [AxisKF(pos[i] + b[i], vel[i], var_p, var_v, self.q) for i in range(3)]

    def estimate(self, truth: UAVState, t_s: float) -> UAVState:
        if truth.status != "ok":
            return truth
        pos = truth.pos_enu_m.tolist()
        vel = truth.vel_enu_mps.tolist()
        if self.axes is None:
            self._init(pos, vel)
        axes = self.axes
        assert axes is not None
        ax, ay, az = axes
        dt = 0.0 if self.t_prev is None else t_s - self.t_prev
        self.t_prev = t_s
        z = self.normals.take(12)  # this tick's draws: 3 accel, 2 baro, 6 AHRS, 1 pitot
        acc = self.imu.sample(vel, dt, z)
        if dt > 0.0:
            ax.predict(acc[0], dt)
            ay.predict(acc[1], dt)
            az.predict(acc[2], dt)
            az.update_position(self.baro.sample(pos[2], dt, z[3], z[4]), self.r_baro)
        fix = self.gnss.sample(pos, vel, t_s)
        if fix is not None:
            lat = t_s - fix.t_valid_s  # propagate the old fix to now with the estimated velocity
            for i in range(3):
                a = axes[i]
                a.update_position(fix.pos_enu_m[i] + a.v * lat, self.r_pos[i])
                a.update_velocity(fix.vel_enu_mps[i], self.r_vel)
        roll, pitch, yaw, p, q, r = self.ahrs.sample(truth, dt, z[5:11])
        ex, ey, dz = ax.p - pos[0], ay.p - pos[1], az.p - pos[2]
        self.err2_h += ex * ex + ey * ey
        self.err2_v += dz * dz
        self.n_err += 1
        # A shallow copy without dataclasses.replace (which re-runs __init__: 5x the cost).
        est = object.__new__(UAVState)
        d = est.__dict__
        d.update(truth.__dict__)
        d["pos_enu_m"] = np.array((ax.p, ay.p, az.p))
        d["vel_enu_mps"] = np.array((ax.v, ay.v, az.v))
        d["alt_msl_m"] = truth.alt_msl_m + dz
        d["alt_agl_m"] = truth.alt_agl_m + dz
        d["roll_rad"] = roll
        d["pitch_rad"] = pitch
        d["yaw_rad"] = yaw
        d["course_rad"] = math.atan2(ay.v, ax.v)
        d["groundspeed_mps"] = math.hypot(ax.v, ay.v)
        d["airspeed_mps"] = self.pitot.sample(truth.airspeed_mps, z[11])
        d["p_rps"] = p
        d["q_rps"] = q
        d["r_rps"] = r
        return est

    def error_rms(self) -> dict[str, float | int | None]:
        """Estimate-vs-truth position RMS so far: horizontal, vertical, 3-D [m], and samples."""
        n = self.n_err
        if n == 0:
            return {"horizontal_rms_m": None, "vertical_rms_m": None, "position_rms_m": None, "samples": 0}
        return {
            "horizontal_rms_m": math.sqrt(self.err2_h / n),
            "vertical_rms_m": math.sqrt(self.err2_v / n),
            "position_rms_m": math.sqrt((self.err2_h + self.err2_v) / n),
            "samples": n,
        }


class FleetNavigation(Protocol):
    """The navigation of a whole fleet at once (the fleet-level form of :class:`Navigator`)."""

    def estimates(self, truths: Mapping[int, UAVState], t_s: float) -> dict[int, UAVState]:
        """Each aircraft's estimate at ``t_s`` (called once per guidance tick, in time order)."""
        ...


#: Ticks of standard normal draws taken per aircraft at a time, and draws per tick.
_BLOCK, _PER_TICK = 256, 21


class FleetKalmanNavigator:
    """:class:`KalmanNavigator`'s filter and sensors for every aircraft of a fleet, as arrays.

    The same models and equations (per ENU axis a ``[p, v]`` Kalman filter, GNSS / baro / AHRS /
    pitot / accelerometer errors as in :mod:`uavsim.flight.sensors`), computed for all aircraft
    with a few numpy operations per tick instead of per-aircraft Python: the cost of a tick
    barely grows with the fleet. Every aircraft still draws only from its own stream. All
    aircraft share one covariance per axis (same sensors, same update times: the covariance
    does not depend on the data).

    Parameters
    ----------
    params : SensorParams
        Resolved sensor numbers.
    streams : dict
        Aircraft id -> its sensor generator.
    """

    def __init__(self, params: SensorParams, streams: Mapping[int, np.random.Generator]) -> None:
        p = params
        self.params = p
        self.ids = list(streams)
        self.rngs = [streams[u] for u in self.ids]
        w0 = np.array([r.standard_normal(12) for r in self.rngs]).reshape(len(self.ids), 12)
        self.sig_gnss_bias = np.array([1.0, 1.0, 2.0]) * p.gnss_bias_sigma_m  # vertical ~2x (Gnss)
        self.gnss_bias = w0[:, 0:3] * self.sig_gnss_bias
        self.baro_bias = w0[:, 3] * p.baro_bias_sigma_m
        self.sig_att = np.array(
            [p.ahrs_attitude_sigma_rad, p.ahrs_attitude_sigma_rad, p.ahrs_heading_sigma_rad]
        )
        self.att_err = w0[:, 4:7] * self.sig_att
        self.acc_bias = w0[:, 7:10] * p.imu_accel_bias_sigma_mps2
        self.pitot_bias = w0[:, 10] * p.pitot_bias_sigma_mps
        self.sig_pos = np.array([p.gnss_pos_noise_m, p.gnss_pos_noise_m, p.gnss_vert_noise_m])
        self.r_pos = np.maximum(self.sig_pos**2, _MIN_VAR)
        self.r_vel = max(p.gnss_vel_noise_mps**2, _MIN_VAR)
        self.r_baro = max(p.baro_noise_m**2 + p.baro_bias_sigma_m**2, _MIN_VAR)
        self.q = max(p.imu_accel_noise_mps2**2 + p.imu_accel_bias_sigma_mps2**2, _MIN_VAR)
        self.var_p0 = max(p.gnss_pos_noise_m**2 + p.gnss_bias_sigma_m**2, _MIN_VAR)
        self.var_v0 = max(p.gnss_vel_noise_mps**2, _MIN_VAR)
        self.period_s = 1.0 / p.gnss_rate_hz
        self.gnss_gm = gm_coefficients(1.0, p.gnss_bias_tau_s, self.period_s)
        self.x: np.ndarray | None = None
        self.v = np.zeros((len(self.ids), 3))
        self.v_prev: np.ndarray | None = None
        self.p11 = np.full(3, self.var_p0)
        self.p12 = np.zeros(3)
        self.p22 = np.full(3, self.var_v0)
        self.t_prev: float | None = None
        self.next_fix_s = 0.0
        self.pending: deque[tuple[float, float, np.ndarray, np.ndarray]] = deque()
        self._z = np.zeros((0, len(self.ids), _PER_TICK))
        self._k = 0
        self._dt = -1.0
        self._gm_tick = (1.0, 0.0, 1.0, np.zeros(3))
        self.err2_h = np.zeros(len(self.ids))
        self.err2_v = np.zeros(len(self.ids))
        self.n_err = np.zeros(len(self.ids), dtype=int)

    def _draws(self) -> np.ndarray:
        if self._k >= len(self._z):
            self._z = np.stack([r.standard_normal((_BLOCK, _PER_TICK)) for r in self.rngs], axis=1)
            self._k = 0
        z = self._z[self._k]
        self._k += 1
        return z

    def _update_pos(self, cols: slice, meas: np.ndarray, r: np.ndarray | float) -> None:
        """Position measurement of the axes ``cols`` for every aircraft (variance ``r``)."""
        assert self.x is not None
        p11, p12, p22 = self.p11[cols], self.p12[cols], self.p22[cols]
        s = p11 + r
        k1, k2 = p11 / s, p12 / s
        y = meas - self.x[:, cols]
        self.x[:, cols] += k1 * y
        self.v[:, cols] += k2 * y
        self.p11[cols], self.p12[cols], self.p22[cols] = (1.0 - k1) * p11, (1.0 - k1) * p12, p22 - k2 * p12

    def _update_vel(self, meas: np.ndarray, r: float) -> None:
        assert self.x is not None
        p11, p12, p22 = self.p11, self.p12, self.p22
        s = p22 + r
        k1, k2 = p12 / s, p22 / s
        y = meas - self.v
        self.x += k1 * y
        self.v += k2 * y
        self.p11, self.p12, self.p22 = p11 - k1 * p12, (1.0 - k2) * p12, (1.0 - k2) * p22

    def estimates(self, truths: Mapping[int, UAVState], t_s: float) -> dict[int, UAVState]:
        p = self.params
        sts = [truths[u] for u in self.ids]
        pos = np.array([s.pos_enu_m for s in sts], dtype=float).reshape(-1, 3)
        vel = np.array([s.vel_enu_mps for s in sts], dtype=float).reshape(-1, 3)
        if self.x is None:  # start from a fix of each receiver: truth + its bias
            self.x = pos + self.gnss_bias
            self.v = vel.copy()
        else:  # fresh arrays every tick: the rows handed out last tick stay as they were
            self.x = self.x.copy()
            self.v = self.v.copy()
        dt = 0.0 if self.t_prev is None else t_s - self.t_prev
        self.t_prev = t_s
        z = self._draws()
        acc = self.acc_bias + z[:, 0:3] * p.imu_accel_noise_mps2
        if self.v_prev is not None and dt > 0.0:
            acc = acc + (vel - self.v_prev) / dt
        self.v_prev = vel
        if dt > 0.0:
            if dt != self._dt:
                self._dt = dt
                pb, qb = gm_coefficients(p.baro_bias_sigma_m, p.baro_bias_tau_s, dt)
                pa, _ = gm_coefficients(1.0, p.ahrs_tau_s, dt)
                self._gm_tick = (pb, qb, pa, self.sig_att * math.sqrt(max(0.0, 1.0 - pa * pa)))
            pb, qb, pa, qa = self._gm_tick
            dt2 = dt * dt
            self.x += self.v * dt + 0.5 * acc * dt2
            self.v += acc * dt
            q = self.q
            p11, p12, p22 = self.p11, self.p12, self.p22
            self.p11 = p11 + 2.0 * dt * p12 + dt2 * p22 + 0.25 * q * dt2 * dt2
            self.p12 = p12 + dt * p22 + 0.5 * q * dt2 * dt
            self.p22 = p22 + q * dt2
            self.baro_bias = pb * self.baro_bias + qb * z[:, 3]
            self.att_err = pa * self.att_err + qa * z[:, 4:7]
            baro = pos[:, 2:3] + (self.baro_bias + z[:, 7] * p.baro_noise_m)[:, None]
            self._update_pos(slice(2, 3), baro, self.r_baro)
        eps = 1e-9
        if t_s + eps >= self.next_fix_s:
            self.next_fix_s += self.period_s
            phi, q1 = self.gnss_gm
            self.gnss_bias = phi * self.gnss_bias + q1 * self.sig_gnss_bias * z[:, 8:11]
            fp = pos + self.gnss_bias + z[:, 11:14] * self.sig_pos
            fv = vel + z[:, 14:17] * p.gnss_vel_noise_mps
            self.pending.append((t_s + p.gnss_latency_s, t_s, fp, fv))
        if self.pending and self.pending[0][0] <= t_s + eps:
            _, t_valid, fp, fv = self.pending.popleft()
            self._update_pos(slice(0, 3), fp + self.v * (t_s - t_valid), self.r_pos)
            self._update_vel(fv, self.r_vel)
        x, v = self.x, self.v
        err = x - pos
        alive = np.array([s.status == "ok" for s in sts])
        self.err2_h += np.where(alive, err[:, 0] ** 2 + err[:, 1] ** 2, 0.0)
        self.err2_v += np.where(alive, err[:, 2] ** 2, 0.0)
        self.n_err += alive
        att = self.att_err.tolist()
        dz = err[:, 2].tolist()
        course = np.arctan2(v[:, 1], v[:, 0]).tolist()
        gs = np.hypot(v[:, 0], v[:, 1]).tolist()
        wp = (self.pitot_bias + z[:, 17] * p.pitot_noise_mps).tolist()
        rates = (z[:, 18:21] * p.ahrs_rate_noise_rps).tolist()
        out: dict[int, UAVState] = {}
        two_pi, pi = 2.0 * math.pi, math.pi
        for i, (uid, s) in enumerate(zip(self.ids, sts)):
            if s.status != "ok":
                out[uid] = s
                continue
            e, r = att[i], rates[i]
            est = object.__new__(UAVState)  # a shallow copy without re-running __init__
            d = est.__dict__
            d.update(s.__dict__)
            d["pos_enu_m"] = x[i]
            d["vel_enu_mps"] = v[i]
            d["alt_msl_m"] = s.alt_msl_m + dz[i]
            d["alt_agl_m"] = s.alt_agl_m + dz[i]
            d["roll_rad"] = s.roll_rad + e[0]
            d["pitch_rad"] = s.pitch_rad + e[1]
            d["yaw_rad"] = (s.yaw_rad + e[2] + pi) % two_pi - pi
            d["course_rad"] = course[i]
            d["groundspeed_mps"] = gs[i]
            a = s.airspeed_mps + wp[i]
            d["airspeed_mps"] = a if a > 0.0 else 0.0
            d["p_rps"] = s.p_rps + r[0]
            d["q_rps"] = s.q_rps + r[1]
            d["r_rps"] = s.r_rps + r[2]
            out[uid] = est
        for uid, st in truths.items():
            out.setdefault(uid, st)
        return out

    def error_rms(self) -> dict[int, dict[str, float | int | None]]:
        """Per aircraft: estimate-vs-truth position RMS so far, horizontal / vertical / 3-D [m]."""
        res: dict[int, dict[str, float | int | None]] = {}
        for i, uid in enumerate(self.ids):
            n = int(self.n_err[i])
            if n == 0:
                res[uid] = {
                    "horizontal_rms_m": None,
                    "vertical_rms_m": None,
                    "position_rms_m": None,
                    "samples": 0,
                }
                continue
            h, v = float(self.err2_h[i]), float(self.err2_v[i])
            res[uid] = {
                "horizontal_rms_m": math.sqrt(h / n),
                "vertical_rms_m": math.sqrt(v / n),
                "position_rms_m": math.sqrt((h + v) / n),
                "samples": n,
            }
        return res


def setup_navigation(sc: Any, fleet: Any, seed: int) -> dict[str, Any] | None:
    """Install the ``[sensors]`` section of ``sc`` on ``fleet``; None when the section is absent.

    Draws one stream per aircraft from ``SeedSequence(seed)`` (see
    :func:`uavsim.flight.sensors.aircraft_streams`), switches the JSBSim inner-loop sensors on
    when the profile asks for them (writing their turn-on biases; JSBSim's generator, which draws
    their noise, was seeded once per aircraft by the fleet, :func:`uavsim.flight.fleet.jsbsim_seed`),
    and gives each aircraft a :class:`KalmanNavigator` (or the
    identity when every navigation error is zero). Returns the resolved parameters as a dict
    (for the summary) or None.
    """
    spec = sc.section("sensors")
    if spec is None:
        return None
    params = resolve(spec)
    if params == IDEAL:
        return {"profile": spec.profile, "inner_loop": False, "estimator": "identity"}
    streams = aircraft_streams(np.random.SeedSequence(seed), list(fleet.members))
    for uid, m in fleet.members.items():
        rng = streams[uid]
        af = m.airframe
        if params.imu_inner_loop:
            for prop, value in inner_loop_biases(params, rng).items():
                af.set_property(prop, value)
            af.set_property("sensors/active", 1.0)
    # The fleet-level filter (KalmanNavigator's equations as arrays; per-UAV Python would cost
    # as much as JSBSim itself at 32 aircraft).
    fleet.navigation = FleetKalmanNavigator(params, streams)
    return {"profile": spec.profile, "inner_loop": params.imu_inner_loop, "estimator": "kalman"}
