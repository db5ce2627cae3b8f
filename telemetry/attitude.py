"""The attitude body FRD -> NED of a state row (its ZYX Euler channels), for the sinks and
the lockstep bridges: a scipy ``Rotation`` for whole records, and on the per-step path its
quaternion and matrix redone in Python floats, scipy's bits (checked against the installed
scipy in ``tests/telemetry/test_lockstep_fast_paths.py``), kept for the next call on the
same angles.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from telemetry.record import EULER_ZYX


def attitude(row: Mapping[str, float]) -> Rotation:
    """The attitude body FRD -> NED of a row (or of whole channels: one rotation per sample)
    from its ZYX Euler angles (Fossen eq. 2.18).

    A scipy ``Rotation`` (tens of microseconds to build); the per-step paths of the bridges
    use :func:`attitude_quaternion` and :func:`attitude_matrix` instead.
    """
    angles = [row[c] for c in EULER_ZYX]
    return Rotation.from_euler("ZYX", np.column_stack(angles).squeeze())


def _compose(p: tuple, q: tuple) -> tuple:
    """Hamilton product p * q of (x, y, z, w) quaternions, scipy's ``_compose_quat_single``
    operation by operation (cross product first, then the sums left to right)."""
    c0 = p[1] * q[2] - p[2] * q[1]
    c1 = p[2] * q[0] - p[0] * q[2]
    c2 = p[0] * q[1] - p[1] * q[0]
    return (
        p[3] * q[0] + q[3] * p[0] + c0,
        p[3] * q[1] + q[3] * p[1] + c1,
        p[3] * q[2] + q[3] * p[2] + c2,
        p[3] * q[3] - p[0] * q[0] - p[1] * q[1] - p[2] * q[2],
    )


def euler_zyx_quaternion(yaw: float, pitch: float, roll: float) -> tuple:
    """(x, y, z, w) of the rotation body FRD -> NED of ZYX Euler angles [rad].

    ``Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()`` bit for bit, at a tenth of
    its cost: the same IEEE operations in the same order as scipy's ``from_euler`` (the
    elementary quaternions ``(sin(a / 2) on the axis, cos(a / 2))`` composed intrinsically,
    ``result * next``, not normalised), in Python floats
    (``tests/telemetry/test_lockstep_fast_paths.py`` checks it against the installed scipy).
    """
    yaw_q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    pitch_q = (0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2))
    roll_q = (math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2))
    return _compose(_compose(yaw_q, pitch_q), roll_q)


def quaternion_matrix(q: tuple, transposed: bool = False) -> np.ndarray:
    """The 3x3 matrix of an (x, y, z, w) quaternion (C-contiguous; or its transpose):
    scipy's ``as_matrix`` formulas, term for term."""
    x, y, z, w = q
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    m00, m01, m02 = x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)
    m10, m11, m12 = 2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)
    m20, m21, m22 = 2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2
    if transposed:
        return np.array([[m00, m10, m20], [m01, m11, m21], [m02, m12, m22]])
    return np.array([[m00, m01, m02], [m10, m11, m12], [m20, m21, m22]])


#: The last scalar row's ZYX angles, its quaternion and slots for its matrix and that
#: matrix's transpose: the bridges read one row's attitude several times per step (sensors,
#: messages). Replaced whole (one assignment), so that a reader in another thread sees
#: angles and attitude that belong together.
_last_attitude: tuple = (None, None, [None, None])


def _attitude_entry(row: Mapping[str, float]) -> tuple:
    global _last_attitude
    angles = (float(row["yaw_rad"]), float(row["pitch_rad"]), float(row["roll_rad"]))
    last = _last_attitude
    if angles != last[0]:
        last = (angles, euler_zyx_quaternion(*angles), [None, None])
        _last_attitude = last
    return last


def attitude_quaternion(row: Mapping[str, float]) -> tuple:
    """(x, y, z, w) of a scalar row's attitude body FRD -> NED: ``attitude(row).as_quat()``
    bit for bit (:func:`euler_zyx_quaternion`)."""
    return _attitude_entry(row)[1]


def attitude_matrix(row: Mapping[str, float], transposed: bool = False) -> np.ndarray:
    """The matrix body FRD -> NED of a scalar row's attitude, or with ``transposed`` its
    transpose (NED -> body, C-contiguous); read-only. ``m @ v`` is bit for bit
    ``attitude(row).apply(v)``, ``attitude_matrix(row, True) @ v`` its inverse's, as
    ``tests/telemetry/test_lockstep_fast_paths.py`` checks."""
    entry = _attitude_entry(row)
    slots = entry[2]
    index = 1 if transposed else 0
    if slots[index] is None:
        matrix = quaternion_matrix(entry[1], transposed)
        matrix.flags.writeable = False
        slots[index] = matrix
    return slots[index]
