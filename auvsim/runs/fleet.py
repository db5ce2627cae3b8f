"""The steering closed loop (paper §5.1) for N vehicles per step.

Same data flow and order of operations as :func:`auvsim.runs.loop.run_steering`, with every
quantity an array over vehicles: state -> reference -> law (all N at once) -> servo
commands -> physics (one ``mj_step`` for all N) -> metrics. Metrics
(:class:`auvsim.runs.metrics.SteeringMetrics`, the definitions of :mod:`auvsim.runs.metrics`)
are accumulated as the run goes (a 600 s run of 1000 vehicles keeps no trajectory unless
``record=True``; only |rudder| per sample, for its percentile).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.fleet import FleetSimulator, FleetState
from auvsim.physics.ocean import OceanConfig
from auvsim.physics.start import VehicleStart
from auvsim.physics.vehicle import Vehicle, VehicleParams
from auvsim.runs.fleet_laws import PolynomialLaws, SpeedHolds
from auvsim.runs.loop import STEERING_CHANNELS
from auvsim.runs.metrics import SteeringMetrics
from auvsim.scenarios.scenario import Scenario
from controllers.angles import wrap_angle
from telemetry.record import RecordBuffer, RunRecord

#: Metric buffer size (control steps x vehicles) reduced at once.
BLOCK_VALUES = 1 << 18


@dataclass(frozen=True)
class VehicleSetup:
    """One vehicle of a fleet run.

    Attributes
    ----------
    params : VehicleParams
        The plant (e.g. perturbed coefficients).
    controller : NHSFController or LinearStateFeedback
        The rudder law (designed on whatever model the study says, usually the nominal).
    noise_seed : int
        Seed of the scenario's w1/w2 streams (:meth:`DisturbanceConfig.make_noises`).
    speed_m_s : float
        Surge speed through the water held [m/s]; the vehicle starts at it with the trim
        thrust.
    current_ned_m_s : tuple of 3 float
        A uniform current, NED [m/s] (an ocean current without an ocean: the fleet's
        restarts may change it; with ``ocean`` it is folded into that ocean).
    position_ned_m : tuple of 3 float
        Initial position [m].
    yaw_rad : float
        Initial heading [rad].
    wsu : float
        W_su of the penalty in the attenuation ratio (eq. 8).
    ocean : OceanConfig, optional
        This vehicle's ocean (:class:`auvsim.physics.fleet.FleetSimulator` ``oceans``).
    """

    params: VehicleParams
    controller: object
    noise_seed: int = 0
    speed_m_s: float = 2.0
    current_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    position_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    wsu: float = 1.0
    ocean: OceanConfig | None = None

    @property
    def start(self) -> VehicleStart:
        """Where this vehicle starts (the single vehicle's start definition)."""
        return VehicleStart(self.position_ned_m, self.yaw_rad, self.speed_m_s)


def fleet_ocean(ocean: OceanConfig | None) -> dict:
    """A vehicle's ocean as :class:`VehicleSetup` keywords: a constant uniform current and
    nothing else as the fleet's per-vehicle current (``current_ned_m_s``, which a restart
    may change), any other ocean as itself (``ocean``); the same water either way."""
    current = None if ocean is None else ocean.uniform_current_ned_m_s
    return {"ocean": ocean} if current is None else {"current_ned_m_s": current}


@dataclass
class FleetResult:
    """Per-vehicle metrics (arrays of N, :data:`auvsim.runs.metrics.METRICS`) and, with
    ``record=True``, the :class:`RunRecord` of each vehicle (channels
    :data:`auvsim.runs.loop.STEERING_CHANNELS`);
    ``extra``: wall time of the set-up (model, noise tables) and of the loop [s], and the
    yaw-error traces if asked for (``trace_every``)."""

    metrics: dict[str, np.ndarray]
    records: list[RunRecord] | None = None
    physics_steps: int = 0
    extra: dict = field(default_factory=dict)


class FleetObservation(NamedTuple):
    """What the steering laws of a fleet see at one control step (arrays of N rows).

    Attributes
    ----------
    state : FleetState
    t_s : numpy.ndarray, shape (N,)
        Each vehicle's time since its start [s] (accumulated as MuJoCo's own clock).
    yaw_desired_rad, yaw_measured_rad, w1, w2, thrust_cmd_n : numpy.ndarray, shape (N,)
        The reference psi_d(t), psi + C_s3 w2, the world's disturbance samples and the speed
        holds' thrust.
    x : numpy.ndarray, shape (N, 3)
        ``[v_r, r, wrap(psi_m - psi_d)]``, the state the steering law gets (v_r the sway
        through the water, as the single vehicle's laws; the holds hold u_r).
    nu_water : numpy.ndarray, shape (N, 6)
        Body velocities through the water (:meth:`SteeringFleet.nu_water`).
    """

    state: FleetState
    t_s: np.ndarray
    yaw_desired_rad: np.ndarray
    yaw_measured_rad: np.ndarray
    w1: np.ndarray
    w2: np.ndarray
    thrust_cmd_n: np.ndarray
    x: np.ndarray
    nu_water: np.ndarray


class SteeringFleet:
    """The steering closed loop of N vehicles stepped one control period at a time: the
    same cycle as :func:`auvsim.runs.loop.run_steering`, every quantity an array over the
    vehicles. :meth:`observe` gives what the laws see, :meth:`step` advances every vehicle
    one control period under the given rudder commands, :meth:`restart` puts some vehicles
    back at their (new) start while the others go on (each vehicle keeps its own clock,
    reference and noise streams). :func:`run_fleet` is this in a loop with the laws; the
    vector environment (:mod:`auvsim.envs.vector`) steps it with a policy.

    Parameters
    ----------
    setups : sequence of VehicleSetup
        One per vehicle (N >= 1); ``controller`` is not used here.
    scenario : Scenario
        Timing, reference and disturbance shared by all.
    vehicle : Vehicle
    steps : int, optional
        Longest episode in control steps (the noise tables' length); default the
        scenario's duration.
    """

    def __init__(self, setups: Sequence[VehicleSetup], scenario: Scenario, vehicle: Vehicle,
                 *, steps: int | None = None):  # fmt: skip
        n = len(setups)
        if n < 1:
            raise ConfigError("run_fleet: expected at least one vehicle (N >= 1)")
        run = scenario.run
        self.scenario, self.vehicle, self.n = scenario, vehicle, n
        self.setups = list(setups)
        self.disturbance = dist = scenario.disturbance
        self.sim = sim = FleetSimulator(
            vehicle,
            [s.params for s in setups],
            timestep_s=run.timestep_s,
            control_period_s=run.control_period_s,
            current_ned_m_s=[s.current_ned_m_s for s in setups],
            oceans=[s.ocean for s in setups],
        )
        self.dt = sim.control_period_s
        self.steps = round(run.duration_s / self.dt) if steps is None else int(steps)
        speed = np.array([s.speed_m_s for s in setups], dtype=float)
        position, quat, qvel, act, thrust = self._starts(range(n), setups)
        self.holds = SpeedHolds(speed, thrust)
        sim.reset(position_ned_m=position, quat_wxyz=quat, nu_world=qvel, act=act)
        self.time_s = np.zeros(n)
        # Noise: each vehicle's held samples, precomputed; all share the hold time.
        self._count = int(np.floor((self.steps + 1) * self.dt / dist.sample_time_s)) + 2
        self.w1_table = np.zeros((n, self._count))
        self.w2_table = np.zeros((n, self._count))
        self._clock = None
        self._noises(range(n))
        self._rows = np.arange(n)
        self._last: FleetObservation | None = None

    def _noises(self, rows) -> None:
        """Each of ``rows``' w1, w2 tables from its setup's noise seed."""
        for k in rows:
            a, b = self.disturbance.make_noises(int(self.setups[k].noise_seed))
            self.w1_table[k] = 0.0 if a is None else a.samples(self._count)
            self.w2_table[k] = 0.0 if b is None else b.samples(self._count)
            self._clock = self._clock or a or b

    def restart(self, rows, setups: Sequence[VehicleSetup] | None = None) -> None:
        """Put the vehicles ``rows`` (indices) back at the start of their setups (``setups``:
        new ones, one per row: plant, noise seed, speed, start, current), at time 0 of
        their own clocks; the other vehicles are untouched.

        Raises
        ------
        ConfigError
            A new setup's ocean differs from the vehicle's (the fleet's oceans are fixed).
        """
        rows = np.asarray(rows, dtype=np.intp)
        if setups is not None:
            for k, setup in zip(rows, setups, strict=True):
                if setup.ocean != self.setups[k].ocean:
                    raise ConfigError(
                        f"vehicle {k}: a restart cannot change its ocean (the fleet's oceans "
                        "are built with it); randomise the constant current instead"
                    )
                self.setups[k] = setup
        chosen = [self.setups[k] for k in rows]
        sim = self.sim
        if sim.oceans is None:
            sim.current_ned_m_s[rows] = [s.current_ned_m_s for s in chosen]
        position, quat, qvel, act, thrust = self._starts(rows, chosen)
        params = None if setups is None else [s.params for s in chosen]
        sim.reset_vehicles(rows, position_ned_m=position, quat_wxyz=quat, nu_world=qvel,
                           act=act, params=params)  # fmt: skip
        self.holds.speed_m_s[rows] = [s.speed_m_s for s in chosen]
        self.holds.trim_thrust_n[rows] = thrust
        self.time_s[rows] = 0.0
        self._noises(rows)
        self._last = None

    def _starts(self, rows, setups) -> tuple[np.ndarray, ...]:
        """Free-joint starts (position, quaternion, velocity, servo states) and trim thrusts
        of ``rows``, one row each, at their speed through the water: in the current at their
        start point at time 0. Computed once per distinct start, plant and current (a
        campaign's vehicles mostly share one: the pose's rotation costs 0.5 ms a vehicle)."""
        oceans = self.sim.oceans
        for k in rows if oceans is not None else ():
            oceans[k].reset()  # time 0's current (the fleet's reset restarts it again)
        currents = self.currents_ned_m_s(rows, [s.start.position_ned_m for s in setups])
        made: dict = {}
        starts = []
        for s, current in zip(setups, currents, strict=True):
            key = (s.start, id(s.params), tuple(current))
            if key not in made:
                made[key] = (*s.start.free_joint(s.params, current), s.start.thrust_n(s.params))
            starts.append(made[key])
        return tuple(np.array(column) for column in zip(*starts, strict=True))

    def currents_ned_m_s(self, rows, positions_ned_m) -> np.ndarray:
        """The current at vehicles ``rows`` at these positions now, NED (len(rows), 3)
        [m/s]: their oceans' (:meth:`~auvsim.physics.ocean.Ocean.current_velocity`, the
        waves apart) or the fleet's uniform ones."""
        sim = self.sim
        if sim.oceans is None:
            return sim.current_ned_m_s[np.asarray(rows, dtype=np.intp)].copy()
        return np.array([sim.oceans[k].current_velocity(p)
                         for k, p in zip(rows, positions_ned_m, strict=True)])  # fmt: skip

    def nu_water(self, state: FleetState) -> np.ndarray:
        """Body velocities through the water (N, 6): ``state.nu`` less each vehicle's
        current in body axes (the very array ``state.nu`` where no vehicle has one)."""
        sim = self.sim
        if sim.oceans is None and not sim.current_ned_m_s.any():
            return state.nu
        current = self.currents_ned_m_s(range(self.n), state.position_ned_m)
        relative = state.nu.copy()
        relative[:, :3] -= np.einsum("kji,kj->ki", sim.xmat, current)
        return relative

    def observe(self) -> FleetObservation:
        """What the laws see now (and what :meth:`step` applies: thrust, w1)."""
        state = self.sim.state()
        t = self.time_s
        yaw_desired = self.scenario.reference.desired_yaw_rad(t.copy())
        if self._clock is None:
            w1 = w2 = np.zeros(self.n)
        else:
            # a vehicle kept going past its episode (its rows unused) holds the last sample
            i = np.minimum(self._clock.index(t), self._count - 1)
            w1, w2 = self.w1_table[self._rows, i], self.w2_table[self._rows, i]
        yaw = state.euler_rad[:, 2]
        yaw_measured = yaw + self.disturbance.c_s3 * w2
        nu_water = self.nu_water(state)
        x = np.column_stack([nu_water[:, 1], state.nu[:, 5],
                             wrap_angle(yaw_measured - yaw_desired)])  # fmt: skip
        self._last = FleetObservation(state, t.copy(), yaw_desired, yaw_measured, w1, w2,
                                      self.holds(nu_water[:, 0]), x, nu_water)  # fmt: skip
        return self._last

    def step(self, rudder_cmd_rad: np.ndarray) -> np.ndarray:
        """One control period of every vehicle under ``rudder_cmd_rad`` (N,) [rad] (the
        stern plane held at 0, the thrust and w1 of the last :meth:`observe`); returns
        the mask of the vehicles that diverged in it (frozen from then on)."""
        obs = self._last or self.observe()
        sim, dist = self.sim, self.disturbance
        sim.ctrl[:, 0] = rudder_cmd_rad
        sim.ctrl[:, 1] = 0.0
        sim.ctrl[:, 2] = obs.thrust_cmd_n
        sim.external[:, 1] = dist.c_s1 * obs.w1
        sim.external[:, 5] = dist.c_s2 * obs.w1
        newly = sim.step()
        for _ in range(sim.substeps):  # each vehicle's clock, as MuJoCo accumulates its own
            self.time_s += sim.timestep_s
        self._last = None
        return newly


def run_fleet(
    setups: Sequence[VehicleSetup],
    scenario: Scenario,
    vehicle: Vehicle,
    *,
    record: bool = False,
    settle_band_fraction: float = 0.05,
    trace_every: int = 0,
) -> FleetResult:
    """Run the scenario's steering experiment for every vehicle of ``setups`` together
    (:class:`SteeringFleet` with each setup's law).

    Parameters
    ----------
    setups : sequence of VehicleSetup
        One per vehicle (N >= 1).
    scenario : Scenario
        Timing, reference and disturbance shared by all (``[run]`` speed and seed are
        replaced by each setup's).
    vehicle : Vehicle
        Rigid body and servos of every vehicle.
    record : bool
        Keep each vehicle's full record (memory: N x steps x 20 doubles).
    trace_every : int
        If > 0, keep the true yaw error of every vehicle every ``trace_every`` control steps
        (``extra["trace_t_s"]``, ``extra["trace_yaw_error_rad"]`` of shape (N, T); NaN
        from a vehicle's divergence on), e.g. for envelopes over a campaign.
    settle_band_fraction : float
        Settling band per reference step: ``fraction * |step|`` [rad].

    Returns
    -------
    FleetResult
        Every :data:`auvsim.runs.metrics.METRICS` (definitions in
        :mod:`auvsim.runs.metrics`): ``yaw_mse_rad2`` (true yaw, wrapped, mean over samples),
        ``rudder_max_deg`` and ``rudder_p99_deg`` (actual fin), time the rudder command sat
        at its limit [s], settling time (worst reference step; ``inf`` if a step never
        settles) [s], max of R_a(t) (eq. 32), and whether/when it diverged. Metrics of a
        diverged vehicle are NaN.
    """
    started = time.perf_counter()
    if len(setups) < 1:
        raise ConfigError("run_fleet: expected at least one vehicle (N >= 1)")
    laws = PolynomialLaws([s.controller for s in setups])
    fleet = SteeringFleet(setups, scenario, vehicle)
    n, sim, steps, dt = fleet.n, fleet.sim, fleet.steps, fleet.dt
    wsu = np.array([s.wsu for s in setups], dtype=float)
    yaw0 = np.array([s.yaw_rad for s in setups])
    metrics = SteeringMetrics(yaw0, wsu, laws.limit_rad, dt, settle_band_fraction)
    recorders = [RecordBuffer(STEERING_CHANNELS) for _ in range(n)] if record else None
    alive = np.ones(n, dtype=bool)
    trace_t, trace = [], []
    # Metric inputs are buffered and reduced a block of control steps at a time.
    rows = max(1, min(steps + 1, BLOCK_VALUES // n))
    t_buf, ref_buf = np.empty(rows), np.empty(rows)
    buf = np.empty((7, rows, n))  # yaw, v, r, rudder, rudder_cmd, w1, w2
    used = 0

    loop_started = time.perf_counter()
    for k in range(steps + 1):
        obs = fleet.observe()
        state = obs.state
        t_s, yaw_desired = float(obs.t_s[0]), float(obs.yaw_desired_rad[0])  # one clock
        w1, w2, yaw_measured, thrust_cmd = obs.w1, obs.w2, obs.yaw_measured_rad, obs.thrust_cmd_n
        yaw = state.euler_rad[:, 2]
        v, r = state.nu[:, 1], state.nu[:, 5]
        rudder_cmd = laws(obs.x)
        t_buf[used], ref_buf[used] = t_s, yaw_desired
        for row, value in zip(buf, (yaw, v, r, state.actuators[:, 0], rudder_cmd, w1, w2)):
            row[used] = value
        used += 1
        if used == rows or k == steps:
            metrics.add(t_buf[:used], ref_buf[:used], *buf[:, :used])
            used = 0
        if trace_every > 0 and k % trace_every == 0:
            trace_t.append(t_s)
            trace.append(np.where(alive, wrap_angle(yaw - yaw_desired), np.nan))
        if recorders is not None:
            pos, eul, nu, acts = state.position_ned_m, state.euler_rad, state.nu, state.actuators
            for j in np.flatnonzero(alive):
                recorders[j].append(
                    t_s,
                    [*pos[j], *eul[j], *nu[j], *acts[j], yaw_desired, yaw_measured[j],
                     rudder_cmd[j], 0.0, thrust_cmd[j], w1[j], w2[j]],
                )  # fmt: skip
        if k == steps:
            break
        alive &= ~fleet.step(rudder_cmd)

    dead = sim.diverged
    metrics = metrics.result()
    for name in metrics:
        metrics[name] = np.where(dead, np.nan, metrics[name])
    metrics["diverged"] = dead.copy()
    metrics["diverged_at_s"] = sim.diverged_at_s.copy()
    records = None
    if recorders is not None:
        records = []
        for j, rec in enumerate(recorders):
            outcome = f"diverged at t = {sim.diverged_at_s[j]:.1f} s" if dead[j] else "completed"
            meta = {"kind": "steering", "fleet_index": j, "outcome": outcome,
                    "speed_m_s": float(setups[j].speed_m_s),
                    "duration_s": scenario.run.duration_s}  # fmt: skip
            records.append(rec.to_record(meta))
    timing = {"setup_s": loop_started - started, "loop_s": time.perf_counter() - loop_started}
    if trace_every > 0:
        timing["trace_t_s"] = np.array(trace_t)
        timing["trace_yaw_error_rad"] = np.array(trace).T
    return FleetResult(metrics, records, physics_steps=steps * sim.substeps * n, extra=timing)


def nominal_setups(scenario: Scenario, vehicle: Vehicle, controller, seeds) -> list[VehicleSetup]:
    """One setup per noise seed on the nominal plant with ``controller`` (the old campaign)."""
    wsu = float(scenario.controller.wsu)
    return [
        VehicleSetup(vehicle.params, controller, int(seed), scenario.run.speed_m_s, wsu=wsu)
        for seed in seeds
    ]
