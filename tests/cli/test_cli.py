"""The command line: `auvsim run steering` writes a record and prints a summary."""

from __future__ import annotations

import math
import shlex
import socket

import pytest
from rerun.chunk import RrdReader

from auvsim.cli.main import main
from telemetry.record import RunRecord


def test_run_steering_writes_record_and_summary(tmp_path, capsys):
    assert main(["run", "steering", "--duration", "60", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "final yaw error" in out and "steering.npz" in out
    record = RunRecord.load(tmp_path / "steering.npz")
    assert record.metadata["outcome"] == "completed"
    assert len(record) == 601 and math.isclose(record["t_s"][-1], 60.0)
    # The first desired yaw (30°) is reached by the closed loop within 60 s.
    assert abs(record["yaw_rad"][-1] - math.radians(30)) < math.radians(0.5)


def test_bad_model_path_is_one_line_error(tmp_path, capsys):
    code = main(["run", "steering", "--model", str(tmp_path / "none.xml"), "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "none.xml" in err and "not found" in err and "Traceback" not in err


def test_run_list_prints_the_shipped_scenarios(capsys):
    assert main(["run", "--list"]) == 0
    names = capsys.readouterr().out.split()
    assert {"steering", "steering_wsu10", "robust_case1", "robust_case2"} <= set(names)


def test_unknown_scenario_names_the_nearest(tmp_path, capsys):
    assert main(["run", "steerin", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "steerin" in err and "steering" in err and "Traceback" not in err


def test_bad_rerun_option_says_the_accepted_forms(tmp_path, capsys):
    assert main(["run", "steering", "--rerun", "bogus", "--out", str(tmp_path)]) == 2
    assert "--rerun bogus" in capsys.readouterr().err


def test_diverging_run_keeps_its_record_and_rerun_recording(tmp_path, capsys):
    # A process disturbance of PSD 1e14 (sway force ~ 3e7 N) blows the hull up within
    # seconds; the run must end with exit code 2, one line of error, and both files.
    scenario = tmp_path / "blowup.toml"
    scenario.write_text(
        '[controller]\nkind = "afpid"\n[run]\nduration_s = 100\n'
        '[disturbance.process]\nkind = "band_limited"\npsd = 4e14\n'
    )
    assert main(["run", str(scenario), "--out", str(tmp_path), "--rerun", "save"]) == 2
    assert "diverged" in capsys.readouterr().err
    record = RunRecord.load(tmp_path / "blowup.npz")
    assert record.metadata["outcome"].startswith("SimulationDiverged")
    assert 0 < record["t_s"][-1] < 100
    rows = 0
    for chunk in RrdReader(tmp_path / "blowup.rrd").stream():
        if chunk.entity_path == "/plots/yaw_rad/yaw" and not chunk.is_static:
            rows += chunk.to_record_batch().num_rows
    assert rows == len(record), "the .rrd holds every recorded row of the diverged run"


def test_run_streams_mavlink_to_a_loopback_ground_station(tmp_path):
    from pymavlink.dialects.v20 import common as mavlink

    scenario = tmp_path / "gcs.toml"
    scenario.write_text('[controller]\nkind = "afpid"\n[run]\nduration_s = 3\n')
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(2.0)
        url = f"udpout:127.0.0.1:{gcs.getsockname()[1]}"
        argv = ["run", str(scenario), "--out", str(tmp_path), "--gcs", url, "--speed-factor", "max"]
        assert main(argv) == 0
        parser = mavlink.MAVLink(None)
        messages = []
        for _ in range(200):  # bounded: at most 200 datagrams or a 2 s silence
            try:
                data = gcs.recv(65535)
            except TimeoutError:
                break
            messages += parser.parse_buffer(data) or []
    record = RunRecord.load(tmp_path / "gcs.npz")
    attitude = [m for m in messages if m.get_type() == "ATTITUDE"]
    assert any(m.get_type() == "HEARTBEAT" for m in messages)
    assert len(attitude) >= 20  # 10 Hz of sim time over 3 s
    by_time = {round(t * 1000): y for t, y in zip(record["t_s"], record["yaw_rad"])}
    for m in attitude:
        assert m.yaw == pytest.approx(by_time[m.time_boot_ms], abs=1e-6)


def test_bad_mavlink_url_names_the_accepted_forms(tmp_path, capsys):
    assert main(["run", "steering", "--gcs", "bogus:1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "bogus:1" in err and "udpout:HOST:PORT" in err


def test_gamma_below_gamma_min_is_refused_with_gamma_min(tmp_path, capsys):
    scenario = tmp_path / "tight.toml"
    scenario.write_text("[controller]\ngamma = 0.0001\n")
    assert main(["run", str(scenario), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "[controller]" in err and "gamma_min = 0.0011" in err and "Traceback" not in err


def test_unreachable_rerun_viewer_warns_once_and_the_run_completes(tmp_path, capsys):
    from telemetry.mavlink.transport import free_port

    scenario = tmp_path / "nobody.toml"
    scenario.write_text('[controller]\nkind = "afpid"\n[run]\nduration_s = 5\n')
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"  # nothing listens there
    code = main(["run", str(scenario), "--out", str(tmp_path), "--rerun", "connect", url])
    assert code == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(warned) == 1 and warned[0].startswith("auvsim run: warning: rerun connect")
    record = RunRecord.load(tmp_path / "nobody.npz")
    assert record.metadata["outcome"] == "completed" and len(record) == 51


def test_saved_recording_carries_the_attenuation_ratio_of_the_run(tmp_path):
    import numpy as np

    from auvsim.experiments import steering as experiments

    argv = ["run", "steering", "--duration", "20", "--out", str(tmp_path), "--rerun", "save"]
    assert main(argv) == 0
    record = RunRecord.load(tmp_path / "steering.npz")
    values = []
    for chunk in RrdReader(tmp_path / "steering.rrd").stream():
        if chunk.entity_path == "/plots/attenuation_ratio/R_a" and not chunk.is_static:
            batch = chunk.to_record_batch().to_pydict()
            values += [v[0] for v in batch["Scalars:scalars"]]
    expected = np.nan_to_num(experiments.attenuation(record, 1.0), nan=0.0)
    np.testing.assert_allclose(values, expected, rtol=1e-12)


def test_unwritable_output_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    assert main(["run", "steering", "--duration", "1", "--out", str(blocker)]) == 2
    err = capsys.readouterr().err
    assert "a_file" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["bench", "--steps", "0"], "argument --steps: expected an integer >= 1, got '0'"),
        (["bench", "--repeats", "0"], "argument --repeats: expected an integer >= 1"),
        (["run", "steering", "--rerun-rate", "0"], "argument --rerun-rate: expected a finite"),
        (["run", "steering", "--duration", "inf"], "argument --duration: expected a finite"),
        (["campaign", "steering", "--runs", "0"], "argument --runs: expected an integer >= 1"),
    ],
)
def test_bad_numbers_are_refused_before_anything_runs(argv, message, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_unwritable_out_is_refused_before_the_run(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["run", "steering", "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("auvsim run: error: --out") and "writable" in err
    assert "samples over" not in capsys.readouterr().out  # nothing was run


def test_a_run_too_long_to_record_is_refused_with_the_memory_it_needs(tmp_path, capsys):
    assert main(["run", "steering", "--duration", "1e12", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "GiB in memory" in err and "duration_s <=" in err
    assert not (tmp_path / "steering.npz").exists()


def test_every_command_has_a_description_and_shows_defaults(capsys):
    for command in ("run", "synth", "bench", "campaign", "hil", "sitl", "reproduce", "vehicle"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = capsys.readouterr().out
        assert out.split("\n\n")[1].strip(), f"{command} --help has no description"
        assert "(default:" in out, f"{command} --help shows no defaults"


def test_library_warnings_are_one_line_naming_the_command(tmp_path, capsys):
    # an unreachable MAVLink ground station is a warning, not an error
    code = main(["run", "steering", "--duration", "1", "--out", str(tmp_path),
                 "--gcs", "tcp:127.0.0.1:9"])  # fmt: skip
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "warning" in line]
    assert code == 0 and lines and all(line.startswith("auvsim run: warning:") for line in lines)
    assert ".py:" not in err


def test_learn_options_are_the_ars_settings_with_their_defaults():
    pytest.importorskip("gymnasium")
    import dataclasses

    from auvsim.cli.learn import ARS_OPTIONS
    from auvsim.envs.ars import ArsSettings

    fields = {f.name: f.default for f in dataclasses.fields(ArsSettings)}
    assert {name: default for name, (_, default, _) in ARS_OPTIONS.items()} == fields


def test_the_number_types_accept_their_edges_and_refuse_just_past_them():
    """``--runs 1`` is a campaign of one run; 0 is not; a rate must be > 0; a finite
    number is any but inf and nan (values by the help texts, not by the code)."""
    import argparse

    from auvsim.cli.arguments import finite_float, positive_float, positive_int

    assert positive_int("1") == 1 and positive_float("1e-9") == 1e-9
    assert finite_float("-0.5") == -0.5 and finite_float("0") == 0.0
    refused = [(positive_int, "0"), (positive_int, "-1"), (positive_int, "1.5"),
               (positive_float, "0"), (positive_float, "inf"), (finite_float, "inf"),
               (finite_float, "-inf"), (finite_float, "nan"), (finite_float, "x")]  # fmt: skip
    for kind, text in refused:
        with pytest.raises(argparse.ArgumentTypeError, match=f"got '{text}'$"):
            kind(text)


def test_a_seed_campaigns_resume_command_repeats_every_option_given():
    """The resume line of a seed campaign, written out by hand: every seed option given
    (``--chunk-size`` as typed, not as its attribute name), the Dask address, the format;
    and parsed again it is the same command."""
    from auvsim.cli.campaign import _resume_command
    from auvsim.cli.main import build_parser

    argv = ["campaign", "steering", "--runs", "3", "--seed0", "5", "--duration", "2.5",
            "--chunk-size", "2", "--engine", "dask", "--address", "tcp://127.0.0.1:8786",
            "--workers", "3", "--format", "csv", "--out", "out dir"]  # fmt: skip
    args = build_parser().parse_args(argv)
    want = ("auvsim campaign steering --runs 3 --seed0 5 --duration 2.5 --chunk-size 2 "
            "--address tcp://127.0.0.1:8786 --engine dask --workers 3 --out 'out dir' "
            "--format csv")  # fmt: skip
    assert _resume_command(args) == want
    again = build_parser().parse_args(shlex.split(want)[1:])
    assert vars(again) == vars(args)
    # only what was given: the seed options absent stay absent
    bare = build_parser().parse_args(["campaign", "steering"])
    assert _resume_command(bare) == (
        "auvsim campaign steering --engine process --workers 2 --out campaigns"
    )


def test_the_channel_triples_parse_to_numbers():
    """``--signs``, ``--scales``, ``--pwm-range`` are three numbers each, of their types."""
    from auvsim.cli.main import build_parser
    from auvsim.cli.sitl import _flags

    args = build_parser().parse_args(["sitl", "--signs", "1", "-1", "1", "--scales", "0.5", "1",
                                      "2", "--pwm-range", "1000", "1500", "2000"])  # fmt: skip
    channels = _flags(args).channels
    assert channels.signs == (1.0, -1.0, 1.0) and channels.scales == (0.5, 1.0, 2.0)
    assert channels.pwm_range_us == (1000.0, 1500.0, 2000.0)
    assert all(type(x) is float for x in (*channels.signs, *channels.pwm_range_us))
    assert _flags(build_parser().parse_args(["sitl"])).channels.signs is None
