"""The ocean (issue 18) against independent references: Galilean invariance and a closed-form
drift, Gauss-Markov sample statistics, Airy orbital velocities, the JONSWAP significant
height, the ellipsoid's closed-form waterline, the seafloor contact and altitude, and the
compiled callback against the Python twin."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from auvsim.errors import ConfigError
from auvsim.physics import hydrodynamics, native_hydro
from auvsim.physics.ocean import (
    CurrentConfig,
    GaussMarkov,
    Ocean,
    OceanConfig,
    Seafloor,
    SeafloorConfig,
    WaveField,
    WavesConfig,
    altitude_m,
    submerged_ellipsoid,
)
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import load_vehicle
from auvsim.scenarios.scenario import parse_scenario
from tests.physics.ocean_models import HULL, HULL_CENTRE, hull_semi_axes, vehicle_with_buoyancy

G = 9.81  # model/infante.xml <option gravity="0 0 9.81">


# ----------------------------------------------------------------------- Galilean check
@pytest.mark.parametrize("through_ocean", [False, True])
def test_uniform_current_is_the_still_water_run_seen_from_the_water(through_ocean):
    """Seen from the water, a manoeuvre in a uniform current is the still-water manoeuvre:
    p_c(t) - c t = p_0(t), same attitude, nu_c - R^T c = nu_0 (to integration tolerance)."""
    c = np.array([0.4, -0.3, 0.0])
    if through_ocean:
        ocean = OceanConfig(CurrentConfig(speed_m_s=0.5, direction_rad=math.atan2(-0.3, 0.4)))
        current = Simulator(ocean=ocean)
    else:
        current = Simulator(current_ned_m_s=c)
    still = Simulator()
    yaw = 0.3
    rot = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0],
                    [0, 0, 1]])  # fmt: skip
    c_b = rot.T @ c
    still.reset(euler_rad=(0, 0, yaw), nu=(2, 0, 0, 0, 0, 0), thrust_n=400)
    current.reset(euler_rad=(0, 0, yaw), nu=(2 + c_b[0], c_b[1], 0, 0, 0, 0), thrust_n=400)
    worst = 0.0
    for k in range(600):  # 60 s: rudder and stern-plane steps
        command = (0.2 if k < 300 else -0.1, 0.05, 600.0)
        for sim in (still, current):
            sim.set_command(*command)
            sim.step()
        a, b = still.state(), current.state()
        worst = max(worst, float(np.abs(b.position_ned_m - c * b.time_s - a.position_ned_m).max()))
        r = current.data.xmat[current._body].reshape(3, 3)
        np.testing.assert_allclose(b.euler_rad, a.euler_rad, atol=1e-8)
        np.testing.assert_allclose(b.nu[:3] - r.T @ c, a.nu[:3], atol=1e-8)
    assert worst < 1e-6, worst


def test_unpowered_neutral_hull_drifts_with_the_current():
    """At rest in a current c along the body axis, surge obeys (m - X_udot) u_r' =
    C_Xuu u_r |u_r|: u_r(t) = -c / (1 + k c t), x(t) = c t - ln(1 + k c t) / k,
    k = -C_Xuu / (m - X_udot) (closed form)."""
    c = 0.5
    sim = Simulator(ocean=OceanConfig(CurrentConfig(speed_m_s=c)))
    sim.reset(position_ned_m=(0, 0, 10))
    p = sim.params
    k = -p["C_Xuu"] / p["m_minus_X_udot_kg"]
    for _ in range(3000):  # 300 s
        sim.step()
    s = sim.state()
    t = s.time_s
    assert s.nu[0] - c == pytest.approx(-c / (1 + k * c * t), abs=1e-5)
    assert s.position_ned_m[0] == pytest.approx(c * t - math.log(1 + k * c * t) / k, abs=1e-4)
    assert abs(s.position_ned_m[1]) < 1e-9 and abs(s.position_ned_m[2] - 10) < 1e-9


# ----------------------------------------------------------------------- Gauss-Markov
def test_gauss_markov_statistics_within_their_95_percent_intervals():
    """Sample mean, variance and correlation time of a long record against the stated
    values, with AR(1) large-sample variances (Bartlett): var(mean) = s^2 (1+phi)/(N(1-phi)),
    var(s^2) = 2 s^4 (1+phi^2)/(N(1-phi^2)), var(phi_hat) = (1-phi^2)/N."""
    mean, sigma, tau, dt, n = 0.3, 0.05, 20.0, 1.0, 200_000
    process = GaussMarkov(mean, sigma, tau)
    ocean = Ocean(OceanConfig(CurrentConfig(speed_m_s=mean, speed_process=process), seed=7), G)
    x = np.empty(n)
    for i in range(n):
        ocean.advance(dt)
        x[i] = math.hypot(ocean.base[0], ocean.base[1])
    phi = math.exp(-dt / tau)
    z = 1.959964
    half_mean = z * sigma * math.sqrt((1 + phi) / (n * (1 - phi)))
    assert abs(x.mean() - mean) < half_mean
    half_var = z * sigma**2 * math.sqrt(2 * (1 + phi**2) / (n * (1 - phi**2)))
    assert abs(x.var() - sigma**2) < half_var
    d = x - x.mean()
    phi_hat = float(d[1:] @ d[:-1] / (d @ d))
    half_phi = z * math.sqrt((1 - phi**2) / n)
    lo, hi = -dt / math.log(phi - half_phi), -dt / math.log(phi + half_phi)
    assert lo < -dt / math.log(phi_hat) < hi
    # seeded: the same seed gives the same record; reset restarts it
    ocean.reset()
    again = [ocean.advance(dt) or math.hypot(*ocean.base[:2]) for _ in range(5)]
    np.testing.assert_array_equal(again, x[:5])


def test_gauss_markov_bounds_and_bad_parameters():
    g = GaussMarkov(0.2, 1.0, 5.0, low=0.0, high=0.4)
    rng = np.random.default_rng(0)
    v = 0.2
    values = []
    for _ in range(1000):
        v = g.step(v, 1.0, rng)
        values.append(v)
    assert min(values) >= 0.0 and max(values) <= 0.4
    with pytest.raises(ConfigError, match="correlation_time_s"):
        GaussMarkov(0.0, 1.0, 0.0)
    with pytest.raises(ConfigError, match="low <= mean"):
        GaussMarkov(1.0, 1.0, 5.0, low=0.0, high=0.5)


def test_gauss_markov_current_reaches_the_hull_and_restarts_with_the_run():
    ocean = OceanConfig(
        CurrentConfig(speed_m_s=0.3, speed_process=GaussMarkov(0.3, 0.1, 10.0),
                      direction_process=GaussMarkov(1.0, 0.3, 10.0)), seed=3,
    )  # fmt: skip
    sim = Simulator(ocean=ocean)
    runs = []
    for _ in range(2):
        sim.reset(position_ned_m=(0, 0, 10))
        seen = []
        for _ in range(50):
            sim.step()
            seen.append(sim.water_velocity_ned_m_s().copy())
        runs.append((np.array(seen), sim.state().position_ned_m))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert np.std(runs[0][0][:, 0]) > 0.01  # it does vary


# ----------------------------------------------------------------------- profiles
def test_depth_profiles_and_gradient():
    power = CurrentConfig(speed_m_s=1.0, profile="power", exponent=1 / 7, reference_depth_m=40)
    f, _ = power.profile_factor(np.array([-1.0, 0.0, 20.0, 40.0, 50.0]))
    np.testing.assert_allclose(f, [1.0, 1.0, 0.5 ** (1 / 7), 0.0, 0.0])
    table = CurrentConfig(profile="table", table_depth_m=(0, 10, 30), table_factor=(1, 0.5, 0))
    f, df = table.profile_factor(np.array([5.0, 20.0, 40.0]))
    np.testing.assert_allclose(f, [0.75, 0.25, 0.0])
    np.testing.assert_allclose(df, [-0.05, -0.025, 0.0])
    grad = OceanConfig(CurrentConfig(speed_m_s=0.2, gradient_per_s=((0.0, 0.01), (0.0, 0.0))))
    velocity = Ocean(grad, G).water([0.0, 30.0, 5.0], 0.0)[0]
    np.testing.assert_allclose(velocity, [0.2 + 0.3, 0.0, 0.0])


@pytest.mark.parametrize(
    "config",
    [
        OceanConfig(),
        OceanConfig(CurrentConfig(speed_m_s=0.4, direction_rad=-2.1)),
        OceanConfig(CurrentConfig(speed_m_s=0.3, direction_rad=0.7,
                                  gradient_per_s=((0.001, -0.002), (0.003, 0.0005)))),
        OceanConfig(CurrentConfig(speed_m_s=0.5, profile="power", exponent=1 / 7,
                                  reference_depth_m=40)),
        OceanConfig(CurrentConfig(speed_m_s=0.2), WavesConfig(hs_m=1.5, tp_s=8.0)),
    ],
    ids=["still", "uniform", "gradient", "power", "waves"],
)  # fmt: skip
def test_water_velocity_is_the_first_value_of_water_bit_for_bit(config):
    ocean = Ocean(config, G, vertical_m_s=-0.05)
    rng = np.random.default_rng(3)
    for _ in range(200):
        p = rng.uniform([-500, -500, -1], [500, 500, 60]).tolist()
        t_s = float(rng.uniform(0, 600))
        reference = ocean.water(np.array(p), t_s)[0]
        fast = ocean.water_velocity(p, t_s)
        assert type(fast) is list and np.array_equal(fast, reference)


# ----------------------------------------------------------------------- waves
def test_significant_height_of_the_sampled_elevation():
    """4 sqrt(m0) of a 3-hour elevation record at one point within 5 % of Hs."""
    hs = 2.0
    field = WaveField.from_config(WavesConfig(hs_m=hs, tp_s=8.0, gamma=3.3, components=50), G)
    t = np.arange(0.0, 3 * 3600.0, 0.25)
    phase = field.omega_rad_s[None, :] * t[:, None] - field.phase_rad
    eta = (field.amplitude_m * np.cos(-phase)).sum(axis=1)  # at the origin
    np.testing.assert_allclose(eta[:100], [field.elevation_m(0.0, 0.0, s) for s in t[:100]])
    assert 4 * math.sqrt(np.var(eta)) == pytest.approx(hs, rel=0.05)


@pytest.mark.parametrize("depth", [0.0, 3.0, 17.5])
def test_orbital_velocity_of_one_component(depth):
    """Deep-water Airy: |u| = omega a exp(-k d), in quadrature with the elevation; the C
    side gives the same water velocity."""
    a, omega, beta = 0.8, 2 * math.pi / 7.0, 0.6
    k = omega**2 / 9.81
    field = WaveField(*(np.array([x]) for x in (a, omega, k, beta, 0.3)))
    expected = omega * a * math.exp(-k * depth)
    times = np.linspace(0, 7.0, 71)
    vel = np.array([field.kinematics([10.0, -4.0, depth], s)[0] for s in times])
    np.testing.assert_allclose(np.linalg.norm(vel, axis=1), expected, rtol=1e-6, atol=0)
    horizontal = vel[:, 0] * math.cos(beta) + vel[:, 1] * math.sin(beta)
    eta = np.array([field.elevation_m(10.0, -4.0, s) for s in times])
    np.testing.assert_allclose(horizontal, omega * math.exp(-k * depth) * eta, atol=1e-12)
    ocean = Ocean(OceanConfig(waves=WavesConfig()), G, waves=field)
    sim = Simulator(ocean=OceanConfig(waves=WavesConfig()), backend="native")
    sim.ocean.waves = field
    native = native_hydro.NativeCallback(sim.params, sim.model, sim._body, sim._qvel_adr,
                                         sim._act_adr, (0, 0, 0), ocean)  # fmt: skip
    native.activate([0.0] * 6)
    for s in times[:10]:
        current_b, _, _ = native_hydro.ocean_wrench(np.eye(3), [10.0, -4.0, depth], s,
                                                    [0] * 6, 0, 0, 0, [0] * 6)  # fmt: skip
        np.testing.assert_allclose(current_b, field.kinematics([10.0, -4.0, depth], s)[0],
                                   rtol=1e-12, atol=1e-15)  # fmt: skip


def test_wave_forces_fade_below_half_a_wavelength():
    """Below lambda/2 the wave-induced wrench is under 5 % of its value at the surface
    (exp(-pi) = 4.3 % for one component)."""
    field = WaveField.from_config(WavesConfig(hs_m=2.0, tp_s=8.0, components=1), G)
    lam = 2 * math.pi / field.wavenumber_rad_m[0]
    ocean = Ocean(OceanConfig(waves=WavesConfig()), G, waves=field, displaced_mass_kg=2000.0)
    still = Ocean(OceanConfig(), G, displaced_mass_kg=2000.0)
    params = load_vehicle().params
    down = (0.0, 0.0, 1.0)
    nu = [2.0, 0, 0, 0, 0, 0]

    def wave_wrench(depth, t):
        out = []
        for o in (ocean, still):
            current_b, terms = o.terms(np.eye(3), [0, 0, depth], t)
            out.append(hydrodynamics.solver_wrench_from_state(
                params, nu, down, 0, 0, 400, current_b, (0,) * 6, terms))  # fmt: skip
        return np.abs(np.subtract(*out)).max()

    times = np.linspace(0, 8.0, 33)
    surface = max(wave_wrench(0.0, t) for t in times)
    deep = max(wave_wrench(lam / 2, t) for t in times)
    assert deep < 0.05 * surface


# ----------------------------------------------------------------------- free surface
def test_submerged_ellipsoid_fraction_against_a_sampled_volume():
    """Closed-form fraction and centroid against a Monte Carlo of a tilted ellipsoid."""
    rng = np.random.default_rng(1)
    s = rng.normal(size=(400_000, 3))
    s *= (rng.uniform(size=(len(s), 1)) ** (1 / 3)) / np.linalg.norm(s, axis=1, keepdims=True)
    x = s * np.array(HULL)
    down = np.array([0.3, -0.2, 0.9])
    down /= np.linalg.norm(down)
    h = 0.2
    below = x @ down >= -h  # points deeper than the surface, centre h below it
    fraction, centroid, _ = submerged_ellipsoid(HULL, down, h)
    assert fraction == pytest.approx(below.mean(), abs=3e-3)
    np.testing.assert_allclose(centroid, x[below].mean(axis=0), atol=5e-3)


@pytest.mark.parametrize("waves", [None, WavesConfig(hs_m=2.0, tp_s=8.0)], ids=["flat", "waves"])
def test_simulator_surface_readings_are_the_oceans_own(waves):
    """The simulator's per-step readings (floats, no elevation evaluated without waves) are
    the ocean's array functions at the hull's pose: fraction, elevation, water velocity."""
    sim = Simulator(ocean=OceanConfig(CurrentConfig(speed_m_s=0.3), waves, free_surface=True))
    ocean = sim.ocean
    rng = np.random.default_rng(11)
    for _ in range(50):
        euler = rng.uniform([-0.5, -0.7, -np.pi], [0.5, 0.7, np.pi])
        position = rng.uniform([-50, -50, -0.6], [50, 50, 0.6])
        sim.reset(position_ned_m=position, euler_rad=euler)
        sim.data.time = float(rng.uniform(0, 100))
        t_s = float(sim.data.time)
        rot = sim.data.xmat[sim._body].reshape(3, 3)
        eta = float(ocean.elevation_m(position[0], position[1], t_s))
        centre_depth = float(position[2]) + float(rot[2] @ HULL_CENTRE)
        fraction, _, _ = submerged_ellipsoid(HULL, rot[2], centre_depth + eta)
        assert sim.submerged_fraction() == fraction
        assert sim.surface_elevation_m(position[0], position[1]) == eta
        water = ocean.water(position, t_s)[0]
        assert np.array_equal(sim.water_velocity_ned_m_s(), water)
        assert sim.water_velocity_list() == water.tolist()


def test_free_surface_core_option_keeps_a_neutral_hull_in_the_water():
    """The stepping core's free surface (what ``auvsim sitl`` uses instead of a clamp): a
    neutral hull pushed up through the surface comes back to full submergence."""
    from auvsim.runs.core import Command, SteppingCore

    class Up:
        channels = ()

        def begin(self, core):
            pass

        def command(self, k, state, final):
            return Command(0.0, 0.0, 0.0)

        def after_step(self, state):
            pass

        def finish(self):
            return {}

    sim = Simulator()
    core = SteppingCore(sim, free_surface=True)
    core.reset()
    sim.reset(position_ned_m=(0, 0, 0.5), nu=(0, 0, -1.0, 0, 0, 0))
    record = core.run(Up(), 120.0, resume=True)
    assert record.metadata["surface_breaches"] >= 1
    assert sim.submerged_fraction() == 1.0
    assert sim.state().depth_m + HULL_CENTRE[2] >= HULL[2] - 1e-3
    # the recorded fraction is the one of each row's own state (the core reuses the value it
    # computed for the breach count): recomputed from the recorded pose
    from scipy.spatial.transform import Rotation

    rows = np.flatnonzero(record["submerged_fraction"] < 1.0)
    assert len(rows) >= 5
    for k in rows[:: max(1, len(rows) // 40)]:
        pose = [record[c][k] for c in ("yaw_rad", "pitch_rad", "roll_rad")]
        z_row = Rotation.from_euler("ZYX", pose).as_matrix()[2]
        p = np.array([record[c][k] for c in ("north_m", "east_m", "down_m")])
        want = sim.ocean.submerged(p, z_row, float(record["t_s"][k]))[0]
        assert record["submerged_fraction"][k] == pytest.approx(want, abs=1e-9)


# ----------------------------------------------------------------------- seafloor
def test_sinking_hull_rests_on_a_flat_floor_and_altitude(tmp_path):
    floor = 20.0
    c = hull_semi_axes(0.98)[2]
    sim = Simulator(vehicle_with_buoyancy(tmp_path, 0.98),
                    ocean=OceanConfig(seafloor=SeafloorConfig(depth_m=floor)))  # fmt: skip
    sim.reset(position_ned_m=(0, 0, 15.0))
    deepest = 0.0
    for _ in range(3000):
        sim.step()
        deepest = max(deepest, sim.state().depth_m)
        assert sim.altitude_m() == pytest.approx(floor - sim.state().depth_m, abs=1e-12)
    s = sim.state()
    keel = HULL_CENTRE[2] + c  # below the centre of gravity
    assert deepest + keel < floor + 0.02  # never through it (soft contact: < 2 cm)
    assert s.depth_m == pytest.approx(floor - keel, abs=0.02)
    assert np.abs(s.nu).max() < 1e-3
    assert sim.altitude_m((0, 0, 12.5)) == pytest.approx(7.5)


def _sloped_grid(tmp_path):
    north = np.linspace(-50.0, 50.0, 21)
    east = np.linspace(-30.0, 30.0, 13)
    depth = 30.0 + 0.1 * north[:, None] - 0.05 * east[None, :]  # a plane: exact for any
    path = tmp_path / "bathymetry.npz"  # triangulation
    np.savez(path, north_m=north, east_m=east, depth_m=depth)
    return path, lambda n, e: 30.0 + 0.1 * n - 0.05 * e


def test_bathymetry_grid_is_the_height_field_mujoco_collides_with(tmp_path):
    """Rays cast by MuJoCo onto the height field hit the grid's depth; a sinking hull rests
    on it; the altitude is the grid depth minus the sensor's depth."""
    path, depth = _sloped_grid(tmp_path)
    floor = Seafloor.from_config(SeafloorConfig(grid=path))
    sim = Simulator(vehicle_with_buoyancy(tmp_path, 0.98),
                    ocean=OceanConfig(seafloor=SeafloorConfig(grid=path)))  # fmt: skip
    geomid = np.array([-1], dtype=np.int32)
    for n, e in [(0.0, 0.0), (20.0, 10.0), (-35.0, -22.0), (41.0, 5.5)]:
        sim.reset(position_ned_m=(n, e, 0.0))
        distance = mujoco.mj_ray(sim.model, sim.data, np.array([n, e, -5.0]),
                                 np.array([0.0, 0.0, 1.0]), None, 1, sim._body, geomid)  # fmt: skip
        assert distance - 5.0 == pytest.approx(depth(n, e), abs=1e-6)
        assert float(floor.depth_at(n, e)) == pytest.approx(depth(n, e), abs=1e-12)
        assert altitude_m(floor, (n, e, 12.0)) == pytest.approx(depth(n, e) - 12.0, abs=1e-12)
    sim.reset(position_ned_m=(10.0, -10.0, 25.0))
    for _ in range(3000):
        sim.step()
    s = sim.state()
    under = depth(*s.position_ned_m[:2])
    assert s.depth_m < under  # above the bottom, resting on it (tilted with the slope)
    assert sim.altitude_m() == pytest.approx(under - s.depth_m, abs=1e-12)
    assert sim.altitude_m() < hull_semi_axes(0.98)[2] + 0.05
    assert np.abs(s.nu[:3]).max() < 0.05


def test_bad_bathymetry_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        Seafloor.from_config(SeafloorConfig(grid=tmp_path / "none.npz"))
    bad = tmp_path / "bad.npz"
    np.savez(bad, north_m=np.arange(3.0), east_m=np.arange(4.0), depth_m=np.ones((4, 3)))
    with pytest.raises(ConfigError, match="shape"):
        Seafloor.from_config(SeafloorConfig(grid=bad))
    np.savez(bad, north_m=np.arange(3.0), east_m=np.arange(4.0))
    with pytest.raises(ConfigError, match="missing array"):
        Seafloor.from_config(SeafloorConfig(grid=bad))


# ----------------------------------------------------------------------- C == Python
@pytest.mark.parametrize(
    "floor", [None, SeafloorConfig(30.0, contact=False)], ids=["deep", "floor"]
)
def test_native_ocean_terms_equal_the_python_twin(floor):
    ocean_cfg = OceanConfig(
        CurrentConfig(speed_m_s=0.4, direction_rad=0.7, profile="power", reference_depth_m=40,
                      gradient_per_s=((0.001, -0.002), (0.003, 0.0005))),
        WavesConfig(hs_m=2.0, tp_s=8.0, components=30, spreading=3.0), floor, free_surface=True,
        seed=2,
    )  # fmt: skip
    sim = Simulator(ocean=ocean_cfg, backend="native")
    ocean = sim.ocean
    native = native_hydro.NativeCallback(sim.params, sim.model, sim._body, sim._qvel_adr,
                                         sim._act_adr, (0, 0, 0), ocean)  # fmt: skip
    native.activate([0.0] * 6)
    rng = np.random.default_rng(5)
    from scipy.spatial.transform import Rotation

    for _ in range(200):
        rot = Rotation.from_euler("xyz", rng.uniform(-0.6, 0.6, 3)).as_matrix()
        pos = [*rng.uniform(-100, 100, 2), rng.uniform(-1.0, 45.0)]
        vel = rng.uniform(-2, 2, 3)
        qv = [*vel, *rng.uniform(-0.3, 0.3, 3)]
        t = rng.uniform(0, 500)
        ext = rng.uniform(-50, 50, 6)
        fins = rng.uniform(-0.5, 0.5, 2)
        cb, terms, wrench = native_hydro.ocean_wrench(rot, pos, t, qv, *fins, 500.0, ext)
        current_b, py_terms = ocean.terms(rot, pos, t)
        np.testing.assert_allclose(cb, current_b, rtol=1e-10, atol=1e-12)
        flat = [*py_terms.accel, *py_terms.fk, py_terms.fraction, *py_terms.cb,
                py_terms.heave_damping, py_terms.pitch_damping]  # fmt: skip
        np.testing.assert_allclose(terms, flat, rtol=1e-10, atol=1e-10)
        nu = [*(rot.T @ vel), *qv[3:]]
        py = hydrodynamics.solver_wrench_from_state(
            sim.params, nu, rot[2], *fins, 500.0, current_b, ext, py_terms
        )
        np.testing.assert_allclose(wrench, py, rtol=1e-9, atol=1e-7)


def test_native_and_python_runs_agree_with_the_whole_ocean(tmp_path):
    path, _ = _sloped_grid(tmp_path)
    cfg = OceanConfig(
        CurrentConfig(speed_m_s=0.3, speed_process=GaussMarkov(0.3, 0.05, 30.0), profile="table",
                      table_depth_m=(0, 20, 40), table_factor=(1, 0.6, 0.1)),
        WavesConfig(hs_m=2.0, tp_s=8.0, components=20), SeafloorConfig(grid=path),
        free_surface=True, seed=1,
    )  # fmt: skip
    out = []
    for backend in ("native", "python"):
        sim = Simulator(ocean=cfg, backend=backend)
        sim.reset(position_ned_m=(0, 0, 1.0), nu=(2, 0, 0, 0, 0, 0), thrust_n=400)
        for _ in range(30):
            sim.set_command(0.1, -0.05, 400)
            sim.step()
        out.append(sim.state())
    np.testing.assert_allclose(out[0].position_ned_m, out[1].position_ned_m, atol=1e-9)
    np.testing.assert_allclose(out[0].nu, out[1].nu, atol=1e-9)


# ----------------------------------------------------------------------- scenario tables
def test_ocean_tables_parse_and_bad_input_names_the_key():
    text = """
[ocean]
seed = 4
free_surface = true
[ocean.current]
speed_m_s = 0.3
direction_deg = 90.0
profile = "power"
reference_depth_m = 40.0
[ocean.current.speed]
sigma = 0.05
correlation_time_s = 60.0
max = 1.0
[ocean.waves]
hs_m = 2.0
tp_s = 9.0
[ocean.seafloor]
depth_m = 40.0
"""
    s = parse_scenario(text)
    assert s.ocean.seed == 4 and s.ocean.free_surface
    assert s.ocean.current.direction_rad == pytest.approx(math.pi / 2)
    assert s.ocean.current.speed_process == GaussMarkov(0.3, 0.05, 60.0, 0.0, 1.0)
    assert s.ocean.waves.tp_s == 9.0 and s.ocean.seafloor.depth_m == 40.0
    assert parse_scenario("").ocean is None
    regular = parse_scenario('[ocean.waves]\nkind = "regular"\nheight_m = 1.0\nperiod_s = 9.0\n'
                             "direction_deg = 90.0").ocean.waves  # fmt: skip
    assert (regular.kind, regular.height_m, regular.period_s) == ("regular", 1.0, 9.0)
    assert regular.direction_rad == pytest.approx(math.pi / 2)
    field = WaveField.from_config(regular, G, water_depth_m=20.0)
    w, k = field.omega_rad_s[0], field.wavenumber_rad_m[0]
    assert (field.amplitude_m.tolist(), w) == ([0.5], 2 * math.pi / 9.0)  # one wave, a = H/2
    assert w**2 == pytest.approx(G * k * math.tanh(k * 20.0), rel=1e-13)
    for bad, match in [
        ('[ocean.current]\nprofile = "log"', r"\[ocean.current\] profile"),
        ("[ocean.current]\nexponent = 0.2", r"\[ocean.current\] exponent: only for profile"),
        ("[ocean.waves]\nhs_m = -1.0", r"\[ocean.waves\] hs_m"),
        ("[ocean.current]\nspeed_m_s = 2.0\n[ocean.current.speed]\nmax = 1.0",
         r"\[ocean.current.speed\] min"),
        ('[ocean.seafloor]\ngrid = "nothere.npz"', "not found"),
        ("[ocean]\nwavez = 1", "did you mean 'waves'"),
        ('[ocean.waves]\nkind = "regular"\nhs_m = 2.0', r"hs_m: only for kind 'spectrum'"),
        ("[ocean.waves]\nperiod_s = 9.0", r"period_s: only for kind 'regular'"),
        ('[ocean.waves]\nkind = "regular"\nperiod_s = 0.0', r"\[ocean.waves\] period_s"),
        ('[ocean.waves]\nkind = "swell"', r"\[ocean.waves\] kind"),
    ]:  # fmt: skip
        with pytest.raises(ConfigError, match=match):
            parse_scenario(bad)


# ----------------------------------------------------------------------- transect, drawing
def test_ocean_transect_scenario_runs_with_the_ocean_channels():
    """The shipped transect: the NHSF laws hold the 10 m deep line in the seaway; the record
    carries the water at the hull and the altitude (= 40 m floor - depth)."""
    from auvsim.runs.compose import run_scenario
    from auvsim.scenarios.scenario import load_scenario, with_duration

    scenario = load_scenario("ocean_transect")
    assert scenario.ocean.waves.hs_m == 2.0 and scenario.ocean.seafloor.depth_m == 40.0
    assert scenario.ocean.current.profile == "power"
    assert scenario.ocean.current.speed_process is not None
    record = run_scenario(with_duration(scenario, 60.0))
    np.testing.assert_allclose(record["altitude_m"], 40.0 - record["down_m"], atol=1e-12)
    assert np.abs(record["north_m"]).max() < 10.0  # cross track, current towards south
    assert np.abs(record["down_m"] - 10.0).max() < 3.0
    eta = record["surface_elevation_m"]
    assert 0.2 < np.std(eta) < 1.0  # Hs / 4 = 0.5 m
    # at 10 m the 1/7 profile gives 0.3 (3/4)^(1/7) = 0.288 m/s of mean current southward
    assert np.mean(record["water_north_m_s"]) == pytest.approx(-0.288, abs=0.1)


def test_rerun_draws_the_sea_surface_the_seafloor_and_the_current(tmp_path):
    from rerun.chunk import RrdReader

    from auvsim.physics.ocean import ocean_drawing
    from telemetry.rerun.geometry import grid_mesh, wave_elevation
    from telemetry.rerun.sink import save_recording

    field = WaveField.from_config(WavesConfig(components=10), G)
    north, east = np.array([0.0, 3.0, 7.0]), np.array([-1.0, 2.0])
    np.testing.assert_allclose(
        wave_elevation(field.packed(), north[:, None], east[None, :], 12.5),
        field.elevation_m(north[:, None], east[None, :], 12.5), atol=1e-12,
    )  # fmt: skip
    vertices, triangles = grid_mesh(north, east, np.ones((3, 2)))
    assert vertices.shape == (6, 3) and triangles.shape == (4, 3) and triangles.max() == 5
    ocean = Ocean(OceanConfig(waves=WavesConfig(components=10), seafloor=SeafloorConfig(30.0)),
                  G)  # fmt: skip
    drawing = ocean_drawing(ocean)
    t = np.arange(0.0, 5.0, 0.1)
    zero = 0 * t
    channels = {"t_s": t, "north_m": 2 * t, "east_m": zero, "down_m": zero + 5,
                "roll_rad": zero, "pitch_rad": zero, "yaw_rad": zero,
                "water_north_m_s": zero + 0.3, "water_east_m_s": zero,
                "water_down_m_s": zero}  # fmt: skip
    path = save_recording(channels, tmp_path / "ocean.rrd", ocean=drawing)
    seen = {}
    for chunk in RrdReader(path).stream():
        seen.setdefault(chunk.entity_path, []).append(chunk.is_static)
    assert all(seen["/world/seafloor"]) and not any(seen["/world/sea_surface"])
    assert not any(seen["/world/current"])


# ----------------------------------------------------------------------- campaigns, fleet
def test_campaign_samples_the_ocean_and_the_fleet_runs_it_as_the_single_vehicle(tmp_path):
    """Ocean parameters of a spec reach each run's ocean; the batched (fleet) run of a row
    equals its single-vehicle run (same compiled ocean code, same seeds)."""
    from auvsim.experiments.campaign import _batched, _single
    from auvsim.scenarios.campaign_spec import parse_campaign_spec, run_inputs, sample

    scenario = tmp_path / "steer.toml"
    scenario.write_text("[run]\nduration_s = 20.0\n[ocean]\nfree_surface = true\n"
                        "[ocean.current]\nspeed_m_s = 0.2\ndirection_deg = 90.0\n")  # fmt: skip
    spec, sc = parse_campaign_spec(
        'scenario = "steer.toml"\ndesign = "list"\n[parameters]\n'
        "wave_hs_m = { values = [1.0, 3.0] }\ncurrent_sigma_m_s = { values = [0.02, 0.1] }\n"
        "current_speed_m_s = { values = [0.1, 0.4] }\nocean_seed = { values = [1, 2] }\n",
        "spec", tmp_path,
    )  # fmt: skip
    rows = sample(spec)
    vehicle = load_vehicle()
    given = [run_inputs(r, sc, vehicle.params) for r in rows]
    assert [g.ocean.waves.hs_m for g in given] == [1.0, 3.0]
    assert [g.ocean.current.speed_process.sigma for g in given] == [0.02, 0.1]
    assert [g.ocean.current.speed_m_s for g in given] == [0.1, 0.4]
    assert [g.ocean.seed for g in given] == [1, 2] and given[0].ocean.free_surface
    assert all(g.ocean.uniform_current_ned_m_s is None for g in given)  # not uniform alone
    batched = _batched(rows, sc, vehicle, "spec", 1)
    for row, fleet_result in zip(rows, batched, strict=True):
        single = _single(row, sc, vehicle, "spec", 1)
        np.testing.assert_allclose(fleet_result["yaw_error_trace_rad"],
                                   single["yaw_error_trace_rad"], atol=1e-9)  # fmt: skip
    assert batched[0]["yaw_error_trace_rad"] != batched[1]["yaw_error_trace_rad"]


def test_native_waves_depend_on_position_and_time_only():
    """The compiled wave kernel evaluates phases exactly on a lattice and sums the rest as
    Taylor series (native_hydro.wave_lattice): a run is the same bit for bit whatever other
    evaluations happen in between (forward() after each control step, a far-away query),
    and equals the exact Python field to 1e-12 near the origin."""
    cfg = OceanConfig(
        CurrentConfig(speed_m_s=0.2), WavesConfig(hs_m=2.0, tp_s=7.0), free_surface=True
    )
    runs = []
    for meddle in (False, True):
        sim = Simulator(ocean=cfg, backend="native")
        sim.reset(position_ned_m=(0, 0, 1.0), nu=(2, 0, 0, 0, 0, 0), thrust_n=400)
        for k in range(200):
            sim.set_command(0.1 * math.sin(0.05 * k), -0.05, 400)
            sim.step()
            if meddle:
                sim.forward()
                with sim.hydrodynamics_installed():
                    native_hydro.ocean_wrench(np.eye(3), [500.0, -300.0, 3.0], 77.0, [0] * 6,
                                              0, 0, 0, [0] * 6)  # fmt: skip
        runs.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
    np.testing.assert_array_equal(runs[0], runs[1])
    sim._native.activate([0.0] * 6)
    rng = np.random.default_rng(2)
    for _ in range(300):
        p, t = [*rng.uniform(-5, 5, 2), rng.uniform(-0.5, 20)], float(rng.uniform(0, 5))
        current_b, terms, _ = native_hydro.ocean_wrench(np.eye(3), p, t, [0] * 6, 0, 0, 0, [0] * 6)
        velocity, accel = sim.ocean.water(p, t)
        np.testing.assert_allclose(current_b, velocity, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(terms[:3], accel, rtol=1e-12, atol=1e-14)
