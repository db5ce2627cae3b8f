"""The fleet as a Gymnasium vector environment: N heading-tracking vehicles in one MjModel.

:class:`HeadingVectorEnv` steps N copies of :class:`auvsim.envs.tracking.HeadingEnv` as one
:class:`auvsim.runs.fleet.SteeringFleet` (one ``mj_step`` and one compiled hydrodynamics
callback for all N). Row i is the single environment with vehicle i's seed: the same
observation, reward, termination and truncation (to rounding, ``tests/envs/test_vector.py``),
with ``autoreset`` (Gymnasium's next-step mode: the step after an episode ends restarts
that vehicle alone, with the next seed of its own generator) and without (an ended vehicle
repeats its last observation and flags, with reward 0, until ``reset``). ``reset(seed=s)``
gives vehicle i the seed ``s + i`` (a list: one each); ``reset(options={"reset_mask":
mask})`` restarts some vehicles only.

Domain randomisation: with ``randomise`` (a campaign spec,
:mod:`auvsim.scenarios.campaign_spec`), each episode's plant, constant current, speed and
start are the spec's sampled row ``episode seed mod runs``, as in the single environment.
What the fleet cannot restart per vehicle is refused: oceans with waves (they depend on
absolute time while each vehicle keeps its own clock) and rows that sample the ocean; use
single environments there.
The divergence check is the fleet's (a wrench beyond 1e9 or a non-finite state; the single
vehicle also stops on any MuJoCo warning).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from auvsim.envs import rewards
from auvsim.envs.spaces import check_actions
from auvsim.envs.tracking import SEED_BOUND, HeadingEnv
from auvsim.errors import ConfigError
from auvsim.runs.fleet import SteeringFleet, VehicleSetup, fleet_ocean
from auvsim.scenarios.campaign_spec import run_inputs
from controllers.angles import wrap_angle


def reset_arguments(seed, options: dict | None, n: int) -> tuple[list, np.ndarray | None]:
    """``(seeds, mask)`` of a vector ``reset`` of ``n`` vehicles: one seed (or None) per
    vehicle (an int s: vehicle i gets s + i), and ``options["reset_mask"]`` as ``n``
    booleans (None without one); ConfigError naming what was expected otherwise."""
    if seed is None or isinstance(seed, int | np.integer):
        seeds = [None if seed is None else int(seed) + i for i in range(n)]
    else:
        seeds = list(seed)
        if len(seeds) != n:
            raise ConfigError(f"seed: {len(seeds)} seeds for {n} vehicles; expected {n}")
    mask = None if options is None else options.get("reset_mask")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (n,):
            raise ConfigError(f"reset_mask of shape {mask.shape}; expected ({n},) booleans")
    return seeds, mask


class HeadingVectorEnv(VectorEnv):
    """N heading-tracking vehicles stepped as one fleet (see the module docstring).

    Parameters
    ----------
    num_envs : int
        Vehicles N >= 1.
    scenario, **env
        As :class:`auvsim.envs.tracking.HeadingEnv` (``observation = "law"`` only).
    autoreset : bool
        Restart a vehicle on the step after its episode ended (Gymnasium's next-step
        autoreset); False: it repeats its last row until ``reset``.
    """

    def __init__(self, num_envs: int = 1, scenario=None, *, autoreset: bool = True, **env):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs = {num_envs!r}: expected an integer >= 1 (vehicles)")
        env.pop("render_mode", None)
        self.single = single = HeadingEnv(scenario, **env)
        where = single.task.env_id
        if single.config.observation != "law":
            raise ConfigError(
                f"{where} vector environment: observation = {single.config.observation!r}; "
                "the fleet has the law observation only (observation = 'law')"
            )
        ocean = single.scenario.ocean
        if ocean is not None and ocean.waves is not None:
            raise ConfigError(
                f"{single.scenario.source}: [ocean.waves]: the fleet restarts each vehicle on "
                "its own clock and waves depend on absolute time; use single environments "
                "(gymnasium.vector.SyncVectorEnv) for a wavy ocean"
            )
        self.num_envs = num_envs
        self.scenario = single.scenario
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(single.observation_space, num_envs)
        self.action_space = batch_space(single.action_space, num_envs)
        self.metadata = {
            "autoreset_mode": AutoresetMode.NEXT_STEP if autoreset else AutoresetMode.DISABLED,
            "render_modes": [],
        }
        self.render_mode = None
        self.autoreset = autoreset
        self.dt = single.control_period_s
        self._end_s = single.episode_s - 0.5 * self.scenario.run.timestep_s
        self._steps = math.ceil(single.episode_s / self.dt) + 1
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self.seeds = np.zeros(num_envs, dtype=np.int64)
        self._loop: SteeringFleet | None = None

    # ------------------------------------------------------------------ episodes
    def _setup(self, seed: int) -> VehicleSetup:
        """Vehicle inputs of an episode of ``seed`` (its campaign row when randomised)."""
        single, scenario = self.single, self.scenario
        nominal = single.vehicle.params
        row = None if single._rows is None else single._rows[seed % len(single._rows)]
        given = run_inputs(row or {"run": 0, "noise_seed": seed}, scenario, nominal,
                           getattr(single, "_rows_source", "randomise"))  # fmt: skip
        current = fleet_ocean(given.ocean).get("current_ned_m_s", (0.0, 0.0, 0.0))
        if (
            row is not None
            and given.ocean is not scenario.ocean
            and (scenario.ocean is not None or given.ocean.uniform_current_ned_m_s is None)
        ):  # a uniform current of its own is the fleet's per-vehicle current
            raise ConfigError(
                f"{single._rows_source}: run {row['run']} samples the ocean; the fleet cannot "
                "restart a vehicle in another ocean (use single environments)"
            )
        yaw = scenario.start_yaw_rad or 0.0
        if row is not None and "initial_yaw_deg" in row:
            yaw = given.yaw_rad
        return VehicleSetup(
            params=given.params, controller=None, noise_seed=seed, speed_m_s=given.speed_m_s,
            current_ned_m_s=current, position_ned_m=given.position_ned_m,
            yaw_rad=yaw, wsu=given.wsu, ocean=scenario.ocean,
        )  # fmt: skip

    def _episode_seed(self, i: int, seed: int | None) -> int:
        """Vehicle ``i``'s next episode seed, as the single environment's reset draws it."""
        if seed is not None:
            self._rngs[i], _ = seeding.np_random(int(seed))
            return int(seed)
        if self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(None)
        return int(self._rngs[i].integers(SEED_BOUND))

    def reset(self, *, seed=None, options: dict | None = None):
        """Start episodes: every vehicle, or those of ``options["reset_mask"]``."""
        n = self.num_envs
        seeds, mask = reset_arguments(seed, options, n)
        if mask is not None and self._loop is not None:
            self._restart(np.flatnonzero(mask), [seeds[i] for i in np.flatnonzero(mask)])
        else:
            for i in range(n):
                self.seeds[i] = self._episode_seed(i, seeds[i])
            setups = [self._setup(int(s)) for s in self.seeds]
            self._loop = SteeringFleet(setups, self.scenario, self.single.vehicle,
                                        steps=self._steps)  # fmt: skip
            self._done = np.zeros(n, dtype=bool)
            self._final = None
            self._prev_fins = np.zeros((n, 1))
        self._obs = self._loop.observe()
        return self._obs.x.copy(), {"seed": self.seeds.copy(), "t_s": self._obs.t_s.copy()}

    def _restart(self, rows: np.ndarray, seeds) -> None:
        for i, seed in zip(rows, seeds, strict=True):
            self.seeds[i] = self._episode_seed(int(i), seed)
        self._loop.restart(rows, [self._setup(int(self.seeds[i])) for i in rows])
        self._done[rows] = False
        self._prev_fins[rows] = 0.0

    def step(self, actions):
        """One control period of every vehicle (row i: vehicle i's rudder command [rad])."""
        if self._loop is None:
            from gymnasium.error import ResetNeeded

            raise ResetNeeded("auvsim/Heading-v0 vector environment: call reset() before step()")
        single = self.single
        a = check_actions(actions, self.num_envs, single.task.actions, single.fin_limit_rad,
                          f"{single.task.env_id} vector environment")  # fmt: skip
        loop, before = self._loop, self._obs
        restart = np.flatnonzero(self._done) if self.autoreset else np.empty(0, dtype=np.intp)
        rudder = np.clip(0.0 + a[:, 0], -single.fin_limit_rad, single.fin_limit_rad)
        newly = loop.step(rudder)
        after = loop.observe()
        obs = after.x.copy()
        error = wrap_angle(after.state.euler_rad[:, 2] - after.yaw_desired_rad)
        diverged = newly | loop.sim.diverged
        if diverged.any():  # the single environment keeps its last good observation
            obs[diverged] = before.x[diverged]
            error[diverged] = wrap_angle(before.state.euler_rad[diverged, 2]
                                         - before.yaw_desired_rad[diverged])  # fmt: skip
        space = self.single_observation_space
        outside = ~((obs >= space.low) & (obs <= space.high)).all(axis=1)
        envelope = np.degrees(np.abs(error)) > single.config.termination.yaw_error_deg
        terminated = diverged | outside | envelope
        truncated = ~terminated & (after.t_s >= self._end_s)
        fins = rudder[:, None]
        terms = rewards.cost_terms(error, fins, self._prev_fins, before.state.actuators[:, 2],
                                   before.nu_water[:, 0], self.dt, single.config.reward,
                                   single.tracking_weight)  # fmt: skip
        reward = rewards.reward(terms)
        bound = single._bound
        remaining = np.maximum(single.episode_s - after.t_s, 0.0)
        reward = np.where(terminated, reward - rewards.termination_cost(
            bound, remaining, single.tracking_weight), reward)  # fmt: skip
        self._prev_fins = fins
        if restart.size:  # next-step autoreset: these vehicles start again, action unused
            self._restart(restart, [None] * restart.size)
            after = loop.observe()
            obs[restart] = after.x[restart]
            reward[restart] = 0.0
            terminated[restart] = truncated[restart] = False
        if not self.autoreset and self._final is not None:  # ended vehicles repeat their row
            ended = self._done
            obs[ended] = self._final[0][ended]
            reward[ended] = 0.0
            terminated[ended], truncated[ended] = self._final[1][ended], self._final[2][ended]
        self._obs = after
        self._done[restart] = False
        self._done |= terminated | truncated
        if not self.autoreset:
            self._final = (obs.copy(), terminated.copy(), truncated.copy())
        info = {"seed": self.seeds.copy(), "t_s": after.t_s.copy(), "error": error}
        return obs, reward, terminated, truncated, info

    def close_extras(self, **kwargs):
        self.single.close()
        self._loop = None
