"""PPO (stable-baselines3) on the heading environment: docs/learning.md's block, run where
stable-baselines3 is installed (it is not a dependency of auvsim)."""

from __future__ import annotations

import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("stable_baselines3")

from tests.test_docs import ROOT, blocks_of  # noqa: E402


def test_the_documented_ppo_block_trains_and_steps_the_heading_environment(capsys):
    blocks = [b for b in blocks_of(ROOT / "docs" / "learning.md") if "PPO(" in b.text]
    assert len(blocks) == 1, "docs/learning.md should show PPO in one block"
    namespace: dict = {}
    exec(compile(blocks[0].text, blocks[0].where, "exec"), namespace)  # noqa: S102
    env, action = namespace["env"], namespace["action"]
    assert env.action_space.contains(action)
    assert namespace["model"].num_timesteps >= 512
    assert capsys.readouterr().out.strip()
