"""Degradation benchmark (issue 12): formation and coordinated arrival against a worse datalink.

Part 1, the degradation table. Each row flies, with ``[datalink]`` set as ``--set`` would:

* ``formation_demo`` shortened to ``--formation-s`` (default 850 s: scattered assembly,
  then the straight legs and turns up to the shape change at 850 s; the wedge, member and
  leader losses are left out) -> the formation's straight-flight slot RMS [m] (summary
  ``formation.rms_slot_error_m``) and its separation events;
* ``mini_raid`` with two strikers per target (4 strike_uav, demand 2, as in
  tests/test_environment_slow.py) shortened to ``--raid-s`` (default 220 s: both strikes
  are over by ~190 s) -> the worst arrival spread over a target [s] (first crossings of
  the release circle, summary ``eta.*.arrival_spread_s``), and the coordination
  messages lost / re-sent.

Rows: packet loss 0, 10, 30, 50 % at zero latency, then latency 0.1, 0.3, 1.0 s without
loss (the 0 / 0 row is shared). Sensors ideal and still air, so the table isolates the link.

Part 2, the throughput cost of sensors + links for 32 aircraft: the fleet loop of
``bench_sensors.py`` (32 aircraft on racetracks, 20 Hz guidance) (a) without
``[sensors]`` / ``[datalink]`` and (b) with tactical sensors and a datalink (10 Hz
broadcast of each UAV's navigation estimate to the 31 others, 10 % loss, 200 ms latency),
ticks alternated in one process. Prints ``throughput ratio b/a : X`` and ``overhead +X %``
(goal <= 10 %) from the wall clock, then the same from this thread's CPU time. Run::

    python bench/bench_degradation.py [--formation-s 850] [--raid-s 220] [--sim-s 60] [--skip-table]
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from bench_flight import scenario_raw  # noqa: E402
from bench_sensors import alternate  # noqa: E402

from uavsim.core.scenario import parse_scenario  # noqa: E402
from uavsim.flight.datalink import scenario_datalink  # noqa: E402
from uavsim.flight.fleet import Fleet, RouteController  # noqa: E402
from uavsim.flight.navigation import setup_navigation  # noqa: E402
from uavsim.runner import run_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ROWS = [(0.0, 0.0), (0.1, 0.0), (0.3, 0.0), (0.5, 0.0), (0.0, 0.1), (0.0, 0.3), (0.0, 1.0)]


def _raw(name: str) -> dict:
    with open(ROOT / "scenarios" / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def _with_link(raw: dict, loss: float, latency: float, duration_s: float) -> dict:
    out = {**raw, "duration_s": duration_s}
    if loss > 0.0 or latency > 0.0:
        out["datalink"] = {"loss_rate": loss, "latency_s": latency}
    return out


def formation_row(loss: float, latency: float, duration_s: float) -> tuple[float, int]:
    raw = _with_link(_raw("formation_demo"), loss, latency, duration_s)
    for f in raw["formations"]:  # the shortened run keeps only the scripted events inside it
        f["changes"] = [c for c in f.get("changes", []) if c["t_s"] < duration_s]
        f["losses"] = [c for c in f.get("losses", []) if c["t_s"] < duration_s]
    s = run_scenario(parse_scenario(raw, ROOT / "scenarios" / "formation_demo.toml"))
    f = s["formation"]
    return float(f["rms_slot_error_m"]), int(f["separation_events"])


def raid_row(loss: float, latency: float, duration_s: float) -> tuple[float | None, str, int, int]:
    raw = _with_link(_raw("mini_raid"), loss, latency, duration_s)
    for a in raw["aircraft"]:
        if a["type"] == "strike_uav":
            a["count"] = 4
    for t in raw["targets"]:
        t["demand"] = 2
    s = run_scenario(parse_scenario(raw, ROOT / "scenarios" / "mini_raid.toml"))
    spreads = [e["arrival_spread_s"] for e in s["eta"].values() if e.get("arrival_spread_s") is not None]
    dl = s.get("datalink", {})
    co = dl.get("coordination", {})
    return (
        max(spreads) if spreads else None,
        f"{sum(e['n_arrived'] for e in s['eta'].values())}/{len(s['eta']) * 2}",
        int(dl.get("coordination_lost", 0)),
        int(co.get("orders_resent", 0)),
    )


def table(formation_s: float, raid_s: float) -> None:
    print(f"formation_demo to {formation_s:.0f} s; mini_raid (2 strikers/target) to {raid_s:.0f} s")
    print("loss %  latency ms | slot RMS m  sep events | spread s  arrived  coord lost  re-sent")
    # rows are independent runs: two worker processes (the machine has 2 cores)
    with ProcessPoolExecutor(max_workers=2) as pool:
        form = [pool.submit(formation_row, loss, lat, formation_s) for loss, lat in ROWS]
        raid = [pool.submit(raid_row, loss, lat, raid_s) for loss, lat in ROWS]
        results = [(f.result(), r.result()) for f, r in zip(form, raid)]
    for (loss, lat), ((rms, sep), (spread, arrived, lost, resent)) in zip(ROWS, results):
        sp = f"{spread:8.2f}" if spread is not None else "       -"
        print(
            f"{100 * loss:6.0f}  {1000 * lat:10.0f} | {rms:10.2f}  {sep:10d} | {sp}  {arrived:>7}  "
            f"{lost:10d}  {resent:7d}",
            flush=True,
        )


def _side(raw: dict, name: str):
    sc = parse_scenario(raw, Path(name))
    fleet = Fleet(sc)
    navigated = setup_navigation(sc, fleet, sc.seed) is not None
    link = scenario_datalink(sc, fleet.members, np.random.default_rng(sc.seed))
    return fleet, RouteController(fleet), navigated, link


def _tick(fleet, ctl, navigated, link, t: float, dt: float) -> None:
    states = fleet.estimates(t) if navigated else fleet.states()
    if link is not None:
        link.exchange(t, states)
    fleet.step(ctl.commands(t, states, dt))


def throughput(sim_s: float) -> None:
    raw_a = scenario_raw(sim_s)
    raw_b = {**raw_a, "sensors": {"profile": "tactical"}, "datalink": {"loss_rate": 0.1, "latency_s": 0.2}}
    a = _side(raw_a, "bench32.toml")
    b = _side(raw_b, "bench32_links.toml")
    wall, cpu, steps = alternate(a, b, _tick, sim_s)
    link = b[3]
    print(
        f"32 aircraft, {sim_s:.0f} s sim, ticks alternated; link: {link.summary()['messages_sent']} messages"
    )
    print(f"(a) fleet, no sensors/link    : {steps / wall[0]:12,.0f} steps/s")
    print(f"(b) tactical sensors + link   : {steps / wall[1]:12,.0f} steps/s")
    print(f"throughput ratio b/a : {wall[0] / wall[1]:.3f}")
    print(f"overhead +{100.0 * (wall[1] / wall[0] - 1.0):.1f} %   (goal <= 10 %)")
    print(
        f"from CPU time: ratio b/a {cpu[0] / cpu[1]:.3f}, overhead +{100.0 * (cpu[1] / cpu[0] - 1.0):.1f} %"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--formation-s", type=float, default=850.0, help="formation_demo sim seconds")
    ap.add_argument("--raid-s", type=float, default=220.0, help="mini_raid sim seconds")
    ap.add_argument("--sim-s", type=float, default=60.0, help="sim seconds of the throughput part")
    ap.add_argument("--skip-table", action="store_true", help="only the throughput part")
    args = ap.parse_args()
    if not args.skip_table:
        table(args.formation_s, args.raid_s)
    throughput(args.sim_s)


if __name__ == "__main__":
    main()
