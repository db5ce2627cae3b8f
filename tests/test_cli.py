"""The command line: `auvsim run steering` writes a record and prints a summary."""

from __future__ import annotations

import math

from auvsim.cli import main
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
