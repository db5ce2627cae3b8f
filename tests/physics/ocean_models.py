"""Model variants for the ocean tests: INFANTE with another buoyancy and the hull shape
that displaces it (model/README.md §8: rho 4/3 pi a b c = buoyancy_to_weight x m)."""

from __future__ import annotations

import re

from auvsim.physics.vehicle import DEFAULT_MODEL, Vehicle, load_vehicle

#: model/infante.xml geom "hull": semi-axes [m] and centre (= r_cb_m) [m], body FRD.
HULL = (2.25, 0.55, 0.37641967)
HULL_CENTRE = (0.0, 0.0, -0.05)


def vehicle_with_buoyancy(folder, ratio: float) -> Vehicle:
    """INFANTE with B / W = ``ratio`` and the hull's height scaled by it (same length and
    beam), written to ``folder`` (the seafloor model is compiled from the file)."""
    text = DEFAULT_MODEL.read_text()
    text, n = re.subn(r'(<numeric name="buoyancy_to_weight" data=")[^"]*"', rf'\g<1>{ratio!r}"',
                      text)  # fmt: skip
    assert n == 1
    height = HULL[2] * ratio
    text, n = re.subn(r'(<geom name="hull" [^>]*size=")[^"]*"',
                      rf'\g<1>{HULL[0]!r} {HULL[1]!r} {height!r}"', text)  # fmt: skip
    assert n == 1
    path = folder / f"infante_b{ratio:g}.xml"
    path.write_text(text)
    return load_vehicle(path)


def hull_semi_axes(ratio: float = 1.0) -> tuple[float, float, float]:
    """The semi-axes of :func:`vehicle_with_buoyancy`'s hull."""
    return (HULL[0], HULL[1], HULL[2] * ratio)
