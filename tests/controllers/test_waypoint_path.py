"""The mission's waypoint path (controllers.waypoint_path.WaypointPath): through every
waypoint, no depth overshoot, degenerate legs refused."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.paths import PathError
from controllers.waypoint_path import WaypointPath


def test_waypoint_path_passes_through_every_waypoint_without_depth_overshoot():
    points = np.array([(0.0, 0.0, 5.0), (150.0, 0.0, 5.0), (150.0, 150.0, 10.0), (0.0, 150.0, 5.0)])
    path = WaypointPath(points, start_heading_rad=0.0)
    assert path.position(path.knots_m) == pytest.approx(points, abs=1e-9)
    assert path.point(0.0).psi_r_rad == pytest.approx(0.0, abs=1e-12)
    s = np.linspace(*path.s_range, 4001)
    z = path.position(s)[:, 2]
    assert z.min() >= 5.0 - 1e-9 and z.max() <= 10.0 + 1e-9  # PCHIP: within the waypoints
    curvature = np.abs(path.curvature(s))
    assert np.all(np.isfinite(curvature)) and curvature.max() < 0.2  # no corner


def test_waypoint_path_refuses_degenerate_legs():
    with pytest.raises(PathError, match="waypoints 1 and 2"):
        WaypointPath([(0, 0, 5), (100, 0, 5), (100.2, 0, 5)])
    with pytest.raises(PathError, match="degenerate"):
        WaypointPath([(0, 0, 5), (100, 0, 5), (100, 0, 30), (200, 0, 5)])
