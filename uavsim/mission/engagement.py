"""Engagement model: radar detection and tracking, noise jamming, weapon sites, strikes.

The paper leaves the engagement open; this model is deliberately small and physical.

Radar (monostatic, pulse-integrated, thermal noise), all powers in watts:

* signal, radar equation:  ``S = Pt G^2 lambda^2 sigma / ((4 pi)^3 R^4 L)``
* noise:                   ``N = k T0 B F``
* noise jamming received from a jammer at range ``Rj`` (one-way):
  ``J = ERPj Gr(theta) lambda^2 / ((4 pi)^2 Rj^2 Lj) * min(1, B / Bj)``,
  where ``Gr(theta)`` is the radar antenna gain towards the jammer: the mainlobe gain
  ``G`` when the jammer lies within half a beamwidth of the line of sight to the target
  being looked at (always so for a self-screening jammer, whose target is itself), else
  the sidelobe gain ``G * SLL`` -- a two-level antenna pattern, the usual sidelobe /
  mainlobe simplification. A barrage jammer wider than the receiver puts only the
  fraction ``B / Bj`` of its power into it.
* detection: ``S / (N + sum J) >= (S/N)_min`` and, for a radar with ``use_horizon``, the
  target within the 4/3-earth radar horizon (a jammer beyond it does not count either).
* maximum detection range (R^4 law): ``R_max = [Pt G^2 lambda^2 sigma /
  ((4 pi)^3 L (S/N)_min (N + J))]^(1/4)``; with ``J = 0`` this is the textbook form with
  ``N = k T0 B F``.
* burn-through range of a self-screening jammer: the range at which
  ``S / (N + J) = (S/N)_min`` exactly, ``J`` now falling as ``R^-2`` and ``S`` as ``R^-4``;
  a quadratic in ``R^2`` (:meth:`RadarPhysics.burn_through_range_m`).

Planner hook: :meth:`Engagement.jamming_factors` gives, per radar id, the detection range
jammed / unjammed ``(N / (N + J))^(1/4)`` with the current jammers' power summed through
the sidelobes (the planner's concern is a target *not* in line with a jammer); it is what
:meth:`decision.threats.ThreatField.radar_ranges` takes as ``jam_factors``.

Events are emitted on transitions: ``detected`` when a radar starts seeing a UAV,
``tracked`` when the dwell completes, ``jammed`` when a UAV the radar would see on noise
alone is hidden by jamming.

Tracking: a radar tracks a UAV once it has detected it continuously for ``dwell_s``
seconds (the time a track-while-scan radar needs to confirm a track over a few scans);
one missed detection drops the track, and the dwell starts again. Radars are netted: a
weapon site engages any UAV that *any* radar tracks.

Weapon site: one engagement channel; it fires at the nearest tracked UAV inside its
envelope -- the planner's (:class:`decision.threats.WeaponSite`): horizontal range
``r_min..r_max`` and height ``z <= alt_max`` -- at most one shot per reload time; each
shot kills with ``pk_per_shot``. The missile's time of flight is ignored (the shot
resolves when fired).

Geometry comes from the decision layer's :class:`~decision.threats.Radar` and
:class:`~decision.threats.WeaponSite`; this module adds only what the planner does not
need (radar-equation parameters, reload times) in :class:`EngagementParams`, keyed by
threat id.

Strike: a class-B UAV within ``release_range_m`` (horizontal) of its assigned target,
not yet released and the target still standing, releases all its munitions; each kills
the target with ``p_kill_weapon``.

Every random draw comes from the one :class:`numpy.random.Generator` given to
:class:`Engagement`, in a fixed order (weapon sites in list order, then strikers by UAV
id), so a seed fixes the whole sequence of events.

Frames and units: local ENU [m] about the scenario origin, sim time [s], SI throughout;
the "up" coordinate is height above the (flat) ground at the origin.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decision.threats import EARTH_RADIUS_M, K_REFRACTION, Radar, WeaponSite
from uavsim.core.errors import ModelError
from uavsim.core.state import UAVState

#: Boltzmann constant [J/K].
BOLTZMANN_J_PER_K = 1.380649e-23
#: Standard noise reference temperature [K].
T0_K = 290.0
#: Speed of light [m/s].
C_MPS = 299_792_458.0

#: Kinds of :class:`EngagementEvent`.
EVENT_KINDS = (
    "detected",
    "tracked",
    "jammed",
    "shot",
    "uav_lost",
    "weapon_released",
    "target_destroyed",
    "target_missed",
)


class EngagementError(ModelError, ValueError):
    """Bad engagement configuration or input (the message names the value)."""


def db_to_lin(x_db: float) -> float:
    """Decibels -> power ratio."""
    return 10.0 ** (x_db / 10.0)


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise EngagementError(msg)


def _finite_pos(name: str, x: float) -> None:
    _check(math.isfinite(x) and x > 0.0, f"{name} must be a finite number > 0, got {x!r}")


def _prob(name: str, x: float) -> None:
    _check(math.isfinite(x) and 0.0 <= x <= 1.0, f"{name} must be within 0..1, got {x!r}")


# --------------------------------------------------------------------------------------
# physics


@dataclass(frozen=True)
class RadarPhysics:
    """Radar-equation parameters of one radar.

    Attributes
    ----------
    peak_power_w : float
        Transmitted power Pt [W] (peak power times the pulse-integration gain, if any).
    gain_db : float
        Antenna mainlobe gain G [dBi], same on transmit and receive.
    freq_hz : float
        Carrier frequency [Hz]; wavelength ``lambda = c / f``.
    bandwidth_hz : float
        Receiver noise bandwidth B [Hz].
    noise_figure_db : float
        Receiver noise figure F [dB].
    losses_db : float
        System losses L [dB] on the two-way signal path.
    snr_min_db : float
        Detection threshold (S/N)_min [dB]; also applied to S/(N+J).
    beamwidth_deg : float
        Full 3 dB beamwidth [deg]: a jammer within half of it from the target's line of
        sight is received in the mainlobe.
    sidelobe_db : float
        Sidelobe level relative to the mainlobe gain [dB], negative.
    """

    peak_power_w: float
    gain_db: float
    freq_hz: float
    bandwidth_hz: float
    noise_figure_db: float = 3.0
    losses_db: float = 6.0
    snr_min_db: float = 13.0
    beamwidth_deg: float = 3.0
    sidelobe_db: float = -30.0

    def __post_init__(self) -> None:
        _finite_pos("peak_power_w", self.peak_power_w)
        _finite_pos("freq_hz", self.freq_hz)
        _finite_pos("bandwidth_hz", self.bandwidth_hz)
        _finite_pos("beamwidth_deg", self.beamwidth_deg)
        for name in ("gain_db", "noise_figure_db", "losses_db", "snr_min_db", "sidelobe_db"):
            _check(math.isfinite(getattr(self, name)), f"{name} must be finite, got {getattr(self, name)!r}")
        _check(self.noise_figure_db >= 0.0, f"noise_figure_db must be >= 0, got {self.noise_figure_db}")
        _check(self.losses_db >= 0.0, f"losses_db must be >= 0, got {self.losses_db}")
        _check(
            self.sidelobe_db <= 0.0,
            f"sidelobe_db is relative to the mainlobe and must be <= 0, got {self.sidelobe_db}",
        )

    @classmethod
    def from_reference_range(
        cls,
        range_m: float,
        rcs_m2: float,
        *,
        gain_db: float = 30.0,
        freq_hz: float = 3.0e9,
        bandwidth_hz: float = 1.0e6,
        **kwargs: float,
    ) -> RadarPhysics:
        """A radar whose unjammed detection range of an ``rcs_m2`` target is ``range_m``.

        Solves the radar equation for the transmitted power, so every other range follows
        the R^4 law: ``R(sigma) = range_m * (sigma / rcs_m2)^(1/4)``.
        """
        _finite_pos("range_m", range_m)
        _finite_pos("rcs_m2", rcs_m2)
        unit = cls(1.0, gain_db, freq_hz, bandwidth_hz, **kwargs)
        # R^4 is proportional to Pt: scale the 1 W radar's range to the requested one.
        pt = (range_m / unit.max_range_m(rcs_m2)) ** 4
        return cls(pt, gain_db, freq_hz, bandwidth_hz, **kwargs)

    @property
    def wavelength_m(self) -> float:
        """Wavelength lambda [m]."""
        return C_MPS / self.freq_hz

    @property
    def gain(self) -> float:
        """Mainlobe gain G (linear)."""
        return db_to_lin(self.gain_db)

    @property
    def sidelobe_gain(self) -> float:
        """Sidelobe gain G * SLL (linear)."""
        return db_to_lin(self.gain_db + self.sidelobe_db)

    @property
    def snr_min(self) -> float:
        """Detection threshold (S/N)_min (linear)."""
        return db_to_lin(self.snr_min_db)

    @property
    def noise_power_w(self) -> float:
        """Receiver thermal noise N = k T0 B F [W]."""
        return BOLTZMANN_J_PER_K * T0_K * self.bandwidth_hz * db_to_lin(self.noise_figure_db)

    @property
    def signal_constant(self) -> float:
        """``Pt G^2 lambda^2 / ((4 pi)^3 L)`` [W m^2]: ``S = signal_constant * sigma / R^4``."""
        return (
            self.peak_power_w
            * self.gain**2
            * self.wavelength_m**2
            / ((4.0 * math.pi) ** 3 * db_to_lin(self.losses_db))
        )

    def signal_power_w(self, rcs_m2: float | np.ndarray, range_m: float | np.ndarray) -> np.ndarray:
        """Echo power S [W] of a target of RCS ``rcs_m2`` [m^2] at slant range ``range_m``."""
        return self.signal_constant * np.asarray(rcs_m2) / np.asarray(range_m, dtype=float) ** 4

    def max_range_m(self, rcs_m2: float, jam_power_w: float = 0.0) -> float:
        """Detection range [m] of an ``rcs_m2`` target against noise plus a fixed jamming
        power ``jam_power_w`` [W] (stand-off jamming: ``J`` does not depend on the target's
        range). R^4 law in RCS and power."""
        _finite_pos("rcs_m2", rcs_m2)
        _check(
            math.isfinite(jam_power_w) and jam_power_w >= 0.0,
            f"jam_power_w must be >= 0, got {jam_power_w!r}",
        )
        return (self.signal_constant * rcs_m2 / (self.snr_min * (self.noise_power_w + jam_power_w))) ** 0.25

    def jam_power_w(
        self, jammer: JammerPhysics, range_m: float | np.ndarray, mainlobe: bool | np.ndarray = False
    ) -> np.ndarray:
        """Jamming power J [W] received from ``jammer`` at range ``range_m`` [m].

        ``mainlobe`` selects the radar gain towards the jammer: mainlobe ``G`` or sidelobe
        ``G * SLL`` (the two-level pattern of the module docstring).
        """
        g = np.where(mainlobe, self.gain, self.sidelobe_gain)
        return (
            jammer.erp_w
            * g
            * self.wavelength_m**2
            * self.bandwidth_fraction(jammer)
            / ((4.0 * math.pi) ** 2 * np.asarray(range_m, dtype=float) ** 2 * db_to_lin(jammer.losses_db))
        )

    def bandwidth_fraction(self, jammer: JammerPhysics) -> float:
        """Fraction of the jammer's noise power inside the receiver band, ``min(1, B / Bj)``."""
        return min(1.0, self.bandwidth_hz / jammer.bandwidth_hz)

    def burn_through_range_m(self, rcs_m2: float, jammer: JammerPhysics) -> float:
        """Burn-through range [m] against a self-screening jammer on an ``rcs_m2`` target.

        With ``S = a / R^4`` and mainlobe ``J = c / R^2``, ``S / (N + J) = s`` reads
        ``s N x^2 + s c x - a = 0`` in ``x = R^2``; the positive root, written in the form
        that does not cancel when ``c`` dominates, is ``x = 2 a / (s c + sqrt((s c)^2 +
        4 s N a))``. Inside this range the radar detects the jamming target.
        """
        _finite_pos("rcs_m2", rcs_m2)
        a = self.signal_constant * rcs_m2
        c = float(self.jam_power_w(jammer, 1.0, mainlobe=True))
        s, n = self.snr_min, self.noise_power_w
        x = 2.0 * a / (s * c + math.sqrt((s * c) ** 2 + 4.0 * s * n * a))
        return math.sqrt(x)


@dataclass(frozen=True)
class JammerPhysics:
    """A noise (barrage) jammer carried by a class-A UAV.

    Attributes
    ----------
    erp_w : float
        Effective radiated power Pj Gj towards the radar [W].
    bandwidth_hz : float
        Jamming noise bandwidth Bj [Hz].
    losses_db : float
        Jammer transmit and propagation losses Lj [dB].
    """

    erp_w: float
    bandwidth_hz: float
    losses_db: float = 0.0

    def __post_init__(self) -> None:
        _finite_pos("erp_w", self.erp_w)
        _finite_pos("bandwidth_hz", self.bandwidth_hz)
        _check(
            math.isfinite(self.losses_db) and self.losses_db >= 0.0,
            f"losses_db must be >= 0, got {self.losses_db!r}",
        )


def self_screening_j_to_s(
    radar: RadarPhysics, jammer: JammerPhysics, rcs_m2: float, range_m: float | np.ndarray
) -> np.ndarray:
    """Jam-to-signal ratio of a self-screening jammer (mainlobe), closed form.

    ``J/S = 4 pi ERPj R^2 L min(1, B/Bj) / (Pt G sigma Lj)``: the self-screening jamming
    equation, ``J`` from the one-way jammer path over ``S`` from the two-way echo.
    """
    return (
        4.0
        * math.pi
        * jammer.erp_w
        * np.asarray(range_m, dtype=float) ** 2
        * db_to_lin(radar.losses_db)
        * radar.bandwidth_fraction(jammer)
        / (radar.peak_power_w * radar.gain * rcs_m2 * db_to_lin(jammer.losses_db))
    )


def radar_horizon_m(
    h_radar_m: float | np.ndarray, h_target_m: float | np.ndarray, k_earth: float = K_REFRACTION
) -> np.ndarray:
    """Radar horizon [m]: ``sqrt(2 k Re h_r) + sqrt(2 k Re h_t)``, heights above ground [m]
    clipped at 0, with the effective earth-radius factor ``k`` (4/3 for standard refraction)."""
    kre = 2.0 * k_earth * EARTH_RADIUS_M
    return np.sqrt(kre * np.maximum(h_radar_m, 0.0)) + np.sqrt(kre * np.maximum(h_target_m, 0.0))


# --------------------------------------------------------------------------------------
# world description


@dataclass(frozen=True)
class StrikeTarget:
    """A red ground target: id and position ENU [m]."""

    target_id: str
    pos_enu_m: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos_enu_m", _vec3(f"target {self.target_id!r} pos_enu_m", self.pos_enu_m))


@dataclass(frozen=True)
class EngagementParams:
    """Model-wide parameters and the physics the planner's threat geometry lacks.

    Attributes
    ----------
    radar_physics : mapping of radar id -> RadarPhysics
        Radar-equation parameters per radar. A radar not listed gets
        ``RadarPhysics.from_reference_range(detect_range_ref_m, rcs_ref_m2)`` (default
        receiver), so its unjammed range is the planner's by construction; a listed one
        must agree with the planner's ``detect_range_ref_m`` within 1 %.
    reload_s : mapping of weapon id -> float
        Time between shots per weapon site [s]; ``default_reload_s`` where not listed.
    default_reload_s : float
        Reload time of a weapon site not in ``reload_s`` [s].
    dwell_s : float
        Continuous detection time before a radar holds a track [s].
    release_range_m : float
        Horizontal distance to its target at which a striker releases [m].
    p_kill_weapon : float
        Kill probability of one released munition.
    """

    radar_physics: Mapping[str, RadarPhysics] = field(default_factory=dict)
    reload_s: Mapping[str, float] = field(default_factory=dict)
    default_reload_s: float = 10.0
    dwell_s: float = 2.0
    release_range_m: float = 250.0
    p_kill_weapon: float = 0.7

    def __post_init__(self) -> None:
        _check(
            math.isfinite(self.dwell_s) and self.dwell_s >= 0.0, f"dwell_s must be >= 0, got {self.dwell_s!r}"
        )
        _finite_pos("release_range_m", self.release_range_m)
        _prob("p_kill_weapon", self.p_kill_weapon)
        _finite_pos("default_reload_s", self.default_reload_s)
        for wid, r in self.reload_s.items():
            _finite_pos(f"reload_s[{wid!r}]", r)
        for rid, phys in self.radar_physics.items():
            _check(
                isinstance(phys, RadarPhysics),
                f"radar_physics[{rid!r}] must be a RadarPhysics, got {type(phys).__name__}",
            )


@dataclass
class EngagedUAV:
    """What the engagement model needs to know about one blue UAV at a step.

    Attributes
    ----------
    state : UAVState
        Current state; a UAV whose ``status`` is not ``"ok"`` is ignored, and the model
        sets ``status = "lost"`` on a UAV it kills.
    uav_class : str
        ``"A"`` (electronic warfare) or ``"B"`` (strike).
    rcs_m2 : float
        Radar cross-section [m^2] (aspect ignored).
    jammer : JammerPhysics or None
        Its jammer, if it carries one.
    jamming_on : bool
        Whether the jammer radiates now.
    target_id : str or None
        The strike target assigned to a class-B UAV.
    munitions : int
        Munitions carried (released all at once).
    """

    state: UAVState
    uav_class: str
    rcs_m2: float
    jammer: JammerPhysics | None = None
    jamming_on: bool = False
    target_id: str | None = None
    munitions: int = 0


@dataclass(frozen=True)
class EngagementEvent:
    """Something that happened: ``kind`` is one of :data:`EVENT_KINDS`.

    ``threat_id`` names the radar or weapon site involved, ``target_id`` the ground target;
    ``data`` holds numbers (ranges [m], ratios, probabilities) for logs.
    """

    t_s: float
    kind: str
    uav_id: int | None
    text: str
    threat_id: str | None = None
    target_id: str | None = None
    data: dict[str, Any] = field(default_factory=dict)


def _vec3(name: str, v: Any) -> np.ndarray:
    arr = np.asarray(v, dtype=float)
    _check(
        arr.shape == (3,) and bool(np.all(np.isfinite(arr))),
        f"{name} must be 3 finite numbers [m], got {v!r}",
    )
    return arr


# --------------------------------------------------------------------------------------
# the model


class Engagement:
    """Stateful engagement model of one run.

    Parameters
    ----------
    radars : sequence of decision.threats.Radar
        The planner's radars (position, reference detection range, horizon flag). Ids
        follow :attr:`decision.threats.ThreatField.radar_ids` (``"radar<i>"`` when empty),
        so :meth:`jamming_factors` feeds ``ThreatField.radar_ranges`` directly.
    weapons : sequence of decision.threats.WeaponSite
        The planner's weapon sites (horizontal envelope, ``alt_max_m``, ``pk_per_shot``);
        ``"weapon<i>"`` when the id is empty.
    targets : sequence of StrikeTarget
    rng : numpy.random.Generator
        The run's one generator; the model draws only from it.
    params : EngagementParams, optional
        Radar physics and reload times keyed by threat id, dwell, strike parameters.
    """

    def __init__(
        self,
        radars: Sequence[Radar],
        weapons: Sequence[WeaponSite],
        targets: Sequence[StrikeTarget],
        rng: np.random.Generator,
        params: EngagementParams | None = None,
    ):
        _check(
            isinstance(rng, np.random.Generator),
            f"rng must be a numpy.random.Generator, got {type(rng).__name__}",
        )
        tids = [t.target_id for t in targets]
        _check(len(set(tids)) == len(tids), f"duplicate target ids in {tids}")
        self.targets = {t.target_id: t for t in targets}
        self.rng = rng
        self.params = params or EngagementParams()
        self.radars: tuple[Radar, ...] = ()
        self.weapons: tuple[WeaponSite, ...] = ()
        self.radar_ids: list[str] = []
        self.weapon_ids: list[str] = []
        self.physics: list[RadarPhysics] = []
        self._reload: list[float] = []
        self._t_last = -math.inf
        # per (radar index, uav id): sim time of the first detection of the current streak
        self._first_detect: dict[tuple[int, int], float] = {}
        self._tracked: set[tuple[int, int]] = set()
        self._jammed: set[tuple[int, int]] = set()
        self._next_shot: list[float] = []
        self._released: set[int] = set()
        #: Target ids destroyed so far.
        self.destroyed: set[str] = set()
        #: UAV ids killed by weapon sites.
        self.lost: set[int] = set()
        #: Shots fired per weapon site id.
        self.shots: dict[str, int] = {}
        self.add_threats(radars, weapons)
        unknown = sorted(set(self.params.radar_physics) - set(self.radar_ids))
        _check(not unknown, f"radar_physics names unknown radars {unknown} (radars: {self.radar_ids})")
        unknown = sorted(set(self.params.reload_s) - set(self.weapon_ids))
        _check(not unknown, f"reload_s names unknown weapon sites {unknown} (weapons: {self.weapon_ids})")

    def add_threats(self, radars: Sequence[Radar] = (), weapons: Sequence[WeaponSite] = ()) -> None:
        """Add (pop-up) radars and weapon sites; ids continue the planner's numbering, as
        :meth:`decision.threats.ThreatField.with_added` appends them."""
        for r in radars:
            _check(isinstance(r, Radar), f"radars must be decision.threats.Radar, got {type(r).__name__}")
            rid = r.id or f"radar{len(self.radars)}"
            _check(rid not in self.radar_ids, f"duplicate radar id {rid!r}")
            phys = self.params.radar_physics.get(rid)
            if phys is None:
                phys = RadarPhysics.from_reference_range(r.detect_range_ref_m, r.rcs_ref_m2)
            else:
                r_phys = phys.max_range_m(r.rcs_ref_m2)
                _check(
                    abs(r_phys / r.detect_range_ref_m - 1.0) <= 0.01,
                    f"radar {rid!r}: its physics give {r_phys:.0f} m against {r.rcs_ref_m2} m^2, but the "
                    f"planner's detect_range_ref_m is {r.detect_range_ref_m:.0f} m (must agree within 1 %)",
                )
            self.radars += (r,)
            self.radar_ids.append(rid)
            self.physics.append(phys)
        for w in weapons:
            _check(
                isinstance(w, WeaponSite),
                f"weapons must be decision.threats.WeaponSite, got {type(w).__name__}",
            )
            wid = w.id or f"weapon{len(self.weapons)}"
            _check(wid not in self.weapon_ids, f"duplicate weapon site id {wid!r}")
            self.weapons += (w,)
            self.weapon_ids.append(wid)
            self._reload.append(float(self.params.reload_s.get(wid, self.params.default_reload_s)))
            self._next_shot.append(-math.inf)
            self.shots[wid] = 0
        self._radar_pos = np.array([r.pos_enu_m for r in self.radars], dtype=float).reshape(-1, 3)
        self._horizon = np.array([r.use_horizon for r in self.radars], dtype=bool)
        self._weapon_pos = np.array([w.pos_enu_m for w in self.weapons], dtype=float).reshape(-1, 3)
        self._sig_const = np.array([p.signal_constant for p in self.physics])
        self._noise = np.array([p.noise_power_w for p in self.physics])
        self._snr_min = np.array([p.snr_min for p in self.physics])
        self._sll = np.array([db_to_lin(p.sidelobe_db) for p in self.physics])
        self._cos_half_bw = np.cos(np.radians([p.beamwidth_deg / 2.0 for p in self.physics]))

    # ---------------------------------------------------------------- radar picture

    def _jam_at_radars(self, jam_pos: np.ndarray, jammers: list[JammerPhysics]) -> np.ndarray:
        """Mainlobe jamming power [W] of each jammer at each radar, shape (radars, jammers);
        zero for a jammer below the radar's horizon."""
        r_j = np.linalg.norm(jam_pos[None, :, :] - self._radar_pos[:, None, :], axis=2)
        at_1m = np.array(
            [[float(p.jam_power_w(jm, 1.0, mainlobe=True)) for jm in jammers] for p in self.physics]
        ).reshape(len(self.radars), len(jammers))
        return at_1m * self._visible(r_j, jam_pos[None, :, 2]) / np.maximum(r_j, 1.0) ** 2

    def _jam_matrix(self, pos: np.ndarray, jam_pos: np.ndarray, jammers: list[JammerPhysics]) -> np.ndarray:
        """Total jamming power J [W], shape (radars, targets), on targets at ``pos``: each
        jammer counts with the mainlobe gain when within half a beamwidth of the target's
        line of sight, else with the sidelobe gain."""
        if not jammers or not self.radars:
            return np.zeros((len(self.radars), len(pos)))
        p_main = self._jam_at_radars(jam_pos, jammers)  # (R, J)
        p_side = p_main * self._sll[:, None]
        d_t = pos[None, :, :] - self._radar_pos[:, None, :]  # (R, T, 3)
        d_j = jam_pos[None, :, :] - self._radar_pos[:, None, :]  # (R, J, 3)
        u_t = d_t / np.maximum(np.linalg.norm(d_t, axis=2, keepdims=True), 1e-9)
        u_j = d_j / np.maximum(np.linalg.norm(d_j, axis=2, keepdims=True), 1e-9)
        main = np.einsum("rtk,rjk->rtj", u_t, u_j) >= self._cos_half_bw[:, None, None]
        return np.where(main, p_main[:, None, :], p_side[:, None, :]).sum(axis=2)

    def _visible(self, rng_m: np.ndarray, h_m: np.ndarray) -> np.ndarray:
        horizon = radar_horizon_m(self._radar_pos[:, None, 2], h_m, K_REFRACTION)
        return ~self._horizon[:, None] | (rng_m <= horizon)

    @staticmethod
    def _active(uavs: Mapping[int, EngagedUAV]) -> list[int]:
        return sorted(i for i, u in uavs.items() if u.state.status == "ok")

    @staticmethod
    def _jammers(uavs: Mapping[int, EngagedUAV], ids: list[int]) -> tuple[np.ndarray, list[JammerPhysics]]:
        on = [i for i in ids if uavs[i].jamming_on and uavs[i].jammer is not None]
        pos = np.array([uavs[i].state.pos_enu_m for i in on], dtype=float).reshape(-1, 3)
        return pos, [j for i in on if (j := uavs[i].jammer) is not None]

    def radar_picture(self, uavs: Mapping[int, EngagedUAV]) -> dict[str, np.ndarray]:
        """Signal-to-noise-plus-jamming of every active UAV at every radar (no state change).

        Returns
        -------
        dict with ``ids`` (active UAV ids, sorted), and arrays of shape (radars, UAVs):
        ``range_m``, ``snr`` (S/N), ``sjnr`` (S/(N+J)), ``visible`` (above the horizon),
        ``detected`` (visible and S/(N+J) >= threshold) and ``jammed`` (visible and
        detectable without jamming, but not with it).
        """
        ids = self._active(uavs)
        pos = np.array([uavs[i].state.pos_enu_m for i in ids], dtype=float).reshape(-1, 3)
        rcs = np.array([uavs[i].rcs_m2 for i in ids], dtype=float)
        if np.any(~(rcs > 0.0)):
            bad = ids[int(np.argmax(~(rcs > 0.0)))]
            raise EngagementError(f"UAV {bad}: rcs_m2 must be > 0, got {uavs[bad].rcs_m2!r}")
        rng_m = np.linalg.norm(pos[None, :, :] - self._radar_pos[:, None, :], axis=2)
        sig = self._sig_const[:, None] * rcs[None, :] / np.maximum(rng_m, 1.0) ** 4
        jam_pos, jammers = self._jammers(uavs, ids)
        jam = self._jam_matrix(pos, jam_pos, jammers)
        snr = sig / self._noise[:, None]
        sjnr = sig / (self._noise[:, None] + jam)
        visible = self._visible(rng_m, pos[None, :, 2])
        thr = self._snr_min[:, None]
        detected = visible & (sjnr >= thr)
        jammed = visible & (snr >= thr) & ~detected
        return {
            "ids": np.array(ids, dtype=int),
            "range_m": rng_m,
            "snr": snr,
            "sjnr": sjnr,
            "visible": visible,
            "detected": detected,
            "jammed": jammed,
        }

    def jamming_factors(self, uavs: Mapping[int, EngagedUAV], *, mainlobe: bool = False) -> dict[str, float]:
        """Per radar, detection range jammed / unjammed (in (0, 1]) under the current jamming.

        This is the decision-layer planner's jam hook. The jamming from all radiating
        jammers is summed at each radar as if each reached it through the sidelobes
        (``mainlobe=False``, the target the planner cares about is not the jammer nor in
        line with it) or the mainlobe (``mainlobe=True``, every jammer in line with the
        target). For a jamming power independent of target range (stand-off), the R^4
        law gives ``R_j / R_0 = (N / (N + J))^(1/4)`` for every RCS.
        """
        jam_pos, jammers = self._jammers(uavs, self._active(uavs))
        if not jammers:
            return dict.fromkeys(self.radar_ids, 1.0)
        p_main = self._jam_at_radars(jam_pos, jammers).sum(axis=1)
        jam = p_main if mainlobe else p_main * self._sll
        ratio = (self._noise / (self._noise + jam)) ** 0.25
        return {rid: float(x) for rid, x in zip(self.radar_ids, ratio)}

    # ---------------------------------------------------------------- stepping

    def step(self, t_s: float, uavs: Mapping[int, EngagedUAV]) -> list[EngagementEvent]:
        """Advance the engagement to sim time ``t_s`` [s] and return the events.

        Call at a fixed low rate (2-5 Hz is enough: dwell and reload times are seconds).
        Sets ``status = "lost"`` on the UAVs it kills.

        Raises
        ------
        EngagementError
            If ``t_s`` goes backwards, a UAV's class is unknown or its RCS is not positive.
        """
        _check(
            math.isfinite(t_s) and t_s >= self._t_last,
            f"t_s must be finite and non-decreasing, got {t_s!r} after {self._t_last!r}",
        )
        for i, u in uavs.items():
            _check(u.uav_class in ("A", "B"), f"UAV {i}: uav_class must be 'A' or 'B', got {u.uav_class!r}")
        self._t_last = t_s
        events: list[EngagementEvent] = []
        pic = self.radar_picture(uavs)
        tracked_ids = self._update_tracks(t_s, pic, events)
        self._fire(t_s, uavs, tracked_ids, events)
        self._strike(t_s, uavs, events)
        return events

    def _update_tracks(
        self, t_s: float, pic: dict[str, np.ndarray], events: list[EngagementEvent]
    ) -> set[int]:
        return _update_tracks(self, t_s, pic, events)

    def _fire(
        self, t_s: float, uavs: Mapping[int, EngagedUAV], tracked_ids: set[int], events: list[EngagementEvent]
    ) -> None:
        """Each ready weapon site shoots at the nearest (horizontal range) tracked UAV inside
        its envelope, the planner's: ``r_min <= d_h <= r_max`` and ``z <= alt_max``."""
        ids = sorted(i for i in tracked_ids if uavs[i].state.status == "ok")
        if not ids or not self.weapons:
            return
        pos = np.array([uavs[i].state.pos_enu_m for i in ids], dtype=float)
        d_h = np.linalg.norm(pos[None, :, :2] - self._weapon_pos[:, None, :2], axis=2)  # (W, U)
        for wi, w in enumerate(self.weapons):
            if t_s < self._next_shot[wi]:
                continue
            alive = np.array([uavs[i].state.status == "ok" for i in ids])
            ok = alive & (d_h[wi] >= w.r_min_m) & (d_h[wi] <= w.r_max_m) & (pos[:, 2] <= w.alt_max_m)
            if not ok.any():
                continue
            k = int(np.argmin(np.where(ok, d_h[wi], np.inf)))  # ties: lowest UAV id
            uid, r, wid = ids[k], float(d_h[wi, k]), self.weapon_ids[wi]
            self._next_shot[wi] = t_s + self._reload[wi]
            self.shots[wid] += 1
            kill = bool(self.rng.random() < w.pk_per_shot)
            events.append(
                EngagementEvent(
                    t_s,
                    "shot",
                    uid,
                    f"weapon {wid} fires at UAV {uid} at {r:.0f} m",
                    threat_id=wid,
                    data={"range_m": r, "p_kill": w.pk_per_shot, "kill": kill},
                )
            )
            if kill:
                uavs[uid].state.status = "lost"
                self.lost.add(uid)
                events.append(
                    EngagementEvent(
                        t_s,
                        "uav_lost",
                        uid,
                        f"UAV {uid} shot down by weapon {wid}",
                        threat_id=wid,
                        data={"range_m": r},
                    )
                )

    def _strike(self, t_s: float, uavs: Mapping[int, EngagedUAV], events: list[EngagementEvent]) -> None:
        for uid in sorted(uavs):
            u = uavs[uid]
            if (
                u.uav_class != "B"
                or u.state.status != "ok"
                or u.target_id is None
                or uid in self._released
                or u.munitions <= 0
            ):
                continue
            tgt = self.targets.get(u.target_id)
            if tgt is None:
                raise EngagementError(
                    f"UAV {uid}: target_id {u.target_id!r} names no target "
                    f"(targets: {', '.join(sorted(self.targets)) or 'none'})"
                )
            if tgt.target_id in self.destroyed:
                continue
            d_h = float(np.hypot(*(np.asarray(u.state.pos_enu_m[:2], dtype=float) - tgt.pos_enu_m[:2])))
            if d_h > self.params.release_range_m:
                continue
            self._released.add(uid)
            hits = int(np.count_nonzero(self.rng.random(u.munitions) < self.params.p_kill_weapon))
            events.append(
                EngagementEvent(
                    t_s,
                    "weapon_released",
                    uid,
                    f"UAV {uid} releases {u.munitions} weapon(s) on target {tgt.target_id} at {d_h:.0f} m",
                    target_id=tgt.target_id,
                    data={"munitions": u.munitions, "hits": hits, "range_m": d_h},
                )
            )
            if hits:
                self.destroyed.add(tgt.target_id)
                events.append(
                    EngagementEvent(
                        t_s,
                        "target_destroyed",
                        uid,
                        f"target {tgt.target_id} destroyed by UAV {uid}",
                        target_id=tgt.target_id,
                        data={"hits": hits},
                    )
                )
            else:
                events.append(
                    EngagementEvent(
                        t_s,
                        "target_missed",
                        uid,
                        f"UAV {uid} missed target {tgt.target_id}",
                        target_id=tgt.target_id,
                        data={"munitions": u.munitions},
                    )
                )

    def rearm(self, uav_id: int) -> None:
        """Let ``uav_id`` release again on its next pass (a re-attack with munitions left)."""
        self._released.discard(uav_id)

    def is_tracked(self, uav_id: int) -> bool:
        """Whether any radar held a track on ``uav_id`` at the last step."""
        return any(uid == uav_id for _, uid in self._tracked)


def _update_tracks(
    eng: Engagement, t_s: float, pic: dict[str, np.ndarray], events: list[EngagementEvent]
) -> set[int]:
    """:meth:`Engagement._update_tracks`: detections, tracks (after the dwell) and jamming of every
    radar x UAV pair of the picture ``pic``; appends the events, returns the tracked UAV ids."""
    ids = [int(i) for i in pic["ids"]]
    tracked_ids: set[int] = set()
    # Only pairs detected, jammed or remembered in a track state can change anything; the
    # rest of the radars x UAVs grid (most of it at scale) is a no-op, so it is skipped.
    # np.nonzero walks the mask in the order of the nested radar / UAV loops it replaces.
    mask = pic["detected"] | pic["jammed"]
    col = {uid: ui for ui, uid in enumerate(ids)}
    for ri, uid in [*eng._first_detect, *eng._tracked, *eng._jammed]:
        ui = col.get(uid)
        if ui is not None:
            mask[ri, ui] = True
    rids = eng.radar_ids
    for ri, ui in zip(*(a.tolist() for a in np.nonzero(mask))):
        rid, uid = rids[ri], ids[ui]
        key = (ri, uid)
        rng_m = float(pic["range_m"][ri, ui])
        if pic["detected"][ri, ui]:
            eng._jammed.discard(key)
            if key not in eng._first_detect:
                eng._first_detect[key] = t_s
                events.append(
                    EngagementEvent(
                        t_s,
                        "detected",
                        uid,
                        f"radar {rid} detects UAV {uid} at {rng_m:.0f} m",
                        threat_id=rid,
                        data={"range_m": rng_m, "sjnr_db": _db(pic["sjnr"][ri, ui])},
                    )
                )
            if t_s - eng._first_detect[key] >= eng.params.dwell_s:
                if key not in eng._tracked:
                    eng._tracked.add(key)
                    events.append(
                        EngagementEvent(
                            t_s,
                            "tracked",
                            uid,
                            f"radar {rid} tracks UAV {uid} at {rng_m:.0f} m",
                            threat_id=rid,
                            data={"range_m": rng_m},
                        )
                    )
                tracked_ids.add(uid)
        else:
            eng._first_detect.pop(key, None)
            eng._tracked.discard(key)
            if pic["jammed"][ri, ui] and key not in eng._jammed:
                eng._jammed.add(key)
                events.append(
                    EngagementEvent(
                        t_s,
                        "jammed",
                        uid,
                        f"radar {rid} is jammed and cannot see UAV {uid} at {rng_m:.0f} m",
                        threat_id=rid,
                        data={
                            "range_m": rng_m,
                            "snr_db": _db(pic["snr"][ri, ui]),
                            "sjnr_db": _db(pic["sjnr"][ri, ui]),
                        },
                    )
                )
            elif not pic["jammed"][ri, ui]:
                eng._jammed.discard(key)
    return tracked_ids


def _db(x: float) -> float:
    return float(10.0 * math.log10(x)) if x > 0 else -math.inf
