"""The fleet split over worker processes: row for row the one-process fleet and N singles."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from auvsim.envs.spaces import ActionError  # noqa: E402
from auvsim.envs.split import SplitVectorEnv  # noqa: E402
from auvsim.errors import ConfigError  # noqa: E402
from tests.envs.test_vector import _assert_rows_equal, _singles, _vector  # noqa: E402

ENV = {"episode_s": 4.0, "termination": {"yaw_error_deg": 40.0}}


@pytest.mark.parametrize("autoreset", [True, False])
def test_a_split_fleet_is_the_one_process_fleet_and_n_single_environments(autoreset):
    seeds, steps = [3, 4, 9, 10, 11], 95  # 3 + 2 vehicles; the hard turn on vehicle 2
    split = _vector(seeds, steps, autoreset, make=partial(SplitVectorEnv, workers=2), **ENV)
    whole = _vector(seeds, steps, autoreset, **ENV)
    for k, (a, b) in enumerate(zip(split, whole, strict=True)):
        for x, y in zip(a, b, strict=True):  # bit for bit: the vehicles are independent
            np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
    ended = _assert_rows_equal(split, _singles(seeds, steps, autoreset, **ENV))
    assert ended.min() >= 1
    terminated = np.array([row[2] for row in split])
    assert terminated[:, 2].any() and not terminated[:, 0].any()


def test_seeds_masks_and_errors_cross_the_workers():
    venv = SplitVectorEnv(3, workers=2, episode_s=5.0)
    try:
        first, info = venv.reset(seed=7)
        assert info["seed"].tolist() == [7, 8, 9]
        for _ in range(10):
            moved, *_ = venv.step(np.zeros((3, 1)))
        obs, info = venv.reset(seed=[0, 8, 9], options={"reset_mask": [False, True, True]})
        np.testing.assert_array_equal(obs[1:], first[1:])  # vehicle 2 is in worker 1
        np.testing.assert_array_equal(obs[0], moved[0])
        with pytest.raises(ActionError, match="vehicle 2's rudder_rad = -2 rad is outside"):
            venv.step(np.array([[0.0], [0.0], [-2.0]]))
        obs, reward, *_ = venv.step(np.zeros((3, 1)))  # the workers go on after an error
        assert obs.shape == (3, 3) and reward.shape == (3,)
    finally:
        venv.close()


def test_what_a_split_fleet_cannot_do_is_refused_in_the_parent():
    with pytest.raises(ConfigError, match="workers = 3: expected an integer from 1 to"):
        SplitVectorEnv(2, workers=3)
    with pytest.raises(ConfigError, match="needs a steering scenario"):
        SplitVectorEnv(2, workers=1, scenario="path_straight")


def test_the_every_core_bench_times_each_way_at_a_small_n():
    from auvsim.bench.fleet import every_core

    rates = every_core(n=4, workers=2, duration_s=0.6, rounds=1)
    ways = {"bare", "closed loop", "vector env", "vector env, 2 workers",
            "campaign, serial chunk", "campaign, 2 workers", "capacity"}  # fmt: skip
    assert ways <= set(rates)
    assert rates["capacity"] == 2 * rates["bare"]
    assert all(np.isfinite(r) and r > 0 for r in rates.values())  # no speed is asserted


def test_a_reset_mask_restarts_exactly_its_vehicles_whichever_worker_holds_them():
    """Mask [T, F, F, T] over two workers of two: each worker must get its own slice (a
    mask shifted by one vehicle restarts vehicle 2 instead of 3, or neither)."""
    venv = SplitVectorEnv(4, workers=2, episode_s=5.0)
    try:
        first, _ = venv.reset(seed=7)
        for _ in range(10):
            moved, *_ = venv.step(np.zeros((4, 1)))
        assert not np.array_equal(moved, first)
        obs, info = venv.reset(seed=7, options={"reset_mask": [True, False, False, True]})
        for i, restarted in enumerate([True, False, False, True]):
            np.testing.assert_array_equal(obs[i], (first if restarted else moved)[i], f"{i}")
        assert info["seed"].tolist() == [7, 8, 9, 10]
    finally:
        venv.close()


def test_a_worker_that_dies_is_named_with_the_vehicles_it_held():
    """``os._exit(n_w)`` as the entry point: worker 0 of 3 vehicles over 2 holds vehicles
    0 and 1 and exits with code 2 (its number of vehicles)."""
    with pytest.raises(RuntimeError, match=r"worker 0 \(vehicles 0 to 1\) exited with code 2$"):
        SplitVectorEnv(3, workers=2, entry_point="os:_exit")
