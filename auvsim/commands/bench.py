"""``auvsim bench``: cost of the hydrodynamics callback against the bare MuJoCo step.

Both are measured in the same run on the same model (machines here are noisy); only
ratios are meaningful. Printed, never asserted.
"""

from __future__ import annotations

import time

import mujoco

from auvsim import hydrodynamics
from auvsim.simulator import Simulator, passive_callback


def register(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="benchmark the physics step")
    parser.add_argument("--steps", type=int, default=5000, help="physics steps per timing")
    parser.add_argument("--repeats", type=int, default=5, help="timings (best is kept)")
    parser.set_defaults(func=_bench)


def best_time_s(function, repeats: int) -> float:
    """Best of ``repeats`` wall-clock timings of ``function()`` [s]."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def step_costs(steps: int = 5000, repeats: int = 5) -> dict[str, float]:
    """Per-step cost [s] of the bare step and of the step with hydrodynamics, same model."""
    sim = Simulator()
    sim.reset(nu=(2, 0, 0, 0, 0, 0.01), thrust_n=400)
    sim.set_command(0.05, 0.02, 400)
    model, data = sim.model, sim.data
    snapshot = mujoco.MjData(model)
    mujoco.mj_copyData(snapshot, model, data)

    def run(callback):
        def go():
            mujoco.mj_copyData(data, model, snapshot)
            with passive_callback(callback):
                for _ in range(steps):
                    mujoco.mj_step(model, data)

        return go

    bare = best_time_s(run(None), repeats) / steps
    hydro = best_time_s(run(sim._callback), repeats) / steps
    calls = 4 if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1
    return {"bare": bare, "hydro": hydro, "callbacks_per_step": calls, "sim": sim}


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


def _bench(args) -> int:
    costs = step_costs(args.steps, args.repeats)
    bare, hydro = costs["bare"], costs["hydro"]
    print(
        f"integrator: {mujoco.mjtIntegrator(costs['sim'].model.opt.integrator).name}, "
        f"{costs['callbacks_per_step']} callback call(s) per step"
    )
    print(f"bare mj_step (no callback)   {bare * 1e6:9.2f} us/step")
    print(f"mj_step with hydrodynamics   {hydro * 1e6:9.2f} us/step")
    print(f"ratio hydro / bare           {hydro / bare:9.2f}  (goal <= 2.5)")
    print("callback profile (per call):")
    for name, cost in callback_profile(costs["sim"], repeats=args.repeats).items():
        print(f"  {name:28s} {cost * 1e6:8.2f} us")
    return 0
