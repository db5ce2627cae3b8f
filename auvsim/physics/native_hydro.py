"""The compiled hydrodynamics callback (``auvsim/physics/native/hydro.c``), built on first use.

The C file is package data (read through :mod:`importlib.resources`, so an installed wheel
has it too). It is compiled with the system C compiler against the headers that the mujoco
wheel ships, into a per-user cache directory keyed by a hash of the source and the mujoco
version (``$AUVSIM_CACHE_DIR``, default ``~/.cache/auvsim``; never the package's own
folder, which may be a read-only site-packages), and loaded with ctypes. MuJoCo accepts the
ctypes function as ``mjcb_passive``, so a step never enters Python.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import shutil
import subprocess
import tempfile
from functools import cache
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from auvsim.errors import AuvsimError
from auvsim.physics.vehicle import VehicleParams

#: The C source, package data of ``auvsim.physics`` (compiled by :func:`load_library`).
SOURCE = resources.files("auvsim.physics") / "native" / "hydro.c"

#: The coefficient order of the C enum in hydro.c.
COEFFICIENT_ORDER = (
    "C_Xuu", "C_Xvv", "C_Xww", "C_Xrr", "C_Xqq", "C_Xdrdr", "C_Xdsds",
    "C_Yv", "C_Yr", "C_Yvv", "C_Yrr", "C_Ydr",
    "C_Zw", "C_Zq", "C_Zww", "C_Zqq", "C_Zds",
    "C_Kp", "C_Kpp",
    "C_Mw", "C_Mq", "C_Mww", "C_Mqq", "C_Mds",
    "C_Nv", "C_Nr", "C_Nvv", "C_Nrr", "C_Ndr",
)  # fmt: skip

_D6 = ctypes.c_double * 6
_D3 = ctypes.c_double * 3


_PD = ctypes.POINTER(ctypes.c_double)


class OceanStruct(ctypes.Structure):
    """The C ``Ocean`` of hydro.c (same fields, same order)."""

    _fields_ = [
        ("base", _PD),
        ("profile", ctypes.c_int),
        ("ntable", ctypes.c_int),
        ("exponent", ctypes.c_double),
        ("reference_depth", ctypes.c_double),
        ("table", _PD),
        ("gradient", ctypes.c_double * 4),
        ("nwaves", ctypes.c_int),
        ("free_surface", ctypes.c_int),
        ("nblocks", ctypes.c_int),
        ("waves", _PD),
        ("anchor", _PD),
        ("cell", ctypes.c_double * 3),
        ("water_depth", ctypes.c_double),
        ("semi", ctypes.c_double * 3),
        ("centre", ctypes.c_double * 3),
        ("displaced_mass", ctypes.c_double),
        ("radiation", ctypes.c_double * 4),
    ]


def fill_ocean_struct(struct: OceanStruct, ocean) -> list:
    """Fill ``struct`` from an :class:`auvsim.physics.ocean.Ocean`; returns the arrays the
    C side borrows (keep them referenced as long as the struct is in use). The base current
    is the ocean's own ``base`` array, read in place (its Gauss-Markov updates)."""
    from auvsim.physics.ocean import PROFILES

    keep = [ocean.base]
    struct.base = ocean.base.ctypes.data_as(_PD)
    c = ocean.config.current
    if c is not None:
        struct.profile = PROFILES.index(c.profile)
        struct.exponent = c.exponent
        struct.reference_depth = c.reference_depth_m
        table = np.ascontiguousarray([*c.table_depth_m, *c.table_factor], dtype=float)
        keep.append(table)
        struct.ntable = len(c.table_depth_m)
        struct.table = table.ctypes.data_as(_PD) if table.size else None
        struct.gradient[:] = [x for row in c.gradient_per_s for x in row]
    if ocean.waves is not None:
        waves, anchor = wave_arrays(ocean.waves)
        keep += [waves, anchor]
        struct.nwaves = ocean.waves.omega_rad_s.size
        struct.nblocks = waves.shape[1] // 4
        struct.waves = waves.ctypes.data_as(_PD)
        struct.anchor = anchor.ctypes.data_as(_PD)
        struct.cell[:] = wave_lattice(ocean.waves)
        struct.water_depth = ocean.waves.water_depth_m or 0.0
    struct.free_surface = int(ocean.config.free_surface)
    if ocean.hull is not None:
        struct.semi[:] = list(ocean.hull.semi_axes_m)
        struct.centre[:] = list(ocean.hull.centre_m)
    struct.displaced_mass = ocean.displaced_mass_kg
    r = ocean.radiation
    if r is not None:
        struct.radiation[:] = [r.heave_n_s_m, r.pitch_n_m_s, r.heave_wavenumber_rad_m,
                               r.pitch_wavenumber_rad_m]  # fmt: skip
    return keep


#: Bounds of the remainders the C wave kernel sums as Taylor series: the phase [rad] (0.3
#: from the position, 0.2 from the time) and k times the depth.
PHASE_REMAINDER, DEPTH_REMAINDER = 0.5, 0.1


def wave_lattice(waves) -> tuple[float, float, float]:
    """Spacing (horizontal [m], depth [m], time [s]) of the lattice where hydro.c evaluates
    the waves' phases and depth factors exactly: a call's remainder from the nearest point
    is then below :data:`PHASE_REMAINDER` in phase (|k (dn cos b + de sin b)| <=
    k dx / sqrt(2) <= 0.3, w dt / 2 <= 0.2) and :data:`DEPTH_REMAINDER` in k dd."""
    k_max = float(np.max(waves.wavenumber_rad_m))
    w_max = float(np.max(waves.omega_rad_s))
    return (0.3 * math.sqrt(2.0) / k_max, 2 * DEPTH_REMAINDER / k_max, 2 * 0.2 / w_max)


def wave_arrays(waves) -> tuple[np.ndarray, np.ndarray]:
    """The C kernel's wave table (fields A, W, K, KC, KS, PH, E, VN, VE, VD, AN, AE, AD,
    J1..J5 of hydro.c, one row each, the components padded with zeros to a multiple of 4)
    and its anchor buffer."""
    n = waves.omega_rad_s.size
    width = 4 * ((n + 3) // 4)
    a, w, k = waves.amplitude_m, waves.omega_rad_s, waves.wavenumber_rad_m
    cb, sb, bed = np.cos(waves.direction_rad), np.sin(waves.direction_rad), waves.bed_factor
    speed = w * a / (1.0 - bed)
    table = np.zeros((18, width))
    table[:, :n] = [
        a, w, k, k * cb, k * sb, waves.phase_rad, bed,
        speed * cb, speed * sb, speed, w * speed * cb, w * speed * sb, w * speed,
        k * speed * cb * cb, k * speed * cb * sb, k * speed * sb * sb, k * speed * cb,
        k * speed * sb,
    ]  # fmt: skip
    return np.ascontiguousarray(table), np.zeros(4 * width + 8)


class NativeUnavailable(AuvsimError, RuntimeError):
    """No C compiler, or the build failed; the message says which."""


def cache_dir() -> Path:
    """Where the built library goes: ``$AUVSIM_CACHE_DIR``, default ``~/.cache/auvsim``."""
    return Path(os.environ.get("AUVSIM_CACHE_DIR", Path.home() / ".cache" / "auvsim"))


@cache
def load_library() -> ctypes.CDLL:
    """Compile (once per source/mujoco version) and load the native callback library."""
    source = SOURCE.read_bytes()
    key = hashlib.sha256(source + mujoco.__version__.encode()).hexdigest()[:16]
    target = cache_dir() / f"libauvsim_hydro_{key}.so"
    if not target.exists():
        compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
        if compiler is None:
            raise NativeUnavailable("no C compiler (cc/gcc) on PATH")
        include = Path(mujoco.__file__).resolve().parent / "include"
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            build_dir = tempfile.TemporaryDirectory(dir=target.parent)
        except OSError as exc:
            raise NativeUnavailable(
                f"cannot write the build cache {target.parent} ({exc}); set AUVSIM_CACHE_DIR "
                "to a writable folder"
            ) from exc
        with build_dir as build, resources.as_file(SOURCE) as source_path:
            partial = Path(build) / target.name
            command = [compiler, "-O2", "-shared", "-fPIC", f"-I{include}", str(source_path),
                       "-o", str(partial), "-lm"]  # fmt: skip
            try:
                result = subprocess.run(command, capture_output=True, text=True, check=False)
            except OSError as exc:
                raise NativeUnavailable(f"cannot run the C compiler {compiler!r}: {exc}") from exc
            if result.returncode != 0:
                raise NativeUnavailable(f"compiling {SOURCE.name} failed:\n{result.stderr}")
            partial.replace(target)  # atomic: concurrent builders never see half a file
    library = ctypes.CDLL(str(target))
    library.auvsim_solver_wrench.argtypes = [
        ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double),
        ctypes.c_double, ctypes.c_double, ctypes.c_double,
        ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double),
        ctypes.POINTER(ctypes.c_double),
    ]  # fmt: skip
    library.auvsim_configure.argtypes = [
        ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double),
        ctypes.POINTER(ctypes.c_double), ctypes.c_double, ctypes.c_double,
        ctypes.POINTER(ctypes.c_double), ctypes.c_void_p, ctypes.c_int, ctypes.c_int,
        ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_double),
    ]  # fmt: skip
    library.auvsim_external_slot.restype = _PD
    library.auvsim_set_ocean.argtypes = [ctypes.POINTER(OceanStruct)]
    library.auvsim_ocean_wrench.argtypes = [_PD, _PD, ctypes.c_double, _PD,
                                            ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                            _PD, _PD, _PD, _PD]  # fmt: skip
    return library


class NativeCallback:
    """The native ``mjcb_passive`` with its configuration for one simulator.

    The C side holds one configuration at a time (MuJoCo's callbacks are global too):
    :meth:`activate` loads this simulator's before it steps.
    """

    def __init__(self, params: VehicleParams, model: mujoco.MjModel, body: int,
                 qvel_adr: int, act_adr, current_ned_m_s, ocean=None):  # fmt: skip
        self.library = load_library()
        self._ocean = None
        if ocean is not None:
            self._ocean = OceanStruct()
            self._ocean_keep = fill_ocean_struct(self._ocean, ocean)
        self.function = self.library.auvsim_passive
        self._args = (
            (ctypes.c_double * len(COEFFICIENT_ORDER))(*(params[n] for n in COEFFICIENT_ORDER)),
            _D6(*params.rigid_mass_tuple),
            _D6(*params.total_mass_tuple),
            params.weight_n,
            params.buoyancy_n,
            _D3(*params.r_cb_m),
            ctypes.c_void_p(model._address),
            int(body),
            int(qvel_adr),
            (ctypes.c_int * 3)(*act_adr),
            _D3(*current_ned_m_s),
        )
        # The C side's wrench itself (one configuration is active at a time).
        self._external = _D6.from_address(
            ctypes.addressof(self.library.auvsim_external_slot().contents)
        )

    def activate(self, external_wrench) -> None:
        """Make this simulator's configuration (and disturbance wrench) the C side's."""
        self.library.auvsim_configure(*self._args)
        self.library.auvsim_set_ocean(None if self._ocean is None else ctypes.byref(self._ocean))
        self.set_external(external_wrench)

    def set_external(self, external_wrench) -> None:
        """The disturbance wrench (body FRD [N, N m]) of the active configuration."""
        self._external[:] = list(external_wrench)


def solver_wrench(nu, down_b, rudder, stern, thrust, current_b, external) -> list[float]:
    """The C ``auvsim_solver_wrench`` for the last activated configuration (for tests)."""
    out = _D6()
    load_library().auvsim_solver_wrench(
        _D6(*nu), _D3(*down_b), rudder, stern, thrust, _D3(*current_b), _D6(*external), out
    )
    return list(out)


def ocean_wrench(rot_nb, position, t_s, qvel, rudder, stern, thrust, external):
    """The C ocean terms and solver wrench of the last activated configuration (for tests):
    ``(current_b (3), terms (12: accel, fk, fraction, cb, heave and pitch damping),
    wrench (6))``; ``qvel`` is the
    free joint's (world linear, body angular)."""
    d = ctypes.c_double
    current_b, terms, out = _D3(), (d * 12)(), _D6()
    load_library().auvsim_ocean_wrench(
        (d * 9)(*np.ravel(rot_nb).tolist()),
        _D3(*position), t_s, _D6(*qvel), rudder, stern, thrust,
        _D6(*external), current_b, terms, out,
    )  # fmt: skip
    return list(current_b), list(terms), list(out)
