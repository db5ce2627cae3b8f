"""A mission upload whose final MISSION_ACK is lost (found under 5 % loss: MAVSDK's
``upload_mission`` timed out): the ground station sends the last item again, and the
vehicle answers it with the same ACK instead of ignoring it."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as M

from telemetry.gcs.mission import MissionProtocol, check_mission, item_from_ned_m
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN


def _wire(msg, src=(255, 190)):
    return M.MAVLink(None, 1, 1).parse_buffer(msg.pack(M.MAVLink(None, *src)))[0]


def _protocol():
    return MissionProtocol(1, 1, check=lambda items: check_mission(items, DEFAULT_ORIGIN))


def _upload(protocol, items, src=(255, 190)):
    replies = protocol.handle(_wire(M.MAVLink_mission_count_message(1, 1, len(items)), src),
                              "gcs", 0.0)  # fmt: skip
    while replies and replies[0][1].get_type() != "MISSION_ACK":
        seq = replies[0][1].seq
        replies = protocol.handle(_wire(items[seq].to_item_int(1, 1), src), "gcs", 0.0)
    return replies


def test_the_last_item_again_gets_the_same_ack_and_changes_nothing():
    items = [item_from_ned_m(k, p, DEFAULT_ORIGIN) for k, p in
             enumerate([(100.0, 0.0, 5.0), (100.0, 100.0, 5.0)])]  # fmt: skip
    protocol = _protocol()
    (first,) = _upload(protocol, items)
    assert first[1].type == M.MAV_MISSION_ACCEPTED
    mission = protocol.items
    again = protocol.handle(_wire(items[-1].to_item_int(1, 1)), "gcs", 1.0)
    assert [(p, m.get_type(), m.type) for p, m in again] == [
        ("gcs", "MISSION_ACK", M.MAV_MISSION_ACCEPTED)
    ]
    assert protocol.items == mission
    # not an earlier item, nor another ground station's last item
    assert protocol.handle(_wire(items[0].to_item_int(1, 1)), "gcs", 1.0) == []
    assert protocol.handle(_wire(items[-1].to_item_int(1, 1), (250, 1)), "other", 1.0) == []
