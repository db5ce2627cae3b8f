"""The learner: ARS improves a heading policy from zero; ``auvsim learn`` writes its files."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from auvsim.cli.main import main  # noqa: E402
from auvsim.envs.ars import ArsSettings, train  # noqa: E402
from auvsim.envs.evaluate import table  # noqa: E402
from auvsim.envs.learning import verdict  # noqa: E402
from auvsim.envs.policies import PolynomialPolicy  # noqa: E402
from auvsim.errors import ConfigError  # noqa: E402


def test_ars_improves_the_return_from_a_zero_policy():
    settings = ArsSettings(iterations=5, directions=4, best=2, episodes=1, step_size=0.05,
                           noise=0.05)  # fmt: skip
    result = train("heading_learn", settings, episode_s=12.0)
    assert len(result.curve) == 5 and len(result.train_seeds) == 5
    assert result.curve[-1] > result.curve[0] + 1.0  # the +30 deg step is tracked better
    w = result.policy.weights[0]
    assert w[2] > 0  # a positive yaw error asks for a positive rudder, as the NHSF law's
    # seeded, and the fleet split over 2 processes gives the same rows, so the same policy
    again = train("heading_learn", settings, episode_s=12.0, workers=2)
    np.testing.assert_array_equal(again.policy.weights, result.policy.weights)
    assert again.curve == result.curve and again.vehicle_steps == result.vehicle_steps


def test_bad_settings_are_named():
    with pytest.raises(ConfigError, match="best = 5: expected <= directions = 4"):
        ArsSettings(directions=4, best=5).check()
    with pytest.raises(ConfigError, match="noise = 0"):
        ArsSettings(noise=0).check()


def _scores(errors_deg, diverged=False):
    return {"yaw_error_deg": np.array(errors_deg), "rudder_p99_deg": np.array([1.0]),
            "rudder_rate_rms_deg_s": np.array([1.0]), "diverged": np.array([diverged])}  # fmt: skip


def test_the_verdict_says_what_was_measured():
    worse = table({"learned": _scores([1.0, 2.0]), "nhsf": _scores([0.5, 1.0])})
    assert verdict(worse).startswith("learned does not beat NHSF as measured: |yaw error| "
                                     "median 1.500 vs 0.750 deg, p95 1.950 vs 0.975")  # fmt: skip
    better = table({"learned": _scores([0.2, 0.4]), "nhsf": _scores([0.5, 1.0])})
    assert verdict(better).startswith("learned beats NHSF")
    diverging = table({"learned": _scores([0.2, 0.4], True), "nhsf": _scores([0.5, 1.0])})
    assert verdict(diverging).startswith("learned does not beat")


def test_auvsim_learn_writes_the_policy_curve_and_table(tmp_path, capsys):
    code = main(["learn", "heading_learn", "--iterations", "2", "--directions", "2", "--best",
                 "1", "--episodes", "1", "--seeds", "1", "--episode", "5",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code == 0
    out = capsys.readouterr().out
    assert "nhsf" in out and "afpid" in out and "NHSF as measured" in out
    policy = PolynomialPolicy.load(tmp_path / "policy.json")
    assert policy.weights.shape == (1, 3)
    summary = json.loads((tmp_path / "table.json").read_text())
    assert [r["policy"] for r in summary["table"]] == ["learned", "nhsf", "afpid"]
    assert summary["held_out_seeds"] == [10_000_000_000]
    assert (tmp_path / "learning_curve.png").stat().st_size > 1000


def test_auvsim_learn_refuses_a_scenario_it_cannot_use(tmp_path, capsys):
    assert main(["learn", "path_straight", "--out", str(tmp_path)]) == 2
    assert "needs a steering scenario" in capsys.readouterr().err
