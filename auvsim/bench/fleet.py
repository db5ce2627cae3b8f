"""``auvsim bench --fleet``: vehicle-steps per second of N vehicles per step.

For each N, in the same run: ``mujoco.rollout`` over N single-vehicle MjData (the
alternative design, bare), and on the N-body model
(:class:`auvsim.physics.fleet.FleetSimulator`) bare ``mj_step`` (no callback), the step
with the compiled fleet hydrodynamics, and the whole closed loop (NHSF law and speed hold
at the control rate, :func:`auvsim.runs.fleet.run_fleet`). Then one 600 s run: the
single-vehicle pipeline (``experiments.run_scenario``), the fleet loop with N = 1, and bare
stepping of the single model. Only ratios are meaningful (shared machines); printed,
never asserted.
"""

from __future__ import annotations

import time
from dataclasses import replace

import mujoco
import numpy as np

from auvsim.bench.physics import best_in_turn, one_run_cases
from auvsim.physics.fleet import FleetSimulator
from auvsim.physics.simulator import passive_callback
from auvsim.physics.trim import trim_thrust_n
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.fleet import nominal_setups, run_fleet

SIZES = (1, 10, 100, 1000)


def _stepping_rate(sim: FleetSimulator, steps: int, callback) -> float:
    """Vehicle-steps/s of ``steps`` physics steps of every vehicle (one timing)."""
    mujoco.mj_resetData(sim.model, sim.data)
    sim.qpos[:, 3] = 1.0
    sim.qvel[:, 0] = 2.0
    sim.act[:, 2] = sim.ctrl[:, 2] = trim_thrust_n(sim.params[0], 2.0)
    sim._configure()
    start = time.perf_counter()
    with passive_callback(callback):
        mujoco.mj_step(sim.model, sim.data, nstep=steps)
    return sim.n * steps / (time.perf_counter() - start)


def rollout_rate(vehicle, n: int, steps: int, period_steps: int) -> float:
    """Vehicle-steps/s of the alternative: ``mujoco.rollout`` over N MjData of the single
    vehicle model (bare, no callback), one control period per call, as a closed loop
    would need it."""
    from mujoco import rollout

    model = vehicle.model
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    data = mujoco.MjData(model)
    data.qvel[0] = 2.0
    state = np.zeros(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, data, state, kind)
    states = np.tile(state, (n, 1))
    calls = max(1, steps // period_steps)
    with rollout.Rollout(nthread=0) as runner:
        start = time.perf_counter()
        for _ in range(calls):
            out, _ = runner.rollout([model] * n, [data], states, nstep=period_steps)
            states = out[:, -1, :]
        wall = time.perf_counter() - start
    return n * calls * period_steps / wall


def fleet_rates(sizes=SIZES, vehicle_steps: float = 5e5, scenario=None, rounds: int = 3):
    """Per N: vehicle-steps/s bare, with hydrodynamics, and closed loop; 600 s runs/s.

    The three are timed in turn, ``rounds`` times, and the best of each kept, so that a
    change of machine load hits all three alike.
    """
    from auvsim.runs.controller_factory import scenario_controllers
    from auvsim.scenarios.scenario import load_scenario

    vehicle = load_vehicle()
    scenario = scenario or load_scenario("steering")
    controller, _ = scenario_controllers(scenario, vehicle.params)
    rows = []
    for n in sizes:
        sim = FleetSimulator(vehicle, [vehicle.params] * n)
        period_steps = sim.substeps
        steps = max(period_steps, round(vehicle_steps / n / period_steps) * period_steps)
        duration = steps * sim.timestep_s
        short = replace(scenario, run=replace(scenario.run, duration_s=duration))
        setups = nominal_setups(short, vehicle, controller, range(n))
        bare = hydro = loop = roll = 0.0
        setup_s = float("inf")
        for _ in range(rounds):
            roll = max(roll, rollout_rate(vehicle, n, steps, period_steps))
            bare = max(bare, _stepping_rate(sim, steps, None))
            hydro = max(hydro, _stepping_rate(sim, steps, sim._callback))
            result = run_fleet(setups, short, vehicle)
            loop = max(loop, result.physics_steps / result.extra["loop_s"])
            setup_s = min(setup_s, result.extra["setup_s"])
        rows.append(
            {"n": n, "steps": steps, "bare": bare, "hydro": hydro, "loop": loop, "rollout": roll,
             "setup_s": setup_s, "runs_600s_per_s": loop / (600.0 / sim.timestep_s)}
        )  # fmt: skip
    return rows


def single_run_costs(duration_s: float = 600.0, rounds: int = 2) -> dict[str, float]:
    """Wall time [s] of one run: :func:`auvsim.bench.physics.one_run_cases` and the fleet
    loop with N = 1; timed in turn ``rounds`` times, best of each."""
    from auvsim.runs.controller_factory import scenario_controllers

    vehicle = load_vehicle()
    cases, scenario = one_run_cases(duration_s, vehicle)
    controller, _ = scenario_controllers(scenario, vehicle.params)
    setups = nominal_setups(scenario, vehicle, controller, [scenario.run.seed])
    cases["fleet"] = lambda: run_fleet(setups, scenario, vehicle)
    return best_in_turn(cases, rounds)


WORKER_SPEC = """
scenario = "steering"
runs = {runs}
chunk_size = {chunk}
duration_s = {duration}
[parameters]
C_Nr = {{ relative = 0.2 }}
C_Yv = {{ relative = 0.2 }}
"""


def worker_scaling(runs: int = 200, chunk: int = 50, duration_s: float = 60.0) -> dict:
    """Wall time [s] of one campaign: serial, and on an embedded Dask cluster of 1 and 2
    workers (cluster start-up included)."""
    import tempfile

    from auvsim.experiments.campaign import run_campaign
    from auvsim.scenarios.campaign_spec import parse_campaign_spec

    text = WORKER_SPEC.format(runs=runs, chunk=chunk, duration=duration_s)
    spec, _ = parse_campaign_spec(text, "<bench>")
    out = {}
    for label, engine, workers in (("serial", "serial", 1), ("dask 1 worker", "dask", 1),
                                   ("dask 2 workers", "dask", 2)):  # fmt: skip
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            run_campaign(spec, tmp, engine=engine, workers=workers)
            out[label] = time.perf_counter() - start
    return out


def print_report(sizes=SIZES, vehicle_steps: float = 5e5, workers: bool = True) -> None:
    print(f"fleet: N vehicles per mj_step (RK4, 10 ms), ~{vehicle_steps:.0e} vehicle-steps each")
    print(f"{'N':>6} {'rollout':>11} {'bare':>11} {'+hydro':>11} {'closed loop':>12} "
          f"{'loop/bare':>10} {'hydro/bare':>10} {'600 s runs/s':>13} {'set-up s':>9}")  # fmt: skip
    for r in fleet_rates(sizes, vehicle_steps):
        print(
            f"{r['n']:6d} {r['rollout']:11.3g} {r['bare']:11.3g} {r['hydro']:11.3g} "
            f"{r['loop']:12.3g} "
            f"{r['bare'] / r['loop']:9.2f}x {r['bare'] / r['hydro']:9.2f}x "
            f"{r['runs_600s_per_s']:13.3g} {r['setup_s']:9.2f}"
        )
    print("  (vehicle-steps/s; 'rollout': mujoco.rollout over N single-vehicle MjData, bare;")
    print(
        "   'bare'/'+hydro': the N-body fleet model; 'x' columns: bare rate / that rate; the closed"
    )
    print("   loop excludes its set-up, printed apart: model compile + noise tables, once a run)")
    c = single_run_costs()
    print("one 600 s run (wall s):")
    for key, label in (
        ("single", "single pipeline (run_scenario)"),
        ("fleet", "fleet loop, N = 1"),
        ("hydro", "single model + native hydrodynamics"),
        ("bare", "single model, bare mj_step"),
    ):
        print(f"  {label:36s} {c[key]:7.2f}  {c[key] / c['bare']:5.2f}x bare")
    if workers:
        runs, chunk, duration = 200, 50, 60.0
        print(f"campaign of {runs} runs x {duration:g} s in chunks of {chunk} (wall s, runs/s):")
        for label, wall in worker_scaling(runs, chunk, duration).items():
            print(f"  {label:16s} {wall:7.2f}  {runs / wall:7.1f} runs/s")
