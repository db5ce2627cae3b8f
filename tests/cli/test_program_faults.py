"""The program's own faults (issue 30, item 4), each as a new user met it: a signal ends
every command with the record kept, its place said and one exit-status convention (0
done, 1 autopilot absent, 2 bad input, 130 Ctrl-C, 143 SIGTERM); bad input is one line,
never a traceback; a command that wrote nothing leaves no ``--out``; a default port does
not take another process's packets. Every test here failed before its fix; each is
bounded in time and uses loopback only."""

from __future__ import annotations

import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from auvsim.cli.main import main
from telemetry.record import RunRecord

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}


def one_error_line(err: str) -> str:
    """The single error line of a failed command (and no traceback)."""
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, lines
    return lines[0]


def _start(argv, cwd=None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "auvsim", *argv], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=ENV, cwd=cwd,
    )  # fmt: skip


def _line_containing(stream, text: str, timeout_s: float) -> str:
    """The first line of ``stream`` that contains ``text`` (read by a thread: bounded)."""
    found: list[str] = []

    def read():
        for line in stream:
            if text in line:
                found.append(line)
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout_s)
    assert found, f"no line with {text!r} within {timeout_s} s"
    return found[0]


def _finish(process: subprocess.Popen, timeout_s: float = 60.0) -> tuple[int, str, str]:
    try:
        out, err = process.communicate(timeout=timeout_s)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10)
    return process.returncode, out, err


# ------------------------------------------------------------------------- signals
def test_sigterm_during_run_keeps_the_record_says_where_and_exits_143(tmp_path):
    scenario = tmp_path / "long.toml"  # AFPID: no synthesis, the loop starts at once
    scenario.write_text('[controller]\nkind = "afpid"\n[run]\nduration_s = 600\n')
    out = tmp_path / "out"
    process = _start(["run", str(scenario), "--speed-factor", "1", "--out", str(out)])
    try:
        _line_containing(process.stdout, "Ctrl-C stops it and keeps the record", 120.0)
        process.send_signal(signal.SIGTERM)
    finally:
        code, _, err = _finish(process)
    assert code == 143, err  # before: killed by the signal (-15), nothing printed, no record
    line = one_error_line(err)
    assert "stopped (SIGTERM) at t = " in line
    assert f"the partial record is saved at {out / 'long.npz'}" in line
    record = RunRecord.load(out / "long.npz")
    meta = record.metadata
    assert (meta["outcome"], meta["stopped"], meta["signal"]) == ("interrupted", "signal",
                                                                  "SIGTERM")  # fmt: skip
    assert 0 <= record["t_s"][-1] < 600


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_vehicle_stopped_by_a_signal_exits_128_plus_it(tmp_path, signum, status):
    out = tmp_path / "out"
    process = _start(["vehicle", "--gcs", "udpin:127.0.0.1:0", "--out", str(out)])
    try:
        _line_containing(process.stdout, "Ctrl-C to stop", 120.0)
        process.send_signal(signum)
    finally:
        code, stdout, err = _finish(process)
    assert code == status, err  # before: 0 for both
    assert f"stopped ({signal.Signals(signum).name})" in stdout
    assert RunRecord.load(out / "vehicle.npz").metadata["stopped"] == "signal"


class _RaisesAt:
    """A command source that raises ``error`` at cycle ``k``."""

    channels = ()

    def __init__(self, error, k):
        self.error, self.k = error, k

    def begin(self, core):
        pass

    def command(self, k, state, final):
        from auvsim.runs.core import Command

        if k == self.k:
            raise self.error
        return Command(0.0, 0.0, 0.0)

    def after_step(self, state):
        pass

    def finish(self):
        return {}


@pytest.mark.parametrize("stopped", ["interrupted", "signal"])
def test_an_interrupted_run_says_so_in_stopped_not_duration(tmp_path, stopped):
    from auvsim.errors import Terminated
    from auvsim.runs.core import SteppingCore

    error = KeyboardInterrupt() if stopped == "interrupted" else Terminated(15, "SIGTERM")

    with pytest.raises(KeyboardInterrupt) as caught:
        SteppingCore().run(_RaisesAt(error, 3), 5.0, record_path=tmp_path / "r.npz")
    meta = RunRecord.load(tmp_path / "r.npz").metadata
    assert meta["stopped"] == stopped and meta["outcome"] == "interrupted"  # before: "duration"
    assert len(caught.value.record) == 3
    assert meta.get("signal") == (None if stopped == "interrupted" else "SIGTERM")


# ------------------------------------------------------------------------ tracebacks
def test_rerun_connect_with_a_bad_url_is_one_line_and_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["run", "steering", "--rerun", "connect", "notaurl", "--out", str(out)]
    assert main(argv) == 2  # before: a ValueError traceback after the run
    line = one_error_line(capsys.readouterr().err)
    assert "--rerun connect URL = 'notaurl': expected rerun+http://HOST:PORT/proxy" in line
    assert not out.exists()


def test_a_campaign_spec_naming_a_path_scenario_is_refused_in_one_line(tmp_path, capsys):
    spec = tmp_path / "circle.toml"
    spec.write_text('scenario = "path_circle"\ndesign = "seeds"\nruns = 2\n')
    out = tmp_path / "out"
    assert main(["campaign", str(spec), "--engine", "serial", "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)  # before: AttributeError in the workers
    assert f"{spec}: scenario = 'path_circle': a path-following scenario" in line
    assert not out.exists()


def test_a_malformed_dask_address_is_one_line_and_leaves_nothing(tmp_path, capsys):
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    argv = ["campaign", "steering", "--runs", "2", "--duration", "5", "--engine", "dask",
            "--address", "notanaddress", "--out", str(out)]  # fmt: skip
    assert main(argv) == 2  # before: a 52-line ValueError traceback
    line = one_error_line(capsys.readouterr().err)
    assert "campaign address = 'notanaddress': not a Dask scheduler address" in line
    assert not out.exists()  # before: out/steering/campaign.json and parts/


def test_a_campaign_that_fails_before_any_chunk_leaves_no_out(tmp_path, capsys):
    spec = tmp_path / "negative.toml"  # an added mass below zero: refused by the first run
    spec.write_text(
        'scenario = "steering"\ndesign = "list"\nduration_s = 1.0\n'
        "[parameters]\nadded_mass_Y = { values = [-1e9] }\n"
    )
    out = tmp_path / "out"
    assert main(["campaign", str(spec), "--engine", "serial", "--out", str(out)]) == 2
    assert "added mass must be >= 0" in one_error_line(capsys.readouterr().err)
    assert not out.exists()  # before: out/negative/campaign.json and an empty parts/


def test_a_failed_campaign_keeps_a_directory_it_did_not_create(tmp_path, capsys):
    spec = tmp_path / "negative.toml"
    spec.write_text(
        'scenario = "steering"\ndesign = "list"\nduration_s = 1.0\n'
        "[parameters]\nadded_mass_Y = { values = [-1e9] }\n"
    )
    kept = tmp_path / "out" / "negative"
    kept.mkdir(parents=True)
    assert main(["campaign", str(spec), "--engine", "serial", "--out", str(tmp_path / "out")]) == 2
    capsys.readouterr()
    assert kept.is_dir() and (kept / "campaign.json").exists()  # another user's to resume


def test_missions_refuses_a_start_above_the_surface_and_names_a_bad_waypoint(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["missions", "--depth", "-1", "--out", str(out)]) == 2  # before: flown
    assert "--depth -1.0: expected a start depth >= 0 m" in one_error_line(capsys.readouterr().err)
    assert main(["missions", "--waypoint", "nan,0,5", "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)  # before: "item 0: bad latitude"
    assert "--waypoint 'nan,0,5': expected NORTH,EAST,DEPTH" in line
    assert not out.exists()


def test_a_diverged_run_leaves_no_mujoco_log_in_the_working_directory(
    tmp_path, monkeypatch, capsys
):
    scenario = tmp_path / "blowup.toml"  # PSD 4e14: the hull blows up within seconds
    scenario.write_text(
        '[controller]\nkind = "afpid"\n[run]\nduration_s = 100\n'
        '[disturbance.process]\nkind = "band_limited"\npsd = 4e14\n'
    )
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 2
    assert "diverged" in capsys.readouterr().err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()  # before: MuJoCo's QACC warning there


# ------------------------------------------------------------------- ports and --out
def test_vehicle_that_cannot_bind_leaves_no_out(tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 0))
        port = held.getsockname()[1]
        out = tmp_path / "out"
        argv = ["vehicle", "--gcs", f"udpin:127.0.0.1:{port}", "--out", str(out)]
        assert main(argv) == 2
    assert "cannot listen on udpin:127.0.0.1" in one_error_line(capsys.readouterr().err)
    assert not out.exists()  # before: out/vehicle.tlog, empty


def test_two_udp_listeners_cannot_share_a_port():
    from telemetry.mavlink.transport import MavlinkBindError, Transport, parse_url

    first = Transport(parse_url("udpin:127.0.0.1:0"))
    try:  # before: SO_REUSEADDR let the second bind, and each datagram went to one of them
        with pytest.raises(MavlinkBindError, match="Address already in use"):
            Transport(parse_url(f"udpin:127.0.0.1:{first.local_port}"))
    finally:
        first.close()


def _servo(frame_count: int, pwm=(1500,) * 16, frame_rate: int = 400) -> bytes:
    return struct.pack("<HHI16H", 18458, frame_rate, frame_count, *pwm)


def test_sitl_takes_neither_garbage_nor_a_sitl_flying_elsewhere_as_its_autopilot(tmp_path):
    out = tmp_path / "out"
    argv = ["sitl", "--autopilot", "udpin:127.0.0.1:0", "--startup-timeout", "3",
            "--out", str(out)]  # fmt: skip
    process = _start(argv)
    try:
        line = _line_containing(process.stdout, "sitl: listening on udp:", 120.0)
        port = int(line.split("udp:127.0.0.1:")[1].split()[0])
        # another program's datagrams of a servo packet's size and magic (PWM 0x4141 =
        # 16705 us), truncated ones, and a SITL at frame 50 000: flying with another backend
        bad = [_servo(0, (0x4141,) * 16), _servo(0)[:39], b"\x1aH" + b"\0" * 70,
               _servo(0, frame_rate=60000)]  # fmt: skip
        foreign = [_servo(50_000 + k) for k in range(5)]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            for datagram in bad + foreign:
                sender.sendto(datagram, ("127.0.0.1", port))
    finally:
        code, stdout, err = _finish(process)
    assert code == 1, (stdout, err)  # before: 0 and a run summary, lockstepped with a stranger
    assert "no SITL packet" in stdout
    assert "4 UDP packet(s) ignored as no ArduPilot servo packet" in stdout
    assert "5 servo packet(s) ignored from a SITL already flying" in stdout
    meta = RunRecord.load(out / "sitl.npz").metadata
    assert (meta["bad_packets"], meta["foreign_packets"], meta["replies"]) == (4, 5, 0)
    json.dumps(meta["world"])  # the metadata is still plain JSON


def test_sitl_endpoint_serves_only_its_first_sender():
    from telemetry.autopilots.ardupilot_json import JsonSitlEndpoint

    with (
        JsonSitlEndpoint("127.0.0.1", 0, timeout_s=2.0) as endpoint,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ours,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as theirs,
    ):
        ours.bind(("127.0.0.1", 0))
        theirs.bind(("127.0.0.1", 0))
        ours.sendto(_servo(0), ("127.0.0.1", endpoint.port))
        packet, sender = endpoint.receive()
        assert sender == ours.getsockname() and endpoint.peer == sender
        for k in range(3):
            theirs.sendto(_servo(k), ("127.0.0.1", endpoint.port))
        ours.sendto(_servo(1), ("127.0.0.1", endpoint.port))
        with pytest.warns(RuntimeWarning, match="this run serves the SITL at"):
            packet, sender = endpoint.receive()
        assert (packet.frame_count, sender) == (1, ours.getsockname())
        assert (endpoint.foreign_packets, endpoint.bad_packets) == (3, 0)
