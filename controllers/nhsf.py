"""The NHSF runtime controller and its factories for the steering and diving planes.

:class:`NHSFController` evaluates a synthesised polynomial law with numpy only (no sympy
per call), wraps the angle-error component to (-pi, pi] and saturates the output. The
factories build the plane's sympy model from the vehicle coefficients
(:mod:`controllers.planes`), expand and synthesise it (:mod:`controllers.hinf_synthesis`)
and cache the result on disk (:mod:`controllers.synthesis_cache`).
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
from controllers.planes import PlaneModel, diving_model, steering_model
from controllers.polynomial import Polynomial

__all__ = [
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

    def __call__(self, t_s: float, x) -> float:
        x = np.array(x, dtype=float)
        if self.yaw_index is not None:
            x[self.yaw_index] = wrap_angle(float(x[self.yaw_index]))
        return saturate(self.law(x), self.limit_rad)

    def reset(self) -> None:
        """Stateless: nothing to forget."""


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


def _controller(plane: PlaneModel, params, order, gamma, limit, cache) -> NHSFController:
    result = synthesize_plane(plane, params, order=order, gamma=gamma, cache=cache)
    controller = NHSFController(result.u[0], limit, plane.angle_index)
    controller.synthesis = result
    return controller


def steering_controller(
    params,
    *,
    speed_m_s: float = 2.0,
    order: int = 2,
    wsu: float = 1.0,
    gamma: float = 1.0,
    fin_limit_rad: float = math.radians(45),
    cache: bool = True,
) -> NHSFController:
    """NHSF rudder law for x = [v, r, psi - psi_d] (paper §4: order 2, W_su = 1, gamma = 1).

    ``.synthesis`` holds theta, linear_gain (u[1] = linear_gain @ x), gamma_min, the storage
    terms, the HJI residual and the closed-loop eigenvalues.

    Raises
    ------
    SynthesisError
        Bad order/weights/gamma (gamma below gamma_min names it).
    """
    plane = steering_model(params, speed_m_s=speed_m_s, wsu=wsu)
    _weights_ok(wsu)
    return _controller(plane, params, order, gamma, fin_limit_rad, cache)


def diving_controller(
    params,
    *,
    speed_m_s: float = 2.0,
    order: int = 2,
    wsu: float = 1.0,
    gamma: float = 1.0,
    fin_limit_rad: float = math.radians(45),
    cache: bool = True,
) -> NHSFController:
    """NHSF stern-plane law for x = [w, q, theta, z - z_d] (m/s, rad/s, rad, m)."""
    plane = diving_model(params, speed_m_s=speed_m_s, wsu=wsu)
    _weights_ok(wsu)
    return _controller(plane, params, order, gamma, fin_limit_rad, cache)


def _weights_ok(wsu) -> None:
    if not (isinstance(wsu, (int, float)) and math.isfinite(wsu) and wsu > 0):
        raise SynthesisError(f"wsu = {wsu!r}: expected a finite control weight > 0")
