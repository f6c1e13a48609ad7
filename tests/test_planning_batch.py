"""Routes planned together (lockstep integration calls) against routes planned one by one, and
the per-segment threat culling of large density batches against the dense evaluation."""

import math

import numpy as np
import pytest
from decision_fields import random_field

from decision import planning, threats
from decision.allocation import UAV, Target, planner_estimator
from decision.planning import PlannerConfig, PlatformLimits

ALT = 1000.0
LIM = PlatformLimits(min_leg_m=1000.0, max_turn_rad=math.radians(60), z_min_m=300.0, z_max_m=4000.0)
CFG = PlannerConfig(leg_m=2500.0, n_climb=1)


def _field(rng):
    return random_field(rng, 3)


@pytest.mark.parametrize("wave", [256, 3])
def test_plan_many_gives_the_routes_of_one_by_one_planning_bit_for_bit(monkeypatch, wave):
    # wave 3: the 16 searches run in lockstep waves of 3 (and a last one of 1)
    monkeypatch.setattr(planning, "LOCKSTEP_WAVE", wave)
    rng = np.random.default_rng(11)
    field = _field(rng)
    uavs = [UAV(f"u{i}", "B", (0.0, rng.uniform(-18e3, 18e3), ALT), heading_rad=0.3 * i) for i in range(4)]
    targets = [Target(f"t{j}", (60e3, rng.uniform(-18e3, 18e3), ALT)) for j in range(3)]
    # one pair has its goal inside the no-fly zone: planning fails, in both ways alike
    targets.append(Target("tin", (30e3, 0.0, ALT)))
    pairs = [(u, t) for u in uavs for t in targets]
    one = planner_estimator(field, LIM, CFG, pk=lambda u, t: 0.8)
    one.prepare(uavs, targets)
    many = planner_estimator(field, LIM, CFG, pk=lambda u, t: 0.8)
    many.prepare(uavs, targets)
    got = many.plan_many(pairs)
    assert sum(e is None for e in got) == len(uavs)  # the pairs to the goal in the zone
    assert many.planned == len(pairs)
    for (u, t), e in zip(pairs, got):
        ref = one(u, t)
        if ref is None:
            assert e is None and t.id == "tin"
            continue
        assert e is not None and e.route is not None
        assert e.route.waypoints.tobytes() == ref.route.waypoints.tobytes()
        assert (e.path_length_m, e.path_threat) == (ref.path_length_m, ref.path_threat)


def test_large_batches_culled_per_segment_equal_segment_by_segment_costs():
    rng = np.random.default_rng(5)
    field = _field(rng)
    # segments all over the field: the batch's own box reaches every threat
    a = np.column_stack(
        [rng.uniform(0, 60e3, 400), rng.uniform(-20e3, 20e3, 400), rng.uniform(300, 4000, 400)]
    )
    b = a + np.column_stack([rng.uniform(-6e3, 6e3, (400, 2)), rng.uniform(-300, 300, 400)])
    n_samples = int(np.ceil(np.linalg.norm(b - a, axis=1) / field.sample_m).sum())
    assert n_samples * len(field.radars) >= threats._SPARSE_MIN  # the culled path is taken
    big = field.segment_costs(a, b)
    for k in range(0, 400, 7):
        one = field.segment_costs(a[k : k + 1], b[k : k + 1])
        for x, y in zip(big, one):
            assert np.asarray(x[k : k + 1]).tobytes() == np.asarray(y).tobytes()
    assert np.count_nonzero(big[2]) > 50  # the batch sees threats at all


def test_batches_split_into_sample_chunks_equal_one_batch_bit_for_bit(monkeypatch):
    rng = np.random.default_rng(7)
    field = _field(rng)
    a = np.column_stack(
        [rng.uniform(0, 60e3, 300), rng.uniform(-20e3, 20e3, 300), rng.uniform(300, 4000, 300)]
    )
    b = a + np.column_stack([rng.uniform(-6e3, 6e3, (300, 2)), rng.uniform(-300, 300, 300)])
    b[5] = a[5] + np.array([50e3, 0.0, 0.0])  # one segment longer than a whole chunk
    n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / field.sample_m).astype(int))
    monkeypatch.setattr(threats, "_CHUNK_SAMPLES", 10**9)
    whole = field.segment_costs(a, b)
    calls = []
    orig = threats._segment_integrals
    monkeypatch.setattr(threats, "_segment_integrals", lambda *x: calls.append(x[1].shape[0]) or orig(*x))
    monkeypatch.setattr(threats, "_CHUNK_SAMPLES", 300)
    split = field.segment_costs(a, b)
    assert len(calls) > n.sum() // 300 and sum(calls) == 300  # split, every segment once
    for x, y in zip(whole, split):
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes()
    assert np.count_nonzero(whole[2]) > 50
