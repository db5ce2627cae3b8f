"""Bad input and interruption, tried as a new user would (issue 16, item 7): each ends in
one line naming what is wrong and what was expected, the right exit status, nothing lost,
and no empty ``--out`` left behind. Every test is bounded in time."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from auvsim.cli.main import main
from telemetry.record import RunRecord

REPO = Path(__file__).resolve().parents[2]


def one_error_line(err: str) -> str:
    """The single error line of a failed command (and no traceback)."""
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, lines
    return lines[0]


def refused(argv, capsys) -> str:
    """Run ``argv``, which argparse must refuse (exit 2); its last stderr line."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


# ------------------------------------------------------------------ vehicle --mission FILE
@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("none.plan", None, "none.plan: no such file; expected a QGroundControl .plan or a QGC"),
        ("bad.plan", "{bad", "bad.plan: not a QGroundControl plan"),
        ("list.plan", '{"mission": 3}', "list.plan: not a QGroundControl plan"),
        ("bad.txt", "hello\n", "bad.txt: first line must be 'QGC WPL 110'"),
        ("short.wpl", "QGC WPL 110\n0\t1\t0\t16\n", "short.wpl:2: expected 12 fields"),
    ],
)
def test_a_missing_or_malformed_mission_file_is_one_line(tmp_path, capsys, name, text, message):
    mission = tmp_path / name
    if text is not None:
        mission.write_text(text)
    out = tmp_path / "out"
    code = main(["vehicle", "--mission", str(mission), "--duration", "1", "--out", str(out)])
    assert code == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("auvsim vehicle: error: --mission") and message in line
    assert not out.exists(), "a failed command leaves no empty --out behind"


def test_a_mission_that_is_a_directory_is_named(tmp_path, capsys):
    assert main(["vehicle", "--mission", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "a directory; expected a QGroundControl .plan" in one_error_line(capsys.readouterr().err)


# --------------------------------------------------------------- --rerun save to a bad path
@pytest.mark.parametrize("where", ["below_a_file", "a_directory"])
def test_rerun_save_to_an_unwritable_path_is_refused_before_the_run(tmp_path, capsys, where):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a directory")
    target = {"below_a_file": blocker / "x.rrd", "a_directory": tmp_path}[where]
    out = tmp_path / "out"
    argv = ["run", "steering", "--duration", "1", "--out", str(out), "--rerun", "save"]
    assert main([*argv, str(target)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith(f"auvsim run: error: --rerun save {target}")
    expected = {"below_a_file": "is a file; expected a directory", "a_directory": "a directory"}
    assert expected[where] in line
    assert not out.exists(), "nothing ran, nothing was created"


def test_a_recording_that_fails_to_write_says_where_the_record_is(tmp_path, capsys, monkeypatch):
    from auvsim.experiments import steering

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(steering, "write_recording", disk_full)
    argv = ["run", "steering", "--duration", "1", "--out", str(tmp_path), "--rerun", "save"]
    assert main(argv) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "cannot write the recording" in line and "No space left" in line
    assert f"the record is saved at {tmp_path / 'steering.npz'}" in line
    assert RunRecord.load(tmp_path / "steering.npz").metadata["outcome"] == "completed"


# ---------------------------------------------------------------------------- Ctrl-C in run
def test_ctrl_c_in_run_says_where_the_partial_record_is_and_exits_130(tmp_path):
    scenario = tmp_path / "long.toml"  # AFPID: no synthesis, the loop starts at once
    scenario.write_text('[controller]\nkind = "afpid"\n[run]\nduration_s = 600\n')
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "auvsim", "run", str(scenario), "--speed-factor", "1"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}
    process = subprocess.Popen([*argv, "--out", str(out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    try:
        banner = _read_line_within(process.stdout, 120.0)
        assert "Ctrl-C stops it and keeps the record" in banner  # the loop is running
        time.sleep(1.0)  # ~1 s of simulated time at 1x
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10)
    err = process.stderr.read()
    assert code == 130
    line = one_error_line(err)
    assert "interrupted at t = " in line
    assert f"the partial record is saved at {out / 'long.npz'}" in line
    record = RunRecord.load(out / "long.npz")
    assert record.metadata["outcome"] == "interrupted" and 0 < record["t_s"][-1] < 600


def _read_line_within(stream, timeout_s: float) -> str:
    """One line of ``stream`` (a thread reads it, so that the test cannot hang)."""
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.append(stream.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    assert lines, f"no output within {timeout_s} s"
    return lines[0]


# -------------------------------------------------------------- sitl / hil: no autopilot
def test_sitl_that_never_heard_sitl_exits_1_with_its_record(tmp_path, capsys):
    argv = ["sitl", "--autopilot", "udpin:127.0.0.1:0", "--startup-timeout", "0.3"]
    assert main([*argv, "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "sitl: error: no SITL packet on udp:127.0.0.1:" in out
    assert "within --startup-timeout 0.3 s" in out and "record saved to" in out
    assert RunRecord.load(tmp_path / "sitl.npz").metadata["sitl_address"] is None


def test_hil_connect_timeout_is_named_alone(tmp_path, capsys):
    line = refused(["hil", "--connect-timeout", "-1", "--out", str(tmp_path)], capsys)
    assert "argument --connect-timeout: expected a finite number > 0, got '-1'" in line
    assert "--origin" not in line and "--gps-rate" not in line


@pytest.mark.parametrize("command", ["hil", "sitl"])
def test_a_port_out_of_range_is_called_that(tmp_path, capsys, command):
    scheme = {"hil": "tcpin", "sitl": "udpin"}[command]
    out = tmp_path / "out"
    assert main([command, "--autopilot", f"{scheme}:127.0.0.1:70000", "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--autopilot" in line and "port 70000: expected 1..65535" in line
    assert not out.exists()


def test_a_bad_url_in_a_scenario_file_names_the_file(tmp_path, capsys):
    scenario = tmp_path / "far.toml"
    scenario.write_text('[autopilot]\nkind = "ardusub"\nurl = "udpout:127.0.0.1:9002"\n')
    assert main(["sitl", str(scenario), "--out", str(tmp_path)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "far: [autopilot] url 'udpout:127.0.0.1:9002': expected udpin:HOST:PORT" in line


def test_bad_origin_is_named(tmp_path, capsys):
    assert main(["hil", "--origin", "95", "0", "0", "--out", str(tmp_path)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "--origin 95 0 0: expected latitude -90..90" in line


def test_speed_factor_with_hitl_is_refused(tmp_path, capsys):
    assert main(["hil", "--hitl", "--speed-factor", "4", "--out", str(tmp_path)]) == 2
    assert "a board runs in real time" in one_error_line(capsys.readouterr().err)


# ------------------------------------------------------------ vehicle: where it sends
def test_the_vehicle_banner_names_the_ground_station_it_sends_to(tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:  # a listening GCS
        gcs.bind(("127.0.0.1", 0))
        port = gcs.getsockname()[1]
        argv = ["vehicle", "--gcs", f"udpout:127.0.0.1:{port}", "--duration", "1"]
        assert main([*argv, "--speed-factor", "max", "--out", str(tmp_path)]) == 0
    banner = capsys.readouterr().out.splitlines()[0]
    assert f"INFANTE on MAVLink udpout:127.0.0.1:{port} (sending to the ground station" in banner
    assert "as fast as possible" in banner


def test_the_vehicle_banner_names_the_port_it_listens_on(tmp_path, capsys):
    argv = ["vehicle", "--gcs", "udpin:127.0.0.1:0", "--duration", "1", "--speed-factor", "max"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    banner = capsys.readouterr().out.splitlines()[0]
    port = int(banner.split("udpin:127.0.0.1:")[1].split()[0])
    assert port > 0 and "(listening)" in banner


# ------------------------------------------------------------------------ --out left empty
def test_a_failed_command_leaves_no_empty_out_directory(tmp_path, capsys):
    out = tmp_path / "new" / "deeper"
    assert main(["run", "steerin", "--out", str(out)]) == 2
    assert "did you mean" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    assert main(["run", "--list", "--out", str(out)]) == 0  # wrote nothing: no directory
    assert not (tmp_path / "new").exists()


def test_an_existing_out_directory_is_kept(tmp_path, capsys):
    assert main(["run", "steerin", "--out", str(tmp_path)]) == 2
    assert tmp_path.is_dir()


def test_a_failed_run_keeps_the_out_it_wrote_into(tmp_path, capsys):
    out = tmp_path / "out"
    scenario = tmp_path / "blowup.toml"  # diverges within seconds (test_cli.py)
    scenario.write_text(
        '[controller]\nkind = "afpid"\n[run]\nduration_s = 100\n'
        '[disturbance.process]\nkind = "band_limited"\npsd = 4e14\n'
    )
    assert main(["run", str(scenario), "--out", str(out)]) == 2
    assert (out / "blowup.npz").is_file()
