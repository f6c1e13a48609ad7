"""bench/bench_baselines.py's tables from hand-made batch rows: the per-combination figures
and the seed-by-seed comparison with satisficing + ETA, counted by hand."""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "bench"))
from bench_baselines import SWEEP, paired_rows, table_rows  # noqa: E402


def _summary(destroyed: int, lost: int, spread: float | None, mission_s: float) -> dict:
    return {
        "targets": [{"destroyed": k < destroyed} for k in range(4)],
        "uavs": [{"status": "lost" if k < lost else "ok"} for k in range(8)],
        "success": destroyed == 4,
        "arrival_spread_s": spread,
        "mission_time_s": mission_s,
    }


def _row(point: int, run: int, summary: dict | None, status: str = "ok") -> dict:
    return {"point": point, "run": run, "status": status, "summary": summary}


def _rows() -> list[dict]:
    # reference (point 0) on runs 0-2; point 1 on runs 0-2 (run 2 failed); point 5 on run 0 only
    return [
        _row(0, 0, _summary(4, 1, 0.0, 2800.0)),
        _row(0, 1, _summary(3, 2, 0.5, 2900.0)),
        _row(0, 2, _summary(4, 0, None, 3000.0)),
        _row(1, 0, _summary(4, 2, 3.0, 2800.004)),  # same destroyed and time, more lost, wider
        _row(1, 1, _summary(4, 2, 0.2, 3100.0)),  # more destroyed, same lost, tighter, slower
        _row(1, 2, None, status="error"),
        _row(5, 0, _summary(2, 1, 300.0, 3300.0)),
    ]


def test_paired_counts_only_seeds_both_finished():
    lines = {tuple(line.split()[1:3]): line.split()[3:] for line in paired_rows("s", _rows())}
    assert len(lines) == len(SWEEP) - 1  # every combination but the reference
    # point 1 = satisficing + none: runs 0 and 1 in common.
    n, destroyed, lost, spread, time = tuple(lines[("satisficing", "none")])
    assert n == "2"
    assert destroyed == "0-1-1"  # run 0 equal, run 1 the reference destroyed fewer
    assert lost == "1-1-0"  # run 0 the reference lost fewer, run 1 equal
    assert spread == "1-0-1"  # run 0 tighter (0.0 < 3.0), run 1 wider (0.5 > 0.2)
    assert time == "1-1-0"  # run 0 within 0.01 s: equal; run 1 faster
    n, destroyed, lost, spread, time = tuple(lines[("nearest", "none")])
    assert (n, destroyed, lost, spread, time) == ("1", "1-0-0", "0-1-0", "1-0-0", "1-0-0")
    n, *_ = tuple(lines[("greedy", "eta")])
    assert n == "0"


def test_table_row_per_combination_with_failures_noted():
    lines = table_rows("s", _rows())
    assert len(lines) == len(SWEEP)
    ref = lines[0].split()
    assert ref[3] == "3" and ref[4] == "3.67/4" and ref[5] == "[3-4]"  # mean of 4, 3, 4
    assert lines[1].endswith("(1 failed)")
    assert lines[2].split()[3] == "0"  # greedy + eta: nothing ran
