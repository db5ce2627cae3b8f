"""What the rerun 3-D view draws of the vehicle and the ocean: shapes, meshes, transforms.

Imports nothing from :mod:`auvsim`; builds rerun archetypes from plain data and logs
nothing itself (:class:`telemetry.rerun.sink.RerunSink` sends them). Frames (docs/design.md §2):
world NED, body FRD.

- **Hull**: the vehicle's shape is a plain list of geom dicts (``name``, ``type``
  ellipsoid/box/cylinder/sphere, ``size``, ``pos``, ``quat`` (w, x, y, z), ``rgba``, optional
  ``fin`` "rudder"/"stern_plane"; body frame FRD, MuJoCo's field meanings;
  ``auvsim.physics.visual_geometry.body_geoms`` builds it from the MJCF model). Each geom is
  one solid shape (:func:`geom_shape`) at its static pose (:func:`geom_pose`); a fin turns
  about its hinge with its fin angle (:func:`fin_transform_columns`).
- **Ocean**: a mapping of plain arrays (:func:`check_ocean`): ``waves`` (N, 6) rows ``(a
  [m], omega [rad/s], k [rad/m], cos beta, sin beta, phase [rad])`` of Airy components,
  elevation ``sum a cos(k (n cos beta + e sin beta) - omega t + phase)`` (up);
  ``seafloor`` ``(north_m (R,), east_m (C,), depth_m (R, C))``; optional
  ``surface_half_size_m`` (default 40), ``surface_cells`` (24), ``surface_rate_hz`` (2).
  Drawn as the seafloor mesh (:func:`seafloor_mesh`), the free surface around the vehicle
  (:func:`sea_surface_mesh`) and the current arrow at the vehicle (:func:`current_arrow`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import rerun as rr
from scipy.spatial.transform import Rotation

#: Length of the current arrow per m/s of water speed [m].
CURRENT_ARROW_M_PER_M_S = 10.0
SEAFLOOR_COLOR = (0.45, 0.38, 0.25, 1.0)
SURFACE_COLOR = (0.15, 0.45, 0.75, 0.6)
CURRENT_COLOR = (0.95, 0.55, 0.10, 1.0)
#: Keys of an ocean mapping (module docstring).
OCEAN_KEYS = ("waves", "seafloor", "surface_half_size_m", "surface_cells", "surface_rate_hz")


def rgba_u8(rgba) -> list[int]:
    """An RGB(A) colour in [0, 1] as four bytes (alpha 255 if not given)."""
    rgba = np.clip(np.asarray(rgba, dtype=float).reshape(-1), 0.0, 1.0)
    if rgba.size == 3:
        rgba = np.append(rgba, 1.0)
    return [int(round(255 * x)) for x in rgba[:4]]


# ============================================================================ hull
def _size(geom: Mapping, count: int) -> np.ndarray:
    size = np.asarray(geom.get("size", ()), dtype=float).reshape(-1)
    if size.size < count or not np.all(np.isfinite(size[:count])) or np.any(size[:count] <= 0):
        raise ValueError(
            f"geom {geom.get('name')!r}: {geom.get('type')} size = {size.tolist()}: expected "
            f"{count} finite values > 0 m"
        )
    return size[:count]


def geom_shape(geom: Mapping):
    """The rerun archetype of one MJCF primitive geom dict (``type``, ``size`` in MuJoCo's
    meaning, optional ``rgba``) in its own local frame, solid: ellipsoid and sphere ->
    ``Ellipsoids3D``, box -> ``Boxes3D``, cylinder (axis local z) -> ``Cylinders3D``."""
    style = dict(colors=[rgba_u8(geom.get("rgba", (0.7, 0.7, 0.7, 1.0)))], fill_mode="solid")
    kind = geom.get("type")
    if kind == "ellipsoid":
        return rr.Ellipsoids3D(half_sizes=[_size(geom, 3)], **style)
    if kind == "sphere":
        return rr.Ellipsoids3D(half_sizes=[np.repeat(_size(geom, 1), 3)], **style)
    if kind == "box":
        return rr.Boxes3D(half_sizes=[_size(geom, 3)], **style)
    if kind == "cylinder":
        radius, half_length = _size(geom, 2)
        return rr.Cylinders3D(lengths=[2 * half_length], radii=[radius], **style)
    raise ValueError(
        f"geom {geom.get('name')!r}: type = {kind!r}; expected one of 'ellipsoid', "
        "'sphere', 'box', 'cylinder'"
    )


def geom_pose(geom: Mapping) -> rr.Transform3D:
    """The static pose of a geom in the body frame FRD (``pos``, ``quat`` w, x, y, z)."""
    return rr.Transform3D(
        translation=np.asarray(geom.get("pos", (0, 0, 0)), dtype=float),
        quaternion=Rotation.from_quat(geom.get("quat", (1, 0, 0, 0)), scalar_first=True).as_quat(),
    )


def fin_of(geom: Mapping) -> str | None:
    """Which fin a geom is ("rudder", "stern_plane"): its ``fin``, else its name's prefix
    (``rudder_``, ``stern_plane_``); None for the rest of the hull."""
    fin = geom.get("fin")
    if fin is None:
        name = str(geom.get("name", ""))
        for prefix, which in (("rudder_", "rudder"), ("stern_plane_", "stern_plane")):
            if name.startswith(prefix):
                return which
    return fin


#: Hinge of each fin in the body frame FRD and the sign from fin angle to rotation.
#: Rudder: positive angle gives a positive (starboard) sway force (model/infante.xml), so
#: the trailing edge swings to port: rotation +delta_r about body z (down).
#: Stern plane: positive angle gives a downward force at the stern, so the trailing edge
#: swings up: rotation -delta_s about body y (starboard).
FIN_HINGES = {"rudder": ((0.0, 0.0, 1.0), 1.0), "stern_plane": ((0.0, 1.0, 0.0), -1.0)}


def fin_orientation_xyzw(fin: str, geom_quat_wxyz, angle_rad) -> np.ndarray:
    """Orientation quaternion (x, y, z, w) of a fin geom in the body frame at fin angle(s)
    [rad], shape (..., 4).

    The fin turns about the hinge axis of :data:`FIN_HINGES` through the geom centre:
    ``R = R_hinge(sign * angle) R_geom``.
    """
    if fin not in FIN_HINGES:
        raise ValueError(f"fin = {fin!r}: expected one of {sorted(FIN_HINGES)}")
    axis, sign = FIN_HINGES[fin]
    angle = sign * np.asarray(angle_rad, dtype=float)
    hinge = Rotation.from_rotvec(np.multiply.outer(angle, np.asarray(axis, dtype=float)))
    return (hinge * Rotation.from_quat(geom_quat_wxyz, scalar_first=True)).as_quat()


def fin_transform_columns(fin: str, geom: Mapping, angle_rad: np.ndarray):
    """``Transform3D`` columns of a fin geom at each of ``angle_rad`` (n,) [rad]: its
    fixed position and its hinged orientation (:func:`fin_orientation_xyzw`)."""
    quat = fin_orientation_xyzw(fin, geom.get("quat", (1, 0, 0, 0)), angle_rad)
    pos0 = np.tile(np.asarray(geom.get("pos", (0, 0, 0)), dtype=float), (len(angle_rad), 1))
    return rr.Transform3D.columns(translation=pos0, quaternion=quat)


# ============================================================================ ocean
def check_ocean(ocean: Mapping | None) -> dict:
    """The ocean mapping (module docstring) checked, its arrays as float arrays.

    Raises
    ------
    ValueError
        Naming an unknown key, or the shape of ``waves`` / ``seafloor`` that is wrong.
    """
    ocean = dict(ocean or {})
    unknown = set(ocean) - set(OCEAN_KEYS)
    if unknown:
        raise ValueError(f"ocean: unknown key(s) {sorted(unknown)}")
    waves = ocean.get("waves")
    if waves is not None:
        waves = np.asarray(waves, dtype=float)
        if waves.ndim != 2 or waves.shape[1] != 6 or not np.all(np.isfinite(waves)):
            raise ValueError(f"ocean waves: shape {waves.shape}, expected (N, 6) finite rows")
        ocean["waves"] = waves
    floor = ocean.get("seafloor")
    if floor is not None:
        north, east, depth = (np.asarray(x, dtype=float) for x in floor)
        if depth.shape != (north.size, east.size):
            raise ValueError(
                f"ocean seafloor: depth_m shape {depth.shape}, expected ({north.size}, "
                f"{east.size}) = (len(north_m), len(east_m))"
            )
        ocean["seafloor"] = (north, east, depth)
    return ocean


def wave_elevation(waves: np.ndarray, north_m, east_m, t_s: float) -> np.ndarray:
    """Elevation (up) [m] of Airy components ``waves`` (N, 6) at (north, east) points."""
    n = np.asarray(north_m, dtype=float)[..., None]
    e = np.asarray(east_m, dtype=float)[..., None]
    a, w, k, cb, sb, ph = waves.T
    return np.sum(a * np.cos(k * (n * cb + e * sb) - (w * t_s - ph)), axis=-1)


def grid_mesh(north_m, east_m, down_m) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (R C, 3) NED and triangles (2 (R-1)(C-1), 3) of a grid surface
    ``down_m[i, j]`` over ``north_m[i]``, ``east_m[j]``."""
    north, east = np.meshgrid(north_m, east_m, indexing="ij")
    down = np.broadcast_to(down_m, north.shape)
    vertices = np.column_stack([north.ravel(), east.ravel(), down.ravel()])
    rows, cols = north.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    triangles = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
    return vertices, triangles.astype(np.uint32)


def seafloor_mesh(seafloor) -> rr.Mesh3D:
    """The bottom ``(north_m, east_m, depth_m)`` of a checked ocean as one mesh (NED)."""
    north, east, depth = seafloor
    vertices, triangles = grid_mesh(north, east, depth)
    return rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles,
                     albedo_factor=rgba_u8(SEAFLOOR_COLOR))  # fmt: skip


def sea_surface_mesh(
    waves: np.ndarray, north_m: float, east_m: float, t_s: float, half_size_m: float, cells: int
) -> rr.Mesh3D:
    """The free surface at ``t_s`` [s] on a square of ``cells`` x ``cells`` around a point
    (NED [m]); the square is snapped to the cell size, so the sea does not swim with the
    vehicle."""
    step = 2 * half_size_m / cells
    n0, e0 = round(north_m / step) * step, round(east_m / step) * step
    north = np.linspace(n0 - half_size_m, n0 + half_size_m, cells + 1)
    east = np.linspace(e0 - half_size_m, e0 + half_size_m, cells + 1)
    eta = wave_elevation(waves, north[:, None], east[None, :], float(t_s))
    vertices, triangles = grid_mesh(north, east, -eta)
    return rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles,
                     albedo_factor=rgba_u8(SURFACE_COLOR))  # fmt: skip


def current_arrow(position_ned_m, water_ned_m_s: np.ndarray) -> rr.Arrows3D:
    """The water velocity [m/s, NED] as an arrow from a point (NED [m]),
    :data:`CURRENT_ARROW_M_PER_M_S` long per m/s."""
    return rr.Arrows3D(origins=[list(position_ned_m)],
                       vectors=[water_ned_m_s * CURRENT_ARROW_M_PER_M_S],
                       colors=[rgba_u8(CURRENT_COLOR)], radii=0.08)  # fmt: skip
