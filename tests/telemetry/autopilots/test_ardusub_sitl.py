"""The real ArduSub flies the simulated INFANTE: ArduSub SITL against ``auvsim sitl``,
started from the binaries that AUVSIM_ARDUSUB_SITL (a folder with ardusub and sub.parm)
points at; skipped otherwise (the fixtures of conftest.py).

The attitude tests: auvsim and ArduSub boot, the estimator aligns (arming is refused
before), the vehicle arms, STABILIZE takes a yaw-right stick (RC override) and the vehicle
turns to starboard; ArduSub's attitude agrees with auvsim's truth within 2 deg RMS; no
fail-safe step after the first actuator message. Then navigation on the DVL and USBL,
heading and depth hold, and the shipped mission on ArduSub's own mission engine. Ports:
9002 (JSON) and 5760 (MAVLink).
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from pymavlink import mavutil

from auvsim.experiments import missions
from telemetry.record import RunRecord
from tests.telemetry.autopilots import sitl_helpers as h
from tests.telemetry.autopilots.sitl_helpers import MISSION_NED_M, RMS_LIMIT_DEG

MAV = mavutil.mavlink
SUB_STABILIZE, SUB_ALT_HOLD, SUB_AUTO = 0, 2, 3  # ArduSub mode numbers (Sub/mode.h)
SITL_RATE = 400  # ArduSub SITL frames per second of sim time (one record row each)


def _sub_run(boot_ardusub, duration_s, speedup, stall=None):
    """ArduSub STABILIZE, ahead and yaw right; ``stall`` = (wall delay, pause) SIGSTOPs it."""
    marks = {}
    with boot_ardusub(
        "ardusub_infante", ["--duration", str(duration_s)], speedup=speedup, mode=SUB_STABILIZE,
        attitude_hz=50,
    ) as run:  # fmt: skip
        gcs = run.gcs
        with gcs.lock:  # RC5 forward, slowly, then RC4 yaw right: ArduSub's AHRS tilt error
            # grows with the centripetal acceleration of the turn (u r, about u^2 here)
            gcs.rc_override = [1500, 1500, 1500, 1500, 1600, 1500, 1500, 1500]
        time.sleep(2.0 / speedup)
        marks["yaw_ms"] = gcs.attitude[-1][0]
        with gcs.lock:
            gcs.rc_override = [1500, 1500, 1500, 1600, 1600, 1500, 1500, 1500]
        if stall:
            marks["stop_ms"] = h.pause(run.autopilot, gcs, *stall)
        record = run.finished(90.0)
    return record, gcs, marks


@pytest.mark.slow
def test_ardusub_flies_infante_through_the_simplerov5_mixer(boot_ardusub, tmp_path):
    record, gcs, marks = _sub_run(boot_ardusub, 40, speedup=4)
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
    h.write_summary(tmp_path, "ardusub", record, rms, n, errors, yaw_turn_deg=turn)
    assert n > 500 and np.all(rms < RMS_LIMIT_DEG), (rms, n)


@pytest.mark.slow
def test_ardusub_paused_for_3_s_keeps_one_frame_lag(boot_ardusub, tmp_path):
    """SIGSTOP ArduSub for 3 s mid-turn: afterwards every new frame is answered exactly once
    (re-sent frames skipped or drained), so ArduSub keeps reading the state of its latest
    frame -- the one-frame lag of lockstep -- and its attitude still agrees with the truth."""
    record, gcs, marks = _sub_run(boot_ardusub, 30, speedup=1, stall=(3.0, 3.0))
    meta = record.metadata
    assert meta["outcome"] == "completed" and meta["end"] == "duration"
    assert meta["replies"] == meta["frames"] and meta["lost_frames"] == 0
    counts = record["frame_count"][:-1]
    assert np.all(np.diff(counts) == 1)  # every frame once, in order, before and after
    t_stop = marks["stop_ms"] / 1000.0
    rms, n = h.attitude_error_rms_deg(gcs.attitude, record, 0.0, t_stop + 1.0)
    h.write_summary(tmp_path, "ardusub_stall", record, rms, n, stop_at_s=t_stop)
    assert n > 200 and np.all(rms < RMS_LIMIT_DEG), (rms, n)
    assert math.isfinite(rms[2])


# ============================================================================ navigation
@pytest.mark.slow
def test_ardusub_navigates_underwater_on_the_dvl_and_usbl(boot_ardusub, tmp_path):
    """2 m deep, heading east at 2 m/s and coasting, no SITL GPS (GPS1_TYPE 14): EKF3 fuses
    the DVL (VISION_POSITION_DELTA) and takes the USBL fixes (GPS_INPUT) over auvsim's
    second MAVLink link, and its global position and velocity follow the truth."""
    argv = ["--duration", "70", "--yaw", "90"]
    with boot_ardusub("ardusub_infante", argv, mode=None) as run:
        gcs = run.gcs
        gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        record = run.finished(90.0)
    texts = " | ".join(gcs.texts)
    assert "EKF3 IMU0 fusing odometry" in texts and "EKF3 IMU0 is using GPS" in texts, texts
    nav = record.metadata["navigation"]
    assert nav["vision_position_delta"] > 250 and nav["gps_input"] > 250, nav  # 5 Hz, 70 s
    assert record["down_m"].min() > 1.0  # underwater all along
    errors = h.navigation_errors(gcs, record, 0.0, 50.0)  # EKF3 takes the GPS at about 40 s
    rms = h.write_navigation_summary(tmp_path, "ardusub_navigation", errors, record)
    assert len(errors) > 50, errors
    # USBL 1-sigma at 30-100 m: 0.3-1 m per axis; DVL 1 % of 2 m/s = 2 cm/s.
    assert np.all(rms[:2] < 1.5) and np.all(rms[2:] < 0.15), rms


# ============================================================================ heading hold
@pytest.mark.slow
def test_ardusub_holds_the_heading_and_settles_after_a_yaw_stick(boot_ardusub, tmp_path):
    """STABILIZE at 2 m/s (RC5 forward 1600: about 375 N, the 2 m/s trim), sticks centred:
    the shipped gains (infante.parm, derived in docs/ardusub.md) hold the heading within 2 deg
    of its mean for 120 s with the rudder far from its limit; after a 5 s yaw stick and
    release the heading settles within 2 deg in <= 30 s and stays (no growing oscillation).
    ArduSub's default yaw gains give a growing 19 s oscillation on this hull."""
    centred = [1500, 1500, 1500, 1500, 1600, 1500, 1500, 1500]
    marks = {}
    with boot_ardusub("ardusub_infante", ["--duration", "200"], mode=SUB_STABILIZE) as run:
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
        record = run.finished(120.0)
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


@pytest.mark.slow
def test_ardusub_holds_the_heading_against_the_papers_disturbance(boot_ardusub, tmp_path):
    """The world's w1 reaches the hull under a real autopilot: ``auvsim sitl`` with the
    paper's [disturbance] (steering.toml: band-limited w1, PSD 10, and w2, PSD 1e-5, on the
    yaw ArduSub's compass is computed from) records the streams of its seed at every frame,
    and ArduSub's STABILIZE at 2 m/s, sticks centred, holds the heading within 2 deg of its
    mean for 60 s (the disturbance's sway force and yaw moment have a standard deviation of
    sqrt(10 / 0.1) = 10 N and 10 N m: the heading loop absorbs them)."""
    from importlib import resources

    from auvsim.scenarios.scenario import load_scenario

    shipped = resources.files("auvsim.scenarios") / "autopilot" / "ardusub_infante.toml"
    paper = load_scenario("steering").disturbance
    scenario = tmp_path / "ardusub_disturbed.toml"
    scenario.write_text(shipped.read_text(encoding="utf-8") + """
[disturbance]               # the paper's (auvsim/scenarios/steering.toml)
c_s1 = 1.0
c_s2 = 1.0
c_s3 = 0.1
sample_time_s = 0.1
[disturbance.process]
kind = "band_limited"
psd = 10.0
[disturbance.measurement]
kind = "band_limited"
psd = 1e-5
""", encoding="utf-8")  # fmt: skip
    centred = [1500, 1500, 1500, 1500, 1600, 1500, 1500, 1500]
    with boot_ardusub(str(scenario), ["--duration", "90"], mode=SUB_STABILIZE) as run:
        gcs = run.gcs
        with gcs.lock:
            gcs.rc_override = centred
        armed = gcs.attitude[-1][0] / 1000.0
        record = run.finished(120.0)
    t = record["t_s"]
    w1, w2 = paper.make_noises(0)  # the scenario's [sensors] seed = 0
    np.testing.assert_array_equal(record["w1_n"], [w1(x) for x in t])
    np.testing.assert_array_equal(record["w2_rad"], [w2(x) for x in t])
    assert record["w1_n"].std() == pytest.approx(math.sqrt(10.0 / 0.1), rel=0.2)
    yaw = np.degrees(np.unwrap(record["yaw_rad"]))
    hold = (t > armed + 20.0) & (t < armed + 80.0)
    deviation = float(np.abs(yaw[hold] - yaw[hold].mean()).max())
    (tmp_path / "summary.json").write_text(json.dumps({
        "test": "ardusub_heading_disturbed", "hold_s": float(t[hold][-1] - t[hold][0]),
        "hold_max_deviation_deg": deviation,
        "max_rudder_deg": float(np.degrees(np.abs(record["rudder_cmd_rad"][hold])).max()),
    }, indent=1))  # fmt: skip
    assert t[hold][-1] - t[hold][0] > 59.0
    assert deviation < 2.0, deviation


# ============================================================================ depth hold
@pytest.mark.slow
def test_ardusub_alt_hold_holds_the_depth_through_the_stern_plane(boot_ardusub, tmp_path):
    """ALT_HOLD at 6 m and 2 m/s (RC5 forward 1600): the shipped PSC gains (infante.parm,
    derived in docs/ardusub.md; sub.parm's bang-bang the plane) hold the depth within 0.3 m of
    its mean for 120 s with the stern plane far from its 45 deg limit."""
    argv = ["--duration", "170", "--depth", "6"]
    with boot_ardusub("ardusub_infante", argv, mode=SUB_ALT_HOLD) as run:
        gcs = run.gcs
        with gcs.lock:
            gcs.rc_override = [1500, 1500, 1500, 1500, 1600, 1500, 1500, 1500]
        armed = gcs.attitude[-1][0] / 1000.0
        record = run.finished(400.0)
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


#: The shipped missions flown (auvsim.experiments.missions.MISSIONS): square's corners are
#: 90 deg, corner135's second one 135 deg (its next waypoint behind the hull).
MISSION_NAMES = ("square", "corner135")
ARDUSUB_FLIGHT_NAME = "ArduSub AUTO (SimpleROV-5 fin mixer)"


@pytest.mark.slow
@pytest.mark.parametrize("mission", MISSION_NAMES)
def test_ardusub_flies_the_mission_on_its_own_mission_engine(boot_ardusub, tmp_path, mission):
    """A ground station uploads the mission (5-10 m deep, 56-60 m legs; square from the
    shipped file) to ArduSub SITL, arms at the surface in ALT_HOLD and, once EKF3 uses the
    (USBL) GPS, sets AUTO. ArduSub's AP_Mission reports MISSION_ITEM_REACHED for each
    waypoint, in order and once each; auvsim's truth passes within 5 m horizontally and 1 m
    in depth of each, and at every corner the rudder is at its limit for at most 10 s
    (issue 28; docs/ardusub.md, "Corners"). Issue 28's overshoot bound (10 m outside each
    corner) is not met yet (13.8 m at square's corners, 17.6 m at corner135's 135 deg one,
    2026-12-22): the test is an expected failure while it is exceeded, and passes once
    it is not."""
    from telemetry.autopilots import ARDUSUB_MISSION_PARAMS

    waypoints = missions.MISSIONS[mission]
    items = h.ardusub_mission_items(waypoints)
    mission_params = [ARDUSUB_MISSION_PARAMS]
    with boot_ardusub("ardusub_mission", mode=SUB_ALT_HOLD, params=mission_params) as run:
        gcs = run.gcs
        if mission == "square":
            auto_s = h.start_shipped_mission(gcs)
        else:
            auto_s = h.start_mission(gcs, items)
        n = len(waypoints)
        gcs.wait_for(lambda: len(gcs.reached) >= n, 500, f"MISSION_ITEM_REACHED 1..{n}")
        # 10 s more of ArduSub's time: a repeated or late report would show
        last_s = gcs.attitude[-1][0] / 1000.0
        gcs.wait_for(lambda: gcs.attitude[-1][0] / 1000.0 > last_s + 10.0, 60, "10 s more")
        run.autopilot.stop()  # auvsim ends on SITL's silence (--timeout) and saves its record
        assert run.sim.wait(60.0) is not None, run.sim.output()
    record = RunRecord.load(run.record_path)
    flight = _save_mission_flight(tmp_path, record, gcs, auto_s, waypoints, mission)
    metrics = missions.flight_metrics(flight, waypoints)
    summary = {k: metrics[k] for k in ("closest", "corners", "time_to_finish_s",
                                       "cross_track_rms_m", "navigation_rms_m")}  # fmt: skip
    (tmp_path / "summary.json").write_text(json.dumps(
        {"mission": mission, "reached": gcs.reached, "auto_s": auto_s, **summary},
        indent=1, default=float))  # fmt: skip
    assert [seq for _, seq in gcs.reached] == list(range(1, n + 1)), (gcs.reached, summary)
    for ned, (horizontal, depth_error, _) in zip(waypoints, metrics["closest"], strict=True):
        assert horizontal < missions.HORIZONTAL_TOLERANCE_M, (ned, summary)
        assert depth_error < missions.DEPTH_TOLERANCE_M, (ned, summary)
    for corner in metrics["corners"]:
        assert corner["rudder_at_limit_s"] <= missions.CORNER_RUDDER_LIMIT_S, summary
    # ArduSub's own navigation (DVL + USBL through EKF3) against the truth, from AUTO on
    assert metrics["navigation_rms_m"] < 1.0, summary
    wide = [c["overshoot_m"] for c in metrics["corners"]
            if c["overshoot_m"] > missions.CORNER_OVERSHOOT_LIMIT_M]  # fmt: skip
    if wide:  # known: the turn starts at the waypoint (docs/ardusub.md, "Corners")
        pytest.xfail(f"corner overshoot {wide} m > {missions.CORNER_OVERSHOOT_LIMIT_M} m")


def _save_mission_flight(tmp_path, record, gcs, t_from_s, waypoints=MISSION_NED_M, mission=""):
    """The flight as ``auvsim missions`` reads it (``tmp_path/flight/ardusub[_MISSION].json``
    + its record, :func:`sitl_helpers.mission_flight`), also copied to
    ``$AUVSIM_FLIGHTS_DIR`` when set; returns the flight."""
    flight = h.mission_flight(ARDUSUB_FLIGHT_NAME, record, gcs, t_from_s,
                              waypoints_ned_m=waypoints)  # fmt: skip
    name = f"ardusub_{mission}" if mission else "ardusub"
    h.save_mission_flight(flight, record, tmp_path / "flight" / f"{name}.json")
    return flight
