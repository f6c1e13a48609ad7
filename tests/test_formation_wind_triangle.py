"""The wind triangle of the formation's moving-air guidance, against hand-worked cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavsim.formation.geometry import (
    FormationParams,
    WingmanGuidance,
    airspeed_for_ground_speed,
    ground_speed_for_airspeed,
    wind_estimate,
)


def test_wind_estimate_tail_cross_and_climb():
    # Tailwind: 50 m/s over the ground east at 40 m/s airspeed heading east -> 10 m/s east.
    assert wind_estimate(np.array([50.0, 0.0, 0.0]), 40.0, 0.0) == pytest.approx((10.0, 0.0))
    # Crabbed: tracking north at 40 m/s with the nose at atan2(40, -10), airspeed sqrt(1700):
    # the air velocity is (-10, 40), so the wind is (10, 0).
    yaw = math.atan2(40.0, -10.0)
    assert wind_estimate(np.array([0.0, 40.0, 0.0]), math.sqrt(1700.0), yaw) == pytest.approx((10.0, 0.0))
    # Climbing at 30 m/s with 50 m/s airspeed: 40 m/s horizontally (3-4-5), still air.
    assert wind_estimate(np.array([40.0, 0.0, 30.0]), 50.0, 0.0) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_airspeed_for_ground_speed_head_tail_cross():
    assert airspeed_for_ground_speed(32.0, 0.0, (-10.0, 0.0)) == pytest.approx(42.0)  # headwind
    assert airspeed_for_ground_speed(52.0, 0.0, (10.0, 0.0)) == pytest.approx(42.0)  # tailwind
    assert airspeed_for_ground_speed(40.0, math.pi / 2, (10.0, 0.0)) == pytest.approx(math.sqrt(1700.0))
    # Course west (pi) in a wind blowing east: a headwind.
    assert airspeed_for_ground_speed(30.0, math.pi, (10.0, 0.0)) == pytest.approx(40.0)


def test_ground_speed_for_airspeed_inverts_the_triangle():
    assert ground_speed_for_airspeed(42.0, 0.0, (-10.0, 0.0)) == pytest.approx(32.0)
    assert ground_speed_for_airspeed(math.sqrt(1700.0), math.pi / 2, (10.0, 0.0)) == pytest.approx(40.0)
    # A cross wind stronger than the airspeed: no course can be held, the along-course wind.
    assert ground_speed_for_airspeed(5.0, 0.0, (3.0, 10.0)) == pytest.approx(3.0)
    rng = np.random.default_rng(1)
    for _ in range(50):
        w = (float(rng.uniform(-15, 15)), float(rng.uniform(-15, 15)))
        chi = float(rng.uniform(-math.pi, math.pi))
        va = float(rng.uniform(30.0, 55.0))
        vg = ground_speed_for_airspeed(va, chi, w)
        assert airspeed_for_ground_speed(vg, chi, w) == pytest.approx(va)


def test_eq10_saturates_to_the_ground_speed_band_given():
    p = FormationParams(v_min_mps=32.0, v_max_mps=55.0)
    # Slot 400 m ahead: eq. 10 asks for more than the band; with a 10 m/s headwind the band
    # over the ground is 22..45 m/s.
    pos, slot = np.array([0.0, 0.0, 1000.0]), np.array([400.0, 0.0, 1000.0])
    band = (
        ground_speed_for_airspeed(32.0, 0.0, (-10.0, 0.0)),
        ground_speed_for_airspeed(55.0, 0.0, (-10.0, 0.0)),
    )
    assert band == pytest.approx((22.0, 45.0))
    r = WingmanGuidance(p).update(pos, 32.0, 0.0, slot, 0.0, 32.0, 0.05, speed_band_mps=band)
    assert r.v_cmd_mps == pytest.approx(45.0)
    r = WingmanGuidance(p).update(pos, 32.0, 0.0, slot, 0.0, 32.0, 0.05)
    assert r.v_cmd_mps == 55.0  # still air: the airspeed band itself
    # Slot 400 m behind (overrun on the parallel route): the floor of the band.
    behind = np.array([-400.0, 0.0, 1000.0])
    r = WingmanGuidance(p).update(pos, 32.0, 0.0, behind, 0.0, 32.0, 0.05, speed_band_mps=band)
    assert r.v_cmd_mps == pytest.approx(22.0)
