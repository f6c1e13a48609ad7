"""Sensors benchmark (issue 12): the throughput cost of tactical sensors for 32 aircraft.

(a) the fleet loop of ``bench_flight.py`` (32 aircraft on routes, guidance at 20 Hz, no
    telemetry) without ``[sensors]``;
(b) the same with ``[sensors] profile = "tactical"``: the JSBSim inner-loop ``<sensor>``
    components switched on and the fleet's Kalman navigation.

Both fleets fly in one process, tick by tick in alternation (a, b, a, b, ...), each tick's
wall time added to its side: the machine's load drifts alike over both (a shared 2-core
machine makes separate runs minutes apart incomparable). Prints
``throughput ratio b/a : X`` and ``overhead +X %`` (goal <= 10 %), from the wall clock, and the
same from this thread's CPU time (less sensitive to the other jobs of a shared machine). Run::

    python bench/bench_sensors.py [--sim-s 60]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_flight import scenario_raw  # noqa: E402

from uavsim.core.scenario import parse_scenario  # noqa: E402
from uavsim.flight.fleet import Fleet, RouteController  # noqa: E402
from uavsim.flight.navigation import setup_navigation  # noqa: E402


def _side(raw: dict, name: str):
    sc = parse_scenario(raw, Path(name))
    fleet = Fleet(sc)
    navigated = setup_navigation(sc, fleet, sc.seed) is not None
    return fleet, RouteController(fleet), navigated


def _tick(fleet: Fleet, ctl: RouteController, navigated: bool, t: float, dt: float) -> None:
    states = fleet.estimates(t) if navigated else fleet.states()
    fleet.step(ctl.commands(t, states, dt))


def alternate(
    a: tuple, b: tuple, tick: Callable[..., None], sim_s: float
) -> tuple[list[float], list[float], int]:
    """Fly sides ``a`` and ``b`` (``(fleet, ...)`` as ``tick`` takes them) tick by tick, swapping
    their order every tick so neither always runs on a warm cache.

    Returns the wall time [s] and the CPU time of this thread [s] spent in each side, and the
    aircraft-steps each side flew. The CPU time leaves out the time the thread waited while
    other processes had the core (on a shared machine the larger part of the wall-clock noise).
    """
    dt = a[0].guidance_dt_s
    n_ticks = int(round(sim_s / dt))
    wall = [0.0, 0.0]
    cpu = [0.0, 0.0]
    clock, cpu_clock = time.perf_counter, time.thread_time
    for k in range(n_ticks):
        t = k * dt
        for i, side in enumerate((a, b) if k % 2 == 0 else (b, a)):
            j = i if k % 2 == 0 else 1 - i
            t0, c0 = clock(), cpu_clock()
            tick(*side, t, dt)
            c1, t1 = cpu_clock(), clock()
            wall[j] += t1 - t0
            cpu[j] += c1 - c0
    return wall, cpu, len(a[0].members) * n_ticks * a[0].n_block


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=60.0, help="sim seconds")
    args = ap.parse_args()
    raw_a = scenario_raw(args.sim_s)
    raw_b = {**raw_a, "sensors": {"profile": "tactical"}}
    a = _side(raw_a, "bench32.toml")
    b = _side(raw_b, "bench32_sensors.toml")
    wall, cpu, steps = alternate(a, b, _tick, args.sim_s)
    nav = b[0].navigation
    worst = max(r["position_rms_m"] for r in nav.error_rms().values()) if nav is not None else 0.0
    crashed = [u for f in (a[0], b[0]) for u, m in f.members.items() if not m.alive]
    print(f"32 aircraft, {args.sim_s:.0f} s sim, ticks alternated; crashed {crashed or 'none'}")
    print(f"(a) fleet, no [sensors]    : {steps / wall[0]:12,.0f} steps/s")
    print(f"(b) fleet, tactical sensors: {steps / wall[1]:12,.0f} steps/s   worst estimate RMS {worst:.2f} m")
    print(f"throughput ratio b/a : {wall[0] / wall[1]:.3f}")
    print(f"overhead +{100.0 * (wall[1] / wall[0] - 1.0):.1f} %   (goal <= 10 %)")
    print(
        f"from CPU time: ratio b/a {cpu[0] / cpu[1]:.3f}, overhead +{100.0 * (cpu[1] / cpu[0] - 1.0):.1f} %"
    )


if __name__ == "__main__":
    main()
