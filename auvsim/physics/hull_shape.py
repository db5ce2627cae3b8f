"""The hull as the water sees it: an ellipsoid whose volume is the displaced volume.

The model's geom ``hull`` (an ellipsoid, body FRD) is the shape: centred on the centre of
buoyancy ``r_cb_m`` (the centroid of the whole shape), its volume ``4/3 pi a b c`` times
the water density ``rho_kg_m3`` equal to the displaced mass ``B / g``
(``buoyancy_to_weight`` times the mass); :func:`hull_shape` reads it and refuses a model
where either does not hold. Below a horizontal surface the submerged fraction and its
centroid are closed form for any attitude (:func:`submerged_ellipsoid`): buoyancy is
``rho g V_sub``, acting at that centroid.

Wave radiation near the surface (:class:`RadiationDamping`) is a frequency-independent
approximation: the heave and pitch damping of the hull floating half-submerged, from the
Haskind-Newman relation (Newman, J. Ship Res. 6(3), 1962; e.g. Falnes, *Ocean Waves and
Oscillating Systems*, 2002, ch. 5), in deep water
``B_jj = k / (8 pi rho g V_g) integral_0^2pi |X_j(beta)|^2 d beta``, ``V_g = g / (2 omega)``,
with the Froude-Krylov exciting force of the incident wave on the half ellipsoid (pressure
``rho g e^{-k z}`` on its bottom, integrated over the elliptical waterplane; diffraction
neglected), evaluated at the undamped natural frequency of that mode
(``omega^2 = rho g A_wp / (m + A_33 / 2)`` in heave, ``rho g I_wp / (I_y + A_55 / 2)`` in
pitch; half the deep-water added mass, as the free surface halves it for a body half out
of the water). It fades as ``e^{-2 k h}`` with the depth h of the shape's centre below the
surface (Haskind: a body's exciting force, hence the wave it radiates, falls as
``e^{-k h}``) and as the squared waterplane area ``(1 - t^2)^2`` when the centre is above
the surface (t: the centre's depth over the shape's half-height along the vertical). It
acts on the hull's motion relative to the water: its vertical velocity (a force along the
vertical) and its pitch rate. For INFANTE: B_33 = 7.35 kN s/m at 3.34 rad/s, B_55 =
8.16 kN m s at 4.22 rad/s (damping ratios 0.31 and 0.35 half-submerged).

SI units; body frame FRD, world NED (z down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np

from auvsim.errors import ConfigError

#: The geom whose ellipsoid is the hull shape (free surface, waves, seafloor contact).
HULL_GEOM = "hull"
#: Relative tolerance of rho V against the displaced mass, and of the geom centre against
#: r_cb_m [m].
VOLUME_TOLERANCE = 1e-4
CENTRE_TOLERANCE_M = 1e-9


@dataclass(frozen=True)
class HullShape:
    """An ellipsoid hull (body FRD).

    Attributes
    ----------
    semi_axes_m : (a, b, c)
        Semi-axes along body x, y, z [m].
    centre_m : (x, y, z)
        Its centre relative to the centre of gravity [m] (the centre of buoyancy).
    """

    semi_axes_m: tuple[float, float, float]
    centre_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def volume_m3(self) -> float:
        a, b, c = self.semi_axes_m
        return 4.0 / 3.0 * math.pi * a * b * c

    @property
    def waterplane_area_m2(self) -> float:
        """Area of the level waterplane through the centre, pi a b [m^2]."""
        a, b, _ = self.semi_axes_m
        return math.pi * a * b

    @property
    def waterplane_inertia_m4(self) -> float:
        """Second moment of that waterplane about body y, pi a^3 b / 4 [m^4]."""
        a, b, _ = self.semi_axes_m
        return math.pi * a**3 * b / 4.0

    def centre_depth_m(self, depth_m: float, down_b) -> float:
        """Depth of the shape's centre when the centre of gravity is at ``depth_m`` [m]."""
        x, y, z = self.centre_m
        return depth_m + down_b[0] * x + down_b[1] * y + down_b[2] * z


def submerged_ellipsoid(semi_axes_m, down_b, depth_below_surface_m):
    """Submerged fraction of an ellipsoid, the centroid of its submerged part, and the
    normalised depth of its centre.

    An ellipsoid is the affine image ``x = A s`` (A = diag(a, b, c)) of the unit ball, and a
    plane stays a plane, so the fraction below a horizontal surface is that of a ball cut at
    signed distance t = h / w, with h the centre's depth below the surface and
    w = |A d_b| the ellipsoid's half-height along the vertical (d_b: NED down in body)::

        f = (2 + 3 t - t^3) / 4,   centroid = zbar A^2 d_b / w,
        zbar = 3 (1 - t^2)^2 / (4 (2 + 3 t - t^3))   (t clipped to [-1, 1])

    Parameters
    ----------
    semi_axes_m : (a, b, c) [m], body FRD.
    down_b : (3,) NED down axis in body.
    depth_below_surface_m : float
        Depth of the centre below the local surface (negative: above it) [m].

    Returns
    -------
    fraction : float in [0, 1]
    centroid_b : (3,) offset of the submerged part's centroid from the centre, body [m].
    t : float in [-1, 1]
        h / w, clipped.
    """
    a, b, c = semi_axes_m
    a2, b2, c2 = a * a, b * b, c * c
    dx, dy, dz = down_b
    w = math.sqrt(a2 * dx * dx + b2 * dy * dy + c2 * dz * dz)
    t = min(1.0, max(-1.0, depth_below_surface_m / w))
    volume = 2.0 + 3.0 * t - t * t * t
    fraction = volume / 4.0
    zbar = 0.0 if volume <= 0 else 3.0 * (1.0 - t * t) ** 2 / (4.0 * volume)
    return fraction, [zbar * a2 * dx / w, zbar * b2 * dy / w, zbar * c2 * dz / w], t


def hull_shape(model: mujoco.MjModel, params) -> HullShape:
    """The hull shape of a model: its ellipsoid geom :data:`HULL_GEOM`.

    Raises
    ------
    ConfigError
        No such ellipsoid, a centre other than ``r_cb_m``, or ``rho_kg_m3`` times its volume
        not the displaced mass ``buoyancy_to_weight * mass``.
    """
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, HULL_GEOM)
    if geom < 0 or model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        raise ConfigError(
            f"{params.source}: ocean: the model needs an ellipsoid geom named {HULL_GEOM!r} "
            "(the hull shape for the free surface, the waves and the seafloor contact)"
        )
    shape = HullShape(
        tuple(float(x) for x in model.geom_size[geom]),
        tuple(float(x) for x in model.geom_pos[geom]),
    )
    if max(abs(x - y) for x, y in zip(shape.centre_m, params.r_cb_m)) > CENTRE_TOLERANCE_M:
        raise ConfigError(
            f"{params.source}: geom {HULL_GEOM!r} pos = {list(shape.centre_m)} m: expected the "
            f"centre of buoyancy r_cb_m = {list(params.r_cb_m)} (the shape's centroid)"
        )
    displaced_kg = params.buoyancy_n / params.gravity_m_s2
    rho = params["rho_kg_m3"]
    if abs(rho * shape.volume_m3 - displaced_kg) > VOLUME_TOLERANCE * displaced_kg:
        raise ConfigError(
            f"{params.source}: geom {HULL_GEOM!r} size = {list(shape.semi_axes_m)} m: rho V = "
            f"{rho * shape.volume_m3:.6g} kg, expected the displaced mass buoyancy_to_weight x "
            f"mass = {displaced_kg:.6g} kg (semi-axes with 4/3 pi a b c = "
            f"{displaced_kg / rho:.6g} m^3)"
        )
    return shape


# ---------------------------------------------------------------------------------------
# wave radiation


@dataclass(frozen=True)
class RadiationDamping:
    """Frequency-independent heave and pitch radiation damping (see the module docstring).

    Attributes
    ----------
    heave_n_s_m, pitch_n_m_s : float
        B_33 [N s/m] and B_55 [N m s/rad] of the hull floating half-submerged.
    heave_wavenumber_rad_m, pitch_wavenumber_rad_m : float
        k = omega^2 / g at the modes' natural frequencies (depth decay e^{-2 k h}).
    heave_omega_rad_s, pitch_omega_rad_s : float
        Those natural frequencies.
    """

    heave_n_s_m: float
    pitch_n_m_s: float
    heave_wavenumber_rad_m: float
    pitch_wavenumber_rad_m: float
    heave_omega_rad_s: float
    pitch_omega_rad_s: float

    def coefficients(self, centre_depth_m: float, t: float) -> tuple[float, float]:
        """(heave [N s/m], pitch [N m s/rad]) damping with the shape's centre at
        ``centre_depth_m`` below the surface, ``t`` its normalised depth."""
        if centre_depth_m >= 0.0:
            heave = math.exp(-2.0 * self.heave_wavenumber_rad_m * centre_depth_m)
            pitch = math.exp(-2.0 * self.pitch_wavenumber_rad_m * centre_depth_m)
        else:
            heave = pitch = (1.0 - t * t) ** 2
        return self.heave_n_s_m * heave, self.pitch_n_m_s * pitch


def radiation_damping(
    shape: HullShape, density_kg_m3: float, gravity_m_s2: float, heave_mass_kg: float,
    pitch_inertia_kg_m2: float,
) -> RadiationDamping:  # fmt: skip
    """:class:`RadiationDamping` of ``shape`` (see the module docstring).

    Parameters
    ----------
    heave_mass_kg, pitch_inertia_kg_m2 : float
        m + A_33 / 2 [kg] and I_y + A_55 / 2 [kg m^2], the inertia of the half-submerged
        hull in each mode.
    """
    return _radiation_damping(tuple(shape.semi_axes_m), float(density_kg_m3),
                              float(gravity_m_s2), float(heave_mass_kg),
                              float(pitch_inertia_kg_m2))  # fmt: skip


@cache
def _radiation_damping(semi_axes, rho, g, heave_mass, pitch_inertia) -> RadiationDamping:
    a, b, c = semi_axes
    shape = HullShape(semi_axes)
    omega3 = math.sqrt(rho * g * shape.waterplane_area_m2 / heave_mass)
    omega5 = math.sqrt(rho * g * shape.waterplane_inertia_m4 / pitch_inertia)
    b33 = _haskind_damping(a, b, c, rho, g, omega3, lever=False)
    b55 = _haskind_damping(a, b, c, rho, g, omega5, lever=True)
    return RadiationDamping(b33, b55, omega3**2 / g, omega5**2 / g, omega3, omega5)


def _haskind_damping(a, b, c, rho, g, omega, lever: bool, nodes: int = 16) -> float:
    """Haskind's deep-water damping of heave (``lever`` False) or pitch (True) from the
    Froude-Krylov exciting force on the half ellipsoid below its waterplane.

    The waterplane is the ellipse x = a r cos(phi), y = b r sin(phi) with r = sin(s) (the
    bottom's depth c sqrt(1 - r^2) = c cos(s) is then smooth: Gauss-Legendre in s), the
    trapezoid rule in phi; the force is real in heave and imaginary in pitch (the shape is
    symmetric), and |X(beta)|^2 has the symmetries of the ellipse (midpoints of a quarter
    turn)."""
    k = omega * omega / g
    s, ws = np.polynomial.legendre.leggauss(nodes)
    s, ws = (s + 1.0) * math.pi / 4, ws * math.pi / 4
    phi = np.linspace(0.0, 2 * math.pi, 2 * nodes, endpoint=False)
    beta = (np.arange(nodes // 2) + 0.5) * (math.pi / 2) / (nodes // 2)
    r = np.sin(s)[:, None]
    x, y = a * r * np.cos(phi), b * r * np.sin(phi)
    area = a * b * (r * np.cos(s)[:, None]) * ws[:, None] * (2 * math.pi / phi.size)  # dA
    weight = area * np.exp(-k * c * np.cos(s))[:, None]  # pressure at the bottom
    kx = k * (x[None] * np.cos(beta)[:, None, None] + y[None] * np.sin(beta)[:, None, None])
    if lever:
        force = rho * g * np.sum(weight * x * np.sin(kx), axis=(1, 2))
    else:
        force = rho * g * np.sum(weight * np.cos(kx), axis=(1, 2))
    integral = 2 * math.pi * np.mean(force**2)
    group_velocity = g / (2.0 * omega)
    return float(k / (8 * math.pi * rho * g * group_velocity) * integral)
