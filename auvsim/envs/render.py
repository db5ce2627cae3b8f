"""Offscreen images of the hull for ``render_mode="rgb_array"`` (MuJoCo's renderer).

The camera tracks the hull from behind and above. MuJoCo draws with +z up; the world here
is NED (+z down), so the image is turned half a turn (the camera rolled by pi), which puts
the sea surface at the top. MuJoCo needs an OpenGL context: on a machine without a display
set ``MUJOCO_GL=egl`` (or ``osmesa``) before Python starts (MuJoCo reads it on import).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.vehicle import BODY_NAME

#: Camera distance [m], azimuth and elevation [deg] (MuJoCo's free camera).
DISTANCE_M, AZIMUTH_DEG, ELEVATION_DEG = 12.0, 180.0, 20.0


class HullCamera:
    """A MuJoCo :class:`mujoco.Renderer` tracking the hull of ``sim`` (a Simulator).

    Raises
    ------
    ConfigError
        No OpenGL context can be made (names ``MUJOCO_GL`` and what it was).
    """

    def __init__(self, sim, height: int = 240, width: int = 320):
        self.sim = sim
        try:
            self.renderer = mujoco.Renderer(sim.model, height, width)
        except (mujoco.FatalError, ImportError, RuntimeError, OSError) as exc:
            raise ConfigError(
                f"render_mode 'rgb_array': MuJoCo could not make an OpenGL context "
                f"(MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}): {exc}; on a machine without "
                "a display set MUJOCO_GL=egl (or osmesa) before Python starts"
            ) from exc
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, BODY_NAME)
        self.camera.distance = DISTANCE_M
        self.camera.azimuth = AZIMUTH_DEG
        self.camera.elevation = ELEVATION_DEG

    def render(self) -> np.ndarray:
        """The present state, uint8 of shape (height, width, 3)."""
        self.renderer.update_scene(self.sim.data, camera=self.camera)
        return np.ascontiguousarray(self.renderer.render()[::-1, ::-1])

    def close(self) -> None:
        self.renderer.close()
