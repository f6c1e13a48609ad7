"""Long runs in wind and turbulence (``-m slow``): formation geometry, coordinated arrival from MCAP tracks."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from uavsim.core.scenario import parse_scenario
from uavsim.formation.spec import moving_air_overrides
from uavsim.io.mcap_read import read_states
from uavsim.runner import run_scenario

ROOT = Path(__file__).resolve().parents[1]
WIND = {"wind_speed_mps": 10.0, "wind_from_deg": 60.0, "turbulence": "light"}

pytestmark = pytest.mark.slow


def _raw(name: str) -> dict:
    with open(ROOT / "scenarios" / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def _flown_spreads(out: Path, raw: dict, summary: dict) -> dict[str, float]:
    """Arrival spread per target [s] from the MCAP tracks: first time each assigned striker is
    within the release range (horizontal) of its target, interpolated between logged samples."""
    states = read_states(out / "run.mcap")
    release = float(raw["mission"]["release_range_m"])
    targets = {t["id"]: np.array(t["position_enu_m"][:2], float) for t in raw["targets"]}
    spreads = {}
    for tgt in summary["targets"]:
        times = []
        for uid in tgt["assigned_uavs"]:
            s = states[int(uid)]
            d = np.hypot(*(s["pos_enu_m"][:, :2] - targets[tgt["id"]]).T)
            i = int(np.argmax(d <= release))
            if d[i] > release:
                continue  # never got there
            if i == 0:
                times.append(float(s["t_s"][0]))
            else:  # linear interpolation of the crossing
                f = (d[i - 1] - release) / (d[i - 1] - d[i])
                times.append(float(s["t_s"][i - 1] + f * (s["t_s"][i] - s["t_s"][i - 1])))
        if len(times) >= 2:
            spreads[tgt["id"]] = max(times) - min(times)
    return spreads


# 60 deg: before the re-slot layers (uavsim/formation/layers.py) members 9 and 16 crossed
# 27.6 m apart in the box-to-wedge change. 340 deg: that change fell due as the leader began a
# turn, and members 6 and 13, given one layer, closed to 28.8 m; it now waits for the end of
# the turn (Reslotting.scheduled_changes) and keeps 45.0 m.
@pytest.mark.parametrize("wind_from_deg", [60.0, 270.0, 340.0])
def test_formation_demo_light_turbulence_keeps_geometry(wind_from_deg):
    wind = dict(WIND, wind_from_deg=wind_from_deg)
    s = run_scenario(
        ROOT / "scenarios" / "formation_demo.toml",
        overrides={
            **{f"environment.{k}": v for k, v in wind.items()},
            # one turbulence field for the air mass (JSBSim's model: a stream per aircraft)
            "environment.turbulence_model": "field",
            **moving_air_overrides(),
        },
    )
    # formation_demo scripts two losses (member 6 at 1000 s, leader 1 at 1150 s): "lost", not crashed
    assert all(u["status"] in ("ok", "lost") for u in s["uavs"]), [u.get("end_reason") for u in s["uavs"]]
    assert all("scripted" in u["end_reason"] for u in s["uavs"] if u["status"] == "lost")
    f = s["formation"]  # one formation block (the summary's shape)
    print(
        "formation in light turbulence:",
        {
            k: f[k]
            for k in (
                "assembly_time_s",
                "rms_slot_error_m",
                "rms_slot_error_turns_m",
                "separation_events",
                "min_separation_m",
            )
        },
    )
    assert f["assembly_time_s"] is not None and f["assembly_time_s"] <= 600.0
    assert f["rms_slot_error_m"] <= 8.0
    assert f["rms_slot_error_turns_m"] <= 20.0
    assert f["separation_events"] == 0, f["min_separation_m"]


def test_mini_raid_two_strikers_per_target_arrival_spread_from_mcap(tmp_path):
    raw = _raw("mini_raid")
    raw["environment"] = dict(WIND)
    for a in raw["aircraft"]:
        if a["type"] == "strike_uav":
            a["count"] = 4
    for t in raw["targets"]:
        t["demand"] = 2
    sc = parse_scenario(raw, ROOT / "scenarios" / "mini_raid.toml")
    s = run_scenario(sc, out_dir=tmp_path)
    spreads = _flown_spreads(tmp_path, raw, s)
    print("flown arrival spreads [s]:", spreads)
    assert spreads, "no target had two arrivals"
    assert max(spreads.values()) <= 2.0, spreads


def test_paper_scenario1_in_wind_arrival_spread_from_mcap(tmp_path):
    raw = _raw("paper_scenario1")
    # the documented opt-ins for formations in moving air: one turbulence field for the air
    # mass (with JSBSim's stream per aircraft, neighbours 60 m apart meet independent gusts:
    # 22 separation events, 1.3 m, on the transit), the formations' moving-air guidance, and
    # the strikers on their layers until 8 km before their targets
    s = run_scenario(
        ROOT / "scenarios" / "paper_scenario1.toml",
        out_dir=tmp_path,
        overrides={
            **{f"environment.{k}": v for k, v in WIND.items()},
            "environment.turbulence_model": "field",
            **moving_air_overrides(2),
            "mission.stack_join_m": 8000.0,
        },
    )
    spreads = _flown_spreads(tmp_path, raw, s)
    print("flown arrival spreads [s]:", spreads)
    assert spreads and max(spreads.values()) <= 2.0, spreads
    # 29.7 m in blue1's first join (UAVs 7 and 9 at 385 s) until the join's look-ahead and
    # cross-side hold for captured pairs (uavsim.formation.join)
    assert s["separation"]["events"] == 0, s["separation"]
