"""``uavsim batch``: N seeded runs of a scenario (optionally a sweep grid) on a process
pool or Dask, results appended to ``DIR/batch.csv``, an aggregate table at the end."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch",
        help="run N seeded cases of a scenario (sweeps, resume, process pool or Dask)",
        description=(
            "Run SCENARIO --runs N times with seeds spawned from --seed (numpy SeedSequence: case i "
            "has the same seed whatever the worker count), on a local process pool, a Dask "
            "LocalCluster (--dask-local) or a Dask scheduler (--scheduler). Each case's result is "
            "appended to DIR/batch.csv as it finishes; --resume runs only the missing cases (from "
            "any path, on any machine, as long as the scenario file's text is the one the batch "
            "began with). A sweep file multiplies the cases by its grid points. Exit 0 when every case ran, 1 when "
            "some failed (see the error column), 2 on bad input."
        ),
    )
    p.add_argument(
        "scenario",
        help="scenario file (e.g. scenarios/route_demo.toml) or the name of a shipped scenario "
        "(e.g. mini_raid; `uavsim scenarios` lists them)",
    )
    p.add_argument("--runs", type=int, required=True, metavar="N", help="seeded cases per sweep point")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="K",
        help="worker processes (default: the CPUs available)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="S",
        help="root seed of the case seeds (default: the scenario's seed)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="results folder (default: logs/batch_<scenario name>)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value for every case, e.g. --set duration_s=120 (repeatable)",
    )
    p.add_argument(
        "--sweep",
        type=Path,
        default=None,
        metavar="FILE",
        help="TOML sweep file: a [grid] table of dotted keys -> arrays of values",
    )
    p.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="KEY=DIST",
        help="draw a scenario value per case from its seed and record it in batch.csv: "
        "uniform:LO:HI, normal:MEAN:SD or choice:A,B,... "
        "(e.g. --vary environment.wind_from_deg=uniform:0:360; repeatable)",
    )
    p.add_argument("--resume", action="store_true", help="continue the batch in DIR: run only missing cases")
    p.add_argument("--retry-failed", action="store_true", help="with --resume, also re-run failed cases")
    dist = p.add_mutually_exclusive_group()
    dist.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="run on a Dask distributed scheduler (needs uavsim[dist])",
    )
    dist.add_argument(
        "--dask-local",
        action="store_true",
        help="start a Dask LocalCluster of --workers processes (needs uavsim[dist])",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="S",
        help="per-case wall-clock limit in seconds (local pool): a case over it is recorded failed",
    )
    p.add_argument(
        "--case-logs",
        action="store_true",
        help="keep each case's run.mcap and summary.json under DIR/case_NNNNN/",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_batch)


def _batch(args: argparse.Namespace) -> int:
    from uavsim.batch.campaign import load_sweep, parse_vary, run_batch
    from uavsim.cli.paths import output_dir
    from uavsim.cli.run import parse_overrides
    from uavsim.core.errors import UserError
    from uavsim.core.scenario import load_scenario

    if args.runs < 1:  # before anything is created on disk
        raise UserError(f"--runs must be >= 1, got {args.runs}")
    overrides = parse_overrides(args.overrides)
    vary = [parse_vary(v) for v in args.vary]
    base = load_scenario(args.scenario, overrides)  # one clear line on a bad file or --set key
    workers = args.workers if args.workers is not None else _cpus()
    seed = args.seed if args.seed is not None else base.seed
    out = output_dir(args.out if args.out is not None else Path("logs") / f"batch_{base.name}")
    sweep = load_sweep(args.sweep) if args.sweep is not None else None
    backend = "dask" if (args.scheduler or args.dask_local) else "local"
    result = run_batch(
        base.path,
        runs=args.runs,
        out_dir=out,
        seed=seed,
        workers=workers,
        overrides=overrides,
        sweep=sweep,
        vary=vary,
        resume=args.resume,
        retry_failed=args.retry_failed,
        backend=backend,
        scheduler=args.scheduler,
        timeout_s=args.timeout,
        case_logs=args.case_logs,
        progress=not args.quiet,
    )
    print_aggregate(
        result.aggregate,
        title=f"{base.name}: {len(result.rows)} cases ({result.ran} run now) -> {result.csv_path}",
    )
    for r in result.failed[:5]:
        print(f"case {r['case']} (seed {r['seed']}) failed: {r['error']}")
    if len(result.failed) > 5:
        print(f"... and {len(result.failed) - 5} more failed cases (see {result.csv_path})")
    return 1 if result.failed else 0


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def print_aggregate(agg: list[dict[str, Any]], title: str) -> None:
    """The aggregate as a rich table on stdout: one row per sweep point, showing the swept
    values, means (spread also its maximum), success with its 95 % Wilson interval."""
    import sys

    from rich.console import Console
    from rich.table import Table

    swept = [
        k for k in (agg[0]["overrides"] if agg else {}) if len({repr(a["overrides"].get(k)) for a in agg}) > 1
    ]
    t = Table(title=title)
    cols = (["point", "sweep"] if swept else []) + [
        "ok/cases",
        "success [95 % CI]",
        "lost",
        "crashed",
        "spread s (max)",
        "mission s",
        "sim s",
    ]
    with_sep = any("min_separation_m" in a for a in agg)
    if with_sep:
        cols.append("min sep m")
    for col in cols:
        t.add_column(col, justify="left" if col == "sweep" else "right")

    def mean(d: dict[str, float] | None, fmt: str = "{:.1f}") -> str:
        return "n/a" if d is None else fmt.format(d["mean"])

    for a in agg:
        if a["success_rate"] is None:
            success = "n/a"
        else:
            lo, hi = a["success_ci95"]
            success = f"{100 * a['success_rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}] of {a['success_n']}"
        spread = a["arrival_spread_s"]
        cells = [
            f"{a['ok']}/{a['cases']}",
            success,
            mean(a["losses"], "{:.2f}"),
            mean(a["crashed"], "{:.2f}"),
            "n/a" if spread is None else f"{spread['mean']:.1f} ({spread['max']:.1f})",
            mean(a["mission_time_s"]),
            mean(a["sim_time_s"]),
        ]
        if with_sep:
            sep = a.get("min_separation_m")
            cells.append("n/a" if sep is None else f"{sep['min']:.1f}")
        if swept:
            cells = [str(a["point"]), ", ".join(f"{k}={a['overrides'][k]}" for k in swept)] + cells
        t.add_row(*cells)
    # a log file or pipe gets the whole table, not one cut to 80 columns
    console = Console(width=None if sys.stdout.isatty() else 200)
    console.print(t)
    for a in agg:
        for key, rng in (a.get("varied") or {}).items():
            what = f"{rng['min']:g} .. {rng['max']:g}" if isinstance(rng, dict) else ", ".join(rng)
            console.print(f"point {a['point']}: {key} drawn per case over {what} (values in batch.csv)")
