"""Re-slot height layers (uavsim.formation.layers): segment distances against dense sampling,
and the layer colouring checked pair by pair against the conflict rule it must satisfy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uavsim.formation.layers import layer_sequence_m, reslot_layers, segment_distance_m


def _sampled_distance(a0, a1, b0, b1, n=401):
    s = np.linspace(0.0, 1.0, n)
    pa = a0[None, :] + s[:, None] * (a1 - a0)[None, :]
    pb = b0[None, :] + s[:, None] * (b1 - b0)[None, :]
    return float(np.min(np.hypot(*(pa[:, None, :] - pb[None, :, :]).transpose(2, 0, 1))))


def test_segment_distance_matches_dense_sampling_on_random_segments():
    rng = np.random.default_rng(7)
    for _ in range(300):
        a0, a1, b0, b1 = rng.uniform(-200.0, 200.0, (4, 2))
        if rng.random() < 0.2:
            b1 = b0.copy()  # a member that stays: a point
        ref = _sampled_distance(a0, a1, b0, b1)
        # the sampled minimum is an upper bound within half a sample spacing of the truth
        step = max(np.hypot(*(a1 - a0)), np.hypot(*(b1 - b0))) / 400.0
        got = segment_distance_m(a0, a1, b0, b1)
        assert got <= ref + 1e-9 and ref - got <= step + 1e-9


def test_crossing_segments_are_zero_apart_and_parallel_ones_their_gap():
    z = np.zeros(2)
    assert (
        segment_distance_m(z, np.array([100.0, 0.0]), np.array([50.0, -50.0]), np.array([50.0, 50.0])) == 0.0
    )
    assert segment_distance_m(
        z, np.array([100.0, 0.0]), np.array([0.0, 60.0]), np.array([100.0, 60.0])
    ) == pytest.approx(60.0)


def test_layers_alternate_above_and_below():
    assert layer_sequence_m(40.0, 5) == [0.0, 40.0, -40.0, 80.0, -80.0]


def test_reslot_layers_separate_every_conflicting_pair_and_keep_the_still_at_zero():
    rng = np.random.default_rng(11)
    clear, step, still = 48.0, 40.0, 24.0
    for _ in range(50):
        n = 16
        # a 4 x 4 box at 60 m, each member sent to a random slot of a shuffled wedge-like set
        box = np.array([[60.0 * (i % 4) - 90.0, 60.0 * (i // 4)] for i in range(n)])
        goals = box[rng.permutation(n)] + rng.normal(0.0, 30.0, (n, 2))
        keep = rng.random(n) < 0.3
        goals[keep] = box[keep]
        starts = {m: box[m] for m in range(n)}
        ends = {m: goals[m] for m in range(n)}
        layer, conflicts = reslot_layers(starts, ends, clear, step, still)
        assert set(layer) == set(range(n))
        for m in range(n):
            if np.hypot(*(ends[m] - starts[m])) < still:
                assert layer[m] == 0.0
            assert layer[m] in layer_sequence_m(step, 2 * n + 1)
        for a, b in itertools.combinations(range(n), 2):
            both_still = all(np.hypot(*(ends[m] - starts[m])) < still for m in (a, b))
            if both_still:
                continue  # two members that stay are not moved apart
            crossing = segment_distance_m(starts[a], ends[a], starts[b], ends[b]) < clear
            if crossing:
                assert layer[a] != layer[b], (a, b)
            for u, v in ((a, b), (b, a)):
                if u in conflicts:
                    assert (v in conflicts[u]) == crossing


def test_moves_that_do_not_come_close_stay_on_the_slots_level():
    starts = {1: np.array([0.0, 0.0]), 2: np.array([200.0, 0.0])}
    goals = {1: np.array([0.0, 100.0]), 2: np.array([200.0, 100.0])}
    assert reslot_layers(starts, goals, 48.0, 40.0, 24.0) == ({1: 0.0, 2: 0.0}, {1: set(), 2: set()})
    # two that swap places cross: the longer (here equal: the smaller id first) keeps 0
    goals = {1: np.array([200.0, 0.0]), 2: np.array([0.0, 0.0])}
    assert reslot_layers(starts, goals, 48.0, 40.0, 24.0) == ({1: 0.0, 2: 40.0}, {1: {2}, 2: {1}})
