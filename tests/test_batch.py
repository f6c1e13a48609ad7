"""Batch runner: seeds, sweeps, worker-count independence, failures, resume, Dask, CLI."""

from __future__ import annotations

import json
import math
import sys

import batch_cases
import numpy as np
import pytest
from conftest import SCENARIOS, run_cli
from scipy.stats import binomtest

from uavsim.batch.campaign import (
    CSV_COLUMNS,
    BatchError,
    ResultLog,
    aggregate,
    case_seeds,
    load_sweep,
    plan_cases,
    run_batch,
    wilson_interval,
)
from uavsim.core.scenario import ScenarioError
from uavsim.runner import WALL_TIME_FIELDS

SCENARIO = SCENARIOS / "route_demo.toml"


def comparable(rows):
    """Rows without the machine-dependent fields."""
    out = []
    for r in rows:
        r = dict(r)
        r.pop("wall_time_s")
        if r["summary"] is not None:
            r["summary"] = {k: v for k, v in r["summary"].items() if k not in WALL_TIME_FIELDS}
        out.append(r)
    return out


# ------------------------------------------------------------------ planning


def test_case_seeds_are_spawned_children_and_stable_under_growth():
    seeds = case_seeds(2024, 6)
    ref = [int(np.random.SeedSequence(2024, spawn_key=(i,)).generate_state(1)[0]) for i in range(6)]
    assert seeds == ref
    assert case_seeds(2024, 3) == seeds[:3]  # more runs later keep the first seeds
    assert len(set(seeds)) == 6
    with pytest.raises(BatchError, match="--runs"):
        case_seeds(1, 0)


def test_sweep_grid_is_the_cartesian_product_in_file_order(tmp_path):
    f = tmp_path / "sweep.toml"
    f.write_text('[grid]\n"engagement.jamming" = [true, false]\naircraft.0.speed_mps = [38.0, 40.0, 42.0]\n')
    pts = load_sweep(f)
    assert pts == [
        {"engagement.jamming": j, "aircraft.0.speed_mps": v}
        for j in (True, False)
        for v in (38.0, 40.0, 42.0)
    ]
    cases = plan_cases(4, 7, {"duration_s": 10.0}, pts)
    assert len(cases) == 24 and [c.case for c in cases] == list(range(24))
    assert [c.seed for c in cases[:4]] == [c.seed for c in cases[20:]] == case_seeds(7, 4)
    assert cases[5].overrides == {
        "duration_s": 10.0,
        "engagement.jamming": True,
        "aircraft.0.speed_mps": 40.0,
    }
    with pytest.raises(BatchError, match="both set"):
        plan_cases(2, 0, {"engagement.jamming": True}, pts)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[grid]\nduration_s = []\n", "non-empty array"),
        ("[grid]\nduration_s = 5\n", "non-empty array"),
        ("[grid]\n", "empty"),
        ("duration_s = [1, 2]\n", "one table"),
        ("[grid\n", "malformed TOML"),
    ],
)
def test_bad_sweep_files(tmp_path, text, match):
    f = tmp_path / "s.toml"
    f.write_text(text)
    with pytest.raises(BatchError, match=match):
        load_sweep(f)
    with pytest.raises(BatchError, match="not found"):
        load_sweep(tmp_path / "missing.toml")


def test_unknown_override_key_stops_before_any_case(tmp_path):
    with pytest.raises(ScenarioError, match="nosuch"):
        run_batch(
            SCENARIO,
            runs=3,
            out_dir=tmp_path / "b",
            overrides={"nosuch.key": 1},
            case_fn=batch_cases.fake_case,
        )
    sweep = [{"duration_s": 20.0}, {"aircraft.9.speed_mps": 40.0}]  # only 4 aircraft
    with pytest.raises(ScenarioError, match="aircraft.9"):
        run_batch(SCENARIO, runs=3, out_dir=tmp_path / "c", sweep=sweep, case_fn=batch_cases.fake_case)
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()


# ------------------------------------------------------------------ running


def test_two_workers_give_the_same_rows_as_one(tmp_path):
    kw = dict(
        runs=7,
        seed=11,
        case_fn=batch_cases.fake_case,
        sweep=[{"aircraft.0.speed_mps": 38.0}, {"aircraft.0.speed_mps": 44.0}],
    )
    one = run_batch(SCENARIO, out_dir=tmp_path / "w1", workers=1, **kw)
    two = run_batch(SCENARIO, out_dir=tmp_path / "w2", workers=2, **kw)
    assert comparable(one.rows) == comparable(two.rows)
    assert [r["case"] for r in one.rows] == list(range(14))
    assert all(r["status"] == "ok" for r in one.rows)
    # rows match the case function called directly with each case's seed
    for r, seed in zip(one.rows, case_seeds(11, 7) * 2):
        assert r["seed"] == seed
        ref = batch_cases.fake_summary(seed, r["overrides"])
        assert r["summary"]["mission_time_s"] == ref["mission_time_s"]
        assert r["losses"] == sum(u["status"] == "lost" for u in ref["uavs"])
    # and the file on disk says the same as the returned rows
    on_disk = sorted(ResultLog(one.csv_path).read().values(), key=lambda r: r["case"])
    assert comparable(on_disk) == comparable(one.rows)


def test_a_raising_case_is_recorded_and_the_others_complete(tmp_path):
    res = run_batch(SCENARIO, runs=9, seed=3, workers=2, out_dir=tmp_path, case_fn=batch_cases.raising_case)
    seeds = case_seeds(3, 9)
    bad = {i for i, s in enumerate(seeds) if s % 3 == 0}
    assert bad and len(bad) < 9
    assert {r["case"] for r in res.failed} == bad
    for r in res.failed:
        assert r["error"].startswith(f"ValueError: boom for seed {r['seed']}") and r["summary"] is None
    assert all(r["status"] == "ok" for r in res.rows if r["case"] not in bad)


def test_a_dying_worker_fails_only_its_case(tmp_path):
    res = run_batch(SCENARIO, runs=9, seed=3, workers=2, out_dir=tmp_path, case_fn=batch_cases.dying_case)
    bad = {i for i, s in enumerate(case_seeds(3, 9)) if s % 3 == 0}
    assert len(res.rows) == 9
    assert {r["case"] for r in res.failed} == bad
    assert all(r["error"] == "worker process died (exit code 3)" for r in res.failed)


def test_a_case_over_its_time_limit_is_killed_and_recorded(tmp_path):
    # 8 s, not less: a good case returns at once, but a worker's start-up on a loaded
    # machine must not count as hanging
    res = run_batch(
        SCENARIO, runs=5, seed=3, workers=2, out_dir=tmp_path, case_fn=batch_cases.hanging_case, timeout_s=8.0
    )
    bad = {i for i, s in enumerate(case_seeds(3, 5)) if s % 3 == 0}
    assert bad and {r["case"] for r in res.failed} == bad
    assert all(r["error"] == "timed out after 8 s" for r in res.failed)


def test_resume_runs_only_the_missing_cases(tmp_path):
    full = run_batch(SCENARIO, runs=8, seed=5, workers=2, out_dir=tmp_path, case_fn=batch_cases.fake_case)
    lines = full.csv_path.read_text().splitlines(keepends=True)
    kept = lines[:4]  # header + 3 cases
    full.csv_path.write_text("".join(kept) + lines[4][:20])  # and half a line: killed mid-write
    again = run_batch(
        SCENARIO, runs=8, seed=5, workers=2, out_dir=tmp_path, case_fn=batch_cases.fake_case, resume=True
    )
    assert again.ran == 5
    text = full.csv_path.read_text()
    assert text.startswith("".join(kept))
    assert len(text.splitlines()) == 1 + 8
    assert comparable(again.rows) == comparable(full.rows)
    assert (
        run_batch(SCENARIO, runs=8, seed=5, out_dir=tmp_path, case_fn=batch_cases.fake_case, resume=True).ran
        == 0
    )


def test_cases_run_seed_by_seed_across_the_sweep_points(tmp_path):
    """A partial batch (stopped, or read while it runs) has the same seeds at every point."""
    f = tmp_path / "sweep.toml"
    f.write_text('[grid]\n"engagement.jamming" = [true, false]\n')
    res = run_batch(
        SCENARIO,
        runs=3,
        seed=5,
        workers=1,
        out_dir=tmp_path,
        sweep=load_sweep(f),
        case_fn=batch_cases.fake_case,
    )
    lines = res.csv_path.read_text().splitlines()[1:]
    order = [(int(x.split(",")[2]), int(x.split(",")[1])) for x in lines]  # (run, point) as written
    assert order == [(r, p) for r in range(3) for p in range(2)]
    assert [r["case"] for r in res.rows] == list(range(6))  # the returned rows stay in case order


def test_resume_refuses_a_different_batch_and_plain_rerun_overwrites_nothing(tmp_path):
    run_batch(SCENARIO, runs=3, seed=5, out_dir=tmp_path, case_fn=batch_cases.fake_case)
    before = (tmp_path / "batch.csv").read_text()
    with pytest.raises(BatchError, match="--resume"):
        run_batch(SCENARIO, runs=3, seed=5, out_dir=tmp_path, case_fn=batch_cases.fake_case)
    with pytest.raises(BatchError, match="seed was 5, now 6"):
        run_batch(SCENARIO, runs=3, seed=6, out_dir=tmp_path, case_fn=batch_cases.fake_case, resume=True)
    assert (tmp_path / "batch.csv").read_text() == before


def test_resume_follows_the_scenario_text_not_its_path(tmp_path):
    """A moved scenario file of the same text resumes; an edited one is refused by digest;
    a manifest from before the digests (path only) still resumes from that path."""
    src = tmp_path / "a" / "s.toml"
    src.parent.mkdir()
    src.write_bytes(SCENARIO.read_bytes())
    out = tmp_path / "out"
    run_batch(src, runs=4, seed=5, out_dir=out, case_fn=batch_cases.fake_case)
    lines = (out / "batch.csv").read_text().splitlines(keepends=True)
    (out / "batch.csv").write_text("".join(lines[:3]))  # two cases done
    moved = tmp_path / "b" / "s.toml"
    moved.parent.mkdir()
    moved.write_bytes(src.read_bytes())
    assert run_batch(moved, runs=4, seed=5, out_dir=out, case_fn=batch_cases.fake_case, resume=True).ran == 2
    moved.write_text(moved.read_text() + "\n# edited\n")
    with pytest.raises(BatchError, match="not the one the batch began with"):
        run_batch(moved, runs=4, seed=5, out_dir=out, case_fn=batch_cases.fake_case, resume=True)
    m = json.loads((out / "batch.json").read_text())
    del m["scenario_sha256"]  # as written before the digests
    (out / "batch.json").write_text(json.dumps(m))
    assert run_batch(src, runs=4, seed=5, out_dir=out, case_fn=batch_cases.fake_case, resume=True).ran == 0
    with pytest.raises(BatchError, match="scenario was"):
        run_batch(moved, runs=4, seed=5, out_dir=out, case_fn=batch_cases.fake_case, resume=True)


def test_retry_failed_reruns_only_failed_cases(tmp_path):
    first = run_batch(SCENARIO, runs=9, seed=3, workers=2, out_dir=tmp_path, case_fn=batch_cases.raising_case)
    n_bad = len(first.failed)
    again = run_batch(
        SCENARIO,
        runs=9,
        seed=3,
        workers=2,
        out_dir=tmp_path,
        case_fn=batch_cases.fake_case,
        resume=True,
        retry_failed=True,
    )
    assert again.ran == n_bad and not again.failed and len(again.rows) == 9


def test_case_logs_give_each_case_a_folder(tmp_path):
    run_batch(SCENARIO, runs=3, seed=1, out_dir=tmp_path, case_fn=batch_cases.fake_case, case_logs=True)
    assert sorted(p.name for p in tmp_path.glob("case_*")) == ["case_00000", "case_00001", "case_00002"]
    assert (tmp_path / "case_00001" / "summary.json").is_file()


def test_dask_local_cluster_equals_the_process_pool(tmp_path):
    pytest.importorskip("distributed")
    kw = dict(runs=6, seed=21, workers=2, case_fn=batch_cases.raising_case)
    pool = run_batch(SCENARIO, out_dir=tmp_path / "pool", **kw)
    dask = run_batch(SCENARIO, out_dir=tmp_path / "dask", backend="dask", **kw)
    assert comparable(dask.rows) == comparable(pool.rows)
    assert pool.failed  # the comparison covers failed cases too


def test_dask_records_a_case_that_kills_its_workers(tmp_path):
    pytest.importorskip("distributed")
    res = run_batch(
        SCENARIO, runs=4, seed=3, workers=2, out_dir=tmp_path, case_fn=batch_cases.dying_case, backend="dask"
    )
    bad = {i for i, s in enumerate(case_seeds(3, 4)) if s % 3 == 0}
    assert bad and len(res.rows) == 4
    assert {r["case"] for r in res.failed} == bad
    assert all(r["error"].startswith("worker process died (KilledWorker") for r in res.failed)


def test_missing_dask_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import now raises ImportError
    with pytest.raises(BatchError, match=r"uavsim\[dist\]"):
        run_batch(SCENARIO, runs=1, out_dir=tmp_path, backend="dask", case_fn=batch_cases.fake_case)


# ------------------------------------------------------------------ aggregate


@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (10, 10), (57, 100), (1, 1)])
def test_wilson_interval_matches_scipy(k, n):
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ref.low, ref.high), abs=1e-12)


def test_aggregate_counts_and_statistics(tmp_path):
    res = run_batch(SCENARIO, runs=9, seed=3, out_dir=tmp_path, case_fn=batch_cases.raising_case)
    (agg,) = res.aggregate
    ok_seeds = [s for s in case_seeds(3, 9) if s % 3]
    refs = [batch_cases.fake_summary(s, None) for s in ok_seeds]
    k = sum(r["success"] for r in refs)
    assert (agg["cases"], agg["ok"], agg["failed"]) == (9, len(ok_seeds), 9 - len(ok_seeds))
    assert (agg["success_k"], agg["success_n"]) == (k, len(ok_seeds))
    assert agg["success_ci95"] == pytest.approx(list(wilson_interval(k, len(ok_seeds))))
    losses = [sum(u["status"] == "lost" for u in r["uavs"]) for r in refs]
    assert agg["losses"]["mean"] == pytest.approx(np.mean(losses))
    assert agg["arrival_spread_s"]["max"] == pytest.approx(max(r["arrival_spread_s"] for r in refs))
    assert json.loads(res.aggregate_path.read_text()) == res.aggregate


def test_aggregate_without_verdicts_says_so():
    rows = [
        {
            "point": 0,
            "case": 0,
            "status": "ok",
            "overrides": {},
            "success": None,
            "losses": 0,
            "crashed": 0,
            "arrival_spread_s": None,
            "mission_time_s": None,
            "sim_time_s": 5.0,
            "wall_time_s": 1.0,
        }
    ]
    (agg,) = aggregate(rows)
    assert agg["success_rate"] is None and agg["arrival_spread_s"] is None
    assert agg["sim_time_s"] == {"mean": 5.0, "min": 5.0, "max": 5.0}
    assert not math.isnan(agg["losses"]["mean"])


def test_unreadable_results_file_is_a_clear_error(tmp_path):
    (tmp_path / "batch.csv").write_text("a,b\n1,2\n")
    with pytest.raises(BatchError, match="not a batch results file"):
        ResultLog(tmp_path / "batch.csv").read()
    (tmp_path / "batch.csv").write_text(",".join(CSV_COLUMNS) + "\n1,0,0,5,weird,,,,,,,,,{},null\n")
    with pytest.raises(BatchError, match="unreadable row"):
        ResultLog(tmp_path / "batch.csv").read()


# ------------------------------------------------------------------ CLI


def test_cli_bad_set_key_is_one_line_without_traceback(tmp_path):
    cp = run_cli("batch", str(SCENARIO), "--runs", "2", "--set", "nosuch=1", "--out", str(tmp_path / "b"))
    assert cp.returncode == 2
    assert cp.stderr.strip().count("\n") == 0 and "nosuch" in cp.stderr and "Traceback" not in cp.stderr
    cp = run_cli("batch", str(SCENARIO), "--runs", "0", "--out", str(tmp_path / "b"))
    assert cp.returncode == 2 and "--runs must be >= 1" in cp.stderr and "Traceback" not in cp.stderr
    assert not (tmp_path / "b").exists()


def test_real_scenario_cli_two_workers_equal_one_worker_in_process(tmp_path):
    """End to end with JSBSim: `uavsim batch` on 2 workers vs the API on 1 worker."""
    args = [
        "batch",
        str(SCENARIO),
        "--runs",
        "2",
        "--workers",
        "2",
        "--seed",
        "9",
        "--quiet",
        "--set",
        "duration_s=4",
        "--out",
        str(tmp_path / "cli"),
    ]
    cp = run_cli(*args)
    assert cp.returncode == 0, cp.stderr
    assert "route_demo" in cp.stdout and "2/2" in cp.stdout  # the aggregate table
    cli_rows = sorted(ResultLog(tmp_path / "cli" / "batch.csv").read().values(), key=lambda r: r["case"])
    api = run_batch(
        SCENARIO, runs=2, seed=9, workers=1, overrides={"duration_s": 4}, out_dir=tmp_path / "api"
    )
    assert [r["status"] for r in api.rows] == ["ok", "ok"], api.rows
    assert comparable(cli_rows) == comparable(api.rows)
    assert api.rows[0]["summary"]["seed"] == case_seeds(9, 2)[0]
    assert api.rows[0]["sim_time_s"] == pytest.approx(4.0, abs=0.1)
