"""The fleet as a vector environment: row for row N single environments with the same seeds."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import auvsim.envs  # noqa: E402,F401 - registers the ids
from auvsim.envs.spaces import ActionError  # noqa: E402
from auvsim.envs.tracking import HeadingEnv  # noqa: E402
from auvsim.envs.vector import HeadingVectorEnv  # noqa: E402
from auvsim.errors import ConfigError  # noqa: E402

TOL = 1e-12
GAIN = np.array([-1.35, 1.95, 1.0])  # the paper's u[1] (eq. 29a): a = GAIN x


def _actions(obs, k):
    """Per-vehicle policies: the linear law on vehicles 0, 1; a hard turn on 2 (leaves the
    envelope mid-episode); a weave on 3."""
    a = np.clip(obs @ GAIN, -0.7, 0.7)
    a[2] = 0.6
    a[3] = 0.3 * np.sin(0.3 * k)
    return a[:, None]


def _singles(seeds, steps, autoreset, **env):
    """Rows of N single environments driven as Gymnasium's next-step autoreset does."""
    envs = [HeadingEnv(**env) for _ in seeds]
    obs = np.array([e.reset(seed=s)[0] for e, s in zip(envs, seeds, strict=True)])
    done = np.zeros(len(envs), dtype=bool)
    rows = []
    for k in range(steps):
        a = _actions(obs, k)
        out = []
        for i, e in enumerate(envs):
            if done[i] and autoreset:
                o, _ = e.reset()
                out.append((o, 0.0, False, False))
                done[i] = False
            elif done[i]:  # an ended vehicle repeats its last row, with no reward
                o, _, term, trunc = rows[-1][i]
                out.append((o, 0.0, term, trunc))
            else:
                o, r, term, trunc, _ = e.step(a[i])
                out.append((o, r, term, trunc))
                done[i] = term or trunc
        rows.append(out)
        obs = np.array([row[0] for row in out])
    return rows


def _vector(seeds, steps, autoreset, make=HeadingVectorEnv, **env):
    """Rows of a fleet vector environment ``make(N, autoreset=..., **env)``."""
    venv = make(len(seeds), autoreset=autoreset, **env)
    try:
        obs, info = venv.reset(seed=list(seeds))
        assert info["seed"].tolist() == list(seeds)
        rows = []
        for k in range(steps):
            obs, reward, term, trunc, _ = venv.step(_actions(obs, k))
            rows.append((obs, reward, term, trunc))
    finally:
        venv.close()
    return rows


def _assert_rows_equal(vector, singles):
    ended = np.zeros(len(singles[0]), dtype=int)
    for k, (row, single) in enumerate(zip(vector, singles, strict=True)):
        obs, reward, term, trunc = row
        for i, (o, r, te, tr) in enumerate(single):
            np.testing.assert_allclose(obs[i], o, rtol=0, atol=TOL, err_msg=f"step {k} obs {i}")
            assert abs(reward[i] - r) <= TOL, (k, i, reward[i], r)
            assert (term[i], trunc[i]) == (te, tr), (k, i)
            ended[i] += te or tr
    return ended


@pytest.mark.parametrize("autoreset", [True, False])
def test_the_vector_environment_is_n_single_environments(autoreset):
    seeds, steps = [3, 4, 9, 10], 95  # 4 s episodes: two or more each with autoreset
    env = {"episode_s": 4.0, "termination": {"yaw_error_deg": 40.0}}
    vector = _vector(seeds, steps, autoreset, **env)
    singles = _singles(seeds, steps, autoreset, **env)
    ended = _assert_rows_equal(vector, singles)
    terminated = np.array([[row[2][i] for i in range(4)] for row in vector])
    assert terminated[:, 2].any()  # the hard turn left the envelope ...
    truncated = np.array([[row[3][i] for i in range(4)] for row in vector])
    assert truncated[:, 0].any() and not terminated[:, 0].any()  # ... the law did not
    if autoreset:
        assert ended.min() >= 2  # every vehicle went on into further episodes
    else:
        assert terminated[-1, 2] and truncated[-1, 0]  # ended rows repeat to the last step


def test_domain_randomisation_draws_the_same_rows_as_single_environments(tmp_path):
    spec = tmp_path / "randomise.toml"
    spec.write_text(
        'scenario = "steering"\ndesign = "latin_hypercube"\nruns = 7\nseed = 1\n'
        "[parameters]\nC_Nr = { relative = 0.2 }\nC_Ndr = { relative = 0.2 }\n"
        "added_mass_Y = { relative = 0.05 }\ncurrent_speed_m_s = { low = 0.0, high = 0.3 }\n"
        "current_direction_deg = { low = 0.0, high = 360.0 }\n"
        "initial_yaw_deg = { low = -10.0, high = 10.0 }\nspeed_m_s = { low = 1.8, high = 2.2 }\n"
    )
    seeds, steps = [0, 1, 5, 13], 70
    env = {"episode_s": 3.0, "randomise": str(spec)}
    ended = _assert_rows_equal(_vector(seeds, steps, True, **env),
                               _singles(seeds, steps, True, **env))  # fmt: skip
    assert ended.min() >= 2
    venv = HeadingVectorEnv(2, **env)
    a, _ = venv.reset(seed=[0, 7])  # seeds 0 and 7 are the same row of 7, other noise
    np.testing.assert_array_equal(a[0, :2], a[1, :2])
    b, _ = venv.reset(seed=[1, 2])
    assert not np.allclose(b[0], b[1])


def test_seeds_reproduce_and_a_reset_mask_restarts_some_vehicles():
    venv = HeadingVectorEnv(3, episode_s=5.0)
    first, _ = venv.reset(seed=7)
    for _ in range(10):
        moved, *_ = venv.step(np.zeros((3, 1)))
    again, info = venv.reset(seed=7)
    np.testing.assert_array_equal(first, again)
    assert info["seed"].tolist() == [7, 8, 9]
    for _ in range(10):
        venv.step(np.zeros((3, 1)))
    obs, info = venv.reset(options={"reset_mask": np.array([False, True, False])}, seed=[0, 8, 0])
    np.testing.assert_array_equal(obs[1], first[1])
    np.testing.assert_array_equal(obs[0], moved[0])


def test_make_vec_builds_the_fleet():
    venv = gym.make_vec("auvsim/Heading-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        episode_s=2.0)  # fmt: skip
    assert isinstance(venv.unwrapped, HeadingVectorEnv)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 3) and venv.action_space.shape == (3, 1)
    obs, reward, *_ = venv.step(venv.action_space.sample() * 0.1)
    assert reward.shape == (3,)


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((3,)), "actions of shape \\(3,\\); expected shape \\(3, 1\\)"),
        (np.zeros((2, 1)), "actions of shape \\(2, 1\\)"),
        (np.array([[0.0], [np.nan], [0.0]]), "vehicle 1's action \\[nan\\] is not finite"),
        (np.array([[0.0], [0.0], [-2.0]]), "vehicle 2's rudder_rad = -2 rad is outside"),
    ],
)
def test_bad_actions_name_the_vehicle_and_what_was_expected(actions, message):
    venv = HeadingVectorEnv(3, episode_s=2.0)
    venv.reset(seed=0)
    with pytest.raises(ActionError, match=message):
        venv.step(actions)


def test_what_the_fleet_cannot_do_is_refused():
    with pytest.raises(ConfigError, match="observation = 'sensors'"):
        HeadingVectorEnv(2, observation="sensors")
    with pytest.raises(ConfigError, match="num_envs = 0"):
        HeadingVectorEnv(0)
    with pytest.raises(ConfigError, match="needs a steering scenario"):
        HeadingVectorEnv(2, "path_straight")
