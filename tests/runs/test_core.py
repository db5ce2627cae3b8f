"""The one stepping core (auvsim.runs.core) driven by command sources written here: its
cycle order, the end of a run, restarts, and the SITL source's duplicate-frame branch."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from auvsim.errors import ConfigError
from auvsim.physics import inertial_sensors
from auvsim.physics.simulator import Simulator
from auvsim.physics.start import VehicleStart
from auvsim.runs.core import Command, SteppingCore
from auvsim.runs.sitl import SitlExchange
from telemetry.autopilots.ardupilot_json import ServoPacket, SitlTimeoutWarning, SubMixer
from telemetry.record import RunRecord
from telemetry.step_profile import StepProfile


class Scripted:
    """A source that commands a constant thrust and counts what the core asks of it."""

    channels = ("k",)

    def __init__(self, stop_at=None, restart_at=None):
        self.calls, self.after, self.stop_at, self.restart_at = [], [], stop_at, restart_at
        self.begun = self.finished = False

    def begin(self, core):
        self.begun = True

    def command(self, k, state, final):
        self.calls.append((k, state.time_s, final))
        return Command(0.0, 0.0, 100.0, values=(k,), stop="scripted" if k == self.stop_at
                       else None, restart=k == self.restart_at)  # fmt: skip

    def after_step(self, state):
        self.after.append(state.time_s)

    def finish(self):
        self.finished = True
        return {"scripted": True}


def test_rows_are_states_before_each_step_and_the_last_is_at_the_duration():
    sim = Simulator(timestep_s=0.01, control_period_s=0.1)
    source = Scripted()
    record = SteppingCore(sim, VehicleStart((0, 0, 5.0), 0.3, 1.5)).run(source, 1.0)
    t = record["t_s"]
    assert len(t) == 11 and t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    assert [c[2] for c in source.calls] == [False] * 10 + [True]  # only the last is final
    assert source.after == pytest.approx(t[1:])  # after_step sees each new state
    assert record["k"].tolist() == list(range(11))
    assert record["down_m"][0] == 5.0 and record["yaw_rad"][0] == pytest.approx(0.3)
    assert record["u_m_s"][0] == pytest.approx(1.5)
    assert record.metadata["stopped"] == "duration" and record.metadata["scripted"]
    assert source.begun and source.finished


def test_a_source_can_stop_and_restart_the_run():
    sim = Simulator(timestep_s=0.01, control_period_s=0.1)
    record = SteppingCore(sim).run(Scripted(stop_at=4, restart_at=3), 10.0)
    # k = 3 restarts at t = 0 (the row is the start again), k = 4 is recorded and ends it.
    assert record["t_s"].tolist() == pytest.approx([0.0, 0.1, 0.2, 0.0, 0.1])
    assert record.metadata["stopped"] == "scripted"


def test_should_stop_and_bad_duration():
    core = SteppingCore(Simulator())
    record = core.run(Scripted(), None, should_stop=lambda: True)
    assert len(record["t_s"]) == 0 and record.metadata["stopped"] == "signal"
    with pytest.raises(ConfigError, match="duration_s = -1"):
        core.run(Scripted(), -1.0)


def test_the_record_is_kept_when_the_source_fails(tmp_path):
    class Failing(Scripted):
        def command(self, k, state, final):
            if k == 3:
                raise ConfigError("source broke")
            return super().command(k, state, final)

    source = Failing()
    with pytest.raises(ConfigError) as caught:
        SteppingCore(Simulator()).run(source, 5.0, record_path=tmp_path / "r.npz")
    assert len(caught.value.record["t_s"]) == 3 and source.finished
    assert (tmp_path / "r.npz").exists()


class ScriptedSitlEndpoint:
    """The JsonSitlEndpoint interface, packets from a list, replies kept."""

    address, port, timeout_s, drained, bad_packets = ("127.0.0.1", 0), 0, 0.1, 0, 0

    def __init__(self, frame_counts):
        pwm = (1500,) * 16
        self.queue = [ServoPacket(400, count, pwm) for count in frame_counts]
        self.sent = []
        self.profile = StepProfile()

    @property
    def replies(self):
        return len(self.sent)

    def receive_latest(self, timeout_s):
        return (self.queue.pop(0), ("127.0.0.1", 9)) if self.queue else None

    def reply(self, data, address):
        self.sent.append(json.loads(data))


def test_sitl_source_skips_a_duplicate_frame_without_reply():
    # Frames 0, 1, a re-send of 1, 2, then silence (the JsonSitlEndpoint stand-in).
    endpoint = ScriptedSitlEndpoint([0, 1, 1, 2])
    source = SitlExchange(endpoint, SubMixer(), inertial_sensors.OFF, 0, 1.0)
    sim = Simulator(timestep_s=1 / 400, control_period_s=1 / 400)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        record = SteppingCore(sim).run(source, None)
    assert [w.category for w in caught] == [SitlTimeoutWarning]
    meta = record.metadata
    assert (meta["duplicates"], meta["frames"], meta["end"]) == (1, 3, "sitl silent")
    assert record["frame_count"].tolist() == [0, 1, 2, 2]  # the last row: the fail-safe
    assert record["sitl_link_ok"].tolist() == [1, 1, 1, 0]
    # One reply per new frame, each one physics step (1/400 s) later than the one before.
    stamps = [frame["timestamp"] for frame in endpoint.sent]
    assert np.diff(stamps) == pytest.approx([1 / 400, 1 / 400]) and len(stamps) == 3
    assert math.isclose(stamps[0], 1 / 400)


def test_the_readme_command_source_runs_on_the_core(tmp_path, monkeypatch):
    """The docs' own command source (docs/python-api.md's block), run as written."""
    page = Path(__file__).resolve().parents[2] / "docs" / "python-api.md"
    readme = page.read_text(encoding="utf-8")
    block = next(b for b in readme.split("```python\n")[1:] if "class ConstantTurn" in b)
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(block.split("```")[0], "docs/python-api.md", "exec"), scope)
    record = RunRecord.load(tmp_path / "turn.npz")
    assert record.metadata["law"] == "constant turn" and record["t_s"][-1] == pytest.approx(60)
    assert np.all(record["rudder_cmd_rad"] == math.radians(5.0))
    # positive rudder: negative yaw moment (docs/design.md §2), so the heading falls from 0.5 rad
    assert record["yaw_rad"][0] == pytest.approx(0.5) and record["yaw_rad"][-1] < 0.0
    assert record["down_m"][0] == 10.0
