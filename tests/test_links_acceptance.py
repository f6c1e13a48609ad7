"""Acceptance of issue 12 (slow): tactical sensors, a lossy late datalink and light turbulence.

``tactical`` sensors + 10 % packet loss + 200 ms latency + light turbulence: the formation
keeps its slots (scored on the truth), the mission's coordination messages (allocation,
``t_a``) travel over the same link, and the strikes still arrive together, the flown
arrival spread measured from the MCAP tracks. Every key is set as the CLI's ``--set``
would (``sensors.profile``, ``datalink.*``, ``environment.turbulence``).
"""

from __future__ import annotations

import pytest
from test_environment_slow import ROOT, _flown_spreads, _raw
from test_sensors_acceptance import _BUILT, _check_navigation, _fly, _unwrap

from uavsim.core.scenario import parse_scenario
from uavsim.formation.spec import moving_air_overrides

pytestmark = pytest.mark.slow

DEGRADED = {
    "sensors.profile": "tactical",
    "datalink.loss_rate": 0.1,
    "datalink.latency_s": 0.2,
    "environment.turbulence": "light",
    # the formation's air: one turbulence field shared by all aircraft (test_turbulence_field.py)
    "environment.turbulence_model": "field",
}


def _degraded_raw(name: str) -> dict:
    raw = _raw(name)
    raw["sensors"] = {"profile": "tactical"}
    raw["datalink"] = {"loss_rate": 0.1, "latency_s": 0.2}
    raw["environment"] = {"turbulence": "light"}
    return raw


def _check_coordination(s: dict) -> None:
    dl = s["datalink"]
    co = dl["coordination"]
    print("datalink:", {k: v for k, v in dl.items() if not isinstance(v, dict)}, co)
    assert dl["loss_rate"] == 0.1 and dl["latency_s"] == 0.2
    assert dl["coordination_sent"] > 0 and dl["coordination_delivered"] > 0
    assert co["orders_issued"] > 0 and co["t_a_age_at_arrival_s"]
    # every t_a a striker flew on reached it (after >= one latency, unless it decided itself)
    assert all(d >= 0.0 for d in co["t_a_delivery_delay_s"].values())


def test_formation_demo_degraded(monkeypatch):
    s, truth_rms, min_sep = _fly(
        monkeypatch, "formation_demo", overrides={**DEGRADED, **moving_air_overrides()}
    )
    print("formation_demo degraded:", s["formation"], truth_rms, min_sep, s["datalink"])
    _check_navigation(s)
    assert truth_rms is not None and truth_rms <= 8.0
    assert s["formation"]["separation_events"] == 0
    threshold = min(c.monitor.threshold_m for c in map(_unwrap, _BUILT) if hasattr(c, "monitor"))
    assert min_sep >= threshold


def test_mini_raid_degraded_two_strikers_per_target(monkeypatch, tmp_path):
    raw = _degraded_raw("mini_raid")
    for a in raw["aircraft"]:
        if a["type"] == "strike_uav":
            a["count"] = 4
    for t in raw["targets"]:
        t["demand"] = 2
    sc = parse_scenario(raw, ROOT / "scenarios" / "mini_raid.toml")
    s, _, min_sep = _fly(monkeypatch, sc, overrides=None, out_dir=tmp_path)
    spreads = _flown_spreads(tmp_path, raw, s)
    print("mini_raid degraded:", s["status"], spreads, min_sep, s["separation"])
    _check_navigation(s)
    _check_coordination(s)
    assert s["status"] == "completed"
    assert spreads and max(spreads.values()) <= 2.0, spreads


def test_paper_scenario1_degraded(monkeypatch, tmp_path):
    raw = _degraded_raw("paper_scenario1")
    # The formations' air: one shared turbulence field, and the moving-air formation guidance.
    raw["environment"]["turbulence_model"] = "field"
    for i, f in enumerate(raw["formations"]):
        f.setdefault("guidance", {}).update(
            {
                k.rsplit(".", 1)[1]: v
                for k, v in moving_air_overrides(len(raw["formations"])).items()
                if k.startswith(f"formations.{i}.")
            }
        )
    sc = parse_scenario(raw, ROOT / "scenarios" / "paper_scenario1.toml")
    s, _, min_sep = _fly(monkeypatch, sc, overrides=None, out_dir=tmp_path)
    spreads = _flown_spreads(tmp_path, raw, s)
    print("paper_scenario1 degraded:", s["status"], spreads, min_sep, s["separation"])
    _check_navigation(s)
    _check_coordination(s)
    assert s["status"] == "completed"
    assert spreads and max(spreads.values()) <= 2.0, spreads
