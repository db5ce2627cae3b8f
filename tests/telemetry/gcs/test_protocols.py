"""The vehicle's MAVLink protocols (telemetry.gcs) as pure state machines: mission,
parameters, commands and identity. No sockets, no physics."""

from __future__ import annotations

import json
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from telemetry.gcs import commands as cmds
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import (
    MissionCheck,
    MissionFileError,
    MissionItem,
    MissionProtocol,
    check_mission,
    flat_earth_north_east_m,
    item_from_ned_m,
    load_plan,
    load_wpl,
    waypoint_ned_m,
    wpl_text,
)
from telemetry.gcs.params import ParamProtocol, ParamSpec
from telemetry.mavlink.geodesy import flat_earth_lat_lon

ORIGIN = (38.6916, -9.2160, 0.0)
GCS = (255, 190)
M = mavlink


def wire(msg, src=GCS):
    """``msg`` as a ground station would send it: packed and parsed back."""
    sender = M.MAVLink(None, *src)
    return M.MAVLink(None, 1, 1).parse_buffer(msg.pack(sender))[0]


def items_ned(points, origin=ORIGIN):
    return [item_from_ned_m(k, p, origin) for k, p in enumerate(points)]


SQUARE = [(150.0, 0.0, 5.0), (150.0, 150.0, 10.0), (0.0, 150.0, 5.0)]


# ------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("north, east", [(0.0, 0.0), (150.0, -40.0), (-900.0, 700.0)])
def test_north_east_inverts_the_flat_earth_map(north, east):
    lat, lon = flat_earth_lat_lon(north, east, ORIGIN[0], ORIGIN[1])
    back = flat_earth_north_east_m(lat, lon, ORIGIN[0], ORIGIN[1])
    assert back == pytest.approx((north, east), abs=1e-6)


def test_depth_is_negative_altitude_in_both_frames():
    rel = MissionItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, ORIGIN[0], ORIGIN[1], -12.0)
    amsl = MissionItem(0, M.MAV_FRAME_GLOBAL, 16, ORIGIN[0], ORIGIN[1], 88.0)
    assert waypoint_ned_m(rel, ORIGIN)[2] == pytest.approx(12.0)
    assert waypoint_ned_m(amsl, (ORIGIN[0], ORIGIN[1], 100.0))[2] == pytest.approx(12.0)


# ------------------------------------------------------------------------- mission checks
def test_a_flyable_mission_is_accepted():
    assert check_mission(items_ned(SQUARE), ORIGIN).accepted


@pytest.mark.parametrize(
    "change, result",
    [
        ("deep", M.MAV_MISSION_INVALID_PARAM7),
        ("above surface", M.MAV_MISSION_INVALID_PARAM7),
        ("duplicate", M.MAV_MISSION_INVALID_PARAM5_X),
        ("too many", M.MAV_MISSION_NO_SPACE),
        ("command", M.MAV_MISSION_UNSUPPORTED),
        ("frame", M.MAV_MISSION_UNSUPPORTED_FRAME),
        ("far", M.MAV_MISSION_INVALID_PARAM5_X),
    ],
)
def test_missions_the_vehicle_cannot_fly_are_refused_with_the_right_result(change, result):
    points = list(SQUARE)
    if change == "deep":
        points[1] = (150.0, 150.0, 150.0)
    elif change == "above surface":
        points[1] = (150.0, 150.0, -3.0)
    elif change == "duplicate":
        points.insert(2, points[1])
    elif change == "far":
        points[2] = (20_000.0, 0.0, 5.0)
    items = items_ned(points)
    if change == "too many":
        items = items_ned([(10.0 * k, 0.0, 5.0) for k in range(1, 12)])
    if change == "command":
        items[1] = MissionItem(1, items[1].frame, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0)
    if change == "frame":
        items[1] = MissionItem(1, M.MAV_FRAME_LOCAL_NED, 16, 0.0, 0.0, 0.0)
    check = check_mission(items, ORIGIN, max_items=10, max_depth_m=100.0)
    assert check.result == result
    assert check.reason


# ------------------------------------------------------------------------- mission protocol
def protocol(**kw):
    return MissionProtocol(check=lambda items: check_mission(items, ORIGIN), **kw)


def upload(proto, items, now=0.0, src=GCS, partner="gcs"):
    """Run a whole upload; returns every reply message."""
    replies = proto.handle(
        wire(M.MAVLink_mission_count_message(1, 1, len(items)), src), partner, now
    )
    out = [m for _, m in replies]
    while out and out[-1].get_type() == "MISSION_REQUEST_INT":
        seq = out[-1].seq
        out += [m for _, m in proto.handle(wire(items[seq].to_item_int(1, 1), src), partner, now)]
    return out


def test_upload_then_download_gives_the_same_items():
    proto = protocol()
    items = items_ned(SQUARE)
    replies = upload(proto, items)
    assert [m.get_type() for m in replies] == ["MISSION_REQUEST_INT"] * 3 + ["MISSION_ACK"]
    assert replies[-1].type == M.MAV_MISSION_ACCEPTED
    count = proto.handle(wire(M.MAVLink_mission_request_list_message(1, 1)), "gcs", 1.0)
    assert count[0][1].count == 3
    for seq, item in enumerate(items):
        ((_, back),) = proto.handle(wire(M.MAVLink_mission_request_int_message(1, 1, seq)), "g", 1)
        assert back.get_type() == "MISSION_ITEM_INT"
        assert (back.x, back.y, back.z) == (
            round(item.lat_deg * 1e7),
            round(item.lon_deg * 1e7),
            pytest.approx(item.alt_m),
        )


def test_a_refused_upload_keeps_the_previous_mission_and_says_why():
    proto = protocol()
    upload(proto, items_ned(SQUARE))
    before = proto.items
    replies = upload(proto, items_ned([(10, 0, 5), (10, 0, 5.2)]))
    assert replies[-2].type == M.MAV_MISSION_INVALID_PARAM5_X
    assert "same point" in replies[-1].text
    assert proto.items == before


def test_too_many_items_are_refused_at_mission_count():
    proto = protocol(max_items=5)
    (_, ack), (_, text) = proto.handle(wire(M.MAVLink_mission_count_message(1, 1, 6)), "g", 0.0)
    assert ack.type == M.MAV_MISSION_NO_SPACE and "at most 5" in text.text
    assert proto.upload is None


def test_an_upload_that_stops_half_way_times_out_and_restores_the_state():
    proto = protocol(item_timeout_s=1.0, retries=2)
    upload(proto, items_ned(SQUARE))
    before = proto.items
    items = items_ned([(50, 0, 5), (50, 50, 5), (0, 50, 5)])
    proto.handle(wire(M.MAVLink_mission_count_message(1, 1, 3)), "gcs", 10.0)
    proto.handle(wire(items[0].to_item_int(1, 1)), "gcs", 10.1)  # ... and then silence
    assert proto.tick(10.5) == []
    asks = [proto.tick(t) for t in (11.2, 12.3)]
    assert all(m.get_type() == "MISSION_REQUEST_INT" and m.seq == 1 for [(_, m)] in asks)
    (_, ack), (_, text) = proto.tick(13.4)
    assert ack.type == M.MAV_MISSION_OPERATION_CANCELLED and "abandoned" in text.text
    assert proto.upload is None and proto.items == before and proto.uploads_abandoned == 1


def test_a_second_ground_station_cannot_upload_while_one_is_uploading():
    proto = protocol()
    proto.handle(wire(M.MAVLink_mission_count_message(1, 1, 3)), "a", 0.0)
    ((_, ack),) = proto.handle(wire(M.MAVLink_mission_count_message(1, 1, 2), (254, 1)), "b", 0.1)
    assert ack.type == M.MAV_MISSION_DENIED
    # its stray items are ignored; the first upload goes on
    assert proto.handle(wire(items_ned(SQUARE)[0].to_item_int(1, 1), (254, 1)), "b", 0.2) == []
    assert upload(proto, items_ned(SQUARE))[-1].type == M.MAV_MISSION_ACCEPTED


def test_out_of_order_items_are_asked_again_and_clear_all_clears():
    proto = protocol()
    items = items_ned(SQUARE)
    proto.handle(wire(M.MAVLink_mission_count_message(1, 1, 3)), "g", 0.0)
    ((_, ask),) = proto.handle(wire(items[1].to_item_int(1, 1)), "g", 0.1)
    assert ask.seq == 0
    changes = []
    proto.on_change = changes.append
    upload(proto, items)
    ((_, ack),) = proto.handle(wire(M.MAVLink_mission_clear_all_message(1, 1)), "g", 1.0)
    assert ack.type == M.MAV_MISSION_ACCEPTED and proto.items == () and len(changes) == 2


def test_other_mission_types_and_other_systems():
    proto = protocol()
    fence = M.MAVLink_mission_count_message(1, 1, 2, M.MAV_MISSION_TYPE_FENCE)
    ((_, ack),) = proto.handle(wire(fence), "g", 0.0)
    assert ack.type == M.MAV_MISSION_UNSUPPORTED
    assert proto.handle(wire(M.MAVLink_mission_count_message(7, 1, 2)), "g", 0.0) == []


def test_qgc_plan_and_wpl_files_read_back(tmp_path):
    items = items_ned(SQUARE)
    wpl = tmp_path / "m.waypoints"
    wpl.write_text(wpl_text(items))
    assert [waypoint_ned_m(i, ORIGIN) for i in load_wpl(wpl)] == [
        pytest.approx(p, abs=0.01) for p in SQUARE
    ]
    plan = {
        "fileType": "Plan", "version": 1,
        "mission": {"items": [
            {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
             "params": [0, 0, 0, None, i.lat_deg, i.lon_deg, i.alt_m], "doJumpId": k + 1}
            for k, i in enumerate(items)
        ], "plannedHomePosition": [ORIGIN[0], ORIGIN[1], 0]},
    }  # fmt: skip
    path = tmp_path / "m.plan"
    path.write_text(json.dumps(plan))
    loaded = load_plan(path)
    assert check_mission(loaded, ORIGIN).accepted
    assert [waypoint_ned_m(i, ORIGIN) for i in loaded] == [
        pytest.approx(p, abs=0.01) for p in SQUARE
    ]
    bad = tmp_path / "bad.plan"
    bad.write_text('{"mission": {"items": [{"type": "ComplexItem"}]}}')
    with pytest.raises(MissionFileError, match=r"items\[0\].*ComplexItem"):
        load_plan(bad)


# ------------------------------------------------------------------------- parameters
def params(validate=None):
    specs = [ParamSpec("GAIN", 1.0, 0.0, 10.0, "a gain"), ParamSpec("ORDER", 2, 1, 7, "q", True)]
    return ParamProtocol(specs, validate)


def test_param_list_read_and_set():
    p = params()
    values = [m for _, m in p.handle(wire(M.MAVLink_param_request_list_message(1, 1)), "g")]
    assert [(v.param_id, v.param_value, v.param_index, v.param_count) for v in values] == [
        ("GAIN", 1.0, 0, 2), ("ORDER", 2.0, 1, 2)
    ]  # fmt: skip
    ((_, read),) = p.handle(wire(M.MAVLink_param_request_read_message(1, 1, b"ORDER", -1)), "g")
    assert read.param_value == 2.0
    ((_, read),) = p.handle(wire(M.MAVLink_param_request_read_message(1, 1, b"", 0)), "g")
    assert read.param_id == "GAIN"
    ((_, new),) = p.handle(wire(M.MAVLink_param_set_message(1, 1, b"GAIN", 4.5, 9)), "g")
    assert new.param_value == 4.5 and p["GAIN"] == 4.5


@pytest.mark.parametrize("name, value", [("GAIN", 11.0), ("ORDER", 2.5), ("GAIN", math.nan)])
def test_out_of_range_params_keep_the_old_value_and_say_why(name, value):
    p = params()
    (_, kept), (_, text) = p.handle(
        wire(M.MAVLink_param_set_message(1, 1, name.encode(), value, 9)), "g"
    )
    assert kept.param_value == p[name] == {"GAIN": 1.0, "ORDER": 2.0}[name]
    assert text.severity == M.MAV_SEVERITY_ERROR and "refused" in text.text


def test_the_validation_callback_can_refuse():
    p = params(lambda name, value: "< gamma_min 3" if value < 3 else None)
    (_, kept), (_, text) = p.handle(wire(M.MAVLink_param_set_message(1, 1, b"GAIN", 2.0, 9)), "g")
    assert kept.param_value == 1.0 and "gamma_min" in text.text
    assert p.refused == [("GAIN", 2.0, "< gamma_min 3")]


# ------------------------------------------------------------------------- commands
STREAMED = (M.MAVLINK_MSG_ID_ATTITUDE,)
REQUESTABLE = (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)
CUSTOM = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def decode(command, *params):
    return cmds.decode_command(command, params, streamed=STREAMED, requestable=REQUESTABLE,
                               speed_range_m_s=(1.0, 3.0), max_depth_m=100.0)  # fmt: skip


@pytest.mark.parametrize(
    "command, params, expected",
    [
        (M.MAV_CMD_COMPONENT_ARM_DISARM, (1,), cmds.Arm(True)),
        (M.MAV_CMD_COMPONENT_ARM_DISARM, (0,), cmds.Arm(False)),
        # PX4's AUTO / MISSION, as MAVSDK and QGroundControl send it (param1 129 when armed)
        (M.MAV_CMD_DO_SET_MODE, (129, 4, 4), cmds.SetMode(ident.MODE_MISSION)),
        (M.MAV_CMD_DO_SET_MODE, (CUSTOM, 4, 3), cmds.SetMode(ident.MODE_HOLD)),
        (M.MAV_CMD_DO_SET_MODE, (CUSTOM, 6, 0), cmds.SetMode(ident.MODE_HEADING_DEPTH)),
        (M.MAV_CMD_DO_SET_MODE, (M.MAV_MODE_AUTO_ARMED,), cmds.SetMode(ident.MODE_MISSION)),
        (M.MAV_CMD_DO_SET_MODE, (M.MAV_MODE_GUIDED_ARMED,), cmds.SetMode(ident.MODE_HEADING_DEPTH)),
        (M.MAV_CMD_DO_SET_MODE, (M.MAV_MODE_STABILIZE_DISARMED,), cmds.SetMode(ident.MODE_HOLD)),
        (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), cmds.SetMode(ident.MODE_RTL)),
        (M.MAV_CMD_CONDITION_YAW, (90, 0, 0, 0), cmds.SetHeading(math.pi / 2, False, 1)),
        (M.MAV_CMD_CONDITION_YAW, (30, 5, -1, 1), cmds.SetHeading(math.pi / 6, True, -1)),
        (M.MAV_CMD_DO_CHANGE_SPEED, (0, 2.5), cmds.SetSpeed(2.5)),
        (M.MAV_CMD_DO_CHANGE_SPEED, (1, -1), cmds.SetSpeed(None)),
        (M.MAV_CMD_DO_CHANGE_ALTITUDE, (-20, M.MAV_FRAME_GLOBAL_RELATIVE_ALT), cmds.SetDepth(20)),
        (M.MAV_CMD_SET_MESSAGE_INTERVAL, (30, 50_000), cmds.SetMessageInterval(30, 50_000)),
        (M.MAV_CMD_REQUEST_MESSAGE, (148,), cmds.RequestMessage(148)),
        (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,), cmds.RequestMessage(148)),
        (M.MAV_CMD_GET_HOME_POSITION, (), cmds.RequestMessage(M.MAVLINK_MSG_ID_HOME_POSITION)),
        (M.MAV_CMD_MISSION_START, (0, 0), cmds.StartMission(0, 0)),
        (M.MAV_CMD_DO_SET_MISSION_CURRENT, (2,), cmds.SetMissionCurrent(2)),
    ],
)
def test_commands_decode_to_requests(command, params, expected):
    got = decode(command, *params)
    if isinstance(expected, cmds.SetHeading):
        assert got.yaw_rad == pytest.approx(expected.yaw_rad)
        assert (got.relative, got.direction) == (expected.relative, expected.direction)
    else:
        assert got == expected


@pytest.mark.parametrize(
    "command, params",
    [
        (M.MAV_CMD_COMPONENT_ARM_DISARM, (2,)),
        (M.MAV_CMD_DO_SET_MODE, (128, 4, 4)),  # no custom-mode flag, no mode flag: manual
        (M.MAV_CMD_DO_SET_MODE, (CUSTOM, 99)),
        (M.MAV_CMD_DO_SET_MODE, (CUSTOM, 4)),  # the ArduSub number of AUTO: PX4 AUTO.(none)
        (M.MAV_CMD_DO_SET_MODE, (CUSTOM, 1)),  # PX4 MANUAL: no manual control here
        (M.MAV_CMD_DO_SET_MODE, (CUSTOM, 3)),  # PX4 POSCTL
        (M.MAV_CMD_DO_SET_MODE, (CUSTOM, 4, 2)),  # PX4 AUTO.TAKEOFF
        (M.MAV_CMD_CONDITION_YAW, (400, 0, 0, 0)),
        (M.MAV_CMD_CONDITION_YAW, (90, -1, 0, 0)),
        (M.MAV_CMD_CONDITION_YAW, (90, 0, 2, 0)),
        (M.MAV_CMD_DO_CHANGE_SPEED, (0, 7.0)),
        (M.MAV_CMD_DO_CHANGE_SPEED, (2, 1.0)),  # climb speed
        (M.MAV_CMD_DO_CHANGE_ALTITUDE, (-200, M.MAV_FRAME_GLOBAL_RELATIVE_ALT)),
        (M.MAV_CMD_DO_CHANGE_ALTITUDE, (5, M.MAV_FRAME_GLOBAL_RELATIVE_ALT)),  # above water
        (M.MAV_CMD_DO_CHANGE_ALTITUDE, (-5, M.MAV_FRAME_LOCAL_NED)),
        (M.MAV_CMD_SET_MESSAGE_INTERVAL, (999, 1000)),
        (M.MAV_CMD_SET_MESSAGE_INTERVAL, (30, -5)),
        (M.MAV_CMD_REQUEST_MESSAGE, (999,)),
        (M.MAV_CMD_MISSION_START, (-1, 0)),
        (M.MAV_CMD_DO_SET_MISSION_CURRENT, (1.5,)),
    ],
)
def test_out_of_range_commands_are_denied_with_a_reason(command, params):
    got = decode(command, *params)
    assert isinstance(got, cmds.Refusal) and got.result == M.MAV_RESULT_DENIED and got.reason


def test_unknown_commands_are_unsupported():
    got = decode(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
    assert got.result == M.MAV_RESULT_UNSUPPORTED and "NAV_TAKEOFF" in got.reason


def test_position_target_with_only_z_is_a_depth_setpoint():
    ignore_all_but_z = 0b0000_1101_1111_1011  # x, y, v, a, yaw, yaw rate ignored
    msg = M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, ignore_all_but_z, 0, 0, 15.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    assert cmds.decode_position_target(msg) == [cmds.SetDepth(15.0)]
    with_xy = M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0, 10, 10, 15.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    assert isinstance(cmds.decode_position_target(with_xy), cmds.Refusal)


# ------------------------------------------------------------------------- identity
def test_heartbeat_is_a_px4_submarine_whose_modes_pymavlink_names_as_documented():
    from pymavlink import mavutil

    hb = ident.heartbeat(True, ident.MODE_MISSION)
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_PX4)
    assert (
        hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.base_mode & M.MAV_MODE_FLAG_AUTO_ENABLED
    )
    assert hb.custom_mode == 4 << 16 | 4 << 24 and hb.system_status == M.MAV_STATE_ACTIVE
    idle = ident.heartbeat(False, ident.MODE_HOLD)
    assert not idle.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert idle.system_status == M.MAV_STATE_STANDBY
    # pymavlink's PX4 decoder (what MAVProxy shows) and its px4_map (what `mode X` sends)
    expected = {ident.MODE_HOLD: "LOITER", ident.MODE_MISSION: "MISSION",
                ident.MODE_RTL: "RTL", ident.MODE_SURFACE: "LAND",
                ident.MODE_HEADING_DEPTH: "OFFBOARD"}  # fmt: skip
    for mode, name in expected.items():
        hb = ident.heartbeat(True, mode)
        assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == name
        base, main, sub = mavutil.px4_map[name]
        assert ident.requested_mode(base, main, sub) == (mode, None)
        assert ident.base_mode(True, mode) | M.MAV_MODE_FLAG_SAFETY_ARMED == hb.base_mode


def test_autopilot_version_announces_the_capabilities():
    caps = ident.autopilot_version().capabilities
    for flag in ("MISSION_INT", "PARAM_FLOAT", "MAVLINK2", "COMMAND_INT"):
        assert caps & getattr(M, f"MAV_PROTOCOL_CAPABILITY_{flag}"), flag
    assert not caps & M.MAV_PROTOCOL_CAPABILITY_FTP


def test_mission_check_dataclass():
    assert MissionCheck(M.MAV_MISSION_ACCEPTED).accepted
    assert not MissionCheck(M.MAV_MISSION_DENIED, "x").accepted


def test_float_mission_items_in_the_amsl_frame_are_accepted_too():
    """A GCS answering MISSION_REQUEST_INT with MISSION_ITEM (float lat/lon, MAV_FRAME_GLOBAL,
    altitude AMSL) uploads the same waypoints."""
    proto = protocol()
    proto.handle(wire(M.MAVLink_mission_count_message(1, 1, 3)), "g", 0.0)
    for seq, (north, east, down) in enumerate(SQUARE):
        lat, lon = flat_earth_lat_lon(north, east, ORIGIN[0], ORIGIN[1])
        item = M.MAVLink_mission_item_message(
            1, 1, seq, M.MAV_FRAME_GLOBAL, 16, 0, 1, 0, 0, 0, 0, lat, lon, ORIGIN[2] - down
        )
        replies = proto.handle(wire(item), "g", 0.1)
    assert replies[-1][1].type == M.MAV_MISSION_ACCEPTED
    got = [waypoint_ned_m(i, ORIGIN) for i in proto.items]
    # float32 degrees near 38.7 N resolve 2^-18 deg ~ 0.4 m: the reason MISSION_ITEM_INT exists
    assert got == [pytest.approx(p, abs=1.0) for p in SQUARE]


def test_command_int_carries_params_5_to_7_in_x_y_z():
    long = M.MAVLink_command_long_message(1, 1, 115, 0, 1, 2, 3, 4, 5, 6, 7)
    short = M.MAVLink_command_int_message(1, 1, 0, 115, 0, 0, 1, 2, 3, 4, 5, 6, 7)
    assert (
        cmds.command_params(wire(long)) == cmds.command_params(wire(short)) == [1, 2, 3, 4, 5, 6, 7]
    )
