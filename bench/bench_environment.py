"""Environment benchmark: the cost of wind + MIL-spec turbulence + servos against still air.

(a) still air: 16 ew_uav + 16 strike_uav on racetracks with full guidance (the fleet loop,
    :func:`uavsim.runner.run_scenario`, no telemetry), no ``[environment]`` section;
(b) the same 32 aircraft with ``[environment]`` (10 m/s wind, light Dryden turbulence from
    JSBSim's Milspec model, the wind set in every aircraft every guidance block) and
    ``[airframe_model]`` (servo actuators, post-stall aerodynamics, alpha limiter).

The two runs alternate ``--repeat`` times in one process (in the order a b, b a, a b, ...).
Prints the sim-seconds flown per CPU-second of this process after set-up (a shared machine's
load inflates wall time far more than CPU time) of each, the ratio of the bests, and
``throughput ratio b/a : X``, the median over the adjacent (a, b) pairs: on a loaded machine
the load drifts between runs (the best-of ratio moved between 0.79 and 1.10 in one hour on
2 shared cores), and a pair measured back to back sees nearly the same load (goal: b at most
10 % slower, X >= 0.90). Note that (a) also evaluates the switched-off servo and post-stall
components (they always run in the FCS / aerodynamics), so their cost relative to the build
before them is part of both. Run::

    python bench/bench_environment.py [--sim-s 30] [--repeat 7] [--turbulence-model field]

``--turbulence-model field`` measures the one shared turbulence field of the air mass
(:mod:`uavsim.flight.turbulence_field`, sampled for all aircraft every guidance tick) in
place of JSBSim's Milspec model.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_flight import scenario_raw  # noqa: E402

from uavsim.core.scenario import parse_scenario  # noqa: E402
from uavsim.runner import run_scenario  # noqa: E402


def one(sim_s: float, environment: bool, model: str = "dryden") -> float:
    raw = scenario_raw(sim_s)
    if environment:
        raw["environment"] = {
            "wind_speed_mps": 10.0,
            "wind_from_deg": 300.0,
            "turbulence": "light",
            "turbulence_model": model,
        }
        raw["airframe_model"] = {"actuators": "servo", "aerodynamics": "post_stall", "alpha_limiter": True}
    sc = parse_scenario(raw, Path("bench_environment.toml"))
    first: list[float] = []

    def on_tick(t_s: float, fleet: object) -> None:
        if not first:  # the clock starts after set-up (load, trim) and the first tick
            first.extend((time.process_time(), t_s))

    s = run_scenario(sc, on_tick=on_tick)
    cpu = time.process_time() - first[0]  # CPU time of this process: robust on a loaded machine
    flown = float(s["sim_time_s"]) - first[1]
    assert all(u["status"] == "ok" for u in s["uavs"]), "an aircraft was lost in the benchmark"
    return flown / cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--turbulence-model", choices=("dryden", "tustin", "field"), default="dryden")
    args = ap.parse_args()
    m = args.turbulence_model
    pairs: list[tuple[float, float]] = []
    for i in range(args.repeat):
        if i % 2 == 0:
            a = one(args.sim_s, False)
            b = one(args.sim_s, True, m)
        else:
            b = one(args.sim_s, True, m)
            a = one(args.sim_s, False)
        pairs.append((a, b))
    best_a = max(a for a, _ in pairs)
    best_b = max(b for _, b in pairs)
    ratios = sorted(b / a for a, b in pairs)
    print(f"32 aircraft, {args.sim_s:.0f} s of sim, {args.repeat} pairs, turbulence model {m}")
    print(f"(a) still air                      : {best_a:8.2f} sim-s per CPU-s (best)")
    print(f"(b) wind + light turbulence + servos: {best_b:7.2f} sim-s per CPU-s (best)")
    print(f"pair ratios b/a: {' '.join(f'{r:.3f}' for r in ratios)}; of the bests {best_b / best_a:.3f}")
    print(f"throughput ratio b/a : {statistics.median(ratios):.3f}")


if __name__ == "__main__":
    main()
