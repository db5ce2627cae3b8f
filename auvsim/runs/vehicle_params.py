"""The ground-station vehicle's parameters (MAVLink PARAM_* names, <= 16 characters), its
failsafe actions and the mission commands it flies (:mod:`auvsim.runs.gcs_vehicle`)."""

from __future__ import annotations

from telemetry.gcs import identity as ident
from telemetry.gcs.params import ParamSpec

#: The vehicle's parameters (MAVLink names, <= 16 characters).
PARAM_SPECS = (
    ParamSpec("NHSF_WSU", 1.0, 0.01, 100.0, "control weight W_su of both NHSF laws"),
    ParamSpec("NHSF_GAMMA", 1.0, 1e-4, 100.0, "attenuation gamma (refused below gamma_min)"),
    ParamSpec("NHSF_ORDER", 2, 1, 7, "Taylor order q of the NHSF laws", integer=True),
    ParamSpec("FIN_LIMIT_DEG", 45.0, 1.0, 45.0, "rudder and stern-plane limit [deg]"),
    ParamSpec("GUID_XI_M", 10.0, 1.0, 100.0, "Serret-Frenet look-ahead Xi [m]"),
    ParamSpec("CRUISE_SPEED", 2.0, 1.0, 3.0, "surge speed [m/s] (DO_CHANGE_SPEED sets it)"),
    ParamSpec("WP_RADIUS_M", 5.0, 0.5, 50.0, "default waypoint acceptance radius [m]"),
    ParamSpec("DEPTH_MAX_M", 100.0, 1.0, 500.0, "deepest depth setpoint or waypoint [m]"),
    ParamSpec("SR_TELEM_HZ", 10.0, 0.1, 50.0, "state message rate [Hz, wall clock]"),
    ParamSpec("LOITER_RAD_M", 25.0, 15.0, 500.0, "default NAV_LOITER_TIME radius [m]"),
    ParamSpec("BATT_CAPACITY_WH", 10_000.0, 1.0, 1e6, "battery energy when full [Wh]"),
    ParamSpec("BATT_HOTEL_W", 50.0, 0.0, 5000.0, "electronics and sensors power [W]"),
    ParamSpec("BATT_ETA", 0.5, 0.05, 1.0, "propulsive efficiency: thrust power / battery"),
    ParamSpec("BATT_LOW_PCT", 15.0, 0.0, 50.0, "battery-low failsafe threshold [%]"),
    ParamSpec(
        "FS_BATT_ACTION", 2, 0, 3, "battery low: 0 none 1 HOLD 2 SURFACE 3 RTL", integer=True
    ),
    ParamSpec("FS_GCS_TIMEOUT", 10.0, 1.0, 600.0, "ground-station silence = lost [s, wall]"),
    ParamSpec(
        "FS_GCS_ACTION", 0, 0, 3, "link lost: 0 continue 1 HOLD 2 SURFACE 3 RTL", integer=True
    ),
    ParamSpec("FS_NAV_TIMEOUT", 10.0, 1.0, 600.0, "no DVL lock nor USBL fix = lost [s, sim]"),
    ParamSpec(
        "FS_NAV_ACTION", 2, 0, 3, "navigation lost: 0 none 1 HOLD 2 SURFACE 3 RTL", integer=True
    ),
    ParamSpec("FENCE_ENABLE", 0, 0, 1, "geofence on (1) or off (0)", integer=True),
    ParamSpec("FENCE_ACTION", 2, 0, 3, "fence breach: 0 none 1 HOLD 2 SURFACE 3 RTL", integer=True),
    ParamSpec("FENCE_RADIUS", 1000.0, 10.0, 10_000.0, "geofence radius from home [m]"),
    ParamSpec("FENCE_DEPTH_MAX", 50.0, 1.0, 500.0, "geofence depth limit [m]"),
)
#: Failsafe action values -> mode (0: none).
FAILSAFE_MODES = {1: ident.MODE_HOLD, 2: ident.MODE_SURFACE, 3: ident.MODE_RTL}
#: Parameters whose change re-synthesises the laws.
DESIGN_PARAMS = ("NHSF_WSU", "NHSF_GAMMA", "NHSF_ORDER", "FIN_LIMIT_DEG", "CRUISE_SPEED")
SPEED_RANGE_M_S = (1.0, 3.0)

M_WAYPOINT = 16  # MAV_CMD_NAV_WAYPOINT
M_LOITER = 19  # MAV_CMD_NAV_LOITER_TIME
M_RTL = 20  # MAV_CMD_NAV_RETURN_TO_LAUNCH
M_SPEED = 178  # MAV_CMD_DO_CHANGE_SPEED
