"""Inertial instrument models: IMU, magnetometer, water-pressure depth sensor.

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
        self.rng = np.random.default_rng(seed_or_rng)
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
    density_kg_m3, gravity_m_s2 : float
        Water density [kg/m^3] and gravity [m/s^2]: the model's (``rho_kg_m3``,
        ``<option gravity>``).
    atmosphere_pa : float
        Pressure at the surface [Pa].
    """

    def __init__(
        self,
        noise: SensorNoise = OFF,
        rng=0,
        *,
        density_kg_m3: float,
        gravity_m_s2: float,
        atmosphere_pa: float = ATMOSPHERE_PA,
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
    density_kg_m3, gravity_m_s2 : float
        The depth sensor's water density and gravity: the model's
        (:meth:`~auvsim.physics.vehicle.VehicleParams.water`).
    """

    def __init__(self, noise: SensorNoise, field_ned_gauss, seed: int = 0, *,
                 density_kg_m3: float, gravity_m_s2: float):  # fmt: skip
        self.noise = noise
        self.water = {"density_kg_m3": float(density_kg_m3), "gravity_m_s2": float(gravity_m_s2)}
        self.seed = int(seed)
        self.field_ned_gauss = np.asarray(field_ned_gauss, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Restart every noise stream from the seed (new turn-on biases, same as a new suite)."""
        imu, mag, depth = np.random.SeedSequence(self.seed).spawn(3)  # each its own stream
        self.imu = ImuModel(self.noise, imu)
        self.magnetometer = MagnetometerModel(self.field_ned_gauss, self.noise, mag)
        self.depth = PressureDepthSensor(self.noise, depth, **self.water)

    def sample(self, row, accel_m_s2, dt_s: float) -> SensorSample:
        """Read every sensor at a state row (``roll_rad`` ... ``r_rad_s``, ``down_m``)."""
        gyro = (row["p_rad_s"], row["q_rad_s"], row["r_rad_s"])
        gyro_m, accel_m = self.imu.measure(gyro, accel_m_s2, dt_s)
        pressure, depth = self.depth.measure(float(row["down_m"]))
        mag = self.magnetometer.measure(ned_to_body=attitude_matrix(row, transposed=True))
        return SensorSample(gyro_m, accel_m, mag, pressure, depth)
