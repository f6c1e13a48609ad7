"""Datalink model (rate, range, latency, loss, outages) and the formation's relay over it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from formation_kin import KinRouteTracker, kin_fleet, kin_hand_over, run_kin
from scipy.stats import binomtest

from uavsim.core.errors import UserError
from uavsim.core.sections import SectionError, parse_spec
from uavsim.core.specs.datalink import DatalinkSpec
from uavsim.core.state import UAVState
from uavsim.flight.datalink import Datalink, link_rng
from uavsim.formation.controller import FormationController, GroupSpec
from uavsim.formation.geometry import FormationParams, slot_position
from uavsim.formation.shapes import ShapeSpec


def _states(pos: dict[int, tuple], t: float = 0.0, vel=(40.0, 0.0, 0.0)) -> dict[int, UAVState]:
    return {
        u: UAVState(t_s=t, pos_enu_m=np.array(p, float), vel_enu_mps=np.array(vel, float))
        for u, p in pos.items()
    }


def _spec(**kw) -> DatalinkSpec:
    return parse_spec(DatalinkSpec, kw, "datalink")


def test_spec_validation_one_line_errors():
    assert _spec().stale_after_s == pytest.approx(0.5)  # 5 periods at 10 Hz
    for table, key in [
        ({"loss_rate": 1.5}, "datalink.loss_rate"),
        ({"rate_hz": 0}, "datalink.rate_hz"),
        ({"outages": [{"start_s": 5, "end_s": 4}]}, "datalink.outages[0].end_s"),
        (
            {"outages": [{"start_s": 1, "end_s": 4, "center_enu_m": [0, 0, 0]}]},
            "datalink.outages[0].radius_m",
        ),
        ({"latency": 1}, "datalink.latency"),
    ]:
        with pytest.raises(SectionError) as e:
            parse_spec(DatalinkSpec, table, "datalink")
        assert e.value.key == key
    with pytest.raises(UserError, match="radar 'R9'"):
        Datalink(
            _spec(outages=[{"start_s": 0, "end_s": 1, "radar": "R9"}]),
            [1, 2],
            link_rng(np.random.default_rng(0)),
        )


def test_rate_latency_and_dead_reckoning():
    link = Datalink(_spec(rate_hz=2.0, latency_s=0.25), [1, 2], link_rng(np.random.default_rng(0)))
    got = []
    for k in range(21):  # 0 .. 2 s at 10 Hz
        t = 0.1 * k
        link.exchange(t, _states({1: (40.0 * t, 0, 1000), 2: (0, 100, 1000)}, t))
        m = link.last(2, 1)
        got.append(None if m is None else (round(m.t_sent_s, 6), round(m.t_recv_s, 6)))
    # Sent every 0.5 s, received on the first tick at or after send + 0.25 s.
    assert got[2] is None and got[3] == (0.0, 0.3) and got[8] == (0.5, 0.8) and got[20] == (1.5, 1.8)
    est = link.estimate(2, 1, 2.0)
    assert est is not None and est.pos_enu_m[0] == pytest.approx(40.0 * 1.5 + 40.0 * 0.5)
    assert link.fresh(2, 1, 2.0) and not link.fresh(2, 1, 1.5 + 0.25 + 5 / 2.0 + 0.01)


def test_loss_rate_matches_binomial_and_is_seeded():
    def run(seed):
        link = Datalink(_spec(rate_hz=10.0, loss_rate=0.1), [1, 2, 3], link_rng(np.random.default_rng(seed)))
        for k in range(2000):
            link.exchange(0.1 * k, _states({1: (0, 0, 0), 2: (0, 50, 0), 3: (0, 100, 0)}))
        return link.counts

    c = run(7)
    assert c["sent"] == 2000 * 6 and c["lost_random"] + c["delivered"] == c["sent"]
    assert binomtest(c["lost_random"], c["sent"], 0.1).pvalue > 1e-3
    assert run(7) == c and run(8) != c
    # The link's stream is a child of the run's seed: it draws nothing from the run generator.
    rng = np.random.default_rng(7)
    link_rng(rng)
    assert rng.random() == np.random.default_rng(7).random()


def test_range_and_outages():
    link = Datalink(
        _spec(
            range_m=1000.0,
            outages=[
                {"start_s": 1.0, "end_s": 2.0, "uavs": [3]},
                {"start_s": 3.0, "end_s": 4.0, "radar": "R1"},
            ],
        ),
        [1, 2, 3],
        link_rng(np.random.default_rng(0)),
        radars={"R1": (np.array([0.0, 5000.0, 0.0]), 600.0)},
    )
    pos = {1: (0, 0, 0), 2: (0, 900, 0), 3: (0, 4800, 0)}  # 3 out of 1's and 2's range
    link.exchange(0.0, _states(pos))
    assert link.last(2, 1) is not None and link.last(3, 1) is None and link.counts["lost_range"] == 4
    pos[3] = (0, 500, 0)
    link.exchange(1.5, _states(pos))  # 3's radio out: nothing to or from it
    assert link.last(3, 1) is None and link.counts["lost_outage"] == 4
    link.exchange(2.5, _states(pos))
    assert link.last(3, 1).t_sent_s == 2.5
    pos[3] = (0, 4700, 0)  # within 600 m of the jamming radar R1, 1 and 2 far from it
    link.exchange(3.5, _states(pos))
    assert link.last(3, 1).t_sent_s == 2.5 and link.counts["lost_outage"] == 8
    s = link.summary()
    assert s["messages_lost"] == s["lost_range"] + s["lost_outage"] + s["lost_random"]


def test_coordination_message_last_one_wins():
    link = Datalink(_spec(latency_s=0.2), [1, 2, 3], link_rng(np.random.default_rng(0)))
    pos = _states({1: (0, 0, 0), 2: (0, 50, 0), 3: (0, 100, 0)})
    link.exchange(0.0, pos)
    link.post(0.0, 1, "alloc", {"T1": 5}, pos)
    assert link.inbox(1, "alloc").payload == {"T1": 5} and link.inbox(2, "alloc") is None
    link.exchange(0.2, pos)
    assert link.inbox(2, "alloc").payload == {"T1": 5}
    link2 = Datalink(
        _spec(outages=[{"start_s": 0.9, "end_s": 2.0, "uavs": [3]}]),
        [1, 2, 3],
        link_rng(np.random.default_rng(0)),
    )
    link2.post(0.5, 1, "t_a", 100.0, pos)
    link2.post(1.0, 1, "t_a", 120.0, pos)  # 3 misses the update: it keeps acting on 100 s
    assert link2.inbox(2, "t_a").payload == 120.0 and link2.inbox(3, "t_a").payload == 100.0


# ---------------------------------------------------------------- the formation over the link


class DropLink:
    """A perfect link, except that ``victim`` does not hear ``lost`` in [t0, t1)."""

    def __init__(self, victim: int, lost: int, t0: float, t1: float):
        self.victim, self.lost, self.t0, self.t1 = victim, lost, t0, t1
        self.states: dict[int, UAVState] = {}
        self.heard: dict[tuple[int, int], UAVState] = {}
        self.switches: list[tuple[int, int]] = []
        self.t = 0.0

    def exchange(self, t_s, states):
        self.t = t_s
        for r in states:
            for s, st in states.items():
                if not (r == self.victim and s == self.lost and self.t0 <= t_s < self.t1):
                    self.heard[(r, s)] = st

    def fresh(self, r, s, t_s):
        return r == s or ((r, s) in self.heard and t_s - self.heard[(r, s)].t_s <= 0.5)

    def estimate(self, r, s, t_s, stale_ok=False):
        st = self.heard.get((r, s))
        if st is None or (not stale_ok and not self.fresh(r, s, t_s)):
            return None
        return UAVState(
            t_s=t_s,
            pos_enu_m=st.pos_enu_m + st.vel_enu_mps * (t_s - st.t_s),
            vel_enu_mps=st.vel_enu_mps,
            roll_rad=st.roll_rad,
            course_rad=st.course_rad,
            groundspeed_mps=st.groundspeed_mps,
            airspeed_mps=st.airspeed_mps,
        )

    def note_relay_switch(self, uid):
        self.switches.append((uid, round(self.t, 3)))


def test_wingman_whose_leader_drops_out_for_20s_relays_on_its_neighbour():
    """Wedge of 5 on a straight route, formed. Wingman 4 (second rank, right) stops hearing
    the leader for 20 s: it switches its reference to the neighbour nearest its slot among
    those nearer the leader (2, the first-rank right slot), keeps its slot within a few
    metres, nobody comes closer than the separation threshold, and it goes back to the
    leader when it hears it again."""
    kinds = {i: "ew_uav" for i in range(1, 6)}
    shape = ShapeSpec("wedge", 60.0, 60.0)
    params = FormationParams(v_min_mps=30.0, v_max_mps=55.0)
    route = np.array([[0.0, 0.0, 1000.0], [60000.0, 0.0, 1000.0]])
    # Start on the slots (leader heading east): wedge slot k = (D_w, D_f) -> ENU (-D_f, -D_w).
    from uavsim.formation.shapes import shape_offsets

    off = shape_offsets(shape, 5)
    starts = {i + 1: (-off[i, 1], -off[i, 0], 1000.0, 0.0) for i in range(5)}
    acs, aps = kin_fleet(starts)
    link = DropLink(victim=4, lost=1, t0=60.0, t1=80.0)
    group = GroupSpec("g", 1, kinds, shape, params)
    ctl = FormationController(
        group, aps, KinRouteTracker(aps[1], route, 40.0), hand_over=kin_hand_over(aps), link=link
    )
    slot_of_4 = ctl.slots if ctl.slots else None
    err4, dmin, refs = [], [], []

    def on_tick(t):
        st = {u: a.state(t) for u, a in acs.items()}
        lead = st[1]
        err4.append(
            (
                t,
                float(
                    np.linalg.norm(
                        st[4].pos_enu_m - slot_position(lead.pos_enu_m, lead.course_rad, ctl.slots[4])
                    )
                ),
            )
        )
        p = np.array([a.p for a in acs.values()])
        d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(5) * 1e9
        dmin.append(float(d.min()))
        refs.append((round(t, 3), ctl.guide.reference.get(4)))

    run_kin(ctl, acs, 140.0, on_tick=on_tick)
    assert slot_of_4 is None  # slots are made on the first tick
    # Which wingman holds the first-rank right slot: the one 4 must relay on.
    first_right = min(
        (m for m in (2, 3, 5) if ctl.slots[m].d_w_m * ctl.slots[4].d_w_m > 0),
        key=lambda m: ctl.slots[m].d_f_m,
    )
    during = {r for t, r in refs if 61.0 <= t < 80.0}
    assert during == {first_right}
    assert {r for t, r in refs if t >= 81.0} == {1}  # re-joined on the leader
    assert [u for u, _ in link.switches] == [4, 4]
    assert 60.0 < link.switches[0][1] < 61.0 and 80.0 <= link.switches[1][1] < 80.5
    assert max(e for t, e in err4 if 40.0 <= t <= 140.0) < 5.0
    assert min(dmin) > 0.5 * 60.0
    assert math.isfinite(sum(e for _, e in err4))


def test_mission_formation_flies_over_the_datalink(tmp_path):
    """A mission's formation groups form over [datalink] (set with --set although the file omits it)."""
    from conftest import SCENARIOS

    from uavsim.runner import run_scenario

    over = {"duration_s": 60.0, "datalink.loss_rate": 0.3, "datalink.latency_s": 0.3, "datalink.rate_hz": 5.0}
    s = run_scenario(SCENARIOS / "mini_raid.toml", overrides=over)
    dl = s["datalink"]
    assert dl["messages_sent"] > 0 and dl["messages_lost"] > 0
    # the loss rate the link applied is the one asked for (binomial bounds, 4 sigma)
    n, k = dl["messages_sent"], dl["lost_random"]
    assert abs(k / n - 0.3) < 4 * (0.3 * 0.7 / n) ** 0.5
    assert all(u["status"] != "crashed" for u in s["uavs"])


class _PairLink:
    """Scalar reference of the radio rules, one (sender, receiver) pair at a time: the
    per-pair code the array-held :class:`Datalink` replaced (issue 17), kept here as its check.

    Same stream discipline as the documented rule: each sender whose radio is up draws one
    uniform per live UAV of the transmission, in id order, before range and outages apply.
    """

    def __init__(self, spec: DatalinkSpec, ids, rng, outages):
        self.spec, self.ids, self.rng, self.outages = spec, sorted(ids), rng, outages
        self.last: dict[tuple[int, int], tuple[float, float, object]] = {}
        self.queue: list[tuple[float, float, list[tuple[int, object, int]]]] = []
        self.counts = dict.fromkeys(("sent", "delivered", "lost_random", "lost_range", "lost_outage"), 0)
        self.n_sent = 0

    def _down(self, t, u, p):
        for start, end, who, center, radius in self.outages:
            if start <= t < end and (who is None or u in who):
                if center is None or float(np.sum((p - center) ** 2)) <= radius**2:
                    return True
        return False

    def exchange(self, t, states):
        if t + 1e-9 >= self.n_sent / self.spec.rate_hz:
            self.n_sent = math.floor((t + 1e-9) * self.spec.rate_hz) + 1
            live = [u for u in self.ids if u in states and states[u].status == "ok"]
            down = {u: self._down(t, u, states[u].pos_enu_m) for u in live}
            rng_m = self.spec.range_m if self.spec.range_m > 0.0 else math.inf
            out = []
            for s in live:
                self.counts["sent"] += len(live) - 1
                if down[s]:
                    self.counts["lost_outage"] += len(live) - 1
                    continue
                draws = self.rng.random(len(live)) if self.spec.loss_rate > 0.0 else None
                for j, r in enumerate(live):
                    if r == s:
                        continue
                    if down[r]:
                        self.counts["lost_outage"] += 1
                    elif float(np.sum((states[r].pos_enu_m - states[s].pos_enu_m) ** 2)) > rng_m**2:
                        self.counts["lost_range"] += 1
                    elif draws is not None and draws[j] < self.spec.loss_rate:
                        self.counts["lost_random"] += 1
                    else:
                        out.append((s, states[s], r))
            if out:
                self.queue.append((t + self.spec.latency_s, t, out))
        while self.queue and self.queue[0][0] <= t + 1e-9:
            _, t_sent, out = self.queue.pop(0)
            for s, payload, r in out:
                self.last[(r, s)] = (t_sent, t, payload)
            self.counts["delivered"] += len(out)


@pytest.mark.parametrize("range_m", [0.0, 2500.0])
def test_array_link_equals_the_pair_by_pair_reference(range_m):
    # 24 UAVs flying apart and together, two of them crashing, a jamming disc and a radio
    # failure, 10 % loss: every (receiver, sender) record and every count agree.
    spec = _spec(
        rate_hz=10.0,
        latency_s=0.2,
        loss_rate=0.1,
        range_m=range_m,
        outages=[
            {"start_s": 3.0, "end_s": 6.0, "center_enu_m": [0.0, 0.0, 1000.0], "radius_m": 1500.0},
            {"start_s": 7.0, "end_s": 9.0, "uavs": [3, 8]},
        ],
    )
    ref_outages = [(3.0, 6.0, None, np.array([0.0, 0.0, 1000.0]), 1500.0), (7.0, 9.0, {3, 8}, None, 0.0)]
    ids = list(range(1, 25))
    link = Datalink(spec, ids, link_rng(np.random.default_rng(11)))
    ref = _PairLink(spec, ids, link_rng(np.random.default_rng(11)), ref_outages)
    rng = np.random.default_rng(5)
    p0 = rng.uniform(-3000.0, 3000.0, (len(ids), 3)) * [1.0, 1.0, 0.0] + [0.0, 0.0, 1000.0]
    v = rng.uniform(-40.0, 40.0, (len(ids), 3)) * [1.0, 1.0, 0.0]
    for k in range(240):  # 12 s at 20 Hz
        t = 0.05 * k
        states = {
            u: UAVState(
                t_s=t,
                pos_enu_m=p0[i] + v[i] * t,
                vel_enu_mps=v[i],
                status="crashed" if (u == 5 and t > 4.0) or (u == 17 and t > 8.0) else "ok",
            )
            for i, u in enumerate(ids)
        }
        link.exchange(t, states)
        ref.exchange(t, states)
        if k % 10 == 9:
            for r in ids:
                for s in ids:
                    if r == s:
                        continue
                    m, want = link.last(r, s), ref.last.get((r, s))
                    assert (m is None) == (want is None), (t, r, s)
                    if m is not None:
                        assert (m.t_sent_s, m.t_recv_s) == want[:2] and m.payload is want[2]
                        assert link.fresh(r, s, t) == (t - want[0] <= spec.stale_after_s)
    assert link.counts == ref.counts
    assert ref.counts["lost_random"] > 0 and ref.counts["lost_outage"] > 0
    assert (ref.counts["lost_range"] > 0) == (range_m > 0.0)
