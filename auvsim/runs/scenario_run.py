"""Scenario -> vehicle, controllers, guidance and noise -> the closed loop: what ``auvsim
run``, ``auvsim reproduce`` and campaigns share."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import Vehicle, load_vehicle
from auvsim.runs.controller_factory import scenario_controllers, turn_feedforward
from auvsim.runs.guidance import PathGuidance, YawSchedule
from auvsim.runs.loop import run_closed_loop
from auvsim.scenarios.scenario import Scenario, load_scenario
from controllers.base import Controller
from telemetry.record import RunRecord


def run_scenario(
    scenario: Scenario | str | Path,
    *,
    seed: int | None = None,
    vehicle: Vehicle | None = None,
    sim: Simulator | None = None,
    controllers: tuple[Controller, Controller | None] | None = None,
    record_path: str | Path | None = None,
    observers: Sequence[Callable[[float, dict], object]] = (),
) -> RunRecord:
    """Run one scenario in MuJoCo and return (and optionally save) its record.

    Parameters
    ----------
    scenario : Scenario or str or pathlib.Path
        The experiment; a name or path is loaded with
        :func:`auvsim.scenarios.scenario.load_scenario`.
    seed : int, optional
        Overrides ``[run] seed`` (noise streams).
    vehicle : Vehicle, optional
        Default: ``model/infante.xml``.
    sim : Simulator, optional
        Default: a new simulator of ``vehicle`` with the scenario's timestep and control
        period.
    controllers : (steering, depth or None), optional
        Default :func:`auvsim.runs.controller_factory.scenario_controllers` of the scenario.
    record_path : path, optional
        NPZ file, written even if the run diverges or is interrupted.
    observers : sequence of callable
        Live sinks, see :func:`auvsim.runs.loop.run_closed_loop`.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    run, dist, c = scenario.run, scenario.disturbance, scenario.controller
    seed = run.seed if seed is None else int(seed)
    if sim is None:
        sim = Simulator(
            vehicle or load_vehicle(), timestep_s=run.timestep_s,
            control_period_s=run.control_period_s, ocean=scenario.ocean,
        )  # fmt: skip
    steering, depth = controllers or scenario_controllers(scenario, sim.params)
    if scenario.follows_path:
        guidance = PathGuidance(scenario.path, scenario.guidance.lookahead_m, scenario.s0,
                                integral_gain=scenario.guidance.integral_gain)  # fmt: skip
        feedforward = (
            turn_feedforward(sim.params, run.speed_m_s)
            if scenario.guidance.turn_feedforward
            else None
        )
    else:
        guidance, feedforward = YawSchedule(scenario.reference.desired_yaw_rad), None
    w1, w2 = dist.make_noises(seed)
    return run_closed_loop(
        guidance,
        steering,
        run.duration_s,
        depth_controller=depth,
        sim=sim,
        speed_m_s=run.speed_m_s,
        start_position_ned_m=scenario.start.position_ned_m,
        start_yaw_rad=scenario.start_yaw_rad,
        process_disturbance=w1,
        measurement_noise=w2,
        input_coefficients=(dist.c_s1, dist.c_s2, dist.c_s3),
        turn_feedforward=feedforward,
        fin_limit_rad=c.fin_limit_rad,
        record_path=record_path,
        metadata={
            "scenario": scenario.name,
            "source": scenario.source,
            "seed": seed,
            "controller": c.kind if controllers is None else "custom",
            "controller_factory": c.factory if controllers is None else None,
            "order": c.order,
            "wsu": c.wsu,
            "gamma": c.gamma,
        },
        observers=observers,
    )
