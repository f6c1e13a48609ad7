"""Batches of seeded scenario runs: cases, seeds, sweeps, resumable results, aggregates.

A batch is ``runs`` seeded cases of one scenario, times the points of an optional sweep
grid. Case ``i`` (``point * runs + run``) gets the seed
``SeedSequence(seed).spawn(runs)[run].generate_state(1)[0]`` -- the same whatever the
number of workers or the backend, and the same across sweep points (common random
numbers: two points differ by their parameters, not by their luck).

A ``vary`` list (``--vary KEY=uniform:LO:HI``, :func:`parse_vary`) draws a value of a key
per case from that case's seed -- its own stream per key, ``SeedSequence(seed,
spawn_key=(VARY_STREAM, crc32(key)))``, so the draw neither consumes nor shifts the run's
own random numbers and is the same whatever the other varied keys -- and records it in the
case's ``overrides`` (``batch.csv``). Like the seeds, draws are common across sweep points.

Every case's outcome is appended to ``OUT/batch.csv`` as it finishes (one line, flushed
and fsync'ed), so an interrupted batch loses nothing done and ``resume=True`` runs only
the cases without a line. ``OUT/batch.json`` records what the batch is (scenario, seed,
runs, overrides, sweep) so a resume with different settings is refused rather than
mixing two batches in one file. The scenario is recorded by its path and the SHA-256 of its
text: a resume of the same text from another path (the batch folder and the repository moved
to another machine) is accepted, an edited scenario file is refused.

A case that raises, whose worker process dies, or that overruns its time limit is
recorded with ``status = "failed"`` and the reason; the others complete.

Backends: the local process pool of :mod:`uavsim.batch.pool` (default), or Dask
distributed (a ``LocalCluster`` or a running scheduler), imported only when asked for.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import itertools
import json
import math
import os
import time
import tomllib
import traceback
import uuid
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavsim.batch.pool import call_guarded, run_pool
from uavsim.core.errors import UserError

#: Columns of ``batch.csv``, in order. ``overrides`` and ``summary`` hold JSON.
CSV_COLUMNS = (
    "case",
    "point",
    "run",
    "seed",
    "status",
    "error",
    "wall_time_s",
    "success",
    "losses",
    "crashed",
    "arrival_spread_s",
    "mission_time_s",
    "sim_time_s",
    "overrides",
    "summary",
)
_INT_COLS = ("case", "point", "run", "seed", "losses", "crashed")
_FLOAT_COLS = ("wall_time_s", "arrival_spread_s", "mission_time_s", "sim_time_s")
_JSON_COLS = ("overrides", "summary")

#: Case function: ``case_fn(scenario, *, seed, out_dir, overrides, progress) -> summary dict``
#: (the signature of :func:`uavsim.runner.run_scenario`).
CaseFn = Callable[..., Mapping[str, Any]]


class BatchError(UserError):
    """A batch cannot be set up or resumed (bad sweep file, mismatched resume, ...)."""


@dataclass(frozen=True)
class CaseSpec:
    """One case: global index, sweep point, run index, seed and its overrides."""

    case: int
    point: int
    run: int
    seed: int
    overrides: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------------------
# planning

#: First word of the spawn key of every ``--vary`` stream (ASCII "vary"): keeps the draws
#: apart from the streams the run itself spawns from its seed.
VARY_STREAM = 0x76617279

#: ``--vary`` distributions.
VARY_KINDS = ("uniform", "normal", "choice")


@dataclass(frozen=True)
class Vary:
    """A scenario key drawn per case: ``kind`` ``uniform`` (``args`` = lo, hi), ``normal``
    (mean, standard deviation) or ``choice`` (the values, equally likely)."""

    key: str
    kind: str
    args: tuple[Any, ...]

    def text(self) -> str:
        """The ``KEY=KIND:ARGS`` form (for the manifest and messages)."""
        sep = "," if self.kind == "choice" else ":"
        return f"{self.key}={self.kind}:{sep.join(str(a) for a in self.args)}"


def parse_vary(item: str) -> Vary:
    """``"environment.wind_from_deg=uniform:0:360"`` -> :class:`Vary`.

    Forms: ``uniform:LO:HI`` (LO < HI), ``normal:MEAN:SD`` (SD >= 0),
    ``choice:A,B,...`` (values parsed as TOML literals, a bare word is a string).

    Raises
    ------
    BatchError
        On a malformed item (one line).
    """
    key, sep, text = item.partition("=")
    key = key.strip()
    kind, colon, rest = text.strip().partition(":")
    if not sep or not key or not colon or kind not in VARY_KINDS:
        raise BatchError(
            f"--vary {item!r}: expected KEY=uniform:LO:HI, KEY=normal:MEAN:SD or KEY=choice:A,B,..."
        )
    if kind == "choice":
        vals = tuple(_literal(v) for v in rest.split(",") if v.strip())
        if not vals:
            raise BatchError(f"--vary {item!r}: choice needs at least one value")
        return Vary(key, kind, vals)
    parts = rest.split(":")
    try:
        a, b = (float(x) for x in parts) if len(parts) == 2 else (math.nan, math.nan)
    except ValueError:
        a = b = math.nan
    if not (math.isfinite(a) and math.isfinite(b)):
        raise BatchError(f"--vary {item!r}: {kind} needs two finite numbers, {kind}:A:B")
    if kind == "uniform" and not a < b:
        raise BatchError(f"--vary {item!r}: uniform needs LO < HI")
    if kind == "normal" and b < 0:
        raise BatchError(f"--vary {item!r}: normal needs SD >= 0")
    return Vary(key, kind, (a, b))


def _literal(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def draw_varied(seed: int, vary: Sequence[Vary]) -> dict[str, Any]:
    """The values of the varied keys for the case with this seed (module docstring).

    Parameters
    ----------
    seed : int
        The case's seed.
    vary : sequence of Vary
        The varied keys.

    Returns
    -------
    dict
        Key -> drawn value (floats rounded to 1e-6 so that ``--set`` reproduces a case).
    """
    out: dict[str, Any] = {}
    for v in vary:
        ss = np.random.SeedSequence(seed, spawn_key=(VARY_STREAM, zlib.crc32(v.key.encode())))
        rng = np.random.default_rng(ss)
        if v.kind == "uniform":
            out[v.key] = round(float(rng.uniform(v.args[0], v.args[1])), 6)
        elif v.kind == "normal":
            out[v.key] = round(float(rng.normal(v.args[0], v.args[1])), 6)
        else:
            out[v.key] = v.args[int(rng.integers(len(v.args)))]
    return out


def case_seeds(seed: int, runs: int) -> list[int]:
    """Seeds of runs ``0..runs-1``: one 32-bit word of each spawned child SeedSequence."""
    if runs < 1:
        raise BatchError(f"--runs must be >= 1, got {runs}")
    if seed < 0:
        raise BatchError(f"--seed must be >= 0, got {seed}")
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(runs)]


def load_sweep(path: str | Path) -> list[dict[str, Any]]:
    """Read a sweep file and return its grid points (the Cartesian product of its axes).

    The file is TOML with one table ``[grid]`` whose leaves are arrays of values, keyed by
    the dotted override path, quoted or as nested tables::

        [grid]
        "engagement.jamming" = [true, false]
        aircraft.0.speed_mps = [38.0, 42.0]      # same as "aircraft.0.speed_mps"

    Points are in file order, the last axis varying fastest.
    """
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BatchError(f"{path}: sweep file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BatchError(f"{path}: cannot read sweep file: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise BatchError(f"{path.name}: malformed TOML: {exc}") from None
    extra = sorted(set(raw) - {"grid"})
    if extra or "grid" not in raw or not isinstance(raw["grid"], dict):
        raise BatchError(
            f"{path.name}: a sweep file holds one table [grid] of arrays"
            + (f" (unexpected key {extra[0]!r})" if extra else "")
        )
    axes: dict[str, list[Any]] = {}

    def walk(node: dict[str, Any], prefix: str) -> None:
        for k, v in node.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(v, key + ".")
            elif isinstance(v, list) and v:
                axes[key] = v
            else:
                raise BatchError(f"{path.name}: grid.{key}: expected a non-empty array of values, got {v!r}")

    walk(raw["grid"], "")
    if not axes:
        raise BatchError(f"{path.name}: [grid] is empty")
    return [dict(zip(axes, combo)) for combo in itertools.product(*axes.values())]


def plan_cases(
    runs: int,
    seed: int,
    overrides: Mapping[str, Any] | None = None,
    points: Sequence[Mapping[str, Any]] | None = None,
    vary: Sequence[Vary] = (),
) -> list[CaseSpec]:
    """All cases of a batch: ``runs`` per sweep point, each point's overrides on top of
    the common ``overrides``, then the case's drawn ``vary`` values (:func:`draw_varied`);
    a key may be only one of set, swept and varied."""
    overrides = dict(overrides or {})
    points = list(points) if points else [{}]
    varied = [v.key for v in vary]
    if len(set(varied)) != len(varied):
        raise BatchError(f"--vary: {sorted(k for k in varied if varied.count(k) > 1)[0]!r} is varied twice")
    for p in points:
        both = sorted(set(p) & set(overrides))
        if both:
            raise BatchError(f"{both[0]!r} is both set with --set and swept; drop one")
        both = sorted(set(varied) & (set(p) | set(overrides)))
        if both:
            raise BatchError(f"{both[0]!r} is both varied and set or swept; drop one")
    seeds = case_seeds(seed, runs)
    draws = [draw_varied(s, vary) for s in seeds]
    return [
        CaseSpec(pi * runs + r, pi, r, seeds[r], {**overrides, **p, **draws[r]})
        for pi, p in enumerate(points)
        for r in range(runs)
    ]


def validate_cases(scenario: str | Path, cases: Sequence[CaseSpec]) -> None:
    """Load the scenario with every distinct set of overrides before any case starts, so
    an unknown key or a bad value stops the batch with one line instead of N failures."""
    from uavsim.core.scenario import load_scenario

    seen: set[str] = set()
    for c in cases:
        key = json.dumps(c.overrides, sort_keys=True, default=str)
        if key not in seen:
            seen.add(key)
            load_scenario(scenario, c.overrides)


# --------------------------------------------------------------------------------------
# running one case (in a worker)


def default_case_fn(scenario: str | Path, **kwargs: Any) -> Mapping[str, Any]:
    """:func:`uavsim.runner.run_scenario`, imported in the worker (keeps JSBSim out of the
    parent)."""
    from uavsim.runner import run_scenario

    return run_scenario(scenario, **kwargs)


def execute_case(case_fn: CaseFn, scenario: str, logs_root: str | None, spec: CaseSpec) -> dict[str, Any]:
    """Run one case and return its outcome ``{"summary", "error", "wall_time_s"}``.

    An exception becomes ``error = "Type: message (file:line)"``; the summary must be a
    JSON-serialisable dict.
    """
    t0 = time.perf_counter()
    out_dir = None if logs_root is None else Path(logs_root) / f"case_{spec.case:05d}"
    summary: Any = None
    error = ""
    try:
        summary = case_fn(
            scenario, seed=spec.seed, out_dir=out_dir, overrides=spec.overrides or None, progress=False
        )
        if not isinstance(summary, Mapping):
            raise TypeError(f"the case function returned {type(summary).__name__}, expected a summary dict")
        summary = json.loads(json.dumps(summary))
    except Exception as exc:  # noqa: BLE001 - recorded as a failed case
        summary = None
        error = _describe(exc)
    return {"summary": summary, "error": error, "wall_time_s": round(time.perf_counter() - t0, 3)}


def _describe(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".splitlines()[0]
    tb = traceback.extract_tb(exc.__traceback__)
    if tb:
        text += f" ({Path(tb[-1].filename).name}:{tb[-1].lineno})"
    return text


# --------------------------------------------------------------------------------------
# per-case metrics from a summary


def case_metrics(summary: Mapping[str, Any] | None) -> dict[str, Any]:
    """The aggregate's per-case numbers; None where the summary lacks the field.

    ``success`` is the summary's own ``success`` (a mission verdict, not "it ran");
    ``losses`` counts UAVs with status ``lost`` (shot down), ``crashed`` those ``crashed``;
    ``arrival_spread_s`` and ``mission_time_s`` are the summary's fields of that name.
    """
    s = summary or {}
    uavs = s.get("uavs") if isinstance(s.get("uavs"), list) else None
    success = s.get("success")
    return {
        "success": bool(success) if isinstance(success, bool) else None,
        "losses": None if uavs is None else sum(u.get("status") == "lost" for u in uavs),
        "crashed": None if uavs is None else sum(u.get("status") == "crashed" for u in uavs),
        "arrival_spread_s": _num(s.get("arrival_spread_s")),
        "mission_time_s": _num(s.get("mission_time_s")),
        "sim_time_s": _num(s.get("sim_time_s")),
    }


def _num(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def make_row(spec: CaseSpec, outcome: Mapping[str, Any] | None, error: str | None) -> dict[str, Any]:
    """One ``batch.csv`` row from a case and its outcome (``error`` from the pool wins)."""
    outcome = outcome or {}
    error = error or outcome.get("error") or ""
    summary = None if error else outcome.get("summary")
    return {
        "case": spec.case,
        "point": spec.point,
        "run": spec.run,
        "seed": spec.seed,
        "status": "failed" if error else "ok",
        "error": error,
        "wall_time_s": outcome.get("wall_time_s"),
        **case_metrics(summary),
        "overrides": spec.overrides,
        "summary": summary,
    }


# --------------------------------------------------------------------------------------
# results file


class ResultLog:
    """``batch.csv``: appended one complete line per case, read back for resume/aggregate."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def read(self) -> dict[int, dict[str, Any]]:
        """Rows by case (the last line of a case wins). A trailing partial line -- the
        batch was killed mid-write -- is cut off the file."""
        if not self.path.exists():
            return {}
        text = self.path.read_text(encoding="utf-8")
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
            with open(self.path, "w", encoding="utf-8", newline="") as fh:
                fh.write(text)
        reader = csv.DictReader(io.StringIO(text, newline=""))
        if text and tuple(reader.fieldnames or ()) != CSV_COLUMNS:
            raise BatchError(f"{self.path}: not a batch results file (columns {reader.fieldnames})")
        rows: dict[int, dict[str, Any]] = {}
        for line_no, raw in enumerate(reader, start=2):
            try:
                row = _parse_row(raw)
            except (ValueError, TypeError) as exc:
                raise BatchError(f"{self.path}:{line_no}: unreadable row ({exc})") from None
            rows[row["case"]] = row
        return rows

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row as one line, flushed to disk before returning."""
        new = not self.path.exists() or self.path.stat().st_size == 0
        buf = io.StringIO(newline="")
        w = csv.writer(buf, lineterminator="\n")
        if new:
            w.writerow(CSV_COLUMNS)
        w.writerow([_cell(k, row.get(k)) for k in CSV_COLUMNS])
        with open(self.path, "a", encoding="utf-8", newline="") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())


def _cell(key: str, v: Any) -> str:
    if key in _JSON_COLS:
        return json.dumps(v, sort_keys=False, separators=(",", ":"))
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def _parse_row(raw: Mapping[str, str | None]) -> dict[str, Any]:
    if any(v is None for v in raw.values()) or None in raw:
        raise ValueError("wrong number of fields")
    row: dict[str, Any] = {}
    for k in CSV_COLUMNS:
        v = raw[k] or ""  # None was refused above; this narrows the type
        if k in _JSON_COLS:
            row[k] = json.loads(v)
        elif k in _INT_COLS:
            row[k] = None if v == "" else int(v)
        elif k in _FLOAT_COLS:
            row[k] = None if v == "" else float(v)
        elif k == "success":
            row[k] = {"": None, "true": True, "false": False}[v]
        else:
            row[k] = v
    if row["status"] not in ("ok", "failed"):
        raise ValueError(f"status {row['status']!r}")
    return row


def _manifest(
    scenario: Path,
    seed: int,
    runs: int,
    overrides: Mapping[str, Any],
    points: Sequence[Mapping[str, Any]] | None,
    vary: Sequence[Vary] = (),
) -> dict[str, Any]:
    m = {
        "scenario": str(scenario),
        "scenario_sha256": _file_sha256(scenario),
        "seed": seed,
        "runs": runs,
        "overrides": dict(overrides),
        "sweep": list(points) if points else None,
    }
    if vary:  # absent without --vary: manifests of earlier batches still resume
        m["vary"] = [v.text() for v in vary]
    return json.loads(json.dumps(m))


def _file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _check_manifest(path: Path, want: dict[str, Any]) -> None:
    try:
        have = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise BatchError(f"{path}: cannot read the batch description: {exc}") from None
    keys = set(want) | {"vary"}
    if "scenario_sha256" not in have:
        keys.discard("scenario_sha256")  # a batch begun before digests: its path decides
    elif have["scenario_sha256"] == want["scenario_sha256"]:
        keys.discard("scenario")  # the same text, wherever it lies now
    else:
        raise BatchError(
            f"cannot resume {path.parent}: the scenario file {want['scenario']} is not the one the "
            f"batch began with ({have.get('scenario')}, SHA-256 {have['scenario_sha256'][:12]}..., "
            f"now {want['scenario_sha256'][:12]}...); restore it or use another --out"
        )
    for k in sorted(keys):
        v = want.get(k)
        if have.get(k) != v:
            raise BatchError(
                f"cannot resume {path.parent}: {k} was {have.get(k)!r}, now {v!r} "
                f"(use another --out for a different batch)"
            )


# --------------------------------------------------------------------------------------
# aggregate


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % by default)."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def _min_separation(row: Mapping[str, Any]) -> float | None:
    """The case's minimum pairwise separation [m] from its summary's ``separation`` block."""
    sep = (row.get("summary") or {}).get("separation")
    return _num(sep.get("min_separation_m")) if isinstance(sep, Mapping) else None


def aggregate(rows: Sequence[Mapping[str, Any]], varied: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Per sweep point: case counts, success rate with its 95 % Wilson interval, losses,
    arrival spread, mission time and minimum separation (means and extremes over the cases
    that ran). Keys in ``varied`` (drawn per case) leave the point's ``overrides`` and are
    reported under ``varied`` by their range over the cases."""
    out = []
    for point in sorted({r["point"] for r in rows}):
        rs = sorted((r for r in rows if r["point"] == point), key=lambda r: r["case"])
        ok = [r for r in rs if r["status"] == "ok"]
        succ = [r["success"] for r in ok if r["success"] is not None]
        k = sum(succ)
        lo, hi = wilson_interval(k, len(succ))
        agg: dict[str, Any] = {
            "point": point,
            "overrides": {k_: v for k_, v in rs[0]["overrides"].items() if k_ not in varied},
            "cases": len(rs),
            "ok": len(ok),
            "failed": len(rs) - len(ok),
            "success_n": len(succ),
            "success_k": k,
            "success_rate": k / len(succ) if succ else None,
            "success_ci95": [lo, hi] if succ else None,
        }
        for col in ("losses", "crashed", "arrival_spread_s", "mission_time_s", "sim_time_s", "wall_time_s"):
            vals = np.array([r[col] for r in ok if r[col] is not None], dtype=float)
            agg[col] = (
                None
                if vals.size == 0
                else {"mean": float(vals.mean()), "min": float(vals.min()), "max": float(vals.max())}
            )
        seps = [x for x in (_min_separation(r) for r in ok) if x is not None]
        if seps:  # absent when no run reports separation (no formation, no monitor)
            agg["min_separation_m"] = {"mean": float(np.mean(seps)), "min": float(min(seps))}
        if varied:
            agg["varied"] = {}
            for key in varied:
                vals_ = [r["overrides"].get(key) for r in rs]
                nums = [float(x) for x in vals_ if isinstance(x, (int, float)) and not isinstance(x, bool)]
                agg["varied"][key] = (
                    {"min": min(nums), "max": max(nums)}
                    if len(nums) == len(vals_)
                    else sorted(map(str, vals_))
                )
        out.append(agg)
    return out


# --------------------------------------------------------------------------------------
# the batch


@dataclass
class BatchResult:
    """Outcome of :func:`run_batch`: every case's row (sorted by case), the aggregate per
    sweep point, how many cases this call ran, and the files written."""

    rows: list[dict[str, Any]]
    aggregate: list[dict[str, Any]]
    ran: int
    csv_path: Path
    aggregate_path: Path

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "failed"]


def run_batch(
    scenario: str | Path,
    *,
    runs: int,
    out_dir: str | Path,
    seed: int = 0,
    workers: int = 1,
    overrides: Mapping[str, Any] | None = None,
    sweep: Sequence[Mapping[str, Any]] | None = None,
    vary: Sequence[Vary] = (),
    resume: bool = False,
    retry_failed: bool = False,
    case_fn: CaseFn | None = None,
    backend: str = "local",
    scheduler: str | None = None,
    timeout_s: float | None = None,
    case_logs: bool = False,
    progress: bool = False,
) -> BatchResult:
    """Run a batch of seeded cases of ``scenario`` and return all rows and the aggregate.

    Parameters
    ----------
    scenario : path
        The scenario file (must be readable by every worker, also Dask's).
    runs : int
        Seeded cases per sweep point.
    out_dir : path
        Results folder: ``batch.csv``, ``batch.json``, ``aggregate.json`` (and
        ``case_NNNNN/`` run logs with ``case_logs``).
    seed : int
        Root seed of the :class:`numpy.random.SeedSequence`.
    workers : int
        Processes (local pool or LocalCluster workers).
    overrides : mapping
        Dotted-key scenario overrides for every case (``--set``).
    sweep : sequence of mappings
        Sweep grid points (:func:`load_sweep`); each multiplies the cases.
    vary : sequence of Vary
        Keys drawn per case from its seed (:func:`parse_vary`, :func:`draw_varied`).
    resume : bool
        Continue a batch in ``out_dir``: run only cases without a row. Without it an
        existing ``batch.csv`` is an error (nothing is overwritten).
    retry_failed : bool
        With ``resume``, run failed cases again too.
    case_fn : callable
        Picklable case function (default: :func:`uavsim.runner.run_scenario`).
    backend : {"local", "dask"}
        Local process pool, or Dask distributed (``scheduler`` address, or a
        ``LocalCluster`` of ``workers`` processes when ``scheduler`` is None).
    timeout_s : float, optional
        Per-case wall-clock limit [s] (local pool only).
    case_logs : bool
        Give each case an output folder (``run.mcap``, ``summary.json``).
    progress : bool
        Rich progress bar on stderr.

    Raises
    ------
    UserError
        Bad arguments, unknown override keys, bad sweep, mismatched resume, missing Dask.
    """
    if workers < 1:
        raise BatchError(f"--workers must be >= 1, got {workers}")
    if backend not in ("local", "dask"):
        raise BatchError(f"unknown backend {backend!r} (local, dask)")
    if timeout_s is not None and not (timeout_s > 0 and math.isfinite(timeout_s)):
        raise BatchError(f"--timeout must be a positive number of seconds, got {timeout_s}")
    if timeout_s is not None and backend == "dask":
        raise BatchError("--timeout is supported by the local process pool only")
    if retry_failed and not resume:
        raise BatchError("--retry-failed needs --resume")
    scenario = Path(scenario).resolve()
    cases = plan_cases(runs, seed, overrides, sweep, vary)
    validate_cases(scenario, cases)
    out = Path(out_dir)
    log = ResultLog(out / "batch.csv")
    manifest = _manifest(scenario, seed, runs, overrides or {}, sweep, vary)
    if log.path.exists() and not resume:
        raise BatchError(f"{log.path} exists: pass --resume to continue that batch, or choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BatchError(f"cannot create the results folder {out}: {exc.strerror}") from None
    mpath = out / "batch.json"
    if resume and mpath.exists():
        _check_manifest(mpath, manifest)
    else:
        mpath.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    rows = log.read()
    done = {c for c, r in rows.items() if r["status"] == "ok" or not retry_failed}
    # Run-major order: a batch stopped part-way (or still running) has the same seeds done
    # at every sweep point, so its partial aggregate compares like with like.
    todo = sorted((c for c in cases if c.case not in done), key=lambda c: (c.run, c.point))

    fn = functools.partial(
        execute_case, case_fn or default_case_fn, str(scenario), str(out) if case_logs else None
    )
    bar = _ProgressBar(len(todo), progress)

    def on_done(spec: CaseSpec, outcome: Any, error: str | None) -> None:
        row = make_row(spec, outcome, error)
        log.append(row)
        rows[spec.case] = row
        bar.advance(row["status"] == "ok")

    try:
        if todo and backend == "local":
            run_pool(todo, fn, workers, on_done, timeout_s=timeout_s)
        elif todo:
            _run_dask(todo, fn, workers, on_done, scheduler)
    finally:
        bar.close()
    ordered = [rows[c.case] for c in cases if c.case in rows]
    agg = aggregate(ordered, [v.key for v in vary])
    apath = out / "aggregate.json"
    apath.write_text(json.dumps(agg, indent=2) + "\n", encoding="utf-8")
    return BatchResult(ordered, agg, len(todo), log.path, apath)


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise BatchError(
            "Dask is not installed: pip install 'uavsim[dist]' "
            "(or dask distributed) to use --scheduler / --dask-local"
        ) from None
    return distributed


def _run_dask(
    todo: Sequence[CaseSpec],
    fn: Callable[[CaseSpec], Any],
    workers: int,
    on_done: Callable[[CaseSpec, Any, str | None], None],
    scheduler: str | None,
) -> None:
    """Submit every case to Dask and record each as it completes. A case whose worker
    keeps dying ends as ``KilledWorker`` and is recorded failed like any other. On a
    scheduler of your own, set ``distributed.scheduler.worker-saturation: 1.0`` and one
    thread per worker, so a dying case does not count against the cases queued beside it."""
    import logging

    distributed = _import_distributed()
    cluster = None
    try:
        if scheduler is None:
            import dask

            # one case per worker at a time (the default 1.1 queues two on a one-thread
            # worker): a case that kills its worker then takes no healthy case with it
            with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
                cluster = distributed.LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise BatchError(
            f"cannot reach the Dask scheduler {scheduler or '(local)'}: {exc}".splitlines()[0]
        ) from None
    tag = uuid.uuid4().hex[:8]
    # the in-process scheduler of a LocalCluster logs every dead worker; the CSV has it
    sched_log = logging.getLogger("distributed.scheduler")
    old_level = sched_log.level
    if cluster is not None:
        sched_log.setLevel(logging.CRITICAL)
    try:
        futures = {
            client.submit(call_guarded, fn, spec, key=f"uavsim-case-{spec.case}-{tag}", pure=False): spec
            for spec in todo
        }
        for fut in distributed.as_completed(list(futures)):
            spec = futures.pop(fut)
            try:
                kind, value = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost connection, ...
                text = f"{type(exc).__name__}: {exc}".splitlines()[0]
                died = type(exc).__name__ == "KilledWorker"
                kind, value = "error", f"worker process died ({text})" if died else text
            on_done(spec, value if kind == "ok" else None, None if kind == "ok" else value)
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        sched_log.setLevel(old_level)


class _ProgressBar:
    """Rich bar on stderr with ok / failed counts; silent when disabled."""

    def __init__(self, total: int, enabled: bool):
        self.ok = self.failed = 0
        self._bar = None
        if enabled and total:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                TextColumn("[bold]batch"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("[green]{task.fields[ok]} ok[/] [red]{task.fields[failed]} failed[/]"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=Console(stderr=True),
            )
            self._task = self._bar.add_task("batch", total=total, ok=0, failed=0)
            self._bar.start()

    def advance(self, ok: bool) -> None:
        self.ok += ok
        self.failed += not ok
        if self._bar is not None:
            self._bar.update(self._task, advance=1, ok=self.ok, failed=self.failed)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
