"""[airframe_model]: servo actuators, post-stall aerodynamics, alpha limiter, loss-of-control detection."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from uavsim.core.frames import Origin
from uavsim.core.scenario import load_scenario
from uavsim.core.state import Commands
from uavsim.flight.airframe import AIRCRAFT_DIR, POST_STALL_SPEED_FLOOR_FACTOR, Airframe
from uavsim.flight.fleet import Fleet
from uavsim.tuning import verify

ROOT = Path(__file__).resolve().parents[1]
ORIGIN = Origin(40.1, 98.4, 0.0)
TYPES = ("ew_uav", "strike_uav")


def _trimmed(typ: str, **models) -> Airframe:
    af = Airframe(typ, ORIGIN)
    af.set_models(**models)
    af.trim(np.array([0.0, 0.0, 2000.0]), 0.0, 40.0)
    return af


def test_section_defaults_and_set():
    assert load_scenario(ROOT / "scenarios" / "route_demo.toml").section("airframe_model") is None
    sc = load_scenario(ROOT / "scenarios" / "route_demo.toml", {"airframe_model.actuators": "servo"})
    spec = sc.section("airframe_model")
    assert spec.actuators == "servo" and spec.aerodynamics == "linear" and spec.alpha_limiter is False


@pytest.mark.parametrize("typ", TYPES)
@pytest.mark.parametrize("post_stall", [False, True])
def test_held_full_up_elevator_is_detected_as_loss_of_control(typ, post_stall):
    # the old failure: a steady wings-level deep stall (alpha 36-44 deg) that nothing flagged
    af = _trimmed(typ, servo=True, post_stall=post_stall)
    af.set_property("ap/engaged", 0.0)  # surfaces follow the pilot channels: stick held full back
    af.set_property("fcs/pitch-trim-cmd-norm", 0.0)
    af.set_property("fcs/elevator-cmd-norm", -1.0)  # elevator + = trailing edge down
    for _ in range(20 * 20):
        if af.run(6) != "ok":
            break
    assert af.status == "crashed" and af.crash_reason.startswith("loss of control"), af.crash_reason
    assert af.state().t_s < 15.0


@pytest.mark.parametrize("typ", TYPES)
def test_alpha_limiter_holds_a_hard_pull_below_the_stall(typ):
    af = _trimmed(typ, servo=True, post_stall=True, alpha_limiter=True)
    af.set_commands(Commands(6.0, 0.0, 1.0))  # far beyond what the wing can give at 40 m/s
    alphas = []
    for _ in range(20 * 20):
        assert af.run(6) == "ok", af.crash_reason
        alphas.append(af.state().alpha_rad)
    limit = af.get_property("ap/gains/alpha-limit-rad")
    assert max(alphas[100:]) < limit + math.radians(1.5)  # after the capture transient
    assert max(alphas) < math.radians(17.0)  # never past the stall detector's alpha


def test_without_limiter_the_same_pull_stalls_and_is_detected():
    af = _trimmed("ew_uav", servo=True, post_stall=True, alpha_limiter=False)
    af.set_commands(Commands(6.0, 0.0, 1.0))
    for _ in range(20 * 20):
        if af.run(6) != "ok":
            break
    assert af.status == "crashed" and "stalled" in af.crash_reason


def test_servo_rate_limit_and_transport_delay():
    af = _trimmed("ew_uav", servo=True)
    af.set_property("ap/engaged", 0.0)
    x0 = af.get_property("fcs/elevator-pos-norm")
    af.set_property("fcs/pitch-trim-cmd-norm", 0.0)
    af.set_property("fcs/elevator-cmd-norm", x0 + 0.8)  # large step: rate limited
    xs = []
    for _ in range(60):
        af.run(1)
        xs.append(af.get_property("fcs/elevator-pos-norm"))
    xs = np.array(xs)
    rate = np.diff(np.concatenate([[x0], xs])) / af.dt_s
    assert rate.max() <= 6.0 * (1 + 1e-6)  # 150 deg/s over the 25 deg half travel
    assert abs(xs[0] - x0) < 1e-9  # 20 ms transport delay: the first frame does not move
    assert xs[-1] - x0 == pytest.approx(0.8, abs=0.05)  # there within 0.5 s


@pytest.mark.parametrize("typ", TYPES)
def test_inner_loop_steps_meet_specs_with_servos(typ, monkeypatch):
    def trimmed(type_name, gains, alt_m, speed_mps):
        af = Airframe(type_name, verify.TUNING_ORIGIN, gains=gains)
        af.set_models(servo=True)
        af.trim(np.array([0.0, 0.0, alt_m]), yaw_rad=0.0, airspeed_mps=speed_mps)
        return af

    monkeypatch.setattr(verify, "_trimmed", trimmed)
    for v in (35.0, 45.0, 55.0):
        nz = verify.nz_step(typ, None, 2000.0, v)
        roll = verify.roll_rate_step(typ, None, 2000.0, v)
        assert nz.passed, (v, nz.t90_s, nz.overshoot_pct)
        assert roll.passed, (v, roll.t90_s, roll.overshoot_pct)


def _table(fn: ET.Element) -> np.ndarray:
    rows = fn.find(".//tableData").text.split()
    return np.array(rows, float).reshape(-1, 2)


@pytest.mark.parametrize("typ", TYPES)
def test_post_stall_coefficients_reach_flat_plate_at_90_deg(typ):
    # Independent reference: a flat plate normal to the flow, CN = CD90 = 1.2 (Hoerner 1965):
    # lift CD90/2 sin(2 alpha) -> 0 and drag CD0 + CD90 at +-90 deg.
    root = ET.parse(AIRCRAFT_DIR / typ / f"{typ}.xml").getroot()
    fns = {f.get("name"): f for f in root.iter("function")}

    def at(name: str, a: float) -> float:
        t = _table(fns[name])
        return float(np.interp(a, t[:, 0], t[:, 1]))

    cd0 = float(fns["aero/force/drag_basic"].find(".//sum/value").text)
    for a in (math.pi / 2, -math.pi / 2):
        cl = at("aero/force/lift_alpha", a) + at("aero/force/lift_post_stall", a)
        assert cl == pytest.approx(0.0, abs=0.02)
        cd = cd0 + at("aero/force/drag_stall", a) + at("aero/force/drag_post_stall", a)
        assert cd == pytest.approx(cd0 + 1.2, abs=0.06)
    # attached flow untouched: every increment is zero up to the CL peak
    for name in ("lift_post_stall", "drag_post_stall"):
        assert at(f"aero/force/{name}", 0.2) == 0.0
    for name in ("pitch_break", "pitch_elevator_wake", "roll_damping_stall", "roll_aileron_stall"):
        assert at(f"aero/moment/{name}", 0.2) == 0.0


def test_post_stall_raises_the_speed_floor_to_1_25_stall():
    sc = load_scenario(
        ROOT / "scenarios" / "route_demo.toml",
        {"duration_s": 1.0, "airframe_model.aerodynamics": "post_stall"},
    )
    fleet = Fleet(sc)
    for m in fleet.members.values():
        g = m.autopilot.gains
        assert g.min_speed_stall_factor >= POST_STALL_SPEED_FLOOR_FACTOR
        # command far below the band: the shaped reference stays above 1.25 x the TAS stall speed
        st = m.state
        sigma = (1.0 - 2.25577e-5 * st.alt_msl_m) ** 4.2559
        v_stall_tas = g.stall_speed_eas_mps / math.sqrt(sigma)
        for _ in range(400):
            m.autopilot.hold(st, 0.0, float(st.pos_enu_m[2]), 5.0, 0.05)
        assert m.autopilot.v_ref_mps >= 1.25 * v_stall_tas - 1e-9


def _steady_idle_thrust_n(typ: str, v_mps: float, post_stall: bool) -> tuple[float, float]:
    """Propeller thrust [N] and weight [N] at the idle lever once the rotor has spun down,
    airspeed held at ``v_mps`` by diving (nz on the airspeed error and its rate), 2300 m."""
    af = Airframe(typ, Origin(40.1, 98.4, 0.0))
    af.set_models(post_stall=post_stall)
    af.trim(np.array([0.0, 0.0, 2300.0]), 0.0, v_mps)
    v_prev = v_mps
    for _ in range(500):  # 25 s: the rotor (0.06 / 0.09 kg m2) takes ~10 s to settle
        v = af.state().airspeed_mps
        nz = af.trim_nz_g + 0.06 * (v - v_mps) + 0.15 * (v - v_prev) / 0.05
        v_prev = v
        af.set_commands(Commands(nz_g=nz, roll_rate_rps=0.0, throttle=0.0))
        af.run(6)
    assert af.state().airspeed_mps == pytest.approx(v_mps, abs=0.5)
    lbf = 4.4482216
    return af.get_property("propulsion/engine/thrust-lbs") * lbf, af.get_property("inertia/weight-lbs") * lbf


@pytest.mark.parametrize("typ", ["ew_uav", "strike_uav"])
def test_idle_thrust_near_zero_with_the_envelope_model(typ):
    # Envelope model (aerodynamics = "post_stall"): idle stop 0.03 of plate. Steady idle thrust
    # within +0.5 % of the weight at the slow end of the band (35 m/s) and a windmilling drag,
    # at most 2 % of the weight, at cruise (45 m/s) (aircraft/README.md, section 7).
    t_slow, w = _steady_idle_thrust_n(typ, 35.0, True)
    t_cruise, _ = _steady_idle_thrust_n(typ, 45.0, True)
    assert abs(t_slow) <= 0.005 * w
    assert -0.02 * w <= t_cruise < 0.0
    # the default idle stop (0.12) leaves a forward idle thrust at the slow end
    t_default, _ = _steady_idle_thrust_n(typ, 35.0, False)
    assert t_default > t_slow + 5.0
