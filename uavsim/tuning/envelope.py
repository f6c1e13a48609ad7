"""Gain-scheduled design over the flight envelope (issue 18): grid, design, schedule, proof.

Steps of :func:`design_envelope` (every grid point is an independent job of a process pool):

1. **Grid**: true airspeed from the slowest speed the guidance flies at that height
   (``max(min_speed_mps, min_speed_stall_factor V_stall,eas / sqrt(sigma))``) to
   ``max_speed_mps`` in :data:`N_SPEEDS` steps, at :data:`ALTITUDES_M`, with full and
   near-empty tanks (:data:`FUEL_FRACTIONS`). Each point is trimmed and linearised by
   :func:`uavsim.tuning.linmodel.linearize_airframe`.
2. **Point designs**: :func:`uavsim.tuning.design.tune` at every grid point (every loop), warm
   started from the gains file's constants. The cross-track gain ``k_xtrack_per_m`` is held:
   it shapes the route geometry (vector field), and scheduling it would bend the paths.
3. **Schedule**: every tuned gain is fitted, over the points' dynamic pressure, by a
   piecewise-linear function on :data:`N_BREAKPOINTS` breakpoints with a second-difference
   penalty (a discrete smoothing spline), so neighbouring points' optimiser noise does not
   make the schedule chatter; the fit is clipped to the loop's search bounds.
4. **Proof**: margins (classical and disk) of every loop with the *scheduled* gains, frozen at
   the point's dynamic pressure, at every grid point and at the mid-points between them (new
   trims), MIL-F-8785C Level 1 with the pitch and yaw dampers closed at the grid points, and a
   parameter-uncertainty sweep at the envelope corners (mass +-15 %, CG +-5 % MAC, control power
   +-20 %, all eight combinations). Failing points are re-designed with a heavier weight
   in the fit (:data:`REPAIR_ROUNDS` rounds).
"""

from __future__ import annotations

import dataclasses
import math
import os
import resource
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import control as ct
import numpy as np

from uavsim.flight.airframe import TrimError, load_config
from uavsim.flight.guidance import GuidanceGains
from uavsim.flight.schedule import GainSchedule
from uavsim.tuning.design import LOOPS, LoopBuilder, Targets, loop_metrics, tune
from uavsim.tuning.flying_qualities import augmented_lateral, evaluate
from uavsim.tuning.linmodel import INPUTS, LON_STATES, LinearAirframe, LinearizationError, linearize_airframe

ALTITUDES_M = (500.0, 2000.0, 4000.0)
#: Full and near-empty tanks (10 % left: the reserve a mission lands with).
FUEL_FRACTIONS = (1.0, 0.1)
N_SPEEDS = 4
N_BREAKPOINTS = 5
#: Gains held at the gains file's value in the envelope design (see the module docstring).
HELD = ("k_xtrack_per_m",)
#: Smoothing weight of the schedule fit (second differences, relative to the data term).
SMOOTHING = 0.3
REPAIR_ROUNDS = 2
#: Disk-margin alternative to GM / PM (issue 18).
DISK_MARGIN_MIN = 0.4
#: Uncertainty sweep: mass factor, aft CG shift [fraction of MAC], control-power factor.
SWEEP = tuple((1.0 + dm, dc, 1.0 + dp) for dm in (-0.15, 0.15) for dc in (-0.05, 0.05) for dp in (-0.2, 0.2))
_OMEGA = np.logspace(-3, 3, 600)


@dataclass(frozen=True)
class Condition:
    """One flight condition of the envelope design.

    Attributes
    ----------
    alt_m, speed_mps : float
        Height [m] and true airspeed [m/s].
    fuel_fraction : float
        Fuel load [fraction of full].
    kind : str
        ``"grid"``, ``"mid"`` (between grid points) or ``"sweep"`` (uncertainty sweep).
    mass_factor, cg_shift_mac, control_power : float
        Uncertainty-sweep perturbations (1, 0, 1 = nominal).
    """

    alt_m: float
    speed_mps: float
    fuel_fraction: float
    kind: str = "grid"
    mass_factor: float = 1.0
    cg_shift_mac: float = 0.0
    control_power: float = 1.0

    @property
    def label(self) -> str:
        """Short text of the condition."""
        base = f"{self.speed_mps:.1f} m/s {self.alt_m:.0f} m fuel {self.fuel_fraction:.0%}"
        if self.kind == "sweep":
            base += f" m x{self.mass_factor:.2f} cg {self.cg_shift_mac:+.0%}MAC cp x{self.control_power:.1f}"
        return base


def speed_band(type_name: str, alt_m: float) -> tuple[float, float]:
    """Slowest and fastest true airspeed the guidance flies at ``alt_m`` [m/s]."""
    cfg = load_config(type_name)
    g = GuidanceGains.from_mapping(cfg.guidance, cfg.meta)
    t = 1.0 - 2.25577e-5 * alt_m
    floor = g.min_speed_stall_factor * cfg.meta.stall_speed_eas_mps / math.sqrt(t**4.2559)
    return max(cfg.meta.min_speed_mps, floor), cfg.meta.max_speed_mps


def _speed_at(type_name: str, alt_m: float, s: float) -> float:
    lo, hi = speed_band(type_name, alt_m)
    return round(lo + s * (hi - lo), 2)


def grid_conditions(type_name: str) -> list[Condition]:
    """Grid points: speeds x :data:`ALTITUDES_M` x :data:`FUEL_FRACTIONS`."""
    return [
        Condition(h, _speed_at(type_name, h, i / (N_SPEEDS - 1)), f)
        for f in FUEL_FRACTIONS
        for h in ALTITUDES_M
        for i in range(N_SPEEDS)
    ]


def mid_conditions(type_name: str) -> list[Condition]:
    """Mid-points: between grid speeds at the grid heights and at the mid heights, both tanks."""
    mids_h = [0.5 * (a + b) for a, b in zip(ALTITUDES_M, ALTITUDES_M[1:])]
    out = []
    for f in FUEL_FRACTIONS:
        for h in (*ALTITUDES_M, *mids_h):
            for i in range(N_SPEEDS - 1):
                out.append(Condition(h, _speed_at(type_name, h, (i + 0.5) / (N_SPEEDS - 1)), f, "mid"))
    return out


def sweep_conditions(type_name: str) -> list[Condition]:
    """Envelope corners (slowest / fastest x lowest / highest, full tanks) x :data:`SWEEP`.

    Full tanks only: the -15 % mass corner is lighter than the near-empty aircraft already.
    """
    out = []
    for h in (ALTITUDES_M[0], ALTITUDES_M[-1]):
        for s in (0.0, 1.0):
            v = _speed_at(type_name, h, s)
            out += [Condition(h, v, 1.0, "sweep", m, c, p) for m, c, p in SWEEP]
    return out


def scale_control_power(model: LinearAirframe, factor: float) -> LinearAirframe:
    """The model with the surface columns of ``B`` scaled by ``factor`` (throttle kept)."""
    b = model.b.copy()
    for name in ("aileron", "elevator", "rudder"):
        b[:, INPUTS.index(name)] *= factor
    return dataclasses.replace(model, b=b)


# ---------------------------------------------------------------------- pool jobs
def _linearise_job(job: tuple[str, Condition, float | None]) -> LinearAirframe | str:
    type_name, c, tau = job
    try:
        model, _af = linearize_airframe(
            type_name,
            c.alt_m,
            c.speed_mps,
            fuel_fraction=c.fuel_fraction,
            mass_factor=c.mass_factor,
            cg_shift_mac=c.cg_shift_mac,
            engine_tau_s=tau,
        )
    except (TrimError, LinearizationError, ValueError) as exc:
        return f"{c.label}: {exc}"
    return scale_control_power(model, c.control_power) if c.control_power != 1.0 else model


def _tune_job(job: tuple) -> tuple[dict[str, float], dict[str, float]]:
    model, inner, guidance, targets, dt, evals = job
    res = tune(model, inner, guidance, targets, guidance_dt_s=dt, max_evals_per_loop=evals, hold=HELD)
    return res.inner, res.guidance


@dataclass
class LoopCheck:
    """Robustness figures of one loop at one condition (gains frozen there)."""

    gm_db: float
    pm_deg: float
    disk_margin: float
    overshoot_pct: float
    stable: bool

    def passed(self, targets: Targets) -> bool:
        """Stable, and GM / PM to target or a disk margin of at least :data:`DISK_MARGIN_MIN`."""
        classical = self.gm_db >= targets.gm_db - 1e-9 and self.pm_deg >= targets.pm_deg - 1e-9
        return self.stable and (classical or self.disk_margin >= DISK_MARGIN_MIN)


@dataclass
class PointCheck:
    """Every loop's :class:`LoopCheck` and the flying qualities at one condition."""

    condition: Condition
    qbar_psf: float
    loops: dict[str, LoopCheck]
    level1: bool = True
    fq_misses: list[str] = field(default_factory=list)

    def passed(self, targets: Targets) -> bool:
        """All loops pass."""
        return all(lc.passed(targets) for lc in self.loops.values())


def disk_margin(loop: ct.StateSpace) -> float:
    """Balanced (skew 0) disk margin of a SISO loop transfer on :data:`_OMEGA`."""
    dm, _dgm, _dpm = ct.disk_margins(loop, _OMEGA, skew=0.0)
    return float(dm)


def check_point(
    condition: Condition,
    model: LinearAirframe,
    inner: dict[str, float],
    guidance: dict[str, float],
    dt: float,
    category: str = "A",
    fq: bool = True,
) -> PointCheck:
    """Margins of every loop and (``fq``) MIL-F-8785C Level 1 with the dampers closed."""
    b = LoopBuilder(model, inner, guidance, dt)
    loops = {}
    for spec in LOOPS:
        m = loop_metrics(b, spec, bandwidth=False)
        loops[spec.name] = LoopCheck(
            m.gm_db, m.pm_deg, disk_margin(b.loop_transfer(spec)), m.step["Overshoot"], m.stable
        )
    out = PointCheck(condition, model.qbar_psf, loops)
    if fq:
        out.level1, out.fq_misses = _flying_qualities(model, inner, category)
    return out


def _flying_qualities(
    model: LinearAirframe, inner: dict[str, float], category: str
) -> tuple[bool, list[str]]:
    """Level 1 with the yaw damper and the pitch-rate damper closed (static, as in ``uavsim tune``)."""
    a_lat = augmented_lateral(model, inner)
    a_lon, b_e = model.sub(LON_STATES, ("elevator",))
    s = min(max(inner.get("qbar-ref-psf", 20.0) / max(model.qbar_psf, 1.0), 0.3), 3.0)
    # elevator = + s kq q (uav_fcs.xml: elevator -= s (... - kq q)).
    a_lon = a_lon + b_e @ np.array([[0.0, 0.0, 0.0, s * inner.get("pitch-kq", 0.0)]])
    try:
        fq = evaluate(a_lon, a_lat, category)
    except ValueError as exc:
        return False, [f"modes not identified: {exc}"]
    return fq.level1, [
        f"{c.mode} {c.quantity} {c.value:.3g} ({c.limit})" for c in fq.criteria if not c.passed
    ]


def _check_job(job: tuple) -> PointCheck:
    return check_point(*job)


# ---------------------------------------------------------------------- schedule fit
def fit_schedule(
    qbar: np.ndarray,
    values: dict[tuple[str, str], np.ndarray],
    weights: np.ndarray,
    bounds: dict[tuple[str, str], tuple[float, float]],
    n_breakpoints: int = N_BREAKPOINTS,
    smoothing: float = SMOOTHING,
) -> GainSchedule:
    """Smoothed piecewise-linear fit of every gain over dynamic pressure.

    Minimises ``sum w_j (Phi v - y)_j^2 + smoothing * n * ||D2 v||^2`` per gain, ``Phi`` the
    hat-function basis of the breakpoints (evenly spaced over the points' ``qbar`` range),
    ``D2`` second differences; the gain is scaled by its mean so one ``smoothing`` fits all.

    Parameters
    ----------
    qbar : ndarray, shape (n,)
        Dynamic pressure of the design points [lbf/ft^2].
    values : dict
        ``(table, key) -> gains at the points``, table ``"inner"`` or ``"guidance"``.
    weights : ndarray, shape (n,)
        Weight of each point.
    bounds : dict
        ``(table, key) -> (lower, upper)`` clip of the breakpoint values.
    """
    q = np.asarray(qbar, float)
    bp = np.round(np.linspace(q.min(), q.max(), n_breakpoints), 2)
    phi = np.zeros((q.size, bp.size))
    for j, x in enumerate(q):
        i = min(int(np.searchsorted(bp, x, side="right")) - 1, bp.size - 2)
        i = max(i, 0)
        w = min(max((x - bp[i]) / (bp[i + 1] - bp[i]), 0.0), 1.0)
        phi[j, i] += 1.0 - w
        phi[j, i + 1] += w
    d2 = np.diff(np.eye(bp.size), 2, axis=0)
    wsqrt = np.sqrt(np.asarray(weights, float))
    inner: dict[str, tuple[float, ...]] = {}
    guidance: dict[str, tuple[float, ...]] = {}
    for (table, key), y in values.items():
        y = np.asarray(y, float)
        scale = max(float(np.mean(np.abs(y))), 1e-9)
        lhs = np.vstack([wsqrt[:, None] * phi, math.sqrt(smoothing * q.size) * d2])
        rhs = np.concatenate([wsqrt * y / scale, np.zeros(d2.shape[0])])
        v = np.linalg.lstsq(lhs, rhs, rcond=None)[0] * scale
        lo, hi = bounds[(table, key)]
        v = np.clip(v, lo, hi)
        (inner if table == "inner" else guidance)[key] = tuple(float(f"{x:.4g}") for x in v)
    return GainSchedule(tuple(float(x) for x in bp), inner, guidance)


def scheduled_gains(
    schedule: GainSchedule, inner: dict[str, float], guidance: dict[str, float], qbar: float
) -> tuple[dict[str, float], dict[str, float]]:
    """Constant gains with the scheduled ones replaced by their values at ``qbar``."""
    si, sg = schedule.lookup(qbar)
    return {**inner, **si}, {**guidance, **sg}


# ---------------------------------------------------------------------- the design
@dataclass
class EnvelopeResult:
    """Everything :func:`design_envelope` found."""

    type_name: str
    schedule: GainSchedule
    inner: dict[str, float]
    guidance: dict[str, float]
    grid: list[PointCheck]
    mids: list[PointCheck]
    sweep: list[PointCheck]
    models: dict[Condition, LinearAirframe]
    point_gains: list[tuple[Condition, float, dict[str, float], dict[str, float]]]
    skipped: list[str]
    repairs: list[str]
    timings: dict[str, float]

    def failures(self, targets: Targets) -> list[tuple[str, str]]:
        """``(condition label, loop)`` of every loop that misses the margins."""
        return [
            (pc.condition.label, name)
            for pc in (*self.grid, *self.mids, *self.sweep)
            for name, lc in pc.loops.items()
            if not lc.passed(targets)
        ]


def cpu_seconds() -> float:
    """CPU time of this process and of its finished children (the pool workers) [s]."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _pool_map(fn: Callable, jobs: Iterable, workers: int) -> list:
    jobs = list(jobs)
    if workers <= 1 or len(jobs) <= 1:
        return [fn(j) for j in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(fn, jobs, chunksize=1))


def design_envelope(
    type_name: str,
    targets: Targets | None = None,
    guidance_dt_s: float = 0.05,
    workers: int | None = None,
    evals_per_loop: int = 25,
    sweep: bool = True,
    category: str = "A",
    progress: Callable[[str], None] | None = None,
) -> EnvelopeResult:
    """Grid, point designs, smoothed schedule and its proof (module docstring).

    Parameters
    ----------
    type_name : str
        Airframe type.
    targets : Targets, optional
        Margin / overshoot targets of the point designs and the proof (default :class:`Targets`).
    guidance_dt_s : float
        Outer-loop period [s].
    workers : int, optional
        Processes of the pool (default: the CPUs this process may use).
    evals_per_loop : int
        Optimiser budget per loop and point.
    sweep : bool
        Run the uncertainty sweep.
    category : str
        MIL-F-8785C flight-phase category.
    progress : callable, optional
        Called with one line per stage.
    """
    import time

    targets = targets or Targets()
    say = progress or (lambda _line: None)
    n_work = workers or len(os.sched_getaffinity(0))
    timings: dict[str, float] = {}
    cfg = load_config(type_name)
    inner0 = dict(cfg.inner)
    inner0["schedule"] = 0.0
    guid0 = dataclasses.asdict(GuidanceGains.from_mapping(cfg.guidance, cfg.meta))
    t0 = time.perf_counter()
    cpu0 = cpu_seconds()

    grid = grid_conditions(type_name)
    lin = _pool_map(_linearise_job, [(type_name, c, None) for c in grid], n_work)
    skipped = [r for r in lin if isinstance(r, str)]
    models = {c: m for c, m in zip(grid, lin) if not isinstance(m, str)}
    timings["linearise grid"] = time.perf_counter() - t0
    say(
        f"  {len(models)} grid points trimmed and linearised ({len(skipped)} without trim) in {timings['linearise grid']:.0f} s"
    )

    t1 = time.perf_counter()
    conds = list(models)
    designs = _pool_map(
        _tune_job, [(models[c], inner0, guid0, targets, guidance_dt_s, evals_per_loop) for c in conds], n_work
    )
    timings["point designs"] = time.perf_counter() - t1
    say(f"  every loop tuned at every grid point in {timings['point designs']:.0f} s")

    specs = [(t, k, lo, hi) for spec in LOOPS for t, k, lo, hi in spec.gains if k not in HELD]
    bounds = {(t, k): (lo, hi) for t, k, lo, hi in specs}
    qbar = np.array([models[c].qbar_psf for c in conds])
    values = {(t, k): np.array([d[0 if t == "inner" else 1][k] for d in designs]) for t, k, _l, _h in specs}
    weights = np.ones(len(conds))
    point_gains = [(c, float(q), d[0], d[1]) for c, q, d in zip(conds, qbar, designs)]

    # Mid-point models (the engine lag of the nearest grid point: identifying it again buys nothing).
    t2 = time.perf_counter()
    mid = mid_conditions(type_name)

    def nearest_tau(c: Condition) -> float:
        best = min(
            conds,
            key=lambda g: (
                g.fuel_fraction != c.fuel_fraction,
                abs(g.alt_m - c.alt_m),
                abs(g.speed_mps - c.speed_mps),
            ),
        )
        return models[best].engine_tau_s

    sweep_c = sweep_conditions(type_name) if sweep else []
    # The control-power factor scales B only: one trim per mass / CG combination.
    trims = list(dict.fromkeys([*mid, *(dataclasses.replace(c, control_power=1.0) for c in sweep_c)]))
    lin2 = _pool_map(_linearise_job, [(type_name, c, nearest_tau(c)) for c in trims], n_work)
    skipped += [r for r in lin2 if isinstance(r, str)]
    trimmed = {c: m for c, m in zip(trims, lin2) if not isinstance(m, str)}
    extra_models = {c: trimmed[c] for c in mid if c in trimmed}
    for c in sweep_c:
        base = trimmed.get(dataclasses.replace(c, control_power=1.0))
        if base is not None:
            extra_models[c] = scale_control_power(base, c.control_power)
    timings["linearise mid / sweep"] = time.perf_counter() - t2
    say(
        f"  {len(extra_models)} mid-point and sweep conditions linearised in {timings['linearise mid / sweep']:.0f} s"
    )

    repairs: list[str] = []
    t3 = time.perf_counter()
    for rnd in range(REPAIR_ROUNDS + 1):
        schedule = fit_schedule(qbar, values, weights, bounds)
        checks = _check_all(
            schedule, inner0, guid0, {**models, **extra_models}, guidance_dt_s, category, n_work
        )
        bad = {pc.condition for pc in checks if pc.condition.kind != "sweep" and not pc.passed(targets)}
        if not bad or rnd == REPAIR_ROUNDS:
            break
        # Weigh the grid points nearest (in qbar) to each failing condition up and refit.
        for c in bad:
            q_bad = (models.get(c) or extra_models[c]).qbar_psf
            j = int(np.argmin(np.abs(qbar - q_bad)))
            weights[j] *= 4.0
        repairs.append(
            f"round {rnd + 1}: {len(bad)} conditions missed a margin; refitted with heavier weights"
        )
        say(f"  {repairs[-1]}")
    timings["schedule + proof"] = time.perf_counter() - t3
    inner_c, guid_c = scheduled_gains(
        schedule, inner0, guid0, _cruise_qbar(models, cfg.meta.cruise_speed_mps)
    )
    by_kind: dict[str, list[PointCheck]] = {"grid": [], "mid": [], "sweep": []}
    for pc in checks:
        by_kind[pc.condition.kind].append(pc)
    timings["total"] = time.perf_counter() - t0
    timings["cpu"] = cpu_seconds() - cpu0
    return EnvelopeResult(
        type_name=type_name,
        schedule=schedule,
        inner=inner_c,
        guidance=guid_c,
        grid=by_kind["grid"],
        mids=by_kind["mid"],
        sweep=by_kind["sweep"],
        models={**models, **extra_models},
        point_gains=point_gains,
        skipped=skipped,
        repairs=repairs,
        timings=timings,
    )


def _cruise_qbar(models: dict[Condition, LinearAirframe], cruise_mps: float) -> float:
    """qbar of the grid point nearest the cruise speed at 2000 m with full tanks [lbf/ft^2]."""
    best = min(
        models,
        key=lambda c: (c.fuel_fraction != 1.0, abs(c.alt_m - 2000.0), abs(c.speed_mps - cruise_mps)),
    )
    return models[best].qbar_psf


def _check_all(
    schedule: GainSchedule,
    inner0: dict[str, float],
    guid0: dict[str, float],
    models: dict[Condition, LinearAirframe],
    dt: float,
    category: str,
    workers: int,
) -> list[PointCheck]:
    jobs = []
    for c, m in models.items():
        inner, guid = scheduled_gains(schedule, inner0, guid0, m.qbar_psf)
        jobs.append((c, m, inner, guid, dt, category, c.kind == "grid"))
    return _pool_map(_check_job, jobs, workers)


__all__ = [
    "ALTITUDES_M",
    "check_point",
    "Condition",
    "cpu_seconds",
    "design_envelope",
    "disk_margin",
    "EnvelopeResult",
    "fit_schedule",
    "FUEL_FRACTIONS",
    "grid_conditions",
    "LoopCheck",
    "mid_conditions",
    "PointCheck",
    "scale_control_power",
    "scheduled_gains",
    "speed_band",
    "sweep_conditions",
]
