"""Acceptance of issue 12's sensors (slow): the shipped scenarios flown on tactical sensors.

Scored on the truth (not on what the aircraft believe): the formation's slot errors are
recomputed each tick from the true leader and wingman states with the controller's own slots,
and the minimum separation from the true positions of every pair of flying aircraft.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import uavsim.runner as runner
from uavsim.formation.geometry import slot_positions

pytestmark = pytest.mark.slow

TACTICAL = {"sensors.profile": "tactical"}


_BUILT: list = []


def _unwrap(c):
    """A formation group's controller behind the runner's wrapper (else ``c``)."""
    return getattr(c, "ctl", c)


def _fly(monkeypatch, scenario, overrides=TACTICAL, out_dir=None):
    """Run ``scenario`` (a shipped name or a Scenario); (summary, true slot RMS [m], true min separation [m])."""
    built = _BUILT
    built.clear()
    real = runner.build_controllers

    def spy(*a, **kw):
        ctls, parts = real(*a, **kw)
        built.extend(ctls)
        return ctls, parts

    monkeypatch.setattr(runner, "build_controllers", spy)
    slot_err: list[float] = []
    min_sep = [math.inf]

    def on_tick(t_s, fleet):
        pos = np.array([m.state.pos_enu_m for m in fleet.members.values() if m.alive])
        if len(pos) > 1:
            d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
            d[np.diag_indices(len(pos))] = np.inf
            min_sep[0] = min(min_sep[0], float(d.min()))
        for c in built:
            c = _unwrap(c)
            log = getattr(c, "log", None)
            if log is None or not getattr(log, "formed", None) or not log.formed[-1] or log.turning[-1]:
                continue
            lead = fleet.members[c.leader].state
            wing = [m for m in c.alive if m != c.leader and fleet.members[m].alive]
            if not wing:
                continue
            slots = slot_positions(
                lead.pos_enu_m, lead.course_rad, np.array([c.slots[m].as_array() for m in wing])
            )
            true = np.array([fleet.members[m].state.pos_enu_m for m in wing])
            slot_err.extend(np.linalg.norm(true - slots, axis=1).tolist())

    path = f"scenarios/{scenario}.toml" if isinstance(scenario, str) else scenario
    s = runner.run_scenario(path, overrides=overrides, on_tick=on_tick, out_dir=out_dir)
    rms = math.sqrt(np.mean(np.square(slot_err))) if slot_err else None
    return s, rms, min_sep[0]


def _check_navigation(s):
    nav = s["navigation"]
    assert nav["profile"] == "tactical" and nav["estimator"] == "kalman"
    for u in nav["uavs"]:
        # neither zero (the estimate is not the truth) nor beyond what the sensors explain
        # (GNSS bias 1.5 m per axis, baro bias 2 m: 3-sigma of the 3-D error ~ 9 m)
        assert 0.1 < u["position_rms_m"] < 9.0, u


def test_formation_demo_tactical(monkeypatch):
    s, truth_rms, min_sep = _fly(monkeypatch, "formation_demo")
    print("formation_demo tactical:", s["formation"]["rms_slot_error_m"], truth_rms, min_sep)
    _check_navigation(s)
    assert truth_rms is not None and truth_rms <= 8.0
    assert s["formation"]["separation_events"] == 0  # as the aircraft believe it
    threshold = min(c.monitor.threshold_m for c in map(_unwrap, _BUILT) if hasattr(c, "monitor"))
    assert min_sep >= threshold  # and in truth: no pair ever closer than the monitor's threshold


def test_mini_raid_tactical(monkeypatch):
    s, _, min_sep = _fly(monkeypatch, "mini_raid")
    # One striker per target in mini_raid, so the flown spread is each arrival against the
    # coordinated time t_a (eqs. 1-6) of its target.
    late = [
        abs(t - s["eta"][tg["id"]]["planned_t_a_s"])
        for tg in s["targets"]
        for t in tg["arrival_times_s"].values()
    ]
    print("mini_raid tactical:", s["status"], late, s["arrival_spread_s"], min_sep, s["separation"])
    _check_navigation(s)
    assert s["status"] == "completed" and late
    assert max(late) <= 2.0
    assert s["arrival_spread_s"] is None or s["arrival_spread_s"] <= 2.0
