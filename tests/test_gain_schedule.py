"""Gain schedule over the envelope (issue 18).

References: ``control.interconnect`` for the closed-form interconnection, ``numpy.interp``
for the schedule interpolation, an analytic disk margin, the mass-balance arithmetic for the
uncertainty point mass, JSBSim's own table lookup against the Python schedule, and the
linear model's margins at sample grid and mid-points with the committed schedule.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import warnings

import control as ct
import numpy as np
import pytest

from uavsim.flight.airframe import Airframe, AirframeError, gains_path, load_config
from uavsim.flight.guidance import Autopilot, GuidanceGains
from uavsim.flight.schedule import GainSchedule, qbar_psf
from uavsim.tuning.design import LOOPS, LoopBuilder, Targets, _gain_block, linear_interconnect
from uavsim.tuning.envelope import (
    N_SPEEDS,
    Condition,
    check_point,
    disk_margin,
    fit_schedule,
    grid_conditions,
    mid_conditions,
    scheduled_gains,
    speed_band,
)
from uavsim.tuning.linmodel import TUNING_ORIGIN, linearize_airframe
from uavsim.tuning.schedule_io import schedule_xml, with_schedule

TYPES = ("ew_uav", "strike_uav")


# The committed gains files fly the generated schedule by default (``[inner] schedule = 1``);
# tests that fly the tables still say so, so they keep flying them if the default changes.
SCHEDULE_ON = {"inner": {"schedule": 1.0}}


def _schedule(type_name: str) -> GainSchedule:
    cfg = load_config(type_name)
    assert cfg.schedule is not None, "the committed gains files carry the generated schedule"
    return cfg.schedule


# ----------------------------------------------------------------------------- pure parts
def test_schedule_lookup_matches_numpy_interp_and_clamps():
    s = GainSchedule(
        (10.0, 15.0, 25.0, 40.0), {"nz-kp": (0.4, 0.3, 0.25, 0.2)}, {"k_alt_per_s": (0.2, 0.3, 0.3, 0.5)}
    )
    for q in np.linspace(0.0, 60.0, 241):
        inner, guid = s.lookup(float(q))
        assert inner["nz-kp"] == pytest.approx(np.interp(q, s.qbar_psf, s.inner["nz-kp"]), abs=1e-12)
        assert guid["k_alt_per_s"] == pytest.approx(
            np.interp(q, s.qbar_psf, s.guidance["k_alt_per_s"]), abs=1e-12
        )
    with pytest.raises(ValueError):
        GainSchedule((10.0, 10.0), {}, {})
    with pytest.raises(ValueError):
        GainSchedule((10.0, 20.0), {"a": (1.0,)}, {})


@pytest.mark.parametrize("type_name", TYPES)
def test_committed_schedule_is_smooth_and_monotone_between_breakpoints(type_name):
    s = _schedule(type_name)
    q = np.array(s.qbar_psf)
    fine = np.linspace(q[0], q[-1], 500)
    for table in (s.inner, s.guidance):
        for name, v in table.items():
            v = np.array(v)
            y = np.array(
                [(s.lookup(float(x))[0] if table is s.inner else s.lookup(float(x))[1])[name] for x in fine]
            )
            # Independent interpolation: numpy's.
            assert np.allclose(y, np.interp(fine, q, v), atol=1e-12), name
            # Monotone on every segment (no overshoot between breakpoints) ...
            for a, b in zip(q, q[1:]):
                seg = y[(fine >= a) & (fine <= b)]
                assert np.all(np.diff(seg) >= -1e-12) or np.all(np.diff(seg) <= 1e-12), name
            # ... and no chatter: the slope changes sign at most twice over the envelope.
            slope = np.sign(np.round(np.diff(v) / max(np.max(np.abs(v)), 1e-9), 6))
            slope = slope[slope != 0]
            assert np.count_nonzero(np.diff(slope)) <= 2, (name, v)


def test_fit_schedule_recovers_a_linear_gain_exactly():
    # A gain linear in qbar has zero second differences: the smoothing leaves it untouched.
    rng = np.random.default_rng(1)
    q = np.sort(rng.uniform(10.0, 40.0, 25))
    y = 0.1 + 0.02 * q
    s = fit_schedule(q, {("inner", "nz-kp"): y}, np.ones(q.size), {("inner", "nz-kp"): (0.0, 10.0)})
    assert np.allclose(s.inner["nz-kp"], 0.1 + 0.02 * np.array(s.qbar_psf), rtol=1e-3)


def test_linear_interconnect_equals_control_interconnect():
    a = ct.ss(ct.tf([2.0], [1.0, 3.0, 2.0]), inputs="u", outputs="y", name="plant")
    k = _gain_block([[1.5, -1.5]], ["r", "y"], "u_c", "ctl", integ=[[0.7, -0.7]], c_int=1.0)
    join = _gain_block([[1.0]], ["u_c"], "u", "join")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = ct.interconnect([a, k, join], inputs=["r"], outputs=["y", "u"], check_unused=False)
    fast = linear_interconnect([a, k, join], ["r"], ["y", "u"])
    w = np.logspace(-2, 2, 60)
    assert np.allclose(np.asarray(fast(1j * w)), np.asarray(ref(1j * w)), rtol=1e-10, atol=1e-12)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(fast.A)), np.sort_complex(np.linalg.eigvals(ref.A)))


def test_disk_margin_of_an_analytic_loop():
    # L = 1 / (s + 1): S - 1/2 = (1 - L) / (2 (1 + L)) = s / (2 (s + 2)), sup -> 1/2, alpha = 2.
    assert disk_margin(ct.ss(ct.tf([1.0], [1.0, 1.0]))) == pytest.approx(2.0, rel=1e-3)
    # L = 4 / (s + 1)^2 ... smaller than the classical picture, never above 2.
    assert 0.0 < disk_margin(ct.ss(ct.tf([4.0], [1.0, 2.0, 1.0]))) < 2.0


def test_gains_file_round_trip_and_checksum(tmp_path):
    s = GainSchedule((10.0, 30.0), {"nz-kp": (0.3, 0.2)}, {"k_alt_per_s": (0.3, 0.4)})
    text = with_schedule(gains_path("ew_uav").read_text(), s)
    data = tomllib.loads(text)
    assert data["inner"]["schedule"] == 1.0
    assert GainSchedule.from_mapping(data["schedule"]) == s
    assert with_schedule(text, s) == text  # idempotent
    xml = schedule_xml(s, "ew_uav", "uavsim tune ew_uav --envelope --install")
    comment = xml.split("<!--", 1)[1].split("-->", 1)[0]
    assert f"{s.checksum():.1f}" in xml and "--" not in comment  # "--" is illegal in XML comments
    # A gains file whose schedule is not the generated tables' refuses to fly.
    p = tmp_path / "g.toml"
    p.write_text(text)
    with pytest.raises(AirframeError, match="regenerate"):
        Airframe("ew_uav", TUNING_ORIGIN, gains=p)


def test_speed_band_and_grid():
    lo, hi = speed_band("ew_uav", 4000.0)
    cfg = load_config("ew_uav")
    sigma = (1.0 - 2.25577e-5 * 4000.0) ** 4.2559
    assert lo == pytest.approx(1.2 * cfg.meta.stall_speed_eas_mps / math.sqrt(sigma), abs=0.01)
    assert hi == cfg.meta.max_speed_mps
    grid = grid_conditions("ew_uav")
    assert len(grid) == N_SPEEDS * 3 * 2 and {c.alt_m for c in grid} == {500.0, 2000.0, 4000.0}
    assert all(c.kind == "mid" for c in mid_conditions("ew_uav"))


def test_mass_perturbation_moves_weight_and_cg():
    af = Airframe("ew_uav", TUNING_ORIGIN)
    af.trim(np.array([0.0, 0.0, 2000.0]), 0.0, 45.0)
    w0, x0 = af.get_property("inertia/weight-lbs"), af.get_property("inertia/cg-x-in")
    af.set_mass_perturbation(1.15, 0.03)
    af.trim(np.array([0.0, 0.0, 2000.0]), 0.0, 45.0)
    assert af.get_property("inertia/weight-lbs") == pytest.approx(1.15 * w0, rel=1e-9)
    assert af.get_property("inertia/cg-x-in") == pytest.approx(x0 + 0.03 / 0.0254, abs=1e-6)
    af.set_mass_perturbation(0.85, -0.03)
    af.trim(np.array([0.0, 0.0, 2000.0]), 0.0, 45.0)
    assert af.get_property("inertia/weight-lbs") == pytest.approx(0.85 * w0, rel=1e-9)
    assert af.get_property("inertia/cg-x-in") == pytest.approx(x0 - 0.03 / 0.0254, abs=1e-6)


# ----------------------------------------------------------------------------- JSBSim = Python
@pytest.mark.parametrize("type_name", TYPES)
def test_jsbsim_tables_equal_the_python_schedule(type_name):
    s = _schedule(type_name)
    af = Airframe(type_name, TUNING_ORIGIN, gains=SCHEDULE_ON)
    ap = None
    for alt, v in ((500.0, 55.0), (2000.0, 45.0), (4000.0, 38.0), (500.0, 33.0)):
        af.trim(np.array([0.0, 0.0, alt]), 0.0, v)
        af.run(1)
        q_sensor = af.get_property("sensors/qbar-psf")
        inner, _g = s.lookup(q_sensor)
        for name, value in inner.items():
            assert af.get_property(f"ap/sched/{name}") == pytest.approx(value, rel=1e-9, abs=1e-12), name
        # The guidance's ISA dynamic pressure is JSBSim's (same atmosphere) ...
        st = af.state()
        t = 1.0 - 2.25577e-5 * st.alt_msl_m
        q_py = qbar_psf(st.airspeed_mps, t**4.2559)
        assert q_py == pytest.approx(af.get_property("aero/qbar-psf"), rel=5e-3)
        # ... and the autopilot flies the schedule's outer gains there.
        ap = Autopilot.for_airframe(af)
        g = ap.scheduled_gains(q_py)
        for name, value in s.lookup(q_py)[1].items():
            assert getattr(g, name) == pytest.approx(value, rel=1e-12)
    assert ap is not None


@pytest.mark.parametrize("type_name", TYPES)
def test_committed_default_flies_the_schedule(type_name):
    cfg = load_config(type_name)
    assert cfg.active_schedule is not None and cfg.active_schedule == cfg.schedule
    af = Airframe(type_name, TUNING_ORIGIN)  # no override: what every flight gets
    af.trim(np.array([0.0, 0.0, 500.0]), 0.0, 50.0)
    af.run(1)
    inner, guid = cfg.schedule.lookup(af.get_property("sensors/qbar-psf"))
    assert af.get_property("ap/sched/nz-kp") == pytest.approx(inner["nz-kp"], rel=1e-9)
    # Far from cruise, so the table value is not the constant (the switch really reads the table).
    assert abs(inner["nz-kp"] - cfg.inner["nz-kp"]) > 1e-3
    st = af.state()
    q = qbar_psf(st.airspeed_mps, (1.0 - 2.25577e-5 * st.alt_msl_m) ** 4.2559)
    g = Autopilot.for_airframe(af).scheduled_gains(q)
    assert g.k_alt_per_s == pytest.approx(cfg.schedule.lookup(q)[1]["k_alt_per_s"], rel=1e-12)
    assert abs(g.k_alt_per_s - cfg.guidance["k_alt_per_s"]) > 1e-3


def test_schedule_switch_off_flies_the_constants():
    cfg = load_config("ew_uav")
    assert cfg.active_schedule is not None  # the committed default flies the schedule ...
    af = Airframe("ew_uav", TUNING_ORIGIN, gains={"inner": {"schedule": 0.0}})  # ... switched off
    af.trim(np.array([0.0, 0.0, 2000.0]), 0.0, 40.0)
    af.run(1)
    assert af.get_property("ap/sched/nz-kp") == cfg.inner["nz-kp"]
    assert Autopilot.for_airframe(af).scheduled_gains(30.0).k_alt_per_s == cfg.guidance["k_alt_per_s"]


# ----------------------------------------------------------------------------- margins
def _sample_conditions(type_name: str) -> list[Condition]:
    grid = grid_conditions(type_name)
    mids = mid_conditions(type_name)
    # Slowest-highest and fastest-lowest (the ends of the qbar range) and a near-empty mid-point;
    # tune --envelope checks every point, this keeps a sample in the default suite.
    return [
        min((c for c in grid if c.alt_m == 4000.0 and c.fuel_fraction == 1.0), key=lambda c: c.speed_mps),
        max((c for c in grid if c.alt_m == 500.0 and c.fuel_fraction == 1.0), key=lambda c: c.speed_mps),
        mids[-1],
    ]


@pytest.mark.parametrize("type_name", TYPES)
def test_sample_grid_and_mid_points_meet_the_margins(type_name):
    cfg = load_config(type_name)
    s = _schedule(type_name)
    guid0 = dataclasses.asdict(GuidanceGains.from_mapping(cfg.guidance, cfg.meta))
    for c in _sample_conditions(type_name):
        model, _af = linearize_airframe(type_name, c.alt_m, c.speed_mps, fuel_fraction=c.fuel_fraction)
        inner, guid = scheduled_gains(s, cfg.inner, guid0, model.qbar_psf)
        pc = check_point(c, model, inner, guid, 0.05, fq=False)
        for name, lc in pc.loops.items():
            assert lc.passed(Targets()), (c.label, name, lc)


# ----------------------------------------------------------------------------- nonlinear corners
@pytest.mark.slow
@pytest.mark.parametrize("type_name", TYPES)
def test_corner_steps_on_jsbsim_with_the_tables(type_name):
    from uavsim.tuning.design import loop_metrics
    from uavsim.tuning.verify import verify

    cfg = load_config(type_name)
    s = _schedule(type_name)
    guid0 = dataclasses.asdict(GuidanceGains.from_mapping(cfg.guidance, cfg.meta))
    for alt in (500.0, 4000.0):
        lo, hi = speed_band(type_name, alt)
        for v in (round(lo, 2), hi):
            model, _af = linearize_airframe(type_name, alt, v)
            inner, guid = scheduled_gains(s, cfg.inner, guid0, model.qbar_psf)
            b = LoopBuilder(model, inner, guid, 0.05)
            checks = verify(type_name, SCHEDULE_ON, alt, v)  # the committed tables, in JSBSim
            for name, chk in checks.items():
                spec = next(x for x in LOOPS if x.name == name)
                lin = loop_metrics(b, spec, bandwidth=False)
                assert chk.passed, (alt, v, name)
                assert chk.rise_matches(lin.rise_time_s), (alt, v, name, chk.rise_time_s, lin.rise_time_s)
