"""The real PX4 flies the simulated INFANTE: PX4 SITL against ``auvsim hil``, started from the
binaries that AUVSIM_PX4_SITL (a folder with bin/px4 and etc/) points at; skipped otherwise
(the fixtures of conftest.py).

The attitude tests: auvsim and PX4 boot, the estimator aligns (arming is refused before),
the vehicle arms, STABILIZED takes a yaw-right stick (MANUAL_CONTROL) and the vehicle turns
to starboard; PX4's attitude agrees with auvsim's truth within 2 deg RMS; no fail-safe step
after the first actuator message. Then navigation on the DVL and USBL, heading hold, what
the shipped build does with depth and missions, and the depth split. Ports: 4560
(simulator) and 14550 (PX4's GCS link).
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from pymavlink import mavutil

from auvsim.experiments.missions import MISSIONS
from tests.telemetry.autopilots import sitl_helpers as h
from tests.telemetry.autopilots.sitl_helpers import MISSION_NED_M, RMS_LIMIT_DEG

MAV = mavutil.mavlink
PX4_STABILIZED = 7  # PX4 custom main mode (px4_custom_mode.h)
PX4_OFFBOARD = 6  # PX4 custom main mode
PX4_AUTO, PX4_AUTO_MISSION = 4, 4  # main mode, sub mode
PX4_MISSION_MODE = PX4_AUTO << 16 | PX4_AUTO_MISSION << 24  # HEARTBEAT custom_mode
#: MANUAL_CONTROL z for about 375 N (the 2 m/s trim): PX4 maps z 0..1000 to throttle
#: -1..1, STABILIZED thrust = throttle * UUV_SGM_THRTL (1.0), 1 = 1500 N in auvsim.
PX4_CRUISE_Z = 625


def _sim_s(gcs) -> float:
    """The autopilot's latest ATTITUDE time as auvsim sim time [s] (time_boot = sim + 1 s)."""
    return gcs.attitude[-1][0] / 1000.0 - 1.0


def _wait_sim(gcs, t_s, what):
    gcs.wait_for(lambda: _sim_s(gcs) > t_s, 300.0, what)


def _arm_stabilized(gcs):
    """Sticks centred and throttle 0 (MANUAL_CONTROL z 0..1000), STABILIZED, armed."""
    with gcs.lock:
        gcs.manual = (0, 0, 500, 0)
    gcs.command_until_accepted(MAV.MAV_CMD_DO_SET_MODE, 1, PX4_STABILIZED, what="mode")
    gcs.command_until_accepted(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arming")


def _px4_run(fly_px4, duration_s, stall=None):
    """PX4 STABILIZED, ahead and yaw right; ``stall`` = (wall delay, pause) SIGSTOPs PX4."""

    def fly(gcs, marks, px4):
        _arm_stabilized(gcs)
        gcs.wait_for(lambda: gcs.armed, 10, "armed heartbeat")
        with gcs.lock:
            gcs.manual = (0, 0, 800, 0)  # ahead
        time.sleep(2.0)
        marks["yaw_ms"] = gcs.attitude[-1][0]
        with gcs.lock:
            gcs.manual = (0, 0, 800, 500)  # and yaw right
        if stall:
            marks["stop_ms"] = h.pause(px4, gcs, *stall)

    # at rest, 4x real time (the scenario's defaults)
    return fly_px4(["--duration", str(duration_s)], fly, attitude_hz=50, wait_s=60)


def _check_px4_lockstep(record):
    meta = record.metadata
    assert meta["outcome"] == "completed" and meta["silent_steps"] == 0, meta
    # Lockstep, one reply per step (PX4 may have two in flight when lockstep starts).
    assert 0 <= meta["replies"] - (meta["steps"] - meta["startup_steps"]) <= 1, meta
    assert np.all(record["hil_link_ok"] == 1.0)


@pytest.mark.slow
def test_px4_flies_infante_in_lockstep(fly_px4, tmp_path):
    record, gcs, marks = _px4_run(fly_px4, 40)
    _check_px4_lockstep(record)
    # The turn: after the command the heading swings to starboard (NED: positive) by more
    # than 10 deg and never to port (STABILIZED holds a heading offset, so it settles).
    t_cmd = marks["yaw_ms"] / 1000.0 - 1.0  # time_boot_ms = sim time + 1 s
    after = record["t_s"] > t_cmd
    yaw = np.degrees(np.unwrap(record["yaw_rad"]))[after] - np.degrees(record["yaw_rad"][0])
    assert yaw.max() > 10.0 and yaw.min() > -2.0, (yaw.max(), yaw.min())
    started = record.metadata["started_at_s"]
    rms, n = h.attitude_error_rms_deg(gcs.attitude, record, 1.0, started + 2.0)
    errors = h.attitude_errors_deg(gcs.attitude, record, 1.0, started + 2.0)
    h.write_summary(tmp_path, "px4", record, rms, n, errors, yaw_max_deg=float(yaw.max()))
    assert n > 500 and np.all(rms < RMS_LIMIT_DEG), (rms, n)


@pytest.mark.slow
def test_px4_paused_for_3_s_pauses_the_simulation(fly_px4, tmp_path):
    """SIGSTOP PX4 for 3 s mid-turn: lockstep waits for it (the simulation pauses), no
    fail-safe step, one reply per step afterwards as before, attitude still within 2 deg."""
    record, gcs, marks = _px4_run(fly_px4, 40, stall=(1.0, 3.0))
    _check_px4_lockstep(record)
    t_stop = marks["stop_ms"] / 1000.0 - 1.0
    rms, n = h.attitude_error_rms_deg(gcs.attitude, record, 1.0, t_stop)
    h.write_summary(tmp_path, "px4_stall", record, rms, n, stop_at_s=t_stop)
    assert n > 300 and np.all(rms < RMS_LIMIT_DEG), (rms, n)


# ============================================================================ navigation
@pytest.mark.slow
def test_px4_navigates_underwater_on_the_dvl_and_usbl(fly_px4, tmp_path):
    """6 m deep, heading east at 2 m/s and coasting while PX4 boots: no HIL_GPS from the
    surface, EKF2 fuses the DVL (ODOMETRY, body-frame velocity) and the USBL (HIL_GPS with
    the fix's eph), and its global position and velocity follow the truth."""

    def watch(gcs, marks, px4):
        gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)

    argv = ["--duration", "60", "--depth", "6", "--yaw", "90", "--no-at-rest", "--speed", "2"]
    record, gcs, _ = fly_px4(argv, watch, wait_s=120.0)
    meta = record.metadata
    assert meta["gps_messages"] == 0 and meta["usbl_messages"] > 200, meta
    assert meta["odometry_messages"] > 200, meta
    errors = h.navigation_errors(gcs, record, 1.0, 30.0)
    rms = h.write_navigation_summary(tmp_path, "px4_navigation", errors, record)
    assert len(errors) > 50, errors
    assert np.all(rms[:2] < 1.5) and np.all(rms[2:] < 0.15), rms


# ============================================================================ heading hold
#: The hold window opens this long after arming [s]: the throttle step at arming kicks the
#: heading by about 1.5 deg for 15 s (measured).
HOLD_FROM_S = 20.0


def _heading_metrics(record, marks, yaw_deg=None, t_s=None):
    """Heading hold and yaw-stick settle numbers, as in the issue, of auvsim's truth or of
    ``yaw_deg`` at ``t_s`` [sim s] (the autopilot's own estimate)."""
    t = record["t_s"] if t_s is None else t_s
    yaw = np.degrees(np.unwrap(record["yaw_rad"])) if yaw_deg is None else yaw_deg
    hold = (t > marks["armed"] + HOLD_FROM_S) & (t < marks["stick"])
    held = yaw[hold][0]  # the heading at the start of the hold window
    after = t > marks["release"]
    tail = after & (t > t[-1] - 20.0)
    final = float(yaw[tail].mean())
    outside = np.flatnonzero(np.abs(yaw[after] - final) > 2.0)
    settle = float(t[after][outside[-1]] - marks["release"]) if len(outside) else 0.0
    # Growing oscillation: the peak |error| in the last 20 s against the 20 s before.
    late = np.abs(yaw[tail] - final).max()
    before = after & (t > t[-1] - 40.0) & (t <= t[-1] - 20.0)
    m = {
        "hold_s": float(t[hold][-1] - t[hold][0]),
        "hold_max_deviation_deg": float(np.abs(yaw[hold] - held).max()),
        "hold_max_deviation_from_mean_deg": float(np.abs(yaw[hold] - yaw[hold].mean()).max()),
        "turn_deg": float(final - yaw[t < marks["stick"]][-1]),
        "settle_s": settle,
        "tail_peak_deg": float(late),
        "previous_peak_deg": float(np.abs(yaw[before] - final).max()),
    }
    if yaw_deg is None:
        rt, rudder = record["t_s"], np.degrees(np.abs(record["rudder_cmd_rad"]))
        m["hold_max_rudder_deg"] = float(
            rudder[(rt > marks["armed"] + HOLD_FROM_S) & (rt < marks["stick"])].max()
        )
        m["max_rudder_after_deg"] = float(rudder[rt > marks["release"]].max())
        m["mean_surge_m_s"] = float(
            record["u_m_s"][(rt > marks["armed"] + HOLD_FROM_S) & (rt < marks["stick"])].mean()
        )
    return m


def _px4_heading_estimate(gcs):
    """PX4's own heading [deg, unwrapped] and its time [sim s] from ATTITUDE."""
    att = np.array(gcs.attitude)
    return np.degrees(np.unwrap(att[:, 3])), att[:, 0] / 1000.0 - 1.0


def _arm_stabilized_at_cruise(gcs, marks):
    """Sticks centred, STABILIZED, armed, then the cruise throttle; marks["armed"] [sim s]."""
    _arm_stabilized(gcs)
    with gcs.lock:
        gcs.manual = (0, 0, PX4_CRUISE_Z, 0)
    marks["armed"] = _sim_s(gcs)


def px4_heading_run(fly_px4, params=None, stick_r=500):
    """STABILIZED at 6 m and 2 m/s: 130 s sticks centred, a 5 s yaw stick, 60 s centred."""

    def fly(gcs, marks, px4):
        _arm_stabilized_at_cruise(gcs, marks)
        _wait_sim(gcs, marks["armed"] + HOLD_FROM_S + 125.0, "heading hold")
        marks["stick"] = _sim_s(gcs)
        with gcs.lock:
            gcs.manual = (0, 0, PX4_CRUISE_Z, stick_r)  # yaw right
        _wait_sim(gcs, marks["stick"] + 5.0, "yaw stick")
        marks["release"] = _sim_s(gcs)
        with gcs.lock:
            gcs.manual = (0, 0, PX4_CRUISE_Z, 0)

    argv = ["--duration", "245", "--depth", "6", "--no-at-rest", "--speed", "2",
            "--speed-factor", "8"]  # fmt: skip
    record, gcs, marks = fly_px4(argv, fly, params)
    estimate = _heading_metrics(record, marks, *_px4_heading_estimate(gcs))
    return record, gcs, marks, {"truth": _heading_metrics(record, marks), "px4": estimate}


@pytest.mark.slow
def test_px4_holds_the_heading_and_settles_after_a_yaw_stick(fly_px4, tmp_path):
    """STABILIZED at 2 m/s with the airframe's yaw gains (derived in docs/px4.md, "Heading
    hold (PX4)"): PX4's heading within 2 deg of the held one (its mean) for 120 s, rudder far
    from its limit; after a 5 s yaw stick and release, settled within 2 deg in <= 30 s with
    no growing oscillation. The truth follows PX4's heading up to EKF2's heading error
    (1.5-2.7 deg RMS measured with the "typical" sensors), so it gets the looser bound."""
    record, gcs, marks, m = px4_heading_run(fly_px4)
    _check_px4_lockstep(record)
    (tmp_path / "summary.json").write_text(json.dumps({"test": "px4_heading", **m}, indent=1))
    px4, truth = m["px4"], m["truth"]
    assert px4["hold_s"] > 119.0, m
    # The held heading: PX4's mean over the window (its setpoint, the PD has no integrator).
    assert px4["hold_max_deviation_from_mean_deg"] < 2.0, m
    assert truth["hold_max_rudder_deg"] < 20.0, m
    assert px4["turn_deg"] > 10.0 and truth["turn_deg"] > 10.0, m  # turned to starboard
    assert px4["settle_s"] <= 30.0 and truth["settle_s"] <= 30.0, m
    for k in (px4, truth):  # no growing oscillation
        assert k["tail_peak_deg"] < 2.0 and k["tail_peak_deg"] <= k["previous_peak_deg"] + 0.5, m
    assert truth["hold_max_deviation_from_mean_deg"] < 6.0, m  # EKF2's heading error (docs/px4.md)


# ============================================================================ depth
#: SET_POSITION_TARGET_LOCAL_NED type_mask: z position only (x, y, velocity, acceleration,
#: yaw rate ignored; yaw used), as PX4's mavlink_receiver reads it.
Z_ONLY_MASK = 0b0000_1101_1111_1011


def px4_depth_run(fly_px4, params=None, depth_target_m=8.0, offboard_s=60.0):
    """6 m deep at 2 m/s: STABILIZED with pitch held level for 130 s, then OFFBOARD with a
    depth setpoint ``depth_target_m`` (SET_POSITION_TARGET_LOCAL_NED, z only) for
    ``offboard_s``. marks: armed, offboard [sim s], offboard_ack (MAV_RESULT)."""

    def fly(gcs, marks, px4):
        _arm_stabilized_at_cruise(gcs, marks)
        _wait_sim(gcs, marks["armed"] + 130.0, "pitch hold")
        with gcs.lock:  # PX4 enters OFFBOARD only with a setpoint stream already there
            gcs.position_target = (Z_ONLY_MASK, 0.0, 0.0, depth_target_m, 0.0)
        time.sleep(1.0)
        n = len(gcs.acks)
        gcs.command(MAV.MAV_CMD_DO_SET_MODE, 1, PX4_OFFBOARD)
        gcs.wait_for(lambda: any(c == MAV.MAV_CMD_DO_SET_MODE for c, _ in gcs.acks[n:]), 10, "ack")
        marks["offboard_ack"] = [r for c, r in gcs.acks[n:] if c == MAV.MAV_CMD_DO_SET_MODE][0]
        marks["offboard"] = _sim_s(gcs)
        _wait_sim(gcs, marks["offboard"] + offboard_s, "offboard")
        marks["modes"] = sorted({(b, c) for _, b, c in gcs.heartbeats})

    # PX4 arms when its preflight passes, which its retries (wall seconds, several simulated
    # seconds each in fast lockstep) may put 20-100 s into the run: the run leaves room.
    argv = ["--duration", str(250 + offboard_s), "--depth", "6", "--no-at-rest", "--speed", "2"]
    record, gcs, marks = fly_px4([*argv, "--speed-factor", "8"], fly, params)
    t = record["t_s"]
    hold = (t > marks["armed"] + 10.0) & (t <= marks["armed"] + 130.0)
    off = (t > marks["offboard"]) & (t <= marks["offboard"] + offboard_s)
    depth = record["down_m"]
    m = {
        "armed_s": float(marks["armed"]),
        "hold_s": float(t[hold][-1] - t[hold][0]),
        "hold_depth_range_m": [float(depth[hold].min()), float(depth[hold].max())],
        "hold_max_deviation_m": float(np.abs(depth[hold] - depth[hold][0]).max()),
        "hold_max_stern_deg": float(np.degrees(np.abs(record["stern_cmd_rad"][hold])).max()),
        "offboard_ack": int(marks["offboard_ack"]),
        "offboard_depth_range_m": [float(depth[off].min()), float(depth[off].max())],
        "offboard_stern_range_deg": [float(np.degrees(record["stern_cmd_rad"][off].min())),
                                     float(np.degrees(record["stern_cmd_rad"][off].max()))],
        "offboard_thrust_range_n": [float(record["thrust_cmd_n"][off].min()),
                                    float(record["thrust_cmd_n"][off].max())],
        "offboard_final_surge_m_s": float(record["u_m_s"][off][-1]),
    }  # fmt: skip
    return record, gcs, marks, m


@pytest.mark.slow
def test_px4_holds_pitch_but_no_mode_closes_a_depth_loop_on_the_fins(fly_px4, tmp_path):
    """What the shipped PX4 does with depth on a fin-steered hull (docs/px4.md "Depth"):
    STABILIZED holds the pitch level with the stern plane far from its limit, so the depth
    only drifts with PX4's pitch error; OFFBOARD with a depth setpoint 2 m deeper (PX4's
    SET_POSITION_TARGET_LOCAL_NED, z only) is accepted, but uuv_pos_control's depth command
    is a body z thrust that the fixed-wing allocation puts on no actuator: the stern plane
    stays near 0 and the hull does not go deeper. A build that dives here needs docs/px4.md
    updated."""
    record, gcs, marks, m = px4_depth_run(fly_px4, depth_target_m=8.0, offboard_s=60.0)
    _check_px4_lockstep(record)
    (tmp_path / "summary.json").write_text(json.dumps({"test": "px4_depth", **m}, indent=1))
    t = record["t_s"]
    hold = (t > marks["armed"] + 10.0) & (t <= marks["armed"] + 130.0)
    assert m["hold_s"] > 119.0, m
    assert np.degrees(np.abs(record["pitch_rad"][hold])).max() < 1.0, m  # pitch held level
    assert m["hold_max_stern_deg"] < 20.0, m
    assert m["offboard_ack"] == MAV.MAV_RESULT_ACCEPTED, m
    armed = MAV.MAV_MODE_FLAG_SAFETY_ARMED
    offboard = [b for b, c in marks["modes"] if c == PX4_OFFBOARD << 16]  # px4_custom_mode.h
    assert any(b & armed for b in offboard), marks["modes"]  # PX4 reported OFFBOARD, armed
    assert max(abs(x) for x in m["offboard_stern_range_deg"]) < 5.0, m  # no dive on the plane
    assert m["offboard_depth_range_m"][1] < 8.0 - 1.5, m  # nowhere near the setpoint


# ============================================================================ mission
def _px4_mission_items():
    """The issue's mission in PX4's convention (item 0 is the first waypoint, no home):
    NAV_WAYPOINT, GLOBAL_RELATIVE_ALT_INT, acceptance radius 3 m."""
    from telemetry.gcs.mission import item_from_ned_m
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN

    return [item_from_ned_m(seq, ned, DEFAULT_ORIGIN, radius_m=3.0)
            for seq, ned in enumerate(MISSION_NED_M)]  # fmt: skip


def px4_mission_run(fly_px4, mission_s=90.0):
    """At the surface at 2 m/s (GPS fix): upload the issue's mission, arm in STABILIZED, set
    AUTO.MISSION and fly ``mission_s`` of sim time. marks: mission_ack, mode_acks, start."""

    def fly(gcs, marks, px4):
        gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5)
        gcs.set_interval(MAV.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, 5)
        gcs.set_interval(MAV.MAVLINK_MSG_ID_MISSION_CURRENT, 2)
        gcs.wait_for(lambda: gcs.positions and gcs.positions[-1][1] != 0, 120, "global position")
        marks["mission_ack"] = gcs.upload_mission(_px4_mission_items())
        _arm_stabilized(gcs)
        time.sleep(2.0)  # the STABILIZED request's late acks have arrived
        # Asked again until the heartbeat says AUTO.MISSION: in one of two runs the first
        # request was acknowledged (an ack of the earlier request?) and PX4 stayed STABILIZED.
        deadline = time.monotonic() + 20.0
        while gcs.heartbeats[-1][2] != PX4_MISSION_MODE and time.monotonic() < deadline:
            n = len(gcs.acks)
            gcs.command(MAV.MAV_CMD_DO_SET_MODE, 1, PX4_AUTO, PX4_AUTO_MISSION)
            time.sleep(2.0)
            marks["mode_acks"] = [r for c, r in gcs.acks[n:] if c == MAV.MAV_CMD_DO_SET_MODE]
        marks["mode_texts"] = list(gcs.texts)
        marks["start"] = _sim_s(gcs)
        _wait_sim(gcs, marks["start"] + mission_s, "mission")
        marks["modes"] = sorted({(b, c) for _, b, c in gcs.heartbeats})
        marks["target"] = gcs.last_message.get("POSITION_TARGET_GLOBAL_INT")
        marks["mission_current"] = gcs.last_message.get("MISSION_CURRENT")

    argv = ["--duration", str(60 + mission_s), "--depth", "0", "--no-at-rest", "--speed", "2"]
    return fly_px4([*argv, "--speed-factor", "8"], fly)


@pytest.mark.slow
def test_px4_accepts_the_mission_but_nothing_flies_it(fly_px4):
    """The issue's mission on the shipped build (docs/px4.md "Missions"): PX4 accepts the
    upload, enters AUTO.MISSION ("Executing Mission") and its navigator's setpoint is the
    first waypoint, but no module turns that into a trajectory_setpoint: uuv_pos_control
    steers for its zero-initialised setpoint instead and asks for thrust astern, which the
    propeller cannot give, so the commanded thrust is 0 and no waypoint is reached. A build
    that flies it needs docs/px4.md updated."""
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_lat_lon

    record, gcs, marks = px4_mission_run(fly_px4, mission_s=60.0)
    _check_px4_lockstep(record)
    assert marks["mission_ack"] == MAV.MAV_MISSION_ACCEPTED, marks
    armed = MAV.MAV_MODE_FLAG_SAFETY_ARMED
    assert any(c == PX4_MISSION_MODE and b & armed for b, c in marks["modes"]), marks["modes"]
    assert "Executing Mission" in " ".join(gcs.texts), gcs.texts
    target = marks["target"]
    lat, lon = flat_earth_lat_lon(*MISSION_NED_M[0][:2], *DEFAULT_ORIGIN[:2])
    assert target is not None and abs(target.lat_int - lat * 1e7) < 20, target  # ~0.2 m
    # The altitude: -6 m from home's, as PX4 set home from its barometer (-6.016 measured).
    assert abs(target.lon_int - lon * 1e7) < 20 and abs(target.alt + 6.0) < 0.1, target
    after = record["t_s"] > marks["start"] + 1.0
    assert np.all(record["thrust_cmd_n"][after] == 0.0)
    assert gcs.reached == [], gcs.reached


# ============================================================================ depth split
@pytest.mark.slow
def test_px4_steers_while_auvsim_holds_the_depth_split(fly_px4, tmp_path):
    """The split for the shipped PX4 (docs/px4.md "Depth"): ``auvsim hil --depth-hold 8``.
    PX4 flies STABILIZED from 6 m deep (its yaw loop on the rudder, the propeller from the
    throttle); auvsim's NHSF diving law takes the hull to 8 m on the stern plane and holds
    it within 0.3 m for 120 s with the plane far from its limit, while PX4's elevator
    output goes unused (recorded)."""

    def fly(gcs, marks, px4):
        _arm_stabilized_at_cruise(gcs, marks)
        _wait_sim(gcs, marks["armed"] + 170.0, "depth hold")

    argv = ["--duration", "200", "--depth", "6", "--no-at-rest", "--speed", "2",
            "--depth-hold", "8", "--speed-factor", "8"]  # fmt: skip
    record, gcs, marks = fly_px4(argv, fly)
    _check_px4_lockstep(record)
    t, depth = record["t_s"], record["down_m"]
    hold = (t > marks["armed"] + 45.0) & (t <= marks["armed"] + 165.0)
    stern = np.degrees(np.abs(record["stern_cmd_rad"][hold]))
    m = {
        "hold_s": float(t[hold][-1] - t[hold][0]),
        "hold_depth_range_m": [float(depth[hold].min()), float(depth[hold].max())],
        "hold_max_error_m": float(np.abs(depth[hold] - 8.0).max()),
        "hold_max_stern_deg": float(stern.max()),
        "hold_surge_m_s": float(record["u_m_s"][hold].mean()),
        "hold_yaw_range_deg": float(np.ptp(np.degrees(np.unwrap(record["yaw_rad"][hold])))),
        "autopilot_stern_range_deg": [float(np.degrees(record["autopilot_stern_rad"][hold].min())),
                                      float(np.degrees(record["autopilot_stern_rad"][hold].max()))],
    }  # fmt: skip
    (tmp_path / "summary.json").write_text(json.dumps({"test": "px4_depth_split", **m}, indent=1))
    assert m["hold_s"] > 119.0, m
    assert m["hold_max_error_m"] < 0.3, m
    assert m["hold_max_stern_deg"] < 10.0, m  # far from the 45 deg limit
    assert m["hold_surge_m_s"] > 1.5, m  # PX4's propeller kept the speed


# ============================================================================ missions (px4-full)
#: issue 28's second mission, with a 135 deg corner at waypoint 1 (east, then back south-west):
#: the shipped ``corner135`` (auvsim/experiments/missions.py), as ArduSub's test flies it.
CORNER135_NED_M = MISSIONS["corner135"]


def px4_fly_mission(fly, waypoints_ned_m, mission_s, params=None):
    """PX4's own mission engine, started as a ground station does: at the surface at 2 m/s
    heading north (GPS fix), upload ``waypoints_ned_m`` (MISSION_ITEM_INT, NAV_WAYPOINT at
    altitude -depth), set AUTO.MISSION, arm; fly until every waypoint is reported reached or
    auvsim's run (``60 + mission_s`` of sim time) ends. marks: mission_ack, start [sim s],
    modes."""
    from telemetry.gcs.mission import item_from_ned_m
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN

    items = [item_from_ned_m(seq, ned, DEFAULT_ORIGIN, radius_m=3.0)
             for seq, ned in enumerate(waypoints_ned_m)]  # fmt: skip

    def body(gcs, marks, px4):
        gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5)
        gcs.set_interval(MAV.MAVLINK_MSG_ID_MISSION_CURRENT, 2)
        with gcs.lock:
            gcs.manual = (0, 0, 0, 0)  # sticks centred, throttle low: no stick input in AUTO
        gcs.wait_for(lambda: gcs.positions and gcs.positions[-1][1] != 0, 120, "global position")
        marks["mission_ack"] = gcs.upload_mission(items)
        deadline = time.monotonic() + 30.0
        while gcs.heartbeats[-1][2] != PX4_MISSION_MODE and time.monotonic() < deadline:
            gcs.command(MAV.MAV_CMD_DO_SET_MODE, 1, PX4_AUTO, PX4_AUTO_MISSION)
            time.sleep(1.0)
        gcs.command_until_accepted(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arming")
        marks["start"] = _sim_s(gcs)
        done = set(range(len(items)))
        sim = dict(gcs.watched)["auvsim"]  # ends at its --duration: then the mission has too
        gcs.wait_for(lambda: {s for _, s in gcs.reached} >= done or sim.proc.poll() is not None,
                     900.0, "mission")  # fmt: skip
        marks["modes"] = sorted({(b, c) for _, b, c in gcs.heartbeats})

    # PX4 arms when its preflight passes, 20-60 s into the run (measured): room for that.
    argv = ["--duration", str(60 + mission_s), "--depth", "0", "--no-at-rest", "--speed", "2"]
    return fly([*argv, "--speed-factor", "8"], body, params, wait_s=900.0)


def px4_first_reports(gcs):
    """(seq, sim time [s]) of each waypoint's first MISSION_ITEM_REACHED, in order (PX4 sends
    the latest one again every second; time_boot = sim time + 1 s)."""
    first = {}
    for ms, seq in gcs.reached:
        first.setdefault(seq, ms / 1000.0 - 1.0)
    return list(first.items())


#: The flight is scored up to this long after PX4's last waypoint report [s]: then PX4
#: loiters (NAV_LOITER_RAD) and may pass an earlier waypoint closer than the mission did.
SCORED_AFTER_LAST_REPORT_S = 10.0


def _px4_flight(record, gcs, marks):
    """The flight as auvsim/experiments/missions.py scores it, from the mission start to
    :data:`SCORED_AFTER_LAST_REPORT_S` after PX4's last first report (or the record's end),
    with PX4's first report of each waypoint in record time."""
    import dataclasses

    from auvsim.experiments.missions import flight_from_record

    reports = px4_first_reports(gcs)
    flight = flight_from_record("PX4", record, reports, start_s=marks["start"])
    if not reports:
        return flight
    keep = flight.t_s <= max(t for _, t in reports) + SCORED_AFTER_LAST_REPORT_S
    cut = ("t_s", "north_m", "east_m", "down_m", "rudder_rad", "stern_rad")
    return dataclasses.replace(flight, **{k: getattr(flight, k)[keep] for k in cut})


def _check_px4_flew_the_mission(fly_px4_missions, tmp_path, name, waypoints_ned_m, mission_s):
    from auvsim.experiments.missions import flight_metrics

    record, gcs, marks = px4_fly_mission(fly_px4_missions, waypoints_ned_m, mission_s)
    _check_px4_lockstep(record)
    flight = _px4_flight(record, gcs, marks)
    m = flight_metrics(flight, waypoints_ned_m)
    summary = {"test": name, "reached": gcs.reached, "start_s": marks["start"], **m}
    (tmp_path / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    assert marks["mission_ack"] == MAV.MAV_MISSION_ACCEPTED, marks
    armed = MAV.MAV_MODE_FLAG_SAFETY_ARMED
    assert any(c == PX4_MISSION_MODE and b & armed for b, c in marks["modes"]), marks["modes"]
    # PX4 reported every waypoint, in order (and no other item).
    reports = px4_first_reports(gcs)
    assert [seq for seq, _ in reports] == list(range(len(waypoints_ned_m))), gcs.reached
    # auvsim's truth passed each within 5 m horizontally and 1 m in depth.
    assert m["all_within_tolerance"], m["closest"]
    return record, gcs, marks, m


@pytest.mark.slow
def test_px4_flies_the_shipped_mission_with_its_own_mission_engine(fly_px4_missions, tmp_path):
    """px4-full, airframe 22002 (docs/px4.md "Missions"): the ground station uploads the
    shipped mission (6-8 m deep, 60 m legs, 90 deg corners), sets AUTO.MISSION and arms;
    navigator, NPFG and TECS fly it on the rudder, stern plane and propeller."""
    _check_px4_flew_the_mission(fly_px4_missions, tmp_path, "px4_mission", MISSION_NED_M, 200.0)


@pytest.mark.slow
def test_px4_flies_a_135_deg_corner_with_its_own_mission_engine(fly_px4_missions, tmp_path):
    """As the shipped mission, with the 135 deg corner of ``CORNER135_NED_M`` at waypoint 1."""
    _check_px4_flew_the_mission(fly_px4_missions, tmp_path, "px4_corner135", CORNER135_NED_M, 200.0)
