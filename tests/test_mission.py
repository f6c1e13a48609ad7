"""Mission end to end on the mini raid: allocation, ETA, re-planning, re-allocation, jamming.

References are the flown tracks (read back from run.mcap) and the scenario geometry, not
the mission controller's own bookkeeping.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS

from decision.threats import points_in_polygon
from uavsim.core.scenario import parse_scenario, read_toml
from uavsim.io.mcap_log import read_events, read_states
from uavsim.runner import WALL_TIME_FIELDS, run_scenario

MINI = SCENARIOS / "mini_raid.toml"


def _raw():
    return read_toml(MINI)


def _run(raw, tmp_path, name, **kw):
    sc = parse_scenario(raw, tmp_path / f"{name}.toml")
    out = tmp_path / name
    return run_scenario(sc, out_dir=out, **kw), out


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mini")
    s, out = _run(_raw(), tmp, "base")
    return s, out


def test_every_target_assigned_and_struck(base):
    s, out = base
    assert s["status"] == "completed"
    assert s["allocation"]["gap"] == 0.0 and s["allocation"]["objective"] == pytest.approx(
        s["allocation"]["milp_objective"], abs=1e-9
    )
    events = read_events(out / "run.mcap")
    explained = {e["uav_id"] for e in events if e["kind"] == "dropout"} | {x["uav"] for x in s["losses"]}
    for t in s["targets"]:
        assert t["assigned_uavs"], t
        for u in t["assigned_uavs"]:  # every assigned strike is flown, or its dropout explained
            assert (
                str(u) in t["arrival_times_s"]
                or u in explained
                or (t["destroyed"] and t["time_destroyed_s"] <= min(t["arrival_times_s"].values()))
            ), (t, u)
    kinds = {e["kind"] for e in events}
    assert {"allocation", "jammer_allocation", "route", "split", "eta", "weapon_released"} <= kinds


def test_strike_arrives_at_planned_time(base):
    """Single-striker targets: the flown arrival is within 2 s of the coordinated t_a."""
    s, _ = base
    for t in s["targets"]:
        planned = s["eta"][t["id"]]["planned_t_a_s"]
        for u, t_arr in t["arrival_times_s"].items():
            assert abs(t_arr - planned) <= 2.0, (t["id"], u, t_arr, planned)


def _inside_nfz(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    return points_in_polygon(points[:, :2], poly)


def test_no_uav_enters_the_no_fly_zone(base):
    _, out = base
    poly = np.array(_raw()["threats"]["no_fly"][0]["polygon_enu_m"])
    tracks = read_states(out / "run.mcap")
    assert len(tracks) == 6
    for uid, tr in tracks.items():
        assert not np.any(_inside_nfz(np.asarray(tr["pos_enu_m"]), poly)), uid
    # and the zone mattered: the T2 striker's direct line crosses it
    raw = _raw()
    ip = np.array(raw["mission"]["groups"][0]["ingress_point_enu_m"])
    t2 = np.array(raw["targets"][1]["position_enu_m"])
    line = ip[None, :2] + np.linspace(0, 1, 200)[:, None] * (t2[:2] - ip[:2])[None, :]
    assert np.any(_inside_nfz(line, poly))


def test_same_seed_same_summary(base, tmp_path):
    s1, _ = base
    s2, _ = _run(_raw(), tmp_path, "again")
    s2["scenario_file"] = s1["scenario_file"]  # the copy lives in another folder
    strip = lambda s: {k: v for k, v in s.items() if k not in WALL_TIME_FIELDS}  # noqa: E731
    assert strip(s1) == strip(s2)


def test_arrival_spread_two_strikers(tmp_path):
    """Two strikers on one target arrive together: spread <= 2 s from the flown tracks."""
    raw = _raw()
    raw["targets"] = [dict(raw["targets"][0], demand=2)]
    s, out = _run(raw, tmp_path, "pair")
    t = s["targets"][0]
    assert len(t["assigned_uavs"]) == 2
    tracks = read_states(out / "run.mcap")
    tgt = np.array(raw["targets"][0]["position_enu_m"])
    r_rel = raw["mission"]["release_range_m"]
    arrivals = []
    for u in t["assigned_uavs"]:  # first crossing of the release circle, interpolated
        tr = tracks[u]
        d = np.hypot(*(np.asarray(tr["pos_enu_m"])[:, :2] - tgt[:2]).T)
        k = int(np.argmax(d <= r_rel))
        assert d[k] <= r_rel
        ts = np.asarray(tr["t_s"])
        arrivals.append(np.interp(r_rel, [d[k], d[k - 1]], [ts[k], ts[k - 1]]))
    assert abs(arrivals[0] - arrivals[1]) <= 2.0, arrivals
    assert s["eta"]["T1"]["arrival_spread_s"] <= 2.0


def test_killed_striker_target_is_reallocated(base, tmp_path):
    s0, _ = base
    t1 = next(t for t in s0["targets"] if t["id"] == "T1")
    victim = t1["assigned_uavs"][0]
    raw = _raw()
    raw["events"] = [{"t_s": 90.0, "kind": "kill", "uav": victim}]
    s, out = _run(raw, tmp_path, "kill")
    assert {"uav": victim, "cause": "scripted loss", "t_s": 90.0} in s["losses"]
    t1 = next(t for t in s["targets"] if t["id"] == "T1")
    other = [u for u in t1["assigned_uavs"] if u != victim]
    assert other, t1  # T1 (the more valuable target) went to the surviving striker
    assert str(other[0]) in t1["arrival_times_s"]
    events = read_events(out / "run.mcap")
    assert any(e["kind"] == "reallocation" and abs(e["t_s"] - 90.0) < 0.06 for e in events)


def test_popup_no_fly_zone_is_avoided(base, tmp_path):
    """A zone closed on the T1 striker's planned route: re-planned in that tick, avoided."""
    s0, out0 = base
    striker = next(t for t in s0["targets"] if t["id"] == "T1")["assigned_uavs"][0]
    tgt = np.array(_raw()["targets"][0]["position_enu_m"])
    tr0 = read_states(out0 / "run.mcap")[striker]
    # centre the zone on the old flown track, 1.5 km before the target (on the way in)
    t_arr = next(t for t in s0["targets"] if t["id"] == "T1")["arrival_times_s"][str(striker)]
    pos = np.asarray(tr0["pos_enu_m"])[np.asarray(tr0["t_s"]) <= t_arr]
    d = np.hypot(*(pos[:, :2] - tgt[:2]).T)
    c = pos[int(np.argmin(np.abs(d - 1500.0)))][:2]
    poly = [
        [c[0] - 300, c[1] - 300],
        [c[0] + 300, c[1] - 300],
        [c[0] + 300, c[1] + 300],
        [c[0] - 300, c[1] + 300],
    ]
    t_pop = 80.0
    raw = _raw()
    raw["events"] = [{"t_s": t_pop, "kind": "popup_threat", "no_fly": {"id": "POP", "polygon_enu_m": poly}}]
    s, out = _run(raw, tmp_path, "popup")
    events = read_events(out / "run.mcap")
    replans = [e for e in events if e["kind"] == "replan" and e["uav_id"] == striker]
    assert replans and abs(replans[0]["t_s"] - t_pop) < 0.051  # within one guidance tick
    tr = read_states(out / "run.mcap")[striker]
    ts, p = np.asarray(tr["t_s"]), np.asarray(tr["pos_enu_m"])
    assert not np.any(_inside_nfz(p[ts >= t_pop], np.array(poly)))
    assert str(striker) in next(t for t in s["targets"] if t["id"] == "T1")["arrival_times_s"]


@pytest.mark.slow  # six mini_raid runs (39 s): with the slow set, to keep the quick suite in 10 minutes
def test_jamming_reduces_losses(tmp_path):
    lost = {True: 0, False: 0}
    for jam in (True, False):
        for seed in (1, 2, 3):
            raw = _raw()
            raw["engagement"]["jamming"] = jam
            sc = parse_scenario(raw, tmp_path / "jam.toml")
            lost[jam] += len(run_scenario(sc, seed=seed)["losses"])
    assert lost[True] < lost[False], lost


def test_low_fuel_striker_is_kept_out_of_the_strike_and_sent_home(tmp_path):
    """A striker with almost no fuel: its range makes every target infeasible for it in the
    allocation (the range constraint), and the low-fuel check sends it home."""
    raw = _raw()
    strike = raw["aircraft"][1]
    low = dict(strike, count=1, fuel_fraction=0.006, position_enu_m=[-5180.0, -160.0, 2000.0])
    raw["aircraft"] = [raw["aircraft"][0], dict(strike, count=1), low]
    s, out = _run(raw, tmp_path, "fuel")
    uid = 6  # the low-fuel striker (ids in file order)
    assert uid not in {u for u, _ in s["allocation"]["pairs"]} and 5 in {
        u for u, _ in s["allocation"]["pairs"]
    }
    events = read_events(out / "run.mcap")
    low_fuel = [e for e in events if e["kind"] == "low_fuel" and e["uav_id"] == uid]
    assert low_fuel and 60.0 <= low_fuel[0]["t_s"] < 150.0  # checked from 60 s on
    assert any(e["kind"] == "egress" and e["uav_id"] == uid and "low fuel" in e["text"] for e in events)
    assert {u["id"]: u["status"] for u in s["uavs"]}[uid] in ("returned", "ok")


def _run_with_gcs_rtl(tmp_path, monkeypatch, uid: int, t_cmd: float):
    """mini_raid with a GCS RTL for ``uid`` arriving at ``t_cmd`` through the real telemetry
    (MAVLink link to a port nobody listens on; the command is injected at the link)."""
    import uavsim.runner as runner
    from uavsim.io.mavlink_link import GcsCommand

    make = runner._make_telemetry

    def with_rtl(*a, **kw):
        tel = make(*a, **kw)
        take, sent = tel.link.take_commands, []

        def take_commands():
            got = take()
            if not sent and tel._t_last >= t_cmd:
                sent.append(1)
                got = [*got, GcsCommand(uid, "rtl", (0.0, 0.0, 0.0, 0.0))]
            return got

        tel.link.take_commands = take_commands
        return tel

    monkeypatch.setattr(runner, "_make_telemetry", with_rtl)
    sc = parse_scenario(_raw(), tmp_path / "rtl.toml")
    out = tmp_path / "rtl"
    return run_scenario(sc, out_dir=out, gcs_url="udpout:127.0.0.1:9"), out


@pytest.fixture(scope="module")
def rtl_run(base, tmp_path_factory):
    """The T1 striker of the base run sent home by the GCS after the split, before its strike."""
    s0, _ = base
    victim = next(t for t in s0["targets"] if t["id"] == "T1")["assigned_uavs"][0]
    mp = pytest.MonkeyPatch()
    try:
        s, out = _run_with_gcs_rtl(tmp_path_factory.mktemp("rtl"), mp, victim, 100.0)
    finally:
        mp.undo()
    return victim, s, out


def test_gcs_rtl_striker_is_not_given_its_own_target_again(rtl_run):
    """Issue 13 defect: 'UAV 6 aborted (GCS command) before striking T1: ... UAV 6 -> T1'."""
    victim, s, out = rtl_run
    events = read_events(out / "run.mcap")
    realloc = [e for e in events if e["kind"] == "reallocation" and f"UAV {victim} aborted" in e["text"]]
    assert realloc, [e["text"] for e in events if e["kind"] == "reallocation"]
    assert f"UAV {victim} ->" not in realloc[0]["text"]
    t1 = next(t for t in s["targets"] if t["id"] == "T1")
    assert str(victim) not in t1["arrival_times_s"]
    others = [u for u in t1["assigned_uavs"] if u != victim]
    assert others and str(others[0]) in t1["arrival_times_s"]  # the other striker went for T1


def test_event_times_never_go_backwards_and_gcs_command_is_counted(rtl_run):
    """Issue 13 defect: the gcs_command event was stamped after the events it caused but
    written before them, and summary.events did not count it."""
    victim, s, out = rtl_run
    events = read_events(out / "run.mcap")
    ts = [e["t_s"] for e in events]
    assert all(b >= a for a, b in zip(ts, ts[1:])), [
        (e["t_s"], e["kind"]) for e in events if e["t_s"] >= 99.0
    ][:8]
    k = next(i for i, e in enumerate(events) if e["kind"] == "gcs_command")
    caused = [
        e
        for e in events[k + 1 :]
        if e["kind"] in ("reallocation", "egress") and e["t_s"] <= events[k]["t_s"] + 0.051
    ]
    assert caused and all(e["t_s"] == events[k]["t_s"] for e in caused)
    assert s["events"].get("gcs_command") == 1
    from collections import Counter

    assert dict(sorted(Counter(e["kind"] for e in events).items())) == s["events"]


def test_reattack_with_two_munitions_strikes_the_missed_target_again(base, tmp_path):
    """Issue 15 item 5 on mini_raid: the base run misses T2 (seed 7). With two munitions per
    striker the miss is assessed, T2 is re-attacked in a second wave with a coordinated
    arrival, and the flown second arrival is at its target."""
    s0, _ = base
    missed = [t["id"] for t in s0["targets"] if not t["destroyed"]]
    assert missed, "the base run must miss a target for this test"
    raw = _raw()
    raw["mission"]["munitions"] = 2
    raw["mission"]["bda_delay_s"] = 15.0
    raw["duration_s"] = 480.0  # the turn-back round the defences takes ~3 min
    raw["mission"]["strike_deadline_s"] = 470.0
    s, out = _run(raw, tmp_path, "reattack")
    events = read_events(out / "run.mcap")
    waves = [e for e in events if e["kind"] == "reattack" and "wave" in e["text"]]
    assert waves, [e["text"] for e in events if e["kind"] in ("reattack", "target_missed")]
    t = next(t for t in s["targets"] if t["id"] == waves[0]["data"]["target"])
    assert t["reattacks"][0]["wave"] == 1 and t["reattacks"][0]["planned_t_a_s"] is not None
    rel = [e for e in events if e["kind"] == "weapon_released" and t["id"] in e["text"]]
    assert len(rel) >= 2  # the first pass and the re-attack both released
    first = next(e for e in events if e["kind"] == "target_missed" and t["id"] in e["text"])
    assert waves[0]["t_s"] >= first["t_s"] + 15.0 - 0.051  # after the BDA delay
    wave = t["reattacks"][0]
    assert wave["arrival_times_s"], wave  # flown back to the release circle
    u, t_arr = next(iter(wave["arrival_times_s"].items()))
    assert abs(t_arr - wave["planned_t_a_s"]) <= 2.0  # at its coordinated t_a (eqs. 1-6)
    assert s["status"] == "completed"
