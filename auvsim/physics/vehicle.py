"""Load the MJCF vehicle model and the hydrodynamic coefficients it names.

The coefficients live only in the model's ``<custom><numeric>`` block; this module reads
them, validates them and returns a frozen :class:`VehicleParams`. Nothing else in the code
base retypes a coefficient.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from auvsim.errors import ModelError


def _model_dir() -> Path:
    """The shipped model folder, ``model/`` of the repository, as the package data of
    ``auvsim.model`` (``setup.py`` maps that package onto the folder; editable installs and
    wheels alike). MuJoCo reads files, so it must be a folder on disk, as a wheel installs
    it (not inside a zip archive)."""
    folder = resources.files("auvsim.model")
    if not isinstance(folder, Path) or not folder.is_dir():
        raise ModelError(
            f"auvsim.model: the model folder {folder} is not a directory on disk "
            "(expected auvsim installed from a wheel or a source tree, not zipped)"
        )
    return folder


#: The shipped model folder (``model/`` in the source tree, ``auvsim/model/`` installed).
MODEL_DIR = _model_dir()
DEFAULT_MODEL = MODEL_DIR / "infante.xml"

BODY_NAME = "infante"
JOINT_NAME = "root"
ACTUATORS = ("rudder", "stern_plane", "thrust")

#: Scalar coefficients every model must define, in ``<custom><numeric>``.
SCALAR_COEFFICIENTS = (
    "rho_kg_m3",
    "buoyancy_to_weight",
    # steering plane (paper eqs. 3, 5)
    "m_minus_Y_vdot_kg",
    "Iz_minus_N_rdot_kg_m2",
    "C_Yv", "C_Yr", "C_Yvv", "C_Yrr", "C_Ydr",
    "C_Nv", "C_Nr", "C_Nvv", "C_Nrr", "C_Ndr",
    # surge (paper eq. 1)
    "m_minus_X_udot_kg",
    "C_Xuu", "C_Xvv", "C_Xww", "C_Xrr", "C_Xqq", "C_Xdrdr", "C_Xdsds",
    # diving plane
    "m_minus_Z_wdot_kg",
    "Iy_minus_M_qdot_kg_m2",
    "C_Zw", "C_Zq", "C_Zww", "C_Zqq", "C_Zds",
    "C_Mw", "C_Mq", "C_Mww", "C_Mqq", "C_Mds",
    # roll
    "Ix_minus_K_pdot_kg_m2",
    "C_Kp", "C_Kpp",
)  # fmt: skip
#: Vector coefficients and their length.
VECTOR_COEFFICIENTS = {"r_cb_m": 3}

#: Total (rigid + added) inertia names, in DOF order surge, sway, heave, roll, pitch, yaw.
TOTAL_INERTIA = (
    "m_minus_X_udot_kg",
    "m_minus_Y_vdot_kg",
    "m_minus_Z_wdot_kg",
    "Ix_minus_K_pdot_kg_m2",
    "Iy_minus_M_qdot_kg_m2",
    "Iz_minus_N_rdot_kg_m2",
)


@dataclass(frozen=True)
class VehicleParams:
    """Everything the hydrodynamics needs, in SI units, body frame FRD.

    Attributes
    ----------
    mass_kg : float
        Rigid-body mass m [kg].
    inertia_kg_m2 : tuple of 3 float
        Principal rigid-body inertia (I_x, I_y, I_z) about the centre of gravity [kg m²].
    gravity_m_s2 : float
        Gravity magnitude g [m/s²], pointing +z in NED.
    coefficients : dict[str, float]
        The scalar coefficients named in :data:`SCALAR_COEFFICIENTS`.
    r_cb_m : tuple of 3 float
        Centre of buoyancy relative to the centre of gravity, body FRD [m].
    source : str
        File the parameters were read from.
    """

    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    gravity_m_s2: float
    coefficients: dict[str, float]
    r_cb_m: tuple[float, float, float]
    source: str = field(default="<memory>")

    def __getitem__(self, name: str) -> float:
        return self.coefficients[name]

    # Float tuples for the per-step hot path (numpy scalars are slow in scalar code).
    @cached_property
    def rigid_mass_tuple(self) -> tuple[float, ...]:
        """Diagonal of M_RB: (m, m, m, I_x, I_y, I_z)."""
        return (self.mass_kg,) * 3 + tuple(float(i) for i in self.inertia_kg_m2)

    @cached_property
    def total_mass_tuple(self) -> tuple[float, ...]:
        """Diagonal of M = M_RB + M_A, e.g. (m - X_udot, ..., I_z - N_rdot)."""
        return tuple(self.coefficients[n] for n in TOTAL_INERTIA)

    @cached_property
    def added_mass_tuple(self) -> tuple[float, ...]:
        """Diagonal of M_A = M - M_RB (non-negative for a physical hull)."""
        return tuple(t - r for t, r in zip(self.total_mass_tuple, self.rigid_mass_tuple))

    @property
    def rigid_mass_diag(self) -> np.ndarray:
        return np.array(self.rigid_mass_tuple)

    @property
    def total_mass_diag(self) -> np.ndarray:
        return np.array(self.total_mass_tuple)

    @property
    def added_mass_diag(self) -> np.ndarray:
        return np.array(self.added_mass_tuple)

    @cached_property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2

    @cached_property
    def buoyancy_n(self) -> float:
        return self.coefficients["buoyancy_to_weight"] * self.weight_n

    @property
    def water(self) -> dict[str, float]:
        """The model's water density and gravity, ``{"density_kg_m3": rho_kg_m3,
        "gravity_m_s2": g}``: what the depth sensor and the MAVLink pressure take."""
        return {"density_kg_m3": self.coefficients["rho_kg_m3"], "gravity_m_s2": self.gravity_m_s2}

    def with_coefficients(self, **changes: float) -> VehicleParams:
        """A copy with some coefficients replaced (for studies and tests)."""
        unknown = set(changes) - set(self.coefficients)
        if unknown:
            raise KeyError(f"unknown coefficient(s) {sorted(unknown)}")
        return VehicleParams(
            self.mass_kg,
            self.inertia_kg_m2,
            self.gravity_m_s2,
            {**self.coefficients, **changes},
            self.r_cb_m,
            self.source,
        )


@dataclass(frozen=True)
class Vehicle:
    """A compiled MuJoCo model and the parameters read from it."""

    model: mujoco.MjModel
    params: VehicleParams
    path: Path


def load_vehicle(path: str | Path = DEFAULT_MODEL) -> Vehicle:
    """Compile an MJCF vehicle model and read its coefficients.

    Parameters
    ----------
    path : str or Path
        MJCF file; defaults to ``model/infante.xml``.

    Raises
    ------
    ModelError
        Missing or malformed file, a missing or non-finite coefficient, a non-positive
        mass or inertia, a model that is not NED, or inertia not at the body origin.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: model file not found (expected an MJCF .xml file)")
    try:
        ET.parse(path)
    except ET.ParseError as exc:
        raise ModelError(f"{path}: malformed XML ({exc})") from exc
    _check_inertial_mass(path)
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ModelError(f"{path}: MuJoCo could not compile the model: {exc}") from exc
    return Vehicle(model=model, params=params_from_model(model, source=str(path)), path=path)


def _check_inertial_mass(path: Path) -> None:
    for inertial in ET.parse(path).getroot().iter("inertial"):
        mass = inertial.get("mass")
        try:
            value = float(mass)
        except (TypeError, ValueError):
            raise ModelError(
                f"{path}: <inertial mass={mass!r}> is not a number (expected mass > 0 kg)"
            ) from None
        if not (math.isfinite(value) and value > 0):
            raise ModelError(f"{path}: <inertial mass={mass!r}>: expected a finite mass > 0 kg")


def params_from_model(model: mujoco.MjModel, source: str = "<model>") -> VehicleParams:
    """Read :class:`VehicleParams` from a compiled model (see :func:`load_vehicle`)."""
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BODY_NAME)
    if body < 0:
        raise ModelError(f"{source}: no body named {BODY_NAME!r}")
    for name in ACTUATORS:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) < 0:
            raise ModelError(f"{source}: no actuator named {name!r} (expected {ACTUATORS})")
    gravity = np.asarray(model.opt.gravity, dtype=float)
    if not (gravity[0] == 0 and gravity[1] == 0 and gravity[2] > 0):
        raise ModelError(
            f"{source}: <option gravity={gravity.tolist()}>: expected NED world, '0 0 g' with g > 0"
        )
    if np.any(model.body_ipos[body] != 0) or np.any(model.body_iquat[body] != [1, 0, 0, 0]):
        raise ModelError(
            f"{source}: body {BODY_NAME!r} <inertial>: expected pos='0 0 0' and principal "
            "axes along the body (origin = centre of gravity)"
        )
    mass = float(model.body_mass[body])
    inertia = tuple(float(i) for i in model.body_inertia[body])
    if not mass > 0 or min(inertia) <= 0:
        raise ModelError(f"{source}: body {BODY_NAME!r}: expected mass > 0 and inertia > 0")

    coefficients = {name: _numeric(model, name, 1, source)[0] for name in SCALAR_COEFFICIENTS}
    r_cb = tuple(_numeric(model, "r_cb_m", VECTOR_COEFFICIENTS["r_cb_m"], source).tolist())
    for name in ("rho_kg_m3", "buoyancy_to_weight", *TOTAL_INERTIA):
        if coefficients[name] <= 0:
            raise ModelError(f"{source}: <numeric name={name!r}>: expected a value > 0")
    params = VehicleParams(mass, inertia, float(gravity[2]), coefficients, r_cb, source)
    negative = [name for name, added in zip(TOTAL_INERTIA, params.added_mass_diag) if added < 0]
    if negative:
        raise ModelError(
            f"{source}: {negative} smaller than the rigid-body mass/inertia: added mass "
            "must be >= 0 (lower the rigid-body <inertial> or raise the total)"
        )
    return params


def _numeric(model: mujoco.MjModel, name: str, size: int, source: str) -> np.ndarray:
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if index < 0:
        raise ModelError(f"{source}: missing coefficient <numeric name={name!r}> in <custom>")
    start = model.numeric_adr[index]
    values = np.array(model.numeric_data[start : start + model.numeric_size[index]], dtype=float)
    if values.size != size:
        raise ModelError(
            f"{source}: <numeric name={name!r}> has {values.size} value(s), expected {size}"
        )
    if not np.all(np.isfinite(values)):
        raise ModelError(f"{source}: <numeric name={name!r}> is not finite: {values.tolist()}")
    return values
