"""The designed laws as policies: the NHSF policy's episode is ``auvsim run``'s record."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from auvsim.envs.evaluate import episode_record as episode  # noqa: E402
from auvsim.envs.policies import PolynomialPolicy, baseline_policy, monomial_exponents  # noqa: E402
from auvsim.envs.tracking import DepthEnv, HeadingEnv, PathFollowingEnv  # noqa: E402
from auvsim.runs.compose import run_scenario  # noqa: E402
from auvsim.scenarios.scenario import load_scenario  # noqa: E402


@pytest.mark.parametrize(
    ("env_class", "scenario", "options"),
    [
        (HeadingEnv, "steering", {}),  # the paper's W_su = 1 law, w1 and w2
        (HeadingEnv, "steering", {"order": 3}),  # any Taylor order
        (PathFollowingEnv, "path_circle", {}),  # turn feedforward, 3-D, NHSF diving law
        (DepthEnv, "depth", {}),
    ],
)
def test_the_nhsf_policys_episode_is_the_record_of_auvsim_run(env_class, scenario, options):
    env = env_class(scenario, episode_s=15.0)
    seed = env.scenario.run.seed
    record = episode(env, baseline_policy(env, **options), seed)
    composed = replace(env.scenario, controller=replace(env.scenario.controller, **options))
    want = run_scenario(composed, duration_s=15.0)
    assert record.channels.keys() == want.channels.keys()
    assert len(record["t_s"]) == len(want["t_s"]) == 151
    for name, values in want.channels.items():
        np.testing.assert_array_equal(record[name], values, err_msg=name)
    assert record.metadata["outcome"] == "completed"


def test_the_afpid_and_a_plugin_law_are_policies_of_the_same_episodes():
    env = HeadingEnv("steering", episode_s=10.0)
    afpid = episode(env, baseline_policy(env, "afpid"), 0)
    want = run_scenario(_with_kind("steering", "afpid"), duration_s=10.0)
    for name in ("yaw_rad", "rudder_cmd_rad", "v_m_s"):
        np.testing.assert_array_equal(afpid[name], want[name], err_msg=name)
    linear = episode(env, baseline_policy(env, "linear"), 0)
    assert not np.array_equal(linear["rudder_cmd_rad"], afpid["rudder_cmd_rad"])


def _with_kind(name, kind):
    s = load_scenario(name)
    return replace(s, controller=replace(s.controller, kind=kind))


def test_a_polynomial_policy_is_its_formula():
    e = monomial_exponents(3, 2)
    assert len(e) == 3 + 6 and e.sum(axis=1).tolist() == [1] * 3 + [2] * 6
    rng = np.random.default_rng(0)
    w = rng.normal(size=(1, 9))
    policy = PolynomialPolicy(w, [0.1, 0.05, 0.5], 2, 0.5)
    x = rng.normal(size=(4, 3)) * [0.1, 0.05, 0.5]
    z = x / [0.1, 0.05, 0.5]
    phi = np.column_stack([z, *(z[:, i] * z[:, j] for i in range(3) for j in range(i, 3))])
    np.testing.assert_allclose(policy(x), np.clip(phi @ w.T, -0.5, 0.5), rtol=1e-13)
    np.testing.assert_allclose(policy(x[0]), policy(x)[0], rtol=1e-15)
