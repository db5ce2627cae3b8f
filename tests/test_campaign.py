"""Monte Carlo campaigns: the same seed gives the same result on every engine."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from auvsim.cli.main import main
from auvsim.errors import ConfigError
from auvsim.experiments import analysis
from auvsim.experiments.campaign import METRICS, Campaign, run_campaign, run_one
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.scenario_run import run_scenario
from auvsim.scenarios.scenario import load_scenario


def _short(name: str = "robust_case2", seconds: float = 30.0):
    scenario = load_scenario(name)
    return replace(scenario, run=replace(scenario.run, duration_s=seconds))


@pytest.fixture(scope="module")
def serial():
    return run_campaign(_short(), [3, 4, 5], engine="serial")


def test_a_run_is_the_scenario_run_of_that_seed(serial):
    # independent: the metrics recomputed from a plain run_scenario of seed 4
    record = run_scenario(_short(), seed=4, vehicle=load_vehicle())
    run = serial.runs[1]
    assert run["seed"] == 4 and run["outcome"] == "completed"
    mse = analysis.yaw_mse(record["yaw_rad"], record["yaw_desired_rad"])
    assert run["yaw_mse_rad2"] == mse
    assert run["rudder_max_deg"] == math.degrees(np.abs(record["rudder_rad"]).max())


@pytest.mark.parametrize("engine", ["process", "dask"])
def test_every_engine_gives_the_serial_results(serial, engine):
    if engine == "dask":
        pytest.importorskip("distributed")
    other = run_campaign(_short(), [3, 4, 5], engine=engine, workers=2)
    assert other.engine == engine
    for a, b in zip(serial.runs, other.runs, strict=True):
        assert a["seed"] == b["seed"]
        for name in METRICS:
            assert a[name] == b[name], (engine, a["seed"], name)


def test_statistics_are_those_of_the_completed_runs():
    runs = [
        {"seed": 0, "outcome": "completed", **dict(zip(METRICS, (1.0, 2.0, 3.0, 4.0)))},
        {"seed": 1, "outcome": "completed", **dict(zip(METRICS, (3.0, 2.0, 5.0, 0.0)))},
        {"seed": 2, "outcome": "diverged at t = 1.0 s", **dict.fromkeys(METRICS, math.nan)},
    ]
    stats = Campaign("x", "serial", runs, 0.0).statistics()
    mse = stats["yaw_mse_rad2"]
    assert mse["mean"] == 2.0 and mse["min"] == 1.0 and mse["max"] == 3.0
    assert mse["std"] == pytest.approx(math.sqrt(2.0))  # sample std of (1, 3)
    # Student t, 1 degree of freedom: t_0.975(1) = 12.7062 (any t table), not the normal 1.96
    assert mse["ci95"] == pytest.approx(12.7062 * math.sqrt(2.0) / math.sqrt(2), rel=1e-5)
    single = Campaign("x", "serial", runs[:1], 0.0).statistics()["yaw_mse_rad2"]
    assert single["mean"] == 1.0 and math.isnan(single["ci95"])


def test_a_diverging_seed_is_a_result_not_a_failure():
    scenario = _short("steering", 100.0)
    process = replace(scenario.disturbance.process, psd=1e14)
    scenario = replace(scenario, disturbance=replace(scenario.disturbance, process=process))
    run = run_one(scenario, 0)
    assert run["outcome"].startswith("diverged at t =")
    assert all(math.isnan(run[m]) for m in METRICS)


def test_cli_writes_json_and_csv(tmp_path, capsys):
    argv = ["campaign", "robust_case1", "--runs", "2", "--duration", "20", "--engine",
            "serial", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    assert "2 of 2 runs completed" in capsys.readouterr().out
    body = json.loads((tmp_path / "robust_case1" / "campaign.json").read_text())
    assert [r["seed"] for r in body["runs"]] == [0, 1]
    csv = (tmp_path / "robust_case1" / "campaign.csv").read_text().splitlines()
    assert csv[0].startswith("seed,outcome,yaw_mse_rad2") and len(csv) == 3


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"seeds": []}, "at least one seed"),
        ({"engine": "spark"}, "expected one of serial, process, dask"),
        ({"workers": 0}, "workers = 0"),
        ({"address": "tcp://127.0.0.1:1", "engine": "process"}, "only the dask engine"),
    ],
)
def test_bad_campaign_input(kwargs, message):
    args = {"seeds": [0], **kwargs}
    with pytest.raises(ConfigError, match=message):
        run_campaign(_short(), **args)


def test_unreachable_dask_scheduler_is_a_clear_error():
    pytest.importorskip("distributed")
    from telemetry.mavlink.transport import free_port

    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    with pytest.raises(ConfigError, match="no Dask scheduler answered"):
        run_campaign(_short(), [0], engine="dask", address=address, connect_timeout_s=2.0)


def test_path_scenarios_are_refused(tmp_path, capsys):
    assert main(["campaign", "path_circle", "--out", str(tmp_path)]) == 2
    assert "a path-following scenario (it has a [path] table)" in capsys.readouterr().err
