"""The parts of the airframe facade, each on its own: crash checks, state readout, air mass.

The checks and the readout are plain arithmetic on JSBSim's values, tested against the
thresholds and unit conversions written out by hand; the air mass against fake property
nodes; the facade with an injected check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.core.frames import FT_TO_M, LBS_TO_KG, Origin
from uavsim.flight import jsbsim_checks as jc
from uavsim.flight.airframe import Airframe
from uavsim.flight.airframe_config import AirframeError
from uavsim.flight.jsbsim_air import AirMass
from uavsim.flight.jsbsim_state import STATE_PROPS, StateReadout

ORIGIN = Origin(30.0, 110.0, 50.0)
FPS = 1.0 / FT_TO_M  # ft/s per m/s
STALL, VMAX = 20.0, 50.0


def _fly(loc: jc.LossOfControl, block_s: float = 0.5, **kw: float) -> str:
    """One check of a healthy cruise (1000 ft AGL, 40 m/s, wings level) with ``kw`` overridden."""
    v = {"agl_ft": 1000.0, "vt_fps": 40.0 * FPS, "ve_fps": 40.0 * FPS, "phi": 0.0, "q": 0.0}
    v |= {"alpha": 0.05, "p": 0.0, "r": 0.0}
    v.update(kw)
    return loc.check(block_s=block_s, **v)


def test_instant_crash_conditions():
    loc = jc.LossOfControl(STALL, VMAX)
    assert _fly(loc) == ""
    assert _fly(loc, agl_ft=0.9 * FPS).startswith("ground contact (AGL 0.9 m)")
    assert _fly(loc, agl_ft=math.nan) == "NaN in the flight state"
    assert _fly(loc, q=math.inf) == "NaN in the flight state"
    # 0.6 x 20 m/s EAS = 12 m/s: just above flies, below crashes
    assert _fly(loc, ve_fps=12.1 * FPS) == ""
    assert "below 0.6 x stall" in _fly(loc, ve_fps=11.9 * FPS)
    # 2.5 x 50 m/s TAS = 125 m/s
    assert _fly(loc, vt_fps=124.0 * FPS) == ""
    assert _fly(loc, vt_fps=126.0 * FPS) == "loss of control: airspeed 126.0 m/s"


def test_held_bank_crashes_after_two_seconds_and_resets_when_levelled():
    loc = jc.LossOfControl(STALL, VMAX)
    bank = math.radians(110.0)
    assert [_fly(loc, phi=bank) for _ in range(3)] == ["", "", ""]  # 1.5 s
    assert _fly(loc, phi=0.0) == ""  # levelled: the timer restarts
    assert [_fly(loc, phi=-bank) for _ in range(3)] == ["", "", ""]
    assert _fly(loc, phi=-bank).startswith("loss of control: |roll| > 100 deg for 2.0 s")


def test_held_alpha_and_spin():
    loc = jc.LossOfControl(STALL, VMAX)
    a = math.radians(26.0)
    assert [_fly(loc, alpha=a) for _ in range(3)] == ["", "", ""]
    assert _fly(loc, alpha=a) == "loss of control: stalled, alpha 26 deg for 2.0 s"
    loc = jc.LossOfControl(STALL, VMAX)
    assert [_fly(loc, p=4.0) for _ in range(2)] == ["", ""]
    assert _fly(loc, r=-1.3).startswith("loss of control: departure / spin")  # 1.5 s of either


def test_leaky_stall_accumulator():
    loc = jc.LossOfControl(STALL, VMAX)
    a = math.radians(20.0)  # past the CL peak (17 deg), below the hard limit (25 deg)
    assert [_fly(loc, 1.0, alpha=a) for _ in range(4)] == [""] * 4  # 4 s stalled
    assert [_fly(loc, 1.0, alpha=0.05) for _ in range(2)] == ["", ""]  # decays at half rate: 3 s
    assert loc.stall_s == pytest.approx(3.0)
    assert _fly(loc, 1.0, alpha=-a) == ""  # 4 s
    assert _fly(loc, 1.0, alpha=a) == "loss of control: stalled, alpha beyond 17 deg"
    loc.reset()
    assert (loc.stall_s, loc.roll_excess_s, loc.alpha_excess_s, loc.rate_excess_s) == (0, 0, 0, 0)


def test_flight_checks_come_before_departure_checks():
    loc = jc.LossOfControl(STALL, VMAX)
    # ground contact and a spin at once: the ground is reported, the spin timer untouched
    assert _fly(loc, agl_ft=0.0, p=9.0).startswith("ground contact")
    assert loc.rate_excess_s == 0.0


def _values(**kw: float) -> list[float]:
    v = dict.fromkeys(STATE_PROPS, 0.0)
    v |= {
        "position/lat-geod-deg": ORIGIN.lat_deg,
        "position/long-gc-deg": ORIGIN.lon_deg,
        "position/geod-alt-ft": (ORIGIN.h_m + 100.0) * FPS,
        "position/h-agl-ft": 100.0 * FPS,
    }
    v.update(kw)
    return [v[p] for p in STATE_PROPS]


class _Node:
    def __init__(self, value: float = 0.0) -> None:
        self.value = value
        self.writes = 0

    def get_double_value(self) -> float:
        return self.value

    def set_double_value(self, value: float) -> bool:
        self.value = value
        self.writes += 1
        return True


def test_state_readout_converts_units_and_frames():
    ro = StateReadout(ORIGIN)
    s = ro.build(
        _values(
            **{
                "simulation/sim-time-sec": 3.5,
                "velocities/v-north-fps": 30.0 * FPS,
                "velocities/v-east-fps": -40.0 * FPS,
                "velocities/v-down-fps": 2.0 * FPS,
                "attitude/psi-rad": 0.0,  # JSBSim: nose north
                "propulsion/total-fuel-lbs": 10.0,
                "velocities/vt-fps": 51.0 * FPS,
            }
        ),
        "ok",
    )
    assert s is not None and ro.last is s
    assert s.t_s == 3.5 and s.status == "ok"
    np.testing.assert_allclose(s.pos_enu_m, [0.0, 0.0, 100.0], atol=1e-6)
    assert s.alt_msl_m == pytest.approx(ORIGIN.h_m + 100.0) and s.alt_agl_m == pytest.approx(100.0)
    np.testing.assert_allclose(s.vel_enu_mps, [-40.0, 30.0, -2.0])
    assert s.yaw_rad == pytest.approx(math.pi / 2)  # north is +90 deg from east, CCW
    assert s.course_rad == pytest.approx(math.atan2(30.0, -40.0))
    assert s.groundspeed_mps == pytest.approx(50.0) and s.airspeed_mps == pytest.approx(51.0)
    assert s.fuel_kg == pytest.approx(10.0 * LBS_TO_KG)
    np.testing.assert_array_equal(s.wind_enu_mps, [0.0, 0.0, 0.0])
    # with the wind report on: JSBSim's NED total wind [ft/s] -> ENU [m/s]
    ro.wind_nodes = (_Node(3.0 * FPS), _Node(-4.0 * FPS), _Node(1.0 * FPS))
    w = ro.build(_values(), "ok")
    assert w is not None
    np.testing.assert_allclose(w.wind_enu_mps, [-4.0, 3.0, -1.0])


def test_state_readout_nan_builds_nothing_and_keeps_the_last_good_state():
    ro = StateReadout(ORIGIN)
    assert ro.last_good("crashed").status == "crashed"  # nothing built yet: an empty state
    good = ro.build(_values(**{"simulation/sim-time-sec": 1.0}), "ok")
    assert ro.build(_values(**{"aero/alpha-rad": math.nan}), "ok") is None
    assert ro.last is good
    last = ro.last_good("crashed")
    assert last.t_s == 1.0 and last.status == "crashed" and good is not None and good.status == "ok"


class _Props:
    def __init__(self) -> None:
        self.nodes: dict[str, _Node] = {}
        self.fdm: dict[str, float] = {}

    def node(self, name: str) -> _Node:
        return self.nodes.setdefault(name, _Node())


def test_air_mass_writes_ned_feet_once_per_change_and_switches_the_wind_report_on():
    props, ro = _Props(), StateReadout(ORIGIN)
    air = AirMass(props, ro, "ew_uav")
    air.set_wind_enu(5.0, -2.0, 0.5)
    n = props.nodes
    assert n["atmosphere/wind-north-fps"].value == pytest.approx(-2.0 * FPS)
    assert n["atmosphere/wind-east-fps"].value == pytest.approx(5.0 * FPS)
    assert n["atmosphere/wind-down-fps"].value == pytest.approx(-0.5 * FPS)
    assert ro.wind_nodes is not None and ro.wind_nodes[0] is n["atmosphere/total-wind-north-fps"]
    air.set_wind_enu(5.0, -2.0, 0.5)  # steady: nothing written
    assert n["atmosphere/wind-east-fps"].writes == 1
    air.forget_wind()  # after a re-trim
    air.set_wind_enu(5.0, -2.0, 0.5)
    assert n["atmosphere/wind-east-fps"].writes == 2


def test_air_mass_seed_is_written_once_and_turbulence_in_feet():
    props, ro = _Props(), StateReadout(ORIGIN)
    air = AirMass(props, ro, "ew_uav")
    assert air.random_seed is None
    air.set_random_seed(7)
    air.set_random_seed(7)  # the same seed again is fine
    with pytest.raises(AirframeError, match="already 7"):
        air.set_random_seed(8)
    assert props.fdm["simulation/randomseed"] == 7
    air.set_turbulence(3, 10.0, 4)
    assert props.fdm["atmosphere/turb-type"] == 3 and props.fdm["atmosphere/turbulence/milspec/severity"] == 4
    assert props.fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] == pytest.approx(10.0 * FPS)
    assert ro.wind_nodes is not None


class _CrashOnThird:
    """A FlightCheck that ends the flight on its third block."""

    def __init__(self) -> None:
        self.calls = 0
        self.resets = 0
        self.blocks: list[float] = []

    def reset(self) -> None:
        self.resets += 1

    def check(self, agl_ft, vt_fps, ve_fps, phi, q, alpha, p, r, block_s) -> str:
        self.calls += 1
        self.blocks.append(block_s)
        assert agl_ft > 0 and vt_fps > 0 and ve_fps > 0  # the values JSBSim has, in its units
        return "injected crash" if self.calls == 3 else ""


def test_airframe_uses_an_injected_flight_check():
    chk = _CrashOnThird()
    af = Airframe("ew_uav", ORIGIN, checks=chk)
    af.trim(np.array([0.0, 0.0, 1500.0]), 0.0, 40.0)
    assert chk.resets == 1
    assert af.advance(6).status == "ok"
    assert af.run(6) == "ok"
    s = af.advance(6)
    assert (s.status, af.crash_reason) == ("crashed", "injected crash")
    assert chk.blocks == pytest.approx([6 / 120] * 3)
    assert (
        af.advance(6).t_s == s.t_s == pytest.approx(6 / 120)
    )  # ended: no more checks; the last good state (block 1)
    assert chk.calls == 3
