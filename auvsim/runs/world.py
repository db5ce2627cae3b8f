"""The world around one vehicle: what no command source chooses, applied by the core.

A :class:`World` is the scenario's ocean (handed to the
:class:`~auvsim.physics.simulator.Simulator`, which steps it with the hull), the paper's
disturbances and the measurement model (docs/design.md §6). Each control period, before
the command source decides (as dm_control's ``before_step``), :meth:`World.sample` draws

- the process disturbance w1(t), applied to the hull as the body wrench
  (0, C_s1 w1, 0, 0, 0, C_s2 w1) [N, N m] (sway force, yaw moment; paper eq. 7) for the
  whole period, whatever commands the actuators (onboard laws, PX4, ArduSub, the
  ground-station vehicle);
- the measurement noise w2(t): every source reads the yaw as psi + C_s3 w2 (eq. 9,
  :meth:`World.measured_yaw_rad`): the onboard laws and the ground-station vehicle in
  their state feedback, the PX4 bridge in its magnetometer and attitude, the ArduPilot
  backend in the attitude SITL computes its compass from.

The measurement model is one thing: w2 on the yaw and the instruments' own noise
(:attr:`World.sensor_noise`, a bridged scenario's ``[sensors]``: IMU, magnetometer and
pressure noise and biases, :class:`auvsim.physics.inertial_sensors.SensorNoise`), both in the
world, read by whatever encodes what the command source sees.

Both are recorded in every run (:data:`World.channels`): ``w1_n``, the process disturbance
in newtons (C_s1 is dimensionless and C_s2 a lever arm [m]: the sway force C_s1 w1 [N], the
yaw moment C_s2 w1 [N m]; C_s1 = C_s2 = 1 in the paper), and ``w2_rad``, the measurement
noise in radians (C_s3 dimensionless: the yaw error C_s3 w2 [rad]).

The faults are the world's too (:attr:`World.faults`, a scenario's ``[faults]``,
:mod:`auvsim.physics.faults`): the core passes every command through their actuator faults
(:meth:`auvsim.runs.core.SteppingCore.step`), the measured yaw and depth carry their compass
bias and depth drift, the bridges' instruments their DVL, USBL and pressure faults
(:meth:`World.faulty_navigation`, :meth:`World.faulty_sensors`), and their channels
(:attr:`World.fault_channels`) close every row. Without ``[faults]`` nothing of this runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from auvsim.physics.faults import Faults, FaultsConfig, FaultyNavigation, FaultySensorSuite
from auvsim.physics.inertial_sensors import OFF, SensorNoise
from auvsim.physics.ocean import OceanConfig
from auvsim.scenarios.scenario import QUIET, DisturbanceConfig


class World:
    """The ocean, disturbances and measurement model of one run (see the module docstring).

    Parameters
    ----------
    disturbance : DisturbanceConfig
        The scenario's ``[disturbance]`` (default :data:`~auvsim.scenarios.scenario.QUIET`:
        no process disturbance, no measurement noise).
    seed : int
        Seed of the w1 and w2 streams (:meth:`DisturbanceConfig.make_noises`); a new one
        with :meth:`reset`.
    ocean : OceanConfig, optional
        The scenario's ``[ocean]`` (None: still water); the simulator built for this
        world carries it (:func:`auvsim.runs.compose.simulator_for`).
    w1, w2 : callable, optional
        Signals ``w(t_s)`` that replace the streams of ``disturbance`` (an experiment's
        pulse, chirp or worst case); kept by :meth:`reset`. The coefficients C_s1..C_s3
        stay ``disturbance``'s.
    sensor_noise : SensorNoise, optional
        Noise and biases of the instruments a bridged autopilot reads (default none).
    sensor_seed : int
        Seed of the instruments' noise streams.
    faults : FaultsConfig, optional
        The scenario's ``[faults]`` (:mod:`auvsim.physics.faults`): its runtime is
        :attr:`faults` (None without), its record channels :attr:`fault_channels`.
    """

    #: Record channels of the world, after the command source's.
    channels = ("w1_n", "w2_rad")

    def __init__(
        self,
        disturbance: DisturbanceConfig = QUIET,
        seed: int = 0,
        ocean: OceanConfig | None = None,
        *,
        w1: Callable[[float], float] | None = None,
        w2: Callable[[float], float] | None = None,
        sensor_noise: SensorNoise = OFF,
        sensor_seed: int = 0,
        faults: FaultsConfig | None = None,
    ):
        self.disturbance = disturbance
        self.sensor_noise, self.sensor_seed = sensor_noise, int(sensor_seed)
        self.ocean = ocean
        self._signals = (w1, w2)
        self.c_s1, self.c_s2, self.c_s3 = disturbance.c_s1, disturbance.c_s2, disturbance.c_s3
        self.seed = int(seed)
        self.w1 = self.w2 = 0.0
        self.faults = None if faults is None else Faults(faults)
        self.fault_channels = () if self.faults is None else self.faults.channels
        self.reset(seed)

    @property
    def disturbed(self) -> bool:
        """A process disturbance acts on the hull (w1 is not identically zero)."""
        return self._w1 is not None

    @property
    def measures_noise(self) -> bool:
        """The yaw measurement carries noise or a compass fault (the measured yaw is not
        the true one)."""
        compass = self.faults is not None and self.faults.config.compass is not None
        return self._w2 is not None or compass

    def reset(self, seed: int | None = None) -> None:
        """Start the disturbance streams again (from ``seed`` when given)."""
        if seed is not None:
            self.seed = int(seed)
        w1, w2 = self.disturbance.make_noises(self.seed)
        self._w1 = self._signals[0] or w1
        self._w2 = self._signals[1] or w2
        self.w1 = self.w2 = 0.0
        if self.faults is not None:
            self.faults.reset(self.seed)

    def sample(self, sim, t_s: float, state=None) -> tuple[float, float]:
        """Draw ``(w1, w2)`` at ``t_s`` [s] and put the w1 wrench on ``sim``'s hull for the
        coming control period; the faults' sensor biases and navigation health at ``t_s``
        (``state``: the vehicle's, for its speed)."""
        if self.faults is not None:
            self._sample_faults(sim, t_s, state)
        w1 = 0.0 if self._w1 is None else self._w1(t_s)
        self.w2 = 0.0 if self._w2 is None else self._w2(t_s)
        if self._w1 is not None:
            sim.set_external_wrench((0.0, self.c_s1 * w1, 0.0, 0.0, 0.0, self.c_s2 * w1))
        self.w1 = w1
        return w1, self.w2

    def _sample_faults(self, sim, t_s: float, state) -> None:
        altitude = speed = None
        if self.faults.config.dvl is not None:
            altitude = sim.altitude_m()  # over the ocean's seafloor (None: no seafloor)
            speed = 0.0 if state is None else math.hypot(*state.nu.tolist()[:3])
        self.faults.sample(t_s, altitude, speed or 0.0)

    def measured_yaw_rad(self, yaw_rad: float) -> float:
        """The yaw a source reads [rad]: ``psi + C_s3 w2`` at the last :meth:`sample`, plus
        a compass fault's bias."""
        if self.faults is None:
            return yaw_rad + self.c_s3 * self.w2
        return yaw_rad + self.c_s3 * self.w2 + self.faults.compass_bias_rad

    def faulty_navigation(self, suite):
        """``suite`` (a :class:`~auvsim.physics.navigation_sensors.NavigationSuite`, or
        None) with the faults' DVL and USBL faults
        (:class:`~auvsim.physics.faults.FaultyNavigation`); as it is without faults."""
        if suite is None or self.faults is None:
            return suite
        return FaultyNavigation(suite, self.faults)

    def faulty_sensors(self, suite):
        """``suite`` (a :class:`~auvsim.physics.inertial_sensors.SensorSuite`) with a depth
        fault's drift (:class:`~auvsim.physics.faults.FaultySensorSuite`); as it is
        without."""
        if self.faults is None or self.faults.config.depth is None:
            return suite
        return FaultySensorSuite(suite, self.faults)

    def navigation_age_s(self) -> float | None:
        """Seconds since a DVL lock or a USBL fix aided navigation, of the instruments the
        world's faults name (None: navigation not modelled, no such fault)."""
        return None if self.faults is None else self.faults.navigation_age_s

    def measured_depth_m(self, down_m: float) -> float:
        """The depth a source reads [m]: the true one plus a depth fault's drift."""
        return down_m if self.faults is None else down_m + self.faults.depth_drift_m

    def describe(self) -> dict:
        """What the record's metadata says of the world."""
        d = self.disturbance
        return {
            "disturbance": {
                "process": "signal" if self._signals[0] else d.process.kind,
                "measurement": "signal" if self._signals[1] else d.measurement.kind,
                "c_s": [d.c_s1, d.c_s2, d.c_s3],
                "seed": self.seed,
            },
            "ocean": self.ocean is not None,
            "sensor_noise": {"seed": self.sensor_seed,
                             **{k: v for k, v in vars(self.sensor_noise).items() if v}},
            **({} if self.faults is None else {"faults": self.faults.config.describe()}),
        }  # fmt: skip
