"""The real autopilots fly the simulated INFANTE: PX4 SITL (`auvsim hil`) and ArduSub SITL
(`auvsim sitl`), started from the binaries that AUVSIM_PX4_SITL (a folder with bin/px4 and
etc/) and AUVSIM_ARDUSUB_SITL (a folder with ardusub and sub.parm) point at; skipped
otherwise. `.ci/run` sets both when ../shared/autopilots/ exists.

Each test: auvsim and the autopilot boot, the estimator aligns (arming is refused before),
the vehicle arms, a stabilised mode takes a yaw-right stick (MANUAL_CONTROL / RC override)
and the vehicle turns to starboard; the autopilot's attitude agrees with auvsim's truth
within 2 deg RMS; no fail-safe step after the first actuator message. Ports: PX4 4560
(simulator) and 14550 (its GCS link); ArduSub 9002 (JSON) and 5760 (MAVLink).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from auvsim.experiments import missions
from telemetry.record import RunRecord
from tests.telemetry.autopilots import sitl_helpers as h

PX4 = os.environ.get("AUVSIM_PX4_SITL")
ARDUSUB = os.environ.get("AUVSIM_ARDUSUB_SITL")
MAV = mavutil.mavlink
PX4_STABILIZED = 7  # PX4 custom main mode (px4_custom_mode.h)
SUB_STABILIZE, SUB_ALT_HOLD, SUB_AUTO = 0, 2, 3  # ArduSub mode numbers (Sub/mode.h)
RMS_LIMIT_DEG = 2.0
SITL_RATE = 400  # ArduSub SITL frames per second of sim time (one record row each)


def _summary(tmp_path, name, record, rms, n, errors=None, **extra):
    """What the test measured, beside its record (quoted in the notes)."""
    keep = ("replies", "silent_steps", "startup_steps", "started_at_s", "gps_messages", "steps")
    keep += ("frames", "duplicates", "drained", "lost_frames", "frame_rate_hz", "surface_breaches")
    keep += ("lockstep_sim_s", "lockstep_wall_s")
    meta = {k: record.metadata[k] for k in keep if k in record.metadata}
    text = {"test": name, "rms_roll_pitch_yaw_deg": [float(x) for x in rms], "samples": n}
    if errors is not None and len(errors):
        text["mean_roll_pitch_yaw_deg"] = [float(x) for x in errors.mean(axis=0)]
    (tmp_path / "summary.json").write_text(json.dumps({**text, **meta, **extra}, indent=1))


def _need(path, what, var):
    if not path:
        pytest.skip(f"{var} is not set (path to the {what} SITL build); see .ci/run")
    if not Path(path).is_dir():
        pytest.skip(f"{var} = {path!r} is not a folder")


def _px4_run(tmp_path, duration_s, stall=None):
    """PX4 STABILIZED, ahead and yaw right; ``stall`` = (wall delay, pause) SIGSTOPs PX4."""

    def fly(gcs, marks, px4):
        with gcs.lock:
            gcs.manual = (0, 0, 500, 0)  # sticks centred, throttle 0 (z 0..1000)
        gcs.command_until_accepted(MAV.MAV_CMD_DO_SET_MODE, 1, PX4_STABILIZED, what="mode")
        gcs.command_until_accepted(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arming")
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
    return _px4_session(tmp_path, ["--duration", str(duration_s)], fly, attitude_hz=50, wait_s=60)


def _check_px4_lockstep(record):
    meta = record.metadata
    assert meta["outcome"] == "completed" and meta["silent_steps"] == 0, meta
    # Lockstep, one reply per step (PX4 may have two in flight when lockstep starts).
    assert 0 <= meta["replies"] - (meta["steps"] - meta["startup_steps"]) <= 1, meta
    assert np.all(record["hil_link_ok"] == 1.0)


@pytest.mark.slow
def test_px4_flies_infante_in_lockstep(tmp_path):
    _need(PX4, "PX4", "AUVSIM_PX4_SITL")
    record, gcs, marks = _px4_run(tmp_path, 40)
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
    _summary(tmp_path, "px4", record, rms, n, errors, yaw_max_deg=float(yaw.max()))
    assert n > 500 and np.all(rms < RMS_LIMIT_DEG), (rms, n)


@pytest.mark.slow
def test_px4_paused_for_3_s_pauses_the_simulation(tmp_path):
    """SIGSTOP PX4 for 3 s mid-turn: lockstep waits for it (the simulation pauses), no
    fail-safe step, one reply per step afterwards as before, attitude still within 2 deg."""
    _need(PX4, "PX4", "AUVSIM_PX4_SITL")
    record, gcs, marks = _px4_run(tmp_path, 40, stall=(1.0, 3.0))
    _check_px4_lockstep(record)
    t_stop = marks["stop_ms"] / 1000.0 - 1.0
    rms, n = h.attitude_error_rms_deg(gcs.attitude, record, 1.0, t_stop)
    _summary(tmp_path, "px4_stall", record, rms, n, stop_at_s=t_stop)
    assert n > 300 and np.all(rms < RMS_LIMIT_DEG), (rms, n)


def _sub_run(tmp_path, duration_s, speedup, stall=None):
    """ArduSub STABILIZE, ahead and yaw right; ``stall`` = (wall delay, pause) SIGSTOPs it."""
    argv = ["sitl", "ardusub_infante", "--duration", str(duration_s)]
    argv += ["--out", str(tmp_path), "--timeout", "6"]
    marks = {}
    with h.boot_ardusub(
        ARDUSUB, tmp_path, argv, speedup=speedup, mode=SUB_STABILIZE, attitude_hz=50
    ) as run:
        sim, sub, gcs = run.sim, run.sub, run.gcs
        with gcs.lock:  # RC5 forward, slowly, then RC4 yaw right: ArduSub's AHRS tilt error
            # grows with the centripetal acceleration of the turn (u r, about u^2 here)
            gcs.rc_override = [1500, 1500, 1500, 1500, 1600, 1500, 1500, 1500]
        time.sleep(2.0 / speedup)
        marks["yaw_ms"] = gcs.attitude[-1][0]
        with gcs.lock:
            gcs.rc_override = [1500, 1500, 1500, 1600, 1600, 1500, 1500, 1500]
        if stall:
            marks["stop_ms"] = h.pause(sub, gcs, *stall)
        assert sim.wait(90.0) == 0, sim.output()
    return RunRecord.load(tmp_path / "sitl.npz"), gcs, marks


@pytest.mark.slow
def test_ardusub_flies_infante_through_the_simplerov5_mixer(tmp_path):
    _need(ARDUSUB, "ArduSub", "AUVSIM_ARDUSUB_SITL")
    record, gcs, marks = _sub_run(tmp_path, 40, speedup=4)
    meta = record.metadata
    assert meta["outcome"] == "completed" and meta["end"] == "duration"
    assert meta["frame_rate_hz"] == 400 and meta["steps_per_frame"] == 1
    assert meta["lost_frames"] == 0 and meta["replies"] == meta["frames"]
    assert np.all(record["sitl_link_ok"] == 1.0)
    t_cmd = marks["yaw_ms"] / 1000.0
    after = record["t_s"] > t_cmd
    yaw = np.degrees(np.unwrap(record["yaw_rad"]))
    assert yaw[-1] - yaw[after][0] > 30.0  # to starboard
    # The turn starts on nose-right rudder. (Once the heading loop is stable -- the gains of
    # infante.parm, issue 17 -- the steady turn is held on a few degrees of counter-rudder:
    # the hull is directionally unstable, its steady-state r/delta gain at 2 m/s is +0.48
    # (s)^-1 against the -1.589 (s + 0.331) of the onset; docs/ardusub.md "Heading hold".)
    onset = after & (record["t_s"] < t_cmd + 3.0)
    assert np.degrees(record["rudder_cmd_rad"][onset]).min() < -5.0  # nose-right rudder
    rms, n = h.attitude_error_rms_deg(gcs.attitude, record, 0.0, 10.0)
    errors = h.attitude_errors_deg(gcs.attitude, record, 0.0, 10.0)
    turn = float(yaw[-1] - yaw[after][0])
    _summary(tmp_path, "ardusub", record, rms, n, errors, yaw_turn_deg=turn)
    assert n > 500 and np.all(rms < RMS_LIMIT_DEG), (rms, n)


@pytest.mark.slow
def test_ardusub_paused_for_3_s_keeps_one_frame_lag(tmp_path):
    """SIGSTOP ArduSub for 3 s mid-turn: afterwards every new frame is answered exactly once
    (re-sent frames skipped or drained), so ArduSub keeps reading the state of its latest
    frame -- the one-frame lag of lockstep -- and its attitude still agrees with the truth."""
    _need(ARDUSUB, "ArduSub", "AUVSIM_ARDUSUB_SITL")
    record, gcs, marks = _sub_run(tmp_path, 30, speedup=1, stall=(3.0, 3.0))
    meta = record.metadata
    assert meta["outcome"] == "completed" and meta["end"] == "duration"
    assert meta["replies"] == meta["frames"] and meta["lost_frames"] == 0
    counts = record["frame_count"][:-1]
    assert np.all(np.diff(counts) == 1)  # every frame once, in order, before and after
    t_stop = marks["stop_ms"] / 1000.0
    rms, n = h.attitude_error_rms_deg(gcs.attitude, record, 0.0, t_stop + 1.0)
    _summary(tmp_path, "ardusub_stall", record, rms, n, stop_at_s=t_stop)
    assert n > 200 and np.all(rms < RMS_LIMIT_DEG), (rms, n)
    assert math.isfinite(rms[2])


# ============================================================================ navigation
def _navigation_errors(gcs, record, time_offset_s, t_from_s):
    """Autopilot estimate minus truth at the autopilot's GLOBAL_POSITION_INT samples after
    ``t_from_s``: rows (sim time, north error [m], east error [m], v_north error, v_east
    error [m/s])."""
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_north_east_m
    from telemetry.mavlink.messages import ned_velocity_m_s

    t = record["t_s"]
    rows = []
    for ms, lat, lon, vx, vy in gcs.positions:
        ts = ms / 1000.0 - time_offset_s
        if ts < t_from_s or ts > t[-1]:
            continue
        north, east = flat_earth_north_east_m(lat * 1e-7, lon * 1e-7, *DEFAULT_ORIGIN)
        truth = {k: float(np.interp(ts, t, record[k])) for k in record.channels if k != "t_s"}
        v = ned_velocity_m_s(truth)
        rows.append(
            (ts, north - truth["north_m"], east - truth["east_m"], vx / 100 - v[0], vy / 100 - v[1])
        )
    return np.array(rows).reshape(-1, 5)


def _nav_summary(tmp_path, name, errors, record, **extra):
    meta = {k: record.metadata.get(k) for k in ("navigation", "odometry_messages", "usbl_messages")}
    rms = np.sqrt(np.mean(errors[:, 1:] ** 2, axis=0)) if len(errors) else [math.nan] * 4
    text = {"test": name, "samples": len(errors)}
    text["rms_north_east_m_vn_ve_m_s"] = [float(x) for x in rms]
    (tmp_path / "summary.json").write_text(json.dumps({**text, **meta, **extra}, indent=1))
    return rms


@pytest.mark.slow
def test_ardusub_navigates_underwater_on_the_dvl_and_usbl(tmp_path):
    """2 m deep, heading east at 2 m/s and coasting, no SITL GPS (GPS1_TYPE 14): EKF3 fuses
    the DVL (VISION_POSITION_DELTA) and takes the USBL fixes (GPS_INPUT) over auvsim's
    second MAVLink link, and its global position and velocity follow the truth."""
    _need(ARDUSUB, "ArduSub", "AUVSIM_ARDUSUB_SITL")
    argv = ["sitl", "ardusub_infante", "--duration", "70", "--yaw", "90"]
    argv += ["--out", str(tmp_path), "--timeout", "6"]
    with h.boot_ardusub(ARDUSUB, tmp_path, argv, mode=None) as run:
        gcs = run.gcs
        gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        assert run.sim.wait(90.0) == 0, run.sim.output()
    record = RunRecord.load(tmp_path / "sitl.npz")
    texts = " | ".join(gcs.texts)
    assert "EKF3 IMU0 fusing odometry" in texts and "EKF3 IMU0 is using GPS" in texts, texts
    nav = record.metadata["navigation"]
    assert nav["vision_position_delta"] > 250 and nav["gps_input"] > 250, nav  # 5 Hz, 70 s
    assert record["down_m"].min() > 1.0  # underwater all along
    errors = _navigation_errors(gcs, record, 0.0, 50.0)  # EKF3 takes the GPS at about 40 s
    rms = _nav_summary(tmp_path, "ardusub_navigation", errors, record)
    assert len(errors) > 50, errors
    # USBL 1-sigma at 30-100 m: 0.3-1 m per axis; DVL 1 % of 2 m/s = 2 cm/s.
    assert np.all(rms[:2] < 1.5) and np.all(rms[2:] < 0.15), rms


@pytest.mark.slow
def test_px4_navigates_underwater_on_the_dvl_and_usbl(tmp_path):
    """6 m deep, heading east at 2 m/s and coasting while PX4 boots: no HIL_GPS from the
    surface, EKF2 fuses the DVL (ODOMETRY, body-frame velocity) and the USBL (HIL_GPS with
    the fix's eph), and its global position and velocity follow the truth."""
    _need(PX4, "PX4", "AUVSIM_PX4_SITL")

    def watch(gcs, marks, px4):
        gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)

    argv = ["--duration", "60", "--depth", "6", "--yaw", "90", "--no-at-rest", "--speed", "2"]
    record, gcs, _ = _px4_session(tmp_path, argv, watch, wait_s=120.0)
    meta = record.metadata
    assert meta["gps_messages"] == 0 and meta["usbl_messages"] > 200, meta
    assert meta["odometry_messages"] > 200, meta
    errors = _navigation_errors(gcs, record, 1.0, 30.0)
    rms = _nav_summary(tmp_path, "px4_navigation", errors, record)
    assert len(errors) > 50, errors
    assert np.all(rms[:2] < 1.5) and np.all(rms[2:] < 0.15), rms


# ============================================================================ heading hold
@pytest.mark.slow
def test_ardusub_holds_the_heading_and_settles_after_a_yaw_stick(tmp_path):
    """STABILIZE at 2 m/s (RC5 forward 1600: about 375 N, the 2 m/s trim), sticks centred:
    the shipped gains (infante.parm, derived in docs/ardusub.md) hold the heading within 2 deg
    of its mean for 120 s with the rudder far from its limit; after a 5 s yaw stick and
    release the heading settles within 2 deg in <= 30 s and stays (no growing oscillation).
    ArduSub's default yaw gains give a growing 19 s oscillation on this hull."""
    _need(ARDUSUB, "ArduSub", "AUVSIM_ARDUSUB_SITL")
    argv = ["sitl", "ardusub_infante", "--duration", "200", "--out", str(tmp_path)]
    centred = [1500, 1500, 1500, 1500, 1600, 1500, 1500, 1500]
    marks = {}
    with h.boot_ardusub(ARDUSUB, tmp_path, [*argv, "--timeout", "6"], mode=SUB_STABILIZE) as run:
        gcs = run.gcs
        with gcs.lock:
            gcs.rc_override = centred
        marks["armed"] = gcs.attitude[-1][0] / 1000.0
        gcs.wait_for(lambda: gcs.attitude[-1][0] / 1000.0 > marks["armed"] + 130, 120, "hold")
        marks["stick"] = gcs.attitude[-1][0] / 1000.0
        with gcs.lock:
            gcs.rc_override = [*centred[:3], 1600, *centred[4:]]  # yaw right
        gcs.wait_for(lambda: gcs.attitude[-1][0] / 1000.0 > marks["stick"] + 5, 30, "stick")
        marks["release"] = gcs.attitude[-1][0] / 1000.0
        with gcs.lock:
            gcs.rc_override = centred
        assert run.sim.wait(120.0) == 0, run.sim.output()
    record = RunRecord.load(tmp_path / "sitl.npz")
    t = record["t_s"]
    yaw = np.degrees(np.unwrap(record["yaw_rad"]))
    hold = (t > marks["armed"] + 10.0) & (t < marks["stick"])
    deviation = np.abs(yaw[hold] - yaw[hold].mean()).max()
    rudder_hold = np.degrees(np.abs(record["rudder_cmd_rad"][hold])).max()
    after = t > marks["release"]
    final = yaw[after][-int(20 * SITL_RATE) :].mean()
    outside = np.flatnonzero(np.abs(yaw[after] - final) > 2.0)
    settle = float(t[after][outside[-1]] - marks["release"]) if len(outside) else 0.0
    turn = float(final - yaw[t < marks["stick"]][-1])
    tail_std = float(yaw[after][-int(20 * SITL_RATE) :].std())
    (tmp_path / "summary.json").write_text(json.dumps({
        "test": "ardusub_heading", "hold_s": float(t[hold][-1] - t[hold][0]),
        "hold_max_deviation_deg": float(deviation), "hold_max_rudder_deg": float(rudder_hold),
        "hold_yaw_range_deg": [float(yaw[hold].min()), float(yaw[hold].max())],
        "turn_deg": turn, "settle_s": settle, "tail_std_deg": tail_std,
        "mean_surge_m_s": float(record["u_m_s"][hold].mean()),
    }, indent=1))  # fmt: skip
    assert t[hold][-1] - t[hold][0] > 119.0
    assert deviation < 2.0 and rudder_hold < 20.0, (deviation, rudder_hold)
    assert turn > 10.0  # the stick turned it to starboard
    assert settle <= 30.0 and tail_std < 1.0, (settle, tail_std)


# ============================================================================ depth hold
@pytest.mark.slow
def test_ardusub_alt_hold_holds_the_depth_through_the_stern_plane(tmp_path):
    """ALT_HOLD at 6 m and 2 m/s (RC5 forward 1600): the shipped PSC gains (infante.parm,
    derived in docs/ardusub.md; sub.parm's bang-bang the plane) hold the depth within 0.3 m of
    its mean for 120 s with the stern plane far from its 45 deg limit."""
    _need(ARDUSUB, "ArduSub", "AUVSIM_ARDUSUB_SITL")
    argv = ["sitl", "ardusub_infante", "--duration", "170", "--depth", "6"]
    argv += ["--out", str(tmp_path), "--timeout", "6"]
    with h.boot_ardusub(ARDUSUB, tmp_path, argv, mode=SUB_ALT_HOLD) as run:
        gcs = run.gcs
        with gcs.lock:
            gcs.rc_override = [1500, 1500, 1500, 1500, 1600, 1500, 1500, 1500]
        armed = gcs.attitude[-1][0] / 1000.0
        assert run.sim.wait(400.0) == 0, run.sim.output()
    record = RunRecord.load(tmp_path / "sitl.npz")
    t = record["t_s"]
    hold = (t > armed + 30.0) & (t <= armed + 150.0)
    depth = record["down_m"][hold]
    stern = np.degrees(np.abs(record["stern_cmd_rad"][hold])).max()
    deviation = float(np.abs(depth - depth.mean()).max())
    (tmp_path / "summary.json").write_text(json.dumps({
        "test": "ardusub_depth", "hold_s": float(t[hold][-1] - t[hold][0]),
        "mean_depth_m": float(depth.mean()), "max_deviation_m": deviation,
        "max_stern_deg": float(stern), "mean_surge_m_s": float(record["u_m_s"][hold].mean()),
    }, indent=1))  # fmt: skip
    assert t[hold][-1] - t[hold][0] > 119.0
    assert deviation < 0.3 and stern < 20.0, (deviation, stern)
    assert abs(depth.mean() - 6.0) < 0.5


# ============================================================================ mission
#: The shipped mission (telemetry/autopilots/ardusub/infante_mission.waypoints), NED [m].
MISSION_NED_M = ((60.0, 0.0, 6.0), (60.0, 60.0, 8.0), (0.0, 60.0, 6.0))


def test_shipped_mission_file_is_the_three_waypoints():
    from telemetry.autopilots import ARDUSUB_MISSION
    from telemetry.gcs.mission import load_wpl, waypoint_ned_m
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN

    items = load_wpl(ARDUSUB_MISSION)
    assert [i.seq for i in items] == [0, 1, 2, 3]
    assert items[0].frame == MAV.MAV_FRAME_GLOBAL  # ArduPilot's home item, overwritten
    for item, ned in zip(items[1:], MISSION_NED_M, strict=True):
        assert item.command == MAV.MAV_CMD_NAV_WAYPOINT
        assert item.frame == MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT  # Sub: ABOVE_HOME only
        assert item.params[0] == 0.0  # no hold: a fast waypoint (commands_logic.cpp)
        assert waypoint_ned_m(item, DEFAULT_ORIGIN) == pytest.approx(ned, abs=0.01)


@pytest.mark.slow
def test_ardusub_flies_the_mission_on_its_own_mission_engine(tmp_path):
    """A ground station uploads the shipped three-waypoint mission (5-10 m deep, 60 m legs)
    to ArduSub SITL, arms at the surface in ALT_HOLD and, once EKF3 uses the (USBL) GPS,
    sets AUTO. ArduSub's AP_Mission reports MISSION_ITEM_REACHED for each waypoint and
    auvsim's truth passes within 5 m horizontally and 1 m in depth of each."""
    _need(ARDUSUB, "ArduSub", "AUVSIM_ARDUSUB_SITL")
    from telemetry.autopilots import ARDUSUB_MISSION, ARDUSUB_MISSION_PARAMS
    from telemetry.gcs.mission import load_wpl

    argv = ["sitl", "ardusub_mission", "--out", str(tmp_path), "--timeout", "6"]
    marks = {}
    mission_params = [ARDUSUB_MISSION_PARAMS]
    with h.boot_ardusub(ARDUSUB, tmp_path, argv, mode=SUB_ALT_HOLD, params=mission_params) as run:
        gcs = run.gcs
        gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        gcs.upload_mission(load_wpl(ARDUSUB_MISSION))
        gcs.wait_for(lambda: any("is using GPS" in x for x in gcs.texts), 120, "EKF3 GPS")
        gcs.command_until_accepted(MAV.MAV_CMD_DO_SET_MODE, 1, SUB_AUTO, what="AUTO")
        marks["auto_s"] = gcs.attitude[-1][0] / 1000.0
        gcs.wait_for(lambda: len(gcs.reached) >= 3, 400, "MISSION_ITEM_REACHED 1..3")
        run.sub.stop()  # auvsim ends on SITL's silence (--timeout) and saves its record
        assert run.sim.wait(60.0) is not None, run.sim.output()
    record = RunRecord.load(tmp_path / "sitl.npz")
    flight = _save_mission_flight(tmp_path, record, gcs, marks["auto_s"])
    assert [seq for _, seq in gcs.reached[:3]] == [1, 2, 3], gcs.reached
    passes = missions.closest_approaches(flight, MISSION_NED_M)
    for ned, (horizontal, depth_error, _) in zip(MISSION_NED_M, passes, strict=True):
        assert horizontal < 5.0 and depth_error < 1.0, (ned, horizontal, depth_error)
    # ArduSub's own navigation (DVL + USBL through EKF3) against the truth, from AUTO on
    nav = missions.flight_metrics(flight, MISSION_NED_M)["navigation_rms_m"]
    assert nav < 1.0, nav


def _save_mission_flight(tmp_path, record, gcs, t_from_s):
    """The flight as ``auvsim missions`` reads it (``tmp_path/ardusub.json`` + its record),
    also copied to ``$AUVSIM_FLIGHTS_DIR`` when set: the truth, the waypoints ArduSub
    reported (its seq 1.. is waypoint 0..; seq 0 is home) and its GLOBAL_POSITION_INT in the
    origin's NED from ``t_from_s`` on (time_boot_ms = record time: SITL's clock is
    auvsim's)."""
    import os
    import shutil

    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_north_east_m

    positions = [row for row in gcs.positions if row[0] / 1000.0 >= t_from_s]
    ne = [flat_earth_north_east_m(lat / 1e7, lon / 1e7, *DEFAULT_ORIGIN[:2])
          for _, lat, lon, *_ in positions]  # fmt: skip
    t_alt = np.array([row[0] for row in gcs.altitudes]) / 1000.0
    t_pos = np.array([row[0] for row in positions]) / 1000.0
    estimate = {
        "t_s": t_pos,
        "north_m": np.array([n for n, _ in ne]),
        "east_m": np.array([e for _, e in ne]),
        "down_m": np.interp(t_pos, t_alt, [-row[1] / 1000.0 for row in gcs.altitudes]),
    }
    reached = [(seq - 1, ms / 1000.0) for ms, seq in gcs.reached]
    flight = missions.flight_from_record("ArduSub (AUTO)", record, reached, estimate, t_from_s)
    path = missions.save_flight(flight, record, tmp_path / "flight" / "ardusub.json")
    if out := os.environ.get("AUVSIM_FLIGHTS_DIR"):
        Path(out).mkdir(parents=True, exist_ok=True)
        for f in (path, path.with_suffix(".npz")):
            shutil.copy(f, Path(out) / f.name)
    return flight


# ====================================================================== PX4 heading / depth
PX4_OFFBOARD = 6  # PX4 custom main mode
PX4_AUTO, PX4_AUTO_MISSION = 4, 4  # main mode, sub mode
PX4_MISSION_MODE = PX4_AUTO << 16 | PX4_AUTO_MISSION << 24  # HEARTBEAT custom_mode
#: MANUAL_CONTROL z for about 375 N (the 2 m/s trim): PX4 maps z 0..1000 to throttle
#: -1..1, STABILIZED thrust = throttle * UUV_SGM_THRTL (1.0), 1 = 1500 N in auvsim.
PX4_CRUISE_Z = 625


def _px4_session(tmp_path, argv, body, params=None, attitude_hz=20, wait_s=240.0):
    """auvsim hil + PX4 + a ground station on 14550 (ATTITUDE at ``attitude_hz``);
    ``body(gcs, marks, px4)`` flies it after boot (with ``params`` set over MAVLink first),
    then auvsim has ``wait_s`` to end; returns (record, gcs, marks)."""
    sim = h.auvsim(["hil", "px4_infante", *argv, "--out", str(tmp_path), "--connect-timeout", "30"],
                   tmp_path, tmp_path / "auvsim.log")  # fmt: skip
    px4 = gcs = None
    marks = {}
    try:
        time.sleep(1.0)
        px4 = h.start_px4(PX4, tmp_path)
        gcs = h.GroundStation("udpin:127.0.0.1:14550")
        gcs.watch("auvsim", sim)
        gcs.watch("PX4 SITL", px4)
        gcs.start()
        gcs.wait_for(lambda: gcs.conn.target_system, 40, "PX4 heartbeat")
        gcs.set_interval(MAV.MAVLINK_MSG_ID_ATTITUDE, attitude_hz)
        gcs.wait_for(lambda: len(gcs.attitude) > 10, 40, "PX4 attitude")
        for name, value in (params or {}).items():
            gcs.set_param(name, value)
        body(gcs, marks, px4)
        assert sim.wait(wait_s) == 0, sim.output()
    finally:
        if gcs is not None:
            gcs.close()
        if px4 is not None:
            px4.stop()
        sim.stop()
    return RunRecord.load(tmp_path / "hil.npz"), gcs, marks


def _sim_s(gcs) -> float:
    """The autopilot's latest ATTITUDE time as auvsim sim time [s] (time_boot = sim + 1 s)."""
    return gcs.attitude[-1][0] / 1000.0 - 1.0


def _wait_sim(gcs, t_s, what):
    gcs.wait_for(lambda: _sim_s(gcs) > t_s, 300.0, what)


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


def px4_heading_run(tmp_path, params=None, stick_r=500):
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

    argv = [
        "--duration",
        "245",
        "--depth",
        "6",
        "--no-at-rest",
        "--speed",
        "2",
        "--speed-factor",
        "8",
    ]
    record, gcs, marks = _px4_session(tmp_path, argv, fly, params)
    estimate = _heading_metrics(record, marks, *_px4_heading_estimate(gcs))
    return record, gcs, marks, {"truth": _heading_metrics(record, marks), "px4": estimate}


@pytest.mark.slow
def test_px4_holds_the_heading_and_settles_after_a_yaw_stick(tmp_path):
    """STABILIZED at 2 m/s with the airframe's yaw gains (derived in docs/px4.md, "Heading
    hold (PX4)"): PX4's heading within 2 deg of the held one (its mean) for 120 s, rudder far
    from its limit; after a 5 s yaw stick and release, settled within 2 deg in <= 30 s with
    no growing oscillation. The truth follows PX4's heading up to EKF2's heading error
    (1.5-2.7 deg RMS measured with the "typical" sensors), so it gets the looser bound."""
    _need(PX4, "PX4", "AUVSIM_PX4_SITL")
    record, gcs, marks, m = px4_heading_run(tmp_path)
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


#: SET_POSITION_TARGET_LOCAL_NED type_mask: z position only (x, y, velocity, acceleration,
#: yaw rate ignored; yaw used), as PX4's mavlink_receiver reads it.
Z_ONLY_MASK = 0b0000_1101_1111_1011


def _arm_stabilized_at_cruise(gcs, marks):
    """Sticks centred, STABILIZED, armed, then the cruise throttle; marks["armed"] [sim s]."""
    with gcs.lock:
        gcs.manual = (0, 0, 500, 0)
    gcs.command_until_accepted(MAV.MAV_CMD_DO_SET_MODE, 1, PX4_STABILIZED, what="mode")
    gcs.command_until_accepted(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arming")
    with gcs.lock:
        gcs.manual = (0, 0, PX4_CRUISE_Z, 0)
    marks["armed"] = _sim_s(gcs)


def px4_depth_run(tmp_path, params=None, depth_target_m=8.0, offboard_s=60.0):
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
    record, gcs, marks = _px4_session(tmp_path, [*argv, "--speed-factor", "8"], fly, params)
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


def _px4_mission_items():
    """The issue's mission in PX4's convention (item 0 is the first waypoint, no home):
    NAV_WAYPOINT, GLOBAL_RELATIVE_ALT_INT, acceptance radius 3 m."""
    from telemetry.gcs.mission import item_from_ned_m
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN

    return [item_from_ned_m(seq, ned, DEFAULT_ORIGIN, radius_m=3.0)
            for seq, ned in enumerate(MISSION_NED_M)]  # fmt: skip


def px4_mission_run(tmp_path, mission_s=90.0):
    """At the surface at 2 m/s (GPS fix): upload the issue's mission, arm in STABILIZED, set
    AUTO.MISSION and fly ``mission_s`` of sim time. marks: mission_ack, mode_acks, start."""

    def fly(gcs, marks, px4):
        gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5)
        gcs.set_interval(MAV.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, 5)
        gcs.set_interval(MAV.MAVLINK_MSG_ID_MISSION_CURRENT, 2)
        gcs.wait_for(lambda: gcs.positions and gcs.positions[-1][1] != 0, 120, "global position")
        marks["mission_ack"] = gcs.upload_mission(_px4_mission_items())
        with gcs.lock:
            gcs.manual = (0, 0, 500, 0)
        gcs.command_until_accepted(MAV.MAV_CMD_DO_SET_MODE, 1, PX4_STABILIZED, what="mode")
        gcs.command_until_accepted(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arming")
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
    return _px4_session(tmp_path, [*argv, "--speed-factor", "8"], fly)


@pytest.mark.slow
def test_px4_holds_pitch_but_no_mode_closes_a_depth_loop_on_the_fins(tmp_path):
    """What the shipped PX4 does with depth on a fin-steered hull (docs/px4.md "Depth"):
    STABILIZED holds the pitch level with the stern plane far from its limit, so the depth
    only drifts with PX4's pitch error; OFFBOARD with a depth setpoint 2 m deeper (PX4's
    SET_POSITION_TARGET_LOCAL_NED, z only) is accepted, but uuv_pos_control's depth command
    is a body z thrust that the fixed-wing allocation puts on no actuator: the stern plane
    stays near 0 and the hull does not go deeper. A build that dives here needs docs/px4.md
    updated."""
    _need(PX4, "PX4", "AUVSIM_PX4_SITL")
    record, gcs, marks, m = px4_depth_run(tmp_path, depth_target_m=8.0, offboard_s=60.0)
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


@pytest.mark.slow
def test_px4_accepts_the_mission_but_nothing_flies_it(tmp_path):
    """The issue's mission on the shipped build (docs/px4.md "Missions"): PX4 accepts the
    upload, enters AUTO.MISSION ("Executing Mission") and its navigator's setpoint is the
    first waypoint, but no module turns that into a trajectory_setpoint: uuv_pos_control
    steers for its zero-initialised setpoint instead and asks for thrust astern, which the
    propeller cannot give, so the commanded thrust is 0 and no waypoint is reached. A build
    that flies it needs docs/px4.md updated."""
    _need(PX4, "PX4", "AUVSIM_PX4_SITL")
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_lat_lon

    record, gcs, marks = px4_mission_run(tmp_path, mission_s=60.0)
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


@pytest.mark.slow
def test_px4_steers_while_auvsim_holds_the_depth_split(tmp_path):
    """The split for the shipped PX4 (docs/px4.md "Depth"): ``auvsim hil --depth-hold 8``.
    PX4 flies STABILIZED from 6 m deep (its yaw loop on the rudder, the propeller from the
    throttle); auvsim's NHSF diving law takes the hull to 8 m on the stern plane and holds
    it within 0.3 m for 120 s with the plane far from its limit, while PX4's elevator
    output goes unused (recorded)."""
    _need(PX4, "PX4", "AUVSIM_PX4_SITL")

    def fly(gcs, marks, px4):
        _arm_stabilized_at_cruise(gcs, marks)
        _wait_sim(gcs, marks["armed"] + 170.0, "depth hold")

    argv = ["--duration", "200", "--depth", "6", "--no-at-rest", "--speed", "2",
            "--depth-hold", "8", "--speed-factor", "8"]  # fmt: skip
    record, gcs, marks = _px4_session(tmp_path, argv, fly)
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
