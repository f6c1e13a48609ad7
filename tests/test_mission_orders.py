"""The mission's coordination messages over a datalink (issue 12), without JSBSim.

A scripted link (deliveries after a fixed latency, drops by rule) carries the decision
node's orders: a UAV that misses a ``t_a`` update flies on the last one it got, and
catches up when the node's re-send gets through; a re-allocated striker keeps its old
task until its new route reaches it, and its arrival is coordinated only after it
acknowledged that route.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from mission_fakes import FakeMember, make_ctx, mini_spec

from decision.threats import ThreatField
from uavsim.flight.datalink import Received
from uavsim.mission.allocator import SatisficingAllocator
from uavsim.mission.flying import TaskFlight
from uavsim.mission.orders import ACK, TOPIC, LinkedArrival, LinkedFlight, Orders
from uavsim.mission.planner import MissionPlanner
from uavsim.mission.spec import TargetSpec
from uavsim.mission.tasking import Tasking

DT = 0.1


class ScriptedLink:
    """Every message arrives ``latency_s`` after it was sent, unless ``drop(t, sender,
    receiver, topic)`` says it is lost. Same receiver-side API as the Datalink."""

    def __init__(self, latency_s: float = 0.2, drop=lambda t, s, r, topic: False):
        self.spec = SimpleNamespace(latency_s=latency_s, rate_hz=10.0)
        self.drop = drop
        self.queue: list[tuple[float, float, str, int, int, object]] = []
        self.box: dict[tuple[str, int, int], Received] = {}
        self.sent: list[tuple[float, str, int, int]] = []
        self.lost: list[tuple[float, str, int, int]] = []

    def exchange(self, t_s, states):
        due = [q for q in self.queue if q[0] <= t_s + 1e-9]
        self.queue = [q for q in self.queue if q[0] > t_s + 1e-9]
        for _, t_sent, topic, s, r, payload in due:
            self.box[(topic, r, s)] = Received(payload, t_sent, t_s)

    def post(self, t_s, sender, topic, payload, states, to=None):
        self.box[(topic, sender, sender)] = Received(payload, t_s, t_s)
        for r in to if to is not None else [u for u in states if u != sender]:
            self.sent.append((t_s, topic, sender, r))
            if self.drop(t_s, sender, r, topic):
                self.lost.append((t_s, topic, sender, r))
            else:
                self.queue.append((t_s + self.spec.latency_s, t_s, topic, sender, r, payload))

    def last(self, receiver, sender, topic="state"):
        return self.box.get((topic, receiver, sender))

    def inbox(self, receiver, topic):
        got = [m for (tp, r, _), m in self.box.items() if tp == topic and r == receiver]
        return max(got, key=lambda m: m.t_sent_s) if got else None


class ScriptedArrival:
    """Sets the next ``t_a`` on every live striker of the target, as a coordinator does."""

    def __init__(self, ctx):
        self.ctx, self.t_a, self.calls = ctx, 100.0, []

    def coordinate(self, tid):
        self.calls.append((round(self.ctx.t_s, 3), tid))
        for u in self.ctx.targets[tid].assigned:
            task = self.ctx.tasks[u]
            task.t_a, task.phase = self.t_a, "ingress"
            task.tracker.speed_override_mps = 30.0

    def hold_speed(self, task, tracker, pos, t_s):
        pass


def _mission(drop, strikers=(2, 3)):
    """UAV 1 (class A, the decision node: lowest live id) and strikers on T1 (and T2)."""
    spec = mini_spec(
        threats=ThreatField(),
        targets=(
            TargetSpec("T1", np.array([6000.0, 0.0, 0.0]), 1.0, 1),
            TargetSpec("T2", np.array([6000.0, 3000.0, 0.0]), 1.0, 1),
        ),
    )
    members = [FakeMember(1, [0.0, 0.0, 2000.0])] + [
        FakeMember(u, [-200.0 * u, 100.0 * u, 2000.0]) for u in strikers
    ]
    ctx, log, _ = make_ctx(members, {1: "A", **{u: "B" for u in strikers}}, spec)
    link = ScriptedLink(drop=drop)
    orders = Orders(ctx, link)  # type: ignore[arg-type]
    planner = MissionPlanner(ctx, lambda: None)
    flight = TaskFlight(ctx, planner)
    inner = ScriptedArrival(ctx)
    arrival = LinkedArrival(inner, ctx, orders)
    flight.arrival = arrival
    remote = LinkedFlight(flight, orders)
    alloc = SatisficingAllocator(ctx, planner, lambda: None)
    tasking = Tasking(ctx, alloc, arrival, flight, remote=remote)
    return ctx, log, link, orders, inner, arrival, tasking


def _states(ctx):
    return {u: m.state for u, m in ctx.fleet.members.items()}


def _run(ctx, orders, t0, t1):
    """Radio ticks from t0 to t1 [s] (the UAVs do not move: only the messages matter)."""
    for k in range(round((t1 - t0) / DT) + 1):
        ctx.t_s = t0 + k * DT
        orders.tick(ctx.t_s, _states(ctx))


def _split_on(ctx, flight, assign):
    for u, tid in assign.items():
        task, m = ctx.tasks[u], ctx.member(u)
        task.role, task.target = "striker", tid
        ctx.targets[tid].assigned.append(u)
        flight.send(task, m, m.state, flight.aim(task), f"to {tid}", "hold_until_eta")


def test_striker_that_misses_the_t_a_update_flies_the_old_one_then_catches_up():
    # the node's messages to UAV 3 are lost between t = 5 s and t = 8 s
    def drop(t, s, r, topic):
        return r == 3 and topic == TOPIC and 5.0 <= t < 8.0

    ctx, _, link, orders, inner, arrival, tasking = _mission(drop)
    _split_on(ctx, tasking.flight, {2: "T1", 3: "T1"})
    _run(ctx, orders, 0.0, 0.0)
    arrival.coordinate("T1")  # t_a = 100 s at t = 0
    # the node's bookkeeping moves at once, the strikers only when the order arrives
    assert ctx.tasks[2].t_a is None and ctx.tasks[2].phase == "hold"
    _run(ctx, orders, 0.1, 0.1)
    assert ctx.tasks[2].t_a is None  # still in flight (latency 0.2 s)
    _run(ctx, orders, 0.2, 4.9)
    assert [ctx.tasks[u].t_a for u in (2, 3)] == [100.0, 100.0]
    assert all(ctx.tasks[u].phase == "ingress" for u in (2, 3))
    assert ctx.tasks[3].tracker.speed_override_mps == 30.0
    inner.t_a = 120.0
    ctx.t_s = 5.0
    arrival.coordinate("T1")
    assert ctx.tasks[2].t_a == 100.0  # (nobody has it yet)
    held = []
    for k in range(1, 40):  # 5.1 .. 8.9 s
        _run(ctx, orders, 5.0 + k * DT, 5.0 + k * DT)
        held.append((round(ctx.t_s, 1), ctx.tasks[3].t_a))
    t_caught = min(t for t, ta in held if ta == 120.0)
    assert ctx.tasks[2].t_a == 120.0
    # UAV 3 acts on the last t_a it got while the update and its re-sends are lost ...
    assert all(ta == 100.0 for t, ta in held if t < 8.0)
    # ... and catches up with the first re-send after the drop (re-sent every 2 latency + 1/rate)
    assert 8.0 <= t_caught <= 8.0 + orders.resend_s + link.spec.latency_s + 1e-6
    resent = [x for x in link.sent if x[1] == TOPIC and x[3] == 3 and 5.0 <= x[0]]
    assert len(resent) >= 5 and orders.resends >= len(resent) - 1
    # acknowledged: nothing left to re-send, and the log of what 3 flew on
    _run(ctx, orders, 9.0, 10.0)
    assert orders.summary()["orders_unacknowledged"] == 0
    assert [r[2] for r in orders.t_a_applied[3]] == [100.0, 120.0]
    assert any(x[1] == ACK and x[2] == 3 for x in link.sent)


def test_reallocated_striker_keeps_its_old_task_until_the_route_arrives():
    # UAV 3's messages (and acks) are lost until t = 3 s
    def drop(t, s, r, topic):
        return 3 in (s, r) and topic in (TOPIC, ACK) and t < 3.0

    ctx, log, link, orders, inner, arrival, tasking = _mission(drop)
    _split_on(ctx, tasking.flight, {2: "T1", 3: "T2"})
    _run(ctx, orders, 0.0, 0.0)
    old_wps = ctx.tasks[3].tracker.waypoints.copy()
    ctx.t_s = 0.5
    tasking.lose(2, "shot down", 0.5)  # T1 (value 1) needs a striker: 3 is the only one
    assert ctx.tasks[3].target in ("T1", "T2")
    assert "UAV 3 -> T1" in [e[2] for e in log if e[1] == "reallocation"][-1]
    # the node re-allocated 3 at once; 3 flies its old route until the order arrives
    assert np.array_equal(ctx.tasks[3].tracker.waypoints, old_wps)

    def t1_calls():
        return [c for c in inner.calls if c[1] == "T1"]

    assert t1_calls() == []  # t_a waits for 3's route to be acknowledged
    _run(ctx, orders, 0.6, 2.9)
    assert np.array_equal(ctx.tasks[3].tracker.waypoints, old_wps) and t1_calls() == []
    _run(ctx, orders, 3.0, 5.0)
    assert not np.array_equal(ctx.tasks[3].tracker.waypoints, old_wps)
    assert len(t1_calls()) == 1 and t1_calls()[0][0] >= 3.0
    assert ctx.tasks[3].t_a == 100.0 and ctx.tasks[3].phase == "ingress"
    assert orders.summary()["orders_unacknowledged"] == 0


def test_orders_to_the_decision_node_itself_act_at_once():
    ctx, _, link, orders, inner, arrival, tasking = _mission(lambda *a: True, strikers=(2,))
    ctx.fleet.mark(1, "lost", "x")  # 2 becomes the decision node
    _split_on(ctx, tasking.flight, {2: "T1"})
    _run(ctx, orders, 0.0, 0.0)
    arrival.coordinate("T1")
    assert orders.node() == 2 and ctx.tasks[2].t_a == 100.0 and not link.sent
