"""Steering and depth controllers for path-following runs, by scenario ``[controller] kind``.

* ``"nhsf"``: the synthesised nonlinear H-infinity laws of :mod:`controllers.nhsf`
  (``steering_controller`` and ``diving_controller``), imported when first asked for.
* ``"afpid"``: the fuzzy self-tuning PID baseline, :class:`controllers.afpid.AFPIDYaw` and
  :class:`controllers.afpid.AFPIDDepth` with their INFANTE defaults (fin limit from the
  scenario) and ``derivative="difference"``: ``ec`` is the backward difference of the
  error ``e = psi_d - psi`` (``z_d - z``), the PID's own definition. The default
  ``"rate"`` (``ec = -r``) ignores ``d psi_d/dt``, which is not zero while following a
  path (psi_d of eq. 26 moves with ``y_b/r`` and ``v``); with it the yaw loop settles
  into a 22 s limit cycle of +-13° heading error and +-1.3 m cross-track error on the
  straight path (measured, see tests/test_path_following.py).
* ``"linear"``: stand-ins with the same call signature, :func:`linear_controllers`: the
  paper's first-order steering law eq. (29a) and an LQR diving law
  (:data:`DIVING_STANDIN_GAIN`). They are not the paper's controllers.

Both controllers are called as ``controller(t_s, x)`` (see :mod:`auvsim.runs.path_following`);
the depth controller is ``None`` for a 2-D path (constant depth 0, stern plane held at 0).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from auvsim.errors import ConfigError
from controllers.afpid import INFANTE_DEPTH_DEFAULTS, INFANTE_YAW_DEFAULTS, AFPIDDepth, AFPIDYaw
from controllers.base import Controller, LinearStateFeedback
from controllers.paths import Path

#: Paper eq. (29a), delta_r = -1.35 v + 1.95 r + 1.0 (psi - psi_d), written as u = -K x with
#: x = [v, r, psi - psi_d].
STEERING_STANDIN_GAIN = (1.35, -1.95, -1.0)

#: Stand-in diving law u = -K x, x = [w, q, theta, z - z_d]: continuous LQR on the diving
#: block of ``auvsim.physics.linearize`` of model/infante.xml at u = 2 m/s, 30 m depth (states w,
#: q, pitch, down; input the stern-plane servo's output), Bryson weights Q = diag(0, 0,
#: 1/0.3², 1/2²) (0.3 rad pitch, 2 m depth), R = 1/(20°)². Recomputed by
#: tests/test_path_following.py. Closed-loop poles with the 0.2 s servo (not in the design):
#: -4.59, -0.44 ± 0.34j, -0.55, -0.23 1/s. Positive stern plane pitches the nose up, so a
#: vehicle too deep (z - z_d > 0) gets a positive plane (K_z < 0).
DIVING_STANDIN_GAIN = (-0.0941, 1.3489, 1.5166, -0.1745)

CONTROLLER_KINDS = ("nhsf", "afpid", "linear")


def is_3d(path: Path, n: int = 201) -> bool:
    """True if the path's depth is not identically 0 on its used range (needs depth control)."""
    rng = path.s_range or (0.0, 1.0)
    return bool(np.any(np.abs(path.position(np.linspace(*rng, n))[:, 2]) > 1e-9))


def linear_controllers(fin_limit_rad: float = math.radians(45.0)):
    """Stand-ins ``(steering, depth)``: eq. (29a) and the LQR diving gain."""
    return (
        LinearStateFeedback(STEERING_STANDIN_GAIN, fin_limit_rad),
        LinearStateFeedback(DIVING_STANDIN_GAIN, fin_limit_rad),
    )


def afpid_controllers(
    speed_m_s: float = 2.0, fin_limit_rad: float = math.radians(45.0), derivative="difference"
):
    """AFPID ``(yaw, depth)`` with the INFANTE defaults, the given fin limit and ``ec``."""
    return (
        AFPIDYaw(
            dataclasses.replace(INFANTE_YAW_DEFAULTS, limit_rad=fin_limit_rad),
            derivative=derivative,
        ),
        AFPIDDepth(
            dataclasses.replace(INFANTE_DEPTH_DEFAULTS, limit_rad=fin_limit_rad),
            speed_m_s=speed_m_s,
            derivative=derivative,
        ),
    )


def nhsf_controllers(params, *, speed_m_s, order, wsu, gamma, fin_limit_rad):
    """NHSF ``(steering, diving)`` from :mod:`controllers.nhsf`."""
    from auvsim.experiments.steering import synthesised

    kw = dict(speed_m_s=speed_m_s, order=order, wsu=wsu, gamma=gamma, fin_limit_rad=fin_limit_rad)
    return synthesised("steering", params, **kw), synthesised("diving", params, **kw)


def controllers_for(kind: str, params, path: Path, *, speed_m_s: float, order: int = 2,
                    wsu: float = 1.0, gamma: float = 1.0,
                    fin_limit_rad: float = math.radians(45.0)):  # fmt: skip
    """``(steering, depth or None)`` of ``kind`` for ``path`` (depth only for a 3-D path)."""
    if kind == "nhsf":
        steering, depth = nhsf_controllers(
            params, speed_m_s=speed_m_s, order=order, wsu=wsu, gamma=gamma,
            fin_limit_rad=fin_limit_rad,
        )  # fmt: skip
    elif kind == "afpid":
        steering, depth = afpid_controllers(speed_m_s, fin_limit_rad)
    elif kind == "linear":
        steering, depth = linear_controllers(fin_limit_rad)
    else:
        raise ConfigError(f"[controller] kind = {kind!r}: expected one of {CONTROLLER_KINDS}")
    return steering, (depth if is_3d(path) else None)


def path_controllers(scenario, params) -> tuple[Controller, Controller | None]:
    """``(steering, depth)`` controllers for a :class:`auvsim.scenarios.path.PathScenario`."""
    c = scenario.controller
    return controllers_for(
        c.kind, params, scenario.path, speed_m_s=scenario.run.speed_m_s, order=c.order,
        wsu=c.wsu, gamma=c.gamma, fin_limit_rad=c.fin_limit_rad,
    )  # fmt: skip


def turn_feedforward(params, speed_m_s: float):
    """:class:`controllers.guidance.TurnFeedforward` of the steering plane at ``speed_m_s``,
    from the same sympy model the NHSF synthesis expands (its linear part)."""
    from controllers.guidance import TurnFeedforward
    from controllers.hinf_synthesis import linear_part, taylor_model
    from controllers.planes import steering_model

    plane = steering_model(params, speed_m_s)
    model = taylor_model(plane.f, plane.g1, plane.g2, plane.symbols, 1)
    f_mat, _, g2, _, _ = linear_part(model)
    return TurnFeedforward.from_linear_model(f_mat, g2[:, 0])
