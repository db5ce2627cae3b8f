"""The controllers a scenario's ``[controller] kind`` names: one factory for every run.

* ``"nhsf"``: the synthesised nonlinear H-infinity laws of :mod:`controllers.nhsf`
  (steering, and diving for a 3-D path) of Taylor order ``order``.
* ``"linear"``: the first-order (linear H-infinity) part of the steering law as a plain
  gain (paper eq. 29a for W_su = 1), and for a 3-D path an LQR stand-in for the depth law
  (:data:`DIVING_STANDIN_GAIN`; not the paper's controller).
* ``"afpid"``: the fuzzy self-tuning PID baseline, :class:`controllers.afpid.AFPIDYaw` and
  :class:`controllers.afpid.AFPIDDepth` with their INFANTE defaults and the scenario's fin
  limit. Its error rate ``ec`` follows the guidance: tracking a yaw schedule, whose psi_d
  is piecewise constant, ``ec = -r`` (no derivative kick at the steps); following a path,
  whose psi_d (eq. 26) moves with ``y_b/r`` and ``v``, ``ec`` is the backward difference
  of the error ``e = psi_d - psi`` (``z_d - z``), the PID's own definition. With ``-r`` on
  a path the yaw loop settles into a 22 s limit cycle of +-13° heading error and +-1.3 m
  cross-track error on the straight path (measured, see tests/test_path_following.py).

Every controller is called as ``controller(t_s, x)`` (see :mod:`auvsim.runs.loop`); the
depth controller is ``None`` unless the scenario's path leaves depth 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from auvsim.errors import ConfigError
from auvsim.scenarios.scenario import ControllerConfig, Scenario
from controllers.afpid import INFANTE_DEPTH_DEFAULTS, INFANTE_YAW_DEFAULTS, AFPIDDepth, AFPIDYaw
from controllers.base import Controller, LinearStateFeedback
from controllers.paths import Path

#: Stand-in diving law u = -K x, x = [w, q, theta, z - z_d]: continuous LQR on the diving
#: block of ``auvsim.physics.linearize`` of model/infante.xml at u = 2 m/s, 30 m depth
#: (states w, q, pitch, down; input the stern-plane servo's output), Bryson weights
#: Q = diag(0, 0, 1/0.3², 1/2²) (0.3 rad pitch, 2 m depth), R = 1/(20°)². Recomputed by
#: tests/test_path_following.py. Closed-loop poles with the 0.2 s servo (not in the
#: design): -4.59, -0.44 ± 0.34j, -0.55, -0.23 1/s. Positive stern plane pitches the nose
#: up, so a vehicle too deep (z - z_d > 0) gets a positive plane (K_z < 0).
DIVING_STANDIN_GAIN = (-0.0941, 1.3489, 1.5166, -0.1745)


def synthesised(plane: str, params, **design) -> Controller:
    """``controllers.nhsf.{plane}_controller(params, **design)``; a design that cannot be
    synthesised (γ below γ_min, bad weights) becomes a ConfigError naming [controller]."""
    from controllers import nhsf
    from controllers.hinf_synthesis import SynthesisError

    factory = {"steering": nhsf.steering_controller, "diving": nhsf.diving_controller}[plane]
    try:
        return factory(params, **design)
    except SynthesisError as exc:
        raise ConfigError(f"[controller] ({plane} plane): {exc}") from exc


def is_3d(path: Path | None, n: int = 201) -> bool:
    """True if the path's depth is not identically 0 on its used range (needs depth control)."""
    if path is None:
        return False
    rng = path.s_range or (0.0, 1.0)
    return bool(np.any(np.abs(path.position(np.linspace(*rng, n))[:, 2]) > 1e-9))


def controllers_for(
    config: ControllerConfig, params, speed_m_s: float, *, follows_path: bool, depth: bool
) -> tuple[Controller, Controller | None]:
    """``(steering, depth or None)`` of ``config.kind`` (see the module docstring).

    Parameters
    ----------
    config : ControllerConfig
        The scenario's ``[controller]``.
    params : auvsim.physics.vehicle.VehicleParams
        The model the laws are synthesised from.
    speed_m_s : float
        Design surge speed [m/s].
    follows_path : bool
        The guidance is a path (AFPID's ``ec`` is the error difference).
    depth : bool
        Build a depth controller too.
    """
    limit = config.fin_limit_rad
    design = dict(speed_m_s=speed_m_s, wsu=config.wsu, gamma=config.gamma, fin_limit_rad=limit)
    if config.kind == "afpid":
        derivative = "difference" if follows_path else "rate"
        steering = AFPIDYaw(
            dataclasses.replace(INFANTE_YAW_DEFAULTS, limit_rad=limit), derivative=derivative
        )
        depth_law = AFPIDDepth(
            dataclasses.replace(INFANTE_DEPTH_DEFAULTS, limit_rad=limit),
            speed_m_s=speed_m_s, derivative=derivative,
        ) if depth else None  # fmt: skip
        return steering, depth_law
    if config.kind == "nhsf":
        steering = synthesised("steering", params, order=config.order, **design)
        diving = synthesised("diving", params, order=config.order, **design) if depth else None
        return steering, diving
    if config.kind == "linear":
        law = synthesised("steering", params, order=1, **design)
        steering = LinearStateFeedback(-np.asarray(law.synthesis.linear_gain), limit)
        return steering, LinearStateFeedback(DIVING_STANDIN_GAIN, limit) if depth else None
    raise ConfigError(f"[controller] kind = {config.kind!r}: expected nhsf, linear or afpid")


def scenario_controllers(scenario: Scenario, params) -> tuple[Controller, Controller | None]:
    """``(steering, depth or None)`` of a scenario (depth only for a 3-D path)."""
    return controllers_for(
        scenario.controller, params, scenario.run.speed_m_s,
        follows_path=scenario.follows_path, depth=is_3d(scenario.path),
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
