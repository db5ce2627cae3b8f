"""The shipped PX4 airframe's heading gains against INFANTE's own linearised yaw dynamics.

PX4's STABILIZED yaw (uuv_att_control) is ``u = -UUV_YAW_P e_yaw - UUV_YAW_D r``; the fixed-wing
allocation puts u on the rudder 1:1 and auvsim turns output 1 into 45 deg of nose-right
rudder. The plant is ``physics.linearize.straight_flight`` at 2 m/s (docs/px4.md "Heading hold
(PX4)"), independent of PX4; the poles are those of the closed loop's characteristic
polynomial ``s den(s) + num(s) (D s + P)``.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import scipy.signal

from auvsim.physics.linearize import straight_flight
from telemetry.autopilots import PX4_AIRFRAME, PX4_MISSION_AIRFRAME

RUDDER_RAD_PER_OUTPUT = math.radians(45.0)


def _airframe_params(airframe=PX4_AIRFRAME) -> dict[str, float]:
    text = airframe.read_text()
    return {k: float(v) for k, v in re.findall(r"param set-default (\w+) (\S+)", text)}


@pytest.fixture(scope="module")
def yaw_plant():
    """(num, den) of yaw rate r [rad/s] over PX4's yaw output u (rudder = -45 deg u)."""
    lin = straight_flight(speed_m_s=2.0)
    idx = [lin.INDEX[n] for n in ("v", "r", "yaw", "rudder")]
    a = lin.a[np.ix_(idx, idx)]
    b = lin.b[idx][:, [0]]
    c = np.zeros((1, 4))
    c[0, 1] = 1.0
    num, den = scipy.signal.ss2tf(a, b, c, np.zeros((1, 1)))
    # The yaw state adds a pole at 0 and a zero at 0 (r does not depend on yaw): drop both.
    return -RUDDER_RAD_PER_OUTPUT * num[0][-3:-1], den[:-1]


def _poles(plant, p, d):
    num, den = plant
    return np.roots(np.polyadd(np.polymul([1.0, 0.0], den), np.polymul(num, [d, p])))


def test_the_hull_alone_is_directionally_unstable(yaw_plant):
    # The paper's +0.18 pole of the open-loop yaw dynamics at 2 m/s.
    assert np.roots(yaw_plant[1]).real.max() == pytest.approx(0.1795, abs=2e-3)


def test_shipped_yaw_gains_place_every_pole_well_damped(yaw_plant):
    params = _airframe_params()
    poles = _poles(yaw_plant, params["UUV_YAW_P"], params["UUV_YAW_D"])
    damping = min(-z.real / abs(z) for z in poles)
    assert poles.real.max() < -0.7 and damping >= 0.7, poles


def test_previous_gains_leave_the_slow_oscillation_the_run_showed(yaw_plant):
    # UUV_YAW_P 1, UUV_YAW_D 2 (the airframe before): -0.046 +- 0.24j, a 26 s oscillation
    # with damping 0.19 -- measured 57 s to settle after a yaw stick.
    poles = _poles(yaw_plant, 1.0, 2.0)
    slow = poles[np.argmax(poles.real)]
    assert -0.06 < slow.real < -0.03 and abs(slow.imag) == pytest.approx(0.242, abs=0.01)


#: fw_lat_lon_control's heading controller: lateral acceleration = gain x airspeed x sin(error
#: of the airspeed vector's direction) [rad/s] (PX4 src/lib/npfg/AirspeedDirectionController.hpp,
#: p_gain_, at 02e73e3b6f).
PX4_HEADING_GAIN_RAD_S = 0.8885
GRAVITY_M_S2 = 9.80665  # PX4's CONSTANTS_ONE_G


def _course_loop_poles(speed_m_s, p, d):
    """Closed-loop poles of rudder output u = -p chi - d r on the linearised hull, with the
    course chi = yaw + v / speed (the direction of the velocity, which PX4's fixed-wing
    heading controller steers; no wind), states v, r, yaw, rudder."""
    lin = straight_flight(speed_m_s=speed_m_s)
    idx = [lin.INDEX[n] for n in ("v", "r", "yaw", "rudder")]
    a = lin.a[np.ix_(idx, idx)]
    b = -RUDDER_RAD_PER_OUTPUT * lin.b[idx][:, [0]]
    return np.linalg.eigvals(a - b @ np.array([[p / speed_m_s, d, p, 0.0]]))


def _damping(poles):
    return min(-z.real / abs(z) for z in poles)


def test_mission_airframe_course_loop_is_stable_and_damped():
    """22002 (fixed-wing guidance): near the course the rudder output is -P chi - D r with
    P = FW_RLL_TO_YAW_FF FW_RR_FF / FW_R_TC x gain V / g (roll_sp = atan(a / g), the roll
    output fed to yaw) and D = FW_YR_P (the yaw-rate damper); P scales with the speed V.
    Stable with damping >= 0.5 at 2 m/s and >= 0.45 at 1.5 m/s (the hull slows in turns)."""
    fw = _airframe_params(PX4_MISSION_AIRFRAME)
    assert fw["FW_RR_P"] == 0.0 and fw["FW_RR_I"] == 0.0 and fw["FW_YR_FF"] == 0.0
    for speed, min_damping in ((2.0, 0.5), (1.5, 0.45)):
        p = fw["FW_RLL_TO_YAW_FF"] * fw["FW_RR_FF"] / fw["FW_R_TC"]
        p *= PX4_HEADING_GAIN_RAD_S * speed / GRAVITY_M_S2
        poles = _course_loop_poles(speed, p, fw["FW_YR_P"])
        assert poles.real.max() < -0.05 and _damping(poles) >= min_damping, (speed, p, poles)


def test_the_heading_gains_of_22001_ring_on_the_course():
    """22001's heading PD (P 6, D 4.6: damping 0.84 on the heading) closes on the course
    with damping 0.21 (-0.12 +- 0.56j): the sway the rudder makes is in the course, which is
    why 22002 has its own gains (measured: an 11-16 s oscillation and spins at the corners)."""
    uuv = _airframe_params()
    poles = _course_loop_poles(2.0, uuv["UUV_YAW_P"], uuv["UUV_YAW_D"])
    assert 0.15 < _damping(poles) < 0.25, poles
