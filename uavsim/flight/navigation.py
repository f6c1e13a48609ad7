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
    does not depend on the data), held as plain floats (Python arithmetic on three numbers is
    cheaper than numpy on 3-vectors, and rounds the same).

    Each aircraft takes ``_PER_TICK`` standard normal draws a tick, ``_BLOCK`` ticks at a time
    (:meth:`_refill`), by column: accelerometer noise 0-2, baro bias step 3, AHRS error steps
    4-6, baro noise 7, GNSS bias steps 8-10, GNSS position noise 11-13, GNSS velocity noise
    14-16, pitot noise 17, rate noise 18-20. ``tests/test_navigation.py`` checks the arrays
    against a per-aircraft scalar reference on the same draws (:class:`AxisKF` and floats).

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
        n = len(self.ids)
        w0 = np.array([r.standard_normal(12) for r in self.rngs]).reshape(n, 12)
        self.sig_gnss_bias = np.array([1.0, 1.0, 2.0]) * p.gnss_bias_sigma_m  # vertical ~2x (Gnss)
        self.gnss_bias = w0[:, 0:3] * self.sig_gnss_bias
        self.sig_att = np.array(
            [p.ahrs_attitude_sigma_rad, p.ahrs_attitude_sigma_rad, p.ahrs_heading_sigma_rad]
        )
        #: The Gauss-Markov errors of each aircraft, [baro bias [m], roll, pitch, heading [rad]]:
        #: one array, so that one tick's step of all four is two multiplies and an add.
        self.gm = np.column_stack((w0[:, 3] * p.baro_bias_sigma_m, w0[:, 4:7] * self.sig_att))
        self.acc_bias = w0[:, 7:10] * p.imu_accel_bias_sigma_mps2
        self.pitot_bias = w0[:, 10] * p.pitot_bias_sigma_mps
        self.sig_pos = np.array([p.gnss_pos_noise_m, p.gnss_pos_noise_m, p.gnss_vert_noise_m])
        self.r_pos = np.maximum(self.sig_pos**2, _MIN_VAR).tolist()
        self.r_vel = max(p.gnss_vel_noise_mps**2, _MIN_VAR)
        self.r_baro = max(p.baro_noise_m**2 + p.baro_bias_sigma_m**2, _MIN_VAR)
        self.q = max(p.imu_accel_noise_mps2**2 + p.imu_accel_bias_sigma_mps2**2, _MIN_VAR)
        self.var_p0 = max(p.gnss_pos_noise_m**2 + p.gnss_bias_sigma_m**2, _MIN_VAR)
        self.var_v0 = max(p.gnss_vel_noise_mps**2, _MIN_VAR)
        self.period_s = 1.0 / p.gnss_rate_hz
        phi, q1 = gm_coefficients(1.0, p.gnss_bias_tau_s, self.period_s)
        self._gnss_step = (phi, q1 * self.sig_gnss_bias)
        self.x: np.ndarray | None = None
        self.v = np.zeros((n, 3))
        self.v_prev: np.ndarray | None = None
        #: The shared covariance, per axis E, N, U [m^2, m^2/s, m^2/s^2].
        self.p11 = [self.var_p0] * 3
        self.p12 = [0.0] * 3
        self.p22 = [self.var_v0] * 3
        self.t_prev: float | None = None
        self.next_fix_s = 0.0
        self.pending: deque[tuple[float, float, np.ndarray, np.ndarray]] = deque()
        self._k = _BLOCK  # ticks used of the current block: the first tick draws one
        self._z = self._acc = self._baro = self._out = np.zeros((n, 0, 0))
        self._dt = -1.0
        self._gm_coef = (np.ones(4), np.zeros(4))
        self.err2_h = np.zeros(n)
        self.err2_v = np.zeros(n)
        self.n_err = np.zeros(n, dtype=int)

    def _refill(self) -> None:
        """The next ``_BLOCK`` ticks of draws of every aircraft (straight into its rows of one
        buffer), and the noises that do not depend on the tick's state, scaled for the block."""
        p = self.params
        z = np.empty((len(self.rngs), _BLOCK, _PER_TICK))
        for r, rows in zip(self.rngs, z):
            r.standard_normal(out=rows)
        self._z = z
        self._acc = self.acc_bias[:, None, :] + z[:, :, 0:3] * p.imu_accel_noise_mps2
        self._baro = z[:, :, 7] * p.baro_noise_m
        # Per tick, the columns handed to the estimates: attitude errors 0-2 (written each
        # tick), rate noise 3-5, the altitude correction 6, course 7, ground speed 8, pitot 9.
        out = np.empty((len(self.rngs), _BLOCK, 10))
        out[:, :, 3:6] = z[:, :, 18:21] * p.ahrs_rate_noise_rps
        out[:, :, 9] = self.pitot_bias[:, None] + z[:, :, 17] * p.pitot_noise_mps
        self._out = out
        self._k = 0

    def _predict_cov(self, dt: float) -> None:
        """Propagate the shared covariance over ``dt`` [s] (as :meth:`AxisKF.predict`)."""
        dt2 = dt * dt
        q = self.q
        c11, c12, c22 = self.p11, self.p12, self.p22
        for i in range(3):
            p11, p12, p22 = c11[i], c12[i], c22[i]
            c11[i] = p11 + 2.0 * dt * p12 + dt2 * p22 + 0.25 * q * dt2 * dt2
            c12[i] = p12 + dt * p22 + 0.5 * q * dt2 * dt
            c22[i] = p22 + q * dt2

    def _gain_pos(self, i: int, r: float) -> tuple[float, float]:
        """Gains ``(k_p, k_v)`` of a position measurement (variance ``r`` [m^2]) of axis ``i``;
        updates the covariance (as :meth:`AxisKF.update_position`)."""
        p11, p12, p22 = self.p11[i], self.p12[i], self.p22[i]
        s = p11 + r
        k1, k2 = p11 / s, p12 / s
        self.p11[i], self.p12[i], self.p22[i] = (1.0 - k1) * p11, (1.0 - k1) * p12, p22 - k2 * p12
        return k1, k2

    def _gain_vel(self, i: int, r: float) -> tuple[float, float]:
        """Gains ``(k_p, k_v)`` of a velocity measurement (variance ``r`` [m^2/s^2]) of axis
        ``i``; updates the covariance (as :meth:`AxisKF.update_velocity`)."""
        p11, p12, p22 = self.p11[i], self.p12[i], self.p22[i]
        s = p22 + r
        k1, k2 = p12 / s, p22 / s
        self.p11[i], self.p12[i], self.p22[i] = p11 - k1 * p12, (1.0 - k2) * p12, (1.0 - k2) * p22
        return k1, k2

    def _gm_step(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(phi, q)`` of the baro bias and AHRS errors over ``dt`` [s] (cached: dt is fixed)."""
        if dt != self._dt:
            p = self.params
            self._dt = dt
            pb, qb = gm_coefficients(p.baro_bias_sigma_m, p.baro_bias_tau_s, dt)
            pa, _ = gm_coefficients(1.0, p.ahrs_tau_s, dt)
            qa = self.sig_att * math.sqrt(max(0.0, 1.0 - pa * pa))
            self._gm_coef = (np.array([pb, pa, pa, pa]), np.concatenate(([qb], qa)))
        return self._gm_coef

    def _filter(self, pos: np.ndarray, vel: np.ndarray, t_s: float, k: int) -> None:
        """Tick ``k`` of the block: predict, baro and GNSS updates of every aircraft into fresh
        ``self.x``, ``self.v`` (the rows handed out last tick stay as they were)."""
        p = self.params
        dt = 0.0 if self.t_prev is None else t_s - self.t_prev
        self.t_prev = t_s
        acc = self._acc[:, k]
        if self.v_prev is not None and dt > 0.0:
            acc = acc + (vel - self.v_prev) / dt
        self.v_prev = vel
        if self.x is None:  # start from a fix of each receiver: truth + its bias
            x, v = pos + self.gnss_bias, vel.copy()
        elif dt > 0.0:
            x = self.x + (self.v * dt + 0.5 * acc * (dt * dt))
            v = self.v + acc * dt
        else:
            x, v = self.x.copy(), self.v.copy()
        if dt > 0.0:
            self._predict_cov(dt)
            phi, q = self._gm_step(dt)
            self.gm = gm = phi * self.gm + q * self._z[:, k, 3:7]
            k1, k2 = self._gain_pos(2, self.r_baro)
            xz, vz = x[:, 2], v[:, 2]  # views: the updates below write into x and v
            y = pos[:, 2] + (gm[:, 0] + self._baro[:, k]) - xz
            xz += k1 * y
            vz += k2 * y
        eps = 1e-9
        if t_s + eps >= self.next_fix_s:
            self.next_fix_s += self.period_s
            phi_g, q_g = self._gnss_step
            z = self._z[:, k]
            self.gnss_bias = phi_g * self.gnss_bias + q_g * z[:, 8:11]
            fp = pos + self.gnss_bias + z[:, 11:14] * self.sig_pos
            fv = vel + z[:, 14:17] * p.gnss_vel_noise_mps
            self.pending.append((t_s + p.gnss_latency_s, t_s, fp, fv))
        if self.pending and self.pending[0][0] <= t_s + eps:
            _, t_valid, fp, fv = self.pending.popleft()
            kp = [self._gain_pos(i, self.r_pos[i]) for i in range(3)]
            y = fp + v * (t_s - t_valid) - x  # the old fix propagated to now with the estimate
            x += np.array([g[0] for g in kp]) * y
            v += np.array([g[1] for g in kp]) * y
            kv = [self._gain_vel(i, self.r_vel) for i in range(3)]
            y = fv - v
            x += np.array([g[0] for g in kv]) * y
            v += np.array([g[1] for g in kv]) * y
        self.x, self.v = x, v

    def estimates(self, truths: Mapping[int, UAVState], t_s: float) -> dict[int, UAVState]:
        ids = self.ids
        n = len(ids)
        if n == 0:
            return dict(truths)
        sts = [truths[u] for u in ids]
        pv = np.concatenate([s.pos_enu_m for s in sts] + [s.vel_enu_mps for s in sts], dtype=float)
        pos, vel = pv.reshape(2, n, 3)
        if self._k >= _BLOCK:
            self._refill()
        k = self._k
        self._k += 1
        self._filter(pos, vel, t_s, k)
        x, v = self.x, self.v
        assert x is not None
        err = x - pos
        statuses = [s.status for s in sts]
        if statuses.count("ok") == n:  # every aircraft flies: no mask
            e2 = err * err
            self.err2_h += e2[:, 0] + e2[:, 1]
            self.err2_v += e2[:, 2]
            self.n_err += 1
        else:
            alive = np.array([s == "ok" for s in statuses])
            self.err2_h += np.where(alive, err[:, 0] ** 2 + err[:, 1] ** 2, 0.0)
            self.err2_v += np.where(alive, err[:, 2] ** 2, 0.0)
            self.n_err += alive
        o = self._out[:, k]  # this tick's columns (see _refill), one tolist for them all
        o[:, 0:3] = self.gm[:, 1:4]
        o[:, 6] = err[:, 2]
        vx, vy = v[:, 0], v[:, 1]
        np.arctan2(vy, vx, out=o[:, 7])
        np.hypot(vx, vy, out=o[:, 8])
        out: dict[int, UAVState] = {}
        two_pi, pi = 2.0 * math.pi, math.pi
        new = object.__new__
        for uid, s, xi, vi, (e0, e1, e2, r0, r1, r2, dzi, ci, gi, wi) in zip(ids, sts, x, v, o.tolist()):
            if s.status != "ok":
                out[uid] = s
                continue
            # A shallow copy without re-running __init__: the truth's dict copied and the
            # believed fields overwritten (a third cheaper than filling the new object's own dict).
            sd = s.__dict__
            d = sd.copy()
            d["pos_enu_m"] = xi
            d["vel_enu_mps"] = vi
            d["alt_msl_m"] = sd["alt_msl_m"] + dzi
            d["alt_agl_m"] = sd["alt_agl_m"] + dzi
            d["roll_rad"] = sd["roll_rad"] + e0
            d["pitch_rad"] = sd["pitch_rad"] + e1
            d["yaw_rad"] = (sd["yaw_rad"] + e2 + pi) % two_pi - pi
            d["course_rad"] = ci
            d["groundspeed_mps"] = gi
            a = sd["airspeed_mps"] + wi
            d["airspeed_mps"] = a if a > 0.0 else 0.0
            d["p_rps"] = sd["p_rps"] + r0
            d["q_rps"] = sd["q_rps"] + r1
            d["r_rps"] = sd["r_rps"] + r2
            est = new(UAVState)
            est.__dict__ = d
            out[uid] = est
        if len(out) != len(truths):  # aircraft the navigator does not know fly on the truth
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
