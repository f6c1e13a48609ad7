"""Jamming stations and pop-up weapon sites: the geometry against hand-computed cases, and a
station the new envelope reaches moved, its jammer sent to the new one (paper scenario 1:
jammers of R2 orbited a station 3.1 km from the pop-up W2, r_max 3 km, and were shot as they
left)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mission_fakes import FakeMember, kinds, make_ctx, mini_spec

from decision.threats import Radar, ThreatField, WeaponSite
from uavsim.mission.allocator import SatisficingAllocator
from uavsim.mission.flying import TaskFlight
from uavsim.mission.planner import MissionPlanner
from uavsim.mission.stations import clear_stations, cleared_station_m, push_out_m, station_is_clear
from uavsim.mission.tasking import Tasking

W = WeaponSite((15000.0, 2000.0, 0.0), 300.0, 3000.0, 5000.0, 0.2, id="W9")
ORBIT = 800.0


def test_clear_means_orbit_plus_margin_beyond_r_max():
    # clear beyond 3000 + 800 + 500 = 4300 m from the site
    assert station_is_clear(np.array([15000.0, 2000.0 + 4300.1]), [W], ORBIT)
    assert not station_is_clear(np.array([15000.0, 2000.0 + 4299.9]), [W], ORBIT)
    assert station_is_clear(np.array([0.0, 0.0]), [], ORBIT)


def test_station_moves_out_along_the_radar_bearing_to_the_first_clear_step():
    # Radar at the origin, station 15 km east; the site 2 km north of the station. On y = 0 the
    # orbit is clear once (d - 15000)^2 + 2000^2 > 4300^2, i.e. d > 18806.6 m: the first
    # 500 m step beyond is d = 19000 m.
    new = cleared_station_m(np.zeros(3), np.array([15000.0, 0.0, 2500.0]), [W], ORBIT)
    assert new == pytest.approx([19000.0, 0.0], abs=1e-9)
    assert (new - 15000.0 * np.array([1.0, 0.0]))[0] == pytest.approx(4000.0)
    # a station the site does not reach stays where it is
    assert cleared_station_m(np.zeros(3), np.array([-15000.0, 0.0]), [W], ORBIT) is None
    # push_out_m on the ray straight at the site (15133.0 m away): clear beyond 15133.0 + 4300,
    # first reached at d = 19500 m, on the same bearing
    b = math.atan2(2000.0, 15000.0)
    c = push_out_m(np.zeros(2), b, 15000.0, [W], ORBIT)
    assert np.hypot(*c) == pytest.approx(19500.0) and math.atan2(c[1], c[0]) == pytest.approx(b)


def _jammers():
    field = ThreatField(radars=(Radar((0.0, 0.0, 20.0), 20000.0, id="R9"),))
    spec = mini_spec(threats=field, targets=())
    members = [FakeMember(1, [15000.0, 0.0, 2500.0]), FakeMember(2, [-15000.0, 0.0, 2500.0])]
    ctx, log, routes = make_ctx(members, {1: "A", 2: "A"}, spec)
    ctx.field = field
    planner = MissionPlanner(ctx, lambda: None)
    tasking = Tasking(ctx, SatisficingAllocator(ctx, planner, lambda: None), None, TaskFlight(ctx, planner))
    for u, x in ((1, 15000.0), (2, -15000.0)):
        t = ctx.tasks[u]
        t.role, t.radar, t.phase, t.station = "jammer", "R9", "station", np.array([x, 0.0, 2500.0])
    return ctx, log, routes, tasking


def test_pop_up_site_moves_the_stations_it_reaches_and_resends_their_jammers():
    ctx, log, routes, tasking = _jammers()
    ctx.field = ctx.field.with_added(weapons=[W])
    clear_stations(ctx, tasking.remote, "weapon site W9")
    t1, t2 = ctx.tasks[1], ctx.tasks[2]
    assert t1.station == pytest.approx([19000.0, 0.0, 2500.0])  # out along R9's bearing, same height
    assert t1.phase == "ingress" and [u for u, _ in routes] == [1]  # on its way to the new one
    assert t2.station == pytest.approx([-15000.0, 0.0, 2500.0]) and t2.phase == "station"
    moved = [e for e in log if e[1] == "station_moved"]
    assert len(moved) == 1 and "UAV 1" in moved[0][2] and "4000 m" in moved[0][2]
    clear_stations(ctx, tasking.remote, "weapon site W9")  # clear now: nothing more moves
    assert kinds(log).count("station_moved") == 1


def test_a_jammer_still_in_formation_gets_the_new_station_at_the_split_only():
    ctx, log, routes, tasking = _jammers()
    ctx.tasks[1].phase = "formation"
    ctx.field = ctx.field.with_added(weapons=[W])
    clear_stations(ctx, tasking.remote, "weapon site W9")
    assert ctx.tasks[1].station == pytest.approx([19000.0, 0.0, 2500.0])
    assert ctx.tasks[1].phase == "formation" and not routes


def test_a_jammer_moved_off_its_station_jams_on_the_way_one_on_ingress_does_not():
    from test_mission_engagement import RecordingModel

    from uavsim.mission.combat import MissionEngagement

    ctx, _, _, tasking = _jammers()
    ctx.tasks[2].phase = "ingress"  # on its way to its first station: not jamming yet
    ctx.tasks[2].station = np.array([15000.0, -1000.0, 2500.0])  # reached by W9 too
    ctx.field = ctx.field.with_added(weapons=[W])
    clear_stations(ctx, tasking.remote, "weapon site W9")
    assert ctx.tasks[1].phase == ctx.tasks[2].phase == "ingress"
    assert ctx.tasks[1].relocating and not ctx.tasks[2].relocating
    model = RecordingModel()
    MissionEngagement(ctx, model).step(1.0, {u: ctx.member(u).state for u in (1, 2)})
    assert model.steps[-1][1].jamming_on and not model.steps[-1][2].jamming_on
