"""The ocean around the hull: currents that vary, Airy waves, the free surface, the seafloor.

Everything here is the Python reference of what the compiled callback
(``auvsim/physics/native/hydro.c``) evaluates per physics step; ``tests/physics/test_ocean.py``
pins the two equal. World frame NED (z = depth, positive down), SI units, angles in rad
inside (directions are given in degrees at the user's edge, *towards* which the water or
the waves go, clockwise from north). Gravity is the model's (``<option gravity>``, handed
in by :func:`auvsim.physics.simulator.make_ocean`), never a constant here.

Water velocity at a point p = (n, e, d) and time t::

    c(p, t) = s(t) f(d) [cos psi(t), sin psi(t), 0] + G [n, e] + u_w(p, t)

- ``s(t)``, ``psi(t)``: the current's speed and direction, each constant or a first-order
  Gauss-Markov process (:class:`GaussMarkov`) advanced once per :meth:`Ocean.advance`;
- ``f(d)``: the depth profile (:class:`CurrentConfig`: uniform, power law, table);
- ``G``: an optional horizontal gradient (2 x 2, [1/s]) about the NED origin;
- ``u_w``: the orbital velocity of linear (Airy) waves (:class:`WaveField`): deep water
  (``e^{-k d}``, ``omega^2 = g k``) without a seafloor, finite depth h over one
  (``cosh k(h - d) / sinh kh`` horizontally, ``sinh k(h - d) / sinh kh`` vertically,
  ``omega^2 = g k tanh kh``; h the flat floor's depth or a grid's mean depth: the waves do
  not refract or shoal over bathymetry).

The hull feels the fluid's material acceleration ``Dc/Dt = dc/dt + (c . grad) c``
(:meth:`Ocean.water`): it is the acceleration of the water itself, which the Froude-Krylov
force and the added-mass force follow (Auton, Hunt and Prud'homme, J. Fluid Mech. 197,
1988), so a neutrally buoyant hull rides the orbits of the water at a constant mean depth.
The local part of the Gauss-Markov current (its steps between control periods) is not in
it.

The free surface is the wave elevation eta(n, e, t) (up positive). The hull is the
ellipsoid of :mod:`auvsim.physics.hull_shape` (centred on the centre of buoyancy, its volume
the displaced volume); the fraction of it below the surface and the centroid of that part
are closed form for any attitude (:func:`submerged_ellipsoid`). The seafloor
(:class:`Seafloor`) is a flat depth or a regular bathymetry grid; :func:`altitude_m` is
the reading a DVL takes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.hull_shape import HullShape, RadiationDamping, submerged_ellipsoid

#: Floor of (D - d) / D where the power-law profile's derivative is evaluated (it is
#: singular at the reference depth D).
POWER_LAW_FLOOR = 1e-3
PROFILES = ("uniform", "power", "table")
SPECTRA = ("jonswap", "pierson_moskowitz")
WAVE_KINDS = ("spectrum", "regular")


# ---------------------------------------------------------------------------------------
# Gauss-Markov process


@dataclass(frozen=True)
class GaussMarkov:
    """A first-order Gauss-Markov process, the current model of UUV Simulator and DAVE.

    UUV Simulator (``uuv_world_plugins/GaussMarkovProcess.cc``) integrates
    ``x' = -mu x + w`` with forward Euler, ``mu`` in [0, 1], uniform noise of amplitude
    ``noiseAmp`` and the value clamped to ``[min, max]``; it starts at the mean. We keep its
    parameters (mean, bounds, ``mu = 1 / correlation_time_s``) but relax towards the mean
    (UUV Simulator's Euler step relaxes towards 0) and discretise exactly, with Gaussian
    noise scaled so that the stationary standard deviation is ``sigma`` whatever the step::

        x_{k+1} = mean + phi (x_k - mean) + sigma sqrt(1 - phi^2) xi,  phi = exp(-dt / tau)

    then clamped to ``[low, high]``.

    Attributes
    ----------
    mean, sigma : float
        Stationary mean and standard deviation (units of the process: m/s or rad).
    correlation_time_s : float
        tau = 1 / mu [s] (autocorrelation exp(-|lag| / tau)).
    low, high : float
        Bounds (default unbounded).
    """

    mean: float
    sigma: float
    correlation_time_s: float
    low: float = -math.inf
    high: float = math.inf

    def __post_init__(self):
        if not (math.isfinite(self.mean) and math.isfinite(self.sigma) and self.sigma >= 0):
            raise ConfigError(f"Gauss-Markov {self!r}: expected a finite mean and sigma >= 0")
        if not (math.isfinite(self.correlation_time_s) and self.correlation_time_s > 0):
            raise ConfigError(
                f"Gauss-Markov correlation_time_s = {self.correlation_time_s!r}: expected > 0 s"
            )
        if not self.low <= self.mean <= self.high:
            raise ConfigError(
                f"Gauss-Markov bounds [{self.low}, {self.high}]: expected low <= mean "
                f"({self.mean}) <= high"
            )

    def step(self, value: float, dt_s: float, rng: np.random.Generator) -> float:
        """The value ``dt_s`` later (one normal draw from ``rng``)."""
        return self.next(value, *self.factors(dt_s), float(rng.standard_normal()))

    def factors(self, dt_s: float) -> tuple[float, float]:
        """``(phi, sigma sqrt(1 - phi^2))`` of a step of ``dt_s`` [s]."""
        phi = math.exp(-dt_s / self.correlation_time_s)
        return phi, self.sigma * math.sqrt(max(0.0, 1.0 - phi * phi))

    def next(self, value: float, phi: float, scale: float, normal: float) -> float:
        """The value one step later with the step's :meth:`factors` and a standard normal
        draw ``normal``."""
        x = self.mean + phi * (value - self.mean) + scale * normal
        if x > self.high:  # (a clamp without min/max: this runs every control period)
            return self.high
        return self.low if x < self.low else x


# ---------------------------------------------------------------------------------------
# configuration


@dataclass(frozen=True)
class CurrentConfig:
    """[ocean.current]: the water's own motion (waves apart).

    Attributes
    ----------
    speed_m_s : float
        Speed at the surface (profile factor 1) [m/s]; the mean if ``speed_process``.
    direction_rad : float
        Direction the water flows towards, clockwise from north [rad].
    speed_process, direction_process : GaussMarkov, optional
        Gauss-Markov speed [m/s] and direction [rad] (replace the constants).
    profile : {"uniform", "power", "table"}
        Depth profile f(d): 1; ``((D - d) / D) ** exponent`` for 0 <= d <= D (1 above the
        surface, 0 below D = ``reference_depth_m``); or linear interpolation of
        ``table_factor`` over ``table_depth_m`` (held beyond its ends).
    gradient_per_s : 2 x 2 tuple
        d(c_north, c_east) / d(north, east) [1/s], about the NED origin.
    """

    speed_m_s: float = 0.0
    direction_rad: float = 0.0
    speed_process: GaussMarkov | None = None
    direction_process: GaussMarkov | None = None
    profile: str = "uniform"
    exponent: float = 1.0 / 7.0
    reference_depth_m: float = 100.0
    table_depth_m: tuple[float, ...] = ()
    table_factor: tuple[float, ...] = ()
    gradient_per_s: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise ConfigError(f"current profile {self.profile!r}: expected one of {PROFILES}")
        if self.profile == "table":
            d, f = self.table_depth_m, self.table_factor
            if len(d) < 2 or len(d) != len(f) or any(b <= a for a, b in zip(d, d[1:])):
                raise ConfigError(
                    f"current table depth_m = {list(d)}, factor = {list(f)}: expected two "
                    "lists of the same length >= 2, depths strictly increasing [m]"
                )

    def profile_factor(self, depth_m):
        """f(d) and df/dd [1/m] at depths ``depth_m`` (array)."""
        d = np.asarray(depth_m, dtype=float)
        if self.profile == "uniform":
            return np.ones_like(d), np.zeros_like(d)
        if self.profile == "power":
            big_d, alpha = self.reference_depth_m, self.exponent
            ratio = np.clip((big_d - d) / big_d, 0.0, 1.0)
            inside = (d > 0) & (d < big_d)
            slope = np.where(
                inside,
                -alpha / big_d * np.maximum(ratio, POWER_LAW_FLOOR) ** (alpha - 1.0),
                0.0,
            )
            return ratio**alpha, slope
        depths, factors = np.asarray(self.table_depth_m), np.asarray(self.table_factor)
        value = np.interp(d, depths, factors)
        i = np.clip(np.searchsorted(depths, d, side="right") - 1, 0, len(depths) - 2)
        slope = (factors[i + 1] - factors[i]) / (depths[i + 1] - depths[i])
        slope = np.where((d >= depths[0]) & (d < depths[-1]), slope, 0.0)
        return value, slope


@dataclass(frozen=True)
class WavesConfig:
    """[ocean.waves]: a linear sea, from a JONSWAP or Pierson-Moskowitz spectrum or one
    regular wave.

    Attributes
    ----------
    kind : {"spectrum", "regular"}
        ``"spectrum"``: ``components`` random-phase components of the spectrum (``hs_m``,
        ``tp_s``, ``gamma``, ``spectrum``, ``spreading``, ``seed``); ``"regular"``: one
        Airy wave of ``height_m`` and ``period_s`` (crest at the origin at t = 0).
    hs_m : float
        Significant wave height Hs [m].
    tp_s : float
        Peak period Tp [s].
    gamma : float
        JONSWAP peak enhancement (1 = Pierson-Moskowitz).
    direction_rad : float
        (Mean) direction the waves travel towards, clockwise from north [rad].
    spreading : float
        Exponent s of the cos^(2s) directional spreading; 0 = long-crested.
    components : int
        Number of frequencies (one direction each).
    seed : int
        Seed of the random phases and directions.
    height_m, period_s : float
        Regular wave: crest-to-trough height H [m] (amplitude H / 2) and period T [s].
    """

    hs_m: float = 1.0
    tp_s: float = 8.0
    gamma: float = 3.3
    spectrum: str = "jonswap"
    direction_rad: float = 0.0
    spreading: float = 0.0
    components: int = 50
    seed: int = 0
    kind: str = "spectrum"
    height_m: float = 1.0
    period_s: float = 8.0

    def __post_init__(self):
        if self.kind not in WAVE_KINDS:
            raise ConfigError(f"wave kind {self.kind!r}: expected one of {WAVE_KINDS}")
        if self.spectrum not in SPECTRA:
            raise ConfigError(f"wave spectrum {self.spectrum!r}: expected one of {SPECTRA}")
        if not (self.hs_m >= 0 and self.tp_s > 0 and self.gamma >= 1 and self.components >= 1):
            raise ConfigError(
                f"waves {self!r}: expected hs_m >= 0, tp_s > 0, gamma >= 1, components >= 1"
            )
        if not (math.isfinite(self.height_m) and self.height_m >= 0):
            raise ConfigError(f"regular wave height_m = {self.height_m!r}: expected >= 0 m")
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise ConfigError(f"regular wave period_s = {self.period_s!r}: expected > 0 s")

    @property
    def peak_gamma(self) -> float:
        return 1.0 if self.spectrum == "pierson_moskowitz" else self.gamma


@dataclass(frozen=True)
class SeafloorConfig:
    """[ocean.seafloor]: a flat bottom at ``depth_m`` or a bathymetry grid file.

    Attributes
    ----------
    depth_m : float
        Flat bottom depth [m] (ignored with ``grid``).
    grid : Path, optional
        ``.npz`` file with ``north_m`` (1-D, evenly spaced, increasing), ``east_m`` (idem)
        and ``depth_m`` (2-D, shape ``(len(north_m), len(east_m))``, positive down) [m]
        (see :func:`load_bathymetry`).
    contact : bool
        Collide the hull with it (MuJoCo contact).
    """

    depth_m: float = 50.0
    grid: Path | None = None
    contact: bool = True


@dataclass(frozen=True)
class OceanConfig:
    """[ocean]: which parts of the ocean are on (None = off).

    ``free_surface``: buoyancy and hydrodynamic forces scale with the submerged fraction of
    the hull under the local surface elevation. ``seed`` seeds the Gauss-Markov noise.
    """

    current: CurrentConfig | None = None
    waves: WavesConfig | None = None
    seafloor: SeafloorConfig | None = None
    free_surface: bool = False
    seed: int = 0

    @property
    def varies(self) -> bool:
        """True if the water velocity is anything but a constant uniform current."""
        c = self.current
        return self.waves is not None or (
            c is not None
            and (
                c.speed_process is not None
                or c.direction_process is not None
                or c.profile != "uniform"
                or any(any(row) for row in c.gradient_per_s)
            )
        )

    @property
    def uniform_current_ned_m_s(self) -> tuple[float, float, float] | None:
        """The NED velocity [m/s] of an ocean that is a constant uniform current and
        nothing else (no waves, seafloor or free surface); None for any other ocean. A
        fleet steps such an ocean as its per-vehicle constant current (the same water)."""
        c = self.current
        if c is None or self.varies or self.seafloor is not None or self.free_surface:
            return None
        return (c.speed_m_s * math.cos(c.direction_rad), c.speed_m_s * math.sin(c.direction_rad),
                0.0)  # fmt: skip


# ---------------------------------------------------------------------------------------
# waves


def wave_spectrum(omega_rad_s, hs_m: float, tp_s: float, gamma: float = 3.3):
    """JONSWAP spectral density S(omega) [m^2 s / rad] (gamma = 1: Pierson-Moskowitz).

    DNV-RP-C205 (2010) §3.5.5: ``S_PM = 5/16 Hs^2 wp^4 w^-5 exp(-5/4 (w/wp)^-4)``,
    ``S_J = A_gamma S_PM gamma^exp(-(w - wp)^2 / (2 sigma^2 wp^2))``, ``A_gamma =
    1 - 0.287 ln(gamma)``, sigma = 0.07 (w <= wp) or 0.09.
    """
    w = np.asarray(omega_rad_s, dtype=float)
    wp = 2 * math.pi / tp_s
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        s_pm = 5.0 / 16.0 * hs_m**2 * wp**4 * w**-5.0 * np.exp(-1.25 * (w / wp) ** -4.0)
    s_pm = np.where(w > 0, s_pm, 0.0)
    sigma = np.where(w <= wp, 0.07, 0.09)
    peak = gamma ** np.exp(-((w - wp) ** 2) / (2 * sigma**2 * wp**2))
    return (1 - 0.287 * math.log(gamma)) * s_pm * peak


def wavenumber(omega_rad_s, gravity_m_s2: float, water_depth_m: float | None = None):
    """Wavenumber k [rad/m] of linear waves of angular frequency ``omega_rad_s``: the root of
    ``omega^2 = g k tanh(k h)`` (h = ``water_depth_m``; deep water ``k = omega^2 / g`` when
    None), by Newton's method from above the root (where it converges monotonically)."""
    omega = np.asarray(omega_rad_s, dtype=float)
    k = omega**2 / gravity_m_s2
    if water_depth_m is None:
        return k
    h = float(water_depth_m)
    k = np.maximum(k, omega / math.sqrt(gravity_m_s2 * h))  # >= the root
    for _ in range(100):
        th = np.tanh(k * h)
        step = (gravity_m_s2 * k * th - omega**2) / (gravity_m_s2 * (th + k * h * (1 - th * th)))
        k = k - step
        if np.all(np.abs(step) <= 1e-15 * k):
            break
    return k


@dataclass(frozen=True)
class WaveField:
    """Discrete Airy components; arrays of length N.

    ``amplitude_m`` a_i, ``omega_rad_s`` w_i, ``wavenumber_rad_m`` k_i (the dispersion root
    of :func:`wavenumber`), ``direction_rad`` beta_i (towards, from north), ``phase_rad``
    phi_i; ``water_depth_m`` h (None: deep water). Phase at (n, e, t) is
    ``theta = k (n cos beta + e sin beta) - w t + phi``; elevation ``eta = sum a cos(theta)``.
    """

    amplitude_m: np.ndarray
    omega_rad_s: np.ndarray
    wavenumber_rad_m: np.ndarray
    direction_rad: np.ndarray
    phase_rad: np.ndarray
    water_depth_m: float | None = None

    @classmethod
    def from_config(
        cls, cfg: WavesConfig, gravity_m_s2: float, water_depth_m: float | None = None
    ) -> WaveField:
        """The components of ``cfg`` in water of depth ``water_depth_m`` (None: deep).

        Regular: one component, a = H / 2, w = 2 pi / T, phase 0 (a crest at the origin at
        t = 0). Spectrum: equal frequency bins over [0.5, 4] wp, one random direction and
        phase each; bin i's frequency is drawn uniformly inside its bin (so the record does
        not repeat with period 2 pi / dw), its amplitude is sqrt(2 S(w_i) dw); directions
        follow cos^(2s)(beta - beta_0) on (-pi/2, pi/2) by rejection sampling (a spectrum of
        ``components = 1`` is one random draw of it, not a regular wave).
        ``gravity_m_s2``: the model's g.
        """
        if cfg.kind == "regular":
            omega = np.array([2 * math.pi / cfg.period_s])
            k = wavenumber(omega, gravity_m_s2, water_depth_m)
            return cls(np.array([cfg.height_m / 2]), omega, k, np.array([cfg.direction_rad]),
                       np.zeros(1), water_depth_m)  # fmt: skip
        rng = np.random.default_rng(cfg.seed)
        n = cfg.components
        wp = 2 * math.pi / cfg.tp_s
        edges = np.linspace(0.5 * wp, 4.0 * wp, n + 1)
        dw = edges[1] - edges[0]
        omega = edges[:-1] + rng.uniform(0.0, 1.0, n) * dw
        amplitude = np.sqrt(2 * wave_spectrum(omega, cfg.hs_m, cfg.tp_s, cfg.peak_gamma) * dw)
        phase = rng.uniform(0.0, 2 * math.pi, n)
        spread = np.zeros(n)
        if cfg.spreading > 0:
            for i in range(n):
                while True:
                    x = rng.uniform(-math.pi / 2, math.pi / 2)
                    if rng.uniform() <= math.cos(x) ** (2 * cfg.spreading):
                        spread[i] = x
                        break
        k = wavenumber(omega, gravity_m_s2, water_depth_m)
        return cls(amplitude, omega, k, cfg.direction_rad + spread, phase, water_depth_m)

    @property
    def bed_factor(self) -> np.ndarray:
        """E = e^{-2 k h} of each component (0 in deep water)."""
        if self.water_depth_m is None:
            return np.zeros_like(self.wavenumber_rad_m)
        return np.exp(-2.0 * self.wavenumber_rad_m * self.water_depth_m)

    def packed(self) -> np.ndarray:
        """(N, 6) rows (a, w, k, cos beta, sin beta, phi): what the rerun sink draws."""
        return np.ascontiguousarray(
            np.column_stack(
                [
                    self.amplitude_m,
                    self.omega_rad_s,
                    self.wavenumber_rad_m,
                    np.cos(self.direction_rad),
                    np.sin(self.direction_rad),
                    self.phase_rad,
                ]
            )
        )

    def _phase(self, north_m, east_m, t_s):
        n = np.asarray(north_m, dtype=float)[..., None]
        e = np.asarray(east_m, dtype=float)[..., None]
        k = self.wavenumber_rad_m
        return k * (n * np.cos(self.direction_rad) + e * np.sin(self.direction_rad)) - (
            self.omega_rad_s * t_s - self.phase_rad
        )

    def elevation_m(self, north_m, east_m, t_s: float):
        """Surface elevation eta (up positive) [m]."""
        return np.sum(self.amplitude_m * np.cos(self._phase(north_m, east_m, t_s)), axis=-1)

    def depth_profiles(self, depth_m):
        """Horizontal and vertical depth factors C, S of each component at ``depth_m``
        (…, N) [m/s]::

            C = w a cosh k(h - d) / sinh kh = w a (e^{-kd} + E e^{kd}) / (1 - E)
            S = w a sinh k(h - d) / sinh kh = w a (e^{-kd} - E e^{kd}) / (1 - E)

        (E = e^{-2kh}; deep water C = S = w a e^{-kd}), d clipped to [0, h]: above the mean
        surface the velocity is that at it, and S = 0 at the bed."""
        d = np.maximum(np.asarray(depth_m, dtype=float), 0.0)[..., None]
        k = self.wavenumber_rad_m
        speed = self.omega_rad_s * self.amplitude_m
        if self.water_depth_m is None:
            decay = speed * np.exp(-k * d)
            return decay, decay
        d = np.minimum(d, self.water_depth_m)
        down = np.exp(-k * d)
        up = np.exp(-k * (2.0 * self.water_depth_m - d))  # E e^{kd}
        scale = speed / (1.0 - self.bed_factor)
        return scale * (down + up), scale * (down - up)

    def kinematics(self, position_ned_m, t_s: float):
        """Orbital velocity, its local time derivative and its gradient at NED points.

        Returns
        -------
        velocity : (…, 3)
            ``sum [C cos(theta) cos beta, C cos(theta) sin beta, -S sin(theta)]`` [m/s]
            (NED: the vertical component is down; C, S of :meth:`depth_profiles`).
        local : (…, 3)
            d/dt at a fixed point [m/s^2].
        jacobian : (…, 3, 3)
            d(velocity_i) / d(n, e, d)_j [1/s] (at the clipped depth; dC/dd = -k S,
            dS/dd = -k C): symmetric and traceless, as the flow is irrotational and
            incompressible.
        """
        p = np.asarray(position_ned_m, dtype=float)
        theta = self._phase(p[..., 0], p[..., 1], t_s)
        horizontal, vertical = self.depth_profiles(p[..., 2])
        w, k = self.omega_rad_s, self.wavenumber_rad_m
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        cb, sb = np.cos(self.direction_rad), np.sin(self.direction_rad)
        hc, hs = horizontal * cos_t, horizontal * sin_t
        velocity = np.stack([np.sum(hc * cb, -1), np.sum(hc * sb, -1),
                             np.sum(-vertical * sin_t, -1)], -1)  # fmt: skip
        local = np.stack([np.sum(w * hs * cb, -1), np.sum(w * hs * sb, -1),
                          np.sum(w * vertical * cos_t, -1)], -1)  # fmt: skip
        kh, kv = k * hs, k * vertical * cos_t
        a1, a2, a3 = np.sum(kh * cb * cb, -1), np.sum(kh * cb * sb, -1), np.sum(kh * sb * sb, -1)
        b1, b2 = np.sum(kv * cb, -1), np.sum(kv * sb, -1)
        jacobian = np.stack([np.stack([-a1, -a2, -b1], -1), np.stack([-a2, -a3, -b2], -1),
                             np.stack([-b1, -b2, a1 + a3], -1)], -2)  # fmt: skip
        return velocity, local, jacobian


# ---------------------------------------------------------------------------------------
# seafloor


@dataclass(frozen=True)
class Seafloor:
    """Bottom depth as a function of (north, east): flat or a regular grid (bilinear).

    Attributes
    ----------
    north_m, east_m : numpy.ndarray
        Grid axes, evenly spaced and increasing [m] (a single 0 each for a flat floor).
    depth_m : numpy.ndarray, shape (len(north_m), len(east_m))
        Bottom depth, positive down [m]; held constant beyond the grid's edges.
    contact : bool
    """

    north_m: np.ndarray
    east_m: np.ndarray
    depth_m: np.ndarray
    contact: bool = True

    @classmethod
    def from_config(cls, cfg: SeafloorConfig) -> Seafloor:
        if cfg.grid is None:
            if not (math.isfinite(cfg.depth_m) and cfg.depth_m > 0):
                raise ConfigError(f"seafloor depth_m = {cfg.depth_m!r}: expected > 0 m")
            return cls(np.zeros(1), np.zeros(1), np.full((1, 1), float(cfg.depth_m)), cfg.contact)
        north, east, depth = load_bathymetry(cfg.grid)
        return cls(north, east, depth, cfg.contact)

    @property
    def flat(self) -> bool:
        return self.depth_m.size == 1

    @property
    def wave_depth_m(self) -> float:
        """The water depth the waves see [m]: the flat floor's, or a grid's mean."""
        return float(np.mean(self.depth_m))

    def depth_at(self, north_m, east_m):
        """Bottom depth under (north, east) [m] (arrays broadcast)."""
        n = np.asarray(north_m, dtype=float)
        e = np.asarray(east_m, dtype=float)
        if self.flat:
            return np.broadcast_to(self.depth_m[0, 0], np.broadcast(n, e).shape).astype(float)
        gi = _grid_index(self.north_m, n)
        gj = _grid_index(self.east_m, e)
        i, fi = gi
        j, fj = gj
        z = self.depth_m
        return (
            z[i, j] * (1 - fi) * (1 - fj)
            + z[i + 1, j] * fi * (1 - fj)
            + z[i, j + 1] * (1 - fi) * fj
            + z[i + 1, j + 1] * fi * fj
        )


def _grid_index(axis: np.ndarray, x):
    step = axis[1] - axis[0]
    u = np.clip((x - axis[0]) / step, 0.0, len(axis) - 1.0)
    i = np.minimum(np.floor(u).astype(int), len(axis) - 2)
    return i, u - i


def load_bathymetry(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a bathymetry grid: ``np.savez(path, north_m=..., east_m=..., depth_m=...)``.

    ``north_m`` (length R >= 2) and ``east_m`` (length C >= 2) evenly spaced and increasing
    [m]; ``depth_m`` shape (R, C), finite, > 0 (positive down) [m].

    Raises
    ------
    ConfigError
        Missing file or array, wrong shape, uneven axes, non-positive depth.
    """
    path = Path(path)
    where = f"seafloor grid {path}"
    if not path.is_file():
        raise ConfigError(f"{where}: file not found (expected a .npz made with numpy.savez)")
    try:
        with np.load(path) as data:
            arrays = {k: np.asarray(data[k], dtype=float) for k in ("north_m", "east_m", "depth_m")}
    except KeyError as exc:
        raise ConfigError(
            f"{where}: missing array {exc}; expected north_m, east_m, depth_m"
        ) from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{where}: not a numpy .npz file ({exc})") from exc
    north, east, depth = arrays["north_m"], arrays["east_m"], arrays["depth_m"]
    for name, axis in (("north_m", north), ("east_m", east)):
        steps = np.diff(axis)
        if axis.ndim != 1 or axis.size < 2 or not np.all(steps > 0) or (
            not np.allclose(steps, steps[0], rtol=1e-9, atol=0)
        ):  # fmt: skip
            raise ConfigError(
                f"{where}: {name}: expected a 1-D axis of >= 2 evenly spaced increasing values"
            )
    if depth.shape != (north.size, east.size):
        raise ConfigError(
            f"{where}: depth_m has shape {depth.shape}, expected (len(north_m), len(east_m)) = "
            f"({north.size}, {east.size})"
        )
    if not (np.all(np.isfinite(depth)) and np.all(depth > 0)):
        raise ConfigError(f"{where}: depth_m: expected finite depths > 0 m (positive down)")
    return north, east, depth


def altitude_m(seafloor: Seafloor, position_ned_m):
    """Height of a point above the bottom, as a DVL reads it [m].

    Parameters
    ----------
    seafloor : Seafloor
    position_ned_m : array_like, (..., 3)
        Sensor position NED [m] (e.g. a site's ``xpos``).

    Returns
    -------
    float or numpy.ndarray
        Bottom depth under the point minus the point's depth (negative: below the bottom).
    """
    p = np.asarray(position_ned_m, dtype=float)
    out = seafloor.depth_at(p[..., 0], p[..., 1]) - p[..., 2]
    return float(out) if np.ndim(out) == 0 else out


# ---------------------------------------------------------------------------------------
# runtime state


def _no_step() -> None:
    """:meth:`Ocean.advance` of a constant current (or none)."""


@dataclass
class Ocean:
    """The ocean of one vehicle (or one fleet member) as it advances with simulated time.

    The Gauss-Markov state lives in :attr:`base` (NED current [m/s], its horizontal part at
    profile factor 1, its vertical part :attr:`vertical_m_s` constant), which the compiled
    callback reads in place; :meth:`reset` restarts it from the seed, :meth:`advance` moves
    it on by ``dt``.

    Attributes
    ----------
    config : OceanConfig
    gravity_m_s2 : float
        The model's g [m/s^2] (wave dispersion).
    hull : HullShape, optional
        The hull's shape (needed by the free surface).
    displaced_mass_kg : float
        rho V = B / g of the whole hull [kg] (Froude-Krylov).
    radiation : RadiationDamping, optional
        Wave radiation damping near the surface (with the free surface).
    """

    config: OceanConfig
    gravity_m_s2: float
    hull: HullShape | None = None
    displaced_mass_kg: float = 0.0
    radiation: RadiationDamping | None = None
    waves: WaveField | None = None
    seafloor: Seafloor | None = None
    base: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vertical_m_s: float = 0.0

    def __post_init__(self):
        cfg = self.config
        if not (math.isfinite(self.gravity_m_s2) and self.gravity_m_s2 > 0):
            raise ConfigError(f"ocean: gravity_m_s2 = {self.gravity_m_s2!r}: expected > 0")
        if cfg.free_surface and self.hull is None:
            raise ConfigError("ocean.free_surface: needs the hull's shape (Ocean(hull=...))")
        if cfg.seafloor is not None and self.seafloor is None:
            self.seafloor = Seafloor.from_config(cfg.seafloor)
        if cfg.waves is not None and self.waves is None:
            depth = None if self.seafloor is None else self.seafloor.wave_depth_m
            self.waves = WaveField.from_config(cfg.waves, self.gravity_m_s2, depth)
        self.reset()

    def reset(self) -> None:
        """Back to t = 0: Gauss-Markov at the means, its noise stream re-seeded."""
        c = self.config.current
        self._rng = np.random.default_rng(self.config.seed)
        self.speed_m_s = 0.0 if c is None else c.speed_m_s
        self.direction_rad = 0.0 if c is None else c.direction_rad
        if c is not None and c.speed_process is not None:
            self.speed_m_s = c.speed_process.mean
        if c is not None and c.direction_process is not None:
            self.direction_rad = c.direction_process.mean
        self._normals: list[float] = []  # the stream's next draws, last first
        self._steps: dict[float, Callable[[], None]] = {}  # by dt: _stepper's
        self._write_base()

    def advance(self, dt_s: float) -> None:
        """Advance the Gauss-Markov processes by ``dt_s`` [s] (speed first, then direction,
        one normal draw each from the ocean's stream)."""
        step = self._steps.get(dt_s)
        if step is None:
            step = self._steps[dt_s] = self._stepper(dt_s)
        step()

    def _stepper(self, dt_s: float) -> Callable[[], None]:
        """:meth:`advance` by ``dt_s`` as one function of locals (it runs every control
        period): :meth:`GaussMarkov.next` inlined, the same operations in the same order."""
        c = self.config.current
        if c is None or (c.speed_process is None and c.direction_process is None):
            return _no_step  # a constant current: nothing moves
        processes = [(g.mean, *g.factors(dt_s), g.low, g.high) if g is not None else None
                     for g in (c.speed_process, c.direction_process)]  # fmt: skip
        speed, direction = processes
        base, normal, cos, sin = self.base, self._normal, math.cos, math.sin

        def step() -> None:
            s, d = self.speed_m_s, self.direction_rad
            if speed is not None:
                mean, phi, scale, low, high = speed
                s = mean + phi * (s - mean) + scale * normal()
                s = high if s > high else (low if s < low else s)
                self.speed_m_s = s
            if direction is not None:
                mean, phi, scale, low, high = direction
                d = mean + phi * (d - mean) + scale * normal()
                d = high if d > high else (low if d < low else d)
                self.direction_rad = d
            base[0] = s * cos(d)
            base[1] = s * sin(d)

        return step

    def _normal(self) -> float:
        """The stream's next standard normal (drawn 256 at a time: the same numbers)."""
        if not self._normals:
            self._normals = self._rng.standard_normal(256).tolist()[::-1]
        return self._normals.pop()

    def _write_base(self, vertical: bool = True) -> None:
        self.base[0] = self.speed_m_s * math.cos(self.direction_rad)
        self.base[1] = self.speed_m_s * math.sin(self.direction_rad)
        if vertical:  # constant: written at reset
            self.base[2] = self.vertical_m_s

    # -- the water at a point ----------------------------------------------------------
    def water(self, position_ned_m, t_s: float):
        """Water velocity and the water's material acceleration at a point.

        Parameters
        ----------
        position_ned_m : (3,)
            The point (the hull's centre), NED [m].
        t_s : float

        Returns
        -------
        velocity : (3,)
            c(p, t), NED [m/s].
        acceleration : (3,)
            ``Dc/Dt = dc/dt + J c`` with ``J = dc/dp`` (the profile's slope and the
            gradient of the current, the waves' orbital gradient), NED [m/s^2].
        """
        p = np.asarray(position_ned_m, dtype=float)
        velocity = np.array([0.0, 0.0, self.base[2]])
        local = np.zeros(3)
        jacobian = np.zeros((3, 3))
        c = self.config.current
        if c is not None:
            f, df = (float(x) for x in c.profile_factor(p[2]))
            g = c.gradient_per_s
            velocity[:2] = self._current_horizontal(f, float(p[0]), float(p[1]))
            jacobian[0] = [g[0][0], g[0][1], self.base[0] * df]
            jacobian[1] = [g[1][0], g[1][1], self.base[1] * df]
        if self.waves is not None:
            orbital, wave_local, wave_jacobian = self.waves.kinematics(p, t_s)
            velocity += orbital
            local += wave_local
            jacobian += wave_jacobian
        return velocity, local + jacobian @ velocity

    def _current_horizontal(self, factor: float, north_m: float, east_m: float) -> tuple:
        """The current's (north, east) velocity at a point whose depth gives the profile
        ``factor`` [m/s]: the base scaled, plus the horizontal gradient."""
        g = self.config.current.gradient_per_s
        base_n, base_e, _ = self.base.tolist()
        return (base_n * factor + (g[0][0] * north_m + g[0][1] * east_m),
                base_e * factor + (g[1][0] * north_m + g[1][1] * east_m))  # fmt: skip

    def water_velocity(self, position_ned_m, t_s: float) -> list[float]:
        """c(p, t), NED [m/s], as floats: the first value of :meth:`water` (the same
        numbers), without its rates and, in still water or a uniform current without waves,
        without arrays (it is recorded every control step)."""
        c = self.config.current
        if self.waves is not None or (c is not None and c.profile != "uniform"):
            return self.water(position_ned_m, t_s)[0].tolist()
        vertical = float(self.base[2])
        if c is None:
            return [0.0, 0.0, vertical]
        north, east = float(position_ned_m[0]), float(position_ned_m[1])
        return [*self._current_horizontal(1.0, north, east), vertical]

    def current_velocity(self, position_ned_m) -> list[float]:
        """The current alone (no wave orbital velocity) at a point now, NED [m/s], as
        floats: what a speed log filtered over the wave periods reads against, and what the
        built-in laws hold their speed through (``Simulator.state().nu_water``)."""
        vertical = float(self.base[2])
        c = self.config.current
        if c is None:
            return [0.0, 0.0, vertical]
        north, east, down = (float(x) for x in position_ned_m[:3])
        factor = 1.0 if c.profile == "uniform" else float(c.profile_factor(down)[0])
        return [*self._current_horizontal(factor, north, east), vertical]

    def elevation_m(self, north_m, east_m, t_s: float):
        """Free-surface elevation (up positive) [m]; 0 without waves."""
        if self.waves is None:
            return np.zeros(np.broadcast(np.asarray(north_m), np.asarray(east_m)).shape)
        return self.waves.elevation_m(north_m, east_m, t_s)

    def submerged(self, position_ned_m, down_b, t_s: float):
        """``(fraction, centroid_b)`` of the hull under the local surface: the submerged
        fraction of its shape and the offset of that part's centroid from the shape's
        centre, body [m] (1, 0 if the free surface is off). ``position_ned_m``: the centre
        of gravity; ``down_b``: NED down in body."""
        return self._surface(position_ned_m, down_b, t_s)[:2]

    def _surface(self, position_ned_m, down_b, t_s: float):
        """:meth:`submerged` and the radiation damping (heave [N s/m], pitch [N m s]) at
        the hull's depth (0, 0 without the free surface or a radiation model)."""
        if not self.config.free_surface:
            return 1.0, [0.0, 0.0, 0.0], (0.0, 0.0)
        p = position_ned_m
        eta = 0.0 if self.waves is None else float(self.elevation_m(p[0], p[1], t_s))
        depth = self.hull.centre_depth_m(float(p[2]), down_b) + eta
        fraction, centroid, t = submerged_ellipsoid(self.hull.semi_axes_m, down_b, depth)
        damping = (0.0, 0.0) if self.radiation is None else self.radiation.coefficients(depth, t)
        return fraction, centroid, damping

    def terms(self, rot_nb, position_ned_m, t_s: float):
        """The water velocity in body axes and the :class:`~auvsim.physics.hydrodynamics.
        OceanTerms` of a hull at this pose (``rot_nb``: FRD -> NED, 3 x 3) [SI]."""
        from auvsim.physics.hydrodynamics import OceanTerms

        rot = np.asarray(rot_nb, dtype=float).reshape(3, 3)
        velocity, accel = self.water(position_ned_m, t_s)
        fraction, centroid, damping = self._surface(position_ned_m, rot[2], t_s)
        accel_b = rot.T @ accel
        fk = self.displaced_mass_kg * fraction * accel_b
        terms = OceanTerms(
            tuple(accel_b.tolist()), tuple(fk.tolist()), float(fraction),
            tuple(float(x) for x in centroid), *damping,
        )  # fmt: skip
        return (rot.T @ velocity).tolist(), terms

    def altitude_m(self, position_ned_m):
        """:func:`altitude_m` of this ocean's seafloor (None if it has none)."""
        return None if self.seafloor is None else altitude_m(self.seafloor, position_ned_m)


def ocean_drawing(ocean: Ocean | None) -> dict | None:
    """What :class:`telemetry.rerun.sink.RerunSink` draws of an ocean (its ``ocean=``):
    the packed wave components and the seafloor grid (a flat floor as a 400 m square)."""
    if ocean is None:
        return None
    out = {}
    if ocean.waves is not None:
        out["waves"] = ocean.waves.packed()
    floor = ocean.seafloor
    if floor is not None:
        if floor.flat:
            axis = np.array([-200.0, 200.0])
            out["seafloor"] = (axis, axis, np.full((2, 2), float(floor.depth_m[0, 0])))
        else:
            out["seafloor"] = (floor.north_m, floor.east_m, floor.depth_m)
    return out
