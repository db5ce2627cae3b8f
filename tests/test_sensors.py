"""Sensor models of the autopilot bridges (auvsim.physics.sensors): statistics against their
definitions, the WMM against NOAA's published test value."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from auvsim.physics import sensors
from auvsim.physics.sensors import (
    OFF,
    TYPICAL,
    ImuModel,
    MagnetometerModel,
    PressureDepthSensor,
    SensorNoise,
    SensorSuite,
)

DT = 0.004  # 250 Hz, PX4's IMU rate


def test_off_is_the_truth():
    imu = ImuModel(OFF, 1)
    gyro, accel = imu.measure([0.1, -0.2, 0.3], [0.0, 0.5, -9.81], DT)
    assert gyro.tolist() == [0.1, -0.2, 0.3] and accel.tolist() == [0.0, 0.5, -9.81]
    sensor = PressureDepthSensor(OFF)
    assert sensor.measure(10.0) == (101325.0 + 1025.0 * 9.81 * 10.0, pytest.approx(10.0))


def test_white_noise_has_the_density_over_the_sample_interval():
    noise = SensorNoise(gyro_noise_density=1e-3, accel_noise_density=2e-2)
    imu = ImuModel(noise, 7)
    samples = np.array([np.concatenate(imu.measure([0, 0, 0], [0, 0, 0], DT)) for _ in range(8000)])
    std = samples.std(axis=0)
    # sigma = density / sqrt(dt); 8000 samples: the standard error of a std is sigma / sqrt(2N)
    assert std[:3] == pytest.approx(np.full(3, 1e-3 / math.sqrt(DT)), rel=0.05)
    assert std[3:] == pytest.approx(np.full(3, 2e-2 / math.sqrt(DT)), rel=0.05)
    assert abs(samples.mean(axis=0)).max() < 4 * std.max() / math.sqrt(8000)


def test_bias_random_walk_variance_grows_linearly_in_time():
    walk = 1e-3
    steps, trials = 200, 300
    noise = SensorNoise(gyro_bias_walk=walk)
    finals = []
    for seed in range(trials):
        imu = ImuModel(noise, seed)
        assert imu.gyro_bias_rad_s.tolist() == [0.0, 0.0, 0.0]
        for _ in range(steps):
            imu.measure([0, 0, 0], [0, 0, 0], DT)
        finals.append(imu.gyro_bias_rad_s)
    var = np.var(np.array(finals), axis=0)
    expected = walk**2 * steps * DT  # Var b(T) = q^2 T
    assert var == pytest.approx(np.full(3, expected), rel=0.2)


def test_turn_on_bias_is_drawn_per_reset_with_its_sigma():
    noise = SensorNoise(gyro_bias_sigma=0.01, accel_bias_sigma=0.2)
    biases = np.array(
        [
            np.concatenate([ImuModel(noise, s).gyro_bias_rad_s, ImuModel(noise, s).accel_bias_m_s2])
            for s in range(2000)
        ]
    )
    assert biases.std(axis=0)[:3] == pytest.approx([0.01] * 3, rel=0.08)
    assert biases.std(axis=0)[3:] == pytest.approx([0.2] * 3, rel=0.08)
    imu = ImuModel(noise, 3)
    gyro, _ = imu.measure([0, 0, 0], [0, 0, 0], DT)  # no white noise: the bias itself
    assert gyro.tolist() == imu.gyro_bias_rad_s.tolist()


def test_same_seed_same_samples_bit_for_bit():
    row = dict(
        roll_rad=0.1, pitch_rad=0.0, yaw_rad=1.0, p_rad_s=0, q_rad_s=0, r_rad_s=0.1, down_m=3.0
    )
    field = sensors.field_from_angles_gauss(-1.3, 52.6, 0.44)
    a = [SensorSuite(TYPICAL, field, 5).sample(row, [0, 0, -9.81], DT) for _ in range(2)]
    assert a[0].gyro_rad_s.tolist() == a[1].gyro_rad_s.tolist()
    assert a[0].mag_gauss.tolist() == a[1].mag_gauss.tolist()
    assert a[0].pressure_pa == a[1].pressure_pa
    b = SensorSuite(TYPICAL, field, 6).sample(row, [0, 0, -9.81], DT)
    assert b.gyro_rad_s.tolist() != a[0].gyro_rad_s.tolist()


def test_wmm_matches_noaa_published_test_value():
    # NOAA NCEI WMM2025 test values (WMM2025_TestValues.txt in WMM2025COF.zip): 2025.0,
    # 65 km, 43 N 93 E: X 24299.852822 nT, Y 210.517066, Z 50037.923998, D 0.50, I 64.10.
    field = sensors.wmm_field_ned_gauss(43.0, 93.0, 65_000.0, 2025.0)
    assert field * 1e5 == pytest.approx([24299.852822, 210.517066, 50037.923998], abs=0.5)
    assert sensors.declination_deg(field) == pytest.approx(0.50, abs=0.005)
    assert sensors.inclination_deg(field) == pytest.approx(64.10, abs=0.005)
    with pytest.raises(ValueError, match="valid 2025.0 to 2030.0"):
        sensors.wmm_field_ned_gauss(0, 0, 0, 2031.0)


def test_field_from_angles_round_trips():
    field = sensors.field_from_angles_gauss(-1.3, 52.6, 0.44)
    assert sensors.declination_deg(field) == pytest.approx(-1.3)
    assert sensors.inclination_deg(field) == pytest.approx(52.6)
    assert np.linalg.norm(field) == pytest.approx(0.44)


def test_magnetometer_sees_the_field_in_the_body():
    field = np.array([0.3, 0.0, 0.4])
    mag = MagnetometerModel(field)
    # nose east (yaw +90 deg): north lies to port, i.e. -y in FRD
    reading = mag.measure(Rotation.from_euler("ZYX", [math.pi / 2, 0, 0]))
    assert reading == pytest.approx([0.0, -0.3, 0.4])
    noisy = MagnetometerModel(field, SensorNoise(mag_noise_gauss=0.01), 2)
    samples = np.array([noisy.measure(Rotation.identity()) for _ in range(4000)])
    assert samples.std(axis=0) == pytest.approx([0.01] * 3, rel=0.06)
    assert len({tuple(s) for s in samples[:100]}) == 100  # never stale for PX4


def test_pressure_is_quantised_noisy_and_unbiased():
    noise = SensorNoise(pressure_noise_pa=20.0, pressure_resolution_pa=2.0)
    sensor = PressureDepthSensor(noise, 4)
    readings = [sensor.measure(5.0) for _ in range(5000)]
    pressures = np.array([p for p, _ in readings])
    assert np.all(np.abs(pressures / 2.0 - np.round(pressures / 2.0)) < 1e-9)
    assert pressures.std() == pytest.approx(20.0, rel=0.06)
    depths = np.array([d for _, d in readings])
    assert depths.mean() == pytest.approx(5.0, abs=4 * 0.002 / math.sqrt(5000) + 1e-4)
    assert len(set(pressures[:100].tolist())) > 10


def test_noise_from_mapping_names_bad_keys():
    assert SensorNoise.from_mapping({"preset": "typical", "mag_noise_gauss": 0.0}) == (
        sensors.replace(TYPICAL, mag_noise_gauss=0.0)
    )
    with pytest.raises(ValueError, match=r"\[sensors\]: unknown key\(s\) \['gyro_noise'\]"):
        SensorNoise.from_mapping({"gyro_noise": 1.0}, "[sensors]")
    with pytest.raises(ValueError, match="gyro_bias_walk = -1.0"):
        SensorNoise(gyro_bias_walk=-1.0)
