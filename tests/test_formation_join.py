"""Layered-join part: sides balanced by height rank, capture radius, climb limits, activity."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uavsim.core.state import UAVState
from uavsim.formation.geometry import FormationParams, Slot
from uavsim.formation.group import FormationState, GroupSpec
from uavsim.formation.join import LayeredJoin
from uavsim.formation.shapes import ShapeSpec

PARAMS = FormationParams(v_min_mps=30.0, v_max_mps=55.0)


@dataclasses.dataclass(frozen=True)
class Gains:
    climb_rate_max_mps: float = 2.0

    def validate(self) -> None:
        pass


class AP:
    def __init__(self) -> None:
        self.gains = Gains()


def _fs(n: int) -> FormationState:
    group = GroupSpec(
        "g", 1, {m: "ew_uav" for m in range(1, n + 1)}, ShapeSpec("line_abreast", 80.0, 60.0), PARAMS
    )
    return FormationState(group, PARAMS, group.shape, 1, group.members, None, "route")


def test_sides_by_height_rank_and_capture_radius():
    fs = _fs(5)
    fs.slots.update(
        {1: Slot(0, 0, 0), 2: Slot(80, 0, 0), 3: Slot(-80, 0, 0), 4: Slot(160, 0, 0), 5: Slot(-160, 0, 0)}
    )
    heights = {1: 1000.0, 2: 900.0, 3: 1300.0, 4: 1100.0, 5: 800.0}
    states = {m: UAVState(pos_enu_m=np.array([0.0, 0.0, h])) for m, h in heights.items()}
    j = LayeredJoin(30.0, enabled=True)
    j.on_relayout(fs, states)
    # Wingmen by height: 5 (800), 2 (900), 4 (1100), 3 (1300): lower half below, upper above.
    assert j.side == {5: -1.0, 2: -1.0, 4: 1.0, 3: 1.0}
    assert j.layer_m == 60.0 and j.capture_m == pytest.approx(0.5 * (80.0 - 30.0))
    # A side once fixed stays: re-slotting with swapped heights does not move it.
    states[5] = UAVState(pos_enu_m=np.array([0.0, 0.0, 2000.0]))
    j.on_relayout(fs, states)
    assert j.side[5] == -1.0


def test_climb_limits_raised_while_joining_then_restored():
    fs = _fs(3)
    aps = {m: AP() for m in (1, 2, 3)}
    j = LayeredJoin(30.0, enabled=True)
    assert j.active(fs)
    j.raise_climb_limits(fs, aps, 5.0)
    assert aps[1].gains.climb_rate_max_mps == 2.0  # not the leader
    assert aps[2].gains.climb_rate_max_mps == 5.0 and aps[3].gains.climb_rate_max_mps == 5.0
    j.promote(3)
    assert aps[3].gains.climb_rate_max_mps == 2.0
    fs.log.assembly_time_s = 12.0
    assert not j.active(fs)
    j.end()
    assert aps[2].gains.climb_rate_max_mps == 2.0
    assert not LayeredJoin(30.0, enabled=False).active(_fs(3))


def test_moving_air_guidance_keeps_the_route_climb_limit_while_joining():
    fs = _fs(3)
    fs.params = dataclasses.replace(PARAMS, ground_speed_tau_s=2.0)
    aps = {m: AP() for m in (1, 2, 3)}
    LayeredJoin(30.0, enabled=True).raise_climb_limits(fs, aps, 5.0)
    assert all(aps[m].gains.climb_rate_max_mps == 2.0 for m in (1, 2, 3))
