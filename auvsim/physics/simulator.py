"""Thin MuJoCo adapter: owns MjModel/MjData, installs the hydrodynamics callback, steps.

MuJoCo callbacks are process-global; :func:`passive_callback` installs one for the
duration of a ``with`` block and restores the previous one even when the block raises.
:class:`Simulator` holds the callback installed only while it steps, so several simulators
can live in one process.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import NamedTuple

import mujoco
import numpy as np

from auvsim.errors import ConfigError, SimulationDiverged
from auvsim.physics import frames, hydrodynamics, native_hydro
from auvsim.physics.hull_shape import HULL_GEOM, hull_shape, radiation_damping
from auvsim.physics.ocean import CurrentConfig, Ocean, OceanConfig, Seafloor
from auvsim.physics.vehicle import ACTUATORS, BODY_NAME, JOINT_NAME, Vehicle, load_vehicle
from controllers.angles import wrap_angle


@contextmanager
def passive_callback(callback: Callable | None) -> Iterator[None]:
    """Install ``callback`` as MuJoCo's global ``mjcb_passive`` inside a ``with`` block.

    The previous callback is restored on exit, also when the block raises.
    """
    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(callback)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(previous)


class VehicleState(NamedTuple):
    """Vehicle state read by name from MuJoCo (immutable; a named tuple: one is read every
    control step).

    Attributes
    ----------
    time_s : float
    position_ned_m : numpy.ndarray
        Centre of gravity in NED (z = depth, positive down) [m].
    euler_rad : numpy.ndarray
        ZYX Euler angles (roll, pitch, yaw) [rad].
    nu : numpy.ndarray
        Body velocity over ground (u, v, w, p, q, r), FRD [m/s, rad/s].
    rudder_rad, stern_rad : float
        Actual fin angles (servo outputs) [rad].
    thrust_n : float
        Actual thrust [N].
    nu_water : numpy.ndarray
        Body velocity through the water (u_r, v_r, w_r, p, q, r): ``nu`` less the ocean's
        current at the hull in body axes (:meth:`auvsim.physics.ocean.Ocean.
        current_velocity`: the current, not the waves' orbital velocity), FRD
        [m/s, rad/s]; the very array ``nu`` without a current.
    """

    time_s: float
    position_ned_m: np.ndarray
    euler_rad: np.ndarray
    nu: np.ndarray
    rudder_rad: float
    stern_rad: float
    thrust_n: float
    nu_water: np.ndarray

    @property
    def yaw_rad(self) -> float:
        return float(self.euler_rad[2])

    @property
    def depth_m(self) -> float:
        return float(self.position_ned_m[2])

    def steering_error(self, yaw_desired_rad: float) -> np.ndarray:
        """Paper's steering state x = [v, r, psi - psi_d] (yaw error wrapped to (-pi, pi])."""
        return np.array([self.nu[1], self.nu[5], wrap_angle(self.euler_rad[2] - yaw_desired_rad)])


def _no_mujoco_log_file() -> None:
    """Stop MuJoCo writing ``MUJOCO_LOG.TXT`` into the working directory on a warning: the
    simulator reads MuJoCo's warning counters itself and says what happened
    (:class:`~auvsim.errors.SimulationDiverged`). Process-wide, set once."""
    config = mujoco.MjLogConfig.get()
    if config.logto_file:
        config.logto_file = False
        config.set()


class Simulator:
    """INFANTE in MuJoCo with the exact callback hydrodynamics.

    Parameters
    ----------
    vehicle : Vehicle, optional
        Loaded model (default: ``model/infante.xml``). Its MjModel is copied, not mutated.
    timestep_s : float, optional
        Physics step [s]; default the model's ``<option timestep>``.
    control_period_s : float, optional
        Control step [s]; must be an integer multiple of ``timestep_s``. Default 0.1 s.
    current_ned_m_s : array_like, shape (3,)
        A uniform current, NED [m/s]: shorthand for an ocean whose ``[ocean.current]`` is
        uniform at this velocity (folded into ``ocean``; the simulator has one current, the
        ocean's).
    backend : {"auto", "native", "python"}
        Hydrodynamics callback: the compiled twin (``auvsim/native/hydro.c``, about ten
        times faster), the pure-Python one, or native when a C compiler is available.
    ocean : OceanConfig, optional
        Currents that vary, waves, the free surface, the seafloor
        (:mod:`auvsim.physics.ocean`); None (default): still water, or an ocean of the
        uniform ``current_ned_m_s`` alone if that is not zero. With an ocean that has no
        current, ``current_ned_m_s`` becomes its uniform current; with one that has,
        ``current_ned_m_s`` must be zero. The
        ocean's state (Gauss-Markov processes) advances with :meth:`step` and restarts with
        :meth:`reset`; a seafloor adds a MuJoCo plane or height field that the hull hits.
    """

    def __init__(
        self,
        vehicle: Vehicle | None = None,
        *,
        timestep_s: float | None = None,
        control_period_s: float = 0.1,
        current_ned_m_s=(0.0, 0.0, 0.0),
        backend: str = "auto",
        ocean: OceanConfig | None = None,
    ):
        vehicle = vehicle or load_vehicle()
        _no_mujoco_log_file()
        self.vehicle = vehicle
        self.params = vehicle.params
        seafloor = None
        if ocean is not None and ocean.seafloor is not None:
            seafloor = Seafloor.from_config(ocean.seafloor)
        self.model = (
            copy.copy(vehicle.model)
            if seafloor is None
            else _model_with_seafloor(vehicle, seafloor)
        )
        if timestep_s is not None:
            if not (math.isfinite(timestep_s) and timestep_s > 0):
                raise ConfigError(f"timestep_s = {timestep_s!r}: expected a finite value > 0 s")
            self.model.opt.timestep = timestep_s
        self.timestep_s = float(self.model.opt.timestep)
        self.substeps = control_substeps(control_period_s, self.timestep_s)
        self.control_period_s = self.substeps * self.timestep_s
        current = np.asarray(current_ned_m_s, dtype=float)
        if current.shape != (3,) or not np.all(np.isfinite(current)):
            raise ConfigError(
                f"current_ned_m_s = {current_ned_m_s!r}: expected 3 finite values [m/s]"
            )
        self.ocean: Ocean | None = None
        if ocean is None and np.any(current != 0):
            ocean = OceanConfig()  # the current alone: one current, the ocean's
        if ocean is not None:
            self.ocean = make_ocean(ocean, current, self.model, self.params, seafloor)
        self._current = self.ocean is not None and (
            self.ocean.config.current is not None or self.ocean.vertical_m_s != 0
        )  # the state's nu_water differs from nu
        self.data = mujoco.MjData(self.model)

        self._body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, BODY_NAME)
        joint = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, JOINT_NAME)
        self._qpos_adr = int(self.model.jnt_qposadr[joint])
        self._qvel_adr = int(self.model.jnt_dofadr[joint])
        actuator_ids = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ACTUATORS
        ]
        self._act_adr = [int(self.model.actuator_actadr[i]) for i in actuator_ids]
        self._ctrl_id = actuator_ids
        self._warnings = [self.data.warning[i] for i in range(len(self.data.warning))]
        # Views into MjData read every control step (the data's memory never moves).
        self._warning_counts = self.data.warning.number
        self._xmat_body = self.data.xmat[self._body]
        self._position = self.data.qpos[self._qpos_adr : self._qpos_adr + 3]
        self._qvel_free = self.data.qvel[self._qvel_adr : self._qvel_adr + 6]
        d = self.data
        self._qpos_all, self._qvel_all, self._act_all = d.qpos, d.qvel, d.act
        self._ctrl_all = d.ctrl
        self._sensor_views: dict[str, np.ndarray] = {}  # by name, into sensordata
        self._good_time_s = 0.0
        self._external_wrench = [0.0] * 6  # mutated in place; read by the callback
        self._installed = False  # inside hydrodynamics_installed()
        self._good_state = (self.data.qpos.copy(), self.data.qvel.copy(), self.data.act.copy())
        self.backend = _choose_backend(backend)
        self._native = None
        if self.backend == "native":
            self._native = native_hydro.NativeCallback(
                self.params, self.model, self._body, self._qvel_adr, self._act_adr, (0, 0, 0),
                self.ocean,
            )  # fmt: skip
            self._callback = self._native.function
        else:
            self._callback = self._make_callback()
        self.forward()

    # ------------------------------------------------------------------ callback
    def _make_callback(self) -> Callable:
        params = self.params
        external = self._external_wrench
        body, qv, act = self._body, self._qvel_adr, self._act_adr
        model = self.model
        ocean = self.ocean
        still = [0.0, 0.0, 0.0]

        def hydrodynamics_callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            if m is not model:  # another model stepping while ours is installed
                return
            rot = d.xmat[body].tolist()  # body FRD -> NED, row-major
            vx, vy, vz, p, q, r = d.qvel[qv : qv + 6].tolist()
            # body velocity = rot^T (world linear velocity); angular velocity is already body
            nu = [
                rot[0] * vx + rot[3] * vy + rot[6] * vz,
                rot[1] * vx + rot[4] * vy + rot[7] * vz,
                rot[2] * vx + rot[5] * vy + rot[8] * vz,
                p,
                q,
                r,
            ]
            terms = None
            if ocean is None:
                current_b = still
            else:
                current_b, terms = ocean.terms(rot, d.xpos[body], float(d.time))
            a = d.act
            fx, fy, fz, mx, my, mz = hydrodynamics.solver_wrench_from_state(
                params,
                nu,
                rot[6:9],
                float(a[act[0]]),
                float(a[act[1]]),
                float(a[act[2]]),
                current_b,
                external,
                terms,
            )
            qfrc = d.qfrc_passive
            qfrc[qv] += rot[0] * fx + rot[1] * fy + rot[2] * fz
            qfrc[qv + 1] += rot[3] * fx + rot[4] * fy + rot[5] * fz
            qfrc[qv + 2] += rot[6] * fx + rot[7] * fy + rot[8] * fz
            qfrc[qv + 3] += mx
            qfrc[qv + 4] += my
            qfrc[qv + 5] += mz

        return hydrodynamics_callback

    # ------------------------------------------------------------------ state
    def reset(
        self,
        *,
        position_ned_m=(0.0, 0.0, 0.0),
        euler_rad=(0.0, 0.0, 0.0),
        nu=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        rudder_rad: float = 0.0,
        stern_rad: float = 0.0,
        thrust_n: float = 0.0,
        through_water: bool = False,
    ) -> VehicleState:
        """Reset time to 0 and set the state; commands are set equal to the actuator states.
        ``nu`` is over ground, or with ``through_water`` relative to the ocean's current at
        ``position_ned_m`` at time 0 (the same in still water)."""
        mujoco.mj_resetData(self.model, self.data)
        self._external_wrench[:] = [0.0] * 6
        if self.ocean is not None:
            self.ocean.reset()
        quat_wxyz, qvel = frames.free_joint_pose(euler_rad, nu)
        if through_water and self._current:
            qvel[:3] += self.ocean.current_velocity(position_ned_m)
        qp, qv = self._qpos_adr, self._qvel_adr
        self.data.qpos[qp : qp + 3] = position_ned_m
        self.data.qpos[qp + 3 : qp + 7] = quat_wxyz
        self.data.qvel[qv : qv + 6] = qvel
        for adr, value in zip(self._act_adr, (rudder_rad, stern_rad, thrust_n)):
            self.data.act[adr] = value
        self.set_command(rudder_rad, stern_rad, thrust_n)
        self.forward()
        return self.state()

    def set_command(self, rudder_rad: float, stern_rad: float, thrust_n: float) -> None:
        """Servo commands; MuJoCo clamps them to the actuators' ``ctrlrange``."""
        ctrl = self._ctrl_all
        ctrl[self._ctrl_id[0]] = rudder_rad
        ctrl[self._ctrl_id[1]] = stern_rad
        ctrl[self._ctrl_id[2]] = thrust_n

    def enable_free_surface(self) -> None:
        """Turn the free surface on (keeping the rest of the ocean, or still water):
        buoyancy and tau_h then scale with the submerged hull fraction,
        so the hull floats at its waterline instead of flying out of the water."""
        if self.ocean is not None and self.ocean.config.free_surface:
            return
        if self._installed:
            raise RuntimeError("enable_free_surface() while the hydrodynamics are installed")
        config = self.ocean.config if self.ocean is not None else OceanConfig()
        config = dataclasses.replace(config, free_surface=True)
        vertical = 0.0 if self.ocean is None else self.ocean.vertical_m_s
        seafloor = None if self.ocean is None else self.ocean.seafloor
        self.ocean = make_ocean(config, np.array([0.0, 0.0, vertical]), self.model,
                                self.params, seafloor)  # fmt: skip
        if self._native is not None:
            self._native = native_hydro.NativeCallback(
                self.params, self.model, self._body, self._qvel_adr, self._act_adr,
                (0, 0, 0), self.ocean,
            )  # fmt: skip
            self._callback = self._native.function
        else:
            self._callback = self._make_callback()
        self.forward()

    def submerged_fraction(self) -> float:
        """Fraction of the hull below the local free surface now (1 without one)."""
        if self.ocean is None:
            return 1.0
        down_b = self._xmat_body[6:9].tolist()  # NED down in body: the matrix's last row
        p = self._position.tolist()
        return float(self.ocean.submerged(p, down_b, float(self.data.time))[0])

    def altitude_m(self, position_ned_m=None) -> float | None:
        """Height above the seafloor of a point (default: the hull's centre), as a DVL
        reads it [m]; None without a seafloor. See :func:`auvsim.physics.ocean.altitude_m`."""
        if self.ocean is None or self.ocean.seafloor is None:
            return None
        if position_ned_m is None:
            position_ned_m = self.data.qpos[self._qpos_adr : self._qpos_adr + 3]
        return self.ocean.altitude_m(position_ned_m)

    def surface_elevation_m(self, north_m: float, east_m: float) -> float:
        """Free-surface elevation (up positive) at (north, east) now [m]; 0 in still water."""
        if self.ocean is None or self.ocean.waves is None:
            return 0.0
        return float(self.ocean.elevation_m(north_m, east_m, float(self.data.time)))

    def water_velocity_ned_m_s(self, position_ned_m=None) -> np.ndarray:
        """Velocity of the water (current and wave orbital velocity) at a point (default:
        the hull's centre) now, NED [m/s]."""
        return np.array(self.water_velocity_list(position_ned_m))

    def water_velocity_list(self, position_ned_m=None) -> list[float]:
        """:meth:`water_velocity_ned_m_s` as floats (recorded every control step)."""
        if self.ocean is None:
            return [0.0, 0.0, 0.0]
        p = self._position.tolist() if position_ned_m is None else position_ned_m
        return self.ocean.water_velocity(p, float(self.data.time))

    def set_external_wrench(self, wrench_body) -> None:
        """Extra wrench on the hull, body FRD [N, N m], held until changed (disturbances)."""
        values = list(map(float, wrench_body))
        if len(values) != 6 or not (
            math.isfinite(sum(values)) or all(map(math.isfinite, values))  # a sum may overflow
        ):
            raise ConfigError(f"external wrench {wrench_body!r}: expected 6 finite values")
        if values == self._external_wrench:
            return
        self._external_wrench[:] = values
        if self._installed and self._native is not None:
            self._native.set_external(values)

    def state(self) -> VehicleState:
        d = self.data
        rot = self._xmat_body.tolist()  # row-major, body FRD -> NED
        act = d.act.tolist()
        rudder, stern, thrust = self._act_adr
        qvel = self._qvel_free.tolist()
        nu = np.array(frames.body_velocity_row_major(qvel, rot))
        nu_water = nu
        if self._current:
            c = self.ocean.current_velocity(self._position.tolist())
            relative = [qvel[0] - c[0], qvel[1] - c[1], qvel[2] - c[2], *qvel[3:]]
            nu_water = np.array(frames.body_velocity_row_major(relative, rot))
        return VehicleState(
            float(d.time),
            self._position.copy(),
            np.array(frames.euler_from_matrix_row_major(rot)),
            nu,
            act[rudder],
            act[stern],
            act[thrust],
            nu_water,
        )

    def sensor(self, name: str) -> np.ndarray:
        """Sensor reading by name (gyro, accelerometer, orientation, pressure_position, ...).

        Readings are of the current state: ``mj_step`` evaluates sensors before it
        integrates, so after a step the model is re-evaluated once, on demand.
        """
        if self._sensors_stale:
            self.forward()
        reading = self._sensor_views.get(name)
        if reading is None:
            sensor_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if sensor_id < 0:
                names = [self.model.sensor(i).name for i in range(self.model.nsensor)]
                raise KeyError(f"no sensor named {name!r}; the model has {names}")
            adr, dim = self.model.sensor_adr[sensor_id], self.model.sensor_dim[sensor_id]
            reading = self._sensor_views[name] = self.data.sensordata[adr : adr + dim]
        return reading.copy()

    # ------------------------------------------------------------------ stepping
    @contextmanager
    def hydrodynamics_installed(self) -> Iterator[None]:
        """This simulator's hydrodynamics as MuJoCo's ``mjcb_passive`` within the block.

        Re-entrant: :meth:`step` and :meth:`forward` install it themselves, and a loop that
        holds it over a whole run (:class:`auvsim.runs.core.SteppingCore`) spares them the
        install per step. Inside, no other model may step (MuJoCo's callback is global).
        """
        if self._installed:
            yield
            return
        if self._native is not None:
            self._native.activate(self._external_wrench)
        self._installed = True
        try:
            with passive_callback(self._callback):
                yield
        finally:
            self._installed = False

    def forward(self) -> None:
        """Recompute derived quantities (sensors, accelerations) without stepping."""
        if self._installed:  # the stepping core holds it over the run
            mujoco.mj_forward(self.model, self.data)
        else:
            with self.hydrodynamics_installed():
                mujoco.mj_forward(self.model, self.data)
        self._sensors_stale = False

    def step(self, n: int | None = None) -> None:
        """Advance ``n`` physics steps (default: one control period).

        Raises
        ------
        SimulationDiverged
            On a non-finite state or any MuJoCo warning; carries the state before the
            ``n`` steps (the last good one).
        """
        n = self.substeps if n is None else n
        m, d = self.model, self.data
        self._sensors_stale = True
        # One batch: MuJoCo resets the data on a bad state and counts a warning, so the
        # state before the batch is the last good one (kept in place, no allocation).
        qpos, qvel, act = self._good_state
        qpos[:], qvel[:], act[:] = self._qpos_all, self._qvel_all, self._act_all
        self._good_time_s = d.time
        if self._installed:  # the stepping core holds it over the run
            mujoco.mj_step(m, d, nstep=n)
        else:
            with self.hydrodynamics_installed():
                mujoco.mj_step(m, d, nstep=n)
        if self.ocean is not None:
            self.ocean.advance(n * self.timestep_s)
        # A sum is non-finite iff an element is (or it overflows: a diverged state anyway);
        # Python sums of the few values cost less than numpy reductions.
        if any(self._warning_counts.tolist()) or not math.isfinite(
            sum(self._qpos_all.tolist()) + sum(self._qvel_all.tolist())
        ):
            self._raise_diverged()

    def _raise_diverged(self) -> None:
        names = [mujoco.mjtWarning(i).name for i, w in enumerate(self._warnings) if w.number]
        reason = f"MuJoCo warning(s) {names}" if names else "non-finite state"
        qpos, qvel, act = (a.copy() for a in self._good_state)
        raise SimulationDiverged(reason, self._good_time_s, qpos, qvel, act)


#: Seafloor friction (sliding, torsional [m], rolling [m]): assumed, a muddy bottom.
SEAFLOOR_FRICTION = [0.8, 0.05, 0.05]
#: Thickness of the seafloor height field's base below its deepest point [m].
HFIELD_BASE_M = 1.0


def make_ocean(config: OceanConfig, current, model, params, seafloor) -> Ocean:
    """The runtime :class:`Ocean` of a vehicle: its hull shape
    (:func:`~auvsim.physics.hull_shape.hull_shape`), displaced mass, gravity and (with the
    free surface) wave radiation damping from the model, a constant ``current`` (NED [m/s])
    folded in when the ocean has no current."""
    if config.current is not None and np.any(current != 0):
        raise ConfigError(
            f"current_ned_m_s = {current.tolist()} and an [ocean.current]: give the current "
            "in one place (the ocean's)"
        )
    if config.current is None and np.any(current[:2] != 0):
        speed = math.hypot(current[0], current[1])
        config = OceanConfig(
            CurrentConfig(speed_m_s=speed, direction_rad=math.atan2(current[1], current[0])),
            config.waves, config.seafloor, config.free_surface, config.seed,
        )  # fmt: skip
    hull = hull_shape(model, params)
    radiation = None
    if config.free_surface:  # the half-submerged hull's inertia in heave and pitch
        m, iy = params.mass_kg, params.inertia_kg_m2[1]
        radiation = radiation_damping(
            hull, params["rho_kg_m3"], params.gravity_m_s2,
            m + 0.5 * (params["m_minus_Z_wdot_kg"] - m),
            iy + 0.5 * (params["Iy_minus_M_qdot_kg_m2"] - iy),
        )  # fmt: skip
    return Ocean(
        config,
        params.gravity_m_s2,
        hull=hull,
        displaced_mass_kg=params.buoyancy_n / params.gravity_m_s2,
        radiation=radiation,
        seafloor=seafloor,
        vertical_m_s=float(current[2]),
    )


def _model_with_seafloor(vehicle: Vehicle, floor: Seafloor) -> mujoco.MjModel:
    """The vehicle's model plus the seafloor: a plane (flat) or a height field (grid),
    their normal pointing up (-z in NED), colliding with the hull ellipsoid."""
    spec = mujoco.MjSpec.from_file(str(vehicle.path))
    hull = spec.geom(HULL_GEOM)
    if hull is None:
        raise ConfigError(f"ocean.seafloor: the model has no geom named {HULL_GEOM!r}")
    if floor.contact:
        hull.contype, hull.conaffinity = 1, 0
    flip = [0.0, 1.0, 0.0, 0.0]  # 180 deg about north: geom +z = up = NED -z
    # Sliding, torsional and rolling friction (condim 6): a hull lying on mud stops rocking.
    kind = dict(contype=0, conaffinity=1 if floor.contact else 0, condim=6,
                friction=SEAFLOOR_FRICTION, rgba=[0.35, 0.32, 0.25, 1])  # fmt: skip
    if floor.flat:
        spec.worldbody.add_geom(
            name="seafloor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1],
            pos=[0, 0, float(floor.depth_m[0, 0])], quat=flip, **kind,
        )  # fmt: skip
        return spec.compile()
    deepest = float(floor.depth_m.max())
    rise = max(deepest - float(floor.depth_m.min()), 1e-6)
    # Height above the deepest point, normalised; MuJoCo's rows run along the geom's y
    # (= -east here), its columns along x (= north).
    heights = ((deepest - floor.depth_m) / rise).T[::-1, :]
    nrow, ncol = heights.shape
    half_n = 0.5 * (floor.north_m[-1] - floor.north_m[0])
    half_e = 0.5 * (floor.east_m[-1] - floor.east_m[0])
    spec.add_hfield(
        name="bathymetry", nrow=nrow, ncol=ncol, size=[half_n, half_e, rise, HFIELD_BASE_M],
        userdata=heights.ravel().tolist(),
    )  # fmt: skip
    centre = [float(floor.north_m[0] + half_n), float(floor.east_m[0] + half_e), deepest]
    spec.worldbody.add_geom(
        name="seafloor", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="bathymetry",
        pos=centre, quat=flip, **kind,
    )  # fmt: skip
    model = spec.compile()
    model.hfield_data[:] = heights.ravel()  # exactly these heights, whatever the compiler did
    return model


def _choose_backend(backend: str) -> str:
    if backend not in ("auto", "native", "python"):
        raise ConfigError(f"backend = {backend!r}: expected 'auto', 'native' or 'python'")
    if backend == "python":
        return "python"
    try:
        native_hydro.load_library()
    except native_hydro.NativeUnavailable as exc:
        if backend == "native":
            raise
        warnings.warn(
            f"native hydrodynamics unavailable ({exc}); using the Python callback",
            stacklevel=3,
        )
        return "python"
    return "native"


def control_substeps(control_period_s: float, timestep_s: float) -> int:
    """Number of physics steps per control step; refuses a non-integer ratio."""
    if not (math.isfinite(control_period_s) and control_period_s > 0):
        raise ConfigError(f"control_period_s = {control_period_s!r}: expected a finite value > 0 s")
    ratio = control_period_s / timestep_s
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"control_period_s = {control_period_s} is not an integer multiple of the physics "
            f"timestep_s = {timestep_s} (ratio {ratio:.6g}); choose e.g. "
            f"{max(1, substeps) * timestep_s:g} s"
        )
    return substeps
