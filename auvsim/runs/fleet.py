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

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.fleet import FleetSimulator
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
        Surge speed held [m/s]; the vehicle starts at it with the trim thrust.
    current_ned_m_s : tuple of 3 float
        Constant current, NED [m/s].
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


def run_fleet(
    setups: Sequence[VehicleSetup],
    scenario: Scenario,
    vehicle: Vehicle,
    *,
    record: bool = False,
    settle_band_fraction: float = 0.05,
    trace_every: int = 0,
) -> FleetResult:
    """Run the scenario's steering experiment for every vehicle of ``setups`` together.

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
    n = len(setups)
    if n < 1:
        raise ConfigError("run_fleet: expected at least one vehicle (N >= 1)")
    run = scenario.run
    dist = scenario.disturbance
    c_s1, c_s2, c_s3 = dist.c_s1, dist.c_s2, dist.c_s3
    speed = np.array([s.speed_m_s for s in setups], dtype=float)
    sim = FleetSimulator(
        vehicle,
        [s.params for s in setups],
        timestep_s=run.timestep_s,
        control_period_s=run.control_period_s,
        current_ned_m_s=[s.current_ned_m_s for s in setups],
        oceans=[s.ocean for s in setups],
    )
    laws = PolynomialLaws([s.controller for s in setups])
    holds = SpeedHolds(speed, np.array([s.start.thrust_n(s.params) for s in setups]))
    steps = round(run.duration_s / sim.control_period_s)
    dt = sim.control_period_s

    starts = [s.start.free_joint(s.params) for s in setups]
    position, quat, qvel, act = (np.array(column) for column in zip(*starts, strict=True))
    sim.reset(position_ned_m=position, quat_wxyz=quat, nu_world=qvel, act=act)

    # Noise: each vehicle's held samples, precomputed; all share the hold time.
    noises = [dist.make_noises(int(s.noise_seed)) for s in setups]
    count = int(np.floor((steps + 1) * dt / dist.sample_time_s)) + 2
    w1_table = np.array([np.zeros(count) if a is None else a.samples(count) for a, _ in noises])
    w2_table = np.array([np.zeros(count) if b is None else b.samples(count) for _, b in noises])
    clock = next((x for pair in noises for x in pair if x is not None), None)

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
    zeros = np.zeros(n)

    state = sim.state()
    loop_started = time.perf_counter()
    for k in range(steps + 1):
        t_s = state.time_s
        yaw_desired = scenario.reference.desired_yaw_rad(t_s)
        if clock is None:
            w1 = w2 = zeros
        else:
            i = int(clock.index(t_s))
            w1, w2 = w1_table[:, i], w2_table[:, i]
        yaw = state.euler_rad[:, 2]
        v, r = state.nu[:, 1], state.nu[:, 5]
        yaw_measured = yaw + c_s3 * w2
        x = np.column_stack([v, r, wrap_angle(yaw_measured - yaw_desired)])
        rudder_cmd = laws(x)
        thrust_cmd = holds(state.nu[:, 0])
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
        sim.ctrl[:, 0] = rudder_cmd
        sim.ctrl[:, 1] = 0.0
        sim.ctrl[:, 2] = thrust_cmd
        sim.external[:, 1] = c_s1 * w1
        sim.external[:, 5] = c_s2 * w1
        newly = sim.step()
        alive &= ~newly
        state = sim.state()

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
                    "speed_m_s": float(speed[j]), "duration_s": run.duration_s}  # fmt: skip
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
