"""The work of ``uavsim tune`` (the CLI module only declares its options, so ``--help`` stays fast).

Steps: trim and linearise the bare airframe (:mod:`uavsim.tuning.linmodel`), print its flying
qualities (:mod:`uavsim.tuning.flying_qualities`), optimise the inner and outer loop gains to the
margin / overshoot targets (:mod:`uavsim.tuning.design`), write the gains file, then fly the
inner-loop steps and altitude / airspeed steps through the guidance autopilot on the nonlinear
JSBSim model (:mod:`uavsim.tuning.verify`) and print linear and nonlinear figures side by side
(nonlinear rise times must be within 25 % of the linear prediction).

Exit codes: 0 all targets and checks met; 1 a target or check missed (gains still written);
2 bad input (unknown airframe, no trim at the requested point).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

from uavsim.core.errors import UserError
from uavsim.flight.airframe import Airframe, AirframeError, TrimError, gains_path, load_config
from uavsim.flight.guidance import GuidanceGains
from uavsim.tuning.design import LOOPS, LoopBuilder, Targets, tune, write_gains
from uavsim.tuning.flying_qualities import augmented_lateral, evaluate, evaluate_model, format_report
from uavsim.tuning.linmodel import LON_STATES, LinearAirframe, LinearizationError, linearize_airframe
from uavsim.tuning.verify import RISE_TOLERANCE, verify, verify_outer


def _linearize(args, speed_mps: float | None = None) -> LinearAirframe:
    """Trim + linearise at ``--alt`` and ``speed_mps`` (default ``--speed``); UserError if impossible."""
    speed = args.speed if speed_mps is None else speed_mps
    types = Airframe.available_types()
    if args.airframe not in types:
        raise UserError(f"unknown airframe {args.airframe!r}; available: {', '.join(types)}")
    if not (math.isfinite(args.alt) and args.alt > 0.0):
        raise UserError(f"--alt must be a positive height in metres, got {args.alt}")
    if args.speed is not None and not (math.isfinite(args.speed) and args.speed > 0.0):
        raise UserError(f"--speed must be a positive airspeed in m/s, got {args.speed}")
    if not (args.gm_db > 0 and 0 < args.pm_deg < 90 and args.overshoot >= 0):
        raise UserError("targets need --gm-db > 0, 0 < --pm-deg < 90 and --overshoot >= 0")
    if not (0.0 < args.guidance_dt <= 0.2):
        raise UserError(f"--guidance-dt must be in (0, 0.2] s, got {args.guidance_dt}")
    try:
        model, _af = linearize_airframe(args.airframe, args.alt, speed)
    except TrimError as exc:
        raise UserError(
            f"cannot trim {args.airframe} at {args.alt:.0f} m"
            f"{'' if speed is None else f', {speed:.1f} m/s'}: {exc}"
        ) from None
    except (AirframeError, LinearizationError, ValueError) as exc:
        raise UserError(str(exc)) from None
    return model


def _metrics_table(metrics: dict, targets: Targets) -> str:
    lines = [
        f"  {'loop':<10s} {'GM dB':>7s} {'PM deg':>7s} {'wc r/s':>7s} {'BW r/s':>7s} "
        f"{'rise s':>7s} {'t90 s':>7s} {'settle s':>8s} {'OS %':>6s}  target"
    ]
    for spec in LOOPS:
        m = metrics[spec.name]
        lines.append(
            f"  {spec.name:<10s} {m.gm_db:7.1f} {m.pm_deg:7.1f} {m.wc_rps:7.2f} "
            f"{m.bandwidth_rps:7.2f} {m.rise_time_s:7.2f} {m.t90_s:7.2f} "
            f"{m.step['SettlingTime']:8.2f} {m.step['Overshoot']:6.1f}  "
            f"{'met' if m.meets(targets) else 'MISSED'}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``uavsim tune``; returns the exit code."""
    t_start = time.perf_counter()
    model = _linearize(args)
    targets = Targets(gm_db=args.gm_db, pm_deg=args.pm_deg, overshoot_pct=args.overshoot)
    out = sys.stdout
    print(
        f"{args.airframe}: trimmed at {model.alt_m:.0f} m, {model.airspeed_mps:.1f} m/s TAS, "
        f"alpha {math.degrees(model.alpha0_rad):.2f} deg, throttle {model.trim_throttle:.3f}, "
        f"qbar {model.qbar_psf:.1f} psf",
        file=out,
    )
    print(format_report(evaluate_model(model, args.category)), file=out)

    base = gains_path(args.airframe)
    try:
        cfg = load_config(args.airframe)
        guidance0 = dataclasses.asdict(GuidanceGains.from_mapping(cfg.guidance, cfg.meta))
    except (AirframeError, ValueError) as exc:
        raise UserError(f"bad gains file {base}: {exc}") from None
    print(
        f"Tuning (targets GM >= {targets.gm_db:g} dB, PM >= {targets.pm_deg:g} deg, "
        f"overshoot <= {targets.overshoot_pct:g} %):",
        file=out,
    )
    extra: tuple[LinearAirframe, ...] = ()
    if args.band:
        extra = tuple(_linearize(args, v) for v in (cfg.meta.min_speed_mps, cfg.meta.max_speed_mps))
        print(
            f"  designing for {model.airspeed_mps:.1f} m/s and the band ends "
            f"{cfg.meta.min_speed_mps:.1f} / {cfg.meta.max_speed_mps:.1f} m/s",
            file=out,
        )
    result = tune(
        model,
        cfg.inner,
        guidance0,
        targets,
        guidance_dt_s=args.guidance_dt,
        progress=lambda line: print(line, file=out, flush=True),
        extra_models=extra,
    )
    print(_metrics_table(result.metrics, targets), file=out)
    for m_off, metrics in result.off_design:
        print(f"  at {m_off.airspeed_mps:.1f} m/s:", file=out)
        print(_metrics_table(metrics, targets), file=out)
    a_lat = augmented_lateral(model, result.inner)
    a_lon, _ = model.sub(LON_STATES, ("elevator",))
    print("With the yaw damper (static, actuator lag neglected):", file=out)
    print("\n".join(format_report(evaluate(a_lon, a_lat, args.category)).splitlines()[3:]), file=out)

    output = args.output or Path.cwd() / f"{args.airframe}_gains.toml"
    header = (
        f"`uavsim tune {args.airframe} --alt {model.alt_m:g} --speed {model.airspeed_mps:.1f}` "
        f"set [inner] and the loop gains of [guidance] (GM >= {targets.gm_db:g} dB, "
        f"PM >= {targets.pm_deg:g} deg, overshoot <= {targets.overshoot_pct:g} %)."
    )
    if cfg.schedule is not None:
        # write_gains switches a base file's schedule off: say so where the reader looks first.
        header += " These constants fly ([inner] schedule = 0); the [schedule] tables are kept, not flown."
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        write_gains(output, base, result, header)
    except (OSError, ValueError) as exc:
        raise UserError(f"cannot write gains file {output}: {exc}") from None
    print(f"Wrote {output}", file=out)
    ok = result.meets(targets)
    if not ok:
        print(
            "Linear targets MISSED for: "
            + ", ".join(n for n, m in result.metrics.items() if not m.meets(targets)),
            file=out,
        )

    if not args.no_verify:
        checks = verify(args.airframe, output, model.alt_m, model.airspeed_mps)
        print("Nonlinear JSBSim verification (gains from the written file):", file=out)
        print(
            f"  {'step':<10s} {'rise lin':>8s} {'rise NL':>8s} {'t90 lin':>8s} {'t90 NL':>8s} "
            f"{'OS lin':>7s} {'OS NL':>7s} {'tail sd':>7s}  result",
            file=out,
        )
        if checks["nz"].step < 0.45:
            print(
                f"  (nz step reduced to {checks['nz'].step:+.2f} g: 1.5 g is too close to the stall "
                f"at this speed)",
                file=out,
            )
        for name, chk in checks.items():
            lin = result.metrics[name]
            rise_ok = chk.rise_matches(lin.rise_time_s)
            passed = chk.passed and rise_ok
            ok = ok and passed
            why = (
                []
                if passed
                else (["limits"] if not chk.passed else [])
                + ([f"rise differs > {RISE_TOLERANCE:.0%}"] if not rise_ok else [])
            )
            print(
                f"  {name:<10s} {lin.rise_time_s:8.3f} {chk.rise_time_s:8.3f} {lin.t90_s:8.3f} "
                f"{chk.t90_s:8.3f} {lin.step['Overshoot']:7.1f} {chk.overshoot_pct:7.1f} "
                f"{chk.oscillation:7.3f}  {'pass' if passed else 'FAIL (' + ', '.join(why) + ')'}",
                file=out,
            )
        builder = LoopBuilder(model, result.inner, result.guidance, args.guidance_dt)
        outer = verify_outer(
            args.airframe, output, model.alt_m, model.airspeed_mps, builder, args.guidance_dt
        )
        print(
            "  outer loops through the guidance autopilot (shaped references, linear driven by the same):",
            file=out,
        )
        print(
            f"  {'step':<10s} {'rise lin':>8s} {'rise NL':>8s} {'OS lin':>7s} {'OS NL':>7s}  result", file=out
        )
        for name, o_chk in outer.items():
            passed = o_chk.rise_matches()
            ok = ok and passed
            os_lin, os_nl = o_chk.overshoots_pct
            label = f"{name} {o_chk.nonlinear.step:+g}"
            print(
                f"  {label:<10s} {o_chk.linear_rise_s:8.3f} {o_chk.nonlinear.rise_time_s:8.3f} "
                f"{os_lin:7.1f} {os_nl:7.1f}  "
                f"{'pass' if passed else f'FAIL (rise differs > {RISE_TOLERANCE:.0%})'}",
                file=out,
            )
    print(
        f"Done in {time.perf_counter() - t_start:.1f} s ({result.evaluations} loop evaluations): "
        f"{'all targets met' if ok else 'targets or checks MISSED'}",
        file=out,
    )
    return 0 if ok else 1
