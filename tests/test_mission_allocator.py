"""SatisficingAllocator without JSBSim: answers against brute force on small symmetric
cases, the split re-match against the least-total-distance permutation, stations outside
the weapon envelopes."""

from __future__ import annotations

import itertools

import numpy as np
from mission_fakes import FakeMember, kinds, make_ctx, mini_spec

from decision.threats import ThreatField
from uavsim.mission.allocator import SatisficingAllocator
from uavsim.mission.planner import MissionPlanner
from uavsim.mission.spec import TargetSpec


def _ctx(positions, targets, classes=None, threats=None):
    spec = mini_spec(
        threats=threats if threats is not None else ThreatField(),
        targets=tuple(TargetSpec(t, np.array(p, float), v, 1) for t, p, v in targets),
    )
    members = [FakeMember(k + 1, p) for k, p in enumerate(positions)]
    classes = classes or {m.id: "B" for m in members}
    ctx, log, _ = make_ctx(members, classes, spec)
    planner = MissionPlanner(ctx, lambda: None)
    return ctx, log, SatisficingAllocator(ctx, planner, lambda: None)


def test_each_striker_gets_the_target_in_front_of_it():
    """Two strikers 20 km apart, each with a target 5 km ahead: the only sensible answer
    (the brute-force least total distance) is each to its own."""
    pos = [[0.0, 0.0, 2000.0], [0.0, 20_000.0, 2000.0]]
    tg = [("T1", [5000.0, 0.0, 0.0], 1.0), ("T2", [5000.0, 20_000.0, 0.0], 1.0)]
    ctx, log, a = _ctx(pos, tg)
    out = a.allocate_strikers([(u, ctx.member(u).state.pos_enu_m, 0.0) for u in (1, 2)], reason="test")
    perms = list(itertools.permutations(["T1", "T2"]))
    dist = {
        p: sum(
            np.hypot(*(np.array(pos[i][:2]) - np.array(dict((t, q) for t, q, _ in tg)[p[i]][:2])))
            for i in range(2)
        )
        for p in perms
    }
    best = min(dist, key=dist.get)
    assert out == {1: best[0], 2: best[1]}
    assert a.info["objective"] == a.info["milp_objective"]  # checked against the MILP reference
    assert ctx.targets["T1"].assigned == [1] and ctx.tasks[1].role == "striker"
    assert kinds(log) == ["allocation"]


def test_more_strikers_than_demand_leaves_a_reserve():
    pos = [[0.0, 0.0, 2000.0], [0.0, 500.0, 2000.0]]
    ctx, log, a = _ctx(pos, [("T1", [5000.0, 0.0, 0.0], 1.0)])
    out = a.allocate_strikers([(u, ctx.member(u).state.pos_enu_m, 0.0) for u in (1, 2)], reason="test")
    assert len(out) == 1
    reserve = ({1, 2} - set(out)).pop()
    assert ctx.tasks[reserve].role == "reserve" and "reserve" in kinds(log)


def test_destroyed_target_is_not_offered():
    pos = [[0.0, 0.0, 2000.0]]
    ctx, _, a = _ctx(pos, [("T1", [5000.0, 0.0, 0.0], 3.0), ("T2", [6000.0, 0.0, 0.0], 1.0)])
    ctx.targets["T1"].destroyed_t = 10.0
    assert a.allocate_strikers([(1, ctx.member(1).state.pos_enu_m, 0.0)], reason="t") == {1: "T2"}


def test_an_empty_target_list_offers_nothing():
    """``targets=[]`` means no target (not "every target"): nothing is assigned."""
    pos = [[0.0, 0.0, 2000.0]]
    ctx, _, a = _ctx(pos, [("T1", [5000.0, 0.0, 0.0], 3.0)])
    assert a.allocate_strikers([(1, ctx.member(1).state.pos_enu_m, 0.0)], reason="t", targets=[]) == {}
    assert ctx.targets["T1"].assigned == [] and ctx.tasks[1].target is None
    assert a.allocate_strikers([(1, ctx.member(1).state.pos_enu_m, 0.0)], reason="t") == {1: "T1"}


def test_rematch_uncrosses_to_the_least_total_distance():
    """Strikers given each other's targets: the re-match swaps them, as brute force says."""
    pos = [[0.0, 0.0, 2000.0], [0.0, 4000.0, 2000.0]]
    tg = [("T1", [3000.0, 0.0, 0.0], 1.0), ("T2", [3000.0, 4000.0, 0.0], 1.0)]
    ctx, log, a = _ctx(pos, tg)
    for u, t in ((1, "T2"), (2, "T1")):
        ctx.tasks[u].role, ctx.tasks[u].target = "striker", t
        ctx.targets[t].assigned.append(u)
        ctx.targets[t].ever_assigned.append(u)
    states = {u: ctx.member(u).state for u in (1, 2)}
    a.rematch(ctx.groups["blue"], states)
    assert (ctx.tasks[1].target, ctx.tasks[2].target) == ("T1", "T2")
    assert ctx.targets["T1"].assigned == [1] and ctx.targets["T2"].ever_assigned == [2]
    assert kinds(log) == ["uncross"]


def test_jamming_stations_are_outside_every_weapon_envelope():
    spec0 = mini_spec()
    pos = [[-2500.0, 0.0, 2000.0], [-2500.0, 100.0, 2000.0]]
    ctx, _, a = _ctx(
        pos, [("T1", [2600.0, -1300.0, 0.0], 1.0)], classes={1: "A", 2: "A"}, threats=spec0.threats
    )
    out = a.allocate_jammers([(u, ctx.member(u).state.pos_enu_m, 0.0) for u in (1, 2)], reason="t")
    assert set(out.values()) == {"R1"}
    for u in (1, 2):
        st = ctx.tasks[u].station
        for w in ctx.field.weapons:
            d = np.hypot(*(st[:2] - np.asarray(w.pos_enu_m)[:2]))
            assert d > w.r_max_m + spec0.jammer_orbit_radius_m + 500.0
    assert not np.allclose(ctx.tasks[1].station, ctx.tasks[2].station)  # fanned out


def test_flown_assignment_after_the_rematch_is_reported_with_its_objective():
    """Issue 15 item 4: summary.allocation holds the allocator's pairs and the flown ones.
    The allocator's answer is optimal on its model, so the flown (re-matched) assignment
    scores no more on the same model; swapping the two strikers is what the re-match does
    when they have crossed over since the allocation."""
    pos = [[0.0, 0.0, 2000.0], [0.0, 4000.0, 2000.0]]
    tg = [("T1", [3000.0, 0.0, 0.0], 1.0), ("T2", [3000.0, 4000.0, 0.0], 1.0)]
    ctx, log, a = _ctx(pos, tg)
    out = a.allocate_strikers([(u, ctx.member(u).state.pos_enu_m, 0.0) for u in (1, 2)], reason="t")
    assert out == {1: "T1", 2: "T2"} and "flown" not in a.info
    ctx.member(1).state.pos_enu_m = np.array([0.0, 4000.0, 2000.0])  # they crossed over
    ctx.member(2).state.pos_enu_m = np.array([0.0, 0.0, 2000.0])
    a.rematch(ctx.groups["blue"], {u: ctx.member(u).state for u in (1, 2)})
    flown = a.info["flown"]
    assert a.info["pairs"] == [[1, "T1"], [2, "T2"]]  # the allocator's answer is kept
    assert flown["pairs"] == [[1, "T2"], [2, "T1"]] and flown["rematched_groups"] == ["blue"]
    assert flown["objective"] <= a.info["objective"] + 1e-12
    assert flown["objective"] > 0.0  # both flown pairs are in the strikers' satisficing sets here


def test_summary_without_a_rematch_reports_the_flown_pairs_as_allocated():
    from uavsim.formation.separation import SeparationMonitor
    from uavsim.mission.report import mission_summary

    ctx, _, a = _ctx([[0.0, 0.0, 2000.0]], [("T1", [3000.0, 0.0, 0.0], 1.0)])
    a.allocate_strikers([(1, ctx.member(1).state.pos_enu_m, 0.0)], reason="t")
    ctx.groups.clear()
    s = mission_summary(
        ctx,
        1.0,
        mission_end_t=None,
        allocation=a.info,
        jammer_allocation={},
        replans=0,
        monitor=SeparationMonitor(20.0),
    )
    assert s["allocation"]["flown"] == {
        "pairs": [[1, "T1"]],
        "objective": a.info["objective"],
        "rematched_groups": [],
    }
