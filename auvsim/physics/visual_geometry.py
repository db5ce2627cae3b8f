"""Plain visual-geometry list of the vehicle body, read from a compiled MuJoCo model.

The rerun sink (:mod:`telemetry.rerun.sink`) imports nothing from :mod:`auvsim`; it takes
the vehicle's shape as a plain list of geoms. This module is the thin adapter that reads
that list from a :class:`mujoco.MjModel`.

Each geom is a ``dict`` with MuJoCo's own field meanings, all in the body frame FRD of
the vehicle body (``infante``):

``name`` : str
    Geom name (``""`` when unnamed).
``type`` : str
    ``"ellipsoid"``, ``"box"``, ``"cylinder"`` or ``"sphere"``.
``size`` : tuple of 3 float
    MuJoCo ``geom_size`` [m]: semi-axes (ellipsoid), half-extents (box),
    (radius, half-length, unused) (cylinder, axis along the geom's local z),
    (radius, unused, unused) (sphere).
``pos`` : tuple of 3 float
    Geom centre in the body frame FRD [m].
``quat`` : tuple of 4 float
    Geom orientation relative to the body, scalar first ``(w, x, y, z)`` as MuJoCo stores it.
``rgba`` : tuple of 4 float
    Colour, each in [0, 1].
``fin`` : str or None
    ``"rudder"`` for geoms named ``rudder_*``, ``"stern_plane"`` for ``stern_plane_*``,
    else ``None``.
"""

from __future__ import annotations

import mujoco

from auvsim.errors import ModelError
from auvsim.physics.vehicle import BODY_NAME

#: MuJoCo geom types the sink can triangulate, by ``mjtGeom`` value.
_GEOM_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
}

#: Geom-name prefixes that mark a control surface, and the fin it belongs to.
FIN_PREFIXES = {"rudder_": "rudder", "stern_plane_": "stern_plane"}


def fin_of(name: str) -> str | None:
    """Which fin a geom name belongs to (``"rudder"``, ``"stern_plane"``) or ``None``."""
    for prefix, fin in FIN_PREFIXES.items():
        if name.startswith(prefix):
            return fin
    return None


def body_geoms(model: mujoco.MjModel, body_name: str = BODY_NAME) -> list[dict]:
    """Visual geoms of one body as plain dicts (see the module docstring for the fields).

    Parameters
    ----------
    model : mujoco.MjModel
        Compiled model, e.g. ``auvsim.physics.vehicle.load_vehicle().model``.
    body_name : str
        Body whose geoms are read; default the vehicle body ``"infante"``.

    Returns
    -------
    list of dict
        One entry per geom of the body, in model order.

    Raises
    ------
    ModelError
        If the body does not exist, has no geoms, or has a geom type other than
        ellipsoid, box, cylinder or sphere.
    """
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
    if body < 0:
        raise ModelError(f"model has no body named {body_name!r} (expected the vehicle body)")
    geoms = []
    for i in range(model.ngeom):
        if int(model.geom_bodyid[i]) != body:
            continue
        name = model.geom(i).name
        geom_type = int(model.geom_type[i])
        if geom_type not in _GEOM_TYPES:
            raise ModelError(
                f"geom {name or i!r} of body {body_name!r} has type "
                f"{mujoco.mjtGeom(geom_type).name}; the visual adapter supports "
                f"{sorted(_GEOM_TYPES.values())}"
            )
        geoms.append(
            {
                "name": name,
                "type": _GEOM_TYPES[geom_type],
                "size": tuple(float(x) for x in model.geom_size[i]),
                "pos": tuple(float(x) for x in model.geom_pos[i]),
                "quat": tuple(float(x) for x in model.geom_quat[i]),
                "rgba": tuple(float(x) for x in model.geom_rgba[i]),
                "fin": fin_of(name),
            }
        )
    if not geoms:
        raise ModelError(f"body {body_name!r} has no geoms to draw")
    return geoms
