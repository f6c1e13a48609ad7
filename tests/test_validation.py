"""Issue 16: every bad scenario input is a one-line ScenarioError naming file, key and reason.

Each case below raised a traceback (TypeError, ValueError, OverflowError, RecursionError,
decision.errors.InvalidInput) or was silently accepted before the typed specs; the
expected key and reason are written from the issue, not from the code's output.
"""

from __future__ import annotations

import copy
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from uavsim.core.guard import LIMITS, check_cost, estimate_cost
from uavsim.core.scenario import ScenarioError, apply_overrides, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
MINI = ROOT / "scenarios" / "mini_raid.toml"
ROUTE = ROOT / "scenarios" / "route_demo.toml"


def _raw(path: Path = MINI) -> dict:
    return tomllib.loads(path.read_text())


def _fails(raw: dict, key: str, why: str, name: str = "mini_raid.toml") -> str:
    with pytest.raises(ScenarioError) as ei:
        parse_scenario(raw, Path(name))
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith(f"{name}: {key}: "), msg
    assert why in msg, msg
    return msg


def _with(mutate) -> dict:
    raw = copy.deepcopy(_raw())
    mutate(raw)
    return raw


WX = {"id": "wx", "center_enu_m": [1000.0, 2000.0], "radius_m": 500.0, "z_min_m": 0.0, "z_max_m": 3000.0}


@pytest.mark.parametrize(
    "zone, key, why",
    [
        (3, "threats.weather[0]", "expected a table"),
        ("storm", "threats.weather[0]", "expected a table"),
        (dict(WX, center_enu_m=["a", 1.0]), "threats.weather[0].center_enu_m[0]", "expected a number"),
        (dict(WX, center_enu_m=[1.0]), "threats.weather[0].center_enu_m", "at least 2 entries"),
        (dict(WX, z_min_m=4000.0), "threats.weather[0].z_min_m", "below z_max_m"),
        ({k: v for k, v in WX.items() if k != "radius_m"}, "threats.weather[0].radius_m", "missing"),
        (dict(WX, polygon_enu_m=[[0, 0], [1, 0], [0, 1]]), "threats.weather[0]", "exactly one of"),
        (dict(WX, weight=-1.0), "threats.weather[0].weight", ">= 0"),
    ],
)
def test_weather_zones_validated(zone, key, why):
    _fails(_with(lambda r: r["threats"].__setitem__("weather", [zone])), key, why)


@pytest.mark.parametrize(
    "path",
    [
        ("duration_s",),
        ("origin", "alt_m"),
        ("aircraft", 0, "speed_mps"),
        ("mission", "v_max_mps"),
        ("mission", "planner", "leg_m"),
        ("targets", 0, "value"),
        ("engagement", "dwell_s"),
        ("seed",),
        ("aircraft", 0, "count"),
    ],
)
def test_integers_beyond_float_range(path):
    def mutate(r):
        node = r
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = 10**400

    key = ".".join(f"[{p}]" if isinstance(p, int) else p for p in path).replace(".[", "[")
    _fails(_with(mutate), key, "")


def test_integer_beyond_float_range_in_file(tmp_path):
    text = MINI.read_text().replace("duration_s = ", "duration_s = 1" + "0" * 400 + " #", 1)
    f = tmp_path / "big.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=r"^big.toml: duration_s: "):
        load_scenario(f)


def test_huge_route_offset_named():
    raw = _raw(ROUTE)
    raw["aircraft"][1]["route_offset_enu_m"] = [1e300, 0.0, 0.0]
    _fails(raw, "aircraft[1].route_offset_enu_m[0]", "<= 1e+06", "route_demo.toml")
    raw["aircraft"][1]["route_offset_enu_m"] = [9e5, 0.0, 0.0]
    raw["routes"][raw["aircraft"][1]["route"]]["waypoints_enu_m"][0][0] = 9e5
    _fails(raw, "aircraft[1].route_offset_enu_m", "leaves the accepted extent", "route_demo.toml")


@pytest.mark.parametrize("depth", [200, 5000])
def test_deeply_nested_toml(tmp_path, depth):
    f = tmp_path / "deep.toml"
    f.write_text(MINI.read_text() + "\nx = " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(ScenarioError, match=r"^deep.toml: "):
        load_scenario(f)


def test_deeply_nested_set_value():
    deep = [[]]
    for _ in range(5000):
        deep = [deep]
    with pytest.raises(ScenarioError, match=r"^mini_raid.toml: "):
        load_scenario(MINI, {"description": deep})


def test_telemetry_and_bases_validated():
    _fails(
        _with(lambda r: r.__setitem__("telemetry", {"signing_key_fil": "k.key"})),
        "telemetry.signing_key_fil",
        "unknown key",
    )
    _fails(
        _with(lambda r: r.__setitem__("telemetry", {"mavlink_rate_hz": 0.0})),
        "telemetry.mavlink_rate_hz",
        ">=",
    )
    _fails(_with(lambda r: r.__setitem__("bases", {"blue": [0, 0, 0]})), "bases", "unknown key")
    sc = parse_scenario(_with(lambda r: r.__setitem__("telemetry", {"signing_key_file": "k.key"})), MINI)
    assert sc.section("telemetry").signing_key_file == "k.key"


def test_origin_altitude_names_the_key():
    _fails(_with(lambda r: r["origin"].__setitem__("alt_m", 1e12)), "origin.alt_m", "<= 9000")


@pytest.mark.parametrize(
    "mutate, key, why",
    [
        (lambda r: r.__setitem__("dt_s", 1e-9), "dt_s", ">= 0.001"),
        (lambda r: r.__setitem__("duration_s", 1e7), "duration_s", "<= 86400"),
        (
            lambda r: r["mission"]["planner"].update(leg_m=1.0, min_leg_m=1.0),
            "mission.planner.leg_m",
            ">= 200",
        ),
        (lambda r: r["mission"]["planner"].update(min_leg_m=2000.0), "mission.planner.leg_m", ">= min_leg_m"),
        (
            lambda r: r["mission"]["planner"].update(max_climb_deg=90.0),
            "mission.planner.max_climb_deg",
            "<= 45",
        ),
        (lambda r: r["aircraft"][0].update(count=10000), "aircraft[0].count", "<= 9999"),
        (
            lambda r: r["aircraft"][0].update(position_enu_m=[0.0, 0.0, 1e6]),
            "aircraft[0].position_enu_m",
            "height",
        ),
        (lambda r: r["mission"].update(eta_rule="fastest"), "mission.eta_rule", "one of"),
        (lambda r: r["mission"]["groups"][0].update(group="red"), "mission.groups[0].group", "no aircraft"),
        (lambda r: r["targets"].clear(), "targets", "at least one target"),
        (lambda r: r.__setitem__("events", [{"t_s": 1.0, "kind": "kill"}]), "events[0].uav", "missing"),
        (
            lambda r: r.__setitem__("events", [{"t_s": 1.0, "kind": "kill", "uav": 99}]),
            "events[0].uav",
            "no aircraft",
        ),
        (lambda r: r["formations"][0].update(leader=99), "formations[0].leader", "member"),
        (lambda r: r["formations"][0].update(shape="circle"), "formations[0].shape", "one of"),
        (
            lambda r: r["formations"][0].update(guidance={"near_enter_m": 500.0}),
            "formations[0].guidance.far_enter_m",
            "exceed",
        ),
        (lambda r: r.__setitem__("formation", {"group": "blue"}), "formation", "not both"),
        (lambda r: r["engagement"].update(rate_hz=1e3), "engagement.rate_hz", "<= 20"),
        (
            lambda r: r["threats"]["weapons"][0].update(pk_per_shot=2.0),
            "threats.weapons[0].pk_per_shot",
            "<= 1",
        ),
    ],
)
def test_bounds_and_cross_field_rules(mutate, key, why):
    _fails(_with(mutate), key, why)


def test_newline_in_key_stays_one_line():
    msg = _fails(_with(lambda r: r.__setitem__("a\nb", 1)), "a\\nb", "unknown key")
    assert "\n" not in msg


def test_set_reaches_omitted_keys_and_sections():
    raw = _raw()
    assert "telemetry" not in raw and "w_threat" not in raw["mission"]["planner"]
    over = {
        "telemetry.mavlink_rate_hz": 2.0,
        "mission.planner.w_threat": 7.0,
        "mission.strike_deadline_s": 900.0,
        "aircraft.0.fuel_fraction": 0.5,
        "formations.0.guidance.k2": 0.4,
        "formations.0.assembly.radius_m": 2000.0,
        "formations.0.assembly.point_enu_m": [0.0, 0.0, 1000.0],
        "engagement.default_reload_s": 4.0,
        "log_hz": 5.0,
    }
    sc = load_scenario(MINI, over)
    assert sc.section("telemetry").mavlink_rate_hz == 2.0
    assert sc.section("mission").planner.w_threat == 7.0
    assert sc.section("mission").strike_deadline_s == 900.0
    assert sc.aircraft[0].fuel_fraction == 0.5
    f = sc.section("formations")[0]
    assert f.guidance.k2 == 0.4 and f.assembly.radius_m == 2000.0
    assert sc.section("engagement").default_reload_s == 4.0 and sc.log_hz == 5.0
    with pytest.raises(ScenarioError, match="mission.planner.w_thret: override names an unknown key"):
        apply_overrides(raw, {"mission.planner.w_thret": 1.0}, "mini_raid.toml")
    with pytest.raises(ScenarioError, match=r"mission.planner.w_threat: must be <= 10000"):
        load_scenario(MINI, {"mission.planner.w_threat": 1e9})


def test_resource_guard():
    for name in ("route_demo", "formation_demo", "mini_raid", "paper_scenario1", "paper_scenario2"):
        check_cost(load_scenario(ROOT / "scenarios" / f"{name}.toml"))  # shipped scenarios pass
    big = load_scenario(ROOT / "scenarios" / "paper_scenario1.toml", {"duration_s": 86400.0, "dt_s": 0.001})
    assert estimate_cost(big)["aircraft_steps"] == pytest.approx(32 * 86400 / 0.001)
    with pytest.raises(ScenarioError, match=r"aircraft_steps = 2.76e\+09 > 1e\+08 .*--force"):
        check_cost(big)
    check_cost(big, force=True)
    fine = load_scenario(MINI, {"mission.planner.leg_m": 200.0, "mission.planner.min_leg_m": 100.0})
    cells = estimate_cost(fine)["planner_cells"]
    # a grid 7.5x finer in each direction: well over 10x the cells
    assert cells > estimate_cost(load_scenario(MINI))["planner_cells"] * 10
    assert LIMITS["planner_cells"][0] > 0


def test_resource_guard_cli_one_line(tmp_path):
    cmd = [sys.executable, "-m", "uavsim.cli", "run", str(ROOT / "scenarios" / "paper_scenario1.toml")]
    cmd += ["--set", "duration_s=86400", "--set", "dt_s=0.001", "--out", str(tmp_path / "o"), "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "estimated cost too high" in lines[0] and "--force" in lines[0]
    assert not (tmp_path / "o").exists()
