"""Linear models, loop metrics and gain tuning (issue #7, tuning part).

References: analytic transfer functions for the metrics, the nonlinear JSBSim model for the
linearisation and for the tuned gains (the flight-core inner-loop step checks).
"""

from __future__ import annotations

import io
import math
import tomllib
from contextlib import redirect_stdout
from dataclasses import asdict
from pathlib import Path

import control as ct
import numpy as np
import pytest
from conftest import run_cli

from uavsim.cli.main import main
from uavsim.flight.airframe import Airframe, gains_path, load_config
from uavsim.flight.guidance import GuidanceGains
from uavsim.tuning.design import (
    LOOPS,
    LoopBuilder,
    Targets,
    TuningResult,
    analyse,
    command_bandwidth,
    loop_metrics,
    margins,
    step_figures,
    tune,
    tuned_keys,
    write_gains,
)
from uavsim.tuning.linmodel import LON_STATES, TUNING_ORIGIN, fcs_actuator_lags, linearize_airframe
from uavsim.tuning.verify import verify

TYPES = ("ew_uav", "strike_uav")


# ----------------------------------------------------------------------------- metrics
def test_margins_of_an_analytic_loop():
    # L = 2 / (s + 1)^3: phase -180 deg at w = sqrt(3) where |L| = 1/4 -> GM = 20 log10 4;
    # |L| = 1 at w^2 = 2^(2/3) - 1, PM = 180 - 3 atan(w).
    loop = ct.ss(ct.tf([2.0], [1.0, 3.0, 3.0, 1.0]))
    gm_db, pm_deg, wc = margins(loop)
    w = math.sqrt(2.0 ** (2.0 / 3.0) - 1.0)
    assert gm_db == pytest.approx(20.0 * math.log10(4.0), abs=1e-3)
    assert pm_deg == pytest.approx(180.0 - 3.0 * math.degrees(math.atan(w)), abs=1e-3)
    assert wc == pytest.approx(w, rel=1e-4)


def test_gain_margin_counts_a_destabilising_gain_reduction():
    # L = 2 (s + 1) / (s (s - 1)): closed loop s^2 + (K - 1) s + K is stable for K > 1 only, so
    # halving the gain destabilises: GM = 20 log10 2 although no gain increase ever does.
    loop = ct.ss(ct.tf([2.0, 2.0], [1.0, -1.0, 0.0]))
    gm_db, _pm, _wc = margins(loop)
    assert gm_db == pytest.approx(20.0 * math.log10(2.0), abs=1e-3)


def test_step_figures_and_bandwidth_of_a_first_order_lag():
    tau = 0.5
    sys = ct.ss(ct.tf([1.0], [tau, 1.0]))
    info, t90, t, _y = step_figures(sys, 5.0, n=5001)
    dt = t[1] - t[0]
    assert info["RiseTime"] == pytest.approx(tau * math.log(9.0), abs=2 * dt)
    assert t90 == pytest.approx(tau * math.log(10.0), abs=2 * dt)
    assert info["Overshoot"] == pytest.approx(0.0, abs=1e-6)
    assert command_bandwidth(sys) == pytest.approx(1.0 / tau, rel=0.03)


def test_missing_gain_is_a_clear_error(ew_model):
    spec = next(s for s in LOOPS if s.name == "bank")
    with pytest.raises(ValueError, match="k_bank_per_s"):
        LoopBuilder(ew_model, load_config("ew_uav").inner, {}).loop_transfer(spec)


def test_actuator_lags_come_from_the_system_xml(tmp_path):
    assert fcs_actuator_lags() == {"elevator": 40.0, "aileron": 40.0, "rudder": 40.0}
    xml = tmp_path / "fcs.xml"
    xml.write_text(
        '<system><channel><actuator name="ap/rudder-actuator-norm"><lag>12.5</lag>'
        "</actuator></channel></system>"
    )
    assert fcs_actuator_lags(xml) == {"rudder": 12.5}


# ----------------------------------------------------------------------------- linear model
@pytest.fixture(scope="module")
def ew_model():
    model, _af = linearize_airframe("ew_uav", 2000.0, 45.0)
    return model


def _open_loop_nonlinear(prop_cmd: str, delta: float, props: list[str], t_end: float):
    af = Airframe("ew_uav", TUNING_ORIGIN)
    af.trim(np.array([0.0, 0.0, 2000.0]), yaw_rad=0.0, airspeed_mps=45.0)
    af.set_property("ap/engaged", 0.0)  # bare airframe, surfaces follow fcs/*-cmd-norm
    base = {p: af.get_property(p) for p in props}
    af.set_property(prop_cmd, af.get_property(prop_cmd) + delta)
    n = int(round(t_end / af.dt_s))
    out = {p: np.empty(n) for p in props}
    for i in range(n):
        af.run(1)
        for p in props:
            out[p][i] = af.get_property(p) - base[p]
    return (np.arange(1, n + 1) * af.dt_s), out


def test_linear_longitudinal_model_matches_jsbsim_elevator_step(ew_model):
    """Bare airframe + elevator actuator lag vs the nonlinear model, elevator +0.02 (nose down)."""
    t, nl = _open_loop_nonlinear(
        "fcs/elevator-cmd-norm", 0.02, ["accelerations/Nz", "velocities/q-rad_sec", "aero/alpha-rad"], 1.5
    )
    b = LoopBuilder(ew_model, load_config("ew_uav").inner, {})
    lag = fcs_actuator_lags()["elevator"]
    plant = b._plants["lon"]
    act = ct.ss(ct.tf([lag], [1.0, lag]), inputs="u", outputs="elevator")
    sys = ct.interconnect([plant, act], inputs=["u"], outputs=["nz", "q"], check_unused=False)
    resp = ct.forced_response(sys, T=t, U=0.02 * np.ones_like(t))
    for k, prop in ((0, "accelerations/Nz"), (1, "velocities/q-rad_sec")):
        lin = np.asarray(resp.outputs[k])
        peak = np.max(np.abs(nl[prop]))
        assert peak > 0.0
        assert np.max(np.abs(lin - nl[prop])) < 0.12 * peak, prop
    # Nose-down elevator: q goes negative, the load factor drops.
    assert nl["velocities/q-rad_sec"][60] < 0 and nl["accelerations/Nz"][60] < 0


def test_linear_lateral_model_matches_jsbsim_aileron_step(ew_model):
    t, nl = _open_loop_nonlinear(
        "fcs/aileron-cmd-norm", 0.01, ["velocities/p-rad_sec", "attitude/phi-rad"], 1.0
    )
    b = LoopBuilder(ew_model, load_config("ew_uav").inner, {})
    lag = fcs_actuator_lags()["aileron"]
    act = ct.ss(ct.tf([lag], [1.0, lag]), inputs="u", outputs="aileron")
    sys = ct.interconnect([b._plants["lat"], act], inputs=["u"], outputs=["p", "phi"], check_unused=False)
    resp = ct.forced_response(sys, T=t, U=0.01 * np.ones_like(t))
    for k, prop in ((0, "velocities/p-rad_sec"), (1, "attitude/phi-rad")):
        lin = np.asarray(resp.outputs[k])
        peak = np.max(np.abs(nl[prop]))
        assert np.max(np.abs(lin - nl[prop])) < 0.10 * peak, prop


def test_nz_output_row_is_consistent_with_the_lift_slope(ew_model):
    # Steady pull-up at constant speed: dNz / dalpha ~ V0 Z_alpha / g (short-period
    # approximation), i.e. about V0 |A_alpha,alpha| / g.
    c, _d = ew_model.nz_output(LON_STATES, ("elevator",))
    a, _ = ew_model.sub(LON_STATES, ("elevator",))
    n_alpha = ew_model.airspeed_mps * -a[1, 1] / 9.80665
    assert c[1] == pytest.approx(n_alpha, rel=0.05)


def test_multi_point_design_meets_targets_at_every_condition(ew_model):
    """nz loop designed for cruise and the slow end of the band at once (worst case counts)."""
    slow, _af = linearize_airframe("ew_uav", 2000.0, 32.0)
    cfg = load_config("ew_uav")
    guidance = asdict(GuidanceGains.from_mapping(cfg.guidance, cfg.meta))
    result = tune(ew_model, cfg.inner, guidance, loops=("nz",), extra_models=(slow,), max_evals_per_loop=60)
    assert len(result.off_design) == 1
    targets = Targets()
    for metrics in (result.metrics, result.off_design[0][1]):
        assert metrics["nz"].meets(targets), metrics["nz"]
    # Independent re-analysis of the slow point with the returned gains.
    spec = next(s for s in LOOPS if s.name == "nz")
    m = loop_metrics(LoopBuilder(slow, result.inner, {}), spec)
    assert m.gm_db >= targets.gm_db and m.pm_deg >= targets.pm_deg
    assert m.step["Overshoot"] <= targets.overshoot_pct


# ----------------------------------------------------------------------------- tuning end to end
@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """Run ``uavsim tune`` (in-process) for both airframes into temporary gains files."""
    out = {}
    for name in TYPES:
        path = tmp_path_factory.mktemp(name) / "gains.toml"
        buf = io.StringIO()
        with redirect_stdout(buf):
            rc = main(["tune", name, "--output", str(path)])
        out[name] = (rc, path, buf.getvalue())
    return out


def _builder_for(name: str, path: Path) -> LoopBuilder:
    """Linear loops of the gains in ``path`` (outer-loop defaults filled as the flight core does)."""
    cfg = load_config(name, path)
    model, _af = linearize_airframe(name, 2000.0, None, gains=path)
    guidance = asdict(GuidanceGains.from_mapping(cfg.guidance, cfg.meta))
    return LoopBuilder(model, cfg.inner, guidance)


@pytest.mark.parametrize("name", TYPES)
def test_tune_meets_margin_targets_in_the_linear_analysis(tuned, name):
    rc, path, text = tuned[name]
    assert rc == 0, text
    # Re-analyse the written gains independently of the tuner's own bookkeeping.
    metrics = analyse(_builder_for(name, path))
    targets = Targets()
    for spec in LOOPS:
        m = metrics[spec.name]
        assert m.stable, spec.name
        assert m.gm_db >= targets.gm_db, (spec.name, m.gm_db)
        assert m.pm_deg >= targets.pm_deg, (spec.name, m.pm_deg)
        assert m.step["Overshoot"] <= targets.overshoot_pct, (spec.name, m.step)
    assert "Level 1" in text and "Nonlinear JSBSim verification" in text
    # The outer loops flown through the guidance matched their linear prediction (rise +-25 %).
    rows = [ln.split() for ln in text.splitlines() if ln.strip().startswith(("altitude +", "speed +"))]
    assert len(rows) == 2 and all(r[-1] == "pass" for r in rows), text


@pytest.mark.parametrize("name", TYPES)
def test_tuned_gains_pass_the_nonlinear_inner_loop_steps(tuned, name):
    _rc, path, _text = tuned[name]
    af = Airframe(name, TUNING_ORIGIN, gains=path)  # the file loads through the flight core
    assert af.config.inner == load_config(name, path).inner
    checks = verify(name, path, 2000.0, af.cruise_speed_mps)
    nz, roll = checks["nz"], checks["roll_rate"]
    assert nz.t90_s <= 1.5 and nz.overshoot_pct < 20.0
    assert roll.t90_s <= 0.5 and roll.overshoot_pct < 20.0
    assert nz.oscillation < 0.03 and roll.oscillation < 0.03
    assert abs(nz.tail_mean - 1.0) < 0.15 and abs(roll.tail_mean - 1.0) < 0.05
    # Rise time (10-90 %) of the nonlinear model within 25 % of the linear prediction.
    builder = _builder_for(name, path)
    spec = {s.name: s for s in LOOPS}
    for loop in ("nz", "roll_rate"):
        lin = loop_metrics(builder, spec[loop], bandwidth=False).rise_time_s
        assert abs(checks[loop].rise_time_s - lin) <= 0.25 * lin, (loop, lin, checks[loop].rise_time_s)


def test_written_file_keeps_other_tables(tuned):
    _rc, path, _text = tuned["ew_uav"]
    with open(gains_path("ew_uav"), "rb") as fh:
        base = tomllib.load(fh)
    with open(path, "rb") as fh:
        new = tomllib.load(fh)
    assert new["meta"] == base["meta"]
    keys = tuned_keys()
    for key, value in base["inner"].items():
        if key not in keys["inner"] and key != "schedule":
            assert new["inner"][key] == value
    # A point design flies its constants: the shipped file's gain schedule (on) is switched
    # off, the tables kept, and the marker line says so.
    assert base["inner"]["schedule"] == 1.0 and base.get("schedule") is not None
    assert new["inner"]["schedule"] == 0.0
    assert new.get("schedule") == base.get("schedule")
    marker = path.read_text().splitlines()[0]
    assert marker.startswith("# Tuned by uavsim tune:") and "schedule = 0" in marker and "not flown" in marker
    assert keys["inner"] <= set(new["inner"])
    # [guidance] holds the tuned gains (and what was there), never the [meta] limits.
    assert set(new["guidance"]) == keys["guidance"] | set(base.get("guidance", {}))
    assert "max_bank_rad" not in new["guidance"] or "max_bank_rad" in base.get("guidance", {})


def test_write_gains_round_trip_keeps_comments_and_other_tables(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text(
        '# top comment\n[meta]\nclass = "A"\n\n[inner]   # table comment\n'
        "nz-kp = 0.3      # why this value\nother = 7.0\n\n[extra]\nx = 1\n"
    )
    result = TuningResult(
        inner={"nz-kp": 0.42, "nz-ki": 1.5, "other": 8.0}, guidance={"k_alt_per_s": 0.3}, metrics={}
    )
    out = tmp_path / "out.toml"
    write_gains(out, base, result, header="first run")
    text = out.read_text()
    assert text.startswith("# Tuned by uavsim tune: first run\n# top comment\n")
    assert "# why this value" in text and "# table comment" in text
    data = tomllib.loads(text)
    # Tuned keys replaced or added; an untuned key keeps its value even if the result differs.
    assert data["inner"] == {"nz-kp": 0.42, "nz-ki": 1.5, "other": 7.0}
    assert data["guidance"] == {"k_alt_per_s": 0.3}
    assert data["extra"] == {"x": 1} and data["meta"] == {"class": "A"}
    # Re-tuning the written file replaces the marker line instead of stacking another one.
    write_gains(out, out, result, header="second run")
    again = out.read_text()
    assert again.count("# Tuned by uavsim tune:") == 1 and "second run" in again
    assert tomllib.loads(again) == data


# ----------------------------------------------------------------------------- bad input
def test_unknown_airframe_is_one_clear_line(tmp_path):
    res = run_cli("tune", "no_such_uav", "--output", str(tmp_path / "g.toml"))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "unknown airframe" in lines[0]
    assert not (tmp_path / "g.toml").exists()


@pytest.mark.parametrize("args", [("--speed", "12"), ("--speed", "200"), ("--alt", "-5")])
def test_impossible_trim_point_is_one_clear_line(tmp_path, args):
    res = run_cli("tune", "ew_uav", *args, "--output", str(tmp_path / "g.toml"))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("uavsim: error:")
    assert not (tmp_path / "g.toml").exists()
