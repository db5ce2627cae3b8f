"""MuJoCo free-joint conversions: world NED, body FRD, Euler angles ZYX (Fossen).

Rotations themselves are ``scipy.spatial.transform.Rotation`` (``from_euler("ZYX", [yaw,
pitch, roll])`` is Fossen's eq. 2.18 body -> NED). MuJoCo's free joint stores the
body-origin linear velocity in the *world* frame and the angular velocity in the *body*
frame (pinned by ``tests/physics/test_reference.py``); every conversion between those and Fossen's
body velocity ``nu`` lives here, with the Euler angles of the body's rotation matrix that
the simulator reads every control step (closed form: scipy's ``as_euler`` costs ~50x more
on that path; ``tests/physics/test_frames.py`` pins them against scipy).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation


def euler_from_rotation(rot_nb) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) [rad] of a body FRD -> NED rotation.

    ``rot_nb`` of shape (3, 3) gives shape (3,); a stack (N, 3, 3) gives (N, 3) (the fleet's
    N vehicles), with the same closed form element by element.
    """
    rot_nb = np.asarray(rot_nb)
    if rot_nb.ndim == 3:
        return np.column_stack(
            [
                np.arctan2(rot_nb[:, 2, 1], rot_nb[:, 2, 2]),
                -np.arcsin(np.clip(rot_nb[:, 2, 0], -1.0, 1.0)),
                np.arctan2(rot_nb[:, 1, 0], rot_nb[:, 0, 0]),
            ]
        )
    return np.array(euler_from_matrix_row_major(rot_nb.ravel().tolist()))


def euler_from_matrix_row_major(r: list[float]) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) [rad] of a body FRD -> NED rotation given as its
    9 elements row-major (the per-step path: floats, no arrays)."""
    roll = math.atan2(r[7], r[8])
    pitch = -math.asin(max(-1.0, min(1.0, r[6])))
    return roll, pitch, math.atan2(r[3], r[0])


def body_velocity_from_qvel(qvel_free, rot_nb) -> np.ndarray:
    """Fossen nu (u, v, w, p, q, r), body FRD, from a free joint's qvel (world lin, body ang)."""
    rot = np.asarray(rot_nb, dtype=float).ravel().tolist()
    return np.array(body_velocity_row_major(np.asarray(qvel_free)[:6].tolist(), rot))


def body_velocity_row_major(qvel_free: list[float], r: list[float]) -> list[float]:
    """:func:`body_velocity_from_qvel` on floats: ``qvel_free`` 6 values, ``r`` the rotation's
    9 elements row-major; the same bits as numpy's ``rot.T @ v`` (tests/physics/test_frames.py)."""
    vx, vy, vz, p, q, rr = qvel_free
    return [
        r[0] * vx + r[3] * vy + r[6] * vz,
        r[1] * vx + r[4] * vy + r[7] * vz,
        r[2] * vx + r[5] * vy + r[8] * vz,
        p,
        q,
        rr,
    ]


def qvel_from_body_velocity(nu, rot_nb) -> np.ndarray:
    """Free-joint qvel (world linear, body angular) from Fossen nu."""
    nu = np.asarray(nu, dtype=float)
    return np.concatenate([np.asarray(rot_nb) @ nu[:3], nu[3:6]])


def free_joint_pose(euler_rad, nu) -> tuple[np.ndarray, np.ndarray]:
    """Free-joint orientation ``quat_wxyz`` (4,) and velocity ``qvel`` (6,) of a body at
    ZYX Euler angles (roll, pitch, yaw) [rad] moving with Fossen ``nu`` (body FRD)."""
    roll, pitch, yaw = euler_rad
    rot = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    return rot.as_quat(scalar_first=True), qvel_from_body_velocity(nu, rot.as_matrix())
