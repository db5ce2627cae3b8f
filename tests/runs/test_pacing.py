"""The start of a run (auvsim.physics.start.VehicleStart) and real-time pacing
(auvsim.runs.pacing.Pacer) on a fake clock."""

from __future__ import annotations

import math

import pytest

from auvsim.physics.simulator import Simulator
from auvsim.physics.start import VehicleStart
from auvsim.runs.pacing import Pacer


def test_start_options_and_pacer():
    sim = Simulator()
    state, command = VehicleStart((0, 0, 7.0), math.radians(30), 2.0, at_rest=True).reset(sim)
    assert state.position_ned_m[2] == 7.0 and state.nu[0] == 0.0 and command == (0, 0, 0)
    assert state.euler_rad[2] == pytest.approx(math.radians(30))
    _, command = VehicleStart(speed_m_s=2.0).reset(sim)
    assert command[2] > 0  # trim thrust
    wall = [0.0]
    slept = []

    def sleep(dt):
        slept.append(dt)
        wall[0] += dt

    pacer = Pacer(4.0, clock=lambda: wall[0], sleep=sleep)
    pacer.rebase(10.0)
    pacer.wait(12.0)  # 2 s of sim time at 4x: 0.5 s of wall time
    assert wall[0] == pytest.approx(0.5)
    wall[0] += 1.0  # the loop stalled for 1 s: no sleep, and no catching up afterwards
    assert pacer.wait(13.0) == 0.0
    assert pacer.wait(14.0) == pytest.approx(0.25)  # paced at 4x from where it is
    assert Pacer(None).wait(100.0) == 0.0
    with pytest.raises(ValueError, match="speed factor"):
        Pacer(0.0)
