"""N independent vehicles in one MjModel, one compiled callback looping over them.

Measured before choosing (``/work/notes/issue13.md``, ``auvsim bench --fleet``): N free
bodies in one model step at about 1.2–1.6 µs per body-step (RK4, contacts off), against
about 7.5 µs per vehicle-step for ``mujoco.rollout`` over N single-vehicle MjData, whose
per-step cost is the single model's. The fleet model keeps only what the dynamics needs:
one free body per vehicle with the vehicle's rigid-body inertia and the three servo
filters (rudder, stern plane, thrust) as zero-gain actuators on the free joint. (The single
model's site transmissions would make every actuator's moment arm a dense row of the
whole model, quadratic in N.) The hydrodynamic wrench is ``auvsim_fleet_passive`` in
``auvsim/physics/native/hydro.c``: the same per-body code as the single vehicle's callback, with
per-vehicle parameters, current and disturbance wrench.

A vehicle whose wrench leaves ``wrench_limit`` (or turns non-finite) is switched off by the
C side before MuJoCo sees a bad acceleration (which would reset every vehicle); Python then
marks it diverged and freezes it at its last good state.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics import frames, native_hydro
from auvsim.physics.ocean import Ocean, OceanConfig, Seafloor
from auvsim.physics.simulator import (
    control_substeps,
    make_ocean,
    passive_callback,
)
from auvsim.physics.vehicle import ACTUATORS, Vehicle, VehicleParams

#: Solver wrench bound [N, N m]: far beyond any physical load on INFANTE (thrust 1.5 kN),
#: below where MuJoCo's own checks (|qacc| > 1e10) would reset the whole fleet.
WRENCH_LIMIT = 1e9

_P = ctypes.POINTER


def _library() -> ctypes.CDLL:
    lib = native_hydro.load_library()
    if not getattr(lib, "_fleet_ready", False):
        lib.auvsim_params_doubles.restype = ctypes.c_int
        lib.auvsim_fleet_set_ocean.argtypes = [ctypes.c_void_p]
        lib.auvsim_fleet_configure.argtypes = [
            ctypes.c_void_p, ctypes.c_int, _P(ctypes.c_double), _P(ctypes.c_int),
            _P(ctypes.c_int), _P(ctypes.c_int), _P(ctypes.c_double), _P(ctypes.c_double),
            _P(ctypes.c_int), ctypes.c_double,
        ]  # fmt: skip
        lib._fleet_ready = True
    return lib


def pack_params(params: VehicleParams) -> list[float]:
    """The C ``Params`` struct of ``hydro.c`` as doubles: the coefficients in
    :data:`auvsim.native_hydro.COEFFICIENT_ORDER`, m, (I_x, I_y, I_z), the total-mass
    diagonal, weight, buoyancy, r_cb."""
    return [
        *(params[n] for n in native_hydro.COEFFICIENT_ORDER),
        *params.rigid_mass_tuple[2:],
        *params.total_mass_tuple,
        params.weight_n,
        params.buoyancy_n,
        *params.r_cb_m,
    ]


def fleet_xml(vehicle: Vehicle, n: int, timestep_s: float) -> str:
    """MJCF of ``n`` copies of ``vehicle``'s dynamics (free body + servo filters)."""
    m = vehicle.model
    p = vehicle.params
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in ACTUATORS]
    for name, i in zip(ACTUATORS, ids, strict=True):
        if m.actuator_dyntype[i] != mujoco.mjtDyn.mjDYN_FILTER or m.actuator_gainprm[i, 0] != 0:
            raise ConfigError(
                f"{vehicle.path}: actuator {name!r}: the fleet expects a zero-gain filter "
                "servo (dyntype='filter', gainprm='0') as in model/infante.xml"
            )
    integrator = mujoco.mjtIntegrator(m.opt.integrator).name.removeprefix("mjINT_")
    g = " ".join(repr(float(x)) for x in m.opt.gravity)
    inertia = " ".join(repr(float(x)) for x in p.inertia_kg_m2)
    bodies, actuators = [], []
    for k in range(n):
        bodies.append(
            f'<body name="v{k}"><freejoint name="v{k}"/>'
            f'<inertial pos="0 0 0" mass="{p.mass_kg!r}" diaginertia="{inertia}"/></body>'
        )
        for name, i in zip(ACTUATORS, ids, strict=True):
            lo, hi = (repr(float(x)) for x in m.actuator_ctrlrange[i])
            alo, ahi = (repr(float(x)) for x in m.actuator_actrange[i])
            actuators.append(
                f'<general name="v{k}_{name}" joint="v{k}" gear="0 0 0 0 0 0" dyntype="filter" '
                f'dynprm="{float(m.actuator_dynprm[i, 0])!r}" gainprm="0" biastype="none" '
                f'ctrlrange="{lo} {hi}" actrange="{alo} {ahi}"/>'
            )
    return (
        f'<mujoco model="infante_fleet_{n}"><option timestep="{timestep_s!r}" '
        f'integrator="{integrator}" gravity="{g}" density="0" viscosity="0">'
        '<flag contact="disable"/></option>'
        f"<worldbody>{''.join(bodies)}</worldbody><actuator>{''.join(actuators)}</actuator>"
        "</mujoco>"
    )


#: Compiled fleet models of this process, by MJCF text (a campaign worker's chunks of one
#: size share one; the model is only read while stepping, the state is each MjData's).
_MODELS: dict[str, mujoco.MjModel] = {}
_MODELS_KEPT = 4


def compiled_fleet_model(xml: str) -> mujoco.MjModel:
    """``MjModel.from_xml_string(xml)``, memoised for the process (the last
    :data:`_MODELS_KEPT` texts): compiling N = 1000 bodies took 0.9 s (2026-12-17, load
    average ~9), paid once per worker and chunk size instead of once per chunk."""
    model = _MODELS.pop(xml, None) or mujoco.MjModel.from_xml_string(xml)
    _MODELS[xml] = model  # most recent last
    while len(_MODELS) > _MODELS_KEPT:
        del _MODELS[next(iter(_MODELS))]
    return model


@dataclass(frozen=True)
class FleetState:
    """States of all N vehicles (row k = vehicle k).

    Attributes
    ----------
    time_s : float
    position_ned_m : numpy.ndarray, shape (N, 3)
    euler_rad : numpy.ndarray, shape (N, 3)
        ZYX Euler angles (roll, pitch, yaw) [rad].
    nu : numpy.ndarray, shape (N, 6)
        Body velocity (u, v, w, p, q, r), FRD [m/s, rad/s].
    actuators : numpy.ndarray, shape (N, 3)
        Actual rudder [rad], stern plane [rad], thrust [N].
    """

    time_s: float
    position_ned_m: np.ndarray
    euler_rad: np.ndarray
    nu: np.ndarray
    actuators: np.ndarray


class FleetSimulator:
    """N vehicles advanced together; per-vehicle parameters and currents.

    Parameters
    ----------
    vehicle : Vehicle
        The model whose rigid body and servos every vehicle shares (``model/infante.xml``).
    params : sequence of VehicleParams, length N
        Each vehicle's hydrodynamic parameters (e.g. perturbed copies of
        ``vehicle.params``); their rigid mass and inertia must be the vehicle's.
    timestep_s, control_period_s : float
        Physics and control steps [s] (integer ratio).
    current_ned_m_s : array_like, shape (N, 3) or (3,)
        Constant ocean current per vehicle, NED [m/s].
    oceans : sequence of OceanConfig or None, length N, optional
        Each vehicle's ocean (:mod:`auvsim.physics.ocean`; None: still water with its
        constant current). Currents, waves and the free surface act as on the single
        vehicle, in the same compiled code; each vehicle's Gauss-Markov processes advance
        with :meth:`step` from its own seed. The fleet model has no contacts: a seafloor
        gives an altitude (:meth:`altitude_m`), not a collision.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        params: Sequence[VehicleParams],
        *,
        timestep_s: float | None = None,
        control_period_s: float = 0.1,
        current_ned_m_s=(0.0, 0.0, 0.0),
        wrench_limit: float = WRENCH_LIMIT,
        oceans: Sequence[OceanConfig | None] | None = None,
    ):
        n = len(params)
        if n < 1:
            raise ConfigError(f"fleet size N = {n}: expected >= 1 vehicle")
        for k, p in enumerate(params):
            if p.rigid_mass_tuple != vehicle.params.rigid_mass_tuple:
                raise ConfigError(
                    f"vehicle {k}: rigid mass/inertia {p.rigid_mass_tuple} differ from the "
                    f"model's {vehicle.params.rigid_mass_tuple} (perturb added mass instead)"
                )
        self.n = n
        self.vehicle = vehicle
        self.params = list(params)
        timestep_s = float(vehicle.model.opt.timestep) if timestep_s is None else timestep_s
        self.model = compiled_fleet_model(fleet_xml(vehicle, n, timestep_s))
        self.data = mujoco.MjData(self.model)
        self.timestep_s = float(self.model.opt.timestep)
        self.substeps = control_substeps(control_period_s, self.timestep_s)
        self.control_period_s = self.substeps * self.timestep_s
        current = np.broadcast_to(np.asarray(current_ned_m_s, dtype=float), (n, 3))
        if not np.all(np.isfinite(current)):
            raise ConfigError(f"current_ned_m_s: expected finite values [m/s], got {current}")
        # Arrays the C side borrows: keep them referenced and contiguous.
        self._params = np.ascontiguousarray([pack_params(p) for p in params], dtype=float)
        lib = _library()
        if self._params.shape[1] != lib.auvsim_params_doubles():
            raise RuntimeError("hydro.c Params layout and pack_params disagree")
        self._body = np.arange(1, n + 1, dtype=np.int32)
        self._qvel_adr = np.arange(0, 6 * n, 6, dtype=np.int32)
        self._act_adr = np.arange(3 * n, dtype=np.int32)
        self.current_ned_m_s = np.array(current, dtype=float, order="C")  # writable
        self.external = np.zeros((n, 6))  # body-frame wrench, mutated in place
        self._active = np.ones(n, dtype=np.int32)
        self._limit = float(wrench_limit)
        self._lib = lib
        self._callback = lib.auvsim_fleet_passive
        d = self.data
        self.qpos = d.qpos.reshape(n, 7)
        self.qvel = d.qvel.reshape(n, 6)
        self.act = d.act.reshape(n, 3)
        self.ctrl = d.ctrl.reshape(n, 3)
        self.xmat = d.xmat.reshape(n + 1, 3, 3)[1:]
        #: True for a vehicle that diverged; it is frozen at ``frozen_state`` from then on.
        self.diverged = np.zeros(n, dtype=bool)
        #: Time of the last good state of each diverged vehicle [s] (NaN otherwise).
        self.diverged_at_s = np.full(n, np.nan)
        self._frozen = (self.qpos.copy(), self.qvel.copy(), self.act.copy())
        self._warnings = [d.warning[i] for i in range(len(d.warning))]
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        self.oceans: list[Ocean] | None = None
        self._ocean_structs = None
        if oceans is not None and any(o is not None for o in oceans):
            if len(oceans) != n:
                raise ConfigError(f"oceans: {len(oceans)} given for a fleet of N = {n}")
            self.oceans = [
                make_ocean(o or OceanConfig(), self.current_ned_m_s[k], vehicle.model, params[k],
                            None if o is None or o.seafloor is None
                            else Seafloor.from_config(o.seafloor))
                for k, o in enumerate(oceans)
            ]  # fmt: skip
            self.current_ned_m_s[:] = 0.0  # the oceans carry it
            self._ocean_structs = (native_hydro.OceanStruct * n)()
            self._ocean_keep = [
                native_hydro.fill_ocean_struct(self._ocean_structs[k], o)
                for k, o in enumerate(self.oceans)
            ]
        self._configure_args = (
            ctypes.c_void_p(self.model._address), n, self._params.ctypes.data_as(dp),
            self._body.ctypes.data_as(ip), self._qvel_adr.ctypes.data_as(ip),
            self._act_adr.ctypes.data_as(ip), self.current_ned_m_s.ctypes.data_as(dp),
            self.external.ctypes.data_as(dp), self._active.ctypes.data_as(ip), self._limit,
        )  # fmt: skip

    def _configure(self) -> None:
        self._lib.auvsim_fleet_configure(*self._configure_args)
        structs = self._ocean_structs
        self._lib.auvsim_fleet_set_ocean(None if structs is None else ctypes.addressof(structs))

    def altitude_m(self) -> np.ndarray:
        """Each vehicle's height above its seafloor [m] (NaN without one)."""
        out = np.full(self.n, np.nan)
        for k, o in enumerate(self.oceans or []):
            if o.seafloor is not None:
                out[k] = o.altitude_m(self.qpos[k, :3])
        return out

    def reset(self, *, position_ned_m, quat_wxyz, nu_world, act) -> None:
        """Time 0 and the given states (arrays of N rows); commands = actuator states.

        ``nu_world`` is MuJoCo's free-joint velocity (world linear, body angular).
        """
        mujoco.mj_resetData(self.model, self.data)
        self.external[:] = 0.0
        self._active[:] = 1
        self.diverged[:] = False
        self.diverged_at_s[:] = np.nan
        self.qpos[:, :3] = position_ned_m
        self.qpos[:, 3:] = quat_wxyz
        self.qvel[:] = nu_world
        self.act[:] = act
        self.ctrl[:] = act
        for o in self.oceans or []:
            o.reset()
        self.forward()

    def reset_vehicles(self, rows, *, position_ned_m, quat_wxyz, nu_world, act,
                       params: Sequence[VehicleParams] | None = None) -> None:  # fmt: skip
        """Restart the vehicles ``rows`` (indices) at the given states (arrays of
        ``len(rows)`` rows, as :meth:`reset`), their oceans' processes from their seeds,
        optionally with new hydrodynamic ``params``; the others and the time go on
        untouched. A diverged vehicle restarted is active again."""
        rows = np.asarray(rows, dtype=np.intp)
        if params is not None:
            for k, p in zip(rows, params, strict=True):
                if p.rigid_mass_tuple != self.vehicle.params.rigid_mass_tuple:
                    raise ConfigError(
                        f"vehicle {k}: rigid mass/inertia {p.rigid_mass_tuple} differ from "
                        f"the model's {self.vehicle.params.rigid_mass_tuple} (perturb added "
                        "mass instead)"
                    )
                self.params[k] = p
                self._params[k] = pack_params(p)  # read in place by the C side
        self.external[rows] = 0.0
        self._active[rows] = 1
        self.diverged[rows] = False
        self.diverged_at_s[rows] = np.nan
        self.qpos[rows, :3] = position_ned_m
        self.qpos[rows, 3:] = quat_wxyz
        self.qvel[rows] = nu_world
        self.act[rows] = act
        self.ctrl[rows] = act
        for k in rows if self.oceans is not None else ():
            self.oceans[k].reset()
        # MuJoCo's pose of a body after mj_step is its last stage's (what state() reads, as
        # the single simulator does); the others keep theirs through the forward pass.
        d, others = self.data, np.setdiff1d(np.arange(self.n), rows) + 1
        kept = [(a, a[others].copy()) for a in (d.xpos, d.xquat, d.xmat)]
        self.forward()
        for a, values in kept:
            a[others] = values

    def forward(self) -> None:
        self._configure()
        with passive_callback(self._callback):
            mujoco.mj_forward(self.model, self.data)

    def state(self) -> FleetState:
        """Positions, Euler angles, body velocities and actuator states of all vehicles.

        Euler angles and body velocity come from ``xmat`` as the single simulator reads
        them (:meth:`auvsim.simulator.Simulator.state`).
        """
        rot = self.xmat
        euler = frames.euler_from_rotation(rot)
        linear = np.einsum("kji,kj->ki", rot, self.qvel[:, :3])
        return FleetState(
            time_s=float(self.data.time),
            position_ned_m=self.qpos[:, :3].copy(),
            euler_rad=euler,
            nu=np.hstack([linear, self.qvel[:, 3:]]),
            actuators=self.act.copy(),
        )

    def step(self) -> np.ndarray:
        """One control period for every vehicle; returns the mask of newly diverged ones.

        A vehicle diverges when its wrench leaves the bound (the C side stops applying
        it) or its state turns non-finite; it is frozen at its state before the period.
        """
        d = self.data
        good = (self.qpos.copy(), self.qvel.copy(), self.act.copy())
        time_before = float(d.time)
        self._configure()
        with passive_callback(self._callback):
            mujoco.mj_step(self.model, d, nstep=self.substeps)
        for o in self.oceans or []:
            o.advance(self.control_period_s)
        if any(w.number for w in self._warnings):
            names = [mujoco.mjtWarning(i).name for i, w in enumerate(self._warnings) if w.number]
            raise RuntimeError(f"MuJoCo warning(s) {names} in the fleet step at t = {d.time}")
        finite = np.isfinite(self.qpos).all(axis=1) & np.isfinite(self.qvel).all(axis=1)
        new = ~self.diverged & ((self._active == 0) | ~finite)
        if new.any():
            self.diverged |= new
            self.diverged_at_s[new] = time_before
            self._active[new] = 0
            for frozen, before in zip(self._frozen, good, strict=True):
                frozen[new] = before[new]
        if self.diverged.any():
            mask = self.diverged
            self.qpos[mask], self.qvel[mask], self.act[mask] = (f[mask] for f in self._frozen)
        return new
