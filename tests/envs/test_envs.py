"""The registered environments: Gymnasium's checker, seeds, termination, bad input, render."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import auvsim.envs  # noqa: E402,F401 - registers the ids
from auvsim.envs import ENVIRONMENTS  # noqa: E402
from auvsim.envs.spaces import ActionError  # noqa: E402
from auvsim.envs.tracking import DepthEnv, HeadingEnv, PathFollowingEnv, WaypointsEnv  # noqa: E402
from auvsim.errors import ConfigError  # noqa: E402

IDS = [env_id for env_id, _, _ in ENVIRONMENTS]


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_checks_every_registered_environment(env_id):
    env = gym.make(env_id, episode_s=3.0)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and env.action_space.dtype == np.float64
    assert len(env.unwrapped.observation_names) == obs.shape[0]
    steps, done = 0, False
    while not done:  # the time limit truncates: 3 s at 0.1 s
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.1)
        assert math.isfinite(reward) and reward <= 0.0
        steps, done = steps + 1, terminated or truncated
    assert truncated and not terminated and steps == 30 and info["outcome"] == "time limit"
    env.close()


def test_the_module_form_of_make_registers_and_makes():
    env = gym.make("auvsim.envs:auvsim/Heading-v0", episode_s=1.0)
    assert isinstance(env.unwrapped, HeadingEnv)


def _rollout(env, seed, n=40):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for k in range(n):
        obs, r, *_ = env.step(np.array([0.2 * math.sin(0.1 * k)]))
        out.append(np.r_[obs, r])
    return out


def test_seeds_reproduce_and_differ():
    a, b = HeadingEnv(episode_s=10.0), HeadingEnv(episode_s=10.0)
    first, again = _rollout(a, 5), _rollout(b, 5)
    for x, y in zip(first, again, strict=True):
        np.testing.assert_array_equal(x, y)
    other = _rollout(a, 6)
    assert not np.array_equal(first[-1], other[-1])  # w1, w2 from the seed
    # reset() without a seed draws the next episode's seed from the seeded generator
    a.reset(seed=11)
    b.reset(seed=11)
    assert a.reset()[1]["seed"] == b.reset()[1]["seed"] != 11


def test_divergence_of_the_envelope_terminates():
    env = HeadingEnv(episode_s=200.0, termination={"yaw_error_deg": 20.0})
    env.reset(seed=0)  # the first reference step is +30 deg: outside at once
    obs, reward, terminated, truncated, info = env.step(np.zeros(1))
    assert terminated and not truncated and info["outcome"].startswith("yaw error 30")
    # ... and costs the envelope's bound for the rest of the episode: leaving never pays
    staying = math.radians(20.0) ** 2 * (200.0 - 0.1)
    assert reward == pytest.approx(-sum(info["cost_terms"].values()) - staying, rel=1e-12)
    with pytest.raises(gym.error.ResetNeeded, match="call reset"):
        env.step(np.zeros(1))
    record = env.finish_record()
    assert record.metadata["stopped"].startswith("yaw error") and len(record["t_s"]) == 2
    # a hull that flies apart leaves the observation space: terminated as diverging
    env = HeadingEnv(episode_s=20.0)
    env.reset(seed=0)
    env.unwrapped._sim.data.qvel[5] = 50.0  # yaw rate far beyond any physical one
    *_, terminated, _, info = env.step(np.zeros(1))
    assert terminated and info["outcome"].startswith("diverging: ")


def test_the_reward_is_its_terms():
    env = HeadingEnv(episode_s=5.0, reward={"fin": 2.0, "fin_rate": 0.5, "energy": 0.3})
    env.reset(seed=0)
    _, reward, *_, info = env.step(np.array([0.1]))
    t = info["cost_terms"]
    dt = 0.1
    assert t["tracking"] == pytest.approx(info["error"] ** 2 * dt, rel=1e-12)
    assert t["fin"] == pytest.approx(2.0 * 0.1**2 * dt, rel=1e-12)
    assert t["fin_rate"] == pytest.approx(0.5 * (0.1 / dt) ** 2 * dt, rel=1e-12)
    assert 0.0 < t["energy"] < 0.3 * 1500 * 2.5 * dt / 1000  # thrust x surge x dt [kJ]
    assert reward == pytest.approx(-sum(t.values()), rel=1e-12)


def test_the_sensor_observation_reads_the_instruments():
    env = HeadingEnv(episode_s=5.0, observation="sensors")
    obs, _ = env.reset(seed=0)
    names = env.observation_names
    assert obs.shape == (12,) and names[-2:] == ("sin_yaw_desired", "cos_yaw_desired")
    mag = obs[names.index("mag_x_gauss") : names.index("mag_z_gauss") + 1]
    assert math.hypot(*mag) == pytest.approx(0.5, rel=1e-9)  # heading 0: the field itself
    assert obs[names.index("accel_z_m_s2")] == pytest.approx(-9.81, abs=0.05)  # FRD specific force
    assert obs[-1] == pytest.approx(math.cos(math.radians(30.0)))
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: HeadingEnv("path_straight"), "needs a steering scenario"),
        (lambda: DepthEnv("path_straight"), "needs a path whose depth varies"),
        (lambda: PathFollowingEnv("steering"), "needs a path-following scenario"),
        (lambda: WaypointsEnv("steering"), "needs \\[env\\] waypoints_ned_m"),
        (lambda: HeadingEnv("depth"), "this file is for the depth task"),
        (lambda: HeadingEnv(episode_s=-1.0), "episode_s = -1.0: expected > 0"),
        (lambda: HeadingEnv(observation="pixels"), "observation: unknown value 'pixels'"),
        (lambda: HeadingEnv(reward={"fin": -1}), "fin = -1.0: expected a weight >= 0"),
        (lambda: HeadingEnv(episodes=3), "unknown keyword argument"),
        (lambda: HeadingEnv(render_mode="human"), "render_mode = 'human'"),
        (lambda: HeadingEnv("no_such_scenario"), "unknown scenario"),
    ],
)
def test_a_scenario_or_setting_the_task_cannot_use_is_one_clear_error(make, message):
    with pytest.raises(ConfigError, match=message):
        make()


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.zeros(2), "shape \\(2,\\); expected 1 fin command \\[rudder_rad\\]"),
        (0.1, "shape \\(\\); expected 1 fin command"),
        (np.array([math.nan]), "is not finite"),
        (np.array([1.0]), "rudder_rad = 1 rad .* outside the action space"),
        ("left", "not numeric"),
    ],
)
def test_a_bad_action_is_one_clear_error(action, message):
    env = HeadingEnv(episode_s=5.0)
    env.reset(seed=0)
    with pytest.raises(ActionError, match=message):
        env.step(action)
    env.step(np.zeros(1))  # the episode goes on


def test_rerun_render_mode_saves_the_episode(tmp_path):
    path = tmp_path / "episode.rrd"
    env = HeadingEnv(episode_s=2.0, render_mode="rerun", rerun_target=path)
    env.reset(seed=0)
    done = False
    while not done:
        *_, terminated, truncated, _ = env.step(np.zeros(1))
        done = terminated or truncated
    assert env.render() is None
    env.close()
    assert path.stat().st_size > 1000


RENDER = """
import numpy as np
from auvsim.envs.tracking import HeadingEnv
env = HeadingEnv(episode_s=1.0, render_mode="rgb_array", render_size=(48, 64))
env.reset(seed=0)
image = env.render()
assert image.shape == (48, 64, 3) and image.dtype == np.uint8, image.shape
assert image.std() > 1.0  # the hull is drawn, not a blank frame
print("rendered")
"""


def test_rgb_array_renders_the_hull_offscreen():
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-c", RENDER], env=env, capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    if done.returncode != 0 and "OpenGL context" in done.stderr:
        pytest.skip(f"no OpenGL context here (MUJOCO_GL={env['MUJOCO_GL']}): "
                    f"{done.stderr.strip().splitlines()[-1]}")  # fmt: skip
    assert done.returncode == 0 and "rendered" in done.stdout, done.stderr
