"""Coordinated-arrival figures measured from the MCAP tracks of a run (tests in wind).

Kept apart from the tests so a batch's per-case logs can be scored with the same code.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from uavsim.io.mcap_read import read_events, read_states


def _crossing_s(t: np.ndarray, d: np.ndarray, r: float) -> float | None:
    """First time the distance ``d(t)`` falls to ``r`` (linear between samples), or None."""
    inside = d <= r
    if not inside.any():
        return None
    i = int(np.argmax(inside))
    if i == 0:
        return float(t[0])
    f = (d[i - 1] - r) / (d[i - 1] - d[i])
    return float(t[i - 1] + f * (t[i] - t[i - 1]))


def flown_arrivals(
    run_dir: Path, raw: dict[str, Any], summary: dict[str, Any]
) -> dict[str, dict[int, float]]:
    """Arrival time of each assigned striker at each target, from the tracks in ``run.mcap``.

    Arrival = first time the striker is within the release range (horizontal) of its target,
    interpolated between logged samples. A striker recalled before it got there -- the
    target fell to the first weapon, so it was freed -- is given the time it *would* have
    arrived: the first arrival at that target plus its remaining distance to the release
    circle over its ground speed then (both from the track). A striker that was not on its
    way to the target at all at that moment is left out.

    The strikers of a target are the participants of its last coordination (``eta`` event,
    less later ``dropout`` s) before it fell, or its ``assigned_uavs`` without events; only
    crossings from that coordination until 1 s after the target fell count (a striker passing
    a destroyed target on its way elsewhere is not an arrival).

    Parameters
    ----------
    run_dir : Path
        Run folder holding ``run.mcap``.
    raw : dict
        The scenario as flown (TOML tables): ``mission.release_range_m`` and ``targets``.
    summary : dict
        The run's summary (``targets[*].assigned_uavs``).

    Returns
    -------
    dict
        Target id -> {uav id: arrival time [s]}.
    """
    states = read_states(run_dir / "run.mcap")
    events = read_events(run_dir / "run.mcap")
    release = float(raw["mission"]["release_range_m"])
    pos = {t["id"]: np.array(t["position_enu_m"][:2], float) for t in raw["targets"]}
    out: dict[str, dict[int, float]] = {}
    for tgt in summary["targets"]:
        fell = tgt.get("time_destroyed_s")
        end = math.inf if fell is None else float(fell) + 1.0
        start, who = _participants(events, tgt["id"], end)
        if not who:
            start, who = -math.inf, [int(u) for u in tgt["assigned_uavs"]]
        tracks = {}
        for uid in who:
            s = states[uid]
            keep = (s["t_s"] >= start) & (s["t_s"] <= end)
            sub = {k: v[keep] for k, v in s.items()}
            tracks[uid] = (sub["t_s"], np.hypot(*(sub["pos_enu_m"][:, :2] - pos[tgt["id"]]).T), sub)
        times = {u: _crossing_s(t, d, release) if t.size else None for u, (t, d, _) in tracks.items()}
        got = {u: x for u, x in times.items() if x is not None}
        if not got:
            continue
        first = min(got.values())
        for u, x in times.items():
            if x is not None:
                continue
            t, d, s = tracks[u]
            if not t.size:
                continue
            k = min(int(np.searchsorted(t, first)), len(t) - 1)
            v = s["vel_enu_mps"][k, :2]
            to_tgt = pos[tgt["id"]] - s["pos_enu_m"][k, :2]
            closing = float(v @ to_tgt) / max(float(np.hypot(*to_tgt)), 1e-9)
            if closing > 1.0:  # still running in at the first arrival
                got[u] = first + (d[k] - release) / closing
        out[tgt["id"]] = got
    return out


def _participants(events: list[dict[str, Any]], tid: str, before_s: float) -> tuple[float, list[int]]:
    """Time and participants of the last ``eta`` coordination of ``tid`` before ``before_s``."""
    t0, who = -math.inf, []
    for e in events:
        if e["t_s"] > before_s:
            break
        data = e.get("data") or {}
        if e["kind"] == "eta" and data.get("target") == tid:
            t0, who = float(e["t_s"]), [int(u) for u in data.get("t_amin_s", {})]
        elif e["kind"] == "dropout" and e.get("uav_id") in who and tid in e.get("text", ""):
            who.remove(e["uav_id"])
    return t0, who


def flown_spreads(run_dir: Path, raw: dict[str, Any], summary: dict[str, Any]) -> dict[str, float]:
    """Arrival spread [s] per target with at least two strikers (:func:`flown_arrivals`)."""
    return {
        tid: max(a.values()) - min(a.values())
        for tid, a in flown_arrivals(run_dir, raw, summary).items()
        if len(a) >= 2
    }
