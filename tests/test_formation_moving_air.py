"""Formation decisions in moving air: the speed of eq. 10 as a ground speed, low-passed
decision errors, sticky capture of the layered join; all off (bit-identical) in still air."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from uavsim.core.scenario import load_scenario
from uavsim.core.state import UAVState
from uavsim.formation.geometry import FormationParams, GuidanceRoute, Slot
from uavsim.formation.group import FormationState, GroupSpec
from uavsim.formation.join import LayeredJoin
from uavsim.formation.shapes import ShapeSpec
from uavsim.formation.spec import (
    MOVING_AIR_DECISION_FILTER_S,
    MOVING_AIR_GROUND_SPEED_TAU_S,
    parse_formations,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("env", [False, True])
def test_moving_air_filters_are_opt_in(env):
    # Off by default, also with an [environment]: in light turbulence with 10 m/s wind they do
    # not yet give an assembled formation, and they cost separation (README).
    ov = {"environment.turbulence": "light"} if env else {}
    (g,) = parse_formations(load_scenario(ROOT / "scenarios" / "formation_demo.toml", overrides=ov))
    assert g.params.ground_speed_tau_s == 0.0 and g.params.decision_filter_s == 0.0
    assert MOVING_AIR_GROUND_SPEED_TAU_S > 0.0 and MOVING_AIR_DECISION_FILTER_S > 0.0


def _fs(params: FormationParams) -> FormationState:
    group = GroupSpec("g", 1, {m: "ew_uav" for m in (1, 2, 3)}, ShapeSpec("line_abreast", 80.0, 60.0), params)
    return FormationState(group, params, group.shape, 1, group.members, None, "route")


def _route(h: float) -> GuidanceRoute:
    return GuidanceRoute(np.array([0.0, 0.0, h]), np.array([100.0, 0.0, h]), h, 40.0, "near", 1.0, 0.0)


def _capture_after_swing(filter_s: float) -> bool:
    """Captured flag of wingman 2 after 10 s on its slot and a 2 s swing to 1.5 capture radii."""
    fs = _fs(FormationParams())
    fs.slots.update({1: Slot(0, 0, 0), 2: Slot(80, 0, 0), 3: Slot(-80, 0, 0)})
    slot_world = np.array([[0.0, -80.0, 1000.0], [0.0, 80.0, 1000.0]])
    j = LayeredJoin(30.0, enabled=True, filter_s=filter_s)
    states = {
        1: UAVState(pos_enu_m=np.array([0.0, 0.0, 1000.0])),
        2: UAVState(pos_enu_m=np.array([0.0, -80.0, 1000.0])),
        3: UAVState(pos_enu_m=np.array([0.0, 80.0, 1000.0])),
    }
    j.on_relayout(fs, states)
    for k in range(240):
        err = 0.0 if k < 200 else 1.5 * j.capture_m
        states[2] = UAVState(pos_enu_m=np.array([err, -80.0, 1000.0]))
        routes = {2: _route(1000.0), 3: _route(1000.0)}
        if filter_s > 0.0:
            j.apply(fs, [2, 3], states, routes, slot_world, dt_s=0.05)
        else:
            j.apply(fs, [2, 3], states, routes, slot_world)
        if k == 199:
            assert j._captured[2]
    return j._captured[2]


def test_capture_survives_a_gust_swing_with_the_filter_and_not_without():
    assert _capture_after_swing(0.0) is False  # still air: released at once (unchanged)
    assert _capture_after_swing(8.0) is True


def test_airspeed_command_adds_the_low_passed_wind_along_track():
    from uavsim.formation.controller import FormationController

    ctl = FormationController.__new__(FormationController)
    ctl._air_minus_ground = {}
    ctl.fs = _fs(FormationParams(v_min_mps=28.0, v_max_mps=60.0))
    tail = UAVState(airspeed_mps=40.0, groundspeed_mps=50.0)  # 10 m/s tailwind
    # First call: the measured difference as it is; a ground speed of 45 asks for 35 airspeed.
    assert ctl._airspeed_command(2, tail, 45.0, 2.0, 0.05) == pytest.approx(35.0)
    # A one-tick gust of +5 m/s ground speed moves the command by only dt / (tau + dt) of it.
    gust = dataclasses.replace(tail, groundspeed_mps=55.0)
    assert ctl._airspeed_command(2, gust, 45.0, 2.0, 0.05) == pytest.approx(35.0 - 5.0 * 0.05 / 2.05)
    # Saturated to the envelope (an airspeed).
    assert ctl._airspeed_command(3, tail, 30.0, 2.0, 0.05) == 28.0
