"""Where the faults code can fail (issue 30, item 6), each against hand-worked values: two
faults on one fin together, unequal values on the two fins, a control period that does not
divide the USBL's ping interval, the exact boundaries of every onset and window, the
invalid-sample path of the DVL, and exact counts (never "at least one")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsim.physics import faults as f
from auvsim.physics.navigation_sensors import USBL_UGPS_G2, NavigationSuite

RAD = math.radians


def _faults(**config) -> f.Faults:
    return f.Faults(f.FaultsConfig(**config))


def test_a_rate_limit_and_a_loss_of_effectiveness_on_one_fin_limit_the_command_not_the_force():
    """The servo (rate limit) moves the fin; the damaged fin (effectiveness) gives part of
    its force: the limit acts on the command as commanded, the factor after it."""
    faults = _faults(rate_limits=(f.FinRateLimit("rudder", 0.1),),
                     effectiveness=(f.FinEffectiveness("rudder", 0.5),))  # fmt: skip
    assert faults.actuate(0.0, 0.0, 0.0, 0.0)[0] == 0.0
    out = [faults.actuate(t, 0.2, 0.0, 0.0)[0] for t in (1.0, 2.0, 3.0)]
    assert out == pytest.approx([0.05, 0.1, 0.1], abs=1e-15)  # 0.1, 0.2 rad of servo, halved


def test_unequal_faults_on_the_two_fins_stay_on_their_fins():
    faults = _faults(effectiveness=(f.FinEffectiveness("rudder", 0.3),
                                    f.FinEffectiveness("stern", 0.6)),
                     stuck=(f.StuckFin("stern", 5.0, RAD(-4.0)),),
                     rate_limits=(f.FinRateLimit("rudder", 0.05, onset_s=1.0),))  # fmt: skip
    assert faults.actuate(0.0, 0.2, 0.1, 100.0) == pytest.approx((0.06, 0.06, 100.0))
    # the rudder's limit from 1 s: from 0.2 rad at 0 s it may move 0.05 rad/s
    assert faults.actuate(2.0, -0.2, 0.1, 100.0) == pytest.approx((0.03, 0.06, 100.0))
    # the stern stuck at -4 deg from 5 s: its effectiveness no longer matters; the rudder's
    # limited command goes 0.1 -> -0.05 rad in 3 s (0.05 rad/s), 0.3 of it effective
    assert faults.actuate(5.0, -0.2, 0.3, 100.0) == pytest.approx((-0.015, RAD(-4.0), 100.0))


@pytest.mark.parametrize("period_s", [0.07, 0.3, 0.45])
def test_the_fix_age_under_a_control_period_that_does_not_divide_the_ping_interval(period_s):
    """Pings every second, fixes 0.2 + 0.35 s later; sampled every ``period_s``: the age is
    always the time since the newest fix that has come, computed by hand."""
    faults = _faults(usbl=f.UsblFault(latency_s=0.35))
    latency = USBL_UGPS_G2.processing_latency_s + 0.35
    interval = USBL_UGPS_G2.interval_s
    for k in range(1, 200):
        t = k * period_s
        faults.sample(t)
        arrived = [p * interval + latency for p in range(int(t / interval) + 2)
                   if p * interval + latency <= t + 1e-9]  # fmt: skip
        expected = t - arrived[-1] if arrived else math.inf
        assert faults.usbl_fix_age_s == pytest.approx(expected, abs=1e-9), t


def test_every_onset_and_window_boundary():
    """At an onset the fault is on; a window is [start, end): on at start, off at end."""
    assert f.in_windows(10.0, ((10.0, 20.0),)) and not f.in_windows(20.0, ((10.0, 20.0),))
    assert not f.in_windows(9.999999, ((10.0, 20.0),))
    compass = f.CompassFault(((5.0, RAD(10.0)), (8.0, RAD(-3.0))))
    assert [compass.bias_rad(t) for t in (4.999, 5.0, 7.999, 8.0)] == pytest.approx(
        [0.0, RAD(10.0), RAD(10.0), RAD(-3.0)]
    )
    drift = f.DepthDrift(0.02, onset_s=10.0)
    assert [drift.offset_m(t) for t in (0.0, 10.0, 15.0)] == pytest.approx([0.0, 0.0, 0.1])
    faults = _faults(stuck=(f.StuckFin("rudder", 3.0, 0.1),), thrust_loss=f.ThrustLoss(0.25, 3.0))
    assert faults.actuate(2.999, 0.3, 0.0, 800.0) == (0.3, 0.0, 800.0)
    assert faults.actuate(3.0, 0.3, 0.0, 800.0) == (0.1, 0.0, 600.0)
    dvl = f.DvlFault(dropouts_s=((10.0, 20.0),))
    assert [f.dvl_bottom_lock(dvl, t, 30.0, 2.0) for t in (9.99, 10.0, 19.99, 20.0)] == [
        True, False, False, True]  # fmt: skip


def test_a_usbl_dropout_is_judged_at_the_ping_not_at_the_fix():
    """Pings every second, the transceiver's fix 0.2 s after (2.5 s with the fault's 2.3 s):
    a dropout over [10, 12.1) s loses the pings at 10, 11 and 12 s (the one at 12 s with its
    transceiver fix at 12.2 s, outside the window) and keeps the one at 9 s (whose fix comes
    at 11.5 s, inside it)."""
    fault = f.UsblFault(latency_s=2.3, dropouts_s=((10.0, 12.1),))
    faulty = f.FaultyNavigation(NavigationSuite(3), _faults(usbl=fault))
    faulty.reset()
    got = []
    for k in range(200):
        t = 0.1 * k
        row = {"north_m": 0.0, "east_m": 0.0, "down_m": 10.0, "u_m_s": 2.0, "v_m_s": 0.0,
               "w_m_s": 0.0, "altitude_m": 30.0}  # fmt: skip
        got += faulty.sample(t, row).usbl
    pings = {round(fix.t_s, 6): round(fix.available_s, 6) for fix in got}
    # (the clean fix also waits for the sound to travel: 13 ms here)
    assert pings[9.0] == pytest.approx(11.5, abs=0.05) and 13.0 in pings
    assert not {10.0, 11.0, 12.0} & set(pings)
    assert faulty.faults.counts["usbl_lost_fixes"] == 3


def test_an_invalid_dvl_sample_stays_invalid_and_is_not_counted_as_the_faults():
    """The clean DVL's own invalid samples (out of its range, over no seafloor) pass through
    unchanged: the fault counts only the samples it made invalid, exactly."""
    fault = f.DvlFault(dropouts_s=((2.0, 3.0),))
    faulty = f.FaultyNavigation(NavigationSuite(5), _faults(dvl=fault))
    faulty.reset()
    dvl_times, valid = [], []
    for k in range(60):
        t = 0.1 * k
        altitude = 30.0 if t < 4.0 else 80.0  # beyond the A50's 50 m from 4 s
        row = {"north_m": 0.0, "east_m": 0.0, "down_m": 10.0, "u_m_s": 1.0, "v_m_s": 0.0,
               "w_m_s": 0.0, "altitude_m": altitude}  # fmt: skip
        dvl = faulty.sample(t, row).dvl
        if dvl is not None:
            dvl_times.append(dvl.t_s)
            valid.append(dvl.valid)
            if not dvl.valid:
                assert np.all(np.isnan(dvl.velocity_body_m_s))
    dvl_times, valid = np.array(dvl_times), np.array(valid)
    in_dropout = (dvl_times >= 2.0 - 1e-9) & (dvl_times < 3.0 - 1e-9)
    assert faulty.faults.counts["dvl_unlocked_samples"] == int(in_dropout.sum()) > 0
    assert not valid[in_dropout].any() and not valid[dvl_times >= 4.0].any()
    assert valid[(dvl_times < 2.0) | ((dvl_times >= 3.0) & (dvl_times < 4.0))].all()
