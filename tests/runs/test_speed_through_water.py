"""Speed held through the water (issue 29 item 8), and still water as it was.

The reference is Galilean invariance: in a uniform current c the hull's forces depend on its
attitude and its velocity relative to the water only, and the laws get that relative velocity
(``VehicleState.nu_water``), the yaw and a yaw schedule of time. So seen from the water the
closed loop in the current *is* the still-water closed loop: the same yaw history, the same
velocities through the water, positions p_c(t) = p_0(t) + c t. The two runs compute it along
different roundings (a ground velocity of 2.3 m/s, not 2), nothing else.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from auvsim.physics.ocean import CurrentConfig, OceanConfig
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import scenario_controllers
from auvsim.runs.fleet import VehicleSetup, run_fleet
from auvsim.scenarios.scenario import load_scenario

SPEED_M_S, TOWARDS_RAD = 0.3, math.radians(60.0)  # across and along the turns of `steering`
CURRENT = SPEED_M_S * np.array([math.cos(TOWARDS_RAD), math.sin(TOWARDS_RAD), 0.0])
#: Rounding only: the closed loop is stable (a difference of 1e-16 per step does not grow);
#: measured 3e-16 rad in yaw, 1e-15 m/s in velocity, 4e-14 m in position over 120 s.
ANGLE_TOL_RAD, VELOCITY_TOL_M_S, POSITION_TOL_M = 1e-11, 1e-11, 1e-9


def _steering(duration_s: float = 120.0):
    sc = load_scenario("steering")  # the paper's yaw steps with its w1, w2 noise
    return replace(sc, run=replace(sc.run, duration_s=duration_s))


def _in_current(sc):
    return replace(sc, ocean=OceanConfig(CurrentConfig(speed_m_s=SPEED_M_S,
                                                       direction_rad=TOWARDS_RAD)))  # fmt: skip


def _through_water(record) -> np.ndarray:
    """Each row's (u, v, w) less the current in body axes (from the recorded attitude)."""
    roll, pitch, yaw = (np.asarray(record[c]) for c in ("roll_rad", "pitch_rad", "yaw_rad"))
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), \
        np.cos(yaw), np.sin(yaw)  # fmt: skip
    rot = np.array([  # Fossen's ZYX rotation body -> NED, row by row
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])  # fmt: skip
    velocity = np.column_stack([np.asarray(record[c]) for c in ("u_m_s", "v_m_s", "w_m_s")])
    return velocity - np.einsum("jik,j->ki", rot, CURRENT)


def _assert_seen_from_the_water(still, current, t_s):
    np.testing.assert_allclose(current["yaw_rad"], still["yaw_rad"], rtol=0, atol=ANGLE_TOL_RAD)
    np.testing.assert_allclose(current["rudder_rad"], still["rudder_rad"], rtol=0,
                               atol=ANGLE_TOL_RAD)  # fmt: skip
    np.testing.assert_allclose(_through_water(current), _through_water_still(still), rtol=0,
                               atol=VELOCITY_TOL_M_S)  # fmt: skip
    for i, channel in enumerate(("north_m", "east_m", "down_m")):
        drifted = np.asarray(still[channel]) + CURRENT[i] * t_s
        np.testing.assert_allclose(current[channel], drifted, rtol=0, atol=POSITION_TOL_M)


def _through_water_still(record) -> np.ndarray:
    return np.column_stack([np.asarray(record[c]) for c in ("u_m_s", "v_m_s", "w_m_s")])


@pytest.mark.parametrize("backend", ["native", "python"])
def test_closed_loop_in_a_uniform_current_is_the_still_water_loop_seen_from_the_water(backend):
    sc = _steering(120.0 if backend == "native" else 30.0)
    runs = []
    for scenario in (sc, _in_current(sc)):
        sim = Simulator(load_vehicle(), ocean=scenario.ocean, backend=backend)
        runs.append(run_scenario(scenario, sim=sim))
    still, current = runs
    t_s = np.asarray(still["t_s"])
    assert np.ptp(np.asarray(still["yaw_rad"])) > 0.5  # it turns (the paper's steps)
    _assert_seen_from_the_water(still, current, t_s)
    u_water = _through_water(current)[:, 0]
    # held through the water, 2 m/s but the turns' dip (as in still water); the law held it
    # over ground before, 1.84-1.90 m/s through the water in this current
    assert np.abs(u_water - 2.0).max() < 0.05
    # ... and over ground it is not: the current's along-track part is in it
    assert np.abs(np.asarray(current["u_m_s"]) - np.asarray(still["u_m_s"])).max() > 0.1


def test_the_fleet_holds_speed_through_the_water_as_the_single_vehicle():
    sc = _steering(60.0)
    vehicle = load_vehicle()
    law, _ = scenario_controllers(sc, vehicle.params)
    kinds = [{}, {"current_ned_m_s": tuple(CURRENT)}, {"ocean": _in_current(sc).ocean}]
    setups = [VehicleSetup(vehicle.params, law, 3, **kind) for kind in kinds]
    still, constant, ocean = run_fleet(setups, sc, vehicle, record=True).records
    t_s = np.asarray(still["t_s"])
    for current in (constant, ocean):  # a fleet's uniform current is an ocean current
        _assert_seen_from_the_water(still, current, t_s)
    single = run_scenario(replace(_in_current(sc), run=replace(sc.run, seed=3)))
    for channel in ("yaw_rad", "north_m", "east_m", "u_m_s", "v_m_s"):  # fleet = single
        np.testing.assert_allclose(ocean[channel], single[channel], rtol=0, atol=1e-9)


#: Still water is the combo branch's (831be29, before the speed through the water), bit for
#: bit: the last row of 60 s runs there, printed with repr (channels north, east, down [m],
#: yaw [rad], u, v [m/s], rudder [rad]). The same comparison channel by channel over ten
#: shipped scenarios and a fleet of three found 370 of 370 arrays identical.
STILL_WATER_60_S = {
    ("steering", "native"): (106.45581733221105, 52.960120500208305, 7.03398048547852e-14,
                             0.5238730434236502, 1.999999474934592, -0.00026765424133623483,
                             0.0001706963963515047),
    ("steering", "python"): (106.45581733221105, 52.960120500208305, 7.091399917649804e-14,
                             0.5238730434236502, 1.999999474934592, -0.00026765424133623483,
                             0.0001706963963514922),
    ("path_circle", "native"): (91.85831262738373, 48.57769176259419, 30.0, 2.260001093574038,
                                1.901477210470563, -0.2995760558035895, 0.19302165571747343),
    ("path_helix", "native"): (60.00232886768281, 63.16064283807749, 6.492506485135045,
                               1.6818332840076526, 1.987759554468936, -0.11679534175101272,
                               0.05507989581996471),
}  # fmt: skip
LAST_ROW = ("north_m", "east_m", "down_m", "yaw_rad", "u_m_s", "v_m_s", "rudder_rad")


@pytest.mark.parametrize(("name", "backend"), list(STILL_WATER_60_S))
def test_still_water_is_bit_for_bit_what_it_was(name, backend):
    sc = load_scenario(name)
    sc = replace(sc, run=replace(sc.run, duration_s=60.0))
    sim = Simulator(load_vehicle(), timestep_s=sc.run.timestep_s,
                    control_period_s=sc.run.control_period_s, backend=backend)  # fmt: skip
    record = run_scenario(sc, sim=sim)
    assert tuple(float(record[c][-1]) for c in LAST_ROW) == STILL_WATER_60_S[name, backend]


# ----------------------------------------------------------------------- one current
def test_a_campaign_rows_current_is_the_oceans_current():
    from auvsim.scenarios.campaign_spec import run_inputs

    sc, nominal = load_scenario("steering"), load_vehicle().params  # no [ocean]
    given = run_inputs({"run": 0, "noise_seed": 0, "current_speed_m_s": 0.3,
                        "current_direction_deg": 60.0}, sc, nominal)  # fmt: skip
    assert given.ocean == _in_current(sc).ocean  # uniform 0.3 m/s towards 60 deg
    # with a Gauss-Markov speed of its own the row's speed is the process's mean (it was
    # lost before: a constant current of 0 beside an ocean current of mean 0)
    given = run_inputs({"run": 0, "noise_seed": 0, "current_speed_m_s": 0.3,
                        "current_sigma_m_s": 0.05}, sc, nominal)  # fmt: skip
    assert given.ocean.current.speed_process.mean == 0.3
    assert given.ocean.current.speed_process.sigma == 0.05
    assert run_inputs({"run": 0, "noise_seed": 0, "current_speed_m_s": 0.0}, sc,
                      nominal).ocean is None  # fmt: skip


def test_a_simulators_constant_current_is_an_ocean_current():
    sim = Simulator(current_ned_m_s=tuple(CURRENT))
    assert sim.ocean.config.current == _in_current(load_scenario("steering")).ocean.current
    np.testing.assert_allclose(sim.water_velocity_ned_m_s(), CURRENT, rtol=0, atol=1e-16)
    state = sim.reset(euler_rad=(0.0, 0.0, 0.4), nu=(2.0, 0, 0, 0, 0, 0), through_water=True)
    np.testing.assert_allclose(state.nu_water, [2.0, 0, 0, 0, 0, 0], rtol=0, atol=1e-15)
    yaw = 0.4  # over ground: 2 m/s ahead plus the current in body axes
    c_b = [CURRENT[0] * math.cos(yaw) + CURRENT[1] * math.sin(yaw),
           -CURRENT[0] * math.sin(yaw) + CURRENT[1] * math.cos(yaw)]  # fmt: skip
    np.testing.assert_allclose(state.nu[:2], [2.0 + c_b[0], c_b[1]], rtol=0, atol=1e-15)
    assert Simulator().reset(nu=(2.0, 0, 0, 0, 0, 0)).nu_water[0] == 2.0  # still water


def test_a_restarted_vehicle_starts_at_its_speed_through_the_water_of_time_0():
    """A Gauss-Markov current has wandered by the time a vehicle is restarted: its start
    must be made in the current of time 0 (where its restarted ocean is), so it starts at
    (2, 0, 0) m/s through the water, as it did at first; made in the wandered current it
    starts off by the wander."""
    from auvsim.physics.ocean import GaussMarkov
    from auvsim.runs.fleet import SteeringFleet

    sc = _steering(10.0)
    vehicle = load_vehicle()
    law, _ = scenario_controllers(sc, vehicle.params)
    current = CurrentConfig(speed_m_s=0.3, direction_rad=TOWARDS_RAD,
                            speed_process=GaussMarkov(0.3, 0.2, 1.0))  # fmt: skip
    setups = [VehicleSetup(vehicle.params, law, 3, ocean=OceanConfig(current, seed=4))]
    fleet = SteeringFleet(setups, sc, vehicle)
    start = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # u = the setup's speed, the rest 0
    np.testing.assert_allclose(fleet.observe().nu_water[0], start, rtol=0, atol=1e-12)
    for _ in range(40):  # 4 s: four correlation times
        fleet.observe()
        fleet.step(np.zeros(1))
    wandered = fleet.currents_ned_m_s([0], fleet.sim.state().position_ned_m)[0]
    assert np.linalg.norm(wandered[:2] - CURRENT[:2]) > 0.01  # it did wander
    fleet.restart([0])
    np.testing.assert_allclose(fleet.observe().nu_water[0], start, rtol=0, atol=1e-12)


def test_the_state_through_the_water_takes_every_component_of_a_current():
    """A uniform current with a vertical part, the hull yawed and pitched: ``nu_water`` is
    ``nu`` less the current in body axes, the rotation written out here (Fossen's ZYX)."""
    current = np.array([0.2, -0.3, 0.15])
    sim = Simulator(load_vehicle(), current_ned_m_s=current)
    yaw, pitch = math.radians(30.0), math.radians(10.0)
    state = sim.reset(euler_rad=(0.0, pitch, yaw), nu=(1.5, 0.1, -0.05, 0.0, 0.0, 0.0))
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    rot = np.array([[cy * cp, -sy, cy * sp], [sy * cp, cy, sy * sp], [-sp, 0.0, cp]])
    want = np.concatenate([np.array([1.5, 0.1, -0.05]) - rot.T @ current, np.zeros(3)])
    np.testing.assert_allclose(sim.state().nu_water, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(state.nu[:3], [1.5, 0.1, -0.05], rtol=0, atol=1e-12)
