"""Coordinated-arrival figures measured from the MCAP tracks of a run (tests in wind).

Kept apart from the tests so a batch's per-case logs can be scored with the same code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uavsim.io.mcap_read import read_states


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
    release = float(raw["mission"]["release_range_m"])
    pos = {t["id"]: np.array(t["position_enu_m"][:2], float) for t in raw["targets"]}
    out: dict[str, dict[int, float]] = {}
    for tgt in summary["targets"]:
        tracks = {}
        for uid in tgt["assigned_uavs"]:
            s = states[int(uid)]
            tracks[int(uid)] = (s["t_s"], np.hypot(*(s["pos_enu_m"][:, :2] - pos[tgt["id"]]).T), s)
        times = {u: _crossing_s(t, d, release) for u, (t, d, _) in tracks.items()}
        got = {u: x for u, x in times.items() if x is not None}
        if not got:
            continue
        first = min(got.values())
        for u, x in times.items():
            if x is not None:
                continue
            t, d, s = tracks[u]
            k = min(int(np.searchsorted(t, first)), len(t) - 1)
            v = s["vel_enu_mps"][k, :2]
            to_tgt = pos[tgt["id"]] - s["pos_enu_m"][k, :2]
            closing = float(v @ to_tgt) / max(float(np.hypot(*to_tgt)), 1e-9)
            if closing > 1.0:  # still running in at the first arrival
                got[u] = first + (d[k] - release) / closing
        out[tgt["id"]] = got
    return out


def flown_spreads(run_dir: Path, raw: dict[str, Any], summary: dict[str, Any]) -> dict[str, float]:
    """Arrival spread [s] per target with at least two strikers (:func:`flown_arrivals`)."""
    return {
        tid: max(a.values()) - min(a.values())
        for tid, a in flown_arrivals(run_dir, raw, summary).items()
        if len(a) >= 2
    }
