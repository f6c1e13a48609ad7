"""Formation flight on the JSBSim airframes (issue #4 "must hold" claims).

Each case is short (a few hundred sim seconds, few aircraft where the claim allows). The
slot error is the 3-D distance between a wingman and its eq. 9 slot; figures come from
:func:`uavsim.formation.controller.formation_summary`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from formation_jsb import formed_starts, make_rig, scattered_starts

from uavsim.formation.controller import AssemblySpec, ShapeChange, formation_summary
from uavsim.formation.geometry import FormationParams, slot_position
from uavsim.formation.shapes import ShapeSpec

V = 45.0  # leader speed: mid-band, leaves wingmen +-10 m/s of authority
SHAPE = ShapeSpec("wedge", 60.0, 60.0)


def _errors(rig) -> dict[int, float]:
    st = rig.states()
    lead = st[rig.ctl.leader]
    return {
        m: float(
            np.linalg.norm(st[m].pos_enu_m - slot_position(lead.pos_enu_m, lead.course_rad, rig.ctl.slots[m]))
        )
        for m in rig.ctl.alive
        if m != rig.ctl.leader
    }


def test_formed_straight_and_30deg_bank_turns():
    """3-ship wedge, 60 m: RMS slot error <= 5 m straight, <= 15 m in 30-deg-bank turns."""
    kinds = {1: "ew_uav", 2: "ew_uav", 3: "strike_uav"}
    starts = formed_starts(SHAPE, kinds, 0.0, V)
    leg = 4000.0
    route = np.array(
        [[0, 0, 1000], [leg, 0, 1000], [leg, leg, 1000], [2 * leg, leg, 1000], [2 * leg, -leg, 1000.0]]
    )
    rig = make_rig(starts, route, V, SHAPE, leader_turn_bank_deg=30.0)
    banks = []
    rig.fly(300.0, on_tick=lambda r: banks.append(abs(r.afs[1].state().roll_rad)))
    s = formation_summary(rig.ctl.log, rig.ctl.monitor)
    assert rig.crashed() == []
    # The leader really flew ~30-deg-bank turns (two of them: left, then right).
    assert math.degrees(np.percentile(banks, 99)) == pytest.approx(30.0, abs=4.0)
    assert s["samples_turns"] > 0 and s["samples_straight"] > 0
    assert s["rms_slot_error_m"] <= 5.0
    assert s["rms_slot_error_turns_m"] <= 15.0
    assert s["min_separation_m"] >= 0.5 * SHAPE.nominal_spacing_m


def _assembly_case(n: int, seed: int, t_max: float = 600.0, watch: list | None = None):
    kinds = {i: ("ew_uav" if i <= max(1, (3 * n) // 4) else "strike_uav") for i in range(1, n + 1)}
    rng = np.random.default_rng(seed)
    starts = scattered_starts(kinds, rng, radius_m=2500.0, speed=42.0)
    # Scattered: up to 5 km apart, all headings, 800-1200 m.
    pts = np.array([s[1] for s in starts.values()])
    assert np.max(np.linalg.norm(pts[:, None, :2] - pts[None, :, :2], axis=2)) <= 5000.0
    route = np.array([[0, 0, 1000.0], [0, 20000, 1000.0]])
    asm = AssemblySpec(np.array([0.0, 0.0, 1000.0]), radius_m=1500.0, speed_mps=42.0)
    box = ShapeSpec("box", 60.0, 60.0)
    rig = make_rig(starts, route, 42.0, box, assembly=asm)

    def stop(r):
        if watch is not None:
            watch.append(_min_pairwise(r))
        if r.ctl.log.route_start_s is not None and r.t_s > r.ctl.log.route_start_s + 30.0:
            raise StopIteration

    try:
        rig.fly(t_max + 250.0, on_tick=stop)  # + up to one orbit to roll out at the route heading
    except StopIteration:
        pass
    return rig, box, formation_summary(rig.ctl.log, rig.ctl.monitor)


def test_assembly_4_scattered_then_route():
    """Cheap case of the assembly mechanism: 4 aircraft, scattered, rendezvous and form."""
    rig, box, s = _assembly_case(4, seed=3)
    assert rig.crashed() == []
    assert s["assembly_time_s"] is not None and s["assembly_time_s"] <= 600.0
    assert s["route_start_s"] is not None and rig.ctl.phase == "route"
    assert s["min_separation_m"] >= 0.5 * box.nominal_spacing_m
    assert max(_errors(rig).values()) < 15.0


def test_assembly_16_scattered_within_600s():
    """The claim: 16 aircraft (12 ew_uav + 4 strike_uav) scattered within 5 km assemble in 600 s."""
    rig, box, s = _assembly_case(16, seed=0)
    assert rig.crashed() == []
    assert s["assembly_time_s"] is not None and s["assembly_time_s"] <= 600.0
    assert s["min_separation_m"] >= 0.5 * box.nominal_spacing_m
    # Strikers in the rearmost row.
    ctl = rig.ctl
    rear = max(sl.d_f_m for sl in ctl.slots.values())
    assert all(ctl.slots[m].d_f_m == rear for m in ctl.alive if ctl.group.kinds[m] == "strike_uav")


def test_shape_change_completes_within_120s():
    kinds = {1: "ew_uav", 2: "ew_uav", 3: "ew_uav", 4: "strike_uav"}
    starts = formed_starts(SHAPE, kinds, 0.0, V)
    route = np.array([[0, 0, 1000.0], [30000, 0, 1000.0]])
    change = ShapeChange(60.0, ShapeSpec("echelon", 60.0, 60.0, side="left"))
    rig = make_rig(starts, route, V, SHAPE, changes=(change,))
    rig.fly(200.0)
    s = formation_summary(rig.ctl.log, rig.ctl.monitor)
    (rec,) = s["reconfigs"]
    assert rec["kind"] == "shape_change" and rec["duration_s"] is not None and rec["duration_s"] <= 120.0
    assert all(sl.d_w_m <= 0.0 for sl in rig.ctl.slots.values())  # left echelon
    assert max(_errors(rig).values()) < 10.0
    assert s["min_separation_m"] >= 0.5 * SHAPE.nominal_spacing_m
    assert rig.crashed() == []


def test_member_then_leader_lost_reform_and_route_flown():
    kinds = {1: "ew_uav", 2: "ew_uav", 3: "ew_uav", 4: "ew_uav", 5: "strike_uav"}
    starts = formed_starts(SHAPE, kinds, 0.0, V)
    route = np.array([[0, 0, 1000.0], [9000, 0, 1000.0], [9000, 9000, 1000.0]])
    rig = make_rig(starts, route, V, SHAPE, losses=((40.0, 3), (120.0, 1)))
    rig.fly(330.0)
    assert rig.afs[3].status == "lost" and rig.afs[1].status == "lost"
    ctl = rig.ctl
    s = formation_summary(ctl.log, ctl.monitor)
    assert [r["kind"] for r in s["reconfigs"]] == ["member_lost", "leader_lost"]
    assert all(r["duration_s"] is not None for r in s["reconfigs"])
    assert ctl.leader != 1 and ctl.group.kinds[ctl.leader] == "ew_uav"
    assert set(ctl.slots) == {2, 4, 5}
    assert max(_errors(rig).values()) < 10.0
    # The route is still flown: the new leader turned the corner and is on the last leg.
    lead = rig.afs[ctl.leader].state()
    assert lead.pos_enu_m[1] > 3000.0 and abs(lead.pos_enu_m[0] - 9000.0) < 30.0
    assert s["min_separation_m"] >= 0.5 * SHAPE.nominal_spacing_m
    assert rig.crashed() == []


def test_relay_no_chattering_at_threshold():
    """A wingman held at the near threshold (it cannot out-run its slot) switches once."""
    near, far = 60.0, 150.0
    column = ShapeSpec("column", 60.0, 60.0)
    # Start exactly the threshold behind the slot, with no speed authority to close it.
    starts = {1: ("ew_uav", (0.0, 0.0, 1000.0), 0.0, V), 2: ("ew_uav", (-60.0 - near, 0.0, 1000.0), 0.0, V)}
    params = FormationParams(near_enter_m=near, far_enter_m=far, v_min_mps=32.0, v_max_mps=V)
    rig = make_rig(starts, np.array([[0, 0, 1000.0], [30000, 0, 1000.0]]), V, column, params=params)
    errs = []
    rig.fly(200.0, on_tick=lambda r: errs.append(r.ctl.last_routes[2].error_m))
    errs = np.array(errs)
    # It really sat at the threshold: crossing it back and forth, all inside the band.
    assert np.count_nonzero(np.diff((errs < near).astype(int)) != 0) >= 1
    assert np.all(np.abs(errs[100:] - near) < 0.5 * (far - near))
    assert rig.ctl.log.switches[2] <= 1


def _min_pairwise(rig) -> float:
    """Independent of the separation monitor: brute-force min 3-D distance of one tick."""
    pts = np.array([af.state().pos_enu_m for af in rig.afs.values() if af.status == "ok"])
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    return float(d[np.triu_indices(len(pts), 1)].min())


def _assembly_separation_case(seed: int) -> None:
    """16 scattered (12 ew_uav + 4 strike_uav): separation >= threshold throughout, assembled <= 600 s."""
    seen: list[float] = []
    rig, box, s = _assembly_case(16, seed=seed, watch=seen)
    thr = 0.5 * box.nominal_spacing_m
    assert rig.ctl.monitor.threshold_m == thr
    assert rig.crashed() == []
    assert s["assembly_time_s"] is not None and s["assembly_time_s"] <= 600.0
    assert s["separation_events"] == 0
    assert s["min_separation_m"] >= thr
    # A brute-force pass over every tick's states, independent of the monitor.
    assert min(seen) >= thr
    assert s["min_separation_m"] == pytest.approx(min(seen), abs=0.5)
    assert rig.ctl.log.avoidances > 0  # the layered join really acted


# Seeds 4, 5 and 7 broke separation with the look-ahead deconfliction alone; 2 with an
# earlier layered variant (a tall packed stack climbing together); 7 again with the
# scheduled gains (a speed hold let go while the prediction flickered). 7 stays in the quick
# set (with seed 0 in test_assembly_16_scattered_within_600s); 2, 4, 5 and the rest run with
# the slow set, which keeps the whole quick suite inside its 10 minutes.
@pytest.mark.parametrize("seed", [7])
def test_assembly_16_scattered_separation(seed):
    _assembly_separation_case(seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 15])
def test_assembly_16_scattered_separation_more_seeds(seed):
    _assembly_separation_case(seed)
