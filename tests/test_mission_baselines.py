"""Baseline parts (issue 15 item 6) without JSBSim: nearest against brute force, greedy
against decision's greedy solver, no-coordination speeds, and the spec keys' validation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from mission_fakes import FakeMember, make_ctx, mini_spec

from decision.threats import ThreatField
from uavsim.core.scenario import ScenarioError, parse_scenario, read_toml
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.baselines import GreedyAllocator, NearestAllocator, NoCoordination, mission_parts
from uavsim.mission.planner import MissionPlanner
from uavsim.mission.spec import TargetSpec, parse_mission


def _ctx(positions, targets, cls):
    spec = mini_spec(
        threats=ThreatField(), targets=tuple(TargetSpec(t, np.array(p, float), v, 1) for t, p, v in targets)
    )
    members = [FakeMember(k + 1, p) for k, p in enumerate(positions)]
    ctx, log, _ = make_ctx(members, {m.id: "B" for m in members}, spec)
    planner = MissionPlanner(ctx, lambda: None)
    return ctx, cls(ctx, planner, lambda: None)


def test_nearest_matches_the_brute_force_greedy_by_distance():
    """Two strikers, three targets of very different value: nearest ignores value. Brute
    force: the globally shortest pair first, then the shortest left for the other UAV."""
    pos = [[0.0, 0.0, 2000.0], [0.0, 6000.0, 2000.0]]
    tg = [
        ("T1", [4000.0, 0.0, 0.0], 1.0),
        ("T2", [4000.0, 6500.0, 0.0], 1.0),
        ("T3", [9000.0, 3000.0, 0.0], 50.0),
    ]
    ctx, a = _ctx(pos, tg, NearestAllocator)
    out = a.allocate_strikers([(u, ctx.member(u).state.pos_enu_m, 0.0) for u in (1, 2)], reason="t")
    d = {
        (u, t): float(np.hypot(*(np.array(pos[u - 1][:2]) - np.array(p[:2]))))
        for u in (1, 2)
        for t, p, _ in tg
    }
    best = min(
        (dict(zip((1, 2), pair)) for pair in itertools.permutations(["T1", "T2", "T3"], 2)),
        key=lambda m: (min(d[u, t] for u, t in m.items()), sum(d[u, t] for u, t in m.items())),
    )
    assert out == best == {1: "T1", 2: "T2"}
    assert a.info["method"] == "nearest"


def test_greedy_uses_decisions_greedy_solver_on_the_same_sets():
    pos = [[0.0, 0.0, 2000.0], [0.0, 3000.0, 2000.0]]
    tg = [("T1", [4000.0, 0.0, 0.0], 1.0), ("T2", [4000.0, 3000.0, 0.0], 1.0)]
    ctx, a = _ctx(pos, tg, GreedyAllocator)
    out = a.allocate_strikers([(u, ctx.member(u).state.pos_enu_m, 0.0) for u in (1, 2)], reason="t")
    assert a.info["method"] == "greedy" and out == {1: "T1", 2: "T2"}
    assert a.info["objective"] <= a.info["milp_objective"] + 1e-12  # the MILP optimum bounds it


def test_no_coordination_flies_at_transit_speed_without_t_a():
    ctx, _ = _ctx([[0.0, 0.0, 2000.0]], [("T1", [4000.0, 0.0, 0.0], 1.0)], NearestAllocator)
    task = ctx.tasks[1]
    task.role, task.target, task.phase = "striker", "T1", "hold"
    task.tracker = RouteTracker(
        ctx.member(1).autopilot, np.array([[0, 0, 2000.0], [4000.0, 0, 2000.0]]), 30.0
    )
    ctx.targets["T1"].assigned.append(1)
    NoCoordination(ctx, lambda u, w: None).coordinate("T1")
    assert task.phase == "ingress" and task.t_a is None and ctx.targets["T1"].t_a is None
    assert task.tracker.speed_override_mps == ctx.spec.transit_speed_mps


def test_spec_keys_validated_and_default_parts_are_the_papers(tmp_path):
    from conftest import SCENARIOS

    raw = read_toml(SCENARIOS / "mini_raid.toml")
    spec = parse_mission(parse_scenario(raw, tmp_path / "a.toml"))
    assert (spec.allocator, spec.coordination, spec.munitions, spec.reattack) == (
        "satisficing",
        "eta",
        1,
        False,
    )
    parts = mission_parts(spec)
    assert (
        parts.allocator.__name__ == "SatisficingAllocator"
        and parts.arrival.__name__ == "EtaArrivalCoordinator"
    )
    for key, value, msg in (
        ("allocator", "random", "mission.allocator"),
        ("coordination", "late", "mission.coordination"),
        ("munitions", 0, "mission.munitions"),
        ("bda_delay_s", -1.0, "mission.bda_delay_s"),
    ):
        bad = read_toml(SCENARIOS / "mini_raid.toml")
        bad["mission"][key] = value
        with pytest.raises(ScenarioError, match=msg) as e:
            parse_mission(parse_scenario(bad, tmp_path / "b.toml"))
        assert "\n" not in str(e.value)


def test_no_coordination_numbers_each_strike_so_a_spare_is_not_a_late_arrival():
    """Without a number every striker of a target fell in one group, and a spare sent
    after a miss counted 351 s after the first release as the first strike's spread."""
    from uavsim.mission.report import coordinated_spread

    ctx, _ = _ctx(
        [[0.0, 0.0, 2000.0], [0.0, 500.0, 2000.0]], [("T1", [4000.0, 0.0, 0.0], 1.0)], NearestAllocator
    )
    for u in (1, 2):
        task = ctx.tasks[u]
        task.role, task.target, task.phase = "striker", "T1", "hold"
        task.tracker = RouteTracker(
            ctx.member(u).autopilot, np.array([[0, 0, 2000.0], [4000.0, 0, 2000.0]]), 30.0
        )
    tgt = ctx.targets["T1"]
    tgt.assigned.append(1)
    nc = NoCoordination(ctx, lambda u, w: None)
    nc.coordinate("T1")
    assert ctx.tasks[1].coordination == 1
    tgt.arrivals[1], tgt.arrival_coordination[1] = 1302.1, 1  # it flew, released and missed
    ctx.tasks[1].released = True
    tgt.assigned.append(2)  # the spare
    nc.coordinate("T1")
    assert ctx.tasks[2].coordination == 2 and ctx.tasks[1].coordination == 1
    tgt.arrivals[2], tgt.arrival_coordination[2] = 1653.55, 2
    assert coordinated_spread(tgt.arrivals, tgt.arrival_coordination) is None
