"""Flight-core benchmark: the fleet loop against bare JSBSim, measured side by side.

(a) bare JSBSim: 16 ew_uav + 16 strike_uav (``--per-type N``: N of each), trimmed, fixed controls, stepped in blocks of
    one guidance period (the same dt and block length as the fleet loop);
(b) the fleet loop (:func:`uavsim.runner.run_scenario`) flying the same aircraft on
    routes with full guidance (outer loops at 20 Hz), no telemetry;
(c) the I/O floor: (a) plus only the JSBSim calls no Python loop around it can avoid, once
    per aircraft and guidance tick: the three command writes and the reads of the state
    properties (all of ``STATE_PROPS``, and the 12 that route guidance and the crash checks
    use), with no Python work on the values. ``c/a`` bounds what any Python fleet loop
    around these FDMs can reach, however its guidance is written.

Prints JSBSim steps/s for (a) and (b), the ratio b/a (goal >= 0.90), the floor c/a, the
real-time factors of (a) and (b) on one core (goal for (b) >= 25x at 32 aircraft) and peak
RSS. The same ratio is also given
from process CPU time (``b/a from CPU time``): on a machine shared with other jobs the wall-clock
rates of (a) and (b) can differ by 2x between consecutive runs, CPU time much less. Run::

    python bench/bench_flight.py [--sim-s 120] [--repeat 3] [--per-type 16]
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

from uavsim.core.scenario import parse_scenario
from uavsim.core.state import Commands
from uavsim.flight.airframe import Airframe
from uavsim.flight.jsbsim_state import STATE_PROPS
from uavsim.runner import run_scenario

N_PER_TYPE = 16
SPEED_MPS = 40.0


def scenario_raw(sim_s: float, per_type: int = N_PER_TYPE) -> dict:
    """``2 * per_type`` aircraft (32 by default) on parallel racetracks 300 m apart, 2000 m up
    (same for (a), (b) and (c))."""
    aircraft = []
    for i in range(2 * per_type):
        typ = "ew_uav" if i < per_type else "strike_uav"
        y = 300.0 * i
        aircraft.append(
            {
                "type": typ,
                "position_enu_m": [0.0, y, 2000.0],
                "heading_deg": 0.0,
                "speed_mps": SPEED_MPS,
                "route": "track",
                "route_offset_enu_m": [0.0, y, 0.0],
            }
        )
    return {
        "name": "bench32",
        "duration_s": sim_s,
        "seed": 1,
        "origin": {"lat_deg": 40.1, "lon_deg": 98.4},
        "routes": {
            "track": {
                "speed_mps": SPEED_MPS,
                "loop": True,
                "waypoints_enu_m": [
                    [500.0, 0.0, 2000.0],
                    [8000.0, 0.0, 2000.0],
                    [8000.0, 150.0, 2050.0],
                    [500.0, 150.0, 2050.0],
                ],
            }
        },
        "aircraft": aircraft,
    }


def trimmed_airframes(sc) -> list[Airframe]:
    """One airframe per aircraft of ``sc``, trimmed where the scenario starts it."""
    out = []
    for spec in sc.aircraft:
        af = Airframe(spec.type, sc.origin, dt_s=sc.dt_s)
        af.trim(spec.position_enu_m, spec.heading_rad, spec.speed_mps)
        out.append(af)
    return out


def bare(sc, sim_s: float) -> float:
    """JSBSim steps/s (wall clock) for the scenario's aircraft with fixed controls (no guidance)."""
    return bare_rates(sc, sim_s)[0]


def bare_rates(sc, sim_s: float) -> tuple[float, float]:
    """JSBSim steps per wall-clock second and per CPU second, fixed controls (no guidance)."""
    afs = []
    for af in trimmed_airframes(sc):
        af.set_commands(Commands(1.0, 0.0, af.trim_throttle))
        afs.append(af._fdm)  # the bare FDM: what JSBSim alone costs
    n_block = sc.steps_per_guidance
    n_ticks = int(round(sim_s * sc.guidance_hz))
    t0 = time.perf_counter()
    c0 = time.process_time()
    for _ in range(n_ticks):
        for fdm in afs:
            run = fdm.run
            for _ in range(n_block):
                run()
    cpu = time.process_time() - c0
    wall = time.perf_counter() - t0
    steps = len(afs) * n_ticks * n_block
    return steps / wall, steps / cpu


# The state properties route guidance and the crash checks cannot do without (positions,
# velocities, attitude, roll rate, airspeed, alpha, AGL): a lower bound on the reads.
GUIDANCE_PROPS = 12


def io_floor(sc, sim_s: float, n_reads: int) -> float:
    """(c): the share of bare stepping in bare stepping plus the unavoidable I/O.

    Per guidance tick, all aircraft get three command writes, then their JSBSim block, then
    ``n_reads`` state-property reads; the writes-and-reads and the stepping are timed apart
    in the same ticks, so a change of machine load between them cancels. Returns
    ``t_step / (t_step + t_io)``: the ratio b/a a fleet loop that did nothing but this I/O
    would reach.
    """
    afs = [
        (af._fdm.run, af._cmd_setters, af._state_getters[:n_reads], af.trim_throttle)
        for af in trimmed_airframes(sc)
    ]
    n_block = sc.steps_per_guidance
    n_ticks = int(round(sim_s * sc.guidance_hz))
    clock = time.perf_counter
    t_io = t_step = 0.0
    for _ in range(n_ticks):
        t0 = clock()
        for _, (set_nz, set_p, set_thr), _, thr in afs:
            set_nz(1.0)
            set_p(0.0)
            set_thr(thr)
        t1 = clock()
        for run, _, _, _ in afs:
            for _ in range(n_block):
                run()
        t2 = clock()
        for _, _, getters, _ in afs:
            for g in getters:
                g()
        t3 = clock()
        t_io += (t1 - t0) + (t3 - t2)
        t_step += t2 - t1
    return t_step / (t_step + t_io)


class TickClock:
    """``on_tick`` hook of :func:`run_scenario`: CPU time of the flying part (from the first
    tick's end to the last one's), which excludes the trim as (a) does."""

    def __init__(self) -> None:
        self.first = self.last = 0.0
        self.ticks = 0

    def __call__(self, t_s: float, fleet_: object) -> None:
        now = time.process_time()
        if self.ticks == 0:
            self.first = now
        self.last = now
        self.ticks += 1

    def cpu_s(self) -> float:
        """CPU seconds of ticks 2..n."""
        return self.last - self.first


def fleet(sc, sim_s: float) -> tuple[float, float, dict]:
    """(steps/s, wall [s] of the flying part, summary) for the full fleet loop."""
    rate, wall, _, summary = fleet_rates(sc, sim_s)
    return rate, wall, summary


def fleet_rates(sc, sim_s: float) -> tuple[float, float, float, dict]:
    """(steps per wall s, wall [s] of the flying part, steps per CPU s, summary)."""
    clock = TickClock()
    summary = run_scenario(sc, on_tick=clock)
    wall = summary["wall_time_s"] - summary["setup_wall_s"]  # flying only, as in (a)
    steps = len(sc.aircraft) * round(summary["sim_time_s"] / sc.dt_s)
    cpu_steps = len(sc.aircraft) * sc.steps_per_guidance * (clock.ticks - 1)
    return steps / wall, wall, cpu_steps / max(clock.cpu_s(), 1e-9), summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=120.0, help="sim seconds per measurement")
    ap.add_argument("--repeat", type=int, default=3, help="alternating repeats (best of)")
    ap.add_argument(
        "--per-type",
        type=int,
        default=N_PER_TYPE,
        help="aircraft of each of the two types (default 16: 32 in all)",
    )
    args = ap.parse_args()
    sc = parse_scenario(scenario_raw(args.sim_s, args.per_type), Path("bench32.toml"))
    n_ac = len(sc.aircraft)
    best_a = best_b = best_ca = best_cb = 0.0
    floors: dict[int, list[float]] = {len(STATE_PROPS): [], GUIDANCE_PROPS: []}
    rtf = 0.0
    for _ in range(args.repeat):
        a, ca = bare_rates(sc, args.sim_s)
        for n_reads, ratios in floors.items():
            ratios.append(io_floor(sc, args.sim_s, n_reads))
        b, wall_b, cb, summary = fleet_rates(sc, args.sim_s)
        best_a, best_b = max(best_a, a), max(best_b, b)
        best_ca, best_cb = max(best_ca, ca), max(best_cb, cb)
        rtf = max(rtf, summary["sim_time_s"] / wall_b)
        crashed = [u["id"] for u in summary["uavs"] if u["status"] != "ok"]
        print(
            f"  run: bare {a:,.0f} steps/s   fleet {b:,.0f} steps/s   ratio {b / a:.3f}   "
            f"cpu ratio {cb / ca:.3f}   RTF {summary['sim_time_s'] / wall_b:.1f}x   crashed {crashed or 'none'}"
        )
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        f"{n_ac} aircraft, dt {sc.dt_s:.5f} s, guidance {sc.guidance_hz:.0f} Hz, {args.sim_s:.0f} s sim, best of {args.repeat}"
    )
    print(f"(a) bare JSBSim      : {best_a:12,.0f} steps/s")
    print(f"(b) fleet + guidance : {best_b:12,.0f} steps/s  (flying only; trim excluded as in (a))")
    print(f"ratio b/a            : {best_b / best_a:12.3f}   (goal >= 0.90)")
    print(f"b/a from CPU time    : {best_cb / best_ca:12.3f}   (the same ratio from process CPU time)")
    for n_reads, ratios in floors.items():
        print(
            f"I/O floor c/a, {n_reads:2d} reads: {max(ratios):7.3f}   (bare + 3 writes + {n_reads} "
            "reads per aircraft-tick, no Python work: the best b/a any loop can reach)"
        )
    print(
        f"real-time factor (a) : {best_a * sc.dt_s / n_ac:12.1f} x (bare JSBSim alone, {n_ac} aircraft, one core)"
    )
    print(f"real-time factor (b) : {rtf:12.1f} x ({n_ac} aircraft, one core; goal >= 25x at 32)")
    print(f"peak RSS             : {rss_mb:12.1f} MB")


if __name__ == "__main__":
    main()
