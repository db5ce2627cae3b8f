"""The NHSF runtime controller and its factories for the steering and diving planes.

:class:`NHSFController` evaluates a synthesised polynomial law with numpy only (no sympy
per call), wraps the angle-error component to (-pi, pi] and saturates the output. The
factories build the plane's sympy model from the vehicle coefficients
(:mod:`controllers.planes`), expand and synthesise it (:mod:`controllers.hinf_synthesis`)
and cache the result on disk (:mod:`controllers.synthesis_cache`).

:class:`AugmentedNHSFController` runs a law synthesised on an augmented plane
(:func:`controllers.planes.with_integral`, :func:`controllers.planes.with_servo`): it keeps
the augmented states itself, from the plane's error state it is called with, so it plugs
into the same loop (``controller(t_s, x)``):

- the integral ``xi`` of the error state, ``xi_k = xi_{k-1} + (t_k - t_{k-1}) e_k``, with
  anti-windup by clamping: while the command is saturated and integrating would drive it
  further into the limit (``sign(K_i e) = sign(u)``, K_i the law's linear xi gain), xi is
  held;
- the fin angle ``delta`` of the servo model ``delta_dot = (u - delta) / tau`` under the
  held command: ``delta_k = u_{k-1} + (delta_{k-1} - u_{k-1}) exp(-(t_k - t_{k-1}) / tau)``
  (exact for a zero-order-held command: what MuJoCo's RK4 integrates for the fin servo).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from controllers import synthesis_cache
from controllers.angles import wrap_angle
from controllers.base import saturate
from controllers.hinf_synthesis import (
    SynthesisError,
    SynthesisResult,
    synthesize,
    taylor_model,
)
from controllers.planes import (
    INTEGRAL_WEIGHT,
    ODD_EPSILON,
    PlaneModel,
    diving_model,
    steering_model,
    with_integral,
    with_servo,
)
from controllers.polynomial import Polynomial

__all__ = [
    "AugmentedNHSFController",
    "NHSFController",
    "steering_controller",
    "diving_controller",
    "synthesize_plane",
]


class NHSFController:
    """``command = sat(u(x))`` for a polynomial law u (the paper's u_s, eq. 31a).

    Parameters
    ----------
    law : Polynomial
        u(x) in the plane's state (e.g. steering x = [v, r, psi - psi_d]) -> fin [rad].
    limit_rad : float
        Fin saturation [rad] (> 0).
    yaw_index : int or None
        Component of x that is an angle error, wrapped to (-pi, pi] before evaluation.

    Attributes
    ----------
    synthesis : SynthesisResult or None
        Set by the factories.
    """

    def __init__(self, law: Polynomial, limit_rad: float, yaw_index: int | None = 2):
        if not isinstance(law, Polynomial):
            raise TypeError(f"law: expected a Polynomial, got {type(law).__name__}")
        if not (math.isfinite(limit_rad) and limit_rad > 0):
            raise SynthesisError(f"limit_rad = {limit_rad!r}: expected a finite value > 0 rad")
        if yaw_index is not None and not 0 <= yaw_index < law.nvars:
            raise SynthesisError(f"yaw_index = {yaw_index}: expected None or 0..{law.nvars - 1}")
        self.law = law
        self.limit_rad = float(limit_rad)
        self.yaw_index = yaw_index
        self.synthesis: SynthesisResult | None = None
        self._evaluate = law.scalar_evaluator()
        self._nvars = law.nvars

    def __call__(self, t_s: float, x) -> float:
        # Scalar path (Polynomial.scalar_evaluator): the same bits as
        # saturate(law(x with its angle wrapped)), tests/controllers/test_law_fast_path.py.
        values = np.asarray(x, dtype=float).tolist()
        if len(values) != self._nvars:
            raise ValueError(f"x has {len(values)} components, expected {self._nvars}")
        if self.yaw_index is not None:
            values[self.yaw_index] = wrap_angle(values[self.yaw_index])
        return saturate(self._evaluate(values), self.limit_rad)

    def reset(self) -> None:
        """Stateless: nothing to forget."""


class AugmentedNHSFController:
    """``command = sat(u(x, xi, delta))`` of a law synthesised on an augmented plane.

    Parameters
    ----------
    law : Polynomial
        u over the augmented state ``[plant states..., xi?, delta?]`` -> fin command [rad].
    limit_rad : float
        Fin saturation [rad] (> 0).
    plane : controllers.planes.PlaneModel
        The augmented plane the law was synthesised on (indices of xi, delta; tau).
    integral_gain : float
        The law's linear coefficient of xi (sign used by the anti-windup); 0 without xi.

    Attributes
    ----------
    integral : float
        Current xi [error unit x s].
    fin_estimate_rad : float
        Current servo-model fin angle delta [rad].
    saturated_steps : int
        Control steps with the command at the limit since :meth:`reset`.
    synthesis : SynthesisResult or None
    """

    def __init__(self, law: Polynomial, limit_rad: float, plane: PlaneModel,
                 integral_gain: float = 0.0):  # fmt: skip
        if not isinstance(law, Polynomial):
            raise TypeError(f"law: expected a Polynomial, got {type(law).__name__}")
        if not (math.isfinite(limit_rad) and limit_rad > 0):
            raise SynthesisError(f"limit_rad = {limit_rad!r}: expected a finite value > 0 rad")
        if law.nvars != len(plane.symbols):
            raise SynthesisError(
                f"law has {law.nvars} variables, the plane {len(plane.symbols)} states"
            )
        self.law = law
        self.limit_rad = float(limit_rad)
        self.plane = plane
        self.yaw_index = plane.angle_index
        self.n_plant = plane.plant_states
        self.integral_gain = float(integral_gain)
        self.synthesis: SynthesisResult | None = None
        self._scalar_law = law.scalar_evaluator()  # the bits of law(z), without its table
        self.reset()

    def reset(self) -> None:
        """Integral and fin estimate to 0, time forgotten."""
        self.integral = 0.0
        self.fin_estimate_rad = 0.0
        self.saturated_steps = 0
        self._t_prev: float | None = None
        self._u_prev = 0.0

    def _evaluate(self, z: np.ndarray) -> float:
        return self._scalar_law(z)

    def __call__(self, t_s: float, x) -> float:
        plane = self.plane
        x = np.array(x, dtype=float)
        if x.shape != (self.n_plant,):
            raise SynthesisError(f"x: expected {self.n_plant} plant states, got {x.shape}")
        if self.yaw_index is not None:
            x[self.yaw_index] = wrap_angle(float(x[self.yaw_index]))
        dt = 0.0 if self._t_prev is None else float(t_s) - self._t_prev
        if dt < 0:
            raise SynthesisError(f"t_s = {t_s}: time went backwards (previous {self._t_prev})")
        self._t_prev = float(t_s)
        z = np.zeros(len(plane.symbols))
        z[: self.n_plant] = x
        if plane.servo_index is not None:
            decay = math.exp(-dt / plane.servo_tau_s)
            self.fin_estimate_rad = self._u_prev + (self.fin_estimate_rad - self._u_prev) * decay
            z[plane.servo_index] = self.fin_estimate_rad
        if plane.integral_index is not None:
            error = float(x[plane.integrated_index])
            held = self.integral
            z[plane.integral_index] = held + dt * error
            u = self._evaluate(z)
            if abs(u) >= self.limit_rad and self.integral_gain * error * u > 0:
                z[plane.integral_index] = held  # anti-windup: hold xi at the limit
                u = self._evaluate(z)
            self.integral = float(z[plane.integral_index])
        else:
            u = self._evaluate(z)
        command = saturate(u, self.limit_rad)
        self.saturated_steps += bool(abs(command) >= self.limit_rad)
        self._u_prev = command
        return command


def _plane_inputs(plane: PlaneModel, params, order: int, gamma: float) -> dict:
    """Everything the synthesis result depends on (the cache key's content)."""
    every = dict(getattr(params, "coefficients", {}))
    return {
        "synthesis_sources": synthesis_cache.source_digest(),
        "model": plane.key,
        "all_coefficients": every,
        "state_weights": list(plane.state_weights),
        "wsu": plane.wsu,
        "gamma": float(gamma),
        "order": int(order),
    }


def synthesize_plane(
    plane: PlaneModel, params, *, order: int, gamma: float, cache: bool = True
) -> SynthesisResult:
    """Expand and synthesise a plane model, through the disk cache when ``cache``.

    The plant is expanded to order ``order + 2`` and designed at ``order``, so the
    result's ``hji_residual`` (and ``hji``) measure the HJI of the truncated storage
    function against a plant that includes the first neglected Taylor terms.
    """
    inputs = _plane_inputs(plane, params, order, gamma)
    key = synthesis_cache.cache_key(inputs)
    if cache:
        stored = synthesis_cache.load(key)
        if stored is not None:
            try:
                result = SynthesisResult.from_dict(stored)
                result.info["cache"] = "hit"
                return result
            except (KeyError, TypeError, ValueError, IndexError) as exc:
                warnings.warn(
                    f"synthesis cache entry {key}: malformed ({exc!r}); re-synthesising",
                    stacklevel=2,
                )
    model = taylor_model(
        plane.f,
        plane.g1,
        plane.g2,
        plane.symbols,
        order + 2,  # the HJI residual then includes the first neglected Taylor terms
        state_weights=plane.state_weights,
        control_weights=plane.wsu,
        state_names=plane.state_names,
    )
    result = synthesize(model, gamma, order)
    result.info["cache"] = "miss" if cache else "off"
    result.info["key"] = key
    if cache:
        try:
            synthesis_cache.store(key, result.to_dict(), inputs)
        except OSError as exc:  # read-only or full disk: the result is still good
            warnings.warn(f"synthesis cache not written ({exc}); continuing", stacklevel=2)
    return result


def _controller(plane: PlaneModel, params, order, gamma, limit, cache):
    result = synthesize_plane(plane, params, order=order, gamma=gamma, cache=cache)
    if plane.integral_index is None and plane.servo_index is None:
        controller = NHSFController(result.u[0], limit, plane.angle_index)
    else:
        gain = np.atleast_2d(result.linear_gain)[0]
        k_i = float(gain[plane.integral_index]) if plane.integral_index is not None else 0.0
        controller = AugmentedNHSFController(result.u[0], limit, plane, k_i)
    controller.synthesis = result
    return controller


def _augmented(plane: PlaneModel, integral, integral_weight, servo_tau_s) -> PlaneModel:
    """The plane with integral action (``integral``) and/or the servo (``servo_tau_s``)."""
    if integral:
        plane = with_integral(plane, integral_weight)
    if servo_tau_s is not None:
        plane = with_servo(plane, servo_tau_s)
    return plane


def _plane_controller(
    plane_model,
    params,
    *,
    speed_m_s: float = 2.0,
    order: int = 2,
    wsu: float = 1.0,
    gamma: float = 1.0,
    fin_limit_rad: float = math.radians(45),
    cache: bool = True,
    integral: bool = False,
    integral_weight: float = INTEGRAL_WEIGHT,
    servo_tau_s: float | None = None,
    abs_terms: str = "square",
    abs_epsilon: float = ODD_EPSILON,
):
    """The NHSF law of ``plane_model`` (:func:`steering_model` or :func:`diving_model`) with
    the options of :func:`steering_controller`."""
    plane = plane_model(
        params, speed_m_s=speed_m_s, wsu=wsu, abs_terms=abs_terms, abs_epsilon=abs_epsilon
    )
    _weights_ok(wsu)
    plane = _augmented(plane, integral, integral_weight, servo_tau_s)
    return _controller(plane, params, order, gamma, fin_limit_rad, cache)


def steering_controller(params, **options):
    """NHSF rudder law for x = [v, r, psi - psi_d] (paper §4: order 2, W_su = 1, gamma = 1).

    ``.synthesis`` holds theta, linear_gain (u[1] = linear_gain @ x), gamma_min, the storage
    terms, the HJI residual and the closed-loop eigenvalues.

    Options (keywords; the defaults give the paper's law): ``speed_m_s`` [m/s] = 2.0,
    ``order`` = 2, ``wsu`` = 1.0, ``gamma`` = 1.0, ``fin_limit_rad`` = 45 deg, ``cache`` = True
    (the synthesis cache, :mod:`controllers.synthesis_cache`).

    Options beyond the paper (issue 19; all off by default): ``integral`` = False adds xi =
    integral of (psi - psi_d) [rad s] with weight ``integral_weight`` = ``INTEGRAL_WEIGHT``
    (:func:`controllers.planes.with_integral`); ``servo_tau_s`` [s] = None puts the fin servo
    in the model (:func:`controllers.planes.with_servo`); ``abs_terms`` = "square" /
    ``abs_epsilon`` = ``ODD_EPSILON`` choose the expansion of v|v|, r|r|
    (:mod:`controllers.planes`). With either augmentation the law is an
    :class:`AugmentedNHSFController`, otherwise an :class:`NHSFController`.

    Raises
    ------
    SynthesisError
        Bad order/weights/gamma (gamma below gamma_min names it).
    TypeError
        An unknown option.
    """
    return _plane_controller(steering_model, params, **options)


def diving_controller(params, **options):
    """NHSF stern-plane law for x = [w, q, theta, z - z_d] (m/s, rad/s, rad, m).

    The options are those of :func:`steering_controller`; the integral state is xi =
    integral of (z - z_d) [m s].
    """
    return _plane_controller(diving_model, params, **options)


def _weights_ok(wsu) -> None:
    if not (isinstance(wsu, (int, float)) and math.isfinite(wsu) and wsu > 0):
        raise SynthesisError(f"wsu = {wsu!r}: expected a finite control weight > 0")
