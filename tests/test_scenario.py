"""Scenario loading and validation: every user mistake is one line naming file, key, reason."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENARIOS, run_cli

from uavsim.core.scenario import ScenarioError, apply_overrides, load_scenario, read_toml

GOOD = """
name = "t"
duration_s = 10.0
[origin]
lat_deg = 40.0
lon_deg = 98.0
[routes.r]
speed_mps = 40.0
waypoints_enu_m = [[0.0, 0.0, 2000.0], [5000.0, 0.0, 2000.0]]
[[aircraft]]
type = "ew_uav"
position_enu_m = [0.0, 0.0, 2000.0]
speed_mps = 40.0
route = "r"
"""


def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_route_demo_loads():
    sc = load_scenario(SCENARIOS / "route_demo.toml")
    assert len(sc.aircraft) == 4
    assert [a.type for a in sc.aircraft].count("strike_uav") == 2
    assert sc.steps_per_guidance == 6  # 120 Hz JSBSim / 20 Hz guidance
    r = sc.route_for(sc.aircraft[1])
    assert np.allclose(r.waypoints_enu_m[:, 2] - sc.routes["square"].waypoints_enu_m[:, 2], 60.0)
    assert sc.aircraft[0].heading_rad == 0.0


def test_good_minimal(tmp_path):
    sc = load_scenario(_write(tmp_path, GOOD, "good.toml"))
    assert sc.aircraft[0].id == 1 and sc.seed == 0 and math.isclose(sc.dt_s, 1 / 120)


def test_ids_beyond_the_mavlink_system_ids_fly_and_are_logged(tmp_path):
    """Aircraft id 300 (a fleet over 250): it loads, flies and is logged; a GCS link says
    on stderr that it cannot see it, in one line, and the run completes."""
    text = GOOD.replace('route = "r"', 'route = "r"\nid = 300').replace(
        "duration_s = 10.0", "duration_s = 2.0"
    )
    p = _write(tmp_path, text, "big_ids.toml")
    assert load_scenario(p).aircraft[0].id == 300
    r = run_cli(
        "run", str(p), "--out", str(tmp_path / "out"), "--quiet", "--no-plots", "--gcs", "udpout:127.0.0.1:9"
    )
    assert r.returncode == 0, r.stderr
    warn = [ln for ln in r.stderr.splitlines() if "MAVLink" in ln]
    assert len(warn) == 1 and "1 aircraft (ids 300-300)" in warn[0], r.stderr
    from uavsim.io.mcap_read import read_states

    assert set(read_states(tmp_path / "out" / "run.mcap")) == {300}


BAD_CASES = {
    "malformed": (GOOD.replace('name = "t"', 'name = "t'), "malformed TOML"),
    "missing_key": (GOOD.replace("duration_s = 10.0\n", ""), "duration_s: missing required key"),
    "wrong_type": (GOOD.replace("duration_s = 10.0", 'duration_s = "long"'), "duration_s: expected a number"),
    "unknown_type": (
        GOOD.replace('type = "ew_uav"', 'type = "ew_uavv"'),
        "aircraft[0].type: unknown aircraft type 'ew_uavv'",
    ),
    "negative_duration": (GOOD.replace("duration_s = 10.0", "duration_s = -5.0"), "duration_s: must be > 0"),
    "one_waypoint": (
        GOOD.replace("[[0.0, 0.0, 2000.0], [5000.0, 0.0, 2000.0]]", "[[0.0, 0.0, 2000.0]]"),
        "routes.r.waypoints_enu_m: at least 2 entries",
    ),
    "unknown_key": (
        GOOD.replace("duration_s = 10.0", "duration_s = 10.0\ndurration = 3"),
        "durration: unknown key",
    ),
    "bad_vec": (
        GOOD.replace("position_enu_m = [0.0, 0.0, 2000.0]", "position_enu_m = [0.0, 2000.0]"),
        "aircraft[0].position_enu_m: expected [e, n, u]",
    ),
    "no_route": (GOOD.replace('route = "r"', 'route = "q"'), "aircraft[0].route: no route named 'q'"),
    "id_out_of_range": (GOOD.replace('route = "r"', 'route = "r"\nid = 10000'), "aircraft[0].id:"),
    "underground": (
        GOOD.replace("position_enu_m = [0.0, 0.0, 2000.0]", "position_enu_m = [0.0, 0.0, 10.0]"),
        "aircraft[0].position_enu_m: aircraft start airborne",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_scenario_raises(tmp_path, case):
    text, expected = BAD_CASES[case]
    with pytest.raises(ScenarioError) as ei:
        load_scenario(_write(tmp_path, text))
    msg = str(ei.value)
    assert msg.startswith("bad.toml: "), msg
    assert expected in msg, msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    "case", ["malformed", "missing_key", "wrong_type", "unknown_type", "negative_duration", "one_waypoint"]
)
def test_bad_scenario_cli_one_line(tmp_path, case):
    text, expected = BAD_CASES[case]
    p = _write(tmp_path, text)
    r = run_cli("run", str(p), "--out", str(tmp_path / "out"), "--quiet")
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert lines[0].startswith("uavsim: error: bad.toml: ") and expected in lines[0]
    assert not (tmp_path / "out" / "summary.json").exists()


def test_missing_file_one_line(tmp_path):
    r = run_cli("run", str(tmp_path / "nope.toml"), "--quiet")
    assert r.returncode == 2 and "file not found" in r.stderr and "Traceback" not in r.stderr


def test_overrides():
    raw = read_toml(SCENARIOS / "route_demo.toml")
    out = apply_overrides(raw, {"duration_s": 30.0, "aircraft.1.speed_mps": 42.0})
    assert out["duration_s"] == 30.0 and out["aircraft"][1]["speed_mps"] == 42.0
    assert raw["duration_s"] == 600.0  # the original is untouched
    with pytest.raises(ScenarioError, match="durationn: override names an unknown key"):
        apply_overrides(raw, {"durationn": 1.0})
    with pytest.raises(ScenarioError, match="aircraft.9: override names no such array element"):
        apply_overrides(raw, {"aircraft.9.speed_mps": 1.0})
