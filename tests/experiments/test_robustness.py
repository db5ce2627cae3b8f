"""Robustness campaigns: specs, sampling, perturbed plants, resumable Parquet results."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from auvsim.errors import ConfigError
from auvsim.experiments.campaign import (
    SUMMARY_METRICS,
    done_chunks,
    run_campaign,
    sensitivity,
    summarise,
    write_figures,
)
from auvsim.physics.linearize import straight_flight
from auvsim.physics.vehicle import Vehicle, load_vehicle
from auvsim.scenarios.campaign_spec import (
    load_campaign_spec,
    parse_campaign_spec,
    plant_params,
    sample,
)

REPO = Path(__file__).resolve().parents[2]

SMALL = """
scenario = "steering"
runs = 8
chunk_size = 2
duration_s = 40.0
[parameters]
C_Nr = { relative = 0.2 }
added_mass_Y = { distribution = "normal", sigma_relative = 0.05 }
current_speed_m_s = { low = 0.0, high = 0.3 }
initial_yaw_deg = { low = -10.0, high = 10.0 }
gamma = { values = [1.0, 1.5] }
"""


def _spec(text: str = SMALL):
    return parse_campaign_spec(text, "spec.toml")[0]


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("runs = 4\n[parameters]\nC_Nrr_typo = { relative = 0.1 }", ["C_Nrr_typo", "C_Nrr"]),
        ("runs = 4\n[parameters]\nC_Nr = { low = 2.0, high = 1.0 }", ["C_Nr", "empty range"]),
        ("runs = 4\n[parameters]\nC_Nr = { values = [] }", ["C_Nr", "empty range"]),
        ("runs = 4\n[parameters]\ncurrent_speed_m_s = { relative = 0.1 }",
         ["current_speed_m_s", "empty range"]),
        ("runs = 0\n[parameters]\nC_Nr = { relative = 0.1 }", ["runs", "N >= 1"]),
        ("runs = -3", ["runs", "N >= 1"]),
        ("[parameters]\nC_Nr = { relative = 0.1 }", ["runs", "required"]),
        ("runs = 2\nrunz = 3", ["runz", "runs"]),
        ("runs = 2\n[parameters]\nC_Nr = { relative = 0.1, sigma = 1.0 }", ["C_Nr", "exactly one"]),
        ("design = 'grid'\n[parameters]\nC_Nr = { relative = 0.1 }", ["C_Nr", "points"]),
    ],
)  # fmt: skip
def test_spec_errors_name_the_key(text, words):
    with pytest.raises(ConfigError) as err:
        parse_campaign_spec(text, "bad.toml")
    for word in words:
        assert word in str(err.value)
    assert "bad.toml" in str(err.value)


def test_latin_hypercube_puts_one_run_in_each_stratum():
    spec = _spec(SMALL.replace("runs = 8", "runs = 50"))
    rows = sample(spec)
    nominal = load_vehicle().params["C_Nr"]
    low, high = sorted((0.8 * nominal, 1.2 * nominal))
    x = np.array([r["C_Nr"] for r in rows])
    strata = np.floor((x - low) / (high - low) * 50).astype(int)
    assert sorted(strata) == list(range(50))  # the LHS property, per dimension
    assert [r["noise_seed"] for r in rows] == list(range(50))
    assert {r["gamma"] for r in rows} == {1.0, 1.5}
    assert sample(spec) == rows  # same seed, same design


def test_grid_is_the_cartesian_product():
    text = """design = "grid"
[parameters]
C_Nr = { relative = 0.1, points = 3 }
order = { values = [1, 2] }"""
    spec = _spec(text)
    rows = sample(spec)
    assert spec.runs == 6 and len(rows) == 6
    nominal = load_vehicle().params["C_Nr"]
    assert sorted({round(r["C_Nr"], 9) for r in rows}) == sorted(
        round(v, 9) for v in (0.9 * nominal, nominal, 1.1 * nominal)
    )
    assert [r["order"] for r in rows] == [1, 2] * 3


def test_ten_percent_on_c_nr_is_ten_percent_on_the_yaw_damping_of_f_s():
    # F_s[r, r] = C_Nr u0 / (I_z - N_rdot) (paper eq. 5 linearised): linear in C_Nr
    vehicle = load_vehicle()
    row = {"run": 0, "C_Nr": 1.1 * vehicle.params["C_Nr"]}
    perturbed = Vehicle(vehicle.model, plant_params(row, vehicle.params), vehicle.path)
    names = ["v", "r", "yaw"]
    f0 = straight_flight(vehicle).block(names)
    f1 = straight_flight(perturbed).block(names)
    assert f1[1, 1] / f0[1, 1] == pytest.approx(1.1, rel=1e-6)
    assert f1[0, 0] == pytest.approx(f0[0, 0], rel=1e-9)  # sway damping untouched
    assert f1[1, 0] == pytest.approx(f0[1, 0], rel=1e-9)


def test_added_mass_is_applied_on_top_of_the_rigid_body():
    vehicle = load_vehicle()
    params = plant_params({"run": 0, "added_mass_Y": 1000.0}, vehicle.params)
    assert params["m_minus_Y_vdot_kg"] == pytest.approx(vehicle.params.mass_kg + 1000.0)
    with pytest.raises(ConfigError, match="added_mass_Y"):
        plant_params({"run": 3, "added_mass_Y": -1.0}, vehicle.params)


def _assert_identical(a, b) -> None:
    assert a.schema.equals(b.schema)
    for name in a.column_names:  # NaN == NaN here (diverged_at_s of completed runs)
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        np.testing.assert_array_equal(np.array(x, dtype=float), np.array(y, dtype=float), name)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole")
    path = run_campaign(_spec(), out)
    return pq.read_table(path)


def test_results_have_one_row_per_run(uninterrupted, tmp_path):
    rows = uninterrupted.to_pylist()
    assert [r["run"] for r in rows] == list(range(8))
    assert not any(r["diverged"] for r in rows)
    assert all(r["yaw_mse_rad2"] > 0 for r in rows)
    summary = summarise(rows)
    assert summary["runs"] == 8 and summary["failure_rate"] == 0.0
    lo, hi = summary["failure_rate_ci95"]
    assert lo == 0.0 and 0.2 < hi < 0.45  # Wilson: 0 of 8 is still up to ~32 %
    # independent: the MSE cannot be negative, so its interval is the log-scale t one,
    # mean exp(± t s / (sqrt(n) mean)), t_0.975(7) = 2.3646 (tables)
    x = np.array([r["yaw_mse_rad2"] for r in rows])
    factor = np.exp(2.3646 * x.std(ddof=1) / (np.sqrt(8) * x.mean()))
    a, b = summary["metrics"]["yaw_mse_rad2"]["mean_ci95"]
    assert a == pytest.approx(x.mean() / factor, rel=1e-4)
    assert b == pytest.approx(x.mean() * factor, rel=1e-4)
    paths = write_figures(rows, ["C_Nr", "gamma"], tmp_path)
    assert [p.name for p in paths] == ["histograms.png", "envelope.png", "sensitivity.png"]
    assert all(len(r["yaw_error_trace_rad"]) == 41 for r in rows)  # 40 s at 1 s, both ends
    assert all(p.stat().st_size > 1000 for p in paths)


def test_sensitivity_is_the_rank_correlation():
    rows = [{"diverged": False, "p": float(i), **dict.fromkeys(SUMMARY_METRICS, float(i) ** 3)}
            for i in range(10)]  # fmt: skip
    rows[0]["yaw_mse_rad2"] = 1e9  # one outlier: ranks 1..9 then the largest
    rho = sensitivity(rows, ["p"])["p"]
    assert rho["rudder_max_deg"] == pytest.approx(1.0)  # monotonic, not linear
    # Spearman of ranks [9, 0, 1, ..., 8] with [0..9]: 1 - 6 sum(d^2) / (n (n^2 - 1))
    d = np.array([9, 0, 1, 2, 3, 4, 5, 6, 7, 8]) - np.arange(10)
    assert rho["yaw_mse_rad2"] == pytest.approx(1 - 6 * np.sum(d**2) / (10 * 99))


def test_a_killed_campaign_resumes_with_no_run_lost_or_repeated(tmp_path, uninterrupted):
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(SMALL, encoding="utf-8")
    out_root = tmp_path / "campaigns"
    out = out_root / "small"
    command = [sys.executable, "-m", "auvsim", "campaign", str(spec_file), "--engine",
               "serial", "--out", str(out_root)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen(command, cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 60
    while not (out / "parts").is_dir() or not done_chunks(out):
        assert process.poll() is None, "the campaign ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=10)
    k = len(done_chunks(out))
    assert 1 <= k < 4, "killed after k of 4 chunks"
    assert not (out / "results.parquet").exists()
    restarted = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True,
                               timeout=120)  # fmt: skip
    assert restarted.returncode == 0, restarted.stderr
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 8
    assert table.column("run").to_pylist() == list(range(8))
    _assert_identical(table, uninterrupted)  # bit-identical to the uninterrupted campaign


def test_a_directory_of_another_spec_is_refused(tmp_path):
    run_campaign(_spec(), tmp_path, stop_after_chunks=1)
    other = _spec(SMALL.replace("seed", "seed").replace("runs = 8", "runs = 6"))
    with pytest.raises(ConfigError, match="another spec"):
        run_campaign(other, tmp_path)


def test_dask_with_a_worker_killed_mid_task_gives_the_serial_table(tmp_path, uninterrupted):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None,
    )  # fmt: skip
    killed: list[str] = []
    stop = threading.Event()

    def kill_a_busy_worker() -> None:
        with distributed.Client(cluster) as client:
            pids = client.run(os.getpid)  # worker address -> process id
            deadline = time.monotonic() + 60
            while not stop.is_set() and time.monotonic() < deadline:
                busy = [w for w, keys in client.processing().items()
                        if any("auvsim-chunk" in str(k) for k in keys) and w in pids]  # fmt: skip
                if busy:
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.append(busy[0])
                    return
                time.sleep(0.005)

    killer = threading.Thread(target=kill_a_busy_worker)
    try:
        killer.start()
        path = run_campaign(_spec(), tmp_path, engine="dask", address=cluster.scheduler_address)
    finally:
        stop.set()
        killer.join(timeout=30)
        cluster.close()
    assert killed, "no worker was caught with a chunk in progress"
    _assert_identical(pq.read_table(path), uninterrupted)


def test_the_cli_refuses_runs_beside_a_spec(tmp_path, capsys):
    from auvsim.cli.main import main

    spec_file = tmp_path / "s.toml"
    spec_file.write_text(SMALL, encoding="utf-8")
    assert main(["campaign", str(spec_file), "--runs", "3", "--out", str(tmp_path)]) == 2
    assert "--runs" in capsys.readouterr().err


def test_a_scenario_path_is_relative_to_the_spec_file(tmp_path):
    (tmp_path / "quiet.toml").write_text(
        "[run]\nduration_s = 20.0\n[disturbance.process]\nkind = 'none'\n"
        "[disturbance.measurement]\nkind = 'none'\n",
        encoding="utf-8",
    )
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text('scenario = "quiet.toml"\nruns = 2\n', encoding="utf-8")
    spec, scenario = load_campaign_spec(spec_file)
    assert scenario.run.duration_s == 20.0 and scenario.disturbance.process.kind == "none"
    rows = pq.read_table(run_campaign(spec, tmp_path / "out")).to_pylist()
    # no noise, no varied parameter: both runs are the same nominal run
    assert rows[0]["yaw_mse_rad2"] == rows[1]["yaw_mse_rad2"] > 0


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path):
    pytest.importorskip("distributed")
    from telemetry.mavlink.transport import free_port

    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    with pytest.raises(ConfigError, match="no Dask scheduler answered"):
        run_campaign(_spec(), tmp_path, engine="dask", address=address, connect_timeout_s=2.0)
