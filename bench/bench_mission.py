"""Mission benchmark: the paper's scenario 1 end to end, against bare JSBSim, in one run.

Each measurement runs in its own subprocess, so peak RSS is per configuration:

(a) bare JSBSim: the scenario's 32 airframes, trimmed, fixed controls, block-stepped;
(b) scenario 1 headless, no output (fleet loop + formation + decision + engagement);
(c) scenario 1 with telemetry: MCAP log and MAVLink 2 to a loopback UDP port nobody reads.

Prints wall time, real-time factor and peak RSS of (b) and (c), the throughput ratio
(aircraft-steps per second) of (b) to (a) (goal >= 0.80), the telemetry overhead (c)/(b)
(goal <= 10 %) and MCAP bytes per UAV-hour; both also from process CPU time, which a
machine shared with other jobs disturbs much less than the wall clock. Run::

    python bench/bench_mission.py [--scenario scenarios/paper_scenario1.toml] [--bare-s 120] [--duration-s 600]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

_CHILD = r"""
import json, resource, sys, time
from pathlib import Path
mode, scenario, out, bare_s = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
from uavsim.core.scenario import load_scenario
sc = load_scenario(scenario, {"duration_s": float(sys.argv[5])} if sys.argv[5] else None)
res = {}
if mode == "bare":
    sys.path.insert(0, str(Path("bench").resolve()))
    from bench_flight import bare_rates  # the same bare-JSBSim loop as bench_flight (a)
    rate, cpu_rate = bare_rates(sc, bare_s)
    res = {"rate": rate, "cpu_rate": cpu_rate}
else:
    from uavsim.runner import run_scenario
    kw = {}
    if mode == "telemetry":
        kw = {"out_dir": Path(out), "gcs_url": "udpout:127.0.0.1:14599"}
    c0 = time.process_time()
    s = run_scenario(sc, **kw)
    total_cpu = time.process_time() - c0
    steps = 0
    for u in s["uavs"]:
        t_end = u.get("end_time_s") or s["sim_time_s"]
        steps += round(t_end / sc.dt_s)
    res = {"steps": steps, "wall_s": s["wall_time_s"] - s["setup_wall_s"], "total_wall_s": s["wall_time_s"],
           "total_cpu_s": total_cpu,
           "sim_s": s["sim_time_s"], "mission_time_s": s.get("mission_time_s"),
           "uav_hours": sum((u.get("end_time_s") or s["sim_time_s"]) for u in s["uavs"]) / 3600.0,
           "losses": len(s.get("losses", [])),
           "spreads": {k: v["arrival_spread_s"] for k, v in s.get("eta", {}).items()}}
    mcap = Path(out) / "run.mcap"
    if mode == "telemetry" and mcap.exists():
        res["mcap_bytes"] = mcap.stat().st_size
res["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps(res))
"""


def child(mode: str, scenario: str, out: str, bare_s: float, duration_s: float | None = None) -> dict:
    dur = "" if duration_s is None else str(duration_s)
    r = subprocess.run(
        [sys.executable, "-c", _CHILD, mode, scenario, out, str(bare_s), dur],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    if r.returncode != 0:
        raise SystemExit(f"{mode} run failed:\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "paper_scenario1.toml"))
    ap.add_argument("--bare-s", type=float, default=120.0, help="sim seconds of the bare JSBSim run")
    ap.add_argument("--no-telemetry", action="store_true", help="skip run (c)")
    ap.add_argument(
        "--duration-s", type=float, default=None, help="fly only this much of the scenario (default: all)"
    )
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        a = child("bare", args.scenario, tmp, args.bare_s)
        b = child("plain", args.scenario, tmp, args.bare_s, args.duration_s)
        c = (
            None
            if args.no_telemetry
            else child("telemetry", args.scenario, tmp, args.bare_s, args.duration_s)
        )
    a_rate, b_rate = a["rate"], b["steps"] / b["wall_s"]
    print(f"scenario: {args.scenario}")
    print(f"(a) bare JSBSim, 32 airframes : {a_rate:12,.0f} aircraft-steps/s   RSS {a['rss_mb']:.0f} MB")
    print(
        f"(b) mission, no output        : {b_rate:12,.0f} aircraft-steps/s   RSS {b['rss_mb']:.0f} MB"
        f"   wall {b['total_wall_s']:.1f} s for {b['sim_s']:.0f} s sim (mission {b['mission_time_s']} s)"
        f"   RTF {b['sim_s'] / b['total_wall_s']:.1f}x"
    )
    print(f"throughput ratio b/a          : {b_rate / a_rate:12.3f}   (goal >= 0.80)")
    # CPU time of (b) includes its set-up (trim, planning): a slight underestimate of b/a.
    b_cpu_rate = b["steps"] / b["total_cpu_s"]
    print(f"b/a from CPU time             : {b_cpu_rate / a['cpu_rate']:12.3f}   (set-up included in (b))")
    print(f"peak RSS (b)                  : {b['rss_mb']:12.1f} MB (goal <= 500 MB)")
    print(f"losses {b['losses']}, arrival spreads [s]: {b['spreads']}")
    if c is not None:
        print(
            f"(c) mission + MCAP + MAVLink  : wall {c['total_wall_s']:.1f} s   RSS {c['rss_mb']:.0f} MB"
            f"   overhead {100.0 * (c['total_wall_s'] / b['total_wall_s'] - 1.0):+.1f} % (goal <= 10 %)"
        )
        print(
            f"telemetry CPU time            : {100.0 * (c['total_cpu_s'] / b['total_cpu_s'] - 1.0):+.1f} % of (b)"
        )
        if "mcap_bytes" in c:
            print(
                f"MCAP: {c['mcap_bytes'] / 1e6:.1f} MB for {c['uav_hours']:.1f} UAV-hours = "
                f"{c['mcap_bytes'] / c['uav_hours'] / 1e6:.2f} MB per UAV-hour"
            )


if __name__ == "__main__":
    main()
