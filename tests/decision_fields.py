"""Random threat fields shared by the planner-costed allocation tests (ENU metres)."""

from __future__ import annotations

import numpy as np

from decision.threats import NoFlyZone, Radar, ThreatField, WeaponSite


def random_field(rng: np.random.Generator, n_weapons: int) -> ThreatField:
    """Six radars and ``n_weapons`` weapon sites drawn over x 10-50 km, y -20..20 km, and one
    no-fly box at x 28-32 km, y -4..6 km (radars drawn first, then weapon sites)."""
    radars = tuple(
        Radar((rng.uniform(10e3, 50e3), rng.uniform(-20e3, 20e3), 0.0), rng.uniform(4e3, 8e3), id=f"r{i}")
        for i in range(6)
    )
    weapons = tuple(
        WeaponSite(
            (rng.uniform(15e3, 45e3), rng.uniform(-15e3, 15e3), 0.0),
            500.0,
            rng.uniform(3e3, 5e3),
            6000.0,
            0.6,
        )
        for _ in range(n_weapons)
    )
    nfz = (NoFlyZone([(28e3, -4e3), (32e3, -4e3), (32e3, 6e3), (28e3, 6e3)]),)
    return ThreatField(radars, weapons, nfz)
