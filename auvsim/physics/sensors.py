"""Instrument models: IMU, magnetometer, water-pressure depth sensor.

Models of instruments, on the physics side (docs/design.md §1): the autopilot bridges of
:mod:`telemetry.autopilots` only encode their readings, and the compositions in
:mod:`auvsim.runs` / :mod:`auvsim.cli` hand a model to them (a :class:`SensorSuite` is the
``sensors`` of :class:`telemetry.autopilots.px4_hil.HilBridge`). Pure classes driven by one
seeded ``numpy.random.Generator``: the same seed and the same inputs give the same
samples, bit for bit. Frames (docs/design.md §2): world NED, body FRD.

- **IMU** (:class:`ImuModel`): gyro [rad/s] and accelerometer (specific force) [m/s^2]
  with white noise of a given density, a turn-on bias drawn once per :meth:`reset`, and a
  bias random walk (the usual continuous-time model, e.g. Gazebo's IMU plugin and the
  Kalibr/"Allan" parameters). Per sample of length ``dt``: ``y = x + b + n``, ``n ~
  N(0, (noise_density)^2 / dt)``; ``b <- b + N(0, (random_walk)^2 dt)``.
- **Magnetometer** (:class:`MagnetometerModel`): a constant Earth field in NED rotated
  into the body, plus white noise [gauss]. The field comes from the World Magnetic Model
  2025 at a geodetic point (:func:`wmm_field_ned_gauss`, through ``pygeomag``) or from a
  declination / inclination / strength given by hand (:func:`field_from_angles_gauss`).
  PX4 flags a sensor whose value repeats 100 times as stale, so a noise-free magnetometer
  or barometer fails there: use :data:`TYPICAL` for PX4.
- **Depth** (:class:`PressureDepthSensor`): absolute water pressure ``p_atm + rho g
  depth`` [Pa] plus white noise, rounded to the sensor's resolution, and the depth it
  implies [m].

:data:`OFF` (all zero) is the default of every class and what the paper's experiments use
(they do not go through these models at all).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.spatial.transform import Rotation

from telemetry.attitude import attitude_matrix
from telemetry.mavlink.geodesy import (
    ATMOSPHERE_PA,
    GRAVITY_M_S2,
    SEA_WATER_DENSITY_KG_M3,
    depth_from_pressure_m,
    water_pressure_pa,
)

NANOTESLA_PER_GAUSS = 1e5
#: Decimal year at which the WMM is evaluated by default: fixed, so a run does not depend
#: on the day it is made.
DEFAULT_DECIMAL_YEAR = 2026.0


# ============================================================================ config
@dataclass(frozen=True)
class SensorNoise:
    """Noise parameters of every sensor; all zero means perfect sensors.

    Attributes
    ----------
    gyro_noise_density : float
        Gyro white noise [rad/s/sqrt(Hz)].
    gyro_bias_sigma : float
        Standard deviation of the gyro turn-on bias [rad/s] (each axis).
    gyro_bias_walk : float
        Gyro bias random walk [rad/s^2/sqrt(Hz)].
    accel_noise_density, accel_bias_sigma, accel_bias_walk : float
        The same for the accelerometer [m/s^2/sqrt(Hz)], [m/s^2], [m/s^3/sqrt(Hz)].
    mag_noise_gauss : float
        Magnetometer white noise, standard deviation per sample [gauss].
    pressure_noise_pa : float
        Pressure sensor white noise, standard deviation per sample [Pa].
    pressure_resolution_pa : float
        Pressure quantisation step [Pa] (0: none).
    """

    gyro_noise_density: float = 0.0
    gyro_bias_sigma: float = 0.0
    gyro_bias_walk: float = 0.0
    accel_noise_density: float = 0.0
    accel_bias_sigma: float = 0.0
    accel_bias_walk: float = 0.0
    mag_noise_gauss: float = 0.0
    pressure_noise_pa: float = 0.0
    pressure_resolution_pa: float = 0.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"SensorNoise.{f.name} = {value!r}: expected a finite value >= 0")

    @classmethod
    def from_mapping(cls, values: dict, where: str = "sensor noise") -> SensorNoise:
        """Build from a mapping (e.g. a TOML table), starting from :data:`TYPICAL` if
        ``values["preset"] == "typical"``, else from :data:`OFF`.

        Raises
        ------
        ValueError
            Naming ``where`` and the unknown key or the bad value.
        """
        values = dict(values)
        preset = values.pop("preset", "off")
        if preset not in PRESETS:
            raise ValueError(f"{where}: preset = {preset!r}: expected one of {sorted(PRESETS)}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown}; expected some of {sorted(known)}")
        try:
            return replace(PRESETS[preset], **{k: float(v) for k, v in values.items()})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {exc}") from None


#: Perfect sensors.
OFF = SensorNoise()
#: A MEMS IMU (the Gazebo/PX4 SITL IMU noise: gyro 3.4e-4 rad/s/sqrt(Hz), 3.9e-5
#: rad/s^2/sqrt(Hz) bias walk; accel 4e-3 m/s^2/sqrt(Hz), 0.196 m/s^2 turn-on bias, 6e-3
#: m/s^3/sqrt(Hz) walk) with a gyro turn-on bias of 1e-3 rad/s (Gazebo's 8.7e-3 rad/s left
#: PX4's heading 16 deg RMS off in a 70 s run, see the README), a magnetometer with 2
#: mgauss of noise and a pressure sensor with
#: 20 Pa (2 mm of water) of noise at 2 Pa resolution (the MS5837-30BA's 0.2 mbar at its
#: finest oversampling is 20 Pa; 2 Pa keeps more of the noise visible).
TYPICAL = SensorNoise(
    gyro_noise_density=3.394e-4,
    gyro_bias_sigma=1.0e-3,
    gyro_bias_walk=3.8785e-5,
    accel_noise_density=4.0e-3,
    accel_bias_sigma=0.196,
    accel_bias_walk=6.0e-3,
    mag_noise_gauss=2.0e-3,
    pressure_noise_pa=20.0,
    pressure_resolution_pa=2.0,
)
PRESETS = {"off": OFF, "typical": TYPICAL}


def noise_preset(name: str) -> SensorNoise:
    """:data:`OFF` or :data:`TYPICAL` by name."""
    if name not in PRESETS:
        raise ValueError(f"sensor noise {name!r}: expected one of {sorted(PRESETS)}")
    return PRESETS[name]


# ============================================================================ magnetic field
def field_from_angles_gauss(
    declination_deg: float, inclination_deg: float, strength_gauss: float
) -> np.ndarray:
    """NED field [gauss] of a declination (east of true north), inclination (down) and
    total intensity."""
    d, i = math.radians(declination_deg), math.radians(inclination_deg)
    horizontal = strength_gauss * math.cos(i)
    return np.array(
        [horizontal * math.cos(d), horizontal * math.sin(d), strength_gauss * math.sin(i)]
    )


def wmm_field_ned_gauss(
    lat_deg: float,
    lon_deg: float,
    alt_m: float = 0.0,
    decimal_year: float = DEFAULT_DECIMAL_YEAR,
) -> np.ndarray:
    """Earth's main field in NED [gauss] from the World Magnetic Model 2025 (NOAA/BGS).

    Geodetic (WGS84) latitude/longitude [deg], height above the ellipsoid [m]; the model
    is valid 2025.0 to 2030.0 (``decimal_year`` outside that raises ValueError).
    """
    if not 2025.0 <= decimal_year < 2030.0:
        raise ValueError(f"decimal_year = {decimal_year!r}: WMM2025 is valid 2025.0 to 2030.0")
    result = _wmm().calculate(
        glat=float(lat_deg), glon=float(lon_deg), alt=float(alt_m) / 1000.0, time=decimal_year
    )
    return np.array([result.x, result.y, result.z]) / NANOTESLA_PER_GAUSS


_WMM_CACHE: list = []


def _wmm():
    if not _WMM_CACHE:
        from pygeomag import GeoMag  # pure-Python WMM; imported only where it is needed

        _WMM_CACHE.append(GeoMag(coefficients_file="wmm/WMM_2025.COF"))
    return _WMM_CACHE[0]


def declination_deg(field_ned) -> float:
    """Declination [deg, east of true north] of a NED field vector."""
    return math.degrees(math.atan2(field_ned[1], field_ned[0]))


def inclination_deg(field_ned) -> float:
    """Inclination [deg, positive down] of a NED field vector."""
    return math.degrees(math.atan2(field_ned[2], math.hypot(field_ned[0], field_ned[1])))


# ============================================================================ models
def _generator(seed_or_rng) -> np.random.Generator:
    if isinstance(seed_or_rng, np.random.Generator):
        return seed_or_rng
    return np.random.default_rng(seed_or_rng)


#: Standard normal deviates a :class:`NormalStream` draws ahead at once.
NORMAL_BLOCK = 1024


class NormalStream:
    """The standard normal deviates of one generator, handed out in order.

    ``take(n)`` gives the values ``rng.normal(0.0, 1.0, n)`` would give at this point of the
    stream: numpy's ``Generator.normal`` draws each value in turn from the bit generator, so
    one draw of ``N`` values is the concatenation of successive smaller draws. A stream
    built from a seed owns its generator and draws :data:`NORMAL_BLOCK` values ahead (one
    numpy call per block instead of one per sample); one built on a generator handed in
    draws exactly what is asked for when it is asked (another user of that generator sees
    it where it would be without the stream).

    Parameters
    ----------
    seed_or_rng : int, numpy.random.SeedSequence or numpy.random.Generator
    """

    def __init__(self, seed_or_rng):
        self.owned = not isinstance(seed_or_rng, np.random.Generator)
        self.rng = _generator(seed_or_rng)
        self._values: list[float] = []
        self._next = 0

    def take(self, n: int) -> list[float]:
        """The next ``n`` deviates, as Python floats."""
        if not self.owned:
            return self.rng.normal(0.0, 1.0, n).tolist()
        start, end = self._next, self._next + n
        if end > len(self._values):
            rest = self._values[start:]
            self._values = rest + self.rng.normal(0.0, 1.0, max(NORMAL_BLOCK, n)).tolist()
            start, end = 0, n
        self._next = end
        return self._values[start:end]


def _check_dt(dt_s: float) -> float:
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s = {dt_s!r}: expected the sample interval, a finite value > 0 s")
    return float(dt_s)


def _values3(vector) -> list:
    """The three components of a 3-vector (an array's as Python floats)."""
    return vector.tolist() if isinstance(vector, np.ndarray) else list(vector)


class ImuModel:
    """Gyro and accelerometer with white noise, turn-on bias and bias random walk.

    Parameters
    ----------
    noise : SensorNoise
    rng : int, numpy.random.SeedSequence or numpy.random.Generator
        Seed or generator (:class:`NormalStream`: a seed's stream is drawn ahead in blocks,
        with the same values).

    Attributes
    ----------
    gyro_bias_rad_s, accel_bias_m_s2 : ndarray, shape (3,)
        Current biases (body FRD).
    """

    def __init__(self, noise: SensorNoise = OFF, rng=0):
        self.noise = noise
        self.normals = NormalStream(rng)
        self.reset()

    @property
    def gyro_bias_rad_s(self) -> np.ndarray:
        return np.array(self._gyro_bias)

    @property
    def accel_bias_m_s2(self) -> np.ndarray:
        return np.array(self._accel_bias)

    def reset(self) -> None:
        """Draw new turn-on biases."""
        n = self.noise
        draws = self.normals.take(6)
        self._gyro_bias = [d * n.gyro_bias_sigma for d in draws[:3]]
        self._accel_bias = [d * n.accel_bias_sigma for d in draws[3:]]

    def measure(self, gyro_rad_s, accel_m_s2, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """One sample of true angular rate [rad/s] and specific force [m/s^2] (body FRD)
        over ``dt_s`` [s]; the biases then walk by one step."""
        dt = _check_dt(dt_s)
        n = self.noise
        # 12 deviates: the white noise (6), then the bias walk's steps (6). Element by
        # element in Python floats: the same IEEE operations as numpy's on 3-vectors
        # ((x + b) + w k), a tenth of the cost.
        d = self.normals.take(12)
        root = math.sqrt(dt)
        kg, ka = n.gyro_noise_density / root, n.accel_noise_density / root
        wg, wa = n.gyro_bias_walk, n.accel_bias_walk
        gb, ab = self._gyro_bias, self._accel_bias
        g0, g1, g2 = _values3(gyro_rad_s)
        a0, a1, a2 = _values3(accel_m_s2)
        gyro = np.array([g0 + gb[0] + d[0] * kg, g1 + gb[1] + d[1] * kg, g2 + gb[2] + d[2] * kg])
        accel = np.array([a0 + ab[0] + d[3] * ka, a1 + ab[1] + d[4] * ka, a2 + ab[2] + d[5] * ka])
        self._gyro_bias = [
            gb[0] + d[6] * root * wg, gb[1] + d[7] * root * wg, gb[2] + d[8] * root * wg,
        ]  # fmt: skip
        self._accel_bias = [
            ab[0] + d[9] * root * wa, ab[1] + d[10] * root * wa, ab[2] + d[11] * root * wa,
        ]  # fmt: skip
        return gyro, accel


class MagnetometerModel:
    """A constant NED field seen in the body, plus white noise [gauss].

    ``rng``: a seed, seed sequence or generator (:class:`NormalStream`).
    """

    def __init__(self, field_ned_gauss, noise: SensorNoise = OFF, rng=0):
        field = np.asarray(field_ned_gauss, dtype=float)
        if field.shape != (3,) or not np.all(np.isfinite(field)):
            raise ValueError(f"field_ned_gauss = {field_ned_gauss!r}: expected 3 finite values")
        self.field_ned_gauss = field
        self.noise = noise
        self.normals = NormalStream(rng)

    def measure(
        self, attitude: Rotation | None = None, ned_to_body: np.ndarray | None = None
    ) -> np.ndarray:
        """Field in body FRD [gauss] at an attitude (body -> NED rotation), or given the
        C-contiguous matrix NED -> body (``telemetry.attitude.attitude_matrix(row, True)``)."""
        if ned_to_body is None:
            ned_to_body = attitude.as_matrix().T.copy()
        body = (ned_to_body @ self.field_ned_gauss).tolist()  # attitude.inv().apply()'s bits
        k = self.noise.mag_noise_gauss
        d = self.normals.take(3)
        return np.array([body[0] + d[0] * k, body[1] + d[1] * k, body[2] + d[2] * k])


class PressureDepthSensor:
    """Absolute water pressure at a depth, with white noise and quantisation.

    Parameters
    ----------
    noise : SensorNoise
        ``pressure_noise_pa``, ``pressure_resolution_pa``.
    rng : int, numpy.random.SeedSequence or numpy.random.Generator
        :class:`NormalStream`.
    density_kg_m3, atmosphere_pa, gravity_m_s2 : float
        Water density, pressure at the surface, gravity.
    """

    def __init__(
        self,
        noise: SensorNoise = OFF,
        rng=0,
        *,
        density_kg_m3: float = SEA_WATER_DENSITY_KG_M3,
        atmosphere_pa: float = ATMOSPHERE_PA,
        gravity_m_s2: float = GRAVITY_M_S2,
    ):
        self.noise = noise
        self.normals = NormalStream(rng)
        self.density_kg_m3 = float(density_kg_m3)
        self.atmosphere_pa = float(atmosphere_pa)
        self.gravity_m_s2 = float(gravity_m_s2)

    def pressure_pa(self, depth_m: float) -> float:
        """Noise-free absolute pressure [Pa] at ``depth_m`` (above the surface: the air's)."""
        return water_pressure_pa(
            max(0.0, depth_m), self.density_kg_m3, self.gravity_m_s2, self.atmosphere_pa
        )

    def depth_from_pressure_m(self, pressure_pa: float) -> float:
        """Depth [m] a pressure reading implies."""
        return depth_from_pressure_m(
            pressure_pa, self.density_kg_m3, self.gravity_m_s2, self.atmosphere_pa
        )

    def measure(self, depth_m: float) -> tuple[float, float]:
        """(pressure [Pa], depth [m]) read at a true depth."""
        (d,) = self.normals.take(1)
        p = self.pressure_pa(depth_m) + d * self.noise.pressure_noise_pa
        step = self.noise.pressure_resolution_pa
        if step > 0:
            p = round(p / step) * step
        return p, self.depth_from_pressure_m(p)


@dataclass
class SensorSample:
    """One reading of every sensor (body FRD; SI units, field in gauss)."""

    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    mag_gauss: np.ndarray
    pressure_pa: float
    depth_m: float


class SensorSuite:
    """IMU + magnetometer + depth sensor from one seed (independent streams per sensor).

    Parameters
    ----------
    noise : SensorNoise
    field_ned_gauss : array_like, shape (3,)
        Earth field [gauss], e.g. :func:`wmm_field_ned_gauss` at the origin.
    seed : int
    """

    def __init__(self, noise: SensorNoise, field_ned_gauss, seed: int = 0):
        self.noise = noise
        self.seed = int(seed)
        self.field_ned_gauss = np.asarray(field_ned_gauss, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Restart every noise stream from the seed (new turn-on biases, same as a new suite)."""
        imu, mag, depth = np.random.SeedSequence(self.seed).spawn(3)  # each its own stream
        self.imu = ImuModel(self.noise, imu)
        self.magnetometer = MagnetometerModel(self.field_ned_gauss, self.noise, mag)
        self.depth = PressureDepthSensor(self.noise, depth)

    def sample(self, row, accel_m_s2, dt_s: float) -> SensorSample:
        """Read every sensor at a state row (``roll_rad`` ... ``r_rad_s``, ``down_m``)."""
        gyro = (row["p_rad_s"], row["q_rad_s"], row["r_rad_s"])
        gyro_m, accel_m = self.imu.measure(gyro, accel_m_s2, dt_s)
        pressure, depth = self.depth.measure(float(row["down_m"]))
        mag = self.magnetometer.measure(ned_to_body=attitude_matrix(row, transposed=True))
        return SensorSample(gyro_m, accel_m, mag, pressure, depth)


# ============================================================================ navigation
# The instruments a real AUV navigates on below the surface (issue 17): a Doppler velocity
# log (bottom-track velocity over the seafloor) and acoustic position fixes (USBL), beside
# the surface GPS of the bridges. Parameters from the makers' datasheets, cited per value;
# where a datasheet is silent the value is marked as an assumption.
def altitude_m(down_m: float, seafloor_depth_m: float) -> float:
    """Height of the vehicle above the seafloor [m] (negative: below it).

    A flat seafloor at ``seafloor_depth_m`` [m, NED down] for now (the scenario key
    ``seafloor_depth_m``); the one place to swap for the ocean's bathymetry
    (``altitude_m`` of the seafloor model) when it lands.
    """
    return float(seafloor_depth_m) - float(down_m)


def _check_spec(owner: str, **values) -> None:
    for name, value in values.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{owner}.{name} = {value!r}: expected a finite value >= 0")


@dataclass(frozen=True)
class DvlSpec:
    """A Doppler velocity log's bottom-track performance.

    Attributes
    ----------
    min_altitude_m, max_altitude_m : float
        Bottom lock only between these heights above the seafloor [m].
    max_speed_m_s : float
        No lock above this speed over ground [m/s].
    rate_hz : float
        Velocity update rate [Hz].
    noise_fraction : float
        Standard deviation of each velocity component as a fraction of the speed [-].
    noise_floor_m_s : float
        Standard deviation added in quadrature at any speed [m/s].
    dropout_probability : float
        Chance that a sample inside the altitude range has no bottom lock [-].
    """

    min_altitude_m: float
    max_altitude_m: float
    max_speed_m_s: float
    rate_hz: float
    noise_fraction: float
    noise_floor_m_s: float
    dropout_probability: float

    def __post_init__(self):
        _check_spec(type(self).__name__, **{f.name: getattr(self, f.name) for f in fields(self)})
        if not (self.min_altitude_m < self.max_altitude_m and self.rate_hz > 0):
            raise ValueError(
                f"DvlSpec: expected min_altitude_m < max_altitude_m and rate_hz > 0, got "
                f"{self.min_altitude_m}, {self.max_altitude_m}, {self.rate_hz}"
            )
        if self.dropout_probability >= 1.0:
            raise ValueError(f"DvlSpec.dropout_probability = {self.dropout_probability}: < 1")

    def sigma_m_s(self, speed_m_s: float) -> float:
        """Standard deviation of one velocity component at a speed [m/s]."""
        return math.hypot(self.noise_fraction * speed_m_s, self.noise_floor_m_s)


#: Water Linked DVL A50 (the DVL of the BlueOS/ArduSub integration). Datasheet
#: (waterlinked.com, "DVL A50 datasheet", 2023): altitude 0.05-50 m, velocity update rate
#: 2-15 Hz (altitude dependent; 8 Hz taken: PX4's EKF2 starts external-vision fusion only
#: on samples less than 200 ms apart, EV_MAX_INTERVAL in its ev_control.cpp, so 5 Hz never
#: starts it), long-term accuracy +-1.01 %, maximum velocity
#: 3 m/s, resolution 0.1 mm/s. Assumptions (the datasheet is silent): the 1.01 % is taken as
#: the 1-sigma noise per component, a 1 mm/s floor (ten times the resolution) and 2 % of
#: samples without bottom lock inside the range.
DVL_A50 = DvlSpec(
    min_altitude_m=0.05,
    max_altitude_m=50.0,
    max_speed_m_s=3.0,
    rate_hz=8.0,
    noise_fraction=0.0101,
    noise_floor_m_s=1.0e-3,
    dropout_probability=0.02,
)


@dataclass(frozen=True)
class DvlReading:
    """One DVL sample: body-frame (FRD) velocity over the seafloor [m/s] when ``valid``
    (NaN otherwise), the altitude it saw [m], the 1-sigma noise per component [m/s], and
    the sim time of validity [s]."""

    t_s: float
    valid: bool
    velocity_body_m_s: np.ndarray
    altitude_m: float
    sigma_m_s: float


class DvlModel:
    """Bottom-track velocity in the body frame, gated by altitude and speed, with noise
    ``N(0, (fraction * speed)^2 + floor^2)`` per component and random dropouts, sampled at
    ``spec.rate_hz`` (:meth:`sample` returns None between samples).

    Parameters
    ----------
    spec : DvlSpec
    rng : int or numpy.random.Generator
    """

    def __init__(self, spec: DvlSpec = DVL_A50, rng=0):
        self.spec = spec
        self.rng = _generator(rng)
        self.reset()

    def reset(self) -> None:
        self._next_s: float | None = None

    def measure(self, t_s: float, velocity_body_m_s, altitude: float) -> DvlReading:
        """One sample now: ``velocity_body_m_s`` the true velocity over ground, body FRD
        [m/s]; ``altitude`` above the seafloor [m] (:func:`altitude_m`)."""
        s = self.spec
        v = np.asarray(velocity_body_m_s, dtype=float)
        speed = float(np.linalg.norm(v))
        sigma = s.sigma_m_s(speed)
        noise = self.rng.normal(0.0, 1.0, 3) * sigma
        lost = self.rng.random() < s.dropout_probability
        valid = s.min_altitude_m <= altitude <= s.max_altitude_m and speed <= s.max_speed_m_s
        valid = valid and not lost
        velocity = v + noise if valid else np.full(3, math.nan)
        return DvlReading(float(t_s), bool(valid), velocity, float(altitude), sigma)

    def sample(self, t_s: float, velocity_body_m_s, altitude: float) -> DvlReading | None:
        """:meth:`measure` if a sample is due at ``t_s`` [s] (every ``1 / rate_hz``), else
        None."""
        if self._next_s is not None and t_s < self._next_s - 1e-9:
            return None
        period = 1.0 / self.spec.rate_hz
        self._next_s = t_s + period if self._next_s is None else self._next_s + period
        if self._next_s <= t_s:  # a gap in the calls: restart the schedule here
            self._next_s = t_s + period
        return self.measure(t_s, velocity_body_m_s, altitude)


@dataclass(frozen=True)
class UsblSpec:
    """An ultra-short baseline acoustic positioning system (topside transceiver, a
    transponder on the vehicle).

    Attributes
    ----------
    interval_s : float
        Time between fixes [s].
    noise_fraction : float
        1-sigma position error per horizontal axis as a fraction of the slant range [-].
    noise_floor_m : float
        1-sigma error added in quadrature at any range [m].
    max_range_m : float
        No fix beyond this slant range [m].
    sound_speed_m_s : float
        Speed of sound for the acoustic travel time [m/s].
    processing_latency_s : float
        Delay from reception to the fix being available, beyond the travel time [s].
    dropout_probability : float
        Chance that a ping gives no fix [-].
    """

    interval_s: float
    noise_fraction: float
    noise_floor_m: float
    max_range_m: float
    sound_speed_m_s: float
    processing_latency_s: float
    dropout_probability: float

    def __post_init__(self):
        _check_spec(type(self).__name__, **{f.name: getattr(self, f.name) for f in fields(self)})
        if not (self.interval_s > 0 and self.sound_speed_m_s > 0 and self.max_range_m > 0):
            raise ValueError("UsblSpec: expected interval_s, sound_speed_m_s, max_range_m > 0")
        if self.dropout_probability >= 1.0:
            raise ValueError(f"UsblSpec.dropout_probability = {self.dropout_probability}: < 1")

    def sigma_m(self, slant_range_m: float) -> float:
        """1-sigma error per axis at a slant range [m]."""
        return math.hypot(self.noise_fraction * slant_range_m, self.noise_floor_m)

    def latency_s(self, slant_range_m: float) -> float:
        """Age of a fix when it becomes available [s]: two-way travel time plus processing."""
        return 2.0 * slant_range_m / self.sound_speed_m_s + self.processing_latency_s


#: Water Linked Underwater GPS G2 (the acoustic positioning of BlueOS/ArduSub vehicles).
#: Datasheet (waterlinked.com, "Underwater GPS G2 datasheet", 2023): position accuracy 1 % of
#: the range, range up to 300 m, update rate 1-4 Hz (1 Hz taken: the issue's 1-2 s).
#: Assumptions: the 1 % as the 1-sigma per horizontal axis, a 0.1 m floor, 0.2 s of
#: processing, 1500 m/s sound speed (sea water, UNESCO), 5 % of pings without a fix.
USBL_UGPS_G2 = UsblSpec(
    interval_s=1.0,
    noise_fraction=0.01,
    noise_floor_m=0.1,
    max_range_m=300.0,
    sound_speed_m_s=1500.0,
    processing_latency_s=0.2,
    dropout_probability=0.05,
)


@dataclass(frozen=True)
class UsblFix:
    """One acoustic fix: NED position [m] valid at ``t_s`` [s], available from
    ``available_s`` [s], with a 1-sigma error ``sigma_m`` per axis [m] at ``slant_range_m``."""

    t_s: float
    available_s: float
    position_ned_m: np.ndarray
    sigma_m: float
    slant_range_m: float


class UsblModel:
    """Acoustic position fixes every ``spec.interval_s``: the true position plus Gaussian
    noise of ``spec.sigma_m(range)`` per axis, delivered ``spec.latency_s(range)`` later;
    no fix beyond ``max_range_m`` or on a dropout.

    Parameters
    ----------
    spec : UsblSpec
    rng : int or numpy.random.Generator
    transceiver_ned_m : array_like, shape (3,)
        Where the topside transceiver is [m, NED] (default: at the origin, at the surface).
    """

    def __init__(self, spec: UsblSpec = USBL_UGPS_G2, rng=0, transceiver_ned_m=(0.0, 0.0, 0.0)):
        self.spec = spec
        self.rng = _generator(rng)
        self.transceiver_ned_m = np.asarray(transceiver_ned_m, dtype=float)
        self.reset()

    def reset(self) -> None:
        self._next_ping_s: float | None = None
        self._pending: list[UsblFix] = []

    def ping(self, t_s: float, position_ned_m) -> UsblFix | None:
        """The fix of a ping at ``t_s`` [s] (None: out of range or a dropout)."""
        s = self.spec
        p = np.asarray(position_ned_m, dtype=float)
        slant = float(np.linalg.norm(p - self.transceiver_ned_m))
        sigma = s.sigma_m(slant)
        noise = self.rng.normal(0.0, 1.0, 3) * sigma
        if slant > s.max_range_m or self.rng.random() < s.dropout_probability:
            return None
        return UsblFix(float(t_s), float(t_s) + s.latency_s(slant), p + noise, sigma, slant)

    def update(self, t_s: float, position_ned_m) -> list[UsblFix]:
        """Ping when due at ``t_s`` [s] (true position ``position_ned_m`` [m, NED]); return
        the fixes that became available by ``t_s``, oldest first."""
        if self._next_ping_s is None or t_s >= self._next_ping_s - 1e-9:
            self._next_ping_s = (self._next_ping_s or t_s) + self.spec.interval_s
            if self._next_ping_s <= t_s:
                self._next_ping_s = t_s + self.spec.interval_s
            fix = self.ping(t_s, position_ned_m)
            if fix is not None:
                self._pending.append(fix)
        ready = [f for f in self._pending if f.available_s <= t_s + 1e-9]
        self._pending = [f for f in self._pending if f.available_s > t_s + 1e-9]
        return ready


@dataclass(frozen=True)
class NavigationReadings:
    """What the navigation instruments gave at one instant: a DVL sample (None: not due),
    the USBL fixes that became available, and whether the GPS antenna is out of the water."""

    dvl: DvlReading | None
    usbl: list
    gps_surface: bool


class NavigationSuite:
    """DVL + USBL from one seed (independent streams), read from a state row.

    Parameters
    ----------
    seafloor_depth_m : float
        Depth of a flat seafloor [m] (:func:`altitude_m`).
    seed : int
    dvl : DvlSpec or None
        None: no DVL.
    usbl : UsblSpec or None
        None: no USBL.
    usbl_transceiver_ned_m : array_like, shape (3,)
    gps_max_depth_m : float
        The GPS antenna is out of the water at or above this depth [m].
    """

    def __init__(
        self,
        seafloor_depth_m: float,
        seed: int = 0,
        *,
        dvl: DvlSpec | None = DVL_A50,
        usbl: UsblSpec | None = USBL_UGPS_G2,
        usbl_transceiver_ned_m=(0.0, 0.0, 0.0),
        gps_max_depth_m: float = 0.3,
    ):
        if not (math.isfinite(seafloor_depth_m) and seafloor_depth_m > 0):
            raise ValueError(f"seafloor_depth_m = {seafloor_depth_m!r}: expected a depth > 0 m")
        self.seafloor_depth_m = float(seafloor_depth_m)
        self.seed = int(seed)
        self.dvl_spec, self.usbl_spec = dvl, usbl
        self.usbl_transceiver_ned_m = tuple(float(v) for v in usbl_transceiver_ned_m)
        self.gps_max_depth_m = float(gps_max_depth_m)
        self.reset()

    def reset(self) -> None:
        """Restart every stream from the seed."""
        dvl, usbl = np.random.SeedSequence([self.seed, 17]).spawn(2)
        self.dvl = (
            None if self.dvl_spec is None else DvlModel(self.dvl_spec, np.random.default_rng(dvl))
        )
        self.usbl = (
            None
            if self.usbl_spec is None
            else UsblModel(self.usbl_spec, np.random.default_rng(usbl), self.usbl_transceiver_ned_m)
        )

    def sample(self, t_s: float, row) -> NavigationReadings:
        """Read the instruments at sim time ``t_s`` [s] and a state row (``north_m`` ...,
        ``u_m_s`` ...; the DVL sees the body velocity over ground, no current)."""
        down = float(row["down_m"])
        reading = None
        if self.dvl is not None:
            velocity = (row["u_m_s"], row["v_m_s"], row["w_m_s"])
            reading = self.dvl.sample(t_s, velocity, altitude_m(down, self.seafloor_depth_m))
        fixes = []
        if self.usbl is not None:
            fixes = self.usbl.update(t_s, (row["north_m"], row["east_m"], down))
        return NavigationReadings(reading, fixes, down <= self.gps_max_depth_m)
