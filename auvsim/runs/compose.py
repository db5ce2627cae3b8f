"""The one composition point: a scenario becomes a world, a simulator, a task, controllers,
a command source and the stepping core that runs them.

Every command composes its run here and only here: ``auvsim run``, ``reproduce`` and
campaign rows (:func:`compose_run`: the onboard laws), ``auvsim vehicle``
(:func:`compose_vehicle`: the ground-station vehicle's mode machine), ``auvsim hil``
(:func:`compose_hil`: PX4 over MAVLink HIL) and ``auvsim sitl`` (:func:`compose_sitl`:
ArduPilot's JSON backend). Each returns a :class:`~auvsim.runs.core.Composition`: run it
whole (``composition.run(record_path=...)``) or step its core by hand::

    from auvsim.runs.compose import compose_run

    run = compose_run("steering", duration_s=20.0)
    core, laws = run.core, run.source
    state = core.reset(channels=laws.channels)
    laws.begin(core)
    while state.time_s < 20.0 - 1e-9:
        state = core.step(laws.command(core.k, state, False))
    record = core.finish(laws.command(core.k, state, True))

The pieces are built by the same functions for every command: :func:`world_for` (the
scenario's ``[ocean]`` and ``[disturbance]``), :func:`simulator_for` (the model in that
world at the scenario's rates), :func:`task_for` (its yaw schedule or path) and
:func:`auvsim.runs.controller_factory.scenario_controllers` (its ``[controller]``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import Vehicle, load_vehicle
from auvsim.runs.controller_factory import scenario_controllers, turn_feedforward
from auvsim.runs.core import Composition
from auvsim.runs.guidance import PathGuidance, YawSchedule
from auvsim.runs.loop import closed_loop
from auvsim.runs.world import World
from auvsim.scenarios.scenario import Scenario, load_scenario, with_duration
from controllers.base import Controller
from telemetry.record import RunRecord


def scenario_of(scenario: Scenario | str | Path) -> Scenario:
    """A :class:`Scenario` as given, or loaded by name or path."""
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def world_for(scenario: Scenario, seed: int | None = None) -> World:
    """The world of ``scenario``: its ``[disturbance]`` streams from ``seed`` (default its
    ``[run] seed``) and its ``[ocean]``."""
    seed = scenario.run.seed if seed is None else int(seed)
    return World(scenario.disturbance, seed, scenario.ocean)


def simulator_for(
    world: World,
    vehicle: Vehicle | None = None,
    *,
    timestep_s: float | None = None,
    control_period_s: float = 0.1,
    current_ned_m_s=(0.0, 0.0, 0.0),
) -> Simulator:
    """The model (default ``model/infante.xml``) in ``world``'s ocean at these rates [s]."""
    return Simulator(
        vehicle or load_vehicle(), timestep_s=timestep_s, control_period_s=control_period_s,
        current_ned_m_s=current_ned_m_s, ocean=world.ocean,
    )  # fmt: skip


def task_for(scenario: Scenario) -> YawSchedule | PathGuidance:
    """What the scenario asks the vehicle to do: follow its ``[path]`` (Serret-Frenet
    guidance) or track its ``[reference]`` yaw schedule."""
    if scenario.follows_path:
        g = scenario.guidance
        return PathGuidance(scenario.path, g.lookahead_m, scenario.s0,
                            integral_gain=g.integral_gain)  # fmt: skip
    return YawSchedule(scenario.reference.desired_yaw_rad)


def compose_run(
    scenario: Scenario | str | Path,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    vehicle: Vehicle | None = None,
    sim: Simulator | None = None,
    controllers: tuple[Controller, Controller | None] | None = None,
    current_ned_m_s=(0.0, 0.0, 0.0),
) -> Composition:
    """The onboard laws of ``scenario`` in its world (``auvsim run``, reproduce, campaigns).

    Parameters
    ----------
    scenario : Scenario or str or pathlib.Path
        The experiment; a name or path is loaded with
        :func:`auvsim.scenarios.scenario.load_scenario`.
    seed : int, optional
        Overrides ``[run] seed`` (the disturbance streams).
    duration_s : float, optional
        Overrides ``[run] duration_s`` [s].
    vehicle : Vehicle, optional
        Default: ``model/infante.xml``.
    sim : Simulator, optional
        Default: :func:`simulator_for` the scenario's world at its timestep and control
        period (a given one must carry that world's ocean).
    controllers : (steering, depth or None), optional
        Default :func:`auvsim.runs.controller_factory.scenario_controllers` of the scenario.
    current_ned_m_s : array_like, shape (3,)
        A constant current of a campaign row, NED [m/s] (:class:`Simulator`).
    """
    scenario = with_duration(scenario_of(scenario), duration_s)
    run, c = scenario.run, scenario.controller
    world = world_for(scenario, seed)
    if sim is None:
        sim = simulator_for(world, vehicle, timestep_s=run.timestep_s,
                            control_period_s=run.control_period_s,
                            current_ned_m_s=current_ned_m_s)  # fmt: skip
    steering, depth = controllers or scenario_controllers(scenario, sim.params)
    feedforward = None
    if scenario.follows_path and scenario.guidance.turn_feedforward:
        feedforward = turn_feedforward(sim.params, run.speed_m_s)
    return closed_loop(
        task_for(scenario),
        steering,
        run.duration_s,
        depth_controller=depth,
        sim=sim,
        world=world,
        speed_m_s=run.speed_m_s,
        start_position_ned_m=scenario.start.position_ned_m,
        start_yaw_rad=scenario.start_yaw_rad,
        turn_feedforward=feedforward,
        fin_limit_rad=c.fin_limit_rad,
        metadata={
            "scenario": scenario.name,
            "source": scenario.source,
            "seed": world.seed,
            "controller": c.kind if controllers is None else "custom",
            "controller_factory": c.factory if controllers is None else None,
            "order": c.order,
            "wsu": c.wsu,
            "gamma": c.gamma,
        },
    )


def run_scenario(
    scenario: Scenario | str | Path,
    *,
    record_path: str | Path | None = None,
    observers: Sequence[Callable[[float, dict], object]] = (),
    **options,
) -> RunRecord:
    """Run one scenario in MuJoCo and return (and optionally save) its record:
    :func:`compose_run` (keywords as there), run whole.

    Parameters
    ----------
    record_path : path, optional
        NPZ file, written even if the run diverges or is interrupted.
    observers : sequence of callable
        Live sinks, called with every row as ``observer(t_s, {channel: value})``.
    """
    return compose_run(scenario, **options).run(record_path=record_path, observers=observers)
