"""Underwater navigation sensors (issue 17): the DVL and USBL models against their stated
statistics (auvsim.physics.navigation_sensors)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsim.physics.navigation_sensors import (
    DVL_A50,
    USBL_UGPS_G2,
    DvlModel,
    DvlSpec,
    NavigationSuite,
    UsblModel,
    UsblSpec,
)

QUIET = DvlSpec(0.5, 50.0, 3.0, 5.0, 0.01, 0.002, 0.0)  # A50 geometry, no dropouts


# ============================================================================ DVL
def test_the_dvl_locks_on_the_worlds_seafloor_only(make_row):
    """The suite reads the row's altitude (the simulator's, over the world's floor): a
    sample in range is valid, one with no floor (None or NaN) or out of range is not."""
    from auvsim.physics.ocean import OceanConfig, SeafloorConfig
    from auvsim.physics.simulator import Simulator

    sim = Simulator(ocean=OceanConfig(seafloor=SeafloorConfig(depth_m=30.0)))
    sim.reset(position_ned_m=(0.0, 0.0, 7.0))
    assert sim.altitude_m() == pytest.approx(23.0, abs=1e-12)  # floor depth - depth
    quiet = NavigationSuite(0, dvl=QUIET, usbl=None)
    for k, (altitude, valid) in enumerate(((sim.altitude_m(), True), (None, False),
                                           (math.nan, False), (60.0, False))):  # fmt: skip
        reading = quiet.sample(k * 1.0, make_row(down_m=7.0, u_m_s=2.0, altitude_m=altitude))
        assert reading.dvl.valid is valid, altitude
    reading = quiet.sample(10.0, make_row(down_m=7.0, u_m_s=2.0))  # a row without altitude
    assert not reading.dvl.valid


def test_dvl_noise_is_a_fraction_of_speed_plus_a_floor():
    dvl = DvlModel(QUIET, 3)
    v = np.array([2.0, 0.1, -0.05])
    speed = np.linalg.norm(v)
    samples = np.array([dvl.measure(0.0, v, 10.0).velocity_body_m_s for _ in range(6000)])
    expected = math.sqrt((0.01 * speed) ** 2 + 0.002**2)  # quadrature sum, the spec's model
    # 6000 samples: a std's standard error is sigma / sqrt(2 N) = 0.9 %.
    assert samples.std(axis=0) == pytest.approx(np.full(3, expected), rel=0.05)
    assert np.abs(samples.mean(axis=0) - v).max() < 4 * expected / math.sqrt(6000)
    still = np.array([dvl.measure(0.0, [0, 0, 0], 10.0).velocity_body_m_s for _ in range(6000)])
    assert still.std(axis=0) == pytest.approx(np.full(3, 0.002), rel=0.05)  # the floor


def test_dvl_drops_out_at_its_rate_and_outside_its_altitude_and_speed_range():
    dvl = DvlModel(DVL_A50, 11)
    valid = [dvl.measure(0.0, [2.0, 0, 0], 10.0).valid for _ in range(20000)]
    p = 1.0 - np.mean(valid)
    # Binomial: sigma of the share is sqrt(p (1 - p) / N) = 0.1 % at p = 2 %.
    assert p == pytest.approx(DVL_A50.dropout_probability, abs=4 * math.sqrt(0.02 * 0.98 / 20000))
    gate = DvlModel(QUIET, 0)
    for altitude, ok in ((0.49, False), (0.5, True), (50.0, True), (50.01, False), (-1.0, False)):
        reading = gate.measure(0.0, [2.0, 0.0, 0.0], altitude)
        assert reading.valid is ok, altitude
        assert bool(np.all(np.isnan(reading.velocity_body_m_s))) is (not ok)
    assert not gate.measure(0.0, [3.1, 0.0, 0.0], 10.0).valid  # faster than it can lock


def test_dvl_samples_at_its_rate():
    dvl = DvlModel(QUIET, 0)
    times = [k * 0.0025 for k in range(4001)]  # 10 s at SITL's 400 Hz
    sampled = [t for t in times if dvl.sample(t, [2.0, 0, 0], 10.0) is not None]
    assert len(sampled) == 51  # 5 Hz over 10 s, both ends
    assert np.diff(sampled) == pytest.approx(np.full(50, 0.2), abs=0.0026)


def test_dvl_spec_refuses_bad_values():
    with pytest.raises(ValueError, match="min_altitude_m < max_altitude_m"):
        DvlSpec(5.0, 1.0, 3.0, 5.0, 0.01, 0.0, 0.0)
    with pytest.raises(ValueError, match="noise_fraction"):
        DvlSpec(0.1, 1.0, 3.0, 5.0, -0.01, 0.0, 0.0)


# ============================================================================ USBL
def test_usbl_noise_grows_with_slant_range():
    spec = UsblSpec(1.0, 0.01, 0.1, 300.0, 1500.0, 0.2, 0.0)
    usbl = UsblModel(spec, 5)
    truth = np.array([60.0, 80.0, 0.0])  # 100 m from the transceiver at the origin
    errors = np.array([usbl.ping(0.0, truth).position_ned_m - truth for _ in range(5000)])
    sigma = math.hypot(0.01 * 100.0, 0.1)
    assert errors.std(axis=0) == pytest.approx(np.full(3, sigma), rel=0.05)
    near = np.array([usbl.ping(0.0, [3.0, 4.0, 0.0]).position_ned_m for _ in range(5000)])
    assert near.std(axis=0) == pytest.approx(np.full(3, math.hypot(0.05, 0.1)), rel=0.05)
    assert usbl.ping(0.0, [301.0, 0.0, 0.0]) is None  # out of range


def test_usbl_fixes_come_every_interval_late_by_the_travel_time():
    spec = UsblSpec(1.0, 0.0, 0.0, 300.0, 1500.0, 0.2, 0.0)
    usbl = UsblModel(spec, 0, transceiver_ned_m=(0.0, 0.0, 0.0))
    delivered = []
    for k in range(1001):  # 10 s at 100 Hz, the vehicle 150 m away, 7 m deep
        t = k * 0.01
        for fix in usbl.update(t, [150.0, 0.0, 7.0]):
            delivered.append((t, fix))
    slant = math.hypot(150.0, 7.0)
    latency = 2 * slant / 1500.0 + 0.2  # two-way travel time + processing = 0.4004 s
    assert len(delivered) == 10  # pings at 0..9 s; the one at 10 s is still in the water
    for t, fix in delivered:
        assert fix.available_s - fix.t_s == pytest.approx(latency)
        assert fix.t_s + latency <= t + 1e-9 < fix.t_s + latency + 0.01  # first step after
        assert fix.position_ned_m.tolist() == [150.0, 0.0, 7.0]
    assert np.diff([f.t_s for _, f in delivered]) == pytest.approx(np.ones(9))


def test_usbl_dropouts_at_the_stated_rate():
    usbl = UsblModel(USBL_UGPS_G2, 2)
    lost = np.mean([usbl.ping(0.0, [50.0, 0.0, 5.0]) is None for _ in range(20000)])
    sigma = math.sqrt(0.05 * 0.95 / 20000)
    assert lost == pytest.approx(USBL_UGPS_G2.dropout_probability, abs=4 * sigma)


def test_navigation_suite_is_seeded_and_gates_gps_at_the_surface(make_row):
    def readings(seed):
        suite = NavigationSuite(seed)
        out = []
        for k in range(400):
            row = make_row(north_m=2.0 * k * 0.01, down_m=6.0, u_m_s=2.0, altitude_m=24.0)
            r = suite.sample(k * 0.01, row)
            if r.dvl is not None:
                out.append(r.dvl.velocity_body_m_s.tolist())
            out.extend(f.position_ned_m.tolist() for f in r.usbl)
        return np.array(out)

    np.testing.assert_array_equal(readings(4), readings(4))  # NaN (a dropout) equals NaN
    assert readings(4).shape == readings(5).shape and not np.allclose(readings(4), readings(5))
    suite = NavigationSuite(0)
    assert suite.sample(0.0, make_row(down_m=0.2)).gps_surface
    assert not suite.sample(0.01, make_row(down_m=5.0)).gps_surface
