"""Campaigns: the seed sampler, how a row becomes a vehicle, engines, resume, Ctrl-C.

The references are independent of the engine: a plain ``run_scenario`` of the same seed,
inputs computed by hand from a row, and a campaign run without interruption.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from auvsim.cli.main import main
from auvsim.errors import ConfigError
from auvsim.experiments.campaign import (
    designs_made,
    done_chunks,
    process_pool,
    run_campaign,
    setups_for,
)
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs import metrics
from auvsim.runs.compose import run_scenario
from auvsim.runs.metrics import METRICS, VALUE_METRICS
from auvsim.scenarios.campaign_spec import (
    parse_campaign_spec,
    run_inputs,
    sample,
    seed_campaign_spec,
)
from auvsim.scenarios.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]


def _short(name: str = "robust_case2", seconds: float = 30.0):
    scenario = load_scenario(name)
    return replace(scenario, run=replace(scenario.run, duration_s=seconds))


def _seeds(runs=3, seed0=3, chunk_size=2, name="robust_case2", seconds=30.0):
    return seed_campaign_spec(name, runs, seed0=seed0, duration_s=seconds,
                              chunk_size=chunk_size)[0]  # fmt: skip


def _rows(path) -> list[dict]:
    return pq.read_table(path).to_pylist()


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    return _rows(run_campaign(_seeds(), tmp_path_factory.mktemp("serial"), engine="serial"))


def test_the_seed_sampler_is_seed0_plus_run():
    spec = _seeds(runs=5, seed0=7)
    assert spec.design == "seeds" and spec.names == ()
    assert sample(spec) == [{"run": i, "noise_seed": 7 + i} for i in range(5)]


def test_a_run_is_the_scenario_run_of_that_seed(serial):
    # independent: the metrics recomputed from a plain run_scenario of seed 4 (the fleet
    # evaluates the same law vectorised: equal to rounding, not bit for bit)
    record = run_scenario(_short(), seed=4, vehicle=load_vehicle())
    run = serial[1]
    assert run["noise_seed"] == 4 and not run["diverged"]
    mse = metrics.yaw_mse(record["yaw_rad"], record["yaw_desired_rad"])
    assert run["yaw_mse_rad2"] == pytest.approx(mse, rel=1e-12)
    assert run["rudder_max_deg"] == pytest.approx(
        math.degrees(np.abs(record["rudder_rad"]).max()), rel=1e-12
    )


@pytest.mark.parametrize("engine", ["process", "dask"])
def test_every_engine_gives_the_serial_results(serial, engine, tmp_path):
    if engine == "dask":
        pytest.importorskip("distributed")
    other = _rows(run_campaign(_seeds(), tmp_path, engine=engine, workers=2))
    for a, b in zip(serial, other, strict=True):
        assert a["noise_seed"] == b["noise_seed"]
        for name in METRICS:
            assert a[name] == b[name] or (math.isnan(a[name]) and math.isnan(b[name])), name


def test_a_diverging_seed_is_a_result_not_a_failure(tmp_path):
    scenario = tmp_path / "wild.toml"
    scenario.write_text(
        "[run]\nduration_s = 100.0\n[disturbance.process]\nkind = 'band_limited'\npsd = 1e14\n",
        encoding="utf-8",
    )
    spec = seed_campaign_spec(scenario, 1)[0]
    (row,) = _rows(run_campaign(spec, tmp_path / "out"))
    assert row["diverged"] and 0 < row["diverged_at_s"] < 100.0
    assert all(math.isnan(row[m]) for m in VALUE_METRICS)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["diverged"] == 1 and summary["failure_rate"] == 1.0


def test_cli_writes_the_table_and_the_summary(tmp_path, capsys):
    argv = ["campaign", "robust_case1", "--runs", "2", "--duration", "20", "--engine",
            "serial", "--format", "csv", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    assert "2 of 2 runs completed" in capsys.readouterr().out
    body = json.loads((tmp_path / "robust_case1" / "campaign.json").read_text())
    assert body["design"] == "seeds" and body["runs"] == 2
    csv = (tmp_path / "robust_case1" / "results.csv").read_text().splitlines()
    assert csv[0].startswith("run,noise_seed,yaw_mse_rad2") and len(csv) == 3
    assert [line.split(",")[1] for line in csv[1:]] == ["0", "1"]
    summary = json.loads((tmp_path / "robust_case1" / "summary.json").read_text())
    assert summary["runs"] == 2 and summary["metrics"]["yaw_mse_rad2"]["n"] == 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"engine": "spark"}, "expected one of serial, process, dask"),
        ({"workers": 0}, "workers = 0"),
        ({"address": "tcp://127.0.0.1:1", "engine": "process"}, "only the dask engine"),
        ({"results_format": "xlsx"}, "expected parquet or csv"),
    ],
)
def test_bad_campaign_input(kwargs, message, tmp_path):
    with pytest.raises(ConfigError, match=message):
        run_campaign(_seeds(runs=1), tmp_path, **kwargs)


def test_no_seed_is_refused():
    with pytest.raises(ConfigError, match="runs = 0"):
        seed_campaign_spec("robust_case1", 0)


def test_unreachable_dask_scheduler_is_a_clear_error(tmp_path):
    pytest.importorskip("distributed")
    from telemetry.mavlink.transport import free_port

    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    with pytest.raises(ConfigError, match="no Dask scheduler answered"):
        run_campaign(_seeds(runs=1), tmp_path, engine="dask", address=address,
                     connect_timeout_s=2.0)  # fmt: skip


def test_path_scenarios_are_refused(tmp_path, capsys):
    assert main(["campaign", "path_circle", "--out", str(tmp_path)]) == 2
    assert "a path-following scenario (it has a [path] table)" in capsys.readouterr().err


def test_engine_has_choices(capsys):
    with pytest.raises(SystemExit):
        main(["campaign", "steering", "--engine", "spark"])
    assert "invalid choice: 'spark'" in capsys.readouterr().err


def test_help_describes_both_forms_and_prints_each_default_once(capsys):
    with pytest.raises(SystemExit):
        main(["campaign", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "noise seed" in text and "campaign spec" in text and "Latin hypercube" in text
    for option in ("--runs", "--seed0", "--engine", "--workers", "--format", "--out"):
        after = text.split(option, 2)[-1].split(" --")[0]  # the option's own help
        assert after.count("default") <= 1, (option, after)
    assert "(default: None)" not in text


# ------------------------------------------------------------------- a row -> a vehicle


def test_a_row_becomes_the_vehicle_inputs_computed_by_hand():
    scenario = load_scenario("steering")
    vehicle = load_vehicle()
    row = {"run": 0, "noise_seed": 41, "C_Nr": 1.1 * vehicle.params["C_Nr"],
           "added_mass_Y": 1000.0, "speed_m_s": 1.5, "current_speed_m_s": 0.3,
           "current_direction_deg": 120.0, "initial_east_m": -4.0, "initial_yaw_deg": 10.0,
           "gamma": 1.5}  # fmt: skip
    given = run_inputs(row, scenario, vehicle.params)
    # 0.3 m/s towards 120 deg clockwise from north: north 0.3 cos 120 = -0.15,
    # east 0.3 sin 120 = 0.3 sqrt(3)/2 = 0.259808, no vertical component: an ocean current
    current = given.ocean.current
    assert (current.speed_m_s, current.direction_rad) == (0.3, math.radians(120.0))
    assert given.ocean.uniform_current_ned_m_s == pytest.approx(
        (-0.15, 0.3 * math.sqrt(3) / 2, 0.0), abs=1e-15
    )
    assert given.position_ned_m == (0.0, -4.0, 0.0)  # north and down from [start]
    assert given.yaw_rad == pytest.approx(10.0 * math.pi / 180.0, abs=1e-15)
    assert given.speed_m_s == 1.5 and given.noise_seed == 41
    assert (given.order, given.wsu, given.gamma) == (2, 1.0, 1.5)  # order, wsu: scenario's
    assert given.params["C_Nr"] == row["C_Nr"]
    assert given.params["C_Yv"] == vehicle.params["C_Yv"]  # not sampled: nominal
    assert given.params["m_minus_Y_vdot_kg"] == pytest.approx(vehicle.params.mass_kg + 1000.0)
    # and the fleet's setup is what run_inputs says
    (setup,) = setups_for([row], scenario, vehicle)
    assert setup.current_ned_m_s == given.ocean.uniform_current_ned_m_s  # the fleet's form
    assert setup.ocean is None and setup.noise_seed == 41
    assert setup.position_ned_m == given.position_ned_m and setup.yaw_rad == given.yaw_rad
    assert setup.speed_m_s == 1.5 and setup.wsu == 1.0 and setup.params["C_Nr"] == row["C_Nr"]


def test_a_current_towards_east_is_the_ned_vector_0_1_0():
    given = run_inputs({"run": 0, "noise_seed": 0, "current_speed_m_s": 0.2,
                        "current_direction_deg": 90.0}, load_scenario("steering"),
                       load_vehicle().params)  # fmt: skip
    assert given.ocean.uniform_current_ned_m_s == pytest.approx((0.0, 0.2, 0.0), abs=1e-15)


def test_an_unsampled_row_keeps_the_scenario_start(tmp_path):
    path = tmp_path / "start.toml"
    path.write_text("[start]\nposition_ned_m = [5.0, -3.0, 2.0]\nyaw_deg = 15.0\n", "utf-8")
    given = run_inputs({"run": 0, "noise_seed": 0}, load_scenario(path), load_vehicle().params)
    assert given.position_ned_m == (5.0, -3.0, 2.0)
    assert given.yaw_rad == pytest.approx(math.radians(15.0))
    assert given.ocean is None  # still water


def test_a_listed_values_design_takes_row_i_of_every_list():
    text = ("design = 'list'\n[parameters]\nspeed_m_s = { values = [1.5, 2.0, 2.5] }\n"
            "noise_seed = { values = [7, 8, 9] }\n")  # fmt: skip
    spec = parse_campaign_spec(text, "list.toml")[0]
    rows = sample(spec)
    assert spec.runs == 3
    assert [(r["speed_m_s"], r["noise_seed"]) for r in rows] == [(1.5, 7), (2.0, 8), (2.5, 9)]
    with pytest.raises(ConfigError, match="lists of one length"):
        parse_campaign_spec(text.replace("[7, 8, 9]", "[7, 8]"), "list.toml")


def test_afpid_runs_singly_with_the_record_metrics(tmp_path):
    # afpid has state: each row is a plain run_scenario of its seed (independent reference)
    path = tmp_path / "afpid.toml"
    path.write_text("[run]\nduration_s = 20.0\n[controller]\nkind = 'afpid'\n", "utf-8")
    rows = _rows(run_campaign(seed_campaign_spec(path, 2, seed0=5)[0], tmp_path / "out"))
    scenario = load_scenario(path)
    for row in rows:
        record = run_scenario(scenario, seed=row["noise_seed"])
        limit = scenario.controller.fin_limit_rad
        want = metrics.steering_metrics(record, wsu=1.0, limit_rad=limit, dt_s=0.1, yaw0_rad=0.0)
        for name in VALUE_METRICS:
            assert row[name] == want[name], name
    assert rows[0]["yaw_mse_rad2"] != rows[1]["yaw_mse_rad2"]  # the seeds differ


# ------------------------------------------------------------------- resume, Ctrl-C

SMALL = """
scenario = "steering"
runs = 8
chunk_size = 2
duration_s = 40.0
[parameters]
C_Nr = { relative = 0.2 }
current_speed_m_s = { low = 0.0, high = 0.3 }
initial_yaw_deg = { low = -10.0, high = 10.0 }
"""


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole")
    spec = parse_campaign_spec(SMALL, "small.toml")[0]
    return out, pq.read_table(run_campaign(spec, out))


def _assert_identical(a, b) -> None:
    assert a.schema.equals(b.schema)
    for name in a.column_names:  # NaN == NaN here (diverged_at_s of completed runs)
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        np.testing.assert_array_equal(np.array(x, dtype=float), np.array(y, dtype=float), name)


def test_resume_with_a_chunk_missing_in_the_middle(whole, tmp_path):
    # as an out-of-order engine leaves it: chunks 0, 2, 3 on disk, 1 not
    source, table = whole
    out = tmp_path / "gap"
    out.mkdir()
    shutil.copy(source / "campaign.json", out / "campaign.json")
    shutil.copytree(source / "parts", out / "parts")
    (out / "parts" / "chunk-00001.parquet").unlink()
    kept = {p.name: p.stat().st_mtime_ns for p in (out / "parts").iterdir()}
    assert done_chunks(out) == {0, 2, 3}
    spec = parse_campaign_spec(SMALL, "small.toml")[0]
    path = run_campaign(spec, out, engine="process", workers=2)
    _assert_identical(pq.read_table(path), table)
    assert done_chunks(out) == {0, 1, 2, 3}
    for name, mtime in kept.items():  # only the missing chunk was run
        assert (out / "parts" / name).stat().st_mtime_ns == mtime


@pytest.fixture(scope="module")
def whole12(tmp_path_factory):
    spec = parse_campaign_spec(SMALL.replace("runs = 8", "runs = 12"), "small.toml")[0]
    return pq.read_table(run_campaign(spec, tmp_path_factory.mktemp("whole12")))


@pytest.mark.parametrize("engine", ["serial", "process", "dask"])
def test_ctrl_c_keeps_the_finished_chunks_and_says_how_to_resume(whole12, tmp_path, engine):
    if engine == "dask":
        pytest.importorskip("distributed")
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(SMALL.replace("runs = 8", "runs = 12"), encoding="utf-8")
    out = tmp_path / "campaigns" / "small"
    command = [sys.executable, "-m", "auvsim", "campaign", str(spec_file), "--engine", engine,
               "--workers", "2", "--out", str(tmp_path / "campaigns")]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    # its own process group, which gets the SIGINT, as a terminal's Ctrl-C reaches the
    # command and every worker process it started
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    process = subprocess.Popen(command, cwd=REPO, env=env, start_new_session=True, **pipes)
    deadline = time.monotonic() + 120
    while not (out / "parts").is_dir() or not done_chunks(out):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "WARNING" not in stderr, stderr
    lines = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip()]
    # the progress line (rewritten in place with "\r", once per finished chunk), then the one
    # line that says it all
    assert len(lines) >= 2 and all("runs/s" in line for line in lines[:-1]), stderr
    assert lines[-1].startswith("auvsim campaign: interrupted; "), stderr
    kept = len(done_chunks(out))
    assert 1 <= kept < 6 and f"{kept} of 6 chunks kept in {out}" in lines[-1]
    resume = lines[-1].split("resume with: ", 1)[1]
    assert resume.startswith("auvsim campaign ") and str(spec_file) in resume
    assert not (out / "results.parquet").exists()
    again = subprocess.run([sys.executable, "-m", "auvsim", *shlex.split(resume)[1:]], cwd=REPO,
                           env=env, capture_output=True, text=True, timeout=180)  # fmt: skip
    assert again.returncode == 0, again.stderr
    table = pq.read_table(out / "results.parquet")
    assert table.column("run").to_pylist() == list(range(12))
    _assert_identical(table, whole12)  # as the same spec run without interruption


def test_latin_hypercube_has_one_sample_per_stratum_in_every_dimension():
    # McKay, Beckman and Conover (1979): each of the n equal-probability strata of every
    # dimension holds exactly one sample; checked through each parameter's own CDF
    from scipy.stats import norm

    text = """runs = 40
seed = 11
[parameters]
C_Yv = { relative = 0.2 }
current_speed_m_s = { low = 0.0, high = 0.3 }
added_mass_N = { distribution = "normal", sigma = 50.0, mean = 400.0 }
initial_yaw_deg = { low = -10.0, high = 10.0 }
"""
    spec = parse_campaign_spec(text, "lhs.toml")[0]
    rows = sample(spec)
    nominal = load_vehicle().params["C_Yv"]
    low, high = sorted((0.8 * nominal, 1.2 * nominal))
    cdfs = {
        "C_Yv": lambda x: (x - low) / (high - low),
        "current_speed_m_s": lambda x: x / 0.3,
        "added_mass_N": lambda x: norm.cdf((x - 400.0) / 50.0),
        "initial_yaw_deg": lambda x: (x + 10.0) / 20.0,
    }
    for name, cdf in cdfs.items():
        u = np.array([cdf(r[name]) for r in rows])
        assert sorted(np.floor(u * 40).astype(int)) == list(range(40)), name
    other = sample(replace(spec, seed=12))
    assert [r["C_Yv"] for r in other] != [r["C_Yv"] for r in rows]  # the seed decides


# ------------------------------------------------------------- fleets split over cores


def test_a_fleet_split_over_two_processes_gives_the_single_fleet_results(tmp_path):
    # the reference: the 8 vehicles as one fleet (one MjModel of 8 bodies) in this process;
    # the candidate: the same rows as 2 fleets of 4 on a pool of 2 processes (each worker
    # steps a model of 4 bodies). The vehicles of a fleet are independent free bodies, so
    # each vehicle's floating-point operations do not depend on its neighbours: bit-identical.
    one = parse_campaign_spec(SMALL.replace("chunk_size = 2", "chunk_size = 8"), "one.toml")[0]
    two = parse_campaign_spec(SMALL.replace("chunk_size = 2", "chunk_size = 4"), "two.toml")[0]
    reference = pq.read_table(run_campaign(one, tmp_path / "one", engine="serial"))
    split = pq.read_table(run_campaign(two, tmp_path / "two", engine="process", workers=2))
    assert done_chunks(tmp_path / "two") == {0, 1}
    _assert_identical(split, reference)


def test_a_kept_pool_runs_campaign_after_campaign_and_stays_open(tmp_path):
    spec = parse_campaign_spec(SMALL.replace("runs = 8", "runs = 4"), "small.toml")[0]
    with process_pool(2) as pool:
        first = pq.read_table(run_campaign(spec, tmp_path / "a", engine="process", pool=pool))
        second = pq.read_table(run_campaign(spec, tmp_path / "b", engine="process", pool=pool))
        assert pool.apply(designs_made) <= 1  # kept workers: at most one design each
    _assert_identical(first, second)
    with pytest.raises(ConfigError, match="only the process engine takes one"):
        run_campaign(spec, tmp_path / "c", engine="serial", pool=pool)


def test_a_dask_worker_designs_each_law_once_across_tasks_and_campaigns(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = parse_campaign_spec(SMALL, "small.toml")[0]  # 4 chunks (tasks) of 2 runs
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
    )  # fmt: skip
    with cluster, distributed.Client(cluster) as client:
        address = cluster.scheduler_address
        assert set(client.run(designs_made).values()) == {0}
        first = pq.read_table(run_campaign(spec, tmp_path / "a", engine="dask", address=address))
        after_first = client.run(designs_made)
        second = pq.read_table(run_campaign(spec, tmp_path / "b", engine="dask", address=address))
        after_second = client.run(designs_made)
    # one controller setting: each worker that ran a chunk designed its law once (without
    # the worker-level memo every one of the 4 tasks would design it)
    assert sum(after_first.values()) in (1, 2) and max(after_first.values()) == 1
    assert after_second == after_first  # the second campaign designed nothing
    _assert_identical(first, second)


def test_the_10k_study_is_the_shipped_robustness_spec_at_10000_runs():
    from auvsim.scenarios.campaign_spec import load_campaign_spec

    folder = REPO / "auvsim" / "scenarios" / "campaigns"
    base = load_campaign_spec(folder / "robustness.toml")[0]
    big = load_campaign_spec(folder / "robustness_10k.toml")[0]
    assert (big.runs, big.chunk_size, big.timestep_s) == (10_000, 500, 0.05)
    same = ("scenario", "design", "seed", "noise_seed0", "duration_s", "parameters")
    assert [getattr(big, k) for k in same] == [getattr(base, k) for k in same]


# ------------------------------------------------------------------- the physics step


def test_timestep_s_replaces_the_scenario_step_and_is_recorded(tmp_path):
    spec, scenario = parse_campaign_spec("timestep_s = 0.05\n" + SMALL, "step.toml")
    assert spec.timestep_s == 0.05 and scenario.run.timestep_s == 0.05
    assert scenario.run.control_period_s == 0.1  # the scenario's, unchanged
    default = parse_campaign_spec(SMALL, "small.toml")
    assert default[0].timestep_s is None and default[1].run.timestep_s == 0.01
    assert spec.digest != default[0].digest  # the step decides the results
    short = spec.text.replace("runs = 8", "runs = 2").replace("duration_s = 40.0",
                                                              "duration_s = 5.0")  # fmt: skip
    path = run_campaign(parse_campaign_spec(short, "step.toml")[0], tmp_path)
    body = json.loads((tmp_path / "campaign.json").read_text())
    assert (body["timestep_s"], body["control_period_s"]) == (0.05, 0.1)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["timing"]["timestep_s"] == 0.05
    assert len(_rows(path)) == 2


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("0.03", r"step.toml: timestep_s: control_period_s = 0.1 is not an integer multiple "
                 r"of the physics timestep_s = 0.03"),
        ("0.2", "step.toml: timestep_s: control_period_s = 0.1 is not an integer multiple"),
        ("-0.01", r"step.toml: timestep_s = -0.01: expected > 0"),
        ("'fast'", r"step.toml: timestep_s = 'fast': expected a finite number"),
    ],
)  # fmt: skip
def test_a_bad_timestep_s_names_the_key(value, message):
    with pytest.raises(ConfigError, match=message):
        parse_campaign_spec(f"timestep_s = {value}\n" + SMALL, "step.toml")


def test_resuming_at_another_step_is_refused(tmp_path):
    short = SMALL.replace("runs = 8", "runs = 2").replace("duration_s = 40.0", "duration_s = 5.0")
    spec = parse_campaign_spec(short, "small.toml")[0]
    assert run_campaign(spec, tmp_path, engine="serial", stop_after_chunks=0) is None
    other = parse_campaign_spec("timestep_s = 0.05\n" + short, "small.toml")[0]
    with pytest.raises(ConfigError, match=r"timestep_s = 0.01 s; this spec runs at 0.05 s"):
        run_campaign(other, tmp_path)


def test_a_spec_without_timestep_s_keeps_the_digest_it_had_before_the_key():
    """Folders of campaigns started before ``timestep_s`` existed still resume: the digest
    of the shipped robustness spec as the code at commit ee447e1 computed it."""
    from auvsim.scenarios.campaign_spec import load_campaign_spec

    spec, _ = load_campaign_spec(REPO / "auvsim" / "scenarios" / "campaigns" / "robustness.toml")
    assert spec.timestep_s is None
    assert spec.digest == "9ab69cc9a6a5bb6b3f287d1bcf8e00cbc7bb67b2c99a6e671efb63346e3e813f"


def test_process_pool_workers_ignore_ctrl_c_from_birth():
    """A Ctrl-C that reaches a worker while it still imports (before the pool's initializer
    runs; seconds under load) neither kills it nor prints its traceback: the pool's workers
    inherit SIGINT ignored. Regression: CI's Ctrl-C test caught a worker's spawn_main
    traceback."""
    import multiprocessing

    before = {p.pid for p in multiprocessing.active_children()}
    pool = process_pool(2)
    try:
        workers = {p.pid for p in multiprocessing.active_children()} - before
        assert len(workers) == 2
        for pid in workers:
            os.kill(pid, signal.SIGINT)  # spawned an instant ago: still in its imports
        assert pool.map(abs, [-1, -2, -3]) == [1, 2, 3]
        # a worker killed by the signal would have been replaced by one with a new pid
        assert {p.pid for p in multiprocessing.active_children()} - before == workers
    finally:
        pool.close()
        pool.join()
