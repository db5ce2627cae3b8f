"""Steering laws and speed hold evaluated for N vehicles at once.

:class:`PolynomialLaws` stacks N polynomial laws (NHSF of any Taylor order, or the linear
H∞ law as a degree-1 polynomial) on one union exponent matrix, so one numpy expression
evaluates every vehicle's rudder command: ``u_k = sat_k(sum_t C[k, t] prod_i x_ki^E[t, i])``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from auvsim.errors import ConfigError
from controllers.angles import wrap_angle
from controllers.base import LinearStateFeedback
from controllers.nhsf import NHSFController


class PolynomialLaws:
    """N stateless polynomial rudder laws, saturated per vehicle.

    Parameters
    ----------
    controllers : sequence of NHSFController or LinearStateFeedback, length N
        Vehicle k's law. NHSF laws wrap their angle component to (-pi, pi] first, as
        :class:`controllers.nhsf.NHSFController` does; linear ones use x as given.
    """

    def __init__(self, controllers: Sequence):
        rows, limits, wrap = [], [], []
        for k, c in enumerate(controllers):
            if isinstance(c, NHSFController):
                exps, coefs = c.law.exponents, c.law.coefs
                limits.append(c.limit_rad)
                wrap.append(-1 if c.yaw_index is None else c.yaw_index)
            elif isinstance(c, LinearStateFeedback):
                exps, coefs = np.eye(c.gain.size, dtype=np.int64), -c.gain
                limits.append(c.limit_rad)
                wrap.append(-1)
            else:
                raise ConfigError(
                    f"vehicle {k}: controller {type(c).__name__} cannot be evaluated for a "
                    "fleet (expected the nhsf or linear kind; afpid has internal state)"
                )
            rows.append((np.asarray(exps, dtype=np.int64), np.asarray(coefs, dtype=float)))
        if not rows:
            raise ConfigError("PolynomialLaws: expected at least one controller")
        nvars = {e.shape[1] for e, _ in rows}
        if len(nvars) != 1:
            raise ConfigError(f"PolynomialLaws: laws of different state sizes {sorted(nvars)}")
        union, inverse = np.unique(np.vstack([e for e, _ in rows]), axis=0, return_inverse=True)
        self.exponents = union
        self.coefs = np.zeros((len(rows), union.shape[0]))
        start = 0
        for k, (_, c) in enumerate(rows):
            np.add.at(self.coefs[k], inverse.ravel()[start : start + len(c)], c)
            start += len(c)
        self.limit_rad = np.asarray(limits, dtype=float)
        wrap = np.asarray(wrap)
        # (angle column, rows whose law wraps it): a slice when every law wraps the same one
        self._wrap_groups = [
            (int(i), slice(None) if np.all(wrap == i) else np.flatnonzero(wrap == i))
            for i in np.unique(wrap[wrap >= 0])
        ]
        self._max_power = int(union.max()) if union.size else 0
        self._columns = [self.exponents[:, i] for i in range(self.exponents.shape[1])]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Rudder commands [rad] for states ``x`` of shape (N, n)."""
        x = np.array(x, dtype=float)
        for index, rows in self._wrap_groups:
            x[rows, index] = wrap_angle(x[rows, index])
        # powers[k, i, p] = x_ki^p, then one gather per variable (no float pow per term)
        powers = np.empty((*x.shape, self._max_power + 1))
        powers[..., 0] = 1.0
        for p in range(1, self._max_power + 1):
            np.multiply(powers[..., p - 1], x, out=powers[..., p])
        mono = powers[:, 0, self._columns[0]]
        for i in range(1, x.shape[1]):
            mono *= powers[:, i, self._columns[i]]
        u = np.einsum("kt,kt->k", self.coefs, mono)
        return np.clip(u, -self.limit_rad, self.limit_rad)  # NaN stays NaN, as saturate()


class SpeedHolds:
    """``thrust_k = clip(trim_k + gain (u_d,k - u_k))`` for N vehicles, as
    :class:`controllers.speed.SpeedHold` [N]."""

    def __init__(
        self, speed_m_s, trim_thrust_n, gain_n_per_m_s=500.0, thrust_range_n=(-500.0, 1500.0)
    ):
        self.speed_m_s = np.asarray(speed_m_s, dtype=float)
        self.trim_thrust_n = np.asarray(trim_thrust_n, dtype=float)
        self.gain_n_per_m_s = float(gain_n_per_m_s)
        self.thrust_range_n = thrust_range_n

    def __call__(self, surge_m_s: np.ndarray) -> np.ndarray:
        thrust = self.trim_thrust_n + self.gain_n_per_m_s * (self.speed_m_s - surge_m_s)
        return np.clip(thrust, *self.thrust_range_n)
