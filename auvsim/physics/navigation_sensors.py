"""Navigation instrument models: Doppler velocity log (DVL) and acoustic position fixes (USBL).

The instruments a real AUV navigates on below the surface (issue 17), beside the surface GPS
of the bridges; models on the physics side (docs/design.md §1), the bridges of
:mod:`telemetry.autopilots` only encode their readings (a :class:`NavigationSuite` is the
``navigation`` of :class:`telemetry.autopilots.px4_hil.HilBridge`). Parameters from the
makers' datasheets, cited per value; where a datasheet is silent the value is marked as an
assumption. Frames (docs/design.md §2): world NED, body FRD.

- **DVL** (:class:`DvlModel`): bottom-track velocity in the body frame, gated by the
  altitude above the world's seafloor
  (:meth:`auvsim.physics.simulator.Simulator.altitude_m`) and the speed, with noise and
  dropouts.
- **USBL** (:class:`UsblModel`): position fixes every interval, delivered after the
  acoustic travel time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np


def _check_spec(spec) -> None:
    """Every field of an instrument spec finite and >= 0, and its dropout probability < 1."""
    owner = type(spec).__name__
    for f in fields(spec):
        value = getattr(spec, f.name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{owner}.{f.name} = {value!r}: expected a finite value >= 0")
    if spec.dropout_probability >= 1.0:
        raise ValueError(f"{owner}.dropout_probability = {spec.dropout_probability}: < 1")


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
        _check_spec(self)
        if not (self.min_altitude_m < self.max_altitude_m and self.rate_hz > 0):
            raise ValueError(
                f"DvlSpec: expected min_altitude_m < max_altitude_m and rate_hz > 0, got "
                f"{self.min_altitude_m}, {self.max_altitude_m}, {self.rate_hz}"
            )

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
        self.rng = np.random.default_rng(rng)
        self.reset()

    def reset(self) -> None:
        self._next_s: float | None = None

    def measure(self, t_s: float, velocity_body_m_s, altitude: float) -> DvlReading:
        """One sample now: ``velocity_body_m_s`` the true velocity over ground, body FRD
        [m/s]; ``altitude`` above the seafloor [m] (``inf``: no seafloor in range)."""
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
        _check_spec(self)
        if not (self.interval_s > 0 and self.sound_speed_m_s > 0 and self.max_range_m > 0):
            raise ValueError("UsblSpec: expected interval_s, sound_speed_m_s, max_range_m > 0")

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
        self.rng = np.random.default_rng(rng)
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

    The DVL's bottom lock sees the row's ``altitude_m``, the hull's height above the world's
    seafloor (:meth:`auvsim.physics.simulator.Simulator.altitude_m`; absent, None or NaN:
    no seafloor, so no lock).

    Parameters
    ----------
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
        seed: int = 0,
        *,
        dvl: DvlSpec | None = DVL_A50,
        usbl: UsblSpec | None = USBL_UGPS_G2,
        usbl_transceiver_ned_m=(0.0, 0.0, 0.0),
        gps_max_depth_m: float = 0.3,
    ):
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
        ``u_m_s`` ..., ``altitude_m``; the DVL sees the body velocity over ground)."""
        down = float(row["down_m"])
        reading = None
        if self.dvl is not None:
            velocity = (row["u_m_s"], row["v_m_s"], row["w_m_s"])
            altitude = row.get("altitude_m")
            if altitude is None or altitude != altitude:  # no seafloor (None or NaN)
                altitude = math.inf
            reading = self.dvl.sample(t_s, velocity, altitude)
        fixes = []
        if self.usbl is not None:
            fixes = self.usbl.update(t_s, (row["north_m"], row["east_m"], down))
        return NavigationReadings(reading, fixes, down <= self.gps_max_depth_m)
