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
    return best_time_s(_stepper(sim, installed, steps), repeats) / steps


def _stepper(sim: Simulator, installed, steps: int):
    """A callable that steps ``sim`` ``steps`` times inside ``installed()`` from the same
    state each time (the state is restored after each call)."""
    model, data = sim.model, sim.data
    snapshot = mujoco.MjData(model)
    mujoco.mj_copyData(snapshot, model, data)

    def go():
        mujoco.mj_copyData(data, model, snapshot)
        with installed():
            for _ in range(steps):
                mujoco.mj_step(model, data)
        mujoco.mj_copyData(data, model, snapshot)

    return go


#: What ``auvsim bench`` says of how the step costs were timed.
STEP_TIMING = "bare, native and python timed in turn, best of each kept"
#: Goal of the compiled callback's step against the bare step (issue 6); the pure-Python
#: callback is the reference implementation and has none.
NATIVE_STEP_GOAL = 2.5
#: Goal of the ocean's step against still water (issue 18).
OCEAN_GOAL = 1.3
#: Goal of one 600 s run against its physics steps alone (issue 21).
RUN_GOAL = 1.3


def step_costs(steps: int = 5000, repeats: int = 5) -> dict:
    """Per-step cost [s] of the bare step and of the step with each hydrodynamics backend,
    the three timed in turn ``repeats`` times (:func:`best_in_turn`) on the same state."""
    sims = {}
    for backend in ("python", "native"):
        sim = Simulator(backend=backend)
        sim.reset(nu=(2, 0, 0, 0, 0, 0.01), thrust_n=400)
        sim.set_command(0.05, 0.02, 400)
        sims[backend] = sim
    cases = {
        "bare": _stepper(sims["native"], lambda: passive_callback(None), steps),
        "native": _stepper(sims["native"], sims["native"].hydrodynamics_installed, steps),
        "python": _stepper(sims["python"], sims["python"].hydrodynamics_installed, steps),
    }
    costs = {name: t / steps for name, t in best_in_turn(cases, repeats).items()}
    costs["python_sim"] = sims["python"]
    return costs


def floor_of(costs: dict[str, float], bare: str = "bare", unit: str = "us") -> tuple[float, str]:
    """``(floor [s], note)``: the bare step's cost as the floor of every step measured.

    A step with a callback does the bare step's work and more, so the floor is the least of
    all the timings; when that is not the bare timing itself (the callback's cost is below
    the timing noise) ``note`` says so, with both numbers in ``unit`` (``"us"`` or
    ``"s"``; the timings are in s); else it is ``""``.
    """
    floor = min(costs.values())
    if costs[bare] <= floor:
        return floor, ""
    below = min(costs, key=costs.get)
    scale, digits = (1e6, 2) if unit == "us" else (1.0, 3)
    return floor, (
        f"the bare timing ({costs[bare] * scale:.{digits}f} {unit}) came out above the {below} "
        f"one ({costs[below] * scale:.{digits}f} {unit}): the difference is timing noise, so "
        "the floor is the least measured"
    )


def step_lines(costs: dict[str, float], *, integrator: str, calls: int, steps: int,
               repeats: int) -> list[str]:  # fmt: skip
    """The step-cost lines of ``auvsim bench``: the floor first, each backend's ratio to
    it, the goal beside the compiled callback only (:data:`NATIVE_STEP_GOAL`)."""
    timed = {k: costs[k] for k in ("bare", "native", "python")}
    floor, note = floor_of(timed)
    lines = [
        f"integrator {integrator}, {calls} callback call(s) per step, {steps} steps; "
        f"{STEP_TIMING} ({repeats} rounds)",
        f"bare mj_step (no callback; the floor)  {floor * 1e6:9.2f} us/step",
    ]
    for backend, goal in (("native", f"  (goal <= {NATIVE_STEP_GOAL:g})"), ("python", "")):
        cost = timed[backend]
        lines.append(f"mj_step + {backend:6s} hydrodynamics      {cost * 1e6:9.2f} us/step   "
                     f"ratio {cost / floor:6.2f}{goal}")  # fmt: skip
    if note:
        lines.append(f"  ({note})")
    return lines


def run_lines(run: dict[str, float]) -> list[str]:
    """The one-run lines of ``auvsim bench`` (:func:`one_run_cases` timed in turn): the
    run against the hydrodynamics steps alone (goal :data:`RUN_GOAL`), the Python floor,
    the bare steps as the floor of both (:func:`floor_of`)."""
    timed = {k: run[k] for k in ("bare", "hydro", "single", "floor") if k in run}
    floor, note = floor_of(timed, unit="s")
    lines = [
        f"one 600 s run (steering, NHSF) {run['single']:6.3f} s / hydrodynamics steps alone "
        f"(60000 mj_step + native) {run['hydro']:6.3f} s = ratio "
        f"{run['single'] / run['hydro']:5.2f}  (goal <= {RUN_GOAL:g})",
        f"  bare mj_step, the same steps (the floor) {floor:6.3f} s",
    ]
    if "floor" in run:
        lines.append(f"  floor of a Python control loop (read 3 values, the law, the rudder, "
                     f"step) {run['floor']:6.3f} s = ratio {run['floor'] / run['hydro']:5.2f} "
                     "to the hydrodynamics steps")  # fmt: skip
    if note:
        lines.append(f"  ({note})")
    return lines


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


#: The Python callback's profile: each part with the parts it contains (a tree).
PROFILE_TREE = {
    "whole callback": ("read state (xmat, qvel)", "solver_wrench_from_state"),
    "solver_wrench_from_state": ("hydrodynamic_wrench",),
}


def callback_profile(sim: Simulator, calls: int = 20000, repeats: int = 5) -> dict[str, float]:
    """Per-call cost [s] of the callback and of its parts (:data:`PROFILE_TREE`), timed in
    turn ``repeats`` times, best of each."""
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
    best = best_in_turn({name: loop(f) for name, f in parts.items()}, repeats)
    return {name: t / calls for name, t in best.items()}


def profile_lines(costs: dict[str, float], tree: dict = PROFILE_TREE,
                  root: str = "whole callback") -> list[str]:  # fmt: skip
    """The profile as an indented tree, each part under the one that contains it, with its
    share of the whole and "the rest" of each parent (its own work).

    A parent does its parts' work and more, so it is shown as at least the sum of its parts:
    when its timing came out below that sum (timing noise) it is raised to the sum and the
    line says so. Then no part is printed larger than its whole.
    """
    shown: dict[str, float] = {}
    raised: dict[str, float] = {}

    def settle(name: str) -> float:
        children = tree.get(name, ())
        inner = sum(settle(c) for c in children)
        value = costs[name]
        if children and value < inner:
            raised[name] = value
            value = inner
        shown[name] = value
        return value

    settle(root)
    total = shown[root]
    lines = ["python callback profile (per call; timed in turn, best of each; each part "
             "includes the parts under it):"]  # fmt: skip

    def emit(name: str, depth: int) -> None:
        pad = "  " * (depth + 1)
        note = (f"  (timed {raised[name] * 1e6:.2f} us, below its parts: raised to their sum)"
                if name in raised else "")  # fmt: skip
        lines.append(f"{pad}{name:{32 - 2 * depth}s} {shown[name] * 1e6:8.2f} us "
                     f"{100 * shown[name] / total:5.1f} %{note}")  # fmt: skip
        children = tree.get(name, ())
        for child in children:
            emit(child, depth + 1)
        if children:
            rest = shown[name] - sum(shown[c] for c in children)
            lines.append(f"{pad}  {'the rest (its own work)':{30 - 2 * depth}s} "
                         f"{rest * 1e6:8.2f} us {100 * rest / total:5.1f} %")  # fmt: skip

    emit(root, 0)
    return lines


def print_report(steps: int = 5000, repeats: int = 5) -> None:
    """Print the step costs of each backend against the bare step (the floor), the ocean's
    cost, one run against its physics, and the Python callback's profile; each goal beside
    the figure it governs."""
    costs = step_costs(steps, repeats)
    sim = costs["python_sim"]
    calls = 4 if sim.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1
    integrator = mujoco.mjtIntegrator(sim.model.opt.integrator).name
    for line in step_lines(costs, integrator=integrator, calls=calls, steps=steps,
                           repeats=repeats):  # fmt: skip
        print(line)
    ocean = ocean_cost(steps, repeats)
    print(
        f"ocean: Simulator.step still water {ocean['still'] * 1e6:8.2f} us/step, 50 waves + "
        f"Gauss-Markov current {ocean['ocean'] * 1e6:8.2f} us/step   ratio "
        f"{ocean['ocean'] / ocean['still']:5.2f}  (goal <= {OCEAN_GOAL:g})"
    )
    for line in run_lines(best_in_turn(one_run_cases(floor=True)[0], repeats)):
        print(line)
    for line in profile_lines(callback_profile(sim, repeats=repeats)):
        print(line)
