"""The fleet-level navigation arrays (FleetKalmanNavigator) against a per-aircraft scalar reference.

The reference below is the filter written out aircraft by aircraft in plain floats: one
:class:`AxisKF` per axis, one :class:`GaussMarkov` per wandering error, a queue of GNSS fixes
per aircraft, fed from the same streams in the same order as the arrays (12 turn-on draws,
then blocks of 256 ticks x 21 draws, the columns in the order the navigator documents). Random
truth states (crossing the +-pi heading wrap, two aircraft ending mid-run) must give the same
estimate field by field to 1e-9.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from uavsim.core.state import UAVState
from uavsim.flight.navigation import AxisKF, FleetKalmanNavigator
from uavsim.flight.sensors import TACTICAL, GaussMarkov, SensorParams, aircraft_streams

DT = 0.05
BLOCK, PER_TICK = 256, 21
MIN_VAR = 1e-6


class _ScalarAircraft:
    """One aircraft's sensors and filter in floats (the reference)."""

    def __init__(self, p: SensorParams, rng: np.random.Generator) -> None:
        self.p, self.rng = p, rng
        w = rng.standard_normal(12).tolist()
        tau, sig = p.gnss_bias_tau_s, p.gnss_bias_sigma_m
        self.gnss = [GaussMarkov(s, tau, w[i]) for i, s in enumerate((sig, sig, 2.0 * sig))]
        self.baro = GaussMarkov(p.baro_bias_sigma_m, p.baro_bias_tau_s, w[3])
        sa, sh = p.ahrs_attitude_sigma_rad, p.ahrs_heading_sigma_rad
        self.att = [GaussMarkov(s, p.ahrs_tau_s, w[4 + i]) for i, s in enumerate((sa, sa, sh))]
        self.acc_bias = [w[7 + i] * p.imu_accel_bias_sigma_mps2 for i in range(3)]
        self.pitot_bias = w[10] * p.pitot_bias_sigma_mps
        self.q = max(p.imu_accel_noise_mps2**2 + p.imu_accel_bias_sigma_mps2**2, MIN_VAR)
        self.var_p0 = max(p.gnss_pos_noise_m**2 + p.gnss_bias_sigma_m**2, MIN_VAR)
        self.var_v0 = max(p.gnss_vel_noise_mps**2, MIN_VAR)
        sp = (p.gnss_pos_noise_m, p.gnss_pos_noise_m, p.gnss_vert_noise_m)
        self.sig_pos = sp
        self.r_pos = [max(s * s, MIN_VAR) for s in sp]
        self.r_vel = max(p.gnss_vel_noise_mps**2, MIN_VAR)
        self.r_baro = max(p.baro_noise_m**2 + p.baro_bias_sigma_m**2, MIN_VAR)
        self.period = 1.0 / p.gnss_rate_hz
        self.next_fix = 0.0
        self.pending: deque[tuple[float, float, list[float], list[float]]] = deque()
        self.axes: list[AxisKF] | None = None
        self.t_prev: float | None = None
        self.v_prev: list[float] | None = None
        self.block: list[list[float]] = []
        self.err2_h = self.err2_v = 0.0
        self.n = 0

    def _z(self) -> list[float]:
        if not self.block:
            self.block = self.rng.standard_normal((BLOCK, PER_TICK)).tolist()[::-1]
        return self.block.pop()

    def estimate(self, s: UAVState, t: float) -> dict[str, float | list[float]]:
        p = self.p
        z = self._z()  # drawn every tick, also for an aircraft that no longer flies
        pos, vel = s.pos_enu_m.tolist(), s.vel_enu_mps.tolist()
        if self.axes is None:
            b = [g.value for g in self.gnss]
            self.axes = [AxisKF(pos[i] + b[i], vel[i], self.var_p0, self.var_v0, self.q) for i in range(3)]
        dt = 0.0 if self.t_prev is None else t - self.t_prev
        self.t_prev = t
        acc = [self.acc_bias[i] + z[i] * p.imu_accel_noise_mps2 for i in range(3)]
        if self.v_prev is not None and dt > 0.0:
            acc = [acc[i] + (vel[i] - self.v_prev[i]) / dt for i in range(3)]
        self.v_prev = vel
        if dt > 0.0:
            for i, a in enumerate(self.axes):
                a.predict(acc[i], dt)
            self.baro.step(dt, z[3])
            for i, g in enumerate(self.att):
                g.step(dt, z[4 + i])
            self.axes[2].update_position(pos[2] + (self.baro.value + z[7] * p.baro_noise_m), self.r_baro)
        if t + 1e-9 >= self.next_fix:
            self.next_fix += self.period
            b = [g.step(self.period, z[8 + i]) for i, g in enumerate(self.gnss)]
            fp = [pos[i] + b[i] + z[11 + i] * self.sig_pos[i] for i in range(3)]
            fv = [vel[i] + z[14 + i] * p.gnss_vel_noise_mps for i in range(3)]
            self.pending.append((t + p.gnss_latency_s, t, fp, fv))
        if self.pending and self.pending[0][0] <= t + 1e-9:
            _, t_valid, fp, fv = self.pending.popleft()
            for i, a in enumerate(self.axes):
                a.update_position(fp[i] + a.v * (t - t_valid), self.r_pos[i])
            for i, a in enumerate(self.axes):
                a.update_velocity(fv[i], self.r_vel)
        ex, ey, ez = (a.p - pos[i] for i, a in enumerate(self.axes))
        if s.status == "ok":
            self.err2_h += ex * ex + ey * ey
            self.err2_v += ez * ez
            self.n += 1
        vx, vy = self.axes[0].v, self.axes[1].v
        yaw = s.yaw_rad + self.att[2].value
        yaw = (yaw + math.pi) % (2.0 * math.pi) - math.pi
        return {
            "pos_enu_m": [a.p for a in self.axes],
            "vel_enu_mps": [a.v for a in self.axes],
            "alt_msl_m": s.alt_msl_m + ez,
            "alt_agl_m": s.alt_agl_m + ez,
            "roll_rad": s.roll_rad + self.att[0].value,
            "pitch_rad": s.pitch_rad + self.att[1].value,
            "yaw_rad": yaw,
            "course_rad": math.atan2(vy, vx),
            "groundspeed_mps": math.hypot(vx, vy),
            "airspeed_mps": max(0.0, s.airspeed_mps + self.pitot_bias + z[17] * p.pitot_noise_mps),
            "p_rps": s.p_rps + z[18] * p.ahrs_rate_noise_rps,
            "q_rps": s.q_rps + z[19] * p.ahrs_rate_noise_rps,
            "r_rps": s.r_rps + z[20] * p.ahrs_rate_noise_rps,
        }


def _truths(rng: np.random.Generator, ids: list[int], pos: np.ndarray, vel: np.ndarray, t: float) -> dict:
    out = {}
    for i, u in enumerate(ids):
        out[u] = UAVState(
            t_s=t,
            pos_enu_m=pos[i].copy(),
            vel_enu_mps=vel[i].copy(),
            alt_msl_m=float(pos[i, 2]) + 1500.0,
            alt_agl_m=float(pos[i, 2]) - 20.0,
            roll_rad=float(rng.normal(0.0, 0.3)),
            pitch_rad=float(rng.normal(0.0, 0.1)),
            yaw_rad=float(rng.uniform(-math.pi, math.pi)),
            p_rps=float(rng.normal(0.0, 0.2)),
            q_rps=float(rng.normal(0.0, 0.2)),
            r_rps=float(rng.normal(0.0, 0.2)),
            airspeed_mps=float(rng.uniform(20.0, 45.0)),
            fuel_kg=12.0,
        )
    return out


@pytest.mark.parametrize(
    "params", [TACTICAL, SensorParams(gnss_rate_hz=2.0, gnss_latency_s=0.25, baro_noise_m=1.0)]
)
def test_fleet_arrays_equal_the_scalar_reference_on_random_states(params):
    ids = [3, 7, 8, 11, 12, 20]
    nav = FleetKalmanNavigator(params, aircraft_streams(np.random.SeedSequence(42), ids))
    ref_streams = aircraft_streams(np.random.SeedSequence(42), ids)
    ref = {u: _ScalarAircraft(params, ref_streams[u]) for u in ids}
    rng = np.random.default_rng(9)
    pos = rng.uniform(-5000.0, 5000.0, (len(ids), 3))
    vel = rng.uniform(-40.0, 40.0, (len(ids), 3))
    ended: dict[int, UAVState] = {}
    for k in range(600):  # 30 s: more than two blocks of draws, 150 GNSS fixes
        t = k * DT
        vel = vel + rng.normal(0.0, 0.5, vel.shape)  # manoeuvring truth
        pos = pos + vel * DT
        truths = _truths(rng, ids, pos, vel, t)
        for u in (7, 12):  # two aircraft end mid-run and keep their last state
            if k == (200 if u == 7 else 450):
                ended[u] = truths[u]
                ended[u].status = "crashed"
            if u in ended:
                truths[u] = ended[u]
        est = nav.estimates(truths, t)
        assert list(est) == ids
        for u in ids:
            want = ref[u].estimate(truths[u], t)
            got = est[u]
            if truths[u].status != "ok":
                assert got is truths[u]  # an ended aircraft is reported as it is
                continue
            assert got is not truths[u] and got.fuel_kg == 12.0 and got.t_s == t
            for key, value in want.items():
                np.testing.assert_allclose(
                    getattr(got, key), value, rtol=0.0, atol=1e-9, err_msg=f"{key} t={t}"
                )
    rms = nav.error_rms()
    for u in ids:
        r = ref[u]
        assert rms[u]["samples"] == r.n
        assert rms[u]["horizontal_rms_m"] == pytest.approx(math.sqrt(r.err2_h / r.n), abs=1e-9)
        assert rms[u]["vertical_rms_m"] == pytest.approx(math.sqrt(r.err2_v / r.n), abs=1e-9)


def test_fleet_estimates_of_one_tick_do_not_change_later():
    """Each tick hands out fresh arrays: last tick's estimates (held by the datalink) stay put."""
    ids = [1, 2, 3]
    nav = FleetKalmanNavigator(TACTICAL, aircraft_streams(np.random.SeedSequence(1), ids))
    rng = np.random.default_rng(2)
    pos, vel = rng.uniform(-100.0, 100.0, (3, 3)), rng.uniform(-30.0, 30.0, (3, 3))
    held = []
    for k in range(40):
        out = nav.estimates(_truths(rng, ids, pos + vel * k * DT, vel, k * DT), k * DT)
        held.append({u: (s.pos_enu_m.copy(), s.vel_enu_mps.copy(), s) for u, s in out.items()})
    for snap in held:
        for p0, v0, s in snap.values():
            assert np.array_equal(s.pos_enu_m, p0) and np.array_equal(s.vel_enu_mps, v0)
