"""One frozen turbulence field of the air mass, shared by every aircraft (``turbulence_model = "field"``).

JSBSim's Milspec turbulence is a time series per FDM instance, so two aircraft 60 m apart in
a formation feel independent gusts although the turbulence scale length is 533 m: the
relative disturbance between neighbours, which is what a formation controller fights, is
overstated by a large factor. This module gives the air mass one spatial field instead.
Neighbours then feel nearly the same gust, a follower in trail feels its leader's gust a
moment later, and aircraft kilometres apart feel independent ones.

Model
-----
The isotropic, incompressible Dryden field of MIL-F-8785C's medium / high altitude form
(above 2000 ft: ``L_u = 2 L_v = 2 L_w = 1750 ft`` in the spec's notation, equal intensities
``sigma_u = sigma_v = sigma_w``). Its longitudinal and lateral correlation functions are

    f(r) = exp(-r / L),    g(r) = (1 - r / (2 L)) exp(-r / L),

with L = 1750 ft = 533.4 m, and its energy spectrum is

    E(k) = (8 / pi) sigma^2 L (k L)^4 / (1 + (k L)^2)^3,    integral of E over k = 3 sigma^2 / 2.

The field is synthesised as a sum of random Fourier modes (Kraichnan, 1970):

    u(x) = sum_n a_n q_n cos(k_n . x + psi_n),    a_n = 2 sqrt(E(k_n) dk_n),

with wavenumber magnitudes in log-spaced bins (0.02 <= k L <= 200: 99 % of the energy), the
directions of ``k_n`` uniform on the sphere, unit amplitude directions ``q_n`` perpendicular
to ``k_n`` (so the field is divergence-free) and uniform random phases ``psi_n``. The
realisation is drawn once per run from the run's seed. It is frozen in the air mass
(Taylor's hypothesis): sampled at ``x - W t`` it drifts with the mean wind ``W``.

Intensity: ``sigma(h)`` from MIL-F-8785C Fig. 7 (probability of exceedance 1e-2 / 1e-3 / 1e-5
for light / moderate / severe, the values JSBSim tabulates for its Milspec model),
interpolated in the aircraft's height above ground and held below 500 ft and above 80000 ft.
Below 2000 ft the specification's low-altitude model is anisotropic with height-dependent
scale lengths; this field keeps the isotropic form there (JSBSim's ``dryden`` model flies
the low-altitude form). Only the translational gust is modelled: the rotational gust terms
(``p_g``, ``q_g``, ``r_g``) of JSBSim's model are left out.

Frames and units: ENU [m] positions about the scenario origin, ENU [m/s] gust velocities.

References
----------
MIL-F-8785C (1980), section 3.7.2 and Fig. 7; MIL-HDBK-1797 (1997), appendix A.
R. H. Kraichnan, "Diffusion by a random velocity field", Phys. Fluids 13, 22-31 (1970).
"""

from __future__ import annotations

import math

import numpy as np

FT_TO_M = 0.3048

#: Dryden scale length above 2000 ft, L_u of MIL-F-8785C [m].
SCALE_LENGTH_M = 1750.0 * FT_TO_M

#: Heights of MIL-F-8785C Fig. 7 [ft].
_POE_HEIGHT_FT = (
    500.0,
    1750.0,
    3750.0,
    7500.0,
    15000.0,
    25000.0,
    35000.0,
    45000.0,
    55000.0,
    65000.0,
    75000.0,
    80000.0,
)

#: Intensity [ft/s] at those heights for probability of exceedance 1e-2 (light), 1e-3
#: (moderate) and 1e-5 (severe), MIL-F-8785C Fig. 7.
_POE_SIGMA_FPS = {
    "light": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    "moderate": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    "severe": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
}

#: Spawn-key tag of the field's own child of the run's SeedSequence ("TURB").
FIELD_STREAM_TAG = 0x54555242


def sigma_mps(level: str, h_agl_m: np.ndarray | float) -> np.ndarray:
    """Turbulence intensity of MIL-F-8785C Fig. 7 at a height above ground [m], in m/s.

    Parameters
    ----------
    level : {"light", "moderate", "severe"}
        Intensity class (probability of exceedance 1e-2, 1e-3, 1e-5).
    h_agl_m : float or ndarray
        Height above ground [m].

    Returns
    -------
    ndarray
        sigma_u = sigma_v = sigma_w [m/s], the shape of ``h_agl_m``.

    Raises
    ------
    ValueError
        Unknown level.
    """
    if level not in _POE_SIGMA_FPS:
        raise ValueError(f"no turbulence field for level {level!r}")
    h_ft = np.asarray(h_agl_m, dtype=float) / FT_TO_M
    return np.interp(h_ft, _POE_HEIGHT_FT, _POE_SIGMA_FPS[level]) * FT_TO_M


def dryden_energy_spectrum(k_per_m: np.ndarray, scale_m: float = SCALE_LENGTH_M) -> np.ndarray:
    """Energy spectrum E(k) of the isotropic Dryden field of unit intensity [m^3/s^2].

    ``E(k) = (8 / pi) L (k L)^4 / (1 + (k L)^2)^3``; its integral over k is 3/2 (sigma = 1 m/s).
    """
    x = np.asarray(k_per_m, dtype=float) * scale_m
    return (8.0 / math.pi) * scale_m * x**4 / (1.0 + x * x) ** 3


def seed_sequence(run_seed: int) -> np.random.SeedSequence:
    """The field's own child ``SeedSequence(run_seed, spawn_key=(FIELD_STREAM_TAG,))``.

    Its own stream, so that switching the field on draws nothing from any other generator.
    """
    return np.random.SeedSequence(int(run_seed), spawn_key=(FIELD_STREAM_TAG,))


class TurbulenceField:
    """A frozen isotropic Dryden turbulence field, one realisation (see the module docstring).

    Parameters
    ----------
    level : {"light", "moderate", "severe"}
        MIL-F-8785C intensity class.
    rng : numpy.random.Generator
        Draws the realisation (wavevectors, amplitude directions, phases), once.
    n_bins : int, optional
        Log-spaced wavenumber bins over 0.02 <= k L <= 200 (default 64).
    modes_per_bin : int, optional
        Random directions per bin (default 4); ``n_bins * modes_per_bin`` modes in all.
    scale_m : float, optional
        Scale length L [m] (default :data:`SCALE_LENGTH_M`).

    Attributes
    ----------
    k_per_m : ndarray, shape (N, 3)
        Wavevectors [rad/m], ENU.
    amp_mps : ndarray, shape (N, 3)
        Mode amplitudes ``a_n q_n`` for unit intensity [m/s], ENU.
    phase_rad : ndarray, shape (N,)
        Phases [rad].
    """

    def __init__(
        self,
        level: str,
        rng: np.random.Generator,
        n_bins: int = 64,
        modes_per_bin: int = 4,
        scale_m: float = SCALE_LENGTH_M,
    ) -> None:
        sigma_mps(level, 0.0)  # validates the level
        self.level = level
        self.scale_m = float(scale_m)
        edges = np.geomspace(0.02, 200.0, n_bins + 1) / self.scale_m
        k_mid = np.sqrt(edges[:-1] * edges[1:])
        dk = np.diff(edges)
        # Each bin's energy is shared by its modes.
        a = 2.0 * np.sqrt(dryden_energy_spectrum(k_mid, self.scale_m) * dk / modes_per_bin)
        kmag = np.repeat(k_mid, modes_per_bin)
        amag = np.repeat(a, modes_per_bin)
        n = kmag.size
        khat = _unit_vectors(rng, n)
        # Amplitude direction: a random unit vector in the plane perpendicular to k.
        q = rng.standard_normal((n, 3))
        q -= np.sum(q * khat, axis=1)[:, None] * khat
        q /= np.linalg.norm(q, axis=1)[:, None]
        self.k_per_m = khat * kmag[:, None]
        self.amp_mps = q * amag[:, None]
        self.phase_rad = rng.uniform(0.0, 2.0 * math.pi, n)
        self._kT = np.ascontiguousarray(self.k_per_m.T)

    def unit_enu(self, pos_air_m: np.ndarray) -> np.ndarray:
        """The field of unit intensity at points fixed in the air mass, ENU [m/s].

        Parameters
        ----------
        pos_air_m : ndarray, shape (M, 3)
            Points in the air mass's frame [m] (ENU positions minus the drift ``W t``).

        Returns
        -------
        ndarray, shape (M, 3)
            Gust velocity per unit sigma [m/s].
        """
        arg = np.asarray(pos_air_m, dtype=float) @ self._kT
        arg += self.phase_rad
        # float32 cosine: 5x faster than float64 here; the phases stay within 1e-3 rad of
        # the float64 value over a 100 km map, far below anything a gust depends on.
        return np.cos(arg.astype(np.float32)).astype(float) @ self.amp_mps

    def gust_enu(self, pos_enu_m: np.ndarray, t_s: float, drift_enu_mps: np.ndarray) -> np.ndarray:
        """Turbulent gust at aircraft positions at time ``t_s``, ENU [m/s].

        Parameters
        ----------
        pos_enu_m : ndarray, shape (M, 3)
            Aircraft positions, ENU [m]; ``u`` is the height above ground.
        t_s : float
            Sim time [s].
        drift_enu_mps : ndarray, shape (M, 3) or (3,)
            Mean wind the air mass moves with at each aircraft, ENU [m/s].

        Returns
        -------
        ndarray, shape (M, 3)
            ``sigma(h) * u_unit(x - W t)`` [m/s].
        """
        p = np.asarray(pos_enu_m, dtype=float)
        unit = self.unit_enu(p - t_s * np.asarray(drift_enu_mps, dtype=float))
        return unit * sigma_mps(self.level, p[:, 2])[:, None]


def _unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` directions uniform on the unit sphere."""
    v = rng.standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


__all__ = [
    "FIELD_STREAM_TAG",
    "SCALE_LENGTH_M",
    "TurbulenceField",
    "dryden_energy_spectrum",
    "seed_sequence",
    "sigma_mps",
]
