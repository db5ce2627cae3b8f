"""The hull shape the water sees (model/README.md §8): its volume is the displaced volume,
its centre the centre of buoyancy, and a model where either fails is refused."""

from __future__ import annotations

import math

import pytest

from auvsim.errors import ConfigError
from auvsim.physics.hull_shape import HullShape, hull_shape
from auvsim.physics.ocean import OceanConfig
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import DEFAULT_MODEL, load_vehicle


def test_the_shipped_hull_displaces_the_models_mass_about_its_centre_of_buoyancy():
    vehicle = load_vehicle()
    p = vehicle.params
    shape = hull_shape(vehicle.model, p)
    a, b, c = shape.semi_axes_m
    # rho 4/3 pi a b c = buoyancy_to_weight m (2000 kg of sea water, 1.9512 m^3)
    assert p["rho_kg_m3"] * 4 / 3 * math.pi * a * b * c == pytest.approx(
        p["buoyancy_to_weight"] * p.mass_kg, rel=1e-8
    )
    assert (a, b) == (2.25, 0.55)  # INFANTE's length and beam
    assert shape.centre_m == p.r_cb_m
    assert HullShape((1.0, 2.0, 3.0)).volume_m3 == pytest.approx(8 * math.pi)


@pytest.mark.parametrize(
    "edit, match",
    [
        (('size="2.25 0.55 0.37641967"', 'size="2.25 0.55 0.30"'), "expected the displaced mass"),
        (('pos="0 0 -0.05" size', 'pos="0 0 0" size'), "expected the centre of buoyancy"),
        (('name="hull" class="hull"', 'name="hull" class="hull" type="box"'), "ellipsoid geom"),
    ],
    ids=["volume", "centre", "shape"],
)
def test_a_hull_that_does_not_displace_the_mass_is_refused(tmp_path, edit, match):
    text = DEFAULT_MODEL.read_text()
    assert text.count(edit[0]) == 1
    path = tmp_path / "bad.xml"
    path.write_text(text.replace(*edit))
    with pytest.raises(ConfigError, match=match):
        Simulator(load_vehicle(path), ocean=OceanConfig(free_surface=True))
