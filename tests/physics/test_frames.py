"""The free-joint conversions (auvsim.physics.frames) against scipy's Rotation, the
independent definition of the ZYX Euler angles and of the quaternion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from auvsim.physics import frames


@pytest.fixture(scope="module")
def rotations():
    rng = np.random.default_rng(7)
    # away from the pitch = ±90 deg singularity, where ZYX angles are not unique
    angles = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi], size=(200, 3))
    return Rotation.from_euler("ZYX", angles), angles


def test_euler_angles_equal_scipys_one_by_one_and_stacked(rotations):
    rot, yaw_pitch_roll = rotations
    expected = yaw_pitch_roll[:, ::-1]  # (roll, pitch, yaw)
    stacked = frames.euler_from_rotation(rot.as_matrix())
    assert np.allclose(stacked, expected, atol=1e-12)
    for matrix, row in zip(rot.as_matrix()[:20], expected[:20], strict=True):
        assert np.allclose(frames.euler_from_rotation(matrix), row, atol=1e-12)


def test_body_velocity_round_trip_and_world_frame(rotations):
    rot, _ = rotations
    rng = np.random.default_rng(8)
    for matrix in rot.as_matrix()[:20]:
        nu = rng.normal(size=6)
        qvel = frames.qvel_from_body_velocity(nu, matrix)
        assert np.allclose(qvel[:3], matrix @ nu[:3]) and np.array_equal(qvel[3:], nu[3:])
        assert np.allclose(frames.body_velocity_from_qvel(qvel, matrix), nu, atol=1e-12)


def test_free_joint_pose_is_scipys_quaternion_scalar_first():
    euler = (0.1, -0.2, 2.5)  # roll, pitch, yaw
    quat_wxyz, qvel = frames.free_joint_pose(euler, (2.0, 0.0, 0.0, 0.0, 0.0, 0.3))
    xyzw = Rotation.from_euler("ZYX", euler[::-1]).as_quat()
    assert np.allclose(quat_wxyz, [xyzw[3], *xyzw[:3]]) or np.allclose(
        quat_wxyz, [-xyzw[3], *(-xyzw[:3])]
    )
    forward = Rotation.from_euler("ZYX", euler[::-1]).apply([2.0, 0.0, 0.0])
    assert np.allclose(qvel[:3], forward) and qvel[5] == 0.3


def test_the_per_step_float_paths_give_numpys_bits(rotations):
    """The simulator reads its state through the float paths every control step; they must
    be numpy's ``rot.T @ v`` bit for bit (records stay the same to the last bit)."""
    rot, _ = rotations
    rng = np.random.default_rng(9)
    for matrix in rot.as_matrix():
        qvel = rng.normal(size=6) * 3.0
        want = np.concatenate([matrix.T @ qvel[:3], qvel[3:]])
        got = frames.body_velocity_row_major(qvel.tolist(), matrix.ravel().tolist())
        assert np.array_equal(got, want)
