"""Triangle meshes of MJCF primitive geoms (ellipsoid, box, cylinder, sphere), numpy only.

A geom is a plain dict (``type``, ``size`` in MuJoCo's meaning, optional ``pos``/``quat``);
the mesh is in the geom's local frame [m], outward normals, counter-clockwise triangles.
Used by :mod:`telemetry.rerun_sink` to draw the hull from the model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TriangleMesh:
    """Triangle mesh in a geom's local frame [m].

    Attributes
    ----------
    vertices : numpy.ndarray, shape (V, 3)
    normals : numpy.ndarray, shape (V, 3)
        Unit outward vertex normals.
    triangles : numpy.ndarray, shape (T, 3), uint32
        Vertex indices, counter-clockwise seen from outside (right-handed outward normal).
    """

    vertices: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray


def _check_size(geom_type: str, size, count: int) -> np.ndarray:
    size = np.asarray(size, dtype=float).reshape(-1)
    if size.size < count or not np.all(np.isfinite(size[:count])) or np.any(size[:count] <= 0):
        raise ValueError(
            f"{geom_type} size = {size.tolist()}: expected {count} finite values > 0 m"
        )
    return size[:count]


def ellipsoid_mesh(semi_axes_m, *, segments: int = 32, rings: int = 16) -> TriangleMesh:
    """Latitude-longitude triangulation of an ellipsoid centred at the origin.

    Parameters
    ----------
    semi_axes_m : array_like, shape (3,)
        Semi-axes (a, b, c) along local x, y, z [m].
    segments : int
        Vertices per latitude ring; a multiple of 4 >= 4, so the extremes in x and y
        are vertices.
    rings : int
        Latitude bands; even and >= 2, so the equator is a vertex ring.

    Returns
    -------
    TriangleMesh
        ``2 + (rings - 1) * segments`` vertices, ``2 * segments * (rings - 1)`` triangles.
    """
    a, b, c = _check_size("ellipsoid", semi_axes_m, 3)
    if segments < 4 or segments % 4 or rings < 2 or rings % 2:
        raise ValueError(
            f"segments = {segments}, rings = {rings}: expected segments a multiple of 4 "
            "(>= 4) and rings even (>= 2)"
        )
    theta = np.pi * np.arange(1, rings) / rings  # colatitude of the inner rings
    phi = 2 * np.pi * np.arange(segments) / segments
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    unit = np.stack(
        [st * np.cos(phi), st * np.sin(phi), np.broadcast_to(ct, (rings - 1, segments))],
        axis=-1,
    ).reshape(-1, 3)
    unit = np.vstack([[0.0, 0.0, 1.0], unit, [0.0, 0.0, -1.0]])
    unit[np.abs(unit) < 1e-15] = 0.0
    axes = np.array([a, b, c])
    vertices = unit * axes
    normals = unit / axes
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)

    def ring(i):  # index of ring i (0 = first inner ring), segment j
        return 1 + i * segments + np.arange(segments)

    nxt = np.roll(np.arange(segments), -1)
    tris = []
    first = ring(0)
    tris.append(np.column_stack([np.zeros(segments, int), first, first[nxt]]))
    for i in range(rings - 2):
        top, bottom = ring(i), ring(i + 1)
        tris.append(np.column_stack([top, bottom, bottom[nxt]]))
        tris.append(np.column_stack([top, bottom[nxt], top[nxt]]))
    south = len(vertices) - 1
    last = ring(rings - 2)
    tris.append(np.column_stack([np.full(segments, south), last[nxt], last]))
    return TriangleMesh(vertices, normals, np.vstack(tris).astype(np.uint32))


def box_mesh(half_extents_m) -> TriangleMesh:
    """Box centred at the origin, 4 vertices per face (flat normals), 12 triangles.

    Parameters
    ----------
    half_extents_m : array_like, shape (3,)
        Half-lengths along local x, y, z [m] (MuJoCo's box ``size``).
    """
    half = _check_size("box", half_extents_m, 3)
    vertices, normals, tris = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v = np.cross(n, u)  # (u, v, n) right-handed: CCW seen from outside
            base = len(vertices)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                vertices.append((n + du * u + dv * v) * half)
                normals.append(n)
            tris += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return TriangleMesh(np.array(vertices), np.array(normals), np.array(tris, dtype=np.uint32))


def cylinder_mesh(radius_m: float, half_length_m: float, *, segments: int = 32) -> TriangleMesh:
    """Capped cylinder along local z, centred at the origin.

    Parameters
    ----------
    radius_m, half_length_m : float
        MuJoCo's cylinder ``size[0]`` and ``size[1]`` [m].
    segments : int
        Vertices around the circumference, a multiple of 4 >= 4.

    Returns
    -------
    TriangleMesh
        ``4 * segments + 2`` vertices (side and caps apart, for sharp rims),
        ``4 * segments`` triangles.
    """
    r, h = _check_size("cylinder", [radius_m, half_length_m], 2)
    if segments < 4 or segments % 4:
        raise ValueError(f"segments = {segments}: expected a multiple of 4 (>= 4)")
    phi = 2 * np.pi * np.arange(segments) / segments
    cos, sin = np.cos(phi), np.sin(phi)
    cos[np.abs(cos) < 1e-15], sin[np.abs(sin) < 1e-15] = 0.0, 0.0
    radial = np.column_stack([cos, sin, np.zeros(segments)])
    k = np.arange(segments)
    nxt = np.roll(k, -1)
    top_z, bot_z = np.array([0.0, 0.0, h]), np.array([0.0, 0.0, -h])
    vertices = [r * radial + top_z, r * radial + bot_z]  # side: top ring, bottom ring
    normals = [radial, radial]
    tris = [
        np.column_stack([k, segments + k, segments + nxt]),
        np.column_stack([k, segments + nxt, nxt]),
    ]
    for z, sign, base in ((top_z, 1.0, 2 * segments), (bot_z, -1.0, 3 * segments + 1)):
        vertices += [z[None, :], r * radial + z]
        normals.append(np.tile([0.0, 0.0, sign], (segments + 1, 1)))
        centre, rim = base, base + 1 + k
        if sign > 0:
            tris.append(np.column_stack([np.full(segments, centre), rim, rim[nxt]]))
        else:
            tris.append(np.column_stack([np.full(segments, centre), rim[nxt], rim]))
    return TriangleMesh(np.vstack(vertices), np.vstack(normals), np.vstack(tris).astype(np.uint32))


def geom_mesh(geom: Mapping, *, segments: int = 32, rings: int = 16) -> TriangleMesh:
    """Triangulate one geom dict in its own local frame (``type`` and ``size`` used)."""
    geom_type = geom.get("type")
    size = geom.get("size")
    if geom_type == "ellipsoid":
        return ellipsoid_mesh(size, segments=segments, rings=rings)
    if geom_type == "sphere":
        radius = _check_size("sphere", size, 1)[0]
        return ellipsoid_mesh([radius] * 3, segments=segments, rings=rings)
    if geom_type == "box":
        return box_mesh(size)
    if geom_type == "cylinder":
        r, h = _check_size("cylinder", size, 2)
        return cylinder_mesh(r, h, segments=segments)
    raise ValueError(
        f"geom {geom.get('name')!r}: type = {geom_type!r}; expected one of "
        "'ellipsoid', 'sphere', 'box', 'cylinder'"
    )
