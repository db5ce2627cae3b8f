"""``auvsim bench --fleet``: vehicle-steps per second of N vehicles per step.

For each N, in the same run: ``mujoco.rollout`` over N single-vehicle MjData (the
alternative design, bare), and on the N-body model
(:class:`auvsim.physics.fleet.FleetSimulator`) bare ``mj_step`` (no callback), the step
with the compiled fleet hydrodynamics, and the whole closed loop (NHSF law and speed hold
at the control rate, :func:`auvsim.runs.fleet.run_fleet`). Then one 600 s run: the
single-vehicle pipeline (``experiments.run_scenario``), the fleet loop with N = 1, and bare
stepping of the single model. Then the engines of :mod:`auvsim.experiments.campaign` on
this machine's cores: N = 1000 vehicles as one fleet in this process against the same N
split into a chunk per worker process (the process pool and an embedded Dask cluster, both
kept warm over the rounds), and a 200 x 60 s campaign, serial against both. First, the
fleet on every core (:func:`every_core`): at N = 1000, each way of stepping the fleet
against the cores' bare capacity measured in the same rounds. Only ratios are meaningful
(shared machines); printed, never asserted.
"""

from __future__ import annotations

import math
import time
from contextlib import ExitStack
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


def _campaign_seconds(spec, engine: str, **engine_args) -> float:
    """Wall time [s] from the start of :func:`auvsim.experiments.campaign.run_campaign` to
    its last chunk on disk (the join, summary and figures after it are the same work on
    every engine and left out), into a fresh directory."""
    import tempfile

    from auvsim.experiments.campaign import run_campaign

    last = [0.0]

    def chunk_done(_runs: int) -> None:
        last[0] = time.perf_counter()

    with tempfile.TemporaryDirectory(prefix="auvsim-bench-") as tmp:
        start = time.perf_counter()
        run_campaign(spec, tmp, engine=engine, progress=chunk_done, **engine_args)
    return last[0] - start


def engine_walls(spec, workers: int = 2, rounds: int = 2,
                 engines=("serial", "process", "dask")) -> dict[str, list[float]]:  # fmt: skip
    """Wall times [s] of the campaign ``spec`` (its chunk size as given) on each of
    ``engines``, ``rounds`` times each, in turn: ``serial`` (this process), ``process`` (one
    pool of ``workers`` spawned processes kept over the rounds) and ``dask`` (an embedded
    ``LocalCluster`` of ``workers`` on loopback kept over the rounds); plus the cluster's
    start-up (``dask_start``), timed apart. The first round of a pool or cluster includes its
    workers' start-up, imports and law designs; later rounds reuse them."""
    from auvsim.experiments.campaign import process_pool
    from auvsim.experiments.dask_engine import dask_client

    out = {name: [] for name in engines}
    with ExitStack() as stack:
        args = {"serial": {}}
        if "process" in engines:  # its processes start in the background, so no start time
            pool = stack.enter_context(process_pool(workers))
            args["process"] = {"workers": workers, "pool": pool}
        if "dask" in engines:
            start = time.perf_counter()
            client = stack.enter_context(dask_client(workers, None, 10.0))
            out["dask_start"] = time.perf_counter() - start
            args["dask"] = {"address": client.scheduler.address}
        for _ in range(rounds):
            for name in engines:
                out[name].append(_campaign_seconds(spec, name, **args[name]))
    return out


def split_fleet(n: int = 1000, duration_s: float = 30.0, workers: int = 2, rounds: int = 2):
    """Vehicle-steps/s of N vehicles of the steering scenario for ``duration_s`` [s]: one
    fleet of N in this process (a campaign of one chunk, serial engine) against the same N
    split into ``workers`` chunks of N / ``workers`` on the process and Dask engines
    (:func:`engine_walls`); best of ``rounds``, and the first round of each engine."""
    from auvsim.scenarios.campaign_spec import seed_campaign_spec

    vehicle_steps = n * round(duration_s / steering_timestep_s())
    whole, _ = seed_campaign_spec("steering", n, duration_s=duration_s, chunk_size=n)
    split, _ = seed_campaign_spec(
        "steering", n, duration_s=duration_s, chunk_size=math.ceil(n / workers)
    )
    walls = engine_walls(split, workers, rounds, engines=("process", "dask"))
    walls.update(engine_walls(whole, workers, rounds, engines=("serial",)))
    return vehicle_steps, walls


def bare_rate_task(n: int, steps: int) -> tuple[float, float, float]:
    """``(start, end, vehicle-steps/s)`` of bare stepping of an ``n``-body fleet model in
    this process (a pool worker's task: ``time.time()`` bounds, to check the workers ran at
    once)."""
    vehicle = load_vehicle()
    sim = FleetSimulator(vehicle, [vehicle.params] * n)
    _stepping_rate(sim, sim.substeps, None)  # compile and warm outside the timing
    start = time.time()
    rate = _stepping_rate(sim, steps, None)
    return start, time.time(), rate


def every_core(n: int = 1000, workers: int = 2, duration_s: float = 30.0, rounds: int = 3):
    """Vehicle-steps/s of ``n`` vehicles of the steering scenario, each way, timed in turn
    ``rounds`` times (best kept), against the cores' bare capacity: ``workers`` times bare
    ``mj_step`` of the n-body model in this process (no callback, no Python between steps).

    The ways: the fleet's closed loop (:func:`auvsim.runs.fleet.run_fleet`, set-up
    excluded), the vector environment in this process
    (:class:`auvsim.envs.vector.HeadingVectorEnv`, the NHSF law's actions) and split over
    ``workers`` processes (:class:`auvsim.envs.split.SplitVectorEnv`; both built before
    the timing, episodes going on over the rounds), and the campaign engine on the fleet
    path (a campaign of n runs x ``duration_s``, wall to its last chunk on disk, set-up
    included): one chunk of n in this process, and chunks of n / ``workers`` on a warm
    process pool of ``workers``; and, what the shared machine gives at that moment, bare
    stepping of n / ``workers`` vehicles in each pool worker at once (the sum of their
    rates). Returns ``{name: vehicle-steps/s}`` and ``"capacity"``.
    """
    from auvsim.envs.split import SplitVectorEnv
    from auvsim.envs.vector import HeadingVectorEnv
    from auvsim.experiments.campaign import process_pool
    from auvsim.runs.controller_factory import scenario_controllers
    from auvsim.runs.fleet_laws import PolynomialLaws
    from auvsim.scenarios.campaign_spec import seed_campaign_spec
    from auvsim.scenarios.scenario import load_scenario

    vehicle = load_vehicle()
    scenario = load_scenario("steering")
    controller, _ = scenario_controllers(scenario, vehicle.params)
    sim = FleetSimulator(vehicle, [vehicle.params] * n)
    control_steps = max(1, round(duration_s / 3 / sim.control_period_s))
    steps = control_steps * sim.substeps
    short = replace(scenario, run=replace(scenario.run, duration_s=steps * sim.timestep_s))
    setups = nominal_setups(short, vehicle, controller, range(n))
    laws = PolynomialLaws([controller] * n)
    whole, _ = seed_campaign_spec("steering", n, duration_s=duration_s, chunk_size=n)
    split, _ = seed_campaign_spec("steering", n, duration_s=duration_s,
                                  chunk_size=math.ceil(n / workers))  # fmt: skip
    campaign_steps = n * round(duration_s / sim.timestep_s)
    env = {"scenario": "steering", "episode_s": 600.0}
    best: dict[str, float] = {}

    def keep(name: str, rate: float) -> None:
        best[name] = max(best.get(name, 0.0), rate)

    with ExitStack() as stack:
        venv = HeadingVectorEnv(n, **env)
        stack.callback(venv.close)
        venv_split = SplitVectorEnv(n, workers, **env)
        stack.callback(venv_split.close)
        pool = stack.enter_context(process_pool(workers))
        last = {id(e): e.reset(seed=0)[0] for e in (venv, venv_split)}

        def env_rate(e) -> float:
            obs = last[id(e)]
            start = time.perf_counter()
            for _ in range(control_steps):
                obs, *_ = e.step(laws(obs)[:, None])
            wall = time.perf_counter() - start
            last[id(e)] = obs
            return n * steps / wall

        for _ in range(rounds):
            keep("bare", _stepping_rate(sim, steps, None))
            result = run_fleet(setups, short, vehicle)
            keep("closed loop", result.physics_steps / result.extra["loop_s"])
            keep("vector env", env_rate(venv))
            keep(f"vector env, {workers} workers", env_rate(venv_split))
            keep("campaign, serial chunk", campaign_steps / _campaign_seconds(whole, "serial"))
            seconds = _campaign_seconds(split, "process", workers=workers, pool=pool)
            keep(f"campaign, {workers} workers", campaign_steps / seconds)
            share = math.ceil(n / workers)
            timed = pool.starmap(bare_rate_task, [(share, steps)] * workers)
            starts, ends, rates = zip(*timed, strict=True)
            if min(ends) > max(starts):  # the workers' timings overlapped
                keep(f"bare, {workers} processes at once", sum(rates))
    best["capacity"] = workers * best["bare"]
    return best


def print_every_core(n: int = 1000, workers: int = 2, duration_s: float = 30.0,
                     rounds: int = 3) -> None:  # fmt: skip
    """Print :func:`every_core` with each rate's fraction of the cores' bare capacity."""
    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"fleet on every core: N = {n}, best of {rounds} in turn (load average {load:.2f}); "
          f"capacity = {workers} x bare mj_step of the {n}-body model in one process")  # fmt: skip
    rates = every_core(n, workers, duration_s, rounds)
    capacity = rates.pop("capacity")
    print(f"  {'capacity':28s} {capacity:11.3g} vehicle-steps/s")
    for name, rate in rates.items():
        print(f"  {name:28s} {rate:11.3g} vehicle-steps/s  {rate / capacity:5.2f} of capacity")
    print("  (goal: the vector environment and the campaign engine at >= 0.7 of capacity)")


def print_report(sizes=SIZES, vehicle_steps: float = 5e5, workers: bool = True) -> None:
    if workers:
        print_every_core()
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
        print_engines()


def print_engines(n: int = 1000, duration_s: float = 30.0, workers: int = 2,
                  rounds: int = 2) -> None:  # fmt: skip
    """A fleet of ``n`` vehicles x ``duration_s`` [s] split over ``workers`` processes and
    Dask workers, and a 200 x 60 s campaign, each against serial (:func:`engine_walls`)."""
    from auvsim.scenarios.campaign_spec import seed_campaign_spec

    def table(title, walls, steps):
        serial = min(walls["serial"])
        print(f"{title}: wall to the last chunk, best of {rounds} (first round in brackets; "
              f"Dask cluster started apart in {walls['dask_start']:.1f} s)")  # fmt: skip
        for name in ("serial", "process", "dask"):
            best = min(walls[name])
            label = name if name == "serial" else f"{name}, {workers} workers"
            print(f"  {label:18s} {best:7.2f} s ({walls[name][0]:6.2f})  {steps / best:9.3g} "
                  f"vehicle-steps/s  {serial / best:5.2f}x serial")  # fmt: skip

    steps, walls = split_fleet(n, duration_s, workers, rounds)
    table(f"N = {n} vehicles x {duration_s:g} s, serial one fleet of {n}, split {workers} x "
          f"{math.ceil(n / workers)}", walls, steps)  # fmt: skip
    runs, chunk, duration = 200, 50, 60.0
    spec, _ = seed_campaign_spec("steering", runs, duration_s=duration, chunk_size=chunk)
    steps = runs * round(duration / steering_timestep_s())
    table(f"campaign of {runs} runs x {duration:g} s in chunks of {chunk}",
          engine_walls(spec, workers, rounds), steps)  # fmt: skip


def steering_timestep_s() -> float:
    """Physics step of the steering scenario [s]."""
    from auvsim.scenarios.scenario import load_scenario

    return load_scenario("steering").run.timestep_s
