"""``auvsim bench --env``: environment steps per second against the loops they wrap.

In the same process, timed in turn (best of ``rounds``, so that a change of machine load
hits both alike):

- the single environment (:class:`auvsim.envs.tracking.HeadingEnv`, the NHSF policy
  through ``reset``/``step``) against the stepping core's own run of the same scenario and
  law (:meth:`auvsim.runs.core.Composition.run`), in control steps per second;
- the vector environment (:class:`auvsim.envs.vector.HeadingVectorEnv`, N = 1, 64, 1000;
  actions from the same vectorised NHSF law, autoreset on; its reset, which builds the
  fleet, untimed) against the fleet's own step (:class:`auvsim.runs.fleet.SteeringFleet`:
  observe, law, step; no metrics), in vehicle-steps per second (control periods).

The ratio printed is the loop's rate over the environment's (1.0: the environment costs
nothing; the goal at N = 1000 is <= 1.3). At N = 1000 also the vector environment split
over 2 processes (:class:`auvsim.envs.split.SplitVectorEnv`) against the same one-process
fleet step (below 1.0: faster than one core). Printed, never asserted.
"""

from __future__ import annotations

SIZES = (1, 64, 1000)
#: Control steps timed per N (about the same vehicle-steps each, at least 100 steps).
STEPS = {1: 3000, 64: 600, 1000: 100}


def _best(cases: dict, rounds: int) -> dict[str, float]:
    from auvsim.bench.physics import best_in_turn

    return best_in_turn(cases, rounds)


def single_rates(duration_s: float = 60.0, rounds: int = 3) -> dict[str, float]:
    """Control steps/s of the single environment and of the core's own run (``steering``)."""
    from auvsim.envs.policies import baseline_policy
    from auvsim.envs.tracking import HeadingEnv
    from auvsim.runs.compose import compose_run

    env = HeadingEnv("steering", episode_s=duration_s)
    policy = baseline_policy(env)
    composition = compose_run("steering", duration_s=duration_s, controllers=(policy.steering,
                                                                              None))  # fmt: skip
    steps = round(duration_s / env.control_period_s)

    def through_env():
        policy.reset()
        obs, info = env.reset(seed=0)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs, info["t_s"]))
            done = terminated or truncated
        env.finish_record(policy(obs, info["t_s"]))

    best = _best({"core": composition.run, "env": through_env}, rounds)
    return {name: steps / wall for name, wall in best.items()}


def vector_rates(sizes=SIZES, rounds: int = 3, split: dict | None = None) -> list[dict]:
    """Per N: vehicle-steps/s of the vector environment and of the fleet's own step; for
    the N in ``split`` (``{N: workers}``, default ``{1000: 2}``) also of the environment
    split over that many processes (``"split"``, ``"workers"``)."""
    split = {1000: 2} if split is None else split
    return [_vector_rate(n, STEPS.get(n, max(100, 64_000 // n)), rounds, split.get(n, 0))
            for n in sizes]  # fmt: skip


def _vector_rate(n: int, steps: int, rounds: int, workers: int = 0) -> dict:
    from auvsim.envs.vector import HeadingVectorEnv
    from auvsim.runs.fleet import SteeringFleet, nominal_setups
    from auvsim.runs.fleet_laws import PolynomialLaws

    venv = HeadingVectorEnv(n, "steering", episode_s=600.0)
    single = venv.single
    law = single._laws[0]
    laws = PolynomialLaws([law] * n)
    fleet = SteeringFleet(nominal_setups(single.scenario, single.vehicle, law, range(n)),
                          single.scenario, single.vehicle)  # fmt: skip

    def own_step():
        for _ in range(steps):
            fleet.step(laws(fleet.observe().x))

    envs = {"env": venv}
    if workers > 1:
        from auvsim.envs.split import SplitVectorEnv

        envs["split"] = SplitVectorEnv(n, workers, scenario="steering", episode_s=600.0)
    # the resets (new fleets) are not timed; episodes go on over the rounds
    last = {name: e.reset(seed=0)[0] for name, e in envs.items()}

    def env_step(name):
        def run():
            obs, e = last[name], envs[name]
            for _ in range(steps):
                obs, *_ = e.step(laws(obs)[:, None])
            last[name] = obs

        return run

    cases = {"fleet": own_step, **{name: env_step(name) for name in envs}}
    best = _best(cases, rounds)
    for e in envs.values():
        e.close()
    rates = {name: n * steps / wall for name, wall in best.items()}
    return {"n": n, "steps": steps, "workers": workers, **rates}


def print_report(rounds: int = 3) -> None:
    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"environments: steps/s against the loops they wrap (best of {rounds}, in turn; "
          f"load average {load:.2f})")  # fmt: skip
    s = single_rates(rounds=rounds)
    print(f"single (steering, NHSF policy, 60 s): env {s['env']:9.4g} steps/s, core's run "
          f"{s['core']:9.4g} steps/s, ratio {s['core'] / s['env']:.2f}x")  # fmt: skip
    print(f"{'N':>6} {'vector env':>14} {'fleet step':>14} {'fleet/env':>10}")
    for r in vector_rates(rounds=rounds):
        print(f"{r['n']:6d} {r['env']:14.4g} {r['fleet']:14.4g} {r['fleet'] / r['env']:9.2f}x")
        if "split" in r:
            print(f"{'':6s} {r['split']:14.4g} {'':14s} {r['fleet'] / r['split']:9.2f}x  "
                  f"(split over {r['workers']} processes)")  # fmt: skip
    print("  (vehicle-steps/s, one step = one control period of 0.1 s = 10 physics steps; "
          "goal at N = 1000: <= 1.3x)")  # fmt: skip
