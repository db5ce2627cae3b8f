"""Cost of the hydrodynamics callback against the bare MuJoCo step, measured in the same run
on the same model (machines here are noisy; only ratios are meaningful). Printed, never
asserted."""

from __future__ import annotations

import math
import time

import mujoco

from auvsim.physics import hydrodynamics
from auvsim.physics.ocean import CurrentConfig, GaussMarkov, OceanConfig, WavesConfig
from auvsim.physics.simulator import Simulator, passive_callback
from auvsim.physics.vehicle import ACTUATORS, BODY_NAME, JOINT_NAME


def best_time_s(function, repeats: int) -> float:
    """Best of ``repeats`` wall-clock timings of ``function()`` [s]."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def best_in_turn(cases: dict, rounds: int) -> dict[str, float]:
    """Best wall time [s] of each ``cases[name]()``, timed in turn ``rounds`` times (a
    change of machine load hits every case alike)."""
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(rounds):
        for name, case in cases.items():
            start = time.perf_counter()
            case()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def one_run_cases(
    duration_s: float = 600.0, vehicle=None, floor: bool = False
) -> tuple[dict, object]:
    """``({name: callable}, scenario)``: one run of the shipped ``steering`` scenario
    (``"single"``: the NHSF law, noise, record, through :func:`run_scenario`), and the
    same number of physics steps of its model stepped bare (``"bare"``), with the
    native hydrodynamics alone (``"hydro"``: ``mj_step`` in one call, no loop), and with
    ``floor`` under the least Python a control cycle can have (``"floor"``: read v, r and
    the yaw, evaluate the same law, set the rudder, step one control period; no noise,
    guidance, record or divergence check): what a Python loop costs before it does any of
    the run's work."""
    from dataclasses import replace

    from auvsim.physics.trim import trim_thrust_n
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.runs.compose import run_scenario
    from auvsim.runs.controller_factory import scenario_controllers
    from auvsim.scenarios.scenario import load_scenario

    vehicle = vehicle or load_vehicle()
    scenario = load_scenario("steering")
    scenario = replace(scenario, run=replace(scenario.run, duration_s=duration_s))
    controller, _ = scenario_controllers(scenario, vehicle.params)
    sim = Simulator(vehicle, timestep_s=scenario.run.timestep_s)
    steps = round(duration_s / sim.timestep_s)

    def stepping(installed):
        sim.reset(nu=(2.0, 0, 0, 0, 0, 0), thrust_n=trim_thrust_n(sim.params, 2.0))
        with installed():
            mujoco.mj_step(sim.model, sim.data, nstep=steps)

    def python_floor():
        sim.reset(nu=(2.0, 0, 0, 0, 0, 0), thrust_n=trim_thrust_n(sim.params, 2.0))
        model, data = sim.model, sim.data
        evaluate, limit = controller.law.scalar_evaluator(), controller.limit_rad
        dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, JOINT_NAME)]
        xmat = data.xmat[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BODY_NAME)]
        qvel, ctrl = data.qvel[dof : dof + 6], data.ctrl
        rudder = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, ACTUATORS[0])
        with sim.hydrodynamics_installed():
            for _ in range(round(duration_s / sim.control_period_s)):
                r, q = xmat.tolist(), qvel.tolist()
                v = r[1] * q[0] + r[4] * q[1] + r[7] * q[2]  # body sway (R^T v)
                ctrl[rudder] = max(-limit, min(limit, evaluate([v, q[5], math.atan2(r[3], r[0])])))
                mujoco.mj_step(model, data, nstep=sim.substeps)

    cases = {
        "single": lambda: run_scenario(scenario, vehicle=vehicle, controllers=(controller, None)),
        "hydro": lambda: stepping(sim.hydrodynamics_installed),
        "bare": lambda: stepping(lambda: passive_callback(None)),
    }
    if floor:
        cases["floor"] = python_floor
    return cases, scenario


def seconds_per_step(sim: Simulator, installed, steps: int, repeats: int) -> float:
    """Best per-step time [s] of ``steps`` bare ``mj_step`` calls inside ``installed()``."""
    model, data = sim.model, sim.data
    snapshot = mujoco.MjData(model)
    mujoco.mj_copyData(snapshot, model, data)

    def go():
        mujoco.mj_copyData(data, model, snapshot)
        with installed():
            for _ in range(steps):
                mujoco.mj_step(model, data)

    cost = best_time_s(go, repeats) / steps
    mujoco.mj_copyData(data, model, snapshot)
    return cost


def step_costs(steps: int = 5000, repeats: int = 5) -> dict:
    """Per-step cost [s]: bare step, and the step with each hydrodynamics backend."""
    costs = {"bare": float("inf")}
    for backend in ("python", "native"):
        sim = Simulator(backend=backend)
        sim.reset(nu=(2, 0, 0, 0, 0, 0.01), thrust_n=400)
        sim.set_command(0.05, 0.02, 400)
        bare = seconds_per_step(sim, lambda: passive_callback(None), steps, repeats)
        costs["bare"] = min(costs["bare"], bare)
        costs[backend] = seconds_per_step(sim, sim.hydrodynamics_installed, steps, repeats)
        costs[f"{backend}_sim"] = sim
    return costs


#: The ocean whose cost ``auvsim bench`` reports: 50 wave components plus a Gauss-Markov
#: current (issue 18: at most 1.3 x the still-water step).
BENCH_OCEAN = OceanConfig(
    current=CurrentConfig(speed_m_s=0.3, speed_process=GaussMarkov(0.3, 0.05, 60.0),
                          direction_process=GaussMarkov(1.0, 0.1, 120.0)),
    waves=WavesConfig(hs_m=2.0, tp_s=8.0, components=50),
)  # fmt: skip


def ocean_cost(steps: int = 5000, repeats: int = 5, substeps: int = 10) -> dict[str, float]:
    """Per-physics-step cost [s] of :meth:`Simulator.step` (native callback, control period
    of ``substeps`` steps, the Gauss-Markov update once per period) in still water and in
    :data:`BENCH_OCEAN`, measured in the same run."""
    out = {}
    for name, ocean in (("still", None), ("ocean", BENCH_OCEAN)):
        sim = Simulator(backend="native", ocean=ocean)
        sim.reset(position_ned_m=(0, 0, 10), nu=(2, 0, 0, 0, 0, 0.01), thrust_n=400)
        sim.set_command(0.05, 0.02, 400)
        periods = max(1, steps // substeps)

        def go(sim=sim, periods=periods):
            sim.reset(position_ned_m=(0, 0, 10), nu=(2, 0, 0, 0, 0, 0.01), thrust_n=400)
            with sim.hydrodynamics_installed():
                for _ in range(periods):
                    sim.step(substeps)

        out[name] = best_time_s(go, repeats) / (periods * substeps)
    return out


def callback_profile(sim: Simulator, calls: int = 20000, repeats: int = 5) -> dict[str, float]:
    """Per-call cost [s] of the callback and of its parts."""
    model, data = sim.model, sim.data
    mujoco.mj_forward(model, data)
    params = sim.params
    rot = data.xmat[sim._body].tolist()
    nu = [2.0, 0.01, 0.0, 0.0, 0.0, 0.01]
    args = (params, nu, rot[6:9], 0.05, 0.02, 400.0, [0.0, 0.0, 0.0])

    def loop(function):
        def go():
            for _ in range(calls):
                function()

        return go

    def whole():
        sim._callback(model, data)

    def read_state():
        data.xmat[sim._body].tolist()
        data.qvel[0:6].tolist()

    parts = {
        "whole callback": whole,
        "read state (xmat, qvel)": read_state,
        "hydrodynamic_wrench": lambda: hydrodynamics.hydrodynamic_wrench(params, nu, 0.05, 0.02),
        "solver_wrench_from_state": lambda: hydrodynamics.solver_wrench_from_state(*args),
    }
    return {name: best_time_s(loop(f), repeats) / calls for name, f in parts.items()}


def print_report(steps: int = 5000, repeats: int = 5) -> None:
    """Print the step costs of each backend, their ratios to the bare step and the Python
    callback's per-call profile."""
    costs = step_costs(steps, repeats)
    sim = costs["python_sim"]
    calls = 4 if sim.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1
    integrator = mujoco.mjtIntegrator(sim.model.opt.integrator).name
    bare = costs["bare"]
    print(
        f"integrator {integrator}, {calls} callback call(s) per step, {steps} steps, "
        f"best of {repeats}"
    )
    print(f"bare mj_step (no callback)         {bare * 1e6:9.2f} us/step")
    for backend in ("native", "python"):
        cost = costs[backend]
        print(
            f"mj_step + {backend:6s} hydrodynamics   {cost * 1e6:9.2f} us/step   "
            f"ratio {cost / bare:6.2f}  (goal <= 2.5)"
        )
    ocean = ocean_cost(steps, repeats)
    print(
        f"ocean: Simulator.step still water {ocean['still'] * 1e6:8.2f} us/step, 50 waves + "
        f"Gauss-Markov current {ocean['ocean'] * 1e6:8.2f} us/step   ratio "
        f"{ocean['ocean'] / ocean['still']:5.2f}  (goal <= 1.3)"
    )
    run = best_in_turn(one_run_cases(floor=True)[0], repeats)
    print(
        f"one 600 s run (steering, NHSF) {run['single']:6.3f} s / hydrodynamics step alone "
        f"(60000 mj_step + native) {run['hydro']:6.3f} s = ratio "
        f"{run['single'] / run['hydro']:5.2f}  (goal <= 1.3; bare mj_step {run['bare']:6.3f} s)"
    )
    print(
        f"  floor of a Python control loop (read 3 values, the law, the rudder, step) "
        f"{run['floor']:6.3f} s = ratio {run['floor'] / run['hydro']:5.2f}"
    )
    print("python callback profile (per call):")
    for name, cost in callback_profile(sim, repeats=repeats).items():
        print(f"  {name:28s} {cost * 1e6:8.2f} us")
