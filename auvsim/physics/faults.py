"""Vehicle faults: what breaks at sea, as pure models applied by the world (issue 30, item 1).

A scenario's ``[faults]`` table (:mod:`auvsim.scenarios.faults_table`) becomes a
:class:`FaultsConfig`; the world of the run (:class:`auvsim.runs.world.World`) holds its
runtime :class:`Faults` and applies

- the **actuator faults** to every command, whatever its source (onboard laws, PX4, ArduSub,
  the ground-station vehicle), in :meth:`auvsim.runs.core.SteppingCore.step` before the
  command reaches MuJoCo (:meth:`Faults.actuate`):

  - a fin **stuck** at an angle from a time (:class:`StuckFin`; without an angle, where the
    fin is at that time): the servo is driven there and held, whatever is commanded;
  - a fin **rate limit** (:class:`FinRateLimit`): the command moves by at most
    ``rate_rad_s`` per second of simulated time (a slow or damaged servo);
  - a fin's **loss of effectiveness** (:class:`FinEffectiveness`): the fin gives ``factor``
    of its force. The hull's fin forces are linear in the angle (C_Ydr u^2 delta, paper
    eq. 3; model/README.md), so this is the angle ``factor * delta``: the record's
    ``rudder_rad`` is then the effective angle;
  - **thrust loss** (:class:`ThrustLoss`): the propeller gives ``1 - fraction`` of the
    commanded thrust (a fouled or damaged propeller);

- the **sensor faults** inside the instruments' models: the compass (:class:`CompassFault`,
  heading bias steps: the world's measured yaw, hence every source's compass and the
  bridges' magnetometer and attitude), the depth sensor (:class:`DepthDrift`: the world's
  measured depth, the PX4 pressure sensor through :class:`FaultySensorSuite`, the ArduPilot
  JSON position), the DVL (:class:`DvlFault`: bottom lock lost above a shorter range over
  the world's seafloor, and scheduled dropouts) and the USBL
  (:class:`UsblFault`: outliers, extra fix latency, scheduled dropouts), both through
  :class:`FaultyNavigation` around
  :class:`auvsim.physics.navigation_sensors.NavigationSuite`.

Everything random draws from one generator seeded by ``FaultsConfig.seed``; the same seed
gives the same faults, bit for bit. Times are simulated time [s] from the start of the run;
angles in radians (the table takes degrees); frames NED / body FRD (docs/design.md §2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from auvsim.physics.navigation_sensors import (
    DVL_A50,
    USBL_UGPS_G2,
    DvlReading,
    NavigationReadings,
)

#: The fins a fault can name, in command order.
FINS = ("rudder", "stern")

Windows = tuple[tuple[float, float], ...]


def _check(owner: str, name: str, value, low: float = 0.0, high: float = math.inf) -> None:
    if isinstance(value, bool) or not (
        isinstance(value, int | float) and math.isfinite(value) and low <= value <= high
    ):
        raise ValueError(f"{owner}.{name} = {value!r}: expected a finite value in [{low}, {high}]")


def _check_fin(owner: str, fin: str) -> None:
    if fin not in FINS:
        raise ValueError(f"{owner}.fin = {fin!r}: expected one of {FINS}")


def _check_windows(owner: str, windows: Windows) -> None:
    for start, end in windows:
        _check(owner, "dropouts_s start", start)
        if not (math.isfinite(end) and end > start):
            raise ValueError(f"{owner}.dropouts_s: [{start}, {end}]: expected start < end [s]")


def in_windows(t_s: float, windows: Windows) -> bool:
    """True inside any ``[start, end)`` window [s]."""
    return any(start <= t_s < end for start, end in windows)


# ============================================================================ config
@dataclass(frozen=True)
class StuckFin:
    """``fin`` stuck from ``onset_s`` [s] at ``angle_rad`` (None: where it is then)."""

    fin: str
    onset_s: float
    angle_rad: float | None = None

    def __post_init__(self):
        _check_fin("StuckFin", self.fin)
        _check("StuckFin", "onset_s", self.onset_s)
        if self.angle_rad is not None:
            _check("StuckFin", "angle_rad", self.angle_rad, -math.pi / 2, math.pi / 2)


@dataclass(frozen=True)
class FinRateLimit:
    """``fin``'s command moves by at most ``rate_rad_s`` [rad/s] from ``onset_s`` [s]."""

    fin: str
    rate_rad_s: float
    onset_s: float = 0.0

    def __post_init__(self):
        _check_fin("FinRateLimit", self.fin)
        _check("FinRateLimit", "onset_s", self.onset_s)
        if not (math.isfinite(self.rate_rad_s) and self.rate_rad_s > 0):
            raise ValueError(f"FinRateLimit.rate_rad_s = {self.rate_rad_s!r}: expected > 0")


@dataclass(frozen=True)
class FinEffectiveness:
    """``fin`` gives ``factor`` (0..1) of its force from ``onset_s`` [s]."""

    fin: str
    factor: float
    onset_s: float = 0.0

    def __post_init__(self):
        _check_fin("FinEffectiveness", self.fin)
        _check("FinEffectiveness", "factor", self.factor, 0.0, 1.0)
        _check("FinEffectiveness", "onset_s", self.onset_s)


@dataclass(frozen=True)
class ThrustLoss:
    """The propeller loses ``fraction`` (0..1) of the commanded thrust from ``onset_s``."""

    fraction: float
    onset_s: float = 0.0

    def __post_init__(self):
        _check("ThrustLoss", "fraction", self.fraction, 0.0, 1.0)
        _check("ThrustLoss", "onset_s", self.onset_s)


@dataclass(frozen=True)
class DvlFault:
    """No bottom lock above ``max_altitude_m`` [m] over the seafloor (None: the DVL's
    datasheet range, :data:`auvsim.physics.navigation_sensors.DVL_A50`) nor inside
    ``dropouts_s``."""

    max_altitude_m: float | None = None
    dropouts_s: Windows = ()

    def __post_init__(self):
        if self.max_altitude_m is not None:
            _check("DvlFault", "max_altitude_m", self.max_altitude_m)
        _check_windows("DvlFault", self.dropouts_s)


@dataclass(frozen=True)
class UsblFault:
    """Each fix is an outlier with ``outlier_probability``: its horizontal position off
    by ``outlier_m`` [m] in a uniformly random direction; fixes come ``latency_s`` [s]
    later than the transceiver's own latency; pings inside ``dropouts_s`` give none."""

    outlier_probability: float = 0.0
    outlier_m: float = 0.0
    latency_s: float = 0.0
    dropouts_s: Windows = ()

    def __post_init__(self):
        _check("UsblFault", "outlier_probability", self.outlier_probability, 0.0, 1.0)
        _check("UsblFault", "outlier_m", self.outlier_m)
        _check("UsblFault", "latency_s", self.latency_s)
        _check_windows("UsblFault", self.dropouts_s)


@dataclass(frozen=True)
class CompassFault:
    """Heading bias steps: from each ``(time [s], bias [rad])`` on, the compass reads the
    heading plus that bias (a local field: a wreck, a cable, the vehicle's own payload)."""

    steps: tuple[tuple[float, float], ...]

    def __post_init__(self):
        times = [t for t, _ in self.steps]
        if not self.steps or times != sorted(times):
            raise ValueError(f"CompassFault.steps = {self.steps!r}: expected steps in time order")
        for t_s, bias in self.steps:
            _check("CompassFault", "step time", t_s)
            _check("CompassFault", "bias_rad", bias, -math.pi, math.pi)

    def bias_rad(self, t_s: float) -> float:
        """The bias in force at ``t_s`` [rad] (0 before the first step)."""
        bias = 0.0
        for start, value in self.steps:
            if t_s < start:
                break
            bias = value
        return bias


@dataclass(frozen=True)
class DepthDrift:
    """The depth sensor reads ``rate_m_s * (t - onset_s)`` [m] deeper from ``onset_s``
    (a drifting pressure offset; negative: shallower)."""

    rate_m_s: float
    onset_s: float = 0.0

    def __post_init__(self):
        _check("DepthDrift", "rate_m_s", self.rate_m_s, -1.0, 1.0)
        _check("DepthDrift", "onset_s", self.onset_s)

    def offset_m(self, t_s: float) -> float:
        return self.rate_m_s * max(0.0, t_s - self.onset_s)


@dataclass(frozen=True)
class FaultsConfig:
    """A scenario's ``[faults]``: any of the faults above, and the seed of their draws."""

    stuck: tuple[StuckFin, ...] = ()
    rate_limits: tuple[FinRateLimit, ...] = ()
    effectiveness: tuple[FinEffectiveness, ...] = ()
    thrust_loss: ThrustLoss | None = None
    dvl: DvlFault | None = None
    usbl: UsblFault | None = None
    compass: CompassFault | None = None
    depth: DepthDrift | None = None
    seed: int = 0

    @property
    def actuators(self) -> bool:
        """Some fault acts on the commands."""
        return bool(self.stuck or self.rate_limits or self.effectiveness or self.thrust_loss)

    def describe(self) -> dict:
        """Plain data for the record's metadata (angles and rates in the config's radians)."""

        def plain(value):
            if isinstance(value, tuple):
                return [plain(v) for v in value]
            if hasattr(value, "__dataclass_fields__"):
                return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__}
            return value

        return {k: plain(v) for k, v in plain(self).items() if v not in ((), [], None)}

    def with_changes(self, **changes) -> FaultsConfig:
        return replace(self, **changes)


# ============================================================================ runtime
@dataclass
class _FinState:
    """What one fin's faults need to remember: its last command out [rad] and when [s]
    (rate limit), and the angle it stuck at [rad] (a stuck fin without an angle)."""

    last_rad: float | None = None
    last_t_s: float = 0.0
    stuck_rad: float | None = None


class Faults:
    """The runtime of a :class:`FaultsConfig`: call :meth:`sample` once per control period
    (the world does), :meth:`actuate` on every command (the core does).

    Parameters
    ----------
    config : FaultsConfig

    Attributes
    ----------
    channels : tuple of str
        Record channels of these faults (the core appends :meth:`values` to each row):
        ``rudder_applied_rad``, ``stern_applied_rad``, ``thrust_applied_n`` (what reached
        the actuators) with an actuator fault; ``compass_bias_rad``, ``depth_drift_m``,
        ``dvl_locked`` (1/0: bottom lock of the DVL,
        :data:`~auvsim.physics.navigation_sensors.DVL_A50` with this fault's range and
        dropouts) and ``usbl_fix_age_s`` (since the newest fix of the USBL,
        :data:`~auvsim.physics.navigation_sensors.USBL_UGPS_G2` with the dropouts; inf
        before the first) with those faults.
    """

    def __init__(self, config: FaultsConfig):
        self.config = config
        c = config
        names: list[str] = []
        if c.actuators:
            names += ["rudder_applied_rad", "stern_applied_rad", "thrust_applied_n"]
        names += ["compass_bias_rad"] if c.compass else []
        names += ["depth_drift_m"] if c.depth else []
        names += ["dvl_locked"] if c.dvl else []
        names += ["usbl_fix_age_s"] if c.usbl else []
        self.channels = tuple(names)
        self._by_fin = {
            fin: (
                next((f for f in c.stuck if f.fin == fin), None),
                [f for f in c.rate_limits if f.fin == fin],
                [f for f in c.effectiveness if f.fin == fin],
            )
            for fin in FINS
        }
        self.reset()

    def reset(self, run_seed: int = 0) -> None:
        """Start again (time 0, fins free); the random draws from the config's seed and
        ``run_seed`` (the world's: each run of a campaign draws its own)."""
        self.rng = np.random.default_rng([self.config.seed, int(run_seed), 30])
        self._fins = {fin: _FinState() for fin in FINS}
        self.t_s = 0.0
        #: What the faulty instruments did (FaultyNavigation): the record's metadata.
        self.counts = {}
        self.applied = (math.nan, math.nan, math.nan)
        self.compass_bias_rad = 0.0
        self.depth_drift_m = 0.0
        self.dvl_locked = True
        self._fix_available_s = -math.inf  # when the newest fix came [s]
        self._pending_s: list[float] = []  # fixes of pings made, on their way [s]
        self._next_ping_s = 0.0
        self._last_aid_s = 0.0  # the last time a DVL lock or a USBL fix aided navigation [s]

    # ------------------------------------------------------------------ world clock
    def sample(self, t_s: float, altitude_m: float | None = None, speed_m_s: float = 0.0) -> None:
        """The faults at ``t_s`` [s]: sensor biases and navigation health (``altitude_m``
        above the seafloor [m], None: no seafloor in range; ``speed_m_s`` over ground)."""
        c = self.config
        self.t_s = float(t_s)
        if c.compass is not None:
            self.compass_bias_rad = c.compass.bias_rad(t_s)
        if c.depth is not None:
            self.depth_drift_m = c.depth.offset_m(t_s)
        if c.dvl is not None:
            self.dvl_locked = dvl_bottom_lock(c.dvl, t_s, altitude_m, speed_m_s)
        if c.usbl is not None:
            latency = USBL_UGPS_G2.processing_latency_s + c.usbl.latency_s
            while self._next_ping_s <= t_s + 1e-9:  # the transceiver's ping schedule
                if not in_windows(self._next_ping_s, c.usbl.dropouts_s):
                    self._pending_s.append(self._next_ping_s + latency)
                self._next_ping_s += USBL_UGPS_G2.interval_s
            while self._pending_s and self._pending_s[0] <= t_s + 1e-9:
                self._fix_available_s = self._pending_s.pop(0)
        if c.dvl is not None and self.dvl_locked:
            self._last_aid_s = self.t_s
        if c.usbl is not None:
            self._last_aid_s = max(self._last_aid_s, self._fix_available_s)

    @property
    def navigation_age_s(self) -> float | None:
        """Seconds without aiding [s]: since the DVL last had bottom lock or the USBL last
        gave a fix, of the instruments the faults name (a ``dvl`` or ``usbl`` table says
        the vehicle carries it); None if they name neither (navigation is not modelled)."""
        c = self.config
        if c.dvl is None and c.usbl is None:
            return None
        return self.t_s - self._last_aid_s

    @property
    def usbl_fix_age_s(self) -> float:
        """Seconds since the newest USBL fix came [s] (inf before the first): the USBL of
        :data:`~auvsim.physics.navigation_sensors.USBL_UGPS_G2` pinging every ``interval_s``, its
        fixes ``processing_latency_s`` plus the fault's ``latency_s`` late, none from a ping
        in a dropout (the datasheet's random 5 % and the range limit are the instrument
        model's, :class:`~auvsim.physics.navigation_sensors.UsblModel`)."""
        return self.t_s - self._fix_available_s

    def values(self) -> list[float]:
        """This period's :attr:`channels` values."""
        c, out = self.config, []
        if c.actuators:
            out += self.applied
        if c.compass is not None:
            out.append(self.compass_bias_rad)
        if c.depth is not None:
            out.append(self.depth_drift_m)
        if c.dvl is not None:
            out.append(1.0 if self.dvl_locked else 0.0)
        if c.usbl is not None:
            out.append(self.usbl_fix_age_s)
        return out

    # ------------------------------------------------------------------ actuators
    def actuate(
        self, t_s: float, rudder_rad: float, stern_rad: float, thrust_n: float, fins_rad=(0, 0)
    ) -> tuple[float, float, float]:
        """What reaches the actuators of a command at ``t_s`` [s]; ``fins_rad``: where the
        rudder and stern plane are now [rad] (a stuck fin without an angle stays there)."""
        if not self.config.actuators:
            self.applied = (rudder_rad, stern_rad, thrust_n)
            return self.applied
        rudder = self._fin("rudder", t_s, rudder_rad, fins_rad[0])
        stern = self._fin("stern", t_s, stern_rad, fins_rad[1])
        loss = self.config.thrust_loss
        if loss is not None and t_s >= loss.onset_s:
            thrust_n = thrust_n * (1.0 - loss.fraction)
        self.applied = (rudder, stern, thrust_n)
        return self.applied

    def _fin(self, fin: str, t_s: float, command: float, now_rad: float) -> float:
        stuck, limits, losses = self._by_fin[fin]
        state = self._fins[fin]
        if stuck is not None and t_s >= stuck.onset_s:
            if state.stuck_rad is None:
                state.stuck_rad = float(now_rad if stuck.angle_rad is None else stuck.angle_rad)
            state.last_rad, state.last_t_s = state.stuck_rad, t_s
            return state.stuck_rad
        out = command
        for limit in limits:
            if t_s >= limit.onset_s and state.last_rad is not None:
                step = limit.rate_rad_s * max(0.0, t_s - state.last_t_s)
                out = min(max(out, state.last_rad - step), state.last_rad + step)
        state.last_rad, state.last_t_s = out, t_s
        for loss in losses:
            if t_s >= loss.onset_s:
                out = out * loss.factor
        return out


def dvl_bottom_lock(
    fault: DvlFault, t_s: float, altitude_m: float | None, speed_m_s: float, spec=DVL_A50
) -> bool:
    """Whether the DVL ``spec`` with ``fault`` has bottom lock: inside its altitude range
    (the fault's shorter maximum if set) over a seafloor ``altitude_m`` [m] below (None: no
    seafloor in range), at most its speed, outside the dropouts."""
    if altitude_m is None or in_windows(t_s, fault.dropouts_s):
        return False
    top = spec.max_altitude_m if fault.max_altitude_m is None else fault.max_altitude_m
    return spec.min_altitude_m <= altitude_m <= top and speed_m_s <= spec.max_speed_m_s


# ============================================================================ instruments
class FaultySensorSuite:
    """A :class:`~auvsim.physics.inertial_sensors.SensorSuite` (the PX4 bridge's IMU, magnetometer
    and pressure sensor) whose depth sensor drifts as ``faults``' :class:`DepthDrift`
    (the pressure by rho g times the drift); the compass bias reaches the magnetometer
    through the world's measured yaw, from which the bridge's row is made."""

    def __init__(self, suite, faults: Faults):
        self.suite, self.faults = suite, faults
        self.seed = getattr(suite, "seed", None)

    def reset(self) -> None:
        self.suite.reset()

    def sample(self, row, accel_m_s2, dt_s: float):
        sample = self.suite.sample(row, accel_m_s2, dt_s)
        drift = self.faults.depth_drift_m
        if drift:
            depth = self.suite.depth
            sample = replace(
                sample, pressure_pa=sample.pressure_pa + depth.density_kg_m3 *
                depth.gravity_m_s2 * drift, depth_m=sample.depth_m + drift,
            )  # fmt: skip
        return sample


@dataclass
class FaultyNavigation:
    """A :class:`~auvsim.physics.navigation_sensors.NavigationSuite` (DVL + USBL) with
    ``faults``' :class:`DvlFault` and :class:`UsblFault`: DVL samples without bottom lock
    (the sample's altitude over the world's seafloor above the fault's range, or inside a
    dropout) become invalid (velocity NaN); USBL fixes of pings in a dropout are lost, each
    other one is an outlier with the fault's probability (its own draw from the faults'
    generator) and arrives ``latency_s`` later."""

    suite: object
    faults: Faults
    _late: list = field(default_factory=list)

    def reset(self) -> None:
        self.suite.reset()
        self._late = []
        self.faults.counts.update(usbl_outliers=0, usbl_lost_fixes=0, dvl_unlocked_samples=0)

    def _count(self, name: str) -> None:
        self.faults.counts[name] = self.faults.counts.get(name, 0) + 1

    def sample(self, t_s: float, row) -> NavigationReadings:
        readings = self.suite.sample(t_s, row)
        c = self.faults.config
        dvl = readings.dvl
        if c.dvl is not None and dvl is not None and dvl.valid:
            altitude = dvl.altitude_m
            speed = float(np.linalg.norm(dvl.velocity_body_m_s))
            if not dvl_bottom_lock(c.dvl, t_s, altitude, speed, self.suite.dvl_spec):
                self._count("dvl_unlocked_samples")
                nan = np.full(3, math.nan)
                dvl = DvlReading(dvl.t_s, False, nan, altitude, dvl.sigma_m_s)
        fixes = readings.usbl
        if c.usbl is not None:
            fixes = self._usbl(t_s, fixes, c.usbl)
        return NavigationReadings(dvl, fixes, readings.gps_surface)

    def _usbl(self, t_s: float, fixes, fault: UsblFault) -> list:
        rng = self.faults.rng
        for fix in fixes:
            if in_windows(fix.t_s, fault.dropouts_s):
                self._count("usbl_lost_fixes")
                continue
            position = fix.position_ned_m
            if fault.outlier_probability and rng.random() < fault.outlier_probability:
                bearing = rng.uniform(0.0, 2.0 * math.pi)
                offset = fault.outlier_m * np.array([math.cos(bearing), math.sin(bearing), 0.0])
                position = position + offset
                self._count("usbl_outliers")
            late = replace(fix, available_s=fix.available_s + fault.latency_s,
                           position_ned_m=position)  # fmt: skip
            self._late.append(late)
        ready = [f for f in self._late if f.available_s <= t_s + 1e-9]
        self._late = [f for f in self._late if f.available_s > t_s + 1e-9]
        return ready

    def __getattr__(self, name):  # the suite's other attributes (seed, specs, ...)
        if name.startswith("_") or name in ("suite", "faults"):
            raise AttributeError(name)
        return getattr(self.suite, name)
