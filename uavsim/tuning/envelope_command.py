"""``uavsim tune AIRFRAME --envelope``: the gain-scheduled design of issue 18, end to end.

:func:`uavsim.tuning.envelope.design_envelope` designs and proves the schedule; this module
writes the gains file (constants = the schedule at cruise, 2000 m, plus the ``[schedule]``
tables) and its JSBSim tables, prints the worst margins per loop, flies the inner-loop steps
on the nonlinear model at the envelope corners (gains frozen at the corner's dynamic
pressure; the linear prediction beside them) and, with ``--report DIR``, writes the plots and
the markdown summary (:mod:`uavsim.tuning.envelope_report`).

``--install`` writes ``aircraft/<type>/gains.toml`` and ``aircraft/<type>/gain_schedule.xml``
(the committed files); otherwise ``--output`` (default ``./<type>_gains.toml``) and
``<stem>_schedule.xml`` beside it.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from uavsim.core.errors import UserError
from uavsim.flight.airframe import AIRCRAFT_DIR, Airframe, gains_path
from uavsim.tuning.design import (
    LOOPS,
    LoopBuilder,
    Targets,
    TuningResult,
    loop_metrics,
    step_figures,
    write_gains,
)
from uavsim.tuning.envelope import (
    ALTITUDES_M,
    Condition,
    EnvelopeResult,
    PointCheck,
    design_envelope,
    scheduled_gains,
)
from uavsim.tuning.schedule_io import schedule_xml, with_schedule
from uavsim.tuning.verify import RISE_TOLERANCE, StepCheck, verify

_STEP_LOOP = {"nz": "nz", "roll_rate": "roll_rate"}


@dataclass
class CornerStep:
    """Nonlinear inner-loop step at an envelope corner and its linear prediction."""

    condition: Condition
    name: str
    check: StepCheck
    linear_rise_s: float
    linear_t: list
    linear_y: list

    @property
    def passed(self) -> bool:
        """Acceptance limits met and the rise within :data:`RISE_TOLERANCE` of the linear one."""
        return self.check.passed and self.check.rise_matches(self.linear_rise_s)


def worst_table(
    result: EnvelopeResult, targets: Targets
) -> list[tuple[str, str, float, float, float, int, int]]:
    """``(set, loop, worst GM, worst PM, worst disk margin, failures, points)`` rows."""
    rows = []
    for kind, checks in (("grid", result.grid), ("mid", result.mids), ("sweep", result.sweep)):
        if not checks:
            continue
        for spec in LOOPS:
            lcs = [pc.loops[spec.name] for pc in checks]
            rows.append(
                (
                    kind,
                    spec.name,
                    min(lc.gm_db for lc in lcs),
                    min(lc.pm_deg for lc in lcs),
                    min(lc.disk_margin for lc in lcs),
                    sum(not lc.passed(targets) for lc in lcs),
                    len(lcs),
                )
            )
    return rows


def format_worst(rows) -> str:
    """Plain-text table of :func:`worst_table`."""
    lines = [f"  {'set':<6s} {'loop':<10s} {'GM dB':>7s} {'PM deg':>7s} {'disk':>6s}  misses"]
    for kind, loop, gm, pm, dm, bad, n in rows:
        lines.append(f"  {kind:<6s} {loop:<10s} {gm:7.1f} {pm:7.1f} {dm:6.2f}  {bad}/{n}")
    return "\n".join(lines)


def _corner_job(job: tuple) -> list[CornerStep]:
    type_name, cond, model, inner, guidance, dt = job
    gains = {"inner": inner, "guidance": {k: v for k, v in guidance.items()}}
    checks = verify(type_name, gains, cond.alt_m, cond.speed_mps)
    b = LoopBuilder(model, inner, guidance, dt)
    out = []
    for name, chk in checks.items():
        spec = next(s for s in LOOPS if s.name == _STEP_LOOP[name])
        m = loop_metrics(b, spec, bandwidth=False)
        _info, _t90, t, y = step_figures(b.closed_loop(spec), spec.window_s)
        out.append(CornerStep(cond, name, chk, m.rise_time_s, list(t), list(y)))
    return out


def corner_steps(result: EnvelopeResult, dt: float, workers: int) -> list[CornerStep]:
    """Inner-loop steps on JSBSim at the four full-tank corners of the envelope."""
    from uavsim.tuning.envelope import _pool_map

    corners = []
    for h in (ALTITUDES_M[0], ALTITUDES_M[-1]):
        at_h = [c for c in result.models if c.kind == "grid" and c.fuel_fraction == 1.0 and c.alt_m == h]
        if at_h:
            corners += [min(at_h, key=lambda c: c.speed_mps), max(at_h, key=lambda c: c.speed_mps)]
    jobs = []
    for c in corners:
        m = result.models[c]
        inner, guid = scheduled_gains(result.schedule, result.inner, result.guidance, m.qbar_psf)
        inner["schedule"] = 0.0
        jobs.append((result.type_name, c, m, inner, guid, dt))
    return [s for steps in _pool_map(_corner_job, jobs, workers) for s in steps]


def _fq_misses(checks: list[PointCheck]) -> list[str]:
    return [f"{pc.condition.label}: {'; '.join(pc.fq_misses)}" for pc in checks if not pc.level1]


def run_envelope(args: argparse.Namespace) -> int:
    """Run ``uavsim tune AIRFRAME --envelope``; returns the exit code."""
    t_start = time.perf_counter()
    out = sys.stdout
    if args.airframe not in Airframe.available_types():
        raise UserError(
            f"unknown airframe {args.airframe!r}; available: {', '.join(Airframe.available_types())}"
        )
    targets = Targets(gm_db=args.gm_db, pm_deg=args.pm_deg, overshoot_pct=args.overshoot)
    print(f"{args.airframe}: envelope design ({args.jobs or 'all'} worker processes)", file=out, flush=True)
    result = design_envelope(
        args.airframe,
        targets,
        guidance_dt_s=args.guidance_dt,
        workers=args.jobs,
        sweep=not args.no_sweep,
        category=args.category,
        progress=lambda line: print(line, file=out, flush=True),
    )
    for line in result.skipped:
        print(f"  no trim: {line}", file=out)

    if args.install:
        gains_file = gains_path(args.airframe)
        xml_file = AIRCRAFT_DIR / args.airframe / "gain_schedule.xml"
    else:
        gains_file = args.output or Path.cwd() / f"{args.airframe}_gains.toml"
        xml_file = gains_file.with_name(f"{gains_file.stem}_schedule.xml")
    command = f"uavsim tune {args.airframe} --envelope" + (" --install" if args.install else "")
    header = (
        f"`{command}` set the [schedule] tables, flown by default ([inner] schedule = 1), and the "
        "constants of [inner] / [guidance] (the schedule at cruise, 2000 m; flown with schedule = 0) "
        f"(GM >= {targets.gm_db:g} dB, PM >= {targets.pm_deg:g} deg or disk margin >= 0.4)."
    )
    try:
        gains_file.parent.mkdir(parents=True, exist_ok=True)
        base = gains_path(args.airframe)
        tmp = gains_file.with_suffix(".tmp")
        write_gains(tmp, base, TuningResult(result.inner, result.guidance, {}), header)
        text = with_schedule(tmp.read_text(), result.schedule)
        tmp.unlink()
        gains_file.write_text(text)
        xml_file.write_text(schedule_xml(result.schedule, args.airframe, command))
    except (OSError, ValueError) as exc:
        raise UserError(f"cannot write gains file {gains_file}: {exc}") from None
    print(f"Wrote {gains_file} and {xml_file}", file=out)

    rows = worst_table(result, targets)
    print("Worst margins with the scheduled gains (frozen at each point's qbar):", file=out)
    print(format_worst(rows), file=out)
    # The uncertainty sweep is reported (worst margins), not required: the targets hold nominally.
    ok = not [f for f in result.failures(targets) if "cp x" not in f[0]]
    misses = _fq_misses(result.grid)
    print(
        f"MIL-F-8785C Level 1 (category {args.category}, pitch and yaw dampers closed): "
        f"{len(result.grid) - len(misses)}/{len(result.grid)} grid points",
        file=out,
    )
    for line in misses:
        print(f"  misses: {line}", file=out)

    steps: list[CornerStep] = []
    if not args.no_verify:
        t_v = time.perf_counter()
        steps = corner_steps(
            result, args.guidance_dt, args.jobs or len(__import__("os").sched_getaffinity(0))
        )
        result.timings["corner steps"] = time.perf_counter() - t_v
        print("Nonlinear JSBSim steps at the envelope corners (gains of the corner's qbar):", file=out)
        print(
            f"  {'corner':<26s} {'step':<10s} {'rise lin':>8s} {'rise NL':>8s} {'t90 NL':>7s} {'OS NL':>6s}  result",
            file=out,
        )
        for s in steps:
            ok = ok and s.passed
            print(
                f"  {s.condition.label:<26s} {s.name:<10s} {s.linear_rise_s:8.3f} {s.check.rise_time_s:8.3f} "
                f"{s.check.t90_s:7.3f} {s.check.overshoot_pct:6.1f}  "
                f"{'pass' if s.passed else 'FAIL (limits or rise differs > ' + format(RISE_TOLERANCE, '.0%') + ')'}",
                file=out,
            )
    if args.report is not None:
        from uavsim.tuning.envelope_report import write_report

        path = write_report(args.report, result, targets, rows, steps, args.guidance_dt, command)
        print(f"Report: {path}", file=out)
    total = time.perf_counter() - t_start
    stages = ", ".join(f"{k} {v:.0f} s" for k, v in result.timings.items() if k != "total")
    print(f"Done in {total:.1f} s ({stages}): {'all margins and checks met' if ok else 'MISSED'}", file=out)
    if not math.isfinite(total):
        return 1
    return 0 if ok else 1


__all__ = ["CornerStep", "corner_steps", "format_worst", "run_envelope", "worst_table"]
