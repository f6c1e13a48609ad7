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

(default: 16 runs of paper_scenario1 and paper_scenario2 into
bench/results/baselines/<scenario>, which holds the table's runs so far: ``--resume``
continues it, on any machine with the same scenario files; ``mini_raid --runs 2 --out
logs/x`` for a quick look).

After the table, a paired one: satisficing + ETA against every other combination on the
seeds both finished, as wins, ties and losses per figure (:func:`paired_rows`).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from uavsim.batch.campaign import BatchError, ResultLog, case_metrics, run_batch  # noqa: E402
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


# The paper's system, against which every other combination is paired seed by seed.
REFERENCE = 0
# (figure, True when more is better): the paired comparison's columns.
PAIRED = (("destroyed", True), ("lost", False), ("spread", False), ("mission_time", False))


def paired_rows(scenario: str, rows: list[dict[str, Any]]) -> list[str]:
    """Satisficing + ETA against each other combination on the seeds both finished.

    For each figure of :data:`PAIRED`, ``W-T-L`` counts the seeds where the reference was
    better, equal or worse (a spread that is None on either side, no arrival to spread,
    leaves that seed out of the spread column). Equal spreads and mission times are those
    within 0.01 s, the summaries' resolution.
    """
    by_point: dict[int, dict[int, dict[str, Any]]] = {}
    for r in rows:
        if r["status"] == "ok" and r["summary"]:
            by_point.setdefault(r["point"], {})[r["run"]] = case_figures(r["summary"])
    ref = by_point.get(REFERENCE, {})
    lines = []
    for point, combo in enumerate(SWEEP):
        if point == REFERENCE:
            continue
        other = by_point.get(point, {})
        runs = sorted(set(ref) & set(other))
        cols = []
        for key, more_better in PAIRED:
            w = t = lo = 0
            for run in runs:
                a, b = ref[run][key], other[run][key]
                if a is None or b is None:
                    continue
                if abs(a - b) <= 0.01:
                    t += 1
                elif (a > b) == more_better:
                    w += 1
                else:
                    lo += 1
            cols.append(f"{w}-{t}-{lo}")
        lines.append(
            f"{scenario:16s} {combo['mission.allocator']:12s} {combo['mission.coordination']:5s} "
            f"{len(runs):3d}  " + "  ".join(f"{c:>10s}" for c in cols)
        )
    return lines


PAIRED_HEADER = (
    "satisficing + eta against each combination, same seeds: W-T-L = seeds where it was "
    "better-equal-worse\n"
    f"{'scenario':16s} {'allocator':12s} {'coord':5s} {'N':>3s}  "
    + "  ".join(f"{name:>10s}" for name in ("destroyed", "lost", "spread", "mission s"))
)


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
    ap.add_argument(
        "--out",
        type=Path,
        default=REPO / "bench" / "results" / "baselines",
        help="results root (default bench/results/baselines)",
    )
    ap.add_argument("--resume", action="store_true", help="continue the batches under --out")
    ap.add_argument("--table", action="store_true", help="print the table of what --out holds; run nothing")
    a = ap.parse_args()
    print(HEADER, flush=True)
    paired: dict[str, list[dict[str, Any]]] = {}
    for scen in a.scenarios:
        path = REPO / "scenarios" / f"{scen}.toml"
        out = a.out / scen
        if a.table:
            rows = list(ResultLog(out / "batch.csv").read().values())
        else:
            try:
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
            except BatchError as exc:
                sys.exit(f"bench_baselines: {exc}")
            rows = res.rows
        for line in table_rows(scen, rows):
            print(line, flush=True)
        paired[scen] = rows
    print()
    print(PAIRED_HEADER)
    for scen, rows in paired.items():
        for line in paired_rows(scen, rows):
            print(line, flush=True)


if __name__ == "__main__":
    main()
