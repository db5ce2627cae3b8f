"""The [ocean] tables of a scenario file -> :class:`auvsim.physics.ocean.OceanConfig`.

The keys and their meaning are listed in :mod:`auvsim.scenarios.scenario`'s docstring
(``[ocean]``, ``[ocean.current]`` with its Gauss-Markov ``speed`` and ``direction``,
``[ocean.waves]``, ``[ocean.seafloor]``). ``[ocean.waves]`` is a spectrum by default
(``kind = "spectrum"``: ``hs_m``, ``tp_s``, ``spectrum``, ``gamma``, ``spreading``,
``components``, ``seed``) or one Airy wave (``kind = "regular"``: ``height_m`` crest to
trough [m], ``period_s`` [s]); both take ``direction_deg`` (towards, clockwise from north).
Every error is an :class:`auvsim.errors.ConfigError` naming the file, the table and the key.
"""

from __future__ import annotations

import math
from pathlib import Path as FilePath

from auvsim.errors import ConfigError
from auvsim.physics.ocean import (
    PROFILES,
    SPECTRA,
    WAVE_KINDS,
    CurrentConfig,
    GaussMarkov,
    OceanConfig,
    SeafloorConfig,
    WavesConfig,
)
from auvsim.scenarios.tomlconfig import Section


def _gauss_markov(s: Section, key: str, mean: float, degrees: bool) -> GaussMarkov | None:
    table = s.table.get(key)
    if table is None:
        return None
    unit = "_deg" if degrees else ""
    g = Section(s.source, f"{s.name}.{key}", table,
                (f"sigma{unit}", "correlation_time_s", f"min{unit}", f"max{unit}"))  # fmt: skip
    scale = math.pi / 180 if degrees else 1.0
    sigma = g.number(f"sigma{unit}", 0.0)
    if sigma < 0:
        raise ConfigError(f"{g.where('sigma' + unit)} = {sigma!r}: expected >= 0")
    low_key, high_key = f"min{unit}", f"max{unit}"
    low = g.number(low_key, 0.0) if low_key in g.table else (-math.inf if degrees else 0.0)
    high = g.number(high_key, 0.0) if high_key in g.table else math.inf
    mean_user = mean / scale
    if not low <= mean_user <= high:
        raise ConfigError(
            f"{g.where('min' + unit)}, max{unit} = [{low}, {high}]: expected min <= the mean "
            f"({mean_user:g}, the [{s.name}] value) <= max"
        )
    return GaussMarkov(mean, sigma * scale, g.positive("correlation_time_s", 60.0, " s"),
                       low * scale, high * scale)  # fmt: skip


def _current(source: str, table) -> CurrentConfig:
    keys = ("speed_m_s", "direction_deg", "profile", "exponent", "reference_depth_m", "depth_m",
            "factor", "gradient_per_s", "speed", "direction")  # fmt: skip
    s = Section(source, "ocean.current", table, keys)
    speed = s.number("speed_m_s", 0.0)
    if speed < 0:
        raise ConfigError(f"{s.where('speed_m_s')} = {speed!r}: expected >= 0 m/s")
    direction = math.radians(s.number("direction_deg", 0.0))
    profile = s.choice("profile", "uniform", PROFILES)
    for key, kind in (("exponent", "power"), ("reference_depth_m", "power"),
                      ("depth_m", "table"), ("factor", "table")):  # fmt: skip
        if key in s.table and profile != kind:
            raise ConfigError(f"{s.where(key)}: only for profile '{kind}' (this one: '{profile}')")
    depths = factors = ()
    if profile == "table":
        for key in ("depth_m", "factor"):
            if key not in s.table:
                raise ConfigError(f"{s.where(key)}: required for profile 'table'")
        n = len(s.table["depth_m"]) if isinstance(s.table["depth_m"], list) else -1
        depths = s.vector("depth_m", None, max(n, 2), " [m], strictly increasing")
        factors = s.vector("factor", None, len(depths), " (one per depth_m)")
        if any(b <= a for a, b in zip(depths, depths[1:])):
            raise ConfigError(
                f"{s.where('depth_m')} = {list(depths)}: expected strictly increasing"
            )
    gradient = s.table.get("gradient_per_s", [[0.0, 0.0], [0.0, 0.0]])
    if (
        not isinstance(gradient, list)
        or len(gradient) != 2
        or any(not isinstance(row, list) or len(row) != 2 for row in gradient)
        or any(isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
               for row in gradient for v in row)
    ):  # fmt: skip
        raise ConfigError(
            f"{s.where('gradient_per_s')} = {gradient!r}: expected [[dcn/dn, dcn/de], "
            "[dce/dn, dce/de]], finite numbers [1/s]"
        )
    return CurrentConfig(
        speed_m_s=speed,
        direction_rad=direction,
        speed_process=_gauss_markov(s, "speed", speed, degrees=False),
        direction_process=_gauss_markov(s, "direction", direction, degrees=True),
        profile=profile,
        exponent=s.positive("exponent", 1.0 / 7.0),
        reference_depth_m=s.positive("reference_depth_m", 100.0, " m"),
        table_depth_m=depths,
        table_factor=factors,
        gradient_per_s=tuple(tuple(float(v) for v in row) for row in gradient),
    )


#: [ocean.waves] keys of each kind (besides ``kind`` and ``direction_deg``).
WAVE_KEYS = {
    "spectrum": ("hs_m", "tp_s", "spectrum", "gamma", "spreading", "components", "seed"),
    "regular": ("height_m", "period_s"),
}


def _waves(source: str, table) -> WavesConfig:
    every = ("kind", "direction_deg", *WAVE_KEYS["spectrum"], *WAVE_KEYS["regular"])
    s = Section(source, "ocean.waves", table, every)
    kind = s.choice("kind", "spectrum", WAVE_KINDS)
    for other, keys in WAVE_KEYS.items():
        for key in keys:
            if other != kind and key in s.table:
                raise ConfigError(f"{s.where(key)}: only for kind '{other}' (this one: '{kind}')")
    direction = math.radians(s.number("direction_deg", 0.0))
    if kind == "regular":
        height = s.number("height_m", 1.0)
        if height < 0:
            raise ConfigError(f"{s.where('height_m')} = {height!r}: expected >= 0 m")
        period = s.positive("period_s", 8.0, " s")
        return WavesConfig(kind="regular", height_m=height, period_s=period,
                           direction_rad=direction)  # fmt: skip
    hs = s.number("hs_m", 1.0)
    if hs < 0:
        raise ConfigError(f"{s.where('hs_m')} = {hs!r}: expected >= 0 m")
    gamma = s.number("gamma", 3.3)
    if gamma < 1:
        raise ConfigError(f"{s.where('gamma')} = {gamma!r}: expected >= 1 (1: Pierson-Moskowitz)")
    spreading = s.number("spreading", 0.0)
    if spreading < 0:
        raise ConfigError(f"{s.where('spreading')} = {spreading!r}: expected >= 0")
    return WavesConfig(
        hs_m=hs,
        tp_s=s.positive("tp_s", 8.0, " s"),
        gamma=gamma,
        spectrum=s.choice("spectrum", "jonswap", SPECTRA),
        direction_rad=direction,
        spreading=spreading,
        components=s.integer("components", 50, 1),
        seed=s.integer("seed", 0, 0),
    )


def _seafloor(source: str, table) -> SeafloorConfig:
    s = Section(source, "ocean.seafloor", table, ("depth_m", "grid", "contact"))
    grid = s.table.get("grid")
    if grid is not None:
        if "depth_m" in s.table:
            raise ConfigError(f"{s.where('grid')}: give depth_m (flat) or grid, not both")
        if not isinstance(grid, str):
            raise ConfigError(f"{s.where('grid')} = {grid!r}: expected a .npz file name")
        grid = FilePath(grid)
        if not grid.is_absolute() and source not in ("<string>", "<dict>"):
            grid = FilePath(source).parent / grid
    return SeafloorConfig(
        depth_m=s.positive("depth_m", 50.0, " m"), grid=grid,
        contact=s.boolean("contact", True),
    )  # fmt: skip


def parse_ocean(source: str, table) -> OceanConfig:
    """[ocean] and its sub-tables (see the module docstring) -> :class:`OceanConfig`."""
    s = Section(source, "ocean", table, ("seed", "free_surface", "current", "waves", "seafloor"))
    parts = {
        "current": _current(source, s.table["current"]) if "current" in s.table else None,
        "waves": _waves(source, s.table["waves"]) if "waves" in s.table else None,
        "seafloor": _seafloor(source, s.table["seafloor"]) if "seafloor" in s.table else None,
    }
    ocean = OceanConfig(**parts, free_surface=s.boolean("free_surface", False),
                        seed=s.integer("seed", 0, 0))  # fmt: skip
    if ocean.seafloor is not None and ocean.seafloor.grid is not None:
        from auvsim.physics.ocean import Seafloor

        Seafloor.from_config(ocean.seafloor)  # a bad grid file fails at load time
    return ocean
