"""Assembly part: the assembled test with its hold, the orbit until roll-out, the orbit note."""

from __future__ import annotations

import math

import numpy as np

from uavsim.core.state import Commands, UAVState
from uavsim.formation.assembly import OrbitAssembly
from uavsim.formation.geometry import FormationParams
from uavsim.formation.group import AssemblySpec, FormationState, GroupSpec
from uavsim.formation.shapes import ShapeSpec

PARAMS = FormationParams(v_min_mps=30.0, v_max_mps=55.0)


class AP:
    def __init__(self):
        self.orbits = 0

    def track_orbit(self, state, center, radius, ccw, h, v, dt):
        self.orbits += 1
        return Commands()


class Tracker:
    def __init__(self):
        self.updates = 0
        self.waypoints = np.array([[0.0, 0.0, 1000.0], [0.0, 20000.0, 1000.0]])

    def update(self, state, dt):
        self.updates += 1
        return Commands()


def _fs(asm, shape=None, n=3):
    shape = shape or ShapeSpec("wedge", 60.0, 60.0)
    group = GroupSpec("g", 1, {m: "ew_uav" for m in range(1, n + 1)}, shape, PARAMS, asm)
    return FormationState(group, PARAMS, shape, 1, group.members, Tracker(), "assembling")


def test_assembled_after_hold_then_rolls_out_when_heading_fits():
    asm = AssemblySpec(np.array([0.0, 0.0, 1000.0]), radius_m=1500.0, formed_tol_m=15.0, hold_s=5.0)
    fs = _fs(asm)
    ap = AP()
    part = OrbitAssembly({1: ap}, None, lambda tr: tr.waypoints[1])
    for t, worst in [(0.0, 30.0), (1.0, 10.0), (3.0, 40.0), (4.0, 10.0), (8.0, 10.0)]:
        part.record(fs, t, worst)
    assert fs.log.assembly_time_s is None  # formed since 4 s, held only 4 s
    part.record(fs, 9.0, 10.0)
    assert fs.log.assembly_time_s == 4.0
    east = UAVState(pos_enu_m=np.array([1500.0, 0.0, 1000.0]), course_rad=0.0)  # waypoint due north
    part.leader_command(fs, 10.0, east, 0.1)
    assert ap.orbits == 1 and fs.phase == "assembling"
    north = UAVState(pos_enu_m=np.array([1500.0, 0.0, 1000.0]), course_rad=math.radians(95.0))
    part.leader_command(fs, 11.0, north, 0.1)
    assert fs.phase == "route" and fs.log.route_start_s == 11.0 and fs.tracker.updates == 1


def test_timeout_leaves_the_orbit_and_orbit_note():
    asm = AssemblySpec(np.array([0.0, 0.0, 1000.0]), radius_m=300.0, speed_mps=40.0, timeout_s=50.0)
    fs = _fs(asm, ShapeSpec("line_abreast", 200.0, 60.0), n=5)
    # Outer slots 400 m from the leader on a 300 m circle: 40 * 700 / 300 = 93 m/s > 55 m/s.
    note = OrbitAssembly.orbit_note(fs)
    assert note is not None and "infeasible" in note
    part = OrbitAssembly({1: AP()}, None, None)
    part.leader_command(fs, 49.0, UAVState(), 0.1)
    assert fs.phase == "assembling"
    part.leader_command(fs, 50.0, UAVState(), 0.1)
    assert fs.phase == "route"
    assert OrbitAssembly.orbit_note(_fs(AssemblySpec(np.zeros(3), radius_m=5000.0))) is None


def test_moving_air_guidance_rolls_out_closer_to_the_route():
    """The 10 deg exit tolerance, and 2 deg with the moving-air guidance (a 10 deg roll-out
    kink at 50 m/s over the ground threw the rear row of formation_demo into its neighbours)."""
    import dataclasses

    from uavsim.formation.assembly import MOVING_AIR_EXIT_TOL_RAD

    asm = AssemblySpec(np.array([0.0, 0.0, 1000.0]), radius_m=1500.0)
    off_deg = 5.0  # course 5 deg short of the bearing to the waypoint (due north)
    for tau, rolls_out in ((0.0, True), (2.0, False)):
        fs = _fs(asm)
        fs.params = dataclasses.replace(PARAMS, ground_speed_tau_s=tau)
        fs.log.assembly_time_s = 0.0
        part = OrbitAssembly({1: AP()}, None, lambda tr: tr.waypoints[1])
        lead = UAVState(pos_enu_m=np.array([0.0, 0.0, 1000.0]), course_rad=math.radians(90.0 - off_deg))
        part.leader_command(fs, 1.0, lead, 0.1)
        assert (fs.phase == "route") is rolls_out
    fs = _fs(asm)
    fs.params = dataclasses.replace(PARAMS, ground_speed_tau_s=2.0)
    fs.log.assembly_time_s = 0.0
    part = OrbitAssembly({1: AP()}, None, lambda tr: tr.waypoints[1])
    inside = math.radians(90.0) - 0.9 * MOVING_AIR_EXIT_TOL_RAD
    part.leader_command(fs, 1.0, UAVState(pos_enu_m=np.array([0.0, 0.0, 1000.0]), course_rad=inside), 0.1)
    assert fs.phase == "route"
