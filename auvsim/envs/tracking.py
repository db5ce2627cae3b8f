"""One INFANTE in its scenario's world as a Gymnasium environment (one per task).

Each environment is a scenario composed by :func:`auvsim.runs.compose.compose_run` -- the
world, simulator, guidance and laws of ``auvsim run`` -- and stepped one control period at
a time through :meth:`SteppingCore.step <auvsim.runs.core.SteppingCore.step>`: the policy's
action takes the place of the designed law in its plane (:mod:`auvsim.envs.tasks`), the
rest of the cycle is the laws' own (:meth:`OnboardLaws.inputs
<auvsim.runs.loop.OnboardLaws.inputs>`, :meth:`OnboardLaws.decide
<auvsim.runs.loop.OnboardLaws.decide>`), so an episode is recorded as ``auvsim run``
records a run (:attr:`TrackingEnv.record`).

Spaces: actions are fin commands [rad] within the scenario's fin limit
(:mod:`auvsim.envs.spaces`); observations as :mod:`auvsim.envs.tasks` lists them
(:attr:`TrackingEnv.observation_names`). Reward: :mod:`auvsim.envs.rewards`. An episode
ends (``terminated``) when the hull diverges (:class:`~auvsim.errors.SimulationDiverged`),
leaves the task's envelope (``[env.termination]``) or reaches the end of its path; it is
``truncated`` at its time limit (``[env] episode_s``, default the scenario's duration).
Seeds: ``reset(seed=s)`` runs the world's disturbance streams from ``s`` (the scenario's
``[run] seed`` gives the record of ``auvsim run``); ``reset()`` draws the next episode's
seed from the environment's generator.

Rendering: ``render_mode="rgb_array"`` draws the hull with MuJoCo's offscreen renderer
(:mod:`auvsim.envs.render`; needs an OpenGL context: ``MUJOCO_GL=egl`` or ``osmesa`` set
before Python starts on a machine without a display); ``"rerun"`` streams every row to a
:class:`telemetry.rerun.sink.RerunSink` (``rerun_target``: an ``.rrd`` path to save, a
``rerun+http://`` URL to connect, None to spawn a viewer).
"""

from __future__ import annotations

import math
from dataclasses import fields, replace
from importlib import resources
from pathlib import Path

import gymnasium as gym
import numpy as np

from auvsim.envs import rewards
from auvsim.envs.spaces import check_action, fin_box, observation_box
from auvsim.envs.tasks import SENSOR_OBS, TASKS, Task
from auvsim.errors import ConfigError, SimulationDiverged
from auvsim.physics.inertial_sensors import SensorSuite, field_from_angles_gauss, noise_preset
from auvsim.physics.vehicle import Vehicle, load_vehicle
from auvsim.runs.compose import compose_run, task_for
from auvsim.runs.controller_factory import scenario_controllers
from auvsim.runs.core import Composition
from auvsim.runs.record import STATE_CHANNELS, state_row
from auvsim.scenarios.campaign_spec import load_campaign_spec, run_inputs, sample
from auvsim.scenarios.env_table import EnvConfig, load_env_scenario, parse_env_table
from auvsim.scenarios.scenario import Scenario
from auvsim.scenarios.tomlconfig import is_file_reference
from telemetry.record import RunRecord

#: The Earth field of the ``sensors`` observation's magnetometer (assumed: declination 0,
#: inclination 60 deg, 0.5 gauss, a mid-latitude field; the heading is what matters).
FIELD_NED_GAUSS = field_from_angles_gauss(0.0, 60.0, 0.5)
#: Largest episode seed drawn by ``reset()`` without a seed (exclusive).
SEED_BOUND = 2**31 - 1


def env_scenarios_dir():
    """The scenario files shipped for the environments (``auvsim/envs/scenarios``)."""
    return resources.files("auvsim.envs") / "scenarios"


def resolve_scenario(scenario) -> tuple[Scenario, EnvConfig]:
    """``(Scenario, EnvConfig)`` of a name (the environments' own files first, then the
    shipped scenarios), a path, a :class:`Scenario` (default ``[env]``) or such a pair."""
    if isinstance(scenario, tuple):
        return scenario
    if isinstance(scenario, Scenario):
        return scenario, EnvConfig()
    if not is_file_reference(scenario):
        own = env_scenarios_dir() / f"{scenario}.toml"
        if own.is_file():
            return load_env_scenario(Path(str(own)))
    return load_env_scenario(scenario)


def with_overrides(config: EnvConfig, overrides: dict, where: str) -> EnvConfig:
    """``config`` with the keyword arguments given to the environment (``[env]`` keys;
    ``reward`` and ``termination`` as dicts of their keys), checked as the table is."""
    if not overrides:
        return config
    given = parse_env_table(f"{where} keyword arguments", overrides)
    changes = {}
    for key, value in overrides.items():
        if key in ("reward", "termination"):
            parsed = getattr(given, key)
            changes[key] = replace(getattr(config, key), **{k: getattr(parsed, k) for k in value})
        else:
            changes[key] = getattr(given, key)
    return replace(config, **changes)


class TrackingEnv(gym.Env):
    """The environment of one :class:`~auvsim.envs.tasks.Task` (see the module docstring).

    Parameters
    ----------
    scenario : str, pathlib.Path, Scenario or (Scenario, EnvConfig)
        Name or file of a scenario (with an optional ``[env]`` table,
        :mod:`auvsim.scenarios.env_table`); default the task's shipped one.
    render_mode : {None, "rgb_array", "rerun"}
    rerun_target : str or path, optional
        ``render_mode="rerun"``: an ``.rrd`` file to save, a URL to connect to, or None to
        spawn a viewer.
    render_size : (height, width)
        ``rgb_array`` image size [pixels].
    **env
        Any ``[env]`` key, overriding the file's: ``episode_s``, ``observation``,
        ``sensors``, ``randomise``, ``waypoints_ned_m``, ``reward`` (dict),
        ``termination`` (dict).
    """

    metadata = {"render_modes": ["rgb_array", "rerun"], "render_fps": 10}
    task: Task
    default_scenario: str

    def __init__(self, scenario=None, *, render_mode: str | None = None, rerun_target=None,
                 render_size: tuple[int, int] = (240, 320), **env):  # fmt: skip
        task = self.task
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"{task.env_id}: render_mode = {render_mode!r}: expected None, 'rgb_array' or "
                "'rerun'"
            )
        unknown = sorted(set(env) - {f.name for f in fields(EnvConfig)})
        if unknown:
            raise ConfigError(
                f"{task.env_id}: unknown keyword argument(s) {unknown}; expected scenario, "
                "render_mode, rerun_target, render_size or [env] keys "
                f"{[f.name for f in fields(EnvConfig)]}"
            )
        base, config = resolve_scenario(scenario or self.default_scenario)
        config = with_overrides(config, env, task.env_id)
        self.config = config
        self.scenario = task.prepare(base, config)
        run = self.scenario.run
        self.episode_s = config.episode_s or run.duration_s
        self.control_period_s = run.control_period_s
        self.fin_limit_rad = self.scenario.controller.fin_limit_rad
        self.tracking_weight = (task.default_tracking_weight if config.reward.tracking is None
                                else config.reward.tracking)  # fmt: skip
        self._bound = task.bound(config.termination)
        self.vehicle = load_vehicle()
        self._laws = scenario_controllers(self.scenario, self.vehicle.params)
        self._rows = None
        if config.randomise is not None:
            spec, _ = load_campaign_spec(config.randomise)
            self._rows = sample(spec)
            self._rows_source = spec.source
        self.action_space = fin_box(task.actions, self.fin_limit_rad)
        spec = task.law_observation
        if config.observation == "sensors":
            spec = (*SENSOR_OBS, *task.reference_observation)
        self.observation_names = tuple(name for name, _, _ in spec)
        self.observation_space = observation_box(tuple((lo, hi) for _, lo, hi in spec))
        self._noise = noise_preset(config.sensors)
        self.render_mode = render_mode
        self._rerun_target, self._render_size = rerun_target, render_size
        self._sink = self._camera = self._sim = None
        self._composition = None if self._rows is not None else self._compose(None)
        self._core = None
        self.record: RunRecord | None = None
        self.episode_seed: int | None = None

    # ------------------------------------------------------------------ composition
    def _compose(self, row: dict | None) -> tuple[Composition, Scenario]:
        """The scenario of an episode (a randomised one: its campaign row), composed."""
        scenario, vehicle = self.scenario, self.vehicle
        if row is not None:
            given = run_inputs(row, scenario, vehicle.params, self._rows_source)
            yaw = scenario.start.yaw_deg
            if "initial_yaw_deg" in row:
                yaw = math.degrees(given.yaw_rad)
            start = replace(scenario.start, position_ned_m=given.position_ned_m, yaw_deg=yaw)
            scenario = replace(scenario, run=replace(scenario.run, speed_m_s=given.speed_m_s),
                               start=start, ocean=given.ocean)  # fmt: skip
            vehicle = Vehicle(vehicle.model, given.params, vehicle.path)
        composition = compose_run(
            scenario, duration_s=self.episode_s, vehicle=vehicle, controllers=self._laws
        )
        composition.metadata["env"] = self.task.env_id
        return composition, scenario

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: the vehicle at its start, the world's streams from the episode
        seed (``seed``, or drawn from the environment's generator)."""
        super().reset(seed=seed)
        self._close_episode()
        if seed is not None:
            episode_seed = int(seed)
        else:
            episode_seed = int(self.np_random.integers(SEED_BOUND))
        self.episode_seed = episode_seed
        composition, scenario = self._composition or self._compose(
            self._rows[episode_seed % len(self._rows)])  # fmt: skip
        core, laws = composition.core, composition.source
        laws.guidance = task_for(scenario)  # a fresh virtual target every episode
        observers = []
        if self.render_mode == "rerun":
            observers.append(self._rerun_sink().log_row)
        state = core.reset(episode_seed, channels=laws.channels, observers=observers,
                           metadata={**composition.metadata, "seed": episode_seed})  # fmt: skip
        laws.begin(core)
        self._core, self._source, self._sim = core, laws, core.sim
        self._state = state
        self._inputs = laws.inputs(core.k, state)
        self._action = np.zeros(len(self.task.actions))
        self._fins = self._controlled((state.rudder_rad, state.stern_rad))
        self._end_s = self.episode_s - 0.5 * core.sim.timestep_s
        self._done = False
        if self.config.observation == "sensors":  # the world's instruments, as it measures
            world = core.world
            world.sensor_noise, world.sensor_seed = self._noise, episode_seed
            self._suite = SensorSuite(world.sensor_noise, FIELD_NED_GAUSS, world.sensor_seed,
                                      **core.sim.params.water)  # fmt: skip
        self.record = None
        return self._observation(), {"t_s": state.time_s, "seed": episode_seed}

    def step(self, action):
        """One control period under ``action`` (fin commands [rad])."""
        if self._core is None:
            raise gym.error.ResetNeeded(f"{self.task.env_id}: call reset() before step()")
        if self._done:
            raise gym.error.ResetNeeded(
                f"{self.task.env_id}: the episode has ended (terminated or truncated); call reset()"
            )
        a = check_action(action, self.task.actions, self.fin_limit_rad, self.task.env_id)
        core, laws, state, inputs = self._core, self._source, self._state, self._inputs
        rudder_law, stern = self.task.fins(a, inputs, state, laws)
        command = laws.decide(inputs, state, rudder_law, stern)
        fins = self._controlled((command.rudder_rad, command.stern_rad))
        thrust, surge = state.thrust_n, float(state.nu_water[0])  # through the water
        self._action = a
        try:
            new = core.step(command)
        except SimulationDiverged as exc:
            new, outcome = state, f"diverged: {exc.reason}"
            self.record = exc.record
            self._core = None
            self._state = new
            observation = self._observation()
        else:
            inputs = laws.inputs(core.k, new)
            self._state, self._inputs = new, inputs
            observation = self._observation()
            outcome = (self._outside_space(observation)
                       or self.task.outside(inputs, new, self.config.termination)
                       or ("path end" if laws.guidance.finished else None))  # fmt: skip
        error = self.task.error(inputs, new)
        terms = rewards.cost_terms(error, fins, self._fins, thrust, surge,
                                   self.control_period_s, self.config.reward,
                                   self.tracking_weight)  # fmt: skip
        self._fins = fins
        terminated = outcome is not None
        truncated = not terminated and new.time_s >= self._end_s
        value = rewards.reward(terms)
        if terminated and outcome != "path end":
            value -= rewards.termination_cost(self._bound, max(self.episode_s - new.time_s, 0.0),
                                              self.tracking_weight)  # fmt: skip
        info = {"t_s": new.time_s, "seed": self.episode_seed, "error": error,
                "cost_terms": dict(zip(rewards.TERMS, terms, strict=True))}  # fmt: skip
        if terminated or truncated:
            self._done = True
            info["outcome"] = outcome or "time limit"
        self._outcome = info.get("outcome")
        if self.render_mode == "rerun" and self._done:
            self._sink.flush()
        return observation, float(value), terminated, truncated, info

    def finish_record(self, action=None) -> RunRecord | None:
        """Close the episode's record with its last row: the state it ended in and the
        command of ``action`` there (None: the last action held), as ``auvsim run``
        records its final row; returns :attr:`record` (also closed by :meth:`reset` and
        :meth:`close`)."""
        if self._core is not None and self.record is None:
            a = self._action if action is None else check_action(
                action, self.task.actions, self.fin_limit_rad, self.task.env_id)  # fmt: skip
            rudder_law, stern = self.task.fins(a, self._inputs, self._state, self._source)
            command = self._source.decide(self._inputs, self._state, rudder_law, stern)
            stopped = getattr(self, "_outcome", None)
            stopped = "duration" if stopped in (None, "time limit") else stopped
            self.record = self._core.finish(command, stopped=stopped)
        return self.record

    def render(self):
        """The present state as an image (``rgb_array``: uint8, (height, width, 3)); None
        for ``rerun`` (the rows are streamed as the episode goes)."""
        if self.render_mode != "rgb_array":
            return None
        if self._sim is None:
            raise gym.error.ResetNeeded(f"{self.task.env_id}: call reset() before render()")
        from auvsim.envs.render import HullCamera

        sim = self._sim
        if self._camera is None or self._camera.sim is not sim:
            if self._camera is not None:
                self._camera.close()
            self._camera = HullCamera(sim, *self._render_size)
        return self._camera.render()

    def close(self):
        self._close_episode()
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        if self._sink is not None:
            self._sink.close()
            self._sink = None

    # ------------------------------------------------------------------ helpers
    def _close_episode(self) -> None:
        if self._core is not None and self.record is None:
            self.finish_record()

    def _outside_space(self, observation: np.ndarray) -> str | None:
        """Why ``observation`` is outside the observation space (diverging), or None."""
        space = self.observation_space
        out = ~((observation >= space.low) & (observation <= space.high))
        if not out.any():
            return None
        i = int(np.argmax(out))
        return (f"diverging: {self.observation_names[i]} = {observation[i]:.4g} outside "
                f"[{space.low[i]:.4g}, {space.high[i]:.4g}]")  # fmt: skip

    def _controlled(self, rudder_stern) -> np.ndarray:
        """The fins the policy commands, from ``(rudder, stern)`` [rad]."""
        return np.array([rudder_stern[0] if name == "rudder_rad" else rudder_stern[1]
                         for name in self.task.actions])  # fmt: skip

    def _observation(self) -> np.ndarray:
        inputs, state = self._inputs, self._state
        if self.config.observation == "law":
            return np.array(self.task.observe(inputs), dtype=np.float64)
        row = dict(zip(STATE_CHANNELS, state_row(state), strict=True))
        row["yaw_rad"] = inputs.yaw_measured_rad  # the compass sees the world's yaw noise
        accel = self._sim.sensor("accelerometer")
        sample = self._suite.sample(row, accel, self.control_period_s)
        return np.array([*sample.gyro_rad_s, *sample.accel_m_s2, *sample.mag_gauss,
                         sample.depth_m, *self.task.reference(inputs, state)])  # fmt: skip

    def _rerun_sink(self):
        if self._sink is None:
            from auvsim.physics.visual_geometry import body_geoms
            from telemetry.rerun.sink import RerunSink

            target = self._rerun_target
            if target is None:
                mode = "spawn"
            elif str(target).endswith(".rrd"):
                mode = "save"
            else:
                mode = "connect"
            self._sink = RerunSink(mode, target, geoms=body_geoms(self.vehicle.model),
                                   rate_hz=None, recording_id=self.task.env_id)  # fmt: skip
        return self._sink


class HeadingEnv(TrackingEnv):
    """Heading tracking: the paper's steering task (yaw steps, its disturbance and noise);
    action the rudder. Default scenario: ``steering``."""

    task = TASKS["heading"]
    default_scenario = "steering"


class DepthEnv(TrackingEnv):
    """Depth tracking with the stern plane along a path whose depth changes; the rudder is
    the scenario's steering law. Default scenario: ``depth`` (auvsim/envs/scenarios)."""

    task = TASKS["depth"]
    default_scenario = "depth"


class PathFollowingEnv(TrackingEnv):
    """Serret-Frenet path following with rudder and stern plane. Default scenario:
    ``path_helix``."""

    task = TASKS["path"]
    default_scenario = "path_helix"


class WaypointsEnv(TrackingEnv):
    """A mission's legs at depth: a smooth path through ``[env] waypoints_ned_m``, rudder
    and stern plane. Default scenario: ``waypoints`` (auvsim/envs/scenarios)."""

    task = TASKS["waypoints"]
    default_scenario = "waypoints"
