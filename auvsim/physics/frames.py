"""Frame conventions, in one place: world NED, body FRD, Euler angles ZYX (Fossen).

MuJoCo's free joint stores the body-origin linear velocity in the *world* frame and the
angular velocity in the *body* frame (pinned by ``tests/test_frames.py``); every conversion
between those and Fossen's body velocity ``nu`` lives here.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.angles import wrap_angle  # noqa: F401 - part of this module's API


def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Rotation matrix body FRD -> NED for ZYX Euler angles (Fossen eq. 2.18)."""
    cf, sf = math.cos(roll_rad), math.sin(roll_rad)
    ct, st = math.cos(pitch_rad), math.sin(pitch_rad)
    cp, sp = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def euler_from_rotation(rot_nb) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) [rad] of a body FRD -> NED rotation."""
    rot_nb = np.asarray(rot_nb)
    roll = math.atan2(rot_nb[2, 1], rot_nb[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, rot_nb[2, 0])))
    yaw = math.atan2(rot_nb[1, 0], rot_nb[0, 0])
    return np.array([roll, pitch, yaw])


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of body FRD -> NED for ZYX Euler angles."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def body_velocity_from_qvel(qvel_free, rot_nb) -> np.ndarray:
    """Fossen nu (u, v, w, p, q, r), body FRD, from a free joint's qvel (world lin, body ang)."""
    qvel_free = np.asarray(qvel_free)
    return np.concatenate([np.asarray(rot_nb).T @ qvel_free[:3], qvel_free[3:6]])


def qvel_from_body_velocity(nu, rot_nb) -> np.ndarray:
    """Free-joint qvel (world linear, body angular) from Fossen nu."""
    nu = np.asarray(nu, dtype=float)
    return np.concatenate([np.asarray(rot_nb) @ nu[:3], nu[3:6]])
