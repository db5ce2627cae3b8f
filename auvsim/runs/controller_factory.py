"""The controllers a scenario's ``[controller] kind`` names: one factory for every run.

* ``"nhsf"``: the synthesised nonlinear H-infinity laws of :mod:`controllers.nhsf`
  (steering, and diving for a 3-D path) of Taylor order ``order``; with the options beyond
  the paper (``integral``, ``servo_in_model``, ``abs_terms``:
  :attr:`auvsim.scenarios.scenario.ControllerConfig.beyond_paper`) for both planes.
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
  cross-track error on the straight path (measured, see tests/runs/test_path_following.py).
* ``"python"``: the user's own law, by import path: ``factory = "package.module:function"``
  (or ``auvsim run --controller package.module:function``, :func:`with_controller_factory`)
  is imported and called as ``factory(params, scenario)``; it returns the steering
  :class:`controllers.base.Controller` or the pair ``(steering, depth)`` (the signature is
  documented in :mod:`controllers.base`). :func:`load_factory` and
  :func:`python_controllers` raise a ConfigError naming the key or option for a reference
  without ``:``, a module that cannot be found, a missing attribute, one that is not
  callable, and a factory that returns something other than a Controller.

Every controller is called as ``controller(t_s, x)`` (see :mod:`auvsim.runs.loop`); the
depth controller is ``None`` unless the scenario's path leaves depth 0.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from auvsim.errors import ConfigError
from auvsim.scenarios.scenario import ControllerConfig, Scenario, parse_factory_reference
from controllers.afpid import INFANTE_DEPTH_DEFAULTS, INFANTE_YAW_DEFAULTS, AFPIDDepth, AFPIDYaw
from controllers.base import Controller, LinearStateFeedback
from controllers.paths import ReferencePath

#: Stand-in diving law u = -K x, x = [w, q, theta, z - z_d]: continuous LQR on the diving
#: block of ``auvsim.physics.linearize`` of model/infante.xml at u = 2 m/s, 30 m depth
#: (states w, q, pitch, down; input the stern-plane servo's output), Bryson weights
#: Q = diag(0, 0, 1/0.3², 1/2²) (0.3 rad pitch, 2 m depth), R = 1/(20°)². Recomputed by
#: tests/runs/test_path_following.py. Closed-loop poles with the 0.2 s servo (not in the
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


def is_3d(path: ReferencePath | None, n: int = 201) -> bool:
    """True if the path's depth is not identically 0 on its used range (needs depth control)."""
    if path is None:
        return False
    rng = path.s_range or (0.0, 1.0)
    return bool(np.any(np.abs(path.position(np.linspace(*rng, n))[:, 2]) > 1e-9))


_EXPECTED_FACTORY = "expected a function factory(params, scenario) -> Controller"
_EXPECTED_LAW = (
    "expected a Controller (callable as controller(t_s, x) -> float, with a reset() method; "
    "see controllers.base) or a pair (steering, depth)"
)


def load_factory(reference: str, field_name: str) -> Callable:
    """The controller factory named ``"package.module:function"``, imported.

    Parameters
    ----------
    reference : str
        ``"package.module:function"``; the function part may be dotted (``Class.create``).
    field_name : str
        The key or option that gave ``reference``, named in every error.

    Raises
    ------
    auvsim.errors.ConfigError
        No ``:``, the module (or a package on its path) not found, the attribute missing,
        or the attribute not callable. An import error raised inside the module for
        another module names that one; other errors of the user's module propagate as
        they are (its traceback points at its own code).
    """
    module_name, attribute = parse_factory_reference(reference, field_name)
    where = f"{field_name} = {reference!r}"
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        parts = module_name.split(".")
        if exc.name in {".".join(parts[:i]) for i in range(1, len(parts) + 1)}:
            raise ConfigError(
                f"{where}: no module named {exc.name!r} (is the folder that holds it on "
                "sys.path, e.g. in PYTHONPATH?)"
            ) from exc
        raise ConfigError(
            f"{where}: importing {module_name!r} failed: it imports {exc.name!r}, "
            "which cannot be found"
        ) from exc
    target = module
    for i, name in enumerate(attribute.split(".")):
        if not hasattr(target, name):
            owner = module_name if i == 0 else f"{module_name}:{'.'.join(attribute.split('.')[:i])}"
            names = [n for n in dir(target) if not n.startswith("_")]
            best = difflib.get_close_matches(name, names, n=1)
            hint = f"; did you mean {best[0]!r}?" if best else ""
            raise ConfigError(
                f"{where}: {owner!r} ({getattr(module, '__file__', None) or 'no file'}) has no "
                f"attribute {name!r}{hint}"
            )
        target = getattr(target, name)
    if not callable(target):
        raise ConfigError(
            f"{where}: {attribute!r} is a {type(target).__name__}, not callable; "
            f"{_EXPECTED_FACTORY}"
        )
    return target


def _is_controller(law) -> bool:
    return isinstance(law, Controller) and callable(law) and callable(law.reset)


def python_controllers(
    config: ControllerConfig, params, scenario: Scenario, *, depth: bool | None
) -> tuple[Controller, Controller | None]:
    """``(steering, depth or None)`` of the user's factory of a ``kind = "python"`` config.

    Parameters
    ----------
    config : ControllerConfig
        Kind ``"python"``, with ``factory`` set.
    params : auvsim.physics.vehicle.VehicleParams
        Handed to the factory.
    scenario : Scenario
        Handed to the factory.
    depth : bool or None
        The run needs a depth law (a 3-D path): the factory must return one. When False a
        returned depth law is not used; None: the depth law as returned (or None).

    Raises
    ------
    auvsim.errors.ConfigError
        See :func:`load_factory`; the factory's result is not a Controller or a pair of
        them; a depth law is needed and none was returned.
    """
    if config.kind != "python" or config.factory is None:
        raise ConfigError(
            f"[controller] kind = {config.kind!r}, factory = {config.factory!r}: expected "
            "kind 'python' with a factory"
        )
    where = f"{config.factory_field} = {config.factory!r}"
    factory = load_factory(config.factory, config.factory_field)
    result = factory(params, scenario)
    if isinstance(result, tuple | list):
        if len(result) != 2:
            raise ConfigError(f"{where}: the factory returned {len(result)} items; {_EXPECTED_LAW}")
        steering, depth_law = result
    else:
        steering, depth_law = result, None
    for law, plane in ((steering, "steering"), (depth_law, "depth")):
        if law is not None and not _is_controller(law):
            raise ConfigError(
                f"{where}: the factory's {plane} law is a {type(law).__name__}; {_EXPECTED_LAW}"
            )
    if steering is None:
        raise ConfigError(f"{where}: the factory returned no steering law; {_EXPECTED_LAW}")
    if depth and depth_law is None:
        raise ConfigError(
            f"{where}: the scenario's path leaves depth 0, so the factory must return the "
            "pair (steering, depth) with a depth law"
        )
    return steering, (depth_law if depth or depth is None else None)


def with_controller_factory(
    scenario: Scenario, reference: str | None, field_name: str = "--controller"
) -> Scenario:
    """``scenario`` with its ``[controller]`` replaced by kind ``"python"`` and the factory
    ``reference`` (``None``: unchanged). The reference is imported now, so that a bad one
    is reported against ``field_name`` before the run starts; the fin limit and the other
    ``[controller]`` keys stay the scenario's."""
    if reference is None:
        return scenario
    load_factory(reference, field_name)
    config = dataclasses.replace(
        scenario.controller, kind="python", factory=reference, factory_field=field_name
    )
    return dataclasses.replace(scenario, controller=config)


def controllers_for(
    config: ControllerConfig,
    params,
    speed_m_s: float,
    *,
    follows_path: bool,
    depth: bool,
    scenario: Scenario | None = None,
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
    scenario : Scenario, optional
        The run's scenario, handed to a ``kind = "python"`` factory (required for it).
    """
    if config.kind == "python":
        if scenario is None:
            raise ConfigError(
                f"{config.factory_field} = {config.factory!r}: a python controller factory "
                "needs the scenario (pass scenario=, or use scenario_controllers)"
            )
        return python_controllers(config, params, scenario, depth=depth)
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
        design.update(config.beyond_paper)
        steering = synthesised("steering", params, order=config.order, **design)
        diving = synthesised("diving", params, order=config.order, **design) if depth else None
        return steering, diving
    if config.kind == "linear":
        law = synthesised("steering", params, order=1, **design)
        steering = LinearStateFeedback(-np.asarray(law.synthesis.linear_gain), limit)
        return steering, LinearStateFeedback(DIVING_STANDIN_GAIN, limit) if depth else None
    raise ConfigError(
        f"[controller] kind = {config.kind!r}: expected nhsf, linear, afpid or python"
    )


def scenario_controllers(scenario: Scenario, params) -> tuple[Controller, Controller | None]:
    """``(steering, depth or None)`` of a scenario (depth only for a 3-D path)."""
    return controllers_for(
        scenario.controller, params, scenario.run.speed_m_s,
        follows_path=scenario.follows_path, depth=is_3d(scenario.path), scenario=scenario,
    )  # fmt: skip


@dataclass(frozen=True)
class Design:
    """The design inputs a vehicle can change in flight (its parameters): surge speed
    [m/s], Taylor order, W_su, gamma, fin limit [deg]."""

    speed_m_s: float
    order: int
    wsu: float
    gamma: float
    fin_limit_deg: float

    @property
    def fin_limit_rad(self) -> float:
        return math.radians(self.fin_limit_deg)


def design_laws(
    config: ControllerConfig,
    params,
    *,
    follows_path: bool = False,
    scenario: Scenario | None = None,
) -> Callable[[Design], tuple[Controller, Controller]]:
    """``laws(design) -> (steering, depth)``: the laws of ``config.kind`` for a design,
    what the ground-station vehicle builds at start and again when its parameters change.

    The design replaces ``config``'s order, W_su, gamma and fin limit (the beyond-the-paper
    options and a plug-in factory stay); the depth law is the kind's own, or the NHSF
    diving law where the kind has none (a plug-in factory that returns a steering law only).
    """

    def laws(design: Design) -> tuple[Controller, Controller]:
        c = dataclasses.replace(config, order=design.order, wsu=design.wsu, gamma=design.gamma,
                                fin_limit_deg=design.fin_limit_deg)  # fmt: skip
        if c.kind == "python":  # the factory's depth law if it gives one
            steering, depth = python_controllers(c, params, scenario, depth=None)
        else:
            steering, depth = controllers_for(c, params, design.speed_m_s,
                                              follows_path=follows_path, depth=True)  # fmt: skip
        if depth is None:
            depth = synthesised("diving", params, speed_m_s=design.speed_m_s, order=design.order,
                                wsu=design.wsu, gamma=design.gamma,
                                fin_limit_rad=c.fin_limit_rad)  # fmt: skip
        return steering, depth

    return laws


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
