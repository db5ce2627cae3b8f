"""Independent reference formulas that tests check the code against (written out by hand,
not taken from the code under test nor from scipy): rotations, exact WGS84 geodesy."""

import math

import numpy as np


def fossen_rotation(roll, pitch, yaw):
    """Fossen (2011) eq. 2.18, body -> NED, written out independently of the sink."""
    cf, sf, ct, st, cp, sp = (
        math.cos(roll), math.sin(roll), math.cos(pitch),
        math.sin(pitch), math.cos(yaw), math.sin(yaw),
    )  # fmt: skip
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def quat_xyzw_to_matrix(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# Independent reference: exact WGS84 geodetic <-> ECEF, the NED offset taken on the
# tangent plane at the origin (Hofmann-Wellenhof et al., GNSS, eqs. 10.x; Bowring iteration).
#: WGS84 semi-major axis [m] and first eccentricity squared
WGS84_A_M, WGS84_E2 = 6378137.0, 6.69437999014e-3


def geodetic_to_ecef(lat, lon, h):
    lat, lon = math.radians(lat), math.radians(lon)
    n = WGS84_A_M / math.sqrt(1 - WGS84_E2 * math.sin(lat) ** 2)
    return np.array(
        [
            (n + h) * math.cos(lat) * math.cos(lon),
            (n + h) * math.cos(lat) * math.sin(lon),
            (n * (1 - WGS84_E2) + h) * math.sin(lat),
        ]
    )


def ecef_to_geodetic(xyz):
    x, y, z = xyz
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1 - WGS84_E2))
    for _ in range(10):
        n = WGS84_A_M / math.sqrt(1 - WGS84_E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1 - WGS84_E2 * n / (n + h)))
    return math.degrees(lat), math.degrees(lon), h


def ned_to_geodetic(north, east, down, lat0, lon0, h0):
    la, lo = math.radians(lat0), math.radians(lon0)
    # Columns: north, east, down unit vectors in ECEF.
    rot = np.array(
        [
            [-math.sin(la) * math.cos(lo), -math.sin(lo), -math.cos(la) * math.cos(lo)],
            [-math.sin(la) * math.sin(lo), math.cos(lo), -math.cos(la) * math.sin(lo)],
            [math.cos(la), 0.0, -math.sin(la)],
        ]
    )
    return ecef_to_geodetic(geodetic_to_ecef(lat0, lon0, h0) + rot @ [north, east, down])
