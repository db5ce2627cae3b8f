"""Every parameter set during every mode of the ground-station vehicle (issue 30, item 6):
PARAM_SET goes through the parameter protocol whatever the vehicle is flying, is accepted
(or refused with a reason), and the vehicle flies on in its mode. Setting ``GUID_XI_M``
during a mission or an RTL raised AttributeError out of the protocol (``_run.follower``):
it now changes the look-ahead of the leg or loiter being flown."""

from __future__ import annotations

import dataclasses
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from auvsim.runs.gcs_vehicle import PARAM_SPECS, SimulatedVehicle, vehicle_composition
from auvsim.runs.tasks import YawSchedule
from telemetry.gcs import commands as cmds
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import MissionItem, item_from_ned_m

#: One in-range value per parameter, other than its default, that starts no failsafe near
#: the start (10 m deep, 200 m from home, battery full) and whose design synthesises quickly.
NEW_VALUES = {
    "NHSF_WSU": 2.0, "NHSF_GAMMA": 2.0, "NHSF_ORDER": 1, "FIN_LIMIT_DEG": 30.0,
    "GUID_XI_M": 20.0, "CRUISE_SPEED": 2.5, "WP_RADIUS_M": 8.0, "DEPTH_MAX_M": 200.0,
    "SR_TELEM_HZ": 5.0, "LOITER_RAD_M": 30.0, "BATT_CAPACITY_WH": 20_000.0,
    "BATT_HOTEL_W": 60.0, "BATT_ETA": 0.6, "BATT_LOW_PCT": 20.0, "FS_BATT_ACTION": 1,
    "FS_GCS_TIMEOUT": 20.0, "FS_GCS_ACTION": 1, "FS_NAV_TIMEOUT": 30.0, "FS_NAV_ACTION": 1,
    "FENCE_ENABLE": 1, "FENCE_ACTION": 1,
    "FENCE_RADIUS": 2000.0, "FENCE_DEPTH_MAX": 60.0,
}  # fmt: skip


def test_every_parameter_has_a_new_value_in_its_range():
    assert set(NEW_VALUES) == {s.name for s in PARAM_SPECS}
    for spec in PARAM_SPECS:
        assert spec.range_problem(float(NEW_VALUES[spec.name])) is None, spec.name
        assert NEW_VALUES[spec.name] != spec.default, spec.name


#: Where every vehicle here starts [m, NED]: 200 m from home, so that an RTL has a leg.
START_NED_M = (200.0, 0.0, 10.0)


def _loiter_here(vehicle) -> MissionItem:
    """A NAV_LOITER_TIME at the start point for 600 s: reached at once, then circled."""
    item = item_from_ned_m(0, START_NED_M, vehicle.origin)
    return dataclasses.replace(
        item, command=mavlink.MAV_CMD_NAV_LOITER_TIME, params=(600.0, 0.0, 0.0, 0.0)
    )


def _enter(mode: str, vehicle: SimulatedVehicle) -> None:
    apply = vehicle.apply
    if mode == "heading_depth":
        assert apply(cmds.SetHeading(math.radians(30.0))) is None
    elif mode == "task":
        vehicle.fly_task(YawSchedule(lambda t_s: 0.3))
    elif mode == "mission":
        points = [(500.0, 0.0, 10.0), (500.0, 300.0, 10.0)]
        vehicle.fly_mission([item_from_ned_m(k, p, vehicle.origin) for k, p in enumerate(points)])
    elif mode == "loiter":
        vehicle.fly_mission([_loiter_here(vehicle)])
    elif mode in ("rtl", "surface", "hold"):
        code = {"rtl": ident.MODE_RTL, "surface": ident.MODE_SURFACE, "hold": ident.MODE_HOLD}
        assert apply(cmds.SetMode(code[mode])) is None
    elif mode == "disarmed":
        assert apply(cmds.Arm(False)) is None


MODES = ("hold", "heading_depth", "task", "mission", "loiter", "rtl", "surface", "disarmed")


@pytest.mark.parametrize("mode", MODES)
def test_every_parameter_set_during_every_mode(mode):
    vehicle = SimulatedVehicle(start_position_ned_m=START_NED_M)
    core = vehicle_composition(vehicle, None, speed_factor=1e6).core
    state = core.reset(channels=vehicle.channels, resume=True)
    vehicle.begin(core)

    def fly(periods: int):
        nonlocal state
        for _ in range(periods):
            state = core.step(vehicle.command(core.k, state, False))
            vehicle.after_step(state)

    _enter(mode, vehicle)
    fly(3)  # the leg (or loiter) is built on the first guidance step
    in_mode = vehicle.custom_mode
    if mode == "loiter":
        assert vehicle._run.loiter is not None
    for spec in PARAM_SPECS:
        value = float(NEW_VALUES[spec.name])
        assert vehicle.params.set(spec.name, value) is None, spec.name  # PARAM_SET's path
        assert vehicle.params[spec.name] == value
        fly(2)  # an accepted design takes effect at the next step
        assert vehicle.custom_mode == in_mode, (spec.name, vehicle.events)
    assert vehicle.design.order == 1 and vehicle.design.speed_m_s == 2.5
    assert not [e for e in vehicle.events if "failsafe" in e["event"]]
    if mode in ("mission", "rtl"):  # before: AttributeError out of the parameter protocol
        assert vehicle._run.leg.follower.lookahead_m == NEW_VALUES["GUID_XI_M"]
    if mode == "loiter":
        assert vehicle._run.loiter.lookahead_m == NEW_VALUES["GUID_XI_M"]


def test_guid_xi_m_changes_the_look_ahead_of_the_leg_being_flown():
    vehicle = SimulatedVehicle(start_position_ned_m=(0.0, 0.0, 10.0))
    core = vehicle_composition(vehicle, None, speed_factor=1e6).core
    state = core.reset(channels=vehicle.channels, resume=True)
    vehicle.begin(core)
    vehicle.fly_mission([item_from_ned_m(0, (300.0, 100.0, 10.0), vehicle.origin)])
    state = core.step(vehicle.command(core.k, state, False))
    leg = vehicle._run.leg
    assert leg.follower.lookahead_m == 10.0
    assert vehicle.params.set("GUID_XI_M", 40.0) is None
    assert vehicle._run.leg is leg and leg.follower.lookahead_m == 40.0
    assert vehicle.params.set("GUID_XI_M", 0.5) is not None  # below 1 m: refused, kept
    assert leg.follower.lookahead_m == 40.0
