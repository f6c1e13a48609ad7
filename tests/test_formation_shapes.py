"""Formation shapes, least-motion slot assignment (vs brute force), leader succession, separation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from uavsim.formation.geometry import FormationError, slot_positions
from uavsim.formation.separation import SeparationMonitor
from uavsim.formation.shapes import (
    STRIKE_KIND,
    ShapeSpec,
    assign_slots,
    choose_leader,
    layout,
    shape_offsets,
    typed_slots,
)

# ---------------------------------------------------------------- shapes


def test_wedge_offsets_analytic():
    off = shape_offsets(ShapeSpec("wedge", 50.0, 40.0, height_step_m=5.0), 5)
    np.testing.assert_allclose(off, [[0, 0, 0], [50, 40, 5], [-50, 40, 5], [100, 80, 10], [-100, 80, 10]])


def test_v_is_wedge_and_echelon_left():
    assert ShapeSpec("v").shape == "wedge"
    off = shape_offsets(ShapeSpec("echelon", 30.0, 20.0, side="left"), 3)
    np.testing.assert_allclose(off, [[0, 0, 0], [-30, 20, 0], [-60, 40, 0]])


def test_line_abreast_and_column():
    np.testing.assert_allclose(
        shape_offsets(ShapeSpec("line_abreast", 70.0), 4)[:, :2], [[0, 0], [70, 0], [-70, 0], [140, 0]]
    )
    np.testing.assert_allclose(
        shape_offsets(ShapeSpec("column", 10.0, 65.0), 3)[:, :2], [[0, 0], [0, 65], [0, 130]]
    )


def test_box_leader_front_centre_and_grid():
    off = shape_offsets(ShapeSpec("box", 60.0, 50.0), 16)
    assert off.shape == (16, 3)
    np.testing.assert_allclose(off[0], 0.0)
    # 4 columns at -60, 0, 60, 120 and 4 rows at 0..150 behind the leader.
    assert sorted(set(off[:, 0].round(6))) == [-60.0, 0.0, 60.0, 120.0]
    assert sorted(set(off[:, 1].round(6))) == [0.0, 50.0, 100.0, 150.0]
    assert np.all(off[:, 1] >= 0.0)


@pytest.mark.parametrize("shape", ["wedge", "echelon", "line_abreast", "column", "box"])
@pytest.mark.parametrize("n", [2, 5, 16])
def test_no_two_slots_closer_than_nominal_spacing(shape, n):
    spec = ShapeSpec(shape, 55.0, 65.0)
    off = shape_offsets(spec, n)
    assert len({tuple(r) for r in off.round(6)}) == n  # distinct slots
    nearest = pdist(off).min()
    assert nearest >= spec.nominal_spacing_m - 1e-9
    expected = {
        "column": 65.0,
        "line_abreast": 55.0,
        "box": 55.0,
        "wedge": math.hypot(55.0, 65.0),
        "echelon": math.hypot(55.0, 65.0),
    }[shape]
    assert nearest == pytest.approx(expected)


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"shape": "diamond"}, "unknown formation shape"),
        ({"lateral_spacing_m": 0.0}, "lateral_spacing_m"),
        ({"side": "up"}, "side"),
        ({"strike_position": "front"}, "strike_position"),
        ({"columns": -1}, "columns"),
    ],
)
def test_shape_spec_validation(kw, match):
    with pytest.raises(FormationError, match=match):
        ShapeSpec(**kw)


def test_typed_slots_put_strike_at_rear():
    kinds = ["ew_uav"] * 12 + [STRIKE_KIND] * 4
    off, sk = typed_slots(ShapeSpec("wedge", 60.0, 60.0), kinds)
    rear = [i for i, k in enumerate(sk) if k == STRIKE_KIND]
    assert len(rear) == 4 and 0 not in rear
    others = [i for i in range(16) if i not in rear]
    assert off[rear, 1].min() >= off[others, 1].max()


# ---------------------------------------------------------------- assignment vs brute force


def _brute(pos, kinds, world, sk):
    ids = list(pos)
    best = (math.inf, None)
    for perm in itertools.permutations(range(len(world)), len(ids)):
        ok = all(
            sk[j] is None or (sk[j].startswith("!") and kinds[i] != sk[j][1:]) or sk[j] == kinds[i]
            for i, j in zip(ids, perm)
        )
        if not ok:
            continue
        c = sum(np.linalg.norm(pos[i] - world[j]) for i, j in zip(ids, perm))
        if c < best[0]:
            best = (c, perm)
    return best[0]


@pytest.mark.parametrize("trial", range(12))
def test_assignment_matches_brute_force(trial):
    rng = np.random.default_rng(100 + trial)
    n_slots = int(rng.integers(3, 7))
    n_ac = int(rng.integers(2, n_slots + 1))
    world = rng.uniform(-500, 500, (n_slots, 3))
    ids = [int(i) for i in rng.choice(50, n_ac, replace=False)]
    pos = {i: rng.uniform(-800, 800, 3) for i in ids}
    if trial % 2:  # typed case: some strike UAVs, rear slots reserved
        n_strike = int(rng.integers(1, n_ac))
        kinds = {i: (STRIKE_KIND if k < n_strike else "ew_uav") for k, i in enumerate(ids)}
        sk = [STRIKE_KIND if j < n_strike else "!" + STRIKE_KIND for j in range(n_slots)]
    else:
        kinds = {i: "ew_uav" for i in ids}
        sk = [None] * n_slots
    got = assign_slots(pos, kinds, world, sk)
    assert len(set(got.values())) == n_ac
    cost = sum(np.linalg.norm(pos[i] - world[j]) for i, j in got.items())
    assert cost == pytest.approx(_brute(pos, kinds, world, sk), rel=1e-9)


def test_assignment_rejects_unplaceable_kinds():
    pos = {1: np.zeros(3), 2: np.ones(3)}
    kinds = {1: STRIKE_KIND, 2: STRIKE_KIND}
    with pytest.raises(FormationError, match="cannot be placed"):
        assign_slots(pos, kinds, np.zeros((2, 3)), [STRIKE_KIND, "!" + STRIKE_KIND])
    with pytest.raises(FormationError, match="only 1 slots"):
        assign_slots(pos, kinds, np.zeros((1, 3)), [None])


# ---------------------------------------------------------------- layout and succession


def test_layout_reslots_after_loss_with_least_motion():
    spec = ShapeSpec("wedge", 60.0, 60.0)
    kinds = {i: "ew_uav" for i in range(1, 6)}
    kinds[5] = STRIKE_KIND
    members = [1, 2, 3, 4, 5]
    # Slot the group from scattered positions, then put everybody exactly on its slot.
    rng = np.random.default_rng(5)
    scattered = {m: rng.uniform(-2000, 2000, 3) for m in members}
    first = layout(spec, 1, members, kinds, scattered, math.pi / 2)
    assert first[1].as_array().tolist() == [0.0, 0.0, 0.0]
    assert first[5].d_f_m == max(s.d_f_m for s in first.values())  # striker at the rear
    lead = np.array([0.0, 0.0, 500.0])
    pos = {m: slot_positions(lead, math.pi / 2, first[m].as_array())[0] for m in members}
    # Formed: re-slotting the same group moves nobody.
    again = layout(spec, 1, members, kinds, pos, math.pi / 2)
    assert again == first
    # Member 2 lost: 4 aircraft, the re-slot must not move more than brute force says.
    alive = [1, 3, 4, 5]
    new = layout(spec, 1, alive, kinds, pos, math.pi / 2)
    off4, sk4 = typed_slots(spec, [kinds[m] for m in [1, 3, 4, 5]])
    w4 = slot_positions(pos[1], math.pi / 2, off4)
    moved = sum(
        np.linalg.norm(pos[m] - slot_positions(pos[1], math.pi / 2, new[m].as_array())[0]) for m in alive
    )
    best = _brute({m: pos[m] for m in alive[1:]}, kinds, w4[1:], sk4[1:])
    assert moved == pytest.approx(best, rel=1e-9)
    assert new[5].d_f_m == max(s.d_f_m for s in new.values())  # the striker stays at the rear


def test_choose_leader_nearest_slot_of_same_kind():
    kinds = {2: "ew_uav", 3: "ew_uav", 4: STRIKE_KIND}
    slot_of = {2: np.array([60.0, 60.0, 0.0]), 3: np.array([-60.0, 60.0, 0.0]), 4: np.array([0.0, 20.0, 0.0])}
    assert choose_leader([2, 3, 4], kinds, slot_of, "ew_uav") == 2  # tie -> lowest id
    assert choose_leader([2, 3, 4], kinds, slot_of, None) == 4  # no preference: nearest
    assert choose_leader([4], kinds, slot_of, "ew_uav") == 4  # fallback to any kind
    with pytest.raises(FormationError, match="no surviving"):
        choose_leader([], kinds, slot_of, "ew_uav")


# ---------------------------------------------------------------- separation monitor


def test_separation_monitor_matches_brute_force_min_and_counts():
    rng = np.random.default_rng(7)
    mon = SeparationMonitor(40.0, rearm_margin_m=5.0)
    ids = list(range(1, 33))
    best = math.inf
    pos = rng.uniform(-1500, 1500, (32, 3))
    inside: set = set()
    expected_events = 0
    for t in range(60):
        pos = pos + rng.normal(0, 30, pos.shape)
        mon.update(float(t), ids, pos)
        for i in range(32):
            for j in range(i + 1, 32):
                d = float(np.linalg.norm(pos[i] - pos[j]))
                best = min(best, d)
                pair = (ids[i], ids[j])
                if d < 40.0 and pair not in inside:
                    inside.add(pair)
                    expected_events += 1
                elif d >= 45.0:
                    inside.discard(pair)
    assert mon.min_distance_m == pytest.approx(best)
    assert mon.count == expected_events


def test_separation_edge_triggered_with_rearm():
    mon = SeparationMonitor(50.0, rearm_margin_m=10.0)
    for t, d in enumerate([100, 49, 48, 52, 49, 70, 45, 200]):
        mon.update(float(t), [1, 2], np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0]]))
    assert mon.count == 2  # 49 (enter), 52/49 stay inside the band, 70 re-arms, 45 again
    assert mon.min_distance_m == 45.0
    assert mon.events[1].t_s == 6.0 and mon.events[1].id_a == 1
    s = mon.summary()
    assert s["events"] == 2 and s["min_separation_m"] == 45.0 and s["min_pair"] == [1, 2]
    with pytest.raises(FormationError, match="ids for"):
        mon.update(9.0, [1], np.zeros((2, 3)))


def test_span_turn_bank_keeps_the_widest_slot_in_the_speed_band():
    from uavsim.core.frames import G0_MPS2
    from uavsim.formation.geometry import Slot
    from uavsim.formation.shapes import span_turn_bank_rad

    slots = [Slot(0.0, 0.0, 0.0), Slot(-60.0, 50.0, 0.0), Slot(480.0, 400.0, 0.0)]
    v, lo, hi = 42.0, 32.0, 55.0
    bank = span_turn_bank_rad(slots, v, lo, hi, use=1.0)
    r = v * v / (G0_MPS2 * math.tan(bank))
    # the tighter side binds: the inner slot 480 m in slows to exactly the band's floor
    assert v * (1.0 - 480.0 / r) == pytest.approx(lo)
    assert v * (1.0 + 480.0 / r) < hi
    assert span_turn_bank_rad(slots, v, lo, hi) < bank  # 0.8 of the room by default
    assert span_turn_bank_rad([Slot(0.0, 60.0, 0.0)], v, lo, hi) == pytest.approx(math.pi / 2)
    assert span_turn_bank_rad(slots, 32.0, lo, hi) == 0.0
