"""Separation monitor: all-pairs and k-d tree paths against a brute-force scalar reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.formation import separation
from uavsim.formation.separation import SeparationMonitor


class ScalarMonitor:
    """Independent reference: every pair in plain Python, the monitor's rules restated."""

    def __init__(self, threshold_m: float, rearm_margin_m: float = 5.0):
        self.thr, self.margin = threshold_m, rearm_margin_m
        self.events: list[tuple[float, int, int, float]] = []
        self.min_d = math.inf
        self.min_pair: tuple[int, int] | None = None
        self.inside: set[tuple[int, int]] = set()

    def update(self, t_s: float, ids: list[int], pos: np.ndarray) -> None:
        p = pos.tolist()
        d = {}
        for i in range(len(p)):
            for j in range(i + 1, len(p)):
                dx, dy, dz = (p[i][k] - p[j][k] for k in range(3))
                dist = math.sqrt(dx * dx + dy * dy + dz * dz)
                key = (min(ids[i], ids[j]), max(ids[i], ids[j]))
                d[key] = dist
                if dist < self.min_d:
                    self.min_d, self.min_pair = dist, key
                if dist < self.thr and key not in self.inside:
                    self.inside.add(key)
                    self.events.append((t_s, key[0], key[1], dist))
        for key in list(self.inside):
            if key not in d or d[key] >= self.thr + self.margin:
                self.inside.discard(key)


def _flights(seed: int, n: int, ticks: int) -> list[tuple[list[int], np.ndarray]]:
    """Random states: n aircraft in clusters (so pairs cross the threshold both ways),
    random walks, some aircraft dropping out."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-3000.0, 3000.0, size=(max(1, n // 8), 3))
    pos = centres[rng.integers(0, len(centres), n)] + rng.normal(0.0, 40.0, size=(n, 3))
    vel = rng.normal(0.0, 4.0, size=(n, 3))
    ids = list(rng.permutation(np.arange(1, 3 * n))[:n].tolist())
    out = []
    for _ in range(ticks):
        vel += rng.normal(0.0, 1.0, size=vel.shape)
        pos = pos + vel
        keep = rng.random(len(ids)) > 0.003
        ids = [u for u, k in zip(ids, keep) if k]
        pos, vel = pos[keep], vel[keep]
        out.append((list(ids), pos.copy()))
    return out


def _run(mon, flights) -> None:
    for k, (ids, pos) in enumerate(flights):
        mon.update(0.05 * k, ids, pos)


@pytest.mark.parametrize("seed,n", [(1, 80), (2, 120), (3, 256), (4, 65)])
def test_kd_tree_path_equals_all_pairs_and_scalar_reference(seed, n, monkeypatch):
    flights = _flights(seed, n, 60 if n <= 128 else 20)
    kd = SeparationMonitor(30.0)
    _run(kd, flights)  # n > BRUTE_FORCE_MAX_N: the k-d tree path
    assert n > separation.BRUTE_FORCE_MAX_N
    monkeypatch.setattr(separation, "BRUTE_FORCE_MAX_N", 10**6)
    brute = SeparationMonitor(30.0)
    _run(brute, flights)
    ref = ScalarMonitor(30.0)
    _run(ref, flights)
    assert kd.count > 0  # the flights do cross the threshold
    # The two vectorised paths agree exactly (same distance expression) ...
    assert kd.events == brute.events
    assert kd.min_distance_m == brute.min_distance_m and kd.min_pair == brute.min_pair
    # ... and with the scalar reference to rounding.
    assert [(e.t_s, e.id_a, e.id_b) for e in kd.events] == [e[:3] for e in ref.events]
    for e, r in zip(kd.events, ref.events):
        assert e.distance_m == pytest.approx(r[3], abs=1e-9)
    assert kd.min_pair == ref.min_pair
    assert kd.min_distance_m == pytest.approx(ref.min_d, abs=1e-9)


def test_kd_tree_minimum_on_exact_ties_is_the_first_pair(monkeypatch):
    """A grid: many pairs at exactly the minimum distance; both paths pick the same one."""
    g = np.array([[x, y, z] for x in range(5) for y in range(5) for z in range(3)], float) * 60.0
    ids = list(range(100, 100 + len(g)))
    assert len(g) > separation.BRUTE_FORCE_MAX_N
    kd = SeparationMonitor(30.0)
    kd.update(0.0, ids, g)
    monkeypatch.setattr(separation, "BRUTE_FORCE_MAX_N", 10**6)
    brute = SeparationMonitor(30.0)
    brute.update(0.0, ids, g)
    assert kd.min_pair == brute.min_pair == (100, 101)
    assert kd.min_distance_m == brute.min_distance_m == 60.0
    assert kd.count == brute.count == 0
