"""Deconfliction part: the yielder's height / speed against a hand-computed closest approach."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.core.state import UAVState
from uavsim.formation.deconflict import CONFLICT_HORIZON_S, DROP_BACK_MPS, RELEASE_FACTOR, RightOfWay
from uavsim.formation.geometry import FormationParams, GuidanceRoute
from uavsim.formation.group import FormationState, GroupSpec
from uavsim.formation.shapes import ShapeSpec

PARAMS = FormationParams(v_min_mps=30.0, v_max_mps=55.0)


class Guide:
    def __init__(self, modes):
        self.modes = modes

    def mode(self, uid):
        return self.modes[uid]


def _setup(p2, v2, p3, v3):
    group = GroupSpec("g", 1, {1: "ew_uav", 2: "ew_uav", 3: "ew_uav"}, ShapeSpec("wedge", 60.0, 60.0), PARAMS)
    fs = FormationState(group, PARAMS, group.shape, 1, [1, 2, 3], None, "route")
    st = {
        1: UAVState(pos_enu_m=np.array([5000.0, 5000.0, 1000.0]), vel_enu_mps=np.array([40.0, 0.0, 0.0])),
        2: UAVState(pos_enu_m=np.array(p2, float), vel_enu_mps=np.array(v2, float)),
        3: UAVState(pos_enu_m=np.array(p3, float), vel_enu_mps=np.array(v3, float)),
    }
    routes = {
        m: GuidanceRoute(
            st[m].pos_enu_m.copy(),
            st[m].pos_enu_m + [100.0, 0.0, 0.0],
            float(st[m].pos_enu_m[2]),
            45.0,
            "far",
            0.0,
            50.0,
        )
        for m in (2, 3)
    }
    ids = [1, 2, 3]
    pos = np.array([st[m].pos_enu_m for m in ids])
    return fs, st, routes, ids, pos


def test_head_on_far_pair_yields_vertically():
    # Closing head-on at 80 m/s from 2000 m apart: closest approach 0 m at 25 s (< horizon).
    fs, st, routes, ids, pos = _setup([0, 0, 1000], [40, 0, 0], [2000, 0, 1010], [-40, 0, 0])
    assert 2000.0 / 80.0 < CONFLICT_HORIZON_S
    row = RightOfWay(PARAMS, avoid_m=48.0, separation_m=30.0)
    row.apply(fs, Guide({2: "far", 3: "far"}), ids, pos, st, routes, {2: 10.0, 3: 20.0}, 0.0)
    # 3 is less formed (larger error): it climbs to 2's height + the radius, on its side (above).
    assert routes[3].h_cmd_m == pytest.approx(1000.0 + 48.0)
    assert routes[2].h_cmd_m == pytest.approx(1000.0) and fs.log.avoidances == 1
    # No height gap yet (10 m < 24 m): 3 flies straight along the formation's heading.
    np.testing.assert_allclose(routes[3].a_enu_m, [2000.0, 0.0, 1048.0])
    np.testing.assert_allclose(routes[3].b_enu_m, [2100.0, 0.0, 1048.0])


def test_diverging_pair_far_apart_is_left_alone():
    fs, st, routes, ids, pos = _setup([0, 0, 1000], [-40, 0, 0], [2000, 0, 1000], [40, 0, 0])
    before = {m: r.h_cmd_m for m, r in routes.items()}
    RightOfWay(PARAMS, 48.0, 30.0).apply(fs, Guide({2: "far", 3: "far"}), ids, pos, st, routes, {}, 0.0)
    assert {m: r.h_cmd_m for m, r in routes.items()} == before and fs.log.avoidances == 0


def test_hold_back_slows_the_one_behind():
    # 2 behind 3 on the same track, 3 slower: 2 overtakes in 20 s (closing 5 m/s from 100 m).
    fs, st, routes, ids, pos = _setup([0, 0, 1000], [45, 0, 0], [100, 0, 1010], [40, 0, 0])
    RightOfWay(PARAMS, 48.0, 30.0).apply(
        fs, Guide({2: "far", 3: "far"}), ids, pos, st, routes, {}, 0.0, vertical=False
    )
    assert routes[2].v_cmd_mps == pytest.approx(max(PARAMS.v_min_mps, 40.0 - DROP_BACK_MPS))
    assert routes[3].v_cmd_mps == 45.0 and routes[3].h_cmd_m == 1010.0
    assert math.isfinite(routes[2].h_cmd_m) and routes[2].h_cmd_m == 1000.0


def test_hold_back_keeps_a_held_pair_inside_the_release_band():
    row = RightOfWay(PARAMS, 48.0, 30.0)
    guide = Guide({2: "far", 3: "far"})
    held_v = max(PARAMS.v_min_mps, 40.0 - DROP_BACK_MPS)

    def tick(p3, v3, rw=row):
        fs, st, routes, ids, pos = _setup([0, 0, 1000], [45, 0, 0], p3, v3)
        rw.apply(fs, guide, ids, pos, st, routes, {}, 0.0, vertical=False)
        return routes[2].v_cmd_mps

    # Tick 1: closing 5 m/s from 100 m on one track -> predicted conflict, 2 held back.
    assert tick([100, 0, 1010], [40, 0, 0]) == pytest.approx(held_v)
    # Tick 2: 3 now 60 m to the side: closest approach (at 20 s) 60.8 m, outside the 48 m
    # radius but inside the 1.5 x 48 = 72 m release band, and still closing: 2 stays held.
    assert 48.0 < math.hypot(60.0, 10.0) < RELEASE_FACTOR * 48.0
    assert tick([100, 60, 1010], [40, 0, 0]) == pytest.approx(held_v)
    # A RightOfWay with no hold yet leaves that geometry alone.
    assert tick([100, 60, 1010], [40, 0, 0], RightOfWay(PARAMS, 48.0, 30.0)) == 45.0
    # Still closing, but the miss (80.6 m) is outside the band: released, and not re-held.
    assert math.hypot(80.0, 10.0) > RELEASE_FACTOR * 48.0
    assert tick([100, 80, 1010], [40, 0, 0]) == 45.0
    assert tick([100, 60, 1010], [40, 0, 0]) == 45.0
    # Held again from a new conflict, then released as soon as the pair diverges.
    assert tick([100, 0, 1010], [40, 0, 0]) == pytest.approx(held_v)
    assert tick([100, 60, 1010], [50, 0, 0]) == 45.0


def test_layered_join_head_on_pair_moves_apart_in_height():
    # Head-on (80 m/s closing, miss 0 m at 25 s) 10 m apart in height during the layered join:
    # slowing one cannot help, so the lower goes a radius below the upper's height and the
    # upper a radius above the lower's.
    fs, st, routes, ids, pos = _setup([0, 0, 1000], [40, 0, 0], [2000, 0, 1010], [-40, 0, 0])
    RightOfWay(PARAMS, 48.0, 30.0).apply(
        fs, Guide({2: "far", 3: "far"}), ids, pos, st, routes, {}, 0.0, vertical=False
    )
    assert routes[2].h_cmd_m == pytest.approx(1010.0 - 48.0)
    assert routes[3].h_cmd_m == pytest.approx(1000.0 + 48.0)
    assert routes[2].a_enu_m[2] == routes[2].b_enu_m[2] == routes[2].h_cmd_m
    # In trail (same heading) the heights are left to the layers: only the speed is held.
    fs, st, routes, ids, pos = _setup([0, 0, 1000], [45, 0, 0], [100, 0, 1010], [40, 0, 0])
    RightOfWay(PARAMS, 48.0, 30.0).apply(
        fs, Guide({2: "far", 3: "far"}), ids, pos, st, routes, {}, 0.0, vertical=False
    )
    assert routes[2].h_cmd_m == 1000.0 and routes[3].h_cmd_m == 1010.0


MOVING_AIR = FormationParams(v_min_mps=30.0, v_max_mps=55.0, decision_filter_s=8.0)


def _abreast(err_3: float):
    """Near-mode 3 abreast of near-mode 2, 40 m apart (inside the 48 m radius, outside the
    moving-air formed radius 30 + 0.3 (48 - 30) = 35.4 m), closing sideways at 5 m/s."""
    fs, st, routes, ids, pos = _setup([0, 0, 1000], [40, 0, 0], [0, 40, 1000], [40, -5, 0])
    for m in (2, 3):
        routes[m].a_enu_m = st[m].pos_enu_m.copy()
        routes[m].b_enu_m = st[m].pos_enu_m + [100.0, -30.0 if m == 3 else 0.0, 0.0]
    row = RightOfWay(MOVING_AIR, avoid_m=48.0, separation_m=30.0)
    row.apply(fs, Guide({2: "near", 3: "near"}), ids, pos, st, routes, {2: 1.0, 3: err_3}, 0.0)
    return fs, routes


def test_moving_air_swaying_pair_at_40m_is_left_alone():
    # Both within the radius of their slots: gust sway, not a conflict, until 35.4 m.
    fs, routes = _abreast(err_3=10.0)
    assert fs.log.avoidances == 0 and routes[3].h_cmd_m == 1000.0


def test_moving_air_member_moving_to_a_new_slot_keeps_the_full_radius_and_stops_closing():
    # 3 is 120 m from its new slot (a shape change): the full 48 m radius applies, it yields
    # (3 is less formed) and, with no height gap yet, stops closing sideways as in still air.
    fs, routes = _abreast(err_3=120.0)
    assert fs.log.avoidances == 1
    assert routes[3].h_cmd_m == pytest.approx(1000.0 + 48.0)
    np.testing.assert_allclose(routes[3].a_enu_m, [0.0, 40.0, 1048.0])
    np.testing.assert_allclose(routes[3].b_enu_m, [100.0, 40.0, 1048.0])


def test_moving_air_yielder_stays_on_its_side_of_the_others_height_and_command():
    # 3 (less formed) is below 2; 2 climbs to a transit height 240 m up, 3 descends to one
    # 280 m down. Still air sends 3 to 2's command - 48 m = 1192 m, across 2's height; in
    # moving air 3 keeps its own, lower command.
    fs, st, routes, ids, pos = _setup([0, 0, 1014], [40, 0, 0], [500, 0, 996], [-40, 0, 0])
    routes[2].h_cmd_m, routes[3].h_cmd_m = 1240.0, 720.0
    RightOfWay(MOVING_AIR, 48.0, 30.0).apply(
        fs, Guide({2: "far", 3: "far"}), ids, pos, st, routes, {2: 370.0, 3: 373.0}, 0.0
    )
    assert fs.log.avoidances == 1 and routes[3].h_cmd_m == 720.0
    # without a command of its own below, it goes 48 m below the lower of the two heights
    fs, st, routes, ids, pos = _setup([0, 0, 1014], [40, 0, 0], [500, 0, 996], [-40, 0, 0])
    routes[2].h_cmd_m, routes[3].h_cmd_m = 1240.0, 1000.0
    RightOfWay(MOVING_AIR, 48.0, 30.0).apply(
        fs, Guide({2: "far", 3: "far"}), ids, pos, st, routes, {2: 370.0, 3: 373.0}, 0.0
    )
    assert routes[3].h_cmd_m == pytest.approx(1014.0 - 48.0)
    # still air keeps its rule (bit-identical runs)
    fs, st, routes, ids, pos = _setup([0, 0, 1014], [40, 0, 0], [500, 0, 996], [-40, 0, 0])
    routes[2].h_cmd_m, routes[3].h_cmd_m = 1240.0, 720.0
    RightOfWay(PARAMS, 48.0, 30.0).apply(
        fs, Guide({2: "far", 3: "far"}), ids, pos, st, routes, {2: 370.0, 3: 373.0}, 0.0
    )
    assert routes[3].h_cmd_m == pytest.approx(1192.0)
