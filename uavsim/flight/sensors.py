"""Navigation sensors for the outer loops: GNSS, barometric altitude, pitot airspeed, AHRS (issue 12).

Each model turns the JSBSim truth (:class:`uavsim.core.state.UAVState`, local ENU) into what a
real sensor of the ``tactical`` grade would report, drawing only from the
``numpy.random.Generator`` it is given (one per aircraft, spawned from the run's SeedSequence,
see :func:`aircraft_streams`). The inner-loop sensors (rates, nz, airspeed at the JSBSim rate)
are JSBSim ``<sensor>`` components in ``aircraft/systems/uav_sensors.xml``; this module only
draws their per-aircraft turn-on biases.

Error models
------------
white noise
    Independent Gaussian per sample.
first-order Gauss-Markov (GM)
    ``b[k+1] = phi b[k] + sigma sqrt(1 - phi^2) w[k]``, ``phi = exp(-dt / tau)``: the exact
    discretisation of ``db/dt = -b / tau + w`` with stationary standard deviation ``sigma``;
    the "slowly wandering bias" of GNSS (satellite clock / ephemeris / atmosphere residuals)
    and of a barometer (weather), and the attitude error of a MEMS AHRS.

The numbers of the ``tactical`` profile and their sources are in ``docs/sensors.md``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

#: A fixed word appended to the run's SeedSequence spawn key for the sensor streams, so that they
#: do not depend on how many children other parts of the run spawned ("sensors" in ASCII, truncated).
SENSOR_STREAM_KEY = 0x53454E53


@dataclass(frozen=True)
class SensorParams:
    """Resolved numbers of one sensor suite (profile + overrides), SI units.

    Attributes follow the keys of :mod:`uavsim.core.specs.sensors`, flattened with the
    sub-table as prefix (``gnss_rate_hz``...). Angles here are in radians.
    """

    gnss_rate_hz: float = 5.0
    gnss_pos_noise_m: float = 0.0
    gnss_vert_noise_m: float = 0.0
    gnss_vel_noise_mps: float = 0.0
    gnss_bias_sigma_m: float = 0.0
    gnss_bias_tau_s: float = 600.0
    gnss_latency_s: float = 0.0
    baro_noise_m: float = 0.0
    baro_bias_sigma_m: float = 0.0
    baro_bias_tau_s: float = 600.0
    pitot_noise_mps: float = 0.0
    pitot_bias_sigma_mps: float = 0.0
    ahrs_attitude_sigma_rad: float = 0.0
    ahrs_heading_sigma_rad: float = 0.0
    ahrs_tau_s: float = 10.0
    ahrs_rate_noise_rps: float = 0.0
    imu_accel_noise_mps2: float = 0.0
    imu_accel_bias_sigma_mps2: float = 0.0
    imu_inner_loop: bool = False
    imu_rate_bias_sigma_rps: float = 0.0
    imu_nz_bias_sigma_g: float = 0.0


#: ``ideal``: every error zero (the navigator is then the identity, see navigation.py).
IDEAL = SensorParams()

#: ``tactical``: u-blox M8-class GNSS, MS5611-class barometer, MS4525-class pitot, ADIS16470-class
#: IMU with a MEMS AHRS. Sources and derivations in docs/sensors.md.
TACTICAL = SensorParams(
    gnss_rate_hz=5.0,
    gnss_pos_noise_m=0.5,
    gnss_vert_noise_m=1.0,
    gnss_vel_noise_mps=0.05,
    gnss_bias_sigma_m=1.5,
    gnss_bias_tau_s=600.0,
    gnss_latency_s=0.1,
    baro_noise_m=0.3,
    baro_bias_sigma_m=2.0,
    baro_bias_tau_s=600.0,
    pitot_noise_mps=0.5,
    pitot_bias_sigma_mps=0.3,
    ahrs_attitude_sigma_rad=math.radians(0.5),
    ahrs_heading_sigma_rad=math.radians(1.0),
    ahrs_tau_s=10.0,
    ahrs_rate_noise_rps=0.001,
    imu_accel_noise_mps2=0.05,
    imu_accel_bias_sigma_mps2=0.02,
    imu_inner_loop=True,
    imu_rate_bias_sigma_rps=math.radians(0.2),
    imu_nz_bias_sigma_g=0.003,
)

PROFILES = {"ideal": IDEAL, "tactical": TACTICAL}

_DEG_KEYS = {"attitude_sigma_deg": "attitude_sigma_rad", "heading_sigma_deg": "heading_sigma_rad"}


def resolve(spec: Any) -> SensorParams:
    """The numbers of a ``[sensors]`` spec: its profile with every set override applied.

    Parameters
    ----------
    spec : uavsim.core.specs.sensors.SensorsSpec
        The parsed section.

    Returns
    -------
    SensorParams
        SI units, angles in radians.
    """
    base = PROFILES[spec.profile]
    changes: dict[str, Any] = {}
    for group in ("gnss", "baro", "pitot", "ahrs", "imu"):
        sub = getattr(spec, group)
        for f in fields(sub):
            value = getattr(sub, f.name)
            if value is None:
                continue
            name = _DEG_KEYS.get(f.name, f.name)
            changes[f"{group}_{name}"] = math.radians(value) if name != f.name else value
    return replace(base, **changes)


def aircraft_streams(seed_seq: np.random.SeedSequence, ids: list[int]) -> dict[int, np.random.Generator]:
    """One generator per aircraft for its sensors, independent of every other stream of the run.

    The child is ``SeedSequence(entropy, spawn_key + (SENSOR_STREAM_KEY, id))``: the same for
    a given run seed and aircraft id whatever else spawned from the run's sequence.
    """
    out = {}
    for uid in ids:
        child = np.random.SeedSequence(
            seed_seq.entropy, spawn_key=(*seed_seq.spawn_key, SENSOR_STREAM_KEY, uid)
        )
        out[uid] = np.random.default_rng(child)
    return out


class Normals:
    """Standard normal draws from ``rng``, handed out as plain floats from a pre-drawn block.

    Drawing 4096 at once costs a fraction of one ``rng.normal()`` call per draw; the sequence is
    still the generator's own, so runs stay reproducible.
    """

    __slots__ = ("rng", "_buf", "_i")

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._buf: list[float] = []
        self._i = 0

    def take(self, k: int) -> list[float]:
        """The next ``k`` draws."""
        i = self._i
        j = i + k
        if j > len(self._buf):
            self._buf = self._buf[i:] + self.rng.standard_normal(4096).tolist()
            i, j = 0, k
        self._i = j
        return self._buf[i:j]


def gm_coefficients(sigma: float, tau_s: float, dt_s: float) -> tuple[float, float]:
    """``(phi, q)`` of the exact discretisation ``b' = phi b + q w`` of a GM process, ``w ~ N(0, 1)``."""
    phi = math.exp(-dt_s / tau_s)
    return phi, sigma * math.sqrt(max(0.0, 1.0 - phi * phi))


class GaussMarkov:
    """First-order Gauss-Markov process of stationary sigma ``sigma`` and time constant ``tau_s``.

    Starts from a draw of its stationary distribution; :meth:`step` advances it by ``dt_s``
    with the next draw ``w`` of its caller.
    """

    __slots__ = ("sigma", "tau_s", "value", "_dt", "_phi", "_q")

    def __init__(self, sigma: float, tau_s: float, w0: float) -> None:
        self.sigma = float(sigma)
        self.tau_s = float(tau_s)
        self.value = w0 * self.sigma
        self._dt = -1.0
        self._phi = 1.0
        self._q = 0.0

    def step(self, dt_s: float, w: float) -> float:
        """Advance by ``dt_s`` [s] with the standard normal draw ``w``; return the new value."""
        if dt_s != self._dt:
            self._dt = dt_s
            self._phi, self._q = gm_coefficients(self.sigma, self.tau_s, dt_s)
        self.value = v = self._phi * self.value + self._q * w
        return v


@dataclass
class GnssFix:
    """One GNSS fix: ENU position [m] and velocity [m/s] valid at ``t_valid_s``, seen at ``t_s``."""

    t_s: float
    t_valid_s: float
    pos_enu_m: list[float]
    vel_enu_mps: list[float]


class Gnss:
    """GNSS receiver: fixes at ``rate_hz``, white noise, a GM position bias, a fixed latency.

    :meth:`sample` is called every guidance tick with the truth; it returns the fix that
    *arrives* at that tick (measured ``latency_s`` earlier) or None. The vertical bias has
    twice the horizontal sigma (vertical GNSS errors are about twice the horizontal).
    """

    def __init__(self, p: SensorParams, n: Normals, t0_s: float = 0.0) -> None:
        self.p = p
        self.n = n
        self.period_s = 1.0 / p.gnss_rate_hz
        sig, tau = p.gnss_bias_sigma_m, p.gnss_bias_tau_s
        w = n.take(3)
        self.bias = [
            GaussMarkov(sig, tau, w[0]),
            GaussMarkov(sig, tau, w[1]),
            GaussMarkov(2.0 * sig, tau, w[2]),
        ]
        self.sigma_pos = (p.gnss_pos_noise_m, p.gnss_pos_noise_m, p.gnss_vert_noise_m)
        self.next_s = t0_s
        self._pending: deque[GnssFix] = deque()

    def bias_now(self) -> list[float]:
        """The current position bias, ENU [m]."""
        return [b.value for b in self.bias]

    def sample(self, pos: list[float], vel: list[float], t_s: float) -> GnssFix | None:
        """The fix arriving at ``t_s`` (or None) given the true ENU position and velocity at ``t_s``."""
        eps = 1e-9
        if t_s + eps >= self.next_s:
            dt = self.period_s
            self.next_s += dt
            z = self.n.take(9)
            sp, sv, b = self.sigma_pos, self.p.gnss_vel_noise_mps, self.bias
            fp = [pos[i] + b[i].step(dt, z[i]) + z[3 + i] * sp[i] for i in range(3)]
            fv = [vel[0] + z[6] * sv, vel[1] + z[7] * sv, vel[2] + z[8] * sv]
            self._pending.append(GnssFix(t_s + self.p.gnss_latency_s, t_s, fp, fv))
        pending = self._pending
        if pending and pending[0].t_s <= t_s + eps:
            return pending.popleft()
        return None


class Baro:
    """Barometric altitude above the ENU origin [m]: truth + GM bias + white noise."""

    def __init__(self, p: SensorParams, n: Normals) -> None:
        self.p = p
        self.bias = GaussMarkov(p.baro_bias_sigma_m, p.baro_bias_tau_s, n.take(1)[0])

    def sample(self, up_m: float, dt_s: float, w_bias: float, w_noise: float) -> float:
        """The reading for true height ``up_m`` [m] after ``dt_s`` [s], given two N(0, 1) draws."""
        return up_m + self.bias.step(dt_s, w_bias) + w_noise * self.p.baro_noise_m


class Pitot:
    """True airspeed [m/s]: truth + a per-aircraft constant bias + white noise."""

    def __init__(self, p: SensorParams, n: Normals) -> None:
        self.sigma = p.pitot_noise_mps
        self.bias = n.take(1)[0] * p.pitot_bias_sigma_mps

    def sample(self, airspeed_mps: float, w: float) -> float:
        """The reading for true airspeed ``airspeed_mps`` [m/s] given one N(0, 1) draw."""
        v = airspeed_mps + self.bias + w * self.sigma
        return v if v > 0.0 else 0.0


class Ahrs:
    """Roll, pitch, heading [rad] with GM errors, and body rates [rad/s] with white noise."""

    def __init__(self, p: SensorParams, n: Normals) -> None:
        self.rate_sigma = p.ahrs_rate_noise_rps
        w = n.take(3)
        self.roll = GaussMarkov(p.ahrs_attitude_sigma_rad, p.ahrs_tau_s, w[0])
        self.pitch = GaussMarkov(p.ahrs_attitude_sigma_rad, p.ahrs_tau_s, w[1])
        self.hdg = GaussMarkov(p.ahrs_heading_sigma_rad, p.ahrs_tau_s, w[2])

    def sample(
        self, truth: Any, dt_s: float, z: list[float]
    ) -> tuple[float, float, float, float, float, float]:
        """``(roll, pitch, yaw, p, q, r)`` measured, from six N(0, 1) draws ``z``; yaw in the
        paper convention, wrapped to (-pi, pi]."""
        yaw = truth.yaw_rad + self.hdg.step(dt_s, z[0])
        if yaw > math.pi:
            yaw -= 2.0 * math.pi
        elif yaw <= -math.pi:
            yaw += 2.0 * math.pi
        s = self.rate_sigma
        return (
            truth.roll_rad + self.roll.step(dt_s, z[1]),
            truth.pitch_rad + self.pitch.step(dt_s, z[2]),
            yaw,
            truth.p_rps + z[3] * s,
            truth.q_rps + z[4] * s,
            truth.r_rps + z[5] * s,
        )


class Accelerometer:
    """ENU acceleration over the last guidance period [m/s^2], as an IMU + attitude would give it.

    The truth is the change of the true inertial velocity over the period (so that a perfect
    sensor predicts the velocity exactly); the errors are a per-aircraft constant bias and white
    noise per sample.
    """

    def __init__(self, p: SensorParams, n: Normals) -> None:
        self.sigma = p.imu_accel_noise_mps2
        self.bias = [w * p.imu_accel_bias_sigma_mps2 for w in n.take(3)]
        self._v_prev: list[float] | None = None

    def sample(self, vel: list[float], dt_s: float, z: list[float]) -> list[float]:
        """Measured acceleration given the true velocity now and three N(0, 1) draws ``z``."""
        prev = self._v_prev
        self._v_prev = vel
        s, b = self.sigma, self.bias
        if prev is None or dt_s <= 0.0:
            return [b[0] + z[0] * s, b[1] + z[1] * s, b[2] + z[2] * s]
        return [
            (vel[0] - prev[0]) / dt_s + b[0] + z[0] * s,
            (vel[1] - prev[1]) / dt_s + b[1] + z[1] * s,
            (vel[2] - prev[2]) / dt_s + b[2] + z[2] * s,
        ]


def inner_loop_biases(p: SensorParams, rng: np.random.Generator) -> dict[str, float]:
    """Per-aircraft turn-on biases of the JSBSim inner-loop sensors, keyed by JSBSim property.

    Units are JSBSim's (rad/s, g, ft/s, psf): the properties are ``sensors/bias/*`` of
    ``aircraft/systems/uav_sensors.xml``.
    """
    rate = p.imu_rate_bias_sigma_rps
    out = {f"sensors/bias/{n}": float(rng.normal()) * rate for n in ("p-rad_sec", "q-rad_sec", "r-rad_sec")}
    out["sensors/bias/Nz"] = float(rng.normal()) * p.imu_nz_bias_sigma_g
    v_bias_mps = float(rng.normal()) * p.pitot_bias_sigma_mps
    out["sensors/bias/vt-fps"] = v_bias_mps / 0.3048
    # qbar = rho V^2 / 2: a speed bias dV gives about rho V dV; at 30 m/s, 1000 m: 0.065 psf per m/s.
    out["sensors/bias/qbar-psf"] = v_bias_mps * 0.065
    return out
