"""Vehicle faults (issue 30, item 1): the pure models against hand-worked values, the
``[faults]`` table's errors, and what a hull does under each fault in MuJoCo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsim.errors import ConfigError
from auvsim.physics import faults as f
from auvsim.physics.navigation_sensors import DVL_A50, USBL_UGPS_G2, NavigationSuite
from auvsim.runs.compose import compose_run, compose_vehicle
from auvsim.scenarios.faults_table import faults_with, parse_faults
from auvsim.scenarios.scenario import parse_scenario

RAD = math.radians


def _faults(**config) -> f.Faults:
    return f.Faults(f.FaultsConfig(**config))


# ------------------------------------------------------------------------ actuators
def test_a_stuck_fin_holds_its_angle_from_onset_whatever_is_commanded():
    faults = _faults(stuck=(f.StuckFin("rudder", 5.0, RAD(10.0)),))
    assert faults.actuate(4.9, 0.3, -0.2, 800.0) == (0.3, -0.2, 800.0)
    for t_s, command in ((5.0, -0.7), (6.3, 0.7), (100.0, 0.0)):
        assert faults.actuate(t_s, command, -0.2, 800.0) == (RAD(10.0), -0.2, 800.0)


def test_a_stuck_fin_without_an_angle_stays_where_it_was_at_onset():
    faults = _faults(stuck=(f.StuckFin("stern", 2.0),))
    faults.actuate(1.9, 0.0, 0.4, 0.0, fins_rad=(0.0, 0.123))  # not yet: the fin moves on
    assert faults.actuate(2.0, 0.0, 0.4, 0.0, fins_rad=(0.0, 0.25))[1] == 0.25
    assert faults.actuate(9.0, 0.0, -0.4, 0.0, fins_rad=(0.0, -0.1))[1] == 0.25


def test_a_rate_limit_moves_the_command_by_rate_times_the_elapsed_time():
    # unequal intervals (a SITL frame rate that does not divide the physics rate)
    faults = _faults(rate_limits=(f.FinRateLimit("rudder", 0.1, onset_s=0.0),))
    times = [0.0, 0.0025, 0.01, 0.1, 0.35, 2.0, 10.0]
    out = [faults.actuate(t, 0.5, 0.0, 0.0)[0] for t in times]
    expected = [0.5]  # the first command passes: there is nothing to limit from
    faults.reset()
    out = [faults.actuate(0.0, 0.0, 0.0, 0.0)[0]] + [
        faults.actuate(t, 0.5, 0.0, 0.0)[0] for t in times[1:]
    ]
    expected = [0.0]
    for a, b in zip(times, times[1:], strict=False):
        expected.append(min(0.5, expected[-1] + 0.1 * (b - a)))
    assert out == pytest.approx(expected, abs=1e-15)
    assert out[-1] == 0.5 and out[4] == pytest.approx(0.035)
    assert faults.actuate(10.1, -0.5, 0.0, 0.0)[0] == pytest.approx(0.49)  # and back down


def test_loss_of_effectiveness_and_thrust_loss_scale_from_their_onsets():
    faults = _faults(
        effectiveness=(f.FinEffectiveness("stern", 0.25, onset_s=3.0),),
        thrust_loss=f.ThrustLoss(0.4, onset_s=1.0),
    )
    assert faults.actuate(0.5, 0.2, 0.2, 1000.0) == (0.2, 0.2, 1000.0)
    assert faults.actuate(1.0, 0.2, 0.2, 1000.0) == pytest.approx((0.2, 0.2, 600.0))
    assert faults.actuate(3.0, 0.2, 0.2, -500.0) == pytest.approx((0.2, 0.05, -300.0))
    assert faults.channels == ("rudder_applied_rad", "stern_applied_rad", "thrust_applied_n")
    assert faults.values() == pytest.approx([0.2, 0.05, -300.0])


# ---------------------------------------------------------------------------- sensors
def test_compass_steps_depth_drift_and_dvl_lock_by_time_and_altitude():
    compass = f.CompassFault(((10.0, RAD(15.0)), (20.0, RAD(-5.0))))
    assert [compass.bias_rad(t) for t in (9.99, 10.0, 19.0, 20.0, 1e6)] == [
        0.0, RAD(15.0), RAD(15.0), RAD(-5.0), RAD(-5.0)
    ]  # fmt: skip
    assert f.DepthDrift(0.01, onset_s=50.0).offset_m(150.0) == pytest.approx(1.0)
    assert f.DepthDrift(0.01, onset_s=50.0).offset_m(20.0) == 0.0
    dvl = f.DvlFault(max_altitude_m=30.0, dropouts_s=((100.0, 160.0),))
    assert f.dvl_bottom_lock(dvl, 0.0, 29.9, 2.0)
    assert not f.dvl_bottom_lock(dvl, 0.0, 30.1, 2.0)  # above the fault's shorter range
    assert not f.dvl_bottom_lock(dvl, 0.0, None, 2.0)  # no seafloor in range
    assert not f.dvl_bottom_lock(dvl, 100.0, 10.0, 2.0) and f.dvl_bottom_lock(dvl, 160.0, 10, 2)
    assert not f.dvl_bottom_lock(f.DvlFault(), 0.0, DVL_A50.max_altitude_m + 0.1, 2.0)
    assert not f.dvl_bottom_lock(f.DvlFault(), 0.0, 10.0, DVL_A50.max_speed_m_s + 0.1)


def test_the_worlds_usbl_fix_age_counts_from_the_newest_fix_outside_a_dropout():
    faults = _faults(usbl=f.UsblFault(latency_s=0.5, dropouts_s=((10.0, 15.0),)))
    latency = USBL_UGPS_G2.processing_latency_s + 0.5  # 0.7 s
    faults.sample(0.5)
    assert faults.usbl_fix_age_s == math.inf  # the first ping's fix is on its way
    faults.sample(9.9)
    assert faults.usbl_fix_age_s == pytest.approx(9.9 - (9.0 + latency))
    faults.sample(15.5)  # pings at 10..14 s lost; 15's fix comes at 15.7 s
    assert faults.usbl_fix_age_s == pytest.approx(15.5 - (9.0 + latency))
    faults.sample(15.7)
    assert faults.usbl_fix_age_s == pytest.approx(0.0, abs=1e-12)


SEAFLOOR_M = 40.0


def _suite(seed=4):
    return NavigationSuite(seed)


def _rows(n, speed_m_s=2.0, depth_m=10.0, dt_s=0.1):
    for k in range(n):
        t = k * dt_s
        yield t, {"north_m": speed_m_s * t, "east_m": 0.0, "down_m": depth_m, "u_m_s": speed_m_s,
                  "v_m_s": 0.0, "w_m_s": 0.0, "altitude_m": SEAFLOOR_M - depth_m}  # fmt: skip


def test_usbl_outliers_latency_and_dropouts_against_the_clean_suite():
    fault = f.UsblFault(outlier_probability=0.3, outlier_m=25.0, latency_s=1.5,
                        dropouts_s=((20.0, 30.0),))  # fmt: skip
    clean, faulty = _suite(), f.FaultyNavigation(_suite(), _faults(usbl=fault, seed=2))
    faulty.reset()
    plain, seen = [], []
    for t, row in _rows(600):
        plain += clean.sample(t, row).usbl
        seen += [(t, fix) for fix in faulty.sample(t, row).usbl]
    counts = faulty.faults.counts
    kept = [fix for fix in plain if not 20.0 <= fix.t_s < 30.0]
    assert counts["usbl_lost_fixes"] == len(plain) - len(kept) == 10
    assert len(seen) + 1 >= len(kept) >= len(seen)  # the last one may still be in flight
    offsets = []
    for (t, fix), original in zip(seen, kept, strict=False):
        assert fix.t_s == original.t_s  # the same ping, later
        assert fix.available_s == pytest.approx(original.available_s + 1.5)
        assert t >= fix.available_s - 1e-9 and t - 0.1 < fix.available_s
        d = fix.position_ned_m - original.position_ned_m
        offsets.append(math.hypot(d[0], d[1]))
        assert d[2] == 0.0
    outliers = [o for o in offsets if o > 0]
    assert len(outliers) == counts["usbl_outliers"] and 0 < len(outliers) < len(offsets)
    assert outliers == pytest.approx([25.0] * len(outliers))


def test_dvl_dropouts_and_a_shorter_range_make_its_samples_invalid():
    fault = f.DvlFault(max_altitude_m=25.0, dropouts_s=((10.0, 20.0),))
    faulty = f.FaultyNavigation(_suite(), _faults(dvl=fault))
    faulty.reset()
    valid = {}
    for t, row in _rows(300, depth_m=10.0):  # 30 m above the 40 m floor: above 25 m
        reading = faulty.sample(t, row).dvl
        if reading is not None:
            valid[t] = reading.valid
    assert valid and not any(valid.values())
    faulty = f.FaultyNavigation(_suite(), _faults(dvl=fault))
    faulty.reset()
    readings = [(t, faulty.sample(t, row).dvl) for t, row in _rows(300, depth_m=20.0)]
    readings = [(t, r) for t, r in readings if r is not None]
    inside = [r.valid for t, r in readings if 10.0 <= r.t_s < 20.0]
    assert inside and not any(inside)
    assert all(np.isnan(r.velocity_body_m_s).all() for t, r in readings if not r.valid)
    clean = _suite()
    outside = [r.valid for t, r in readings if not 10.0 <= r.t_s < 20.0]
    expected = [clean.sample(t, row).dvl for t, row in _rows(300, depth_m=20.0)]
    expected = [r.valid for r in expected if r is not None and not 10.0 <= r.t_s < 20.0]
    assert outside == expected  # the datasheet's own 2 % dropouts, nothing more


# -------------------------------------------------------------------------- the table
@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"stuck_fin": {"fin": "aileron", "onset_s": 1}}, r"\[faults.stuck_fin\] fin: unknown"),
        ({"stuck_fin": {"fin": "rudder"}}, r"\[faults.stuck_fin\] onset_s: missing"),
        ({"stuck_fin": {"fin": "rudder", "onset_s": 1, "angle_deg": 120}}, "angle_rad"),
        ({"thrust_loss": {"fraction": 1.5}}, r"ThrustLoss.fraction = 1.5"),
        ({"fin_rate_limit": {"fin": "stern", "rate_deg_s": 0}}, r"rate_deg_s = 0.0: expected > 0"),
        ({"dvl": {"dropouts_s": [[5.0, 1.0]]}}, r"\[5.0, 1.0\]: expected start < end"),
        ({"usbl": {"dropouts_s": [5.0]}}, r"expected a list of \[start_s, end_s\]"),
        ({"compass": {"steps": [[20, 1], [10, 2]]}}, "in time order"),
        ({"depth": {"drift": 1}}, r"unknown key 'drift' in \[faults.depth\]"),
        ({"propeller": {}}, r"unknown key 'propeller' in \[faults\]"),
        ({"thrust_loss": [{"fraction": 0.1}]}, "expected one table, not an array"),
    ],
)
def test_bad_faults_tables_name_the_table_and_the_key(table, message):
    with pytest.raises(ConfigError, match=message):
        parse_faults("x.toml", table)


def test_two_fins_of_one_kind_as_an_array_and_a_campaign_row_over_them():
    faults = parse_faults("x.toml", {"stuck_fin": [
        {"fin": "rudder", "onset_s": 10.0, "angle_deg": 5.0},
        {"fin": "stern", "onset_s": 20.0},
    ]})  # fmt: skip
    assert [(s.fin, s.onset_s, s.angle_rad) for s in faults.stuck] == [
        ("rudder", 10.0, RAD(5.0)), ("stern", 20.0, None)
    ]  # fmt: skip
    row = {"run": 3, "fault_rudder_stuck_deg": -8.0, "fault_thrust_loss": 0.25}
    changed = faults_with(row, faults)
    assert [(s.fin, s.onset_s, s.angle_rad) for s in changed.stuck] == [
        ("rudder", 10.0, RAD(-8.0)), ("stern", 20.0, None)
    ]  # fmt: skip
    assert changed.thrust_loss == f.ThrustLoss(0.25, 0.0)
    assert faults_with({"run": 0}, None) is None
    with pytest.raises(ConfigError, match="run 7: ThrustLoss.fraction = 2.0"):
        faults_with({"run": 7, "fault_thrust_loss": 2.0}, None)


# ------------------------------------------------------------------ what a hull does
QUIET_STEERING = """
[run]
duration_s = {duration}
[reference]
yaw_deg = [0.0]
switch_period_s = 1000.0
[disturbance.process]
kind = "none"
[disturbance.measurement]
kind = "none"
"""


def _steering(duration_s: float, faults: str = ""):
    return parse_scenario(QUIET_STEERING.format(duration=duration_s) + faults, "quiet")


def test_faults_that_never_start_leave_the_run_bit_for_bit_as_without():
    plain = compose_run(_steering(20.0)).run()
    late = """
[faults.stuck_fin]
fin = "rudder"
onset_s = 500.0
[faults.thrust_loss]
fraction = 0.5
onset_s = 500.0
"""
    faulty = compose_run(_steering(20.0, late)).run()
    for name, values in plain.channels.items():
        assert np.array_equal(values, faulty[name]), name
    assert np.array_equal(faulty["rudder_applied_rad"], faulty["rudder_cmd_rad"])


def test_a_rudder_stuck_at_10_deg_turns_the_hull_to_port_against_the_law():
    """Positive rudder gives a negative yaw moment (C_Ndr < 0, docs/design.md §2): stuck at +10
    deg from 5 s, the hull turns to port at the steady rate of that rudder, whatever the
    NHSF law commands (it saturates at -45 deg, the other way, to no effect)."""
    record = compose_run(_steering(60.0, """
[faults.stuck_fin]
fin = "rudder"
onset_s = 5.0
angle_deg = 10.0
""")).run()  # fmt: skip
    t = record["t_s"]
    late = t > 30.0
    assert np.all(record["rudder_applied_rad"][t >= 5.0] == RAD(10.0))
    assert record["rudder_rad"][late] == pytest.approx(RAD(10.0), abs=1e-6)
    r = record["r_rad_s"][late]
    assert np.all(r < 0) and np.ptp(r) < 0.05 * abs(r.mean())  # a steady turn to port
    error = record["yaw_measured_rad"] - record["yaw_desired_rad"]
    error = np.angle(np.exp(1j * error))
    away = late & (error < -RAD(30.0)) & (error > -RAD(150.0))
    assert away.sum() > 50  # the law asks for full starboard rudder, to no effect
    assert np.all(record["rudder_cmd_rad"][away] == pytest.approx(-RAD(45.0)))


def test_a_compass_bias_puts_the_true_heading_off_by_the_bias():
    """The law holds the measured yaw at psi_d = 0: with a +10 deg compass bias from 20 s,
    the true heading settles at -10 deg."""
    record = compose_run(_steering(120.0, """
[faults.compass]
steps = [[20.0, 10.0]]
""")).run()  # fmt: skip
    assert record["yaw_rad"][record["t_s"] < 19.9][-1] == pytest.approx(0.0, abs=RAD(0.1))
    assert record["yaw_rad"][-1] == pytest.approx(RAD(-10.0), abs=RAD(0.2))
    assert record["yaw_measured_rad"][-1] == pytest.approx(0.0, abs=RAD(0.2))
    assert record["compass_bias_rad"][-1] == RAD(10.0)


def test_the_ground_station_vehicle_holds_a_drifting_depth_sensor_not_the_depth():
    """HOLD at 10 m; the depth sensor drifts 2 cm/s deeper from 20 s: by 120 s it reads 2 m
    too deep, and the vehicle, holding the reading, is 2 m shallower."""
    scenario = parse_scenario(QUIET_STEERING.format(duration=120.0) + """
[start]
position_ned_m = [0.0, 0.0, 10.0]
[faults.depth]
drift_m_s = 0.02
onset_s = 20.0
""", "drift")  # fmt: skip
    record = compose_vehicle(scenario, speed_factor=math.inf, duration_s=120.0).run(resume=True)
    assert record["depth_drift_m"][-1] == pytest.approx(2.0, abs=0.01)
    assert record["down_m"][record["t_s"] < 19.9][-1] == pytest.approx(10.0, abs=0.05)
    assert record["down_m"][-1] == pytest.approx(8.0, abs=0.3)


def test_thrust_loss_slows_the_hull_whatever_commands_it():
    record = compose_run(_steering(150.0, """
[faults.thrust_loss]
fraction = 0.5
onset_s = 10.0
""")).run()  # fmt: skip
    t = record["t_s"]
    assert np.array_equal(record["thrust_applied_n"][t >= 10.0],
                          0.5 * record["thrust_cmd_n"][t >= 10.0])  # fmt: skip
    assert record["u_m_s"][t < 9.9][-1] == pytest.approx(2.0, abs=0.02)
    assert record["u_m_s"][-1] < 1.8
