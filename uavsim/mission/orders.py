"""The mission's coordination messages over the datalink (issue 12): orders from the decision node.

The paper (section 2.3) lets "an aircraft computer" undertake the coordinated calculation:
here the *decision node* is the leader of the first mission group while it lives, then the
next group's leader, then the lowest live id. It allocates, re-allocates, plans the routes
and fixes each target's coordinated arrival time ``t_a`` (eqs. 1-6) as before, on its own
bookkeeping, at once. What changes with a ``[datalink]`` is when a UAV *acts* on a decision:

* every decision that concerns UAV ``u`` becomes an :class:`Order` (its new route and phase
  after a re-allocation, its ``t_a`` and speed schedule, a recall home) sent to ``u`` over
  the link (same rate-free event posting, range, latency, loss and outages as the state
  broadcast, draws from the link's stream of the run's one generator);
* ``u`` applies the orders it receives in sequence and acknowledges the last one applied;
  until then it flies on the last order it got (a stale ``t_a``: it flies to the old one; a
  missed re-allocation: it keeps its previous task);
* the decision node re-sends every unacknowledged order to ``u`` every ``2 latency + 1 /
  rate_hz`` (one round trip plus a broadcast period), so a loss is repaired eventually;
* ``t_a`` is coordinated only among strikers that have acknowledged their route: a striker
  whose new route is still in flight is waited for (the decision node needs the route the
  striker flies to cost its arrival, eqs. 1-6).

The pre-mission allocation and each UAV's own decisions (the split at the IP on its
briefed task, low fuel, its own target done) need no message. Without ``[datalink]`` none of
this exists (:func:`linked_parts` returns the parts unchanged): bit-identical to before.

Known simplifications: the decision node sees every UAV's true state (not what it hears);
when it is lost its successor inherits its memory (the unacknowledged orders) at once.

Frames and units: ENU metres, sim seconds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from uavsim.core.state import UAVState
from uavsim.flight.datalink import Datalink
from uavsim.flight.fleet import Member
from uavsim.flight.guidance import RouteTracker
from uavsim.mission.flying import TaskFlight
from uavsim.mission.interfaces import ArrivalCoordinator
from uavsim.mission.state import MissionContext, Task

#: Topic of the orders (decision node -> one UAV) and of their acknowledgements.
TOPIC, ACK = "orders", "orders_ack"


@dataclasses.dataclass(frozen=True)
class Order:
    """One decision for one UAV: ``apply()`` is what the UAV does when it receives it."""

    seq: int
    uid: int
    kind: str  # "route" (a new route and phase) | "t_a" (arrival time and speed schedule)
    issued_t_s: float
    apply: Callable[[], None]
    t_a_s: float | None = None


@dataclasses.dataclass(frozen=True)
class OrdersMessage:
    """What the decision node sends UAV ``to``: every order it has not acknowledged, oldest first."""

    to: int
    orders: tuple[Order, ...]


class Orders:
    """The decision node's outbox and each UAV's inbox of coordination messages.

    Parameters
    ----------
    ctx : MissionContext
    link : Datalink
        The scenario's ``[datalink]``.
    """

    def __init__(self, ctx: MissionContext, link: Datalink):
        self.ctx, self.link = ctx, link
        self.resend_s = 2.0 * link.spec.latency_s + 1.0 / link.spec.rate_hz
        self._seq = 0
        self._outbox: dict[int, list[Order]] = {}
        self._last_sent: dict[int, float] = {}
        self._applied: dict[int, int] = {}  # uid -> highest seq it applied
        self._heard: dict[int, float] = {}  # uid -> send time of the last orders message it handled
        self._acked: dict[int, float] = {}  # uid -> send time of the last ack the node handled
        self._deferred: list[str] = []  # targets whose t_a waits for strikers' routes
        self._states: Mapping[int, UAVState] | None = None
        self.retry: Callable[[str], None] = lambda tid: None  # set by LinkedArrival
        #: uid -> (applied at [s], issued at [s], t_a [s]) of every t_a order it applied
        self.t_a_applied: dict[int, list[tuple[float, float, float]]] = {}
        #: uid -> (issued at [s], t_a [s]) of every t_a order the node sent it
        self.t_a_issued: dict[int, list[tuple[float, float]]] = {}
        self.resends = 0
        self.issued = 0

    # ------------------------------------------------------------------ the decision node
    def node(self) -> int:
        """The decision node now: the first live of the groups' leaders, else the lowest live id."""
        ctx = self.ctx
        for g in ctx.inputs.groups:
            if ctx.alive(g.leader):
                return g.leader
        live = [u for u in sorted(ctx.fleet.members) if ctx.alive(u)]
        return live[0] if live else min(ctx.fleet.members)

    def issue(self, uid: int, kind: str, apply: Callable[[], None], t_a_s: float | None = None) -> None:
        """Send UAV ``uid`` an order; applied at once when ``uid`` is the decision node itself
        (or before the first tick: a pre-mission briefing)."""
        self._seq += 1
        self.issued += 1
        order = Order(self._seq, uid, kind, self.ctx.t_s, apply, t_a_s)
        if t_a_s is not None:
            self.t_a_issued.setdefault(uid, []).append((self.ctx.t_s, t_a_s))
        if self._states is None or uid == self.node():
            self._apply(order, self.ctx.t_s)
            self._applied[uid] = order.seq
            return
        self._outbox.setdefault(uid, []).append(order)
        self._send(uid, self.ctx.t_s)

    def route_pending(self, uid: int) -> bool:
        """True while ``uid`` has not acknowledged a route order."""
        return any(o.kind == "route" for o in self._outbox.get(uid, ()))

    def defer(self, tid: str) -> None:
        """Coordinate ``tid`` again once its strikers have acknowledged their routes."""
        if tid not in self._deferred:
            self._deferred.append(tid)

    def _send(self, uid: int, t_s: float) -> None:
        assert self._states is not None
        self._last_sent[uid] = t_s
        msg = OrdersMessage(uid, tuple(self._outbox[uid]))
        self.link.post(t_s, self.node(), TOPIC, msg, self._states, to=(uid,))

    # ------------------------------------------------------------------ every tick
    def tick(self, t_s: float, states: Mapping[int, UAVState]) -> None:
        """The radios of this tick, then: each UAV applies the orders it received and
        acknowledges; the node drops acknowledged orders, re-coordinates what waited, re-sends."""
        self._states = states
        link, ctx = self.link, self.ctx
        link.exchange(t_s, states)
        node = self.node()
        for uid in sorted(self._applied.keys() | self._outbox.keys()):
            if uid == node or not ctx.alive(uid):
                continue
            m = link.inbox(uid, TOPIC)
            if m is None or m.t_sent_s <= self._heard.get(uid, -math.inf) or m.payload.to != uid:
                continue
            self._heard[uid] = m.t_sent_s
            done = self._applied.get(uid, 0)
            for o in m.payload.orders:
                if o.seq > done:
                    self._apply(o, t_s)
                    done = o.seq
            self._applied[uid] = done
            link.post(t_s, uid, ACK, done, states, to=(node,))
        for uid in list(self._outbox):
            if not ctx.alive(uid):
                del self._outbox[uid]
                continue
            a = link.last(node, uid, ACK)
            if a is not None and a.t_sent_s > self._acked.get(uid, -math.inf):
                self._acked[uid] = a.t_sent_s
                self._outbox[uid] = [o for o in self._outbox[uid] if o.seq > a.payload]
            if uid == node:  # it became the decision node: it knows its own orders
                for o in self._outbox.pop(uid):
                    self._apply(o, t_s)
                    self._applied[uid] = o.seq
                continue
            if not self._outbox[uid]:
                del self._outbox[uid]
            elif t_s - self._last_sent.get(uid, -math.inf) >= self.resend_s - 1e-9:
                self.resends += 1
                self._send(uid, t_s)
        if self._deferred:
            waiting, self._deferred = self._deferred, []
            for tid in waiting:
                self.retry(tid)

    def _apply(self, o: Order, t_s: float) -> None:
        o.apply()
        if o.kind == "t_a" and o.t_a_s is not None:
            self.t_a_applied.setdefault(o.uid, []).append((t_s, o.issued_t_s, o.t_a_s))

    # ------------------------------------------------------------------ summary
    def summary(self) -> dict[str, Any]:
        """The coordination part of the ``datalink`` block: orders, re-sends, and the age of
        the ``t_a`` each striker flew on when it reached the release circle."""
        ctx = self.ctx
        age: dict[str, float] = {}
        delay: dict[str, float] = {}
        stale: list[int] = []
        for tgt in ctx.targets.values():
            for uid, t_arr in tgt.arrivals.items():
                held = [r for r in self.t_a_applied.get(uid, ()) if r[0] <= t_arr]
                if not held:
                    continue
                t_got, t_issued, _ = held[-1]
                age[str(uid)] = round(t_arr - t_issued, 3)
                delay[str(uid)] = round(t_got - t_issued, 3)
                newest = [r for r in self.t_a_issued.get(uid, ()) if r[0] <= t_arr]
                if newest and newest[-1][0] > t_issued:
                    stale.append(uid)  # a newer t_a was on its way when it arrived
        return {
            "decision_node": self.node(),
            "orders_issued": self.issued,
            "orders_resent": self.resends,
            "orders_unacknowledged": sum(len(v) for v in self._outbox.values()),
            "t_a_age_at_arrival_s": age,
            "t_a_delivery_delay_s": delay,
            "arrived_on_stale_t_a": sorted(stale),
        }


class LinkedFlight:
    """:class:`~uavsim.mission.flying.TaskFlight` as the decision node drives it: it plans at
    once, the UAV follows the route when the order reaches it."""

    def __init__(self, flight: TaskFlight, orders: Orders):
        self.flight, self.orders = flight, orders
        self._recalled: set[int] = set()  # recalls decided but not yet applied (decided once)

    def aim(self, task: Task) -> np.ndarray:
        return self.flight.aim(task)

    def send(self, task: Task, m: Member, st: UAVState, goal: np.ndarray, why: str, phase: str) -> None:
        """Plan ``task``'s route to ``goal`` now; the UAV takes it (in ``phase``) on receipt."""
        plan = self.flight.plan(m, st, goal, why)
        if phase != "egress":
            self._recalled.discard(task.uid)

        def apply() -> None:
            if phase == "egress":
                self._recalled.discard(task.uid)
            # a UAV that has meanwhile gone home on its own, or is gone, ignores the order
            if m.alive and task.phase != "done" and (phase == "egress" or not task.leaving):
                self.flight.follow(task, m, m.state, plan, phase)

        self.orders.issue(task.uid, "route", apply)

    def go_home(self, task: Task, m: Member, st: UAVState, why: str) -> None:
        """Recall ``task``'s UAV home (logged when decided)."""
        if task.phase == "egress" or task.uid in self._recalled:
            return
        self._recalled.add(task.uid)
        self.send(task, m, st, self.flight.home_goal(task), f"home ({why})", "egress")
        self.flight.ctx.log("egress", f"UAV {task.uid} heads home: {why}", task.uid)

    def go_home_uid(self, uid: int, why: str) -> None:
        m = self.flight.ctx.member(uid)
        self.go_home(self.flight.ctx.tasks[uid], m, m.state, why)


class LinkedArrival:
    """An :class:`~uavsim.mission.interfaces.ArrivalCoordinator` whose decisions travel as orders.

    The wrapped coordinator decides as before (and logs, on the decision node's clock); its
    effect on each striker's task (``t_a``, phase, speed, holding orbits) is taken back and
    sent to the striker as a ``t_a`` order. Any coordinator works: only the task fields it
    sets are read.
    """

    def __init__(self, inner: ArrivalCoordinator, ctx: MissionContext, orders: Orders):
        self.inner, self.ctx, self.orders = inner, ctx, orders
        orders.retry = self.coordinate

    def __getattr__(self, name: str) -> Any:  # forecast_wind and any extra of the wrapped part
        return getattr(self.inner, name)

    def hold_speed(self, task: Task, tracker: RouteTracker, pos_enu_m: np.ndarray, t_s: float) -> None:
        self.inner.hold_speed(task, tracker, pos_enu_m, t_s)

    def coordinate(self, tid: str) -> None:
        """Coordinate ``tid`` (eqs. 1-6) and send each striker its schedule; wait while a
        striker's new route has not reached it."""
        ctx = self.ctx
        tgt = ctx.targets[tid]
        strikers = [u for u in tgt.assigned if ctx.alive(u) and not ctx.tasks[u].released]
        if any(self.orders.route_pending(u) for u in strikers):
            self.orders.defer(tid)
            return
        before = {u: self._schedule(ctx.tasks[u]) for u in strikers}
        self.inner.coordinate(tid)
        for u, old in before.items():
            task = ctx.tasks[u]
            new = self._schedule(task)
            if task.t_a is None or new[0] == old[0] and new[1] == old[1]:
                continue  # not part of this plan
            self._restore(task, old)

            def apply(task: Task = task, new: tuple = new, tid: str = tid) -> None:
                if task.phase in ("hold", "ingress") and task.role == "striker" and task.target == tid:
                    self._restore(task, new)

            self.orders.issue(u, "t_a", apply, t_a_s=new[0])

    @staticmethod
    def _schedule(task: Task) -> tuple:
        hp = None if task.hold_point is None else task.hold_point.copy()
        speed = task.tracker.speed_override_mps if task.tracker is not None else None
        return (task.t_a, task.phase, task.loiter_until, hp, speed)

    @staticmethod
    def _restore(task: Task, vals: tuple) -> None:
        task.t_a, task.phase, task.loiter_until, task.hold_point = vals[:4]
        if task.tracker is not None:
            task.tracker.speed_override_mps = vals[4]


def scenario_orders(ctx: MissionContext, link: Datalink | None) -> Orders | None:
    """The mission's :class:`Orders` over ``link`` (None without a ``[datalink]``)."""
    return None if link is None else Orders(ctx, link)
