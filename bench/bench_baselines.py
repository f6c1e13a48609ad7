"""Baselines against the paper's decision system (issue 15 item 6).

For each scenario, one ``uavsim batch`` (:func:`uavsim.batch.campaign.run_batch`) sweeps
``mission.allocator`` (satisficing, greedy, nearest) x ``mission.coordination`` (eta, none)
over N seeded runs (seeds spawned from the scenario's seed with numpy's SeedSequence, the
same seeds at every combination) and prints one row per combination:

- targets destroyed and UAVs lost (mean over the runs that finished, with the range),
- the worst and the median flown arrival spread [s] over the runs that had one,
- the mean mission time [s], and the success count.

A paper run is 3300 s of 32 JSBSim airframes at 120 Hz (5-9 min of one core here), so the
full table is 192 runs. The batch runs seed by seed across the combinations and appends
each case to ``DIR/batch.csv`` as it finishes, so it can be stopped and continued
(``--resume``) and a partial table compares the same seeds everywhere. ``--table`` prints
the table of what is there without running anything.

Usage::

    python bench/bench_baselines.py [--runs N] [--workers K] [--out DIR] [--resume]
                                    [--table] [SCENARIO ...]

(default: 16 runs of paper_scenario1 and paper_scenario2 into logs/baselines/<scenario>;
``mini_raid --runs 2`` for a quick look).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from uavsim.batch.campaign import ResultLog, case_metrics, run_batch  # noqa: E402
from uavsim.core.scenario import load_scenario  # noqa: E402

ALLOCATORS = ("satisficing", "greedy", "nearest")
COORDINATION = ("eta", "none")
SWEEP = [{"mission.allocator": a, "mission.coordination": c} for a in ALLOCATORS for c in COORDINATION]


def case_figures(summary: dict[str, Any]) -> dict[str, Any]:
    """The table's figures of one finished run's summary (the batch's own per-case
    numbers, :func:`~uavsim.batch.campaign.case_metrics`, plus the targets destroyed)."""
    m = case_metrics(summary)
    return {
        "destroyed": sum(1 for t in summary["targets"] if t["destroyed"]),
        "n_targets": len(summary["targets"]),
        "lost": (m["losses"] or 0) + (m["crashed"] or 0),
        "spread": m["arrival_spread_s"],
        "mission_time": m["mission_time_s"],
        "success": bool(m["success"]),
    }


def table_rows(scenario: str, rows: list[dict[str, Any]]) -> list[str]:
    """One printed line per sweep point of ``rows`` (batch.csv rows)."""
    lines = []
    for point, combo in enumerate(SWEEP):
        ok = [r for r in rows if r["point"] == point and r["status"] == "ok" and r["summary"]]
        failed = sum(1 for r in rows if r["point"] == point and r["status"] != "ok")
        if not ok:
            lines.append(
                f"{scenario:16s} {combo['mission.allocator']:12s} {combo['mission.coordination']:5s}   0"
            )
            continue
        f = [case_figures(r["summary"]) for r in ok]
        d = [x["destroyed"] for x in f]
        lost = [x["lost"] for x in f]
        spreads = [x["spread"] for x in f if x["spread"] is not None]
        worst = f"{max(spreads):7.2f}" if spreads else "    n/a"
        med = f"{statistics.median(spreads):7.2f}" if spreads else "    n/a"
        times = [x["mission_time"] for x in f if x["mission_time"] is not None]
        lines.append(
            f"{scenario:16s} {combo['mission.allocator']:12s} {combo['mission.coordination']:5s} "
            f"{len(ok):3d} {statistics.mean(d):5.2f}/{f[0]['n_targets']} [{min(d)}-{max(d)}] "
            f"{statistics.mean(lost):5.2f} [{min(lost)}-{max(lost)}] {worst} {med} "
            f"{(statistics.mean(times) if times else float('nan')):9.0f} "
            f"{sum(x['success'] for x in f):3d}/{len(ok)}" + (f"  ({failed} failed)" if failed else "")
        )
    return lines


HEADER = (
    f"{'scenario':16s} {'allocator':12s} {'coord':5s} {'N':>3s} {'destroyed':>13s} "
    f"{'lost':>11s} {'worst':>7s} {'median':>7s} {'mission s':>9s} success\n"
    f"{'':16s} {'':12s} {'':5s} {'':3s} {'mean [range]':>13s} {'mean [range]':>11s} "
    f"{'spread s':>15s}"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["paper_scenario1", "paper_scenario2"])
    ap.add_argument("--runs", type=int, default=16, help="seeded runs per combination (default 16)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    ap.add_argument("--out", type=Path, default=REPO / "logs" / "baselines", help="results root")
    ap.add_argument("--resume", action="store_true", help="continue the batches under --out")
    ap.add_argument("--table", action="store_true", help="print the table of what --out holds; run nothing")
    a = ap.parse_args()
    print(HEADER, flush=True)
    for scen in a.scenarios:
        path = REPO / "scenarios" / f"{scen}.toml"
        out = a.out / scen
        if a.table:
            rows = list(ResultLog(out / "batch.csv").read().values())
        else:
            res = run_batch(
                path,
                runs=a.runs,
                seed=load_scenario(path).seed,
                workers=a.workers,
                sweep=SWEEP,
                out_dir=out,
                resume=a.resume,
                progress=True,
            )
            rows = res.rows
        for line in table_rows(scen, rows):
            print(line, flush=True)


if __name__ == "__main__":
    main()
