"""The shared turbulence field (``environment.turbulence_model = "field"``) against analytic references.

The references are the isotropic Dryden field's own closed forms: its energy spectrum
integrates to 3 sigma^2 / 2, its longitudinal correlation is exp(-r / L) and its lateral one
(1 - r / 2L) exp(-r / L) (MIL-F-8785C, medium / high altitude), and MIL-F-8785C Fig. 7 gives the
intensities. Ensemble statistics are taken over independent realisations.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

from uavsim.core.scenario import ScenarioError, load_scenario
from uavsim.flight.environment import turbulence_setting
from uavsim.flight.turbulence_field import (
    SCALE_LENGTH_M,
    TurbulenceField,
    dryden_energy_spectrum,
    seed_sequence,
    sigma_mps,
)

ROOT = Path(__file__).resolve().parents[1]
ROUTE = ROOT / "scenarios" / "route_demo.toml"
FT = 0.3048
L = SCALE_LENGTH_M


def test_spectrum_integrates_to_three_halves_sigma_squared():
    val, _ = integrate.quad(lambda k: float(dryden_energy_spectrum(np.array(k))), 0.0, np.inf, limit=400)
    assert val == pytest.approx(1.5, rel=1e-6)


def test_intensity_is_mil_f_8785c_fig_7():
    assert float(sigma_mps("light", 3750.0 * FT)) == pytest.approx(7.4 * FT)
    assert float(sigma_mps("moderate", 1750.0 * FT)) == pytest.approx(9.6 * FT)
    assert float(sigma_mps("severe", 7500.0 * FT)) == pytest.approx(23.6 * FT)
    # linear between the table's heights, held below 500 ft
    mid = 0.5 * (1750.0 + 3750.0) * FT
    assert float(sigma_mps("light", mid)) == pytest.approx(0.5 * (6.9 + 7.4) * FT)
    assert float(sigma_mps("light", 10.0)) == pytest.approx(6.6 * FT)
    with pytest.raises(ValueError):
        sigma_mps("none", 100.0)


def test_modes_are_divergence_free():
    f = TurbulenceField("light", np.random.default_rng(3))
    assert np.max(np.abs(np.sum(f.k_per_m * f.amp_mps, axis=1))) < 1e-15
    # and so is the sampled field: central differences of du/dx + dv/dy + dw/dz
    x0 = np.random.default_rng(4).uniform(-5e3, 5e3, (50, 3))
    h = 0.5
    div = sum(
        (f.unit_enu(x0 + h * e)[:, i] - f.unit_enu(x0 - h * e)[:, i]) / (2 * h)
        for i, e in enumerate(np.eye(3))
    )
    grad = np.abs(
        (f.unit_enu(x0 + h * np.eye(3)[0])[:, 1] - f.unit_enu(x0 - h * np.eye(3)[0])[:, 1]) / (2 * h)
    )
    assert np.max(np.abs(div)) < 1e-3 * max(1e-6, float(np.max(grad)))


def test_variance_and_correlations_match_the_dryden_field():
    rs = np.array([30.0, 60.0, 150.0, 300.0, L, 1000.0, 2000.0])
    var, f_l, g_l = [], [], []
    for s in range(60):
        rng = np.random.default_rng(1000 + s)
        fld = TurbulenceField("light", rng)
        p = rng.uniform(-5e4, 5e4, (300, 3))
        u = fld.unit_enu(p)
        var.append(np.mean(u**2, axis=0))
        d = rng.standard_normal((300, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        e = np.cross(d, rng.standard_normal((300, 3)))
        e /= np.linalg.norm(e, axis=1)[:, None]
        fr, gr = [], []
        for r in rs:
            u2 = fld.unit_enu(p + r * d)
            fr.append(np.mean(np.sum(u * d, 1) * np.sum(u2 * d, 1)))
            gr.append(np.mean(np.sum(u * e, 1) * np.sum(u2 * e, 1)))
        f_l.append(fr)
        g_l.append(gr)
    # unit intensity per component, less the ~1 % of the energy beyond k L = 200
    assert np.mean(var, axis=0) == pytest.approx([0.99, 0.99, 0.99], abs=0.04)
    assert np.mean(f_l, axis=0) == pytest.approx(np.exp(-rs / L), abs=0.04)
    assert np.mean(g_l, axis=0) == pytest.approx((1.0 - rs / (2 * L)) * np.exp(-rs / L), abs=0.04)


def test_field_is_frozen_in_the_drifting_air_mass():
    f = TurbulenceField("moderate", np.random.default_rng(5))
    p = np.array([[100.0, 200.0, 1000.0], [-300.0, 50.0, 1200.0]])
    w = np.array([6.0, -8.0, 0.0])
    t = 37.5
    a = f.gust_enu(p + t * w, t, w)
    b = f.gust_enu(p, 0.0, w)
    np.testing.assert_allclose(a, b, atol=1e-9)
    # scaled by the local intensity
    np.testing.assert_allclose(b / sigma_mps("moderate", p[:, 2])[:, None], f.unit_enu(p), atol=1e-12)


def test_seeded_from_the_run_seed_only():
    a = TurbulenceField("light", np.random.default_rng(seed_sequence(7)))
    b = TurbulenceField("light", np.random.default_rng(seed_sequence(7)))
    c = TurbulenceField("light", np.random.default_rng(seed_sequence(8)))
    assert np.array_equal(a.k_per_m, b.k_per_m) and np.array_equal(a.phase_rad, b.phase_rad)
    assert not np.array_equal(a.phase_rad, c.phase_rad)


def test_field_model_is_not_flown_by_jsbsim():
    assert turbulence_setting("light", "field") is None
    assert turbulence_setting("light", "dryden") is not None
    with pytest.raises(ValueError):
        turbulence_setting("light", "karman")


def test_bad_model_is_a_one_line_scenario_error():
    with pytest.raises(ScenarioError, match="turbulence_model"):
        load_scenario(ROUTE, {"environment.turbulence_model": "karman"})


def test_fleet_writes_mean_wind_plus_field_and_jsbsim_adds_nothing():
    from uavsim.flight.fleet import Fleet

    sc = load_scenario(
        ROUTE,
        {
            "duration_s": 30.0,
            "environment.wind_speed_mps": 8.0,
            "environment.wind_from_deg": 200.0,
            "environment.turbulence": "moderate",
            "environment.turbulence_model": "field",
        },
    )
    fleet = Fleet(sc, seed=3)
    assert fleet.turbulence is not None
    for m in fleet.members.values():
        assert m.airframe.get_property("atmosphere/turbulence/milspec/severity") == 0
        assert m.airframe.get_property("atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps") == 0
    checked = 0
    for _ in range(int(20.0 / fleet.guidance_dt_s)):
        t0 = fleet.t_s
        prev = {uid: m.state.pos_enu_m.copy() for uid, m in fleet.members.items()}
        fleet.step({})
        if t0 < 12.0:
            continue
        live = sorted(prev)
        pos = np.array([prev[u] for u in live])
        drift = np.array([fleet.wind.mean_wind_enu(float(p[2])) for p in pos])
        expect = fleet.turbulence.gust_enu(pos, t0, drift) + np.array(
            [fleet.wind.wind_enu(t0, p) for p in pos]
        )
        got = np.array([fleet.members[u].state.wind_enu_mps for u in live])
        np.testing.assert_allclose(got, expect, atol=1e-6)
        checked += 1
    assert checked > 100
    # the field is really there (moderate at ~1 km: sigma ~ 3.2 m/s)
    assert np.linalg.norm(expect - np.array([fleet.wind.wind_enu(t0, p) for p in pos]), axis=1).max() > 0.1


def test_neighbours_feel_nearly_the_same_gust_and_far_aircraft_do_not():
    f = TurbulenceField("light", np.random.default_rng(seed_sequence(21)))
    rng = np.random.default_rng(9)
    base = rng.uniform(-2e4, 2e4, (4000, 3))
    base[:, 2] = 1000.0
    near = base + np.array([60.0, 0.0, 0.0])
    far = base + np.array([5000.0, 0.0, 0.0])
    w = np.zeros(3)
    g0, gn, gf = (f.gust_enu(p, 0.0, w) for p in (base, near, far))
    rel_near = np.sqrt(np.mean((gn - g0) ** 2))
    rel_far = np.sqrt(np.mean((gf - g0) ** 2))
    sigma = float(sigma_mps("light", 1000.0))
    # Dryden: the rms difference over r is sigma * sqrt(2 (1 - rho(r))), ~0.47 sigma at 60 m
    # (lateral and longitudinal averaged) and sqrt(2) sigma far apart.
    assert rel_near < 0.6 * sigma
    assert rel_far == pytest.approx(math.sqrt(2.0) * sigma, rel=0.2)
