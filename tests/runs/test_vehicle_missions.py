"""The ground-station vehicle at its boundaries: 100/101 mission items, a parameter just
below its minimum, a 30 m acceptance radius, partial missions, DO_JUMP, RTL, loiter, the
one-path mode identity, the failsafes (link loss, geofence, battery) and the telemetry at
depth and heading.

Most tests fly the vehicle without sockets (``run_vehicle(vehicle, None, ...)`` as fast as
it computes) and check its own record; the telemetry test goes through pymavlink on
loopback. Every check of an effect reads positions from the record, not the vehicle's own
event bookkeeping alone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from auvsim.runs.gcs_vehicle import SimulatedVehicle, run_vehicle
from telemetry.gcs import commands as cmds
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import MissionItem, MissionState, item_from_ned_m
from tests.runs.test_vehicle import Gcs, flying

#: The model's water (model/infante.xml) for SCALED_PRESSURE.
ENDPOINT_WATER = {"water_density_kg_m3": 1025.0, "gravity_m_s2": 9.81}

FAST = 1e6  # speed factor: as fast as it computes


def vehicle_at(depth_m=10.0, **kw):
    return SimulatedVehicle(start_position_ned_m=(0.0, 0.0, depth_m), **kw)


def wire(msg, src=(255, 190)):
    return M.MAVLink(None, 1, 1).parse_buffer(msg.pack(M.MAVLink(None, *src)))[0]


def upload(vehicle, items):
    """Run a whole upload through the vehicle's protocol; returns the MISSION_ACK type."""
    replies = vehicle.mission.handle(wire(M.MAVLink_mission_count_message(1, 1, len(items))),
                                     "gcs", 0.0)  # fmt: skip
    while replies:
        msg = replies[0][1]
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        replies = vehicle.mission.handle(wire(items[msg.seq].to_item_int(1, 1)), "gcs", 0.0)
    return None


def positions(record):
    return np.column_stack([record["north_m"], record["east_m"], record["down_m"]])


def events(record, kind):
    return [e for e in record.metadata["events"] if e["event"] == kind]


def do_item(seq, command, p1=0.0, p2=0.0):
    return MissionItem(seq, M.MAV_FRAME_MISSION, command, 0.0, 0.0, 0.0, (p1, p2, 0.0, 0.0))


# ----------------------------------------------------------------------------- items
def test_a_100_item_mission_is_accepted_and_101_refused():
    vehicle = vehicle_at()
    # a lawnmower of 100 waypoints 30 m apart, all within reach of the flat-earth map
    points = [(30.0 * (k // 10), 30.0 * (k % 10 if (k // 10) % 2 == 0 else 9 - k % 10), 10.0)
              for k in range(100)]  # fmt: skip
    items = [item_from_ned_m(k, p, vehicle.origin) for k, p in enumerate(points)]
    assert upload(vehicle, items) == M.MAV_MISSION_ACCEPTED
    assert len(vehicle.mission.items) == 100
    extra = item_from_ned_m(100, (300.0, 0.0, 10.0), vehicle.origin)
    replies = vehicle.mission.handle(wire(M.MAVLink_mission_count_message(1, 1, 101)), "g", 0.0)
    assert replies[0][1].type == M.MAV_MISSION_NO_SPACE
    assert "101 items: at most 100" in replies[1][1].text
    check = vehicle.mission.check([*items, extra])  # the same limit on a whole item list
    assert check.result == M.MAV_MISSION_NO_SPACE
    assert len(vehicle.mission.items) == 100  # the accepted mission stays


@pytest.mark.parametrize(
    "item, result, words",
    [
        (MissionItem(1, 3, M.MAV_CMD_NAV_LAND, 38.7, -9.2, 0.0), M.MAV_MISSION_UNSUPPORTED,
         "NAV_LAND (21) unsupported"),
        (do_item(1, M.MAV_CMD_DO_JUMP, 1, 1), M.MAV_MISSION_INVALID_PARAM1, "DO_JUMP to 1"),
        (do_item(1, M.MAV_CMD_DO_JUMP, 0, -1), M.MAV_MISSION_INVALID_PARAM2, "forever"),
        (do_item(1, M.MAV_CMD_DO_CHANGE_SPEED, 1, 3.5), M.MAV_MISSION_INVALID_PARAM2,
         "1..3 m/s"),
    ],
)  # fmt: skip
def test_items_the_vehicle_cannot_fly_are_refused_naming_item_and_command(item, result, words):
    vehicle = vehicle_at()
    items = [item_from_ned_m(0, (100.0, 0.0, 10.0), vehicle.origin), item]
    check = vehicle.mission.check(items)
    assert check.result == result and words in check.reason and "item 1" in check.reason


def test_a_parameter_just_below_its_minimum_is_refused_and_at_it_accepted():
    vehicle = vehicle_at()
    below = float(np.nextafter(np.float32(0.5), np.float32(0.0)))  # WP_RADIUS_M minimum 0.5
    replies = vehicle.params.handle(
        wire(M.MAVLink_param_set_message(1, 1, b"WP_RADIUS_M", below, M.MAV_PARAM_TYPE_REAL32)),
        "gcs",
    )
    assert replies[0][1].param_value == 5.0  # the value kept
    assert "outside 0.5..50" in replies[1][1].text
    assert vehicle.params.set("WP_RADIUS_M", 0.5) is None and vehicle.params["WP_RADIUS_M"] == 0.5
    assert vehicle.params.set("FS_GCS_ACTION", 1.5) == "not a whole number"


def test_an_item_radius_of_30_m_is_reached_at_25_m_and_the_default_5_m_is_not():
    """Waypoint 0 dead ahead at 200 m with param2 = 30 m: reached when the record's
    position first comes within 30 m (so at 25 m it already is); waypoint 1 with param2 = 0
    keeps WP_RADIUS_M = 5 m."""
    vehicle = vehicle_at()
    items = [item_from_ned_m(0, (200.0, 0.0, 10.0), vehicle.origin, radius_m=30.0),
             item_from_ned_m(1, (400.0, 0.0, 10.0), vehicle.origin)]  # fmt: skip
    vehicle.mission.set_items(items)
    assert vehicle.start_mission(0, 0) is None
    r = run_vehicle(vehicle, None, speed_factor=FAST, duration_s=260.0)
    reached = {e["seq"]: e for e in events(r, "reached")}
    pos = positions(r)
    d0 = np.linalg.norm(pos - (200.0, 0.0, 10.0), axis=1)
    k = int(np.searchsorted(r["t_s"], reached[0]["t_s"]))
    assert 25.0 < d0[k] <= 30.0 + 0.3  # within one 0.1 s step (0.2 m) of the 30 m circle
    first_inside = int(np.argmax(d0 <= 30.0))
    assert abs(r["t_s"][first_inside] - reached[0]["t_s"]) <= 0.11
    assert r["t_s"][int(np.argmax(d0 <= 25.0))] > reached[0]["t_s"]  # 25 m: already reached
    assert reached[1]["distance_m"] <= 5.0


def test_mission_start_0_1_ends_after_item_1():
    vehicle = vehicle_at()
    points = [(100.0, 0.0, 10.0), (100.0, 100.0, 12.0), (0.0, 100.0, 10.0)]
    vehicle.mission.set_items([item_from_ned_m(k, p, vehicle.origin) for k, p in enumerate(points)])
    request = cmds.decode_command(M.MAV_CMD_MISSION_START, [0, 1])
    assert vehicle.apply(request) is None and vehicle.custom_mode == ident.MODE_MISSION
    r = run_vehicle(vehicle, None, speed_factor=FAST, duration_s=400.0)
    assert [e["seq"] for e in events(r, "reached")] == [0, 1]
    assert r.metadata["events"][-1]["event"] == "mission complete"
    assert vehicle.mission_current() == (1, 3, MissionState.COMPLETE)
    assert vehicle.custom_mode == ident.MODE_HOLD
    assert np.linalg.norm(positions(r) - points[2], axis=1).min() > 50.0  # item 2 never flown


def test_do_jump_repeats_the_loop_then_goes_on():
    """wp0, wp1, DO_JUMP to 0 once, wp3: the record passes wp0 twice, then ends at wp3."""
    vehicle = vehicle_at()
    o = vehicle.origin
    items = [item_from_ned_m(0, (120.0, 0.0, 10.0), o),
             item_from_ned_m(1, (120.0, 120.0, 10.0), o),
             do_item(2, M.MAV_CMD_DO_JUMP, 0, 1),
             item_from_ned_m(3, (0.0, 200.0, 10.0), o)]  # fmt: skip
    assert upload(vehicle, items) == M.MAV_MISSION_ACCEPTED
    assert vehicle.start_mission(0, 0) is None
    r = run_vehicle(vehicle, None, speed_factor=FAST, duration_s=900.0)
    assert [e["seq"] for e in events(r, "reached")] == [0, 1, 2, 0, 1, 2, 3]
    near_wp0 = np.linalg.norm(positions(r) - (120.0, 0.0, 10.0), axis=1) < 5.0
    passes = int(np.sum(np.diff(near_wp0.astype(int)) == 1)) + int(near_wp0[0])
    assert passes == 2
    assert r.metadata["events"][-1]["event"] == "mission complete"
    last = events(r, "reached")[-1]
    k = int(np.searchsorted(r["t_s"], last["t_s"]))
    assert np.linalg.norm(positions(r)[k] - (0.0, 200.0, 10.0)) <= 5.0


def test_rtl_item_brings_the_vehicle_home_to_the_surface():
    vehicle = vehicle_at()
    items = [item_from_ned_m(0, (150.0, 50.0, 12.0), vehicle.origin),
             do_item(1, M.MAV_CMD_NAV_RETURN_TO_LAUNCH)]  # fmt: skip
    assert upload(vehicle, items) == M.MAV_MISSION_ACCEPTED
    assert vehicle.start_mission(0, 0) is None
    r = run_vehicle(vehicle, None, speed_factor=FAST, duration_s=500.0)
    done = events(r, "reached")[-1]
    assert done["seq"] == 1 and r.metadata["events"][-1]["event"] == "mission complete"
    k = int(np.searchsorted(r["t_s"], done["t_s"]))
    assert np.linalg.norm(positions(r)[k, :2]) <= 5.0  # WP_RADIUS_M of home
    assert r["down_m"][k] < 1.5 and r["down_m"][-1] < 0.5  # at the surface


# ----------------------------------------------------------------------------- modes
INTENTS = {
    ident.MODE_MISSION: [
        (M.MAV_CMD_DO_SET_MODE, [129, 4, 4]),  # MAVSDK / QGC on PX4
        (M.MAV_CMD_DO_SET_MODE, [M.MAV_MODE_AUTO_ARMED]),  # base-mode flags
        (M.MAV_CMD_DO_SET_MODE, [4]),  # MAVProxy's `mode 4`
        (M.MAV_CMD_MISSION_START, [0, 0]),
        ("SET_MODE", [M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ident.MODE_MISSION]),
    ],
    ident.MODE_RTL: [
        (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, []),
        (M.MAV_CMD_DO_SET_MODE, [1, 4, 5]),
        ("SET_MODE", [1, ident.MODE_RTL]),
    ],
    ident.MODE_HOLD: [
        (M.MAV_CMD_DO_SET_MODE, [1, 4, 3]),
        (M.MAV_CMD_DO_SET_MODE, [M.MAV_MODE_STABILIZE_ARMED]),
        ("SET_MODE", [1, ident.MODE_HOLD]),
    ],
    ident.MODE_HEADING_DEPTH: [
        (M.MAV_CMD_DO_SET_MODE, [1, 6, 0]),
        (M.MAV_CMD_DO_SET_MODE, [M.MAV_MODE_GUIDED_ARMED]),
        (M.MAV_CMD_CONDITION_YAW, [90, 0, 0, 0]),
        ("SET_MODE", [1, ident.MODE_HEADING_DEPTH]),
    ],
}


@pytest.mark.parametrize(
    "mode, path", [(m, p) for m, paths in INTENTS.items() for p in paths], ids=str
)
def test_every_path_to_one_intent_lands_in_the_same_mode(mode, path):
    from telemetry.gcs.vehicle_endpoint import VehicleEndpoint

    vehicle = vehicle_at()
    vehicle.mission.set_items([item_from_ned_m(0, (200.0, 0.0, 10.0), vehicle.origin)])
    command, params = path
    with VehicleEndpoint("udpin:127.0.0.1:0", vehicle, vehicle.params, vehicle.mission,
                         **ENDPOINT_WATER) as ep:  # fmt: skip
        if command == "SET_MODE":
            ep._handle(("127.0.0.1", 1), wire(M.MAVLink_set_mode_message(1, *params)), 0.0)
        else:
            ep._handle(("127.0.0.1", 1), wire(M.MAVLink_command_long_message(
                1, 1, command, 0, *(list(params) + [0] * (7 - len(params))))), 0.0)  # fmt: skip
    assert vehicle.custom_mode == mode, ident.MODE_NAMES.get(vehicle.custom_mode)


@pytest.mark.parametrize("params", [[1, 1, 0], [1, 3, 0], [1, 4, 2], [1, 7, 0], [192], [1, 3]])
def test_modes_the_vehicle_cannot_fly_are_denied_with_a_statustext(params):
    vehicle = vehicle_at()
    before = vehicle.custom_mode
    got = cmds.decode_command(M.MAV_CMD_DO_SET_MODE, params)
    assert isinstance(got, cmds.Refusal) and got.result == M.MAV_RESULT_DENIED
    assert "unsupported" in got.reason or "manual" in got.reason
    assert vehicle.custom_mode == before


def test_mission_mode_while_disarmed_is_denied_not_reinterpreted():
    vehicle = vehicle_at(armed=False)
    vehicle.mission.set_items([item_from_ned_m(0, (200.0, 0.0, 10.0), vehicle.origin)])
    refusal = vehicle.apply(cmds.SetMode(ident.MODE_MISSION))
    assert refusal.result == M.MAV_RESULT_DENIED and "arm" in refusal.reason
    assert vehicle.custom_mode == ident.MODE_HOLD


# ----------------------------------------------------------------------------- failsafes
def mission_vehicle(**params):
    vehicle = vehicle_at()
    for name, value in params.items():
        assert vehicle.params.set(name, value) is None, name
    points = [(300.0, 0.0, 10.0), (300.0, 300.0, 10.0)]
    vehicle.mission.set_items([item_from_ned_m(k, p, vehicle.origin) for k, p in enumerate(points)])
    assert vehicle.start_mission(0, 0) is None
    return vehicle


@pytest.mark.parametrize("action, mode", [(0, ident.MODE_MISSION), (1, ident.MODE_HOLD),
                                          (2, ident.MODE_SURFACE)])  # fmt: skip
def test_link_loss_failsafe_takes_the_configured_action(action, mode):
    """The ground station falls silent at t = 20 s (a fake silence clock): at 10 s of
    silence (FS_GCS_TIMEOUT) the vehicle goes on (0), holds (1) or surfaces (2)."""
    vehicle = mission_vehicle(FS_GCS_ACTION=action, FS_GCS_TIMEOUT=10)
    vehicle.link_silence_s = lambda: max(0.0, vehicle.state.time_s - 20.0)
    r = run_vehicle(vehicle, None, speed_factor=FAST, duration_s=60.0)
    (event,) = events(r, "link failsafe")
    assert event["t_s"] == pytest.approx(30.0, abs=0.11)
    k = int(np.searchsorted(r["t_s"], event["t_s"]))
    assert r["mode"][k - 2] == ident.MODE_MISSION and r["mode"][-1] == mode
    if action == 2:
        assert r["depth_desired_m"][-1] == 0.0 and r["down_m"][-1] < r["down_m"][k] - 3.0
    if action == 1:
        assert r["depth_desired_m"][-1] == pytest.approx(r["down_m"][k], abs=0.05)


def test_link_silence_is_measured_from_the_last_good_frame():
    from telemetry.gcs.vehicle_endpoint import VehicleEndpoint

    now = [100.0]
    vehicle = vehicle_at()
    with VehicleEndpoint("udpin:127.0.0.1:0", vehicle, vehicle.params, vehicle.mission,
                         clock=lambda: now[0], **ENDPOINT_WATER) as ep:  # fmt: skip
        assert ep.silence_s() is None  # nobody heard yet: no failsafe
        gcs = Gcs(ep.port)  # sends a heartbeat
        for _ in range(100):
            ep.service(0.0, None)
            if ep.silence_s() is not None:
                break
            import time

            time.sleep(0.01)
        now[0] += 12.5
        assert ep.silence_s() == pytest.approx(12.5)
        gcs.close()


def test_geofence_depth_breach_surfaces_and_clears_the_health_bit():
    vehicle = vehicle_at()
    for name, value in {"FENCE_ENABLE": 1, "FENCE_DEPTH_MAX": 20, "FENCE_ACTION": 2}.items():
        assert vehicle.params.set(name, value) is None
    status = ident.sys_status(fence=vehicle.fence_ok())
    assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_GEOFENCE
    assert vehicle.apply(cmds.SetDepth(30.0)) is None  # DEPTH_MAX_M allows it, the fence not
    r = run_vehicle(vehicle, None, speed_factor=FAST, duration_s=80.0)
    (event,) = events(r, "fence failsafe")
    k = int(np.searchsorted(r["t_s"], event["t_s"]))
    assert r["down_m"][k] > 20.0 and r["down_m"][k - 2] <= 20.0  # at the crossing
    assert r["mode"][-1] == ident.MODE_SURFACE and r["down_m"][-1] < 12.0
    assert vehicle.fence_ok() is True  # back inside: cleared
    breached = ident.sys_status(fence=False)
    assert breached.onboard_control_sensors_present & M.MAV_SYS_STATUS_GEOFENCE
    assert not breached.onboard_control_sensors_health & M.MAV_SYS_STATUS_GEOFENCE
    texts = [m.text for m in vehicle.drain_messages() if m.get_type() == "STATUSTEXT"]
    assert any("FENCE_DEPTH_MAX 20" in t and "SURFACE" in t for t in texts)
    # a mission outside the fence is refused at upload
    far = [item_from_ned_m(0, (100.0, 0.0, 25.0), vehicle.origin)]
    assert upload(vehicle, far) == M.MAV_MISSION_INVALID


def test_no_fence_no_phantom_breach():
    status = ident.sys_status(fence=None)
    assert not status.onboard_control_sensors_present & M.MAV_SYS_STATUS_GEOFENCE
    assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_GEOFENCE


def test_battery_low_failsafe_when_the_integrated_thrust_power_reaches_it():
    """20 Wh, low at 15 %: the failsafe fires when the energy integrated independently
    from the record (hotel 50 W + max(0, T u) / 0.5) reaches 17 Wh."""
    vehicle = mission_vehicle(BATT_CAPACITY_WH=20.0)
    r = run_vehicle(vehicle, None, speed_factor=FAST, duration_s=120.0)
    (event,) = events(r, "battery failsafe")
    power = 50.0 + np.maximum(0.0, r["thrust_cmd_n"] * r["u_m_s"]) / 0.5
    energy_wh = np.concatenate([[0.0], np.cumsum(power[:-1] * np.diff(r["t_s"]))]) / 3600.0
    t_low = r["t_s"][int(np.argmax(energy_wh >= 17.0))]
    assert event["t_s"] == pytest.approx(t_low, abs=0.21)
    assert event["action"] == "SURFACE" and r["mode"][-1] == ident.MODE_SURFACE
    msg = ident.battery_status(*vehicle.battery())
    assert msg.battery_remaining == round(100 * vehicle.battery_remaining)
    assert msg.charge_state == M.MAV_BATTERY_CHARGE_STATE_LOW
    assert msg.voltages[0] == round(1000 * ident.pack_voltage_v(vehicle.battery_remaining))
    status = ident.sys_status(battery=(vehicle.battery_remaining, vehicle.power_w, True))
    assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_BATTERY


# ----------------------------------------------------------------------------- telemetry
def test_telemetry_at_depth_and_heading():
    """Start at 12 m depth heading 135 deg: altitude = -depth, heading in centidegrees,
    EXTENDED_SYS_STATE in air, its SET_MESSAGE_INTERVAL accepted."""
    kw = {"start_yaw_rad": math.radians(135.0)}
    with flying(vehicle_kw=kw) as box:
        gcs = Gcs(box.port)
        assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 245, 200_000) == M.MAV_RESULT_ACCEPTED
        assert gcs.command(M.MAV_CMD_CONDITION_YAW, 135) == M.MAV_RESULT_ACCEPTED
        assert gcs.command(M.MAV_CMD_DO_CHANGE_ALTITUDE, -12, 3) == M.MAV_RESULT_ACCEPTED
        t0 = box.vehicle.state.time_s
        while box.vehicle.state.time_s < t0 + 60.0:
            gcs.wait("HEARTBEAT", timeout_s=1.0)
        gpi = gcs.wait("GLOBAL_POSITION_INT")
        hud = gcs.wait("VFR_HUD")
        local = gcs.wait("LOCAL_POSITION_NED")
        ext = gcs.wait("EXTENDED_SYS_STATE")
        battery = gcs.wait("BATTERY_STATUS")
        gcs.close()
    assert local.z == pytest.approx(12.0, abs=0.3)
    assert gpi.relative_alt == pytest.approx(-12_000, abs=300)  # mm, altitude = -depth
    assert gpi.alt == pytest.approx(-12_000, abs=300)  # origin at 0 m AMSL
    assert gpi.hdg == pytest.approx(13_500, abs=100)  # centidegrees
    assert hud.heading == pytest.approx(135, abs=1) and hud.alt == pytest.approx(-12.0, abs=0.3)
    assert ext.landed_state == M.MAV_LANDED_STATE_IN_AIR
    # ~70 s at ~1-2 kW of a 10 kWh pack: some energy used (hJ), remaining consistent with it
    assert battery.energy_consumed > 0 and battery.current_battery > 0
    used_pct = battery.energy_consumed * 100.0 / (10_000 * 3600.0) * 100.0
    assert abs(100 - battery.battery_remaining - used_pct) <= 1.0


# ----------------------------------------------------------------------------- command line
@pytest.mark.parametrize(
    "param, message",
    [
        ("FENCE_RADIUS=9.99", "--param FENCE_RADIUS=9.99: outside 10..10000"),  # just below
        ("NOPE=1", "--param NOPE: unknown parameter"),
        ("FENCE_ENABLE", "expected NAME=VALUE"),
    ],
)
def test_vehicle_param_option_refuses_bad_values_in_one_line(param, message, tmp_path, capsys):
    from auvsim.cli.main import main

    code = main(["vehicle", "--param", param, "--duration", "1", "--out", str(tmp_path),
                 "--gcs", "udpin:127.0.0.1:0"])  # fmt: skip
    assert code == 2
    assert message in capsys.readouterr().err.strip().splitlines()[-1]


def test_vehicle_param_option_sets_the_fence_that_then_acts(tmp_path):
    from auvsim.cli.main import main
    from telemetry.record import RunRecord

    out = tmp_path / "out"
    code = main(["vehicle", "--param", "FENCE_ENABLE=1", "--param", "FENCE_RADIUS=50",
                 "--duration", "60", "--speed-factor", "max", "--depth", "5",
                 "--gcs", "udpin:127.0.0.1:0", "--out", str(out)])  # fmt: skip
    assert code == 0
    r = RunRecord.load(out / "vehicle.npz")
    (event,) = [e for e in r.metadata["events"] if e["event"] == "fence failsafe"]
    k = int(np.searchsorted(r["t_s"], event["t_s"]))
    assert math.hypot(r["north_m"][k], r["east_m"][k]) == pytest.approx(50.0, abs=0.3)
    assert r["mode"][-1] == ident.MODE_SURFACE and r.metadata["params"]["FENCE_RADIUS"] == 50


def test_a_qgc_plan_do_jump_targets_a_doJumpId_which_becomes_the_seq(tmp_path):
    """QGroundControl writes a DO_JUMP's param1 as the target's doJumpId (its items count
    from 1); MAVLink's DO_JUMP param1 is the target's seq."""
    import json

    from telemetry.gcs.mission import MissionFileError, load_plan

    def plan(target):
        items = [
            {"type": "SimpleItem", "command": 16, "frame": 3, "doJumpId": 7,
             "params": [0, 0, 0, None, 38.70, -9.21, -5]},
            {"type": "SimpleItem", "command": 16, "frame": 3, "doJumpId": 8,
             "params": [0, 0, 0, None, 38.701, -9.21, -5]},
            {"type": "SimpleItem", "command": 177, "frame": 2, "doJumpId": 9,
             "params": [target, 2, 0, 0, 0, 0, 0]},
        ]  # fmt: skip
        path = tmp_path / f"jump{target}.plan"
        path.write_text(json.dumps({"fileType": "Plan", "mission": {"items": items}}))
        return path

    items = load_plan(plan(8))
    assert items[2].params[:2] == (1.0, 2.0)  # doJumpId 8 is seq 1; repeat 2 kept
    with pytest.raises(MissionFileError, match="doJumpId 4"):
        load_plan(plan(4))
