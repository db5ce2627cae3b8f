"""Sensor models of the autopilot bridges (auvsim.physics.inertial_sensors): statistics against
their definitions, the WMM against NOAA's published test value."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from auvsim.physics import inertial_sensors
from auvsim.physics.inertial_sensors import (
    OFF,
    TYPICAL,
    ImuModel,
    MagnetometerModel,
    PressureDepthSensor,
    SensorNoise,
    SensorSuite,
)

#: The model's water: model/infante.xml rho_kg_m3 and <option gravity>.
WATER = {"density_kg_m3": 1025.0, "gravity_m_s2": 9.81}

DT = 0.004  # 250 Hz, PX4's IMU rate


def test_off_is_the_truth():
    imu = ImuModel(OFF, 1)
    gyro, accel = imu.measure([0.1, -0.2, 0.3], [0.0, 0.5, -9.81], DT)
    assert gyro.tolist() == [0.1, -0.2, 0.3] and accel.tolist() == [0.0, 0.5, -9.81]
    sensor = PressureDepthSensor(OFF, **WATER)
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
    field = inertial_sensors.field_from_angles_gauss(-1.3, 52.6, 0.44)
    a = [SensorSuite(TYPICAL, field, 5, **WATER).sample(row, [0, 0, -9.81], DT) for _ in range(2)]
    assert a[0].gyro_rad_s.tolist() == a[1].gyro_rad_s.tolist()
    assert a[0].mag_gauss.tolist() == a[1].mag_gauss.tolist()
    assert a[0].pressure_pa == a[1].pressure_pa
    b = SensorSuite(TYPICAL, field, 6, **WATER).sample(row, [0, 0, -9.81], DT)
    assert b.gyro_rad_s.tolist() != a[0].gyro_rad_s.tolist()


def test_wmm_matches_noaa_published_test_value():
    # NOAA NCEI WMM2025 test values (WMM2025_TestValues.txt in WMM2025COF.zip): 2025.0,
    # 65 km, 43 N 93 E: X 24299.852822 nT, Y 210.517066, Z 50037.923998, D 0.50, I 64.10.
    field = inertial_sensors.wmm_field_ned_gauss(43.0, 93.0, 65_000.0, 2025.0)
    assert field * 1e5 == pytest.approx([24299.852822, 210.517066, 50037.923998], abs=0.5)
    assert inertial_sensors.declination_deg(field) == pytest.approx(0.50, abs=0.005)
    assert inertial_sensors.inclination_deg(field) == pytest.approx(64.10, abs=0.005)
    with pytest.raises(ValueError, match="valid 2025.0 to 2030.0"):
        inertial_sensors.wmm_field_ned_gauss(0, 0, 0, 2031.0)


def test_field_from_angles_round_trips():
    field = inertial_sensors.field_from_angles_gauss(-1.3, 52.6, 0.44)
    assert inertial_sensors.declination_deg(field) == pytest.approx(-1.3)
    assert inertial_sensors.inclination_deg(field) == pytest.approx(52.6)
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
    sensor = PressureDepthSensor(noise, 4, **WATER)
    readings = [sensor.measure(5.0) for _ in range(5000)]
    pressures = np.array([p for p, _ in readings])
    assert np.all(np.abs(pressures / 2.0 - np.round(pressures / 2.0)) < 1e-9)
    assert pressures.std() == pytest.approx(20.0, rel=0.06)
    depths = np.array([d for _, d in readings])
    assert depths.mean() == pytest.approx(5.0, abs=4 * 0.002 / math.sqrt(5000) + 1e-4)
    assert len(set(pressures[:100].tolist())) > 10


def test_noise_from_mapping_names_bad_keys():
    assert SensorNoise.from_mapping({"preset": "typical", "mag_noise_gauss": 0.0}) == (
        inertial_sensors.replace(TYPICAL, mag_noise_gauss=0.0)
    )
    with pytest.raises(ValueError, match=r"\[sensors\]: unknown key\(s\) \['gyro_noise'\]"):
        SensorNoise.from_mapping({"gyro_noise": 1.0}, "[sensors]")
    with pytest.raises(ValueError, match="gyro_bias_walk = -1.0"):
        SensorNoise(gyro_bias_walk=-1.0)


# ============================================================================ every channel
# Issue 16 item 8: every channel of the suite the PX4 bridge reads, against the noise model's
# own definitions written out here (not the model's code). The discrete IMU model of Kalibr's
# "IMU Noise Model" wiki page (github.com/ethz-asl/kalibr/wiki/IMU-Noise-Model), as in
# Gazebo's IMU plugin: a sample k of period dt reads y_k = x + b_k + n_k with white noise
# n_k ~ N(0, N^2 / dt) (N the noise density), a turn-on bias b_0 ~ N(0, sigma_b^2) and a
# bias random walk b_{k+1} = b_k + N(0, K^2 dt). Then, across seeds, the error e_k = y_k - x
# has the covariance Cov(e_i, e_j) = sigma_b^2 + min(i, j) K^2 dt + [i == j] N^2 / dt.
SUITE_DT = 0.01
SUITE_STEPS = 30
SUITE_SEEDS = 800
#: Each of the three IMU terms is 1e-4 (rad/s)^2 for the gyro (x 100 for the accel, in
#: (m/s^2)^2) at the last step: sigma_b^2 = N^2 / dt = 30 K^2 dt, so none hides another.
SUITE_NOISE = SensorNoise(
    gyro_noise_density=1e-3,
    gyro_bias_sigma=1e-2,
    gyro_bias_walk=math.sqrt(1e-4 / (SUITE_STEPS * SUITE_DT)),
    accel_noise_density=1e-2,
    accel_bias_sigma=1e-1,
    accel_bias_walk=math.sqrt(1e-2 / (SUITE_STEPS * SUITE_DT)),
    mag_noise_gauss=5e-3,
    pressure_noise_pa=20.0,
    pressure_resolution_pa=20.0,
)
SUITE_ROW = dict(
    roll_rad=0.2, pitch_rad=-0.1, yaw_rad=2.0, p_rad_s=0.05, q_rad_s=-0.02, r_rad_s=0.1,
    down_m=12.0,
)  # fmt: skip
SUITE_ACCEL = np.array([0.3, -0.1, -9.7])
SUITE_FIELD = np.array([0.27, -0.01, 0.34])


@pytest.fixture(scope="module")
def suite_errors():
    return every_channel_error()


def every_channel_error() -> dict:
    """Errors of every channel, shape (seeds, steps, ...), from one suite per seed."""
    from tests.oracles import fossen_rotation

    r = SUITE_ROW
    gyro_true = np.array([r["p_rad_s"], r["q_rad_s"], r["r_rad_s"]])
    mag_true = fossen_rotation(r["roll_rad"], r["pitch_rad"], r["yaw_rad"]).T @ SUITE_FIELD
    pressure_true = 101325.0 + 1025.0 * 9.81 * r["down_m"]  # p_atm + rho g z
    out = {name: [] for name in ("gyro", "accel", "mag", "pressure", "depth")}
    for seed in range(SUITE_SEEDS):
        suite = SensorSuite(SUITE_NOISE, SUITE_FIELD, seed, **WATER)
        samples = [suite.sample(SUITE_ROW, SUITE_ACCEL, SUITE_DT) for _ in range(SUITE_STEPS)]
        out["gyro"].append([s.gyro_rad_s - gyro_true for s in samples])
        out["accel"].append([s.accel_m_s2 - SUITE_ACCEL for s in samples])
        out["mag"].append([s.mag_gauss - mag_true for s in samples])
        out["pressure"].append([s.pressure_pa - pressure_true for s in samples])
        out["depth"].append([s.depth_m - r["down_m"] for s in samples])
    return {name: np.array(values) for name, values in out.items()}


def _imu_terms(errors):
    """(sigma_b^2, K^2 dt, N^2 / dt) fitted to the ensemble covariance of ``errors``
    (seeds, steps, 3): off the diagonal Cov(e_i, e_j) = sigma_b^2 + i K^2 dt (i < j), on it
    that plus N^2 / dt; pooled over the three axes."""
    steps = errors.shape[1]
    cov = np.mean([np.cov(errors[:, :, axis], rowvar=False) for axis in range(3)], axis=0)
    i, j = np.triu_indices(steps, k=1)
    slope, intercept = np.polyfit(i, cov[i, j], 1)
    k = np.arange(steps)
    white = np.mean(np.diag(cov) - (intercept + slope * k))
    return intercept, slope, white


@pytest.mark.parametrize(
    "channel, density, bias_sigma, walk",
    [
        ("gyro", "gyro_noise_density", "gyro_bias_sigma", "gyro_bias_walk"),
        ("accel", "accel_noise_density", "accel_bias_sigma", "accel_bias_walk"),
    ],
)
def test_each_imu_channel_has_its_bias_walk_and_white_noise(
    suite_errors, channel, density, bias_sigma, walk
):
    errors = suite_errors[channel]
    bias_var, walk_var_per_step, white_var = _imu_terms(errors)
    n = SUITE_NOISE
    # bounds of 5 standard errors of these fits at 800 seeds x 30 steps x 3 axes: 2.6 %,
    # 5.8 % and 0.9 %, measured on 40 ensembles drawn straight from the definition above
    assert bias_var == pytest.approx(getattr(n, bias_sigma) ** 2, rel=0.13)
    assert walk_var_per_step == pytest.approx(getattr(n, walk) ** 2 * SUITE_DT, rel=0.3)
    assert white_var == pytest.approx(getattr(n, density) ** 2 / SUITE_DT, rel=0.05)
    assert abs(errors.mean()) < 5 * getattr(n, bias_sigma) / math.sqrt(errors.shape[0] * 3)


def test_the_magnetometer_channel_is_white_noise_of_its_sigma(suite_errors):
    errors = suite_errors["mag"].reshape(-1, 3)  # no bias, no memory: every sample alike
    sigma = SUITE_NOISE.mag_noise_gauss
    # 24000 samples an axis: the std has a standard error of 1 / sqrt(2 n) = 0.46 %
    assert errors.std(axis=0) == pytest.approx([sigma] * 3, rel=0.025)
    assert abs(errors.mean(axis=0)).max() < 5 * sigma / math.sqrt(len(errors))
    later, earlier = suite_errors["mag"][:, 1:].ravel(), suite_errors["mag"][:, :-1].ravel()
    assert abs(np.corrcoef(later, earlier)[0, 1]) < 5 / math.sqrt(later.size)  # no memory


def test_the_pressure_channel_is_white_noise_plus_its_quantisation(suite_errors):
    # Sheppard: rounding to a step q adds q^2 / 12 of variance when the noise spans steps
    # (here sigma = q = 20 Pa: 433 Pa^2, 8 % above the noise alone; 24000 samples give the
    # variance a standard error of sqrt(2 / n) = 0.9 %, the bounds are 5 of them)
    errors = suite_errors["pressure"].ravel()
    n = SUITE_NOISE
    expected_var = n.pressure_noise_pa**2 + n.pressure_resolution_pa**2 / 12.0
    assert errors.var() == pytest.approx(expected_var, rel=0.045)
    assert errors.var() > 1.03 * n.pressure_noise_pa**2
    assert abs(errors.mean()) < 5 * math.sqrt(expected_var / errors.size)
    # the depth channel is the same reading through p = p_atm + rho g z
    depth = suite_errors["depth"].ravel()
    assert depth == pytest.approx(errors / (1025.0 * 9.81), abs=1e-9)


def test_the_suite_streams_are_independent(suite_errors):
    # one seed, three spawned streams: the gyro, magnetometer and pressure errors of a
    # sample are uncorrelated across seeds
    gyro = suite_errors["gyro"][:, 0, 0]
    mag = suite_errors["mag"][:, 0, 0]
    pressure = suite_errors["pressure"][:, 0]
    bound = 5 / math.sqrt(SUITE_SEEDS)
    assert abs(np.corrcoef(gyro, mag)[0, 1]) < bound
    assert abs(np.corrcoef(gyro, pressure)[0, 1]) < bound
    assert abs(np.corrcoef(mag, pressure)[0, 1]) < bound
