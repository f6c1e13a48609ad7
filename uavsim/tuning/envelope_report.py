"""Plots and markdown summary of an envelope design (``uavsim tune ... --envelope --report DIR``).

Files written to ``DIR``:

* ``report.md`` -- the worst margins per loop (grid, mid-points, uncertainty sweep), the
  flying-qualities misses, the corner steps and the timings; readable in a minute;
* ``bode_<loop>.png`` -- Bode plot of each loop at the slowest, cruise and fastest grid point
  (full tanks) with its gain and phase margins marked;
* ``schedules.png`` -- every scheduled gain over dynamic pressure: the point designs and the
  smoothed schedule;
* ``margin_map.png`` -- per loop, the margin ratio ``min(GM / GM_target, PM / PM_target)`` (or
  the disk margin ratio when that is better) over airspeed and height;
* ``steps.png`` -- nonlinear JSBSim and linear inner-loop steps at the envelope corners.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uavsim.tuning.design import LOOPS, LoopBuilder, Targets, margins  # noqa: E402
from uavsim.tuning.envelope import DISK_MARGIN_MIN, EnvelopeResult, LoopCheck, scheduled_gains  # noqa: E402


def _ratio(lc: LoopCheck, targets: Targets) -> float:
    classical = min(lc.gm_db / targets.gm_db, lc.pm_deg / targets.pm_deg)
    return max(classical, lc.disk_margin / DISK_MARGIN_MIN) if lc.stable else 0.0


def _bode(out: Path, result: EnvelopeResult, dt: float) -> None:
    full = [pc for pc in result.grid if pc.condition.fuel_fraction == 1.0]
    if not full:
        return
    picks = sorted(full, key=lambda pc: pc.qbar_psf)
    points = [picks[0], picks[len(picks) // 2], picks[-1]]
    w = np.logspace(-2, 2.5, 400)
    for spec in LOOPS:
        fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        for pc in points:
            model = result.models[pc.condition]
            inner, guid = scheduled_gains(result.schedule, result.inner, result.guidance, model.qbar_psf)
            loop = LoopBuilder(model, inner, guid, dt).loop_transfer(spec)
            resp = np.asarray(loop(1j * w)).reshape(-1)
            mag = 20.0 * np.log10(np.abs(resp))
            ph = np.degrees(np.unwrap(np.angle(resp)))
            gm, pm, wc = margins(loop)
            lab = f"{pc.condition.label}: GM {gm:.1f} dB, PM {pm:.1f} deg"
            (line,) = ax_m.semilogx(w, mag, label=lab)
            ax_p.semilogx(w, ph, color=line.get_color())
            if math.isfinite(wc):
                ax_m.axvline(wc, color=line.get_color(), ls=":", lw=0.8)
        ax_m.axhline(0.0, color="k", lw=0.6)
        for k in range(-3, 2):
            ax_p.axhline(-180.0 + 360.0 * k, color="k", lw=0.4, ls="--")
        ax_m.set_ylabel("|L| [dB]")
        ax_p.set_ylabel("phase [deg]")
        ax_p.set_xlabel("frequency [rad/s]")
        ax_m.set_title(f"{result.type_name} {spec.name} loop (broken at {spec.joint}), scheduled gains")
        ax_m.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / f"bode_{spec.name}.png", dpi=90)
        plt.close(fig)


def _schedules(out: Path, result: EnvelopeResult) -> None:
    names = [("inner", k) for k in result.schedule.inner] + [
        ("guidance", k) for k in result.schedule.guidance
    ]
    cols = 4
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.6 * rows), squeeze=False)
    q_bp = np.array(result.schedule.qbar_psf)
    q_fine = np.linspace(q_bp[0], q_bp[-1], 200)
    for ax, (table, key) in zip(axes.flat, names):
        tab = result.schedule.inner if table == "inner" else result.schedule.guidance
        for fuel, mk in ((1.0, "o"), (0.1, "x")):
            pts = [
                (q, (gi if table == "inner" else gg)[key])
                for c, q, gi, gg in result.point_gains
                if c.fuel_fraction == fuel
            ]
            if pts:
                qq, vv = zip(*pts)
                ax.plot(qq, vv, mk, ms=4, alpha=0.6, label=f"point designs, fuel {fuel:.0%}")
        ax.plot(q_fine, np.interp(q_fine, q_bp, tab[key]), "k-", lw=1.5, label="schedule")
        ax.plot(q_bp, tab[key], "ks", ms=4)
        ax.set_title(key, fontsize=9)
        ax.set_xlabel("qbar [psf]", fontsize=8)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=6)
    fig.suptitle(f"{result.type_name}: gain schedule on dynamic pressure")
    fig.tight_layout()
    fig.savefig(out / "schedules.png", dpi=90)
    plt.close(fig)


def _margin_map(out: Path, result: EnvelopeResult, targets: Targets) -> None:
    fig, axes = plt.subplots(2, 4, figsize=(16, 7), squeeze=False)
    checks = result.grid + result.mids
    for ax, spec in zip(axes.flat, LOOPS):
        for fuel, mk in ((1.0, "o"), (0.1, "^")):
            sel = [pc for pc in checks if pc.condition.fuel_fraction == fuel]
            v = [pc.condition.speed_mps + (0.3 if fuel < 1.0 else 0.0) for pc in sel]
            h = [pc.condition.alt_m for pc in sel]
            r = [_ratio(pc.loops[spec.name], targets) for pc in sel]
            sc = ax.scatter(
                v, h, c=r, marker=mk, cmap="RdYlGn", vmin=0.5, vmax=2.0, s=45, edgecolors="k", linewidths=0.3
            )
        ax.set_title(f"{spec.name}: margin / target", fontsize=9)
        ax.set_xlabel("TAS [m/s]", fontsize=8)
        ax.set_ylabel("height [m]", fontsize=8)
    fig.colorbar(sc, ax=axes.flat[-1])
    axes.flat[-1].axis("off")
    fig.suptitle(
        f"{result.type_name}: margin ratio (>= 1 meets the target; o full tanks, ^ near-empty; grid and mid-points)"
    )
    fig.tight_layout()
    fig.savefig(out / "margin_map.png", dpi=90)
    plt.close(fig)


def _steps(out: Path, steps) -> None:
    if not steps:
        return
    corners = list(dict.fromkeys(s.condition for s in steps))
    fig, axes = plt.subplots(2, len(corners), figsize=(4 * len(corners), 6), squeeze=False)
    for j, c in enumerate(corners):
        for i, name in enumerate(("nz", "roll_rate")):
            ax = axes[i, j]
            for s in steps:
                if s.condition == c and s.name == name:
                    ax.plot(s.check.t_s, s.check.y, label="JSBSim")
                    ax.plot(s.linear_t, s.linear_y, "--", label="linear")
                    ax.set_xlim(0.0, float(s.check.t_s[-1]))
            ax.set_title(f"{name} step, {c.label}", fontsize=8)
            ax.set_xlabel("t [s]", fontsize=8)
            ax.axhline(1.0, color="k", lw=0.5)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "steps.png", dpi=90)
    plt.close(fig)


def markdown(result: EnvelopeResult, targets: Targets, rows, steps, command: str) -> str:
    """The report text."""
    lines = [
        f"# Envelope design of {result.type_name}",
        "",
        f"`{command}`; targets GM >= {targets.gm_db:g} dB and PM >= {targets.pm_deg:g} deg, or disk margin "
        f">= {DISK_MARGIN_MIN}. Gains frozen at each point's dynamic pressure (the scheduled values).",
        f"Grid {len(result.grid)} points, mid-points {len(result.mids)}, uncertainty sweep {len(result.sweep)} "
        f"(mass +-15 %, CG +-5 % MAC, control power +-20 %, all combinations, at the envelope corners).",
        "",
        "| set | loop | worst GM [dB] | worst PM [deg] | worst disk margin | points missing |",
        "|---|---|---:|---:|---:|---:|",
    ]
    lines += [
        f"| {k} | {loop} | {gm:.1f} | {pm:.1f} | {dm:.2f} | {bad}/{n} |"
        for k, loop, gm, pm, dm, bad, n in rows
    ]
    fails = result.failures(targets)
    lines += [
        "",
        f"**Margin misses:** {len(fails)}"
        + (": " + "; ".join(f"{a} {b}" for a, b in fails[:20]) if fails else ""),
    ]
    fq_bad = [pc for pc in result.grid if not pc.level1]
    lines += [
        "",
        f"**MIL-F-8785C Level 1** (pitch-rate and yaw dampers closed): {len(result.grid) - len(fq_bad)}/{len(result.grid)} grid points.",
    ]
    lines += [f"- {pc.condition.label}: {'; '.join(pc.fq_misses)}" for pc in fq_bad]
    if steps:
        lines += [
            "",
            "**Nonlinear steps at the corners** (JSBSim, gains of the corner's qbar):",
            "",
            "| corner | step | rise linear [s] | rise JSBSim [s] | t90 [s] | overshoot [%] | result |",
            "|---|---|---:|---:|---:|---:|---|",
        ]
        lines += [
            f"| {s.condition.label} | {s.name} | {s.linear_rise_s:.3f} | {s.check.rise_time_s:.3f} | "
            f"{s.check.t90_s:.3f} | {s.check.overshoot_pct:.1f} | {'pass' if s.passed else 'FAIL'} |"
            for s in steps
        ]
    q = result.schedule.qbar_psf
    lines += ["", f"**Schedule** breakpoints qbar = {', '.join(f'{x:g}' for x in q)} psf:", ""]
    lines += ["| gain | " + " | ".join(f"{x:g}" for x in q) + " |", "|---|" + "---:|" * len(q)]
    for tab in (result.schedule.inner, result.schedule.guidance):
        lines += [f"| {k} | " + " | ".join(f"{x:.3g}" for x in v) + " |" for k, v in tab.items()]
    if result.skipped:
        lines += ["", "**No trim** (left out): " + "; ".join(result.skipped)]
    if result.repairs:
        lines += ["", "**Refits:** " + "; ".join(result.repairs)]
    lines += ["", "**Timings:** " + ", ".join(f"{k} {v:.0f} s" for k, v in result.timings.items())]
    lines += ["", "Plots: `bode_<loop>.png`, `schedules.png`, `margin_map.png`, `steps.png`.", ""]
    return "\n".join(lines)


def write_report(
    directory: Path, result: EnvelopeResult, targets: Targets, rows, steps, dt: float, command: str
) -> Path:
    """Write every plot and ``report.md`` into ``directory``; returns the markdown path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _bode(out, result, dt)
        _schedules(out, result)
        _margin_map(out, result, targets)
        _steps(out, steps)
    path = out / "report.md"
    path.write_text(markdown(result, targets, rows, steps, command))
    return path


__all__ = ["markdown", "write_report"]
