"""Inter-UAV datalinks: periodic state broadcast and coordination messages over imperfect radios.

Part of the simulated world (below ``formation`` and ``mission``): the ``[datalink]`` section
(:class:`uavsim.core.specs.datalink.DatalinkSpec`) sets a broadcast rate, a range, a
latency, a packet-loss probability and outage windows (a radio failure, or jamming around
a radar or a point). :class:`Datalink` then decides, message by message, what each UAV
knows of the others:

* every ``1 / rate_hz`` each live UAV broadcasts one state message (what
  :func:`state_message` makes of its state: the state the formation reads today, the
  navigation estimate once there is one);
* a message reaches a live receiver in range (true distance at send time) after
  ``latency_s`` unless it is lost (a Bernoulli draw per receiver with ``loss_rate``, from
  a stream spawned from the run's seed) or either end is in an outage;
* the receiver keeps the last message from each sender; :meth:`Datalink.estimate` gives
  the sender's state dead-reckoned to now (position + velocity x age) and None once it is
  older than the staleness age.

Coordination messages (:meth:`Datalink.post`) travel the same way, event-driven; a
receiver that misses an update keeps acting on the last one it got (:meth:`Datalink.inbox`).
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from uavsim.core.errors import UserError
from uavsim.core.scenario import Scenario
from uavsim.core.specs.datalink import DatalinkSpec
from uavsim.core.state import UAVState

#: Spawn-key word of the datalink's random stream (a fixed child of the run's SeedSequence,
#: so adding or removing other streams never changes the link's draws).
STREAM_KEY = zlib.crc32(b"uavsim.datalink")


def state_message(uid: int, state: UAVState) -> UAVState:
    """What UAV ``uid`` broadcasts about itself: today the state the formation reads.

    The one place to substitute a navigation estimate for the true state.
    """
    return state


def link_rng(rng: np.random.Generator) -> np.random.Generator:
    """The datalink's own generator: a fixed child of the run generator's SeedSequence.

    Draws nothing from ``rng`` (runs without a datalink, or with one, keep every other
    draw unchanged).
    """
    ss = getattr(rng.bit_generator, "seed_seq", None)
    if not isinstance(ss, np.random.SeedSequence):
        ss = np.random.SeedSequence(0)
    child = np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, STREAM_KEY))
    return np.random.default_rng(child)


@dataclasses.dataclass(frozen=True)
class Received:
    """The last message one receiver has from one sender."""

    payload: Any
    t_sent_s: float
    t_recv_s: float


@dataclasses.dataclass(frozen=True)
class _Batch:
    """The messages of one transmission, in flight until ``t_deliver_s``.

    ``heard[k, j]``: receiver ``receivers[j]`` gets the message of ``senders[k]``.
    """

    t_deliver_s: float
    t_sent_s: float
    topic: str
    senders: list[int]
    payloads: list[Any]
    receivers: list[int]
    heard: np.ndarray  # bool, (len(senders), len(receivers))
    n_heard: int  # its True count: the messages this batch delivers


@dataclasses.dataclass(frozen=True)
class _Outage:
    start_s: float
    end_s: float
    uavs: frozenset[int] | None  # None: every UAV
    center_enu_m: np.ndarray | None
    radius_m: float


class Datalink:
    """The radios of a fleet.

    Parameters
    ----------
    spec : DatalinkSpec
    ids : iterable of int
        Every UAV id.
    rng : numpy.random.Generator
        The link's stream (:func:`link_rng`).
    radars : mapping id -> (position ENU [m], detect range [m]), optional
        For outages that name a radar.
    message : callable, optional
        ``message(uid, state) -> payload`` of the state broadcast (default :func:`state_message`).

    Raises
    ------
    UserError
        An outage names a radar that the scenario does not have.
    """

    def __init__(
        self,
        spec: DatalinkSpec,
        ids: Iterable[int],
        rng: np.random.Generator,
        radars: Mapping[str, tuple[np.ndarray, float]] | None = None,
        message: Callable[[int, UAVState], Any] = state_message,
    ):
        self.spec = spec
        self.ids = sorted(ids)
        self._rng = rng
        self._message = message
        self._period = 1.0 / spec.rate_hz
        self._t_tick = -math.inf
        self._n_sent = 0  # broadcasts so far; the next one is due at _n_sent / rate_hz
        self._range = spec.range_or_inf_m
        self._stale = spec.stale_after_s
        self._queue: deque[_Batch] = deque()
        # Coordination topics: receiver -> sender -> last message (dict order = arrival order,
        # which inbox() ties depend on).
        self._last: dict[str, dict[int, dict[int, Received]]] = {}
        # The state topic, every sender to every receiver at the broadcast rate: held as
        # [receiver, sender] arrays so a delivery is a few array writes, not n^2 dict writes.
        self._col = {u: k for k, u in enumerate(self.ids)}
        n = len(self.ids)
        self._st_sent = np.full((n, n), np.nan)  # NaN: nothing received yet
        self._st_recv = np.full((n, n), np.nan)
        # The payload a receiver holds by serial number (an int array takes a masked write in
        # place; an object array pays a reference count per element): serial -> payload of the
        # messages still held by someone (pruned as the table grows, _prune_payloads).
        self._st_msg = np.full((n, n), -1, dtype=np.int64)
        self._payloads: dict[int, Any] = {}
        self._serial = 0
        self._off_diag: dict[int, np.ndarray] = {}  # n -> (n, n) all-but-the-diagonal mask
        self._outages = [self._outage(o, radars or {}) for o in spec.outages]
        self.counts = {"sent": 0, "delivered": 0, "lost_random": 0, "lost_range": 0, "lost_outage": 0}
        #: The same counts for the coordination messages (every topic but ``"state"``).
        self.coord_counts = dict.fromkeys(self.counts, 0)
        # Reference switches caused by link loss, per wingman (reported by the formation).
        self.relay_switches: dict[int, int] = {}

    @staticmethod
    def _outage(o: Any, radars: Mapping[str, tuple[np.ndarray, float]]) -> _Outage:
        center, radius = None, float(o.radius_m)
        if o.radar:
            if o.radar not in radars:
                raise UserError(
                    f"datalink.outages: radar {o.radar!r} is not a radar of [threats] (known: {sorted(radars)})"
                )
            pos, rng_m = radars[o.radar]
            center = np.asarray(pos, dtype=float)
            radius = radius if radius > 0.0 else float(rng_m)
        elif o.center_enu_m is not None:
            center = np.asarray(o.center_enu_m, dtype=float)
        return _Outage(
            float(o.start_s), float(o.end_s), frozenset(o.uavs) if o.uavs else None, center, radius
        )

    # ------------------------------------------------------------------ the world's side

    def _down(self, t_s: float, ids: list[int], pos: Callable[[], np.ndarray]) -> np.ndarray:
        """Radios out at ``t_s`` (one flag per id); ``pos()`` gives the ids' positions (ENU [m])."""
        down = np.zeros(len(ids), dtype=bool)
        for o in self._outages:
            if not (o.start_s <= t_s < o.end_s):
                continue
            hit = np.ones(len(ids), dtype=bool) if o.uavs is None else np.array([u in o.uavs for u in ids])
            if o.center_enu_m is not None:
                d = pos() - o.center_enu_m
                hit &= np.einsum("ij,ij->i", d, d) <= o.radius_m**2
            down |= hit
        return down

    def _transmit(
        self,
        t_s: float,
        topic: str,
        senders: list[int],
        payloads: list[Any],
        states: Mapping[int, UAVState],
        to: Iterable[int] | None = None,
        ids: list[int] | None = None,
    ) -> None:
        """Send one message from each of ``senders`` to every other live UAV (or to the live
        ones of ``to``, and the sender), with loss, range and outages.

        ``ids``: the live UAVs in id order when the caller has them already (the state
        broadcast passes its ``senders``: every live UAV sends and receives).
        """
        if ids is None:
            ids = [u for u in self.ids if u in states and states[u].status == "ok"]
        if to is not None:
            keep = set(to) | set(senders)
            ids = [u for u in ids if u in keep]
        if not ids or not senders:
            return
        counts = self.counts if topic == "state" else self.coord_counts
        n = len(ids)
        held: list[np.ndarray] = []

        def pos() -> np.ndarray:  # true positions, only gathered for a range limit or a jamming disc
            if not held:
                held.append(np.array([states[u].pos_enu_m for u in ids], dtype=float))
            return held[0]

        down = self._down(t_s, ids, pos) if self._outages else np.zeros(n, dtype=bool)
        any_down = bool(self._outages) and bool(down.any())
        everyone = senders is ids  # sender k is receiver k: no index bookkeeping
        if everyone:
            rows: list[int | None] = list(range(n))
            live = list(range(n))
        else:
            col = {u: k for k, u in enumerate(ids)}
            rows = [col.get(s) for s in senders]
            live = [k for k, i in enumerate(rows) if i is not None]
        counts["sent"] += (n - 1) * len(live)
        # Senders whose radio is up; a downed sender draws nothing and loses all it sends.
        talk = [k for k in live if not down[rows[k]]] if any_down else live
        counts["lost_outage"] += (n - 1) * (len(live) - len(talk))
        if not talk:
            return
        m = len(talk)
        if everyone and not any_down:  # all to all but itself
            src: Any = slice(None)
            mask = self._off_diag.get(n)
            if mask is None:
                mask = self._off_diag[n] = ~np.eye(n, dtype=bool)
            up = mask.copy()
            n_up = n * (n - 1)  # (sender, receiver) pairs still up
        else:
            src = np.array([rows[k] for k in talk])
            up = np.repeat(~down[None, :], m, axis=0)
            up[np.arange(m), src] = False  # not to itself
            counts["lost_outage"] += int(np.count_nonzero(down)) * m
            n_up = int(np.count_nonzero(up))
        if not math.isinf(self._range):
            p = pos()
            d = p[None, :, :] - p[src][:, None, :]
            far = up & (np.einsum("kij,kij->ki", d, d) > self._range**2)
            n_far = int(np.count_nonzero(far))
            counts["lost_range"] += n_far
            n_up -= n_far
            up &= ~far
        if self.spec.loss_rate > 0.0:
            # One draw per (sender, receiver) pair, in id order, whatever else happens:
            # one (senders, n) block is the same stream as a row per sender in turn.
            up &= self._rng.random((m, n)) >= self.spec.loss_rate
            before, n_up = n_up, int(np.count_nonzero(up))
            counts["lost_random"] += before - n_up
        if n_up == 0:
            return
        # The state topic takes the whole block (its receivers' arrays are written where
        # heard: a sender nobody heard writes nothing); other topics keep the senders heard.
        anyone = None if topic == "state" else up.any(axis=1)
        if anyone is None or anyone.all():
            snd = senders if m == len(senders) else [senders[k] for k in talk]
            pay = payloads if m == len(senders) else [payloads[k] for k in talk]
            self._queue.append(_Batch(t_s + self.spec.latency_s, t_s, topic, snd, pay, ids, up, n_up))
        else:
            sel = np.flatnonzero(anyone).tolist()
            self._queue.append(
                _Batch(
                    t_s + self.spec.latency_s,
                    t_s,
                    topic,
                    [senders[talk[k]] for k in sel],
                    [payloads[talk[k]] for k in sel],
                    ids,
                    up[sel],
                    n_up,
                )
            )

    def _deliver(self, t_s: float) -> None:
        q = self._queue
        while q and q[0].t_deliver_s <= t_s + 1e-9:
            b = q.popleft()
            n = b.n_heard
            if b.topic == "state":
                self._store_states(b, t_s)
            else:
                box = self._last.setdefault(b.topic, {})
                for s, payload, row in zip(b.senders, b.payloads, b.heard):
                    rec = Received(payload, b.t_sent_s, t_s)  # one immutable record for every receiver
                    for j in np.flatnonzero(row):
                        box.setdefault(b.receivers[j], {})[s] = rec
            (self.counts if b.topic == "state" else self.coord_counts)["delivered"] += n

    def _store_states(self, b: _Batch, t_s: float) -> None:
        """Write a delivered state batch into the [receiver, sender] arrays (in place, where heard)."""
        ids = self.ids
        n = len(ids)
        m = len(b.payloads)
        base = self._serial
        self._serial += m
        held = self._payloads
        for k, payload in enumerate(b.payloads):
            held[base + k] = payload
        serial = np.arange(base, base + m)
        if b.senders == ids and b.receivers == ids:  # every UAV alive and heard by someone
            heard = b.heard.T
        else:
            snd = [self._col[s] for s in b.senders]
            heard = np.zeros((n, n), dtype=bool)
            heard[np.ix_([self._col[r] for r in b.receivers], snd)] = b.heard.T
            full = np.full(n, -1, dtype=np.int64)
            full[snd] = serial
            serial = full
        np.copyto(self._st_sent, b.t_sent_s, where=heard)
        np.copyto(self._st_recv, t_s, where=heard)
        np.copyto(self._st_msg, serial[None, :], where=heard)
        if len(held) > 8 * n + 64:
            self._prune_payloads()

    def _prune_payloads(self) -> None:
        """Forget the state payloads that no receiver holds any more."""
        live = set(np.unique(self._st_msg).tolist())
        self._payloads = {k: v for k, v in self._payloads.items() if k in live}

    def exchange(self, t_s: float, states: Mapping[int, UAVState]) -> None:
        """One guidance tick of the radios: broadcasts due at ``t_s`` [s], then deliveries due.

        Idempotent within a tick: every consumer (each formation group, the mission) may
        call it first thing; only the first call of a tick acts.
        """
        if t_s <= self._t_tick:
            return
        self._t_tick = t_s
        if t_s + 1e-9 >= self._n_sent * self._period:
            # At most one broadcast a tick; the schedule k / rate_hz is kept (no drift).
            self._n_sent = math.floor((t_s + 1e-9) / self._period) + 1
            senders = [u for u in self.ids if u in states and states[u].status == "ok"]
            if self._message is state_message:  # the state itself: no call per sender
                payloads: list[Any] = [states[u] for u in senders]
            else:
                payloads = [self._message(u, states[u]) for u in senders]
            self._transmit(t_s, "state", senders, payloads, states, ids=senders)
        self._deliver(t_s)

    def post(
        self,
        t_s: float,
        sender: int,
        topic: str,
        payload: Any,
        states: Mapping[int, UAVState],
        to: Iterable[int] | None = None,
    ) -> None:
        """Send a coordination message ``payload`` on ``topic`` from ``sender`` to every other UAV
        (or only to the UAVs of ``to``).

        It arrives (or not) like a state message (counted apart, in :attr:`coord_counts`);
        the sender keeps its own copy at once.
        """
        if topic == "state":
            k = self._col[sender]
            self._st_sent[k, k] = self._st_recv[k, k] = t_s
            self._payloads[self._serial] = payload
            self._st_msg[k, k] = self._serial
            self._serial += 1
        else:
            self._last.setdefault(topic, {}).setdefault(sender, {})[sender] = Received(payload, t_s, t_s)
        self._transmit(t_s, topic, [sender], [payload], states, to=to)
        self._deliver(t_s)

    # ------------------------------------------------------------------ the receivers' side

    def last(self, receiver: int, sender: int, topic: str = "state") -> Received | None:
        """The last message ``receiver`` got from ``sender`` on ``topic`` (None: nothing yet)."""
        if topic != "state":
            return self._last.get(topic, {}).get(receiver, {}).get(sender)
        r, s = self._col.get(receiver), self._col.get(sender)
        if r is None or s is None:
            return None
        t_sent = float(self._st_sent[r, s])
        if t_sent != t_sent:  # NaN: nothing yet
            return None
        return Received(self._payloads[int(self._st_msg[r, s])], t_sent, float(self._st_recv[r, s]))

    def inbox(self, receiver: int, topic: str) -> Received | None:
        """The newest message on ``topic`` that ``receiver`` holds, from any sender."""
        if topic == "state":
            r = self._col.get(receiver)
            if r is None or np.isnan(self._st_sent[r]).all():
                return None
            row = self._st_sent[r]
            return self.last(receiver, self.ids[int(np.nanargmax(row))], topic)
        box = self._last.get(topic, {}).get(receiver, {})
        return max(box.values(), key=lambda m: m.t_sent_s) if box else None

    def fresh(self, receiver: int, sender: int, t_s: float) -> bool:
        """True when ``receiver`` holds a state of ``sender`` younger than the staleness age."""
        if receiver == sender:
            return True
        m = self.last(receiver, sender)
        return m is not None and t_s - m.t_sent_s <= self._stale

    def estimate(self, receiver: int, sender: int, t_s: float, stale_ok: bool = False) -> UAVState | None:
        """``sender``'s state as ``receiver`` knows it, dead-reckoned to ``t_s`` [s].

        Position advanced by velocity x age (straight flight since the message); None when
        nothing was received, or the last message is stale and ``stale_ok`` is False.
        """
        m = self.last(receiver, sender)
        if m is None:
            return None
        age = t_s - m.t_sent_s
        if age > self._stale and not stale_ok:
            return None
        st: UAVState = m.payload
        if age <= 0.0:
            return st
        return dataclasses.replace(st, t_s=t_s, pos_enu_m=st.pos_enu_m + st.vel_enu_mps * age)

    def note_relay_switch(self, uid: int) -> None:
        """Count one switch of ``uid``'s formation reference caused by the link."""
        self.relay_switches[uid] = self.relay_switches.get(uid, 0) + 1

    def summary(self) -> dict[str, Any]:
        """The ``datalink`` block of ``summary.json``."""
        c = self.counts
        s = self.spec
        return {
            "rate_hz": s.rate_hz,
            "range_m": s.range_m if s.range_m > 0.0 else None,
            "latency_s": s.latency_s,
            "loss_rate": s.loss_rate,
            "stale_s": round(self._stale, 6),
            "outages": len(s.outages),
            "messages_sent": c["sent"],
            "messages_delivered": c["delivered"],
            "messages_lost": c["lost_random"] + c["lost_range"] + c["lost_outage"],
            "lost_random": c["lost_random"],
            "lost_range": c["lost_range"],
            "lost_outage": c["lost_outage"],
            "coordination_sent": self.coord_counts["sent"],
            "coordination_delivered": self.coord_counts["delivered"],
            "coordination_lost": sum(v for k, v in self.coord_counts.items() if k.startswith("lost_")),
            "relay_switches": sum(self.relay_switches.values()),
            "relay_switches_by_uav": {str(k): v for k, v in sorted(self.relay_switches.items())},
        }


def scenario_radars(sc: Scenario) -> dict[str, tuple[np.ndarray, float]]:
    """Radar id -> (position ENU [m], detect range [m]) of the scenario's ``[threats]``
    (for datalink outages that name a jamming radar)."""
    threats = sc.section("threats")
    out: dict[str, tuple[np.ndarray, float]] = {}
    for r in threats.radars if threats is not None else ():
        out[r.id] = (np.asarray(r.position_enu_m, dtype=float), float(r.detect_range_m))
    return out


def scenario_datalink(sc: Scenario, ids: Iterable[int], rng: np.random.Generator | None) -> Datalink | None:
    """The fleet's :class:`Datalink` from ``[datalink]`` (None when omitted).

    Parameters
    ----------
    sc : Scenario
    ids : iterable of int
        Every UAV id.
    rng : numpy.random.Generator or None
        The run's generator (the link's stream is a fixed child of its seed; None: the
        scenario's seed).
    """
    spec = sc.section("datalink")
    if spec is None:
        return None
    base = rng if rng is not None else np.random.default_rng(sc.seed)
    return Datalink(spec, ids, link_rng(base), scenario_radars(sc))
