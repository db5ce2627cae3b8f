"""Geodesy and pressure of the wire: NED offset <-> latitude/longitude, water and air pressure.

Imports nothing from :mod:`auvsim`. The one flat-earth map of :mod:`telemetry` (the GCS
stream, the vehicle endpoint's missions, the PX4 HIL bridge's GPS) and the hydrostatic
pressure that the GCS stream sends and the depth sensor model
(``auvsim.physics.inertial_sensors``) reads. Frames (docs/design.md §2): world NED, z down;
depth is ``down_m``. The water's density and gravity come from the caller (the model's
``rho_kg_m3`` and ``<option gravity>``: this package imports nothing from :mod:`auvsim`).
"""

from __future__ import annotations

import math

#: Default geodetic origin of the NED frame: the Tagus estuary off Lisbon (INFANTE was
#: built and trialled by IST Lisbon), on the sea surface [deg, deg, m AMSL].
DEFAULT_ORIGIN = (38.6916, -9.2160, 0.0)

#: WGS84 semi-major axis [m] and first eccentricity squared.
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3
#: Standard gravity [m/s^2] (CGPM 1901): the g of the units g and mG on the wire and of a
#: still, level accelerometer's nominal reading, not the simulated world's gravity.
STANDARD_GRAVITY_M_S2 = 9.80665
#: Mean sea-level pressure [Pa] (ICAO standard atmosphere).
ATMOSPHERE_PA = 101325.0


def heading_deg(yaw_rad: float) -> float:
    """Compass heading in [0, 360) [deg] of a yaw angle (NED, 0 = north, clockwise)."""
    return math.degrees(yaw_rad) % 360.0


def wgs84_radii_m(lat_deg: float) -> tuple[float, float]:
    """Meridian and prime-vertical radii of curvature of WGS84 at ``lat_deg`` [m]."""
    s2 = math.sin(math.radians(lat_deg)) ** 2
    w = math.sqrt(1.0 - WGS84_E2 * s2)
    return WGS84_A_M * (1.0 - WGS84_E2) / w**3, WGS84_A_M / w


def flat_earth_lat_lon(
    north_m: float, east_m: float, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m=0.0
) -> tuple[float, float]:
    """Latitude and longitude [deg] of a small NED offset from a geodetic origin.

    First-order (flat-earth) map with the WGS84 radii of curvature at the origin:
    ``lat = lat0 + north / (M + h0)``, ``lon = lon0 + east / ((N + h0) cos lat0)``. Its error
    against the exact ellipsoid grows as offset^2 / R: about 1 mm (1e-8 deg) at 100 m,
    0.1 m at 1 km. Longitude is wrapped to [-180, 180).
    """
    meridian, prime = wgs84_radii_m(origin_lat_deg)
    lat = origin_lat_deg + math.degrees(north_m / (meridian + origin_alt_m))
    coslat = math.cos(math.radians(origin_lat_deg))
    lon = origin_lon_deg + math.degrees(east_m / ((prime + origin_alt_m) * max(coslat, 1e-9)))
    return lat, (lon + 180.0) % 360.0 - 180.0


def flat_earth_north_east_m(
    lat_deg: float, lon_deg: float, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m=0.0
) -> tuple[float, float]:
    """North, east offset [m] of a point from the origin: the inverse of
    :func:`flat_earth_lat_lon` (same first-order map)."""
    meridian, prime = wgs84_radii_m(origin_lat_deg)
    north = math.radians(lat_deg - origin_lat_deg) * (meridian + origin_alt_m)
    dlon = (lon_deg - origin_lon_deg + 180.0) % 360.0 - 180.0
    coslat = max(math.cos(math.radians(origin_lat_deg)), 1e-9)
    return north, math.radians(dlon) * (prime + origin_alt_m) * coslat


def water_pressure_pa(
    depth_m: float,
    density_kg_m3: float,
    gravity_m_s2: float,
    surface_pa: float = ATMOSPHERE_PA,
) -> float:
    """Absolute hydrostatic pressure at ``depth_m`` below the surface [Pa] (p0 + rho g z)."""
    return surface_pa + density_kg_m3 * gravity_m_s2 * depth_m


def depth_from_pressure_m(
    pressure_pa: float,
    density_kg_m3: float,
    gravity_m_s2: float,
    surface_pa: float = ATMOSPHERE_PA,
) -> float:
    """Depth below the surface [m] of an absolute pressure [Pa]; inverse of
    :func:`water_pressure_pa` (what a depth sensor driver such as ArduSub's computes)."""
    return (pressure_pa - surface_pa) / (density_kg_m3 * gravity_m_s2)


def isa_pressure_pa(altitude_m: float) -> float:
    """Pressure of the ICAO standard atmosphere at a geopotential altitude [Pa] (troposphere)."""
    return ATMOSPHERE_PA * (1.0 - 2.25577e-5 * altitude_m) ** 5.25588
