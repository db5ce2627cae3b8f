"""Run recorder and record files."""

from __future__ import annotations

import numpy as np
import pytest

from telemetry.record import RecordBuffer, RunRecord


def test_recorder_grows_and_round_trips(tmp_path):
    recorder = RecordBuffer(["a_m", "b_rad"], capacity=2)
    for i in range(5):  # forces two doublings
        recorder.append(0.1 * i, [i, -i])
    recorder.append(0.5, {"b_rad": -5.0, "a_m": 5.0})
    record = recorder.to_record({"seed": 3})
    np.testing.assert_array_equal(record["a_m"], np.arange(6.0))
    np.testing.assert_array_equal(record["b_rad"], -np.arange(6.0))
    loaded = RunRecord.load(record.save(tmp_path / "r.npz"))
    assert loaded.metadata == {"seed": 3}
    for name in record.names:
        np.testing.assert_array_equal(loaded[name], record[name])


def test_buffered_rows_keep_their_order_bits_and_count_across_blocks():
    rng = np.random.default_rng(4)
    values = rng.normal(size=(3 * RecordBuffer.BLOCK + 7, 3)) * 10.0 ** rng.integers(-300, 300, 3)
    recorder = RecordBuffer(["a", "b", "c"], capacity=3)
    for k, row in enumerate(values):
        if k % 100 == 50:  # a row by name between the buffered ones
            recorder.append(float(k), dict(zip("abc", row.tolist(), strict=True)))
        elif k % 2:
            recorder.append(float(k), tuple(row.tolist()))
        else:
            recorder.append(float(k), row.tolist())
        assert len(recorder) == k + 1
    record = recorder.to_record()
    assert np.array_equal(record["t_s"], np.arange(len(values), dtype=float))
    assert np.array_equal(np.column_stack([record[c] for c in "abc"]), values)


def test_bad_rows_and_channels_are_named():
    recorder = RecordBuffer(["a_m", "b_rad"])
    with pytest.raises(KeyError, match="b_rad"):
        recorder.append(0.0, {"a_m": 1.0})
    with pytest.raises(ValueError, match=r"row at t = 0.5 s has 3 values, expected 2"):
        recorder.append(0.5, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="duplicate"):
        RecordBuffer(["x", "x"])
    with pytest.raises(KeyError, match=r"no channel 'c'.*a_m"):
        recorder.to_record()["c"]
    with pytest.raises(ValueError, match="different lengths"):
        RunRecord({"t_s": np.zeros(2), "a": np.zeros(3)})
