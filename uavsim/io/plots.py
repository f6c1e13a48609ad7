"""Situation plots of a run from its MCAP log (matplotlib, Agg backend, PNG output).

* ``situation.png``: 2-D map in ENU km: radar and weapon rings, no-fly and weather zones,
  targets, planned routes (dashed) vs flown tracks (solid), events marked on the tracks.
* ``trajectories_3d.png``: 3-D flown tracks with planned routes and threat footprints; the
  axes span the flight (tracks and routes), not the threat volumes.

Both have a key for the UAV colours (one entry per UAV, or per class for large fleets),
time ticks along the tracks, intact (red star) vs destroyed (black cross) targets, and
the 2-D map one marker + colour per event kind with its own legend.

Every drawn track carries the matplotlib ``gid`` ``"track-<sysid>"`` (planned routes
``"planned-<sysid>"``) so that callers and tests can find them in the figure.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.markers import MarkerStyle  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from uavsim.io.foxglove_msgs import uav_class  # noqa: E402
from uavsim.io.mcap_read import iter_messages, read_events, read_routes, read_states, read_world  # noqa: E402

_KM = 1e-3
#: Marker and colour per known event kind (one glyph per kind); other kinds cycle through
#: the spare markers with tab20 colours.
EVENT_STYLE: dict[str, tuple[str, str]] = {
    "uav_lost": ("X", "black"),
    "crashed": ("x", "dimgray"),
    "detected": ("o", "gold"),
    "shot": ("1", "red"),
    "weapon_released": ("v", "crimson"),
    "target_destroyed": ("*", "black"),
    "target_missed": ("4", "orange"),
    "replan": ("P", "tab:purple"),
    "popup_threat": ("^", "magenta"),
    "split": ("D", "tab:cyan"),
    "on_station": ("s", "tab:blue"),
    "station_moved": ("$M$", "tab:blue"),
    "egress": ("<", "tab:brown"),
    "returned": ("h", "tab:green"),
    "dropout": ("8", "tab:pink"),
    "reallocation": ("d", "tab:olive"),
    "hold": ("p", "tab:gray"),
    "sim_control": ("H", "teal"),
    "rtl": (">", "tab:red"),
    "arrival": ("o", "white"),
    "jammed": ("$J$", "tab:blue"),
    "tracked": ("$T$", "darkorange"),
    "route": (".", "tab:gray"),
    "separation": ("$S$", "red"),
    "gcs_command": ("H", "tab:red"),
}
_SPARE_MARKERS = ["$a$", "$b$", "$c$", "$d$", "$e$", "$f$", "$g$", "$h$", "$i$", "$j$"]
#: Above this many UAVs the colour key lists classes, not UAVs.
MAX_UAV_LEGEND = 16


def event_style(kind: str, k: int = 0) -> tuple[str, Any]:
    """Marker and colour of event kind ``kind`` (``k``: its index among unknown kinds)."""
    if kind in EVENT_STYLE:
        return EVENT_STYLE[kind]
    return _SPARE_MARKERS[k % len(_SPARE_MARKERS)], plt.get_cmap("tab20")(k % 20)


def destroyed_targets(mcap_path: Path, events: list[dict]) -> set[str]:
    """Target ids destroyed during the run: the last ``/planning`` table, else the events' text."""
    import json
    import re

    out: set[str] = set()
    for _, _, _, data in iter_messages(mcap_path, {"/planning"}, allow_truncated=True):
        out = {r["target"] for r in json.loads(data).get("targets", []) if r.get("status") == "destroyed"}
    for ev in events:
        if ev["kind"] == "target_destroyed":
            m = re.match(r"target (\S+) destroyed", ev.get("text", ""))
            if m:
                out.add(m.group(1))
    return out


def tick_period_s(duration_s: float) -> float:
    """A round time-tick spacing [s] giving about 6-12 ticks over ``duration_s``."""
    for step in (5, 10, 15, 30, 60, 120, 300, 600, 900, 1800, 3600):
        if duration_s / step <= 12:
            return float(step)
    return 3600.0 * math.ceil(duration_s / 3600.0 / 12)


def _time_ticks(s: dict[str, np.ndarray], step: float) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] at multiples of ``step`` inside the track and the (k, 3) positions there."""
    t = s["t_s"]
    good = np.all(np.isfinite(s["pos_enu_m"]), axis=1)
    if good.sum() < 2:
        return np.empty(0), np.empty((0, 3))
    t, p = t[good], s["pos_enu_m"][good]
    ticks = np.arange(math.ceil(t[0] / step) * step, t[-1] + 1e-9, step)
    ticks = ticks[ticks > t[0] + 1e-9] if len(ticks) > 1 else ticks
    return ticks, np.column_stack([np.interp(ticks, t, p[:, k]) for k in range(3)])


def _uav_key(ax, world: dict, colors: dict[int, tuple], loc: str) -> Any:
    """A legend for the UAV colours: one entry per UAV, or one per class for large fleets."""
    from matplotlib.lines import Line2D

    types = {int(u["id"]): str(u.get("type", "")) for u in world.get("uavs", [])}
    if len(colors) <= MAX_UAV_LEGEND:
        handles = [
            Line2D([], [], color=c, lw=2, label=f"UAV {uid} ({types.get(uid, '?')})")
            for uid, c in sorted(colors.items())
        ]
        title = "UAVs"
    else:
        by_cls: dict[str, list[int]] = {}
        for uid in colors:
            by_cls.setdefault(uav_class(types.get(uid, "")) or "-", []).append(uid)
        names = {"A": "class A (EW)", "B": "class B (strike)"}
        handles = [
            Line2D(
                [],
                [],
                color=colors[min(ids)],
                lw=3,
                label=f"{names.get(c, c)}: {len(ids)} UAVs {min(ids)}-{max(ids)}",
            )
            for c, ids in sorted(by_cls.items())
        ]
        title = "UAV classes (shades within a class)"
    leg = ax.legend(handles=handles, loc=loc, fontsize=7, title=title, title_fontsize=7, framealpha=0.85)
    ax.add_artist(leg)
    return leg


def uav_colors(uavs: list[dict[str, Any]], ids: list[int]) -> dict[int, tuple]:
    """One colour per sysid: class-A types in blues/greens, class-B in reds/oranges, others grey-purple."""
    types = {int(u["id"]): str(u.get("type", "")) for u in uavs}
    groups: dict[str, list[int]] = {}
    for i in ids:
        groups.setdefault(uav_class(types.get(i, "")), []).append(i)
    cmaps = {"A": plt.get_cmap("winter"), "B": plt.get_cmap("autumn")}
    out: dict[int, tuple] = {}
    for cls, members in groups.items():
        cmap = cmaps.get(cls, plt.get_cmap("cool"))
        for k, i in enumerate(sorted(members)):
            out[i] = cmap(0.1 + 0.8 * k / max(1, len(members) - 1))
    return out


def _event_positions(events: list[dict], states: dict[int, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Event kind -> (m, 3) ENU positions: the UAV's position at the event time, or ``data.pos_enu_m``."""
    pts: dict[str, list[np.ndarray]] = {}
    for ev in events:
        p = None
        uid = ev.get("uav_id")
        if uid is not None and uid in states and len(states[uid]["t_s"]):
            s = states[uid]
            t = np.clip(ev["t_s"], s["t_s"][0], s["t_s"][-1])
            p = np.array([np.interp(t, s["t_s"], s["pos_enu_m"][:, k]) for k in range(3)])
        elif isinstance(ev.get("data"), dict) and "pos_enu_m" in ev["data"]:
            p = np.asarray(ev["data"]["pos_enu_m"], dtype=float)[:3]
        if p is not None and np.all(np.isfinite(p)):
            pts.setdefault(ev["kind"], []).append(p)
    return {k: np.array(v) for k, v in pts.items()}


def _draw_threats_2d(ax, world: dict) -> None:
    for th in world.get("threats", []):
        kind = th.get("kind")
        if kind == "radar":
            e, n = th["pos_enu_m"][0] * _KM, th["pos_enu_m"][1] * _KM
            ax.add_patch(
                Circle((e, n), th["range_m"] * _KM, fc=(1, 0.6, 0, 0.08), ec="darkorange", lw=1.2, ls="--")
            )
            ax.plot(e, n, "^", color="darkorange", ms=8)
            ax.annotate(f"radar {th['id']}", (e, n), textcoords="offset points", xytext=(5, 5), fontsize=7)
        elif kind == "weapon":
            e, n = th["pos_enu_m"][0] * _KM, th["pos_enu_m"][1] * _KM
            ax.add_patch(Circle((e, n), th["r_max_m"] * _KM, fc=(0.9, 0, 0, 0.10), ec="red", lw=1.4))
            if th.get("r_min_m", 0) > 0:
                ax.add_patch(Circle((e, n), th["r_min_m"] * _KM, fc="none", ec="red", lw=0.8, ls=":"))
            ax.plot(e, n, "s", color="red", ms=7)
            ax.annotate(f"weapon {th['id']}", (e, n), textcoords="offset points", xytext=(5, -10), fontsize=7)
        elif kind in ("nfz", "weather"):
            poly = np.asarray(th["polygon_enu_m"], dtype=float)[:, :2] * _KM
            style = (
                dict(fc=(0.7, 0, 0.7, 0.15), ec="purple", hatch="//")
                if kind == "nfz"
                else dict(fc=(0.4, 0.4, 0.5, 0.25), ec="slategray", hatch="..")
            )
            ax.add_patch(Polygon(poly, closed=True, lw=1.2, **style))
            c = poly.mean(axis=0)
            ax.annotate(f"{kind} {th['id']}", c, fontsize=7, ha="center")


def situation_figure(
    states: dict[int, dict[str, np.ndarray]],
    world: dict,
    routes: dict[int, list[tuple[float, np.ndarray]]],
    events: list[dict],
    destroyed: set[str] | None = None,
) -> Figure:
    """2-D situation map (ENU km); ``destroyed`` = ids of the targets destroyed."""
    destroyed = destroyed or set()
    fig, ax = plt.subplots(figsize=(11, 9), dpi=110)
    _draw_threats_2d(ax, world)
    for tg in world.get("targets", []):
        e, n = tg["pos_enu_m"][0] * _KM, tg["pos_enu_m"][1] * _KM
        dead = str(tg["id"]) in destroyed
        (mk,) = ax.plot(
            e,
            n,
            "X" if dead else "*",
            color="k" if dead else "darkred",
            ms=13 if dead else 14,
            mec="k",
            mew=0.5,
        )
        mk.set_gid(f"target-{tg['id']}-{'destroyed' if dead else 'intact'}")
        ax.annotate(
            f"{tg['id']}" + (" destroyed" if dead else ""),
            (e, n),
            textcoords="offset points",
            xytext=(6, 6),
            fontsize=8,
            color="k" if dead else "darkred",
        )
    for base in world.get("bases", {}).values():
        ax.plot(base[0] * _KM, base[1] * _KM, "o", color="k", mfc="none", ms=9)
    colors = uav_colors(world.get("uavs", []), sorted(set(states) | set(routes)))
    for uid, hist in sorted(routes.items()):
        for k, (_, wps) in enumerate(hist):
            last = k == len(hist) - 1
            (ln,) = ax.plot(
                wps[:, 0] * _KM,
                wps[:, 1] * _KM,
                "--" if last else ":",
                color=colors.get(uid, "grey"),
                lw=1.0 if last else 0.7,
                alpha=0.8 if last else 0.5,
            )
            ln.set_gid(f"planned-{uid}" if k == 0 else f"replanned-{uid}-{k}")
    step = tick_period_s(max((float(s["t_s"][-1]) for s in states.values() if len(s["t_s"])), default=0.0))

    def _length(s: dict[str, np.ndarray]) -> float:
        p = s["pos_enu_m"][np.all(np.isfinite(s["pos_enu_m"]), axis=1)]
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0

    first = max(states, key=lambda u: _length(states[u])) if states else None  # the clearest track
    for uid, s in sorted(states.items()):
        p = s["pos_enu_m"]
        (ln,) = ax.plot(p[:, 0] * _KM, p[:, 1] * _KM, "-", color=colors.get(uid, "k"), lw=1.6)
        ln.set_gid(f"track-{uid}")
        good = np.flatnonzero(np.all(np.isfinite(p), axis=1))
        if good.size:
            end = p[good[-1]]
            ax.annotate(str(uid), (end[0] * _KM, end[1] * _KM), fontsize=6, color=colors.get(uid, "k"))
        ticks, tp = _time_ticks(s, step)
        if len(ticks):
            sc = ax.scatter(
                tp[:, 0] * _KM,
                tp[:, 1] * _KM,
                s=9,
                color=colors.get(uid, "k"),
                edgecolors="k",
                linewidths=0.4,
                zorder=4,
            )
            sc.set_gid(f"ticks-{uid}")
            if uid == first:  # label the longest track only: the others share the same instants
                for t, q in zip(ticks, tp):
                    ax.annotate(
                        f"{t:.0f} s",
                        (q[0] * _KM, q[1] * _KM),
                        textcoords="offset points",
                        xytext=(3, -8),
                        fontsize=6,
                    )
    ev_handles = []
    spare = 0
    for kind, pts in sorted(_event_positions(events, states).items()):
        marker, color = event_style(kind, spare)
        spare += kind not in EVENT_STYLE
        sc = ax.scatter(
            pts[:, 0] * _KM,
            pts[:, 1] * _KM,
            marker=marker,
            s=60,
            color=color,
            edgecolors="k" if MarkerStyle(marker).is_filled() else None,  # line markers have no face
            linewidths=0.3,
            zorder=5,
            label=f"{kind} ({len(pts)})",
        )
        sc.set_gid(f"event-{kind}")
        ev_handles.append(sc)
    from matplotlib.lines import Line2D

    style = [
        Line2D([], [], ls="-", color="grey", label="flown track"),
        Line2D([], [], ls="--", color="grey", label="planned route"),
        Line2D([], [], ls="", marker="o", ms=4, color="grey", mec="k", label=f"time tick every {step:.0f} s"),
        Line2D([], [], ls="", marker="*", ms=10, color="darkred", label="target intact"),
        Line2D([], [], ls="", marker="X", ms=9, color="k", label="target destroyed"),
        Line2D([], [], ls="", marker="o", mfc="none", color="k", label="base (home)"),
    ]
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("East [km]")
    ax.set_ylabel("North [km]")
    ax.set_title(f"Situation: {world.get('name', 'run')}")
    ax.grid(True, alpha=0.3)
    _uav_key(ax, world, colors, "upper left")
    if ev_handles:
        leg = ax.legend(
            handles=ev_handles,
            loc="lower right",
            fontsize=7,
            title="events",
            title_fontsize=7,
            framealpha=0.85,
        )
        leg.set_gid("legend-events")
        ax.add_artist(leg)
    ax.legend(handles=style, loc="upper right", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    return fig


def flight_box(
    states: dict[int, dict[str, np.ndarray]], routes: dict[int, list[tuple[float, np.ndarray]]]
) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) ENU corners [m] of the flown tracks and latest routes, with a margin; z from 0."""
    pts = [s["pos_enu_m"] for s in states.values()] + [h[-1][1] for h in routes.values() if h]
    allp = np.vstack([p for p in pts if len(p)]) if pts else np.zeros((1, 3))
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if not len(allp):
        allp = np.zeros((1, 3))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = np.maximum(hi - lo, 200.0)
    lo, hi = lo - 0.08 * span, hi + 0.08 * span
    lo[2], hi[2] = min(0.0, lo[2]), max(hi[2], 100.0)
    return lo, hi


def trajectories_3d_figure(
    states: dict[int, dict[str, np.ndarray]],
    world: dict,
    routes: dict[int, list[tuple[float, np.ndarray]]],
    destroyed: set[str] | None = None,
) -> Figure:
    """3-D flown tracks (km) with latest planned routes and threat footprints; axes span the flight."""
    destroyed = destroyed or set()
    fig = plt.figure(figsize=(11, 9), dpi=110)
    ax = fig.add_subplot(projection="3d")
    colors = uav_colors(world.get("uavs", []), sorted(set(states) | set(routes)))
    lo, hi = flight_box(states, routes)
    ang = np.linspace(0, 2 * np.pi, 90)
    for th in world.get("threats", []):
        if th.get("kind") in ("radar", "weapon"):
            r = th["range_m"] if th["kind"] == "radar" else th["r_max_m"]
            e, n, u = th["pos_enu_m"]
            ax.plot(
                (e + r * np.cos(ang)) * _KM,
                (n + r * np.sin(ang)) * _KM,
                np.full_like(ang, u * _KM),
                color="darkorange" if th["kind"] == "radar" else "red",
                lw=0.8,
                axlim_clip=True,  # a 9 km radar ring must not stretch the view of a 3 km flight
            )
        elif th.get("kind") in ("nfz", "weather"):
            poly = np.asarray(th["polygon_enu_m"], dtype=float)
            poly = np.vstack([poly, poly[:1]])
            # the zone's band clipped to the flight's height range (an unbounded band is +-1e5 m)
            for z in (max(th["z_min_m"], lo[2]), min(th["z_max_m"], hi[2])):
                ax.plot(
                    poly[:, 0] * _KM,
                    poly[:, 1] * _KM,
                    np.full(len(poly), z * _KM),
                    color="purple",
                    lw=0.7,
                    axlim_clip=True,
                )
    for tg in world.get("targets", []):
        dead = str(tg["id"]) in destroyed
        ax.scatter(
            *(np.asarray(tg["pos_enu_m"], dtype=float) * _KM),
            marker="X" if dead else "*",
            s=70 if dead else 80,
            color="k" if dead else "darkred",
        )
    for uid, hist in sorted(routes.items()):
        wps = hist[-1][1]
        (ln,) = ax.plot(
            wps[:, 0] * _KM, wps[:, 1] * _KM, wps[:, 2] * _KM, "--", color=colors.get(uid, "grey"), lw=0.8
        )
        ln.set_gid(f"planned-{uid}")
    for uid, s in sorted(states.items()):
        p = s["pos_enu_m"]
        (ln,) = ax.plot(p[:, 0] * _KM, p[:, 1] * _KM, p[:, 2] * _KM, "-", color=colors.get(uid, "k"), lw=1.3)
        ln.set_gid(f"track-{uid}")
    step = tick_period_s(max((float(s["t_s"][-1]) for s in states.values() if len(s["t_s"])), default=0.0))
    for uid, s in sorted(states.items()):
        ticks, tp = _time_ticks(s, step)
        if len(ticks):
            ax.scatter(
                tp[:, 0] * _KM,
                tp[:, 1] * _KM,
                tp[:, 2] * _KM,
                s=8,
                color=colors.get(uid, "k"),
                edgecolors="k",
                linewidths=0.3,
            )
    ax.set_xlim(lo[0] * _KM, hi[0] * _KM)
    ax.set_ylim(lo[1] * _KM, hi[1] * _KM)
    ax.set_zlim(lo[2] * _KM, hi[2] * _KM)
    _uav_key(ax, world, colors, "upper left")
    ax.text2D(
        0.99,
        0.01,
        f"dots: every {step:.0f} s; X: target destroyed",
        transform=ax.transAxes,
        ha="right",
        fontsize=7,
    )
    ax.set_xlabel("East [km]")
    ax.set_ylabel("North [km]")
    ax.set_zlabel("Up [km]")
    ax.set_title(f"Trajectories: {world.get('name', 'run')}")
    fig.tight_layout()
    return fig


def plot_run(mcap_path: Path, out_dir: Path | None = None) -> list[Path]:
    """Write ``situation.png`` and ``trajectories_3d.png`` for a run log; returns the paths.

    ``out_dir`` defaults to the MCAP file's directory.
    """
    mcap_path = Path(mcap_path)
    out_dir = Path(out_dir) if out_dir is not None else mcap_path.parent
    out_dir.mkdir(parents=True, exist_ok=True)
    states = read_states(mcap_path)
    if not states:
        raise ValueError(f"{mcap_path}: no UAV state messages to plot")
    world = read_world(mcap_path)
    routes = read_routes(mcap_path)
    events = read_events(mcap_path)
    destroyed = destroyed_targets(mcap_path, events)
    paths = []
    for name, fig in (
        ("situation.png", situation_figure(states, world, routes, events, destroyed)),
        ("trajectories_3d.png", trajectories_3d_figure(states, world, routes, destroyed)),
    ):
        path = out_dir / name
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths
