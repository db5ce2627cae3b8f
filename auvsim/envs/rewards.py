"""The reward of every environment, defined once for one vehicle and for a fleet.

Per control step of length dt [s], the reward is minus the cost

    cost = (w_track e^2 + w_fin sum(delta^2) + w_rate sum(((delta - delta_prev) / dt)^2)) dt
           + w_energy thrust u dt / 1000

with e the task's tracking error at the new state (heading: wrap(psi - psi_d) [rad], true
yaw; depth: z - z_D [m]; path: sqrt(y_b/r^2 + (z - z_D)^2) [m]), delta the fin commands the
policy gave [rad], delta_prev those of the step before (the fins' state at the start of an
episode), thrust [N] and surge u [m/s] at the start of the step (propulsive work [kJ]).
An episode that ends early (terminated: divergence, envelope; not the path's end) also
costs what staying at the envelope's bound would have cost until its time limit,

    cost_end = w_track bound^2 (T_episode - t)

(bound: the task's envelope, :meth:`auvsim.envs.tasks.Task.bound`), so that leaving the
envelope early never pays better than staying inside it. The weights are the scenario's
``[env.reward]``
(:class:`auvsim.scenarios.env_table.RewardWeights`). The same arithmetic, elementwise, for a
scalar vehicle and for arrays over a fleet: the vector environment's rewards are the
single environments' bit for bit.
"""

from __future__ import annotations

import numpy as np

from auvsim.scenarios.env_table import RewardWeights

#: Terms of the cost, in ``info["cost_terms"]``.
TERMS = ("tracking", "fin", "fin_rate", "energy")


def cost_terms(error, fins, fins_prev, thrust_n, surge_m_s, dt_s: float,
               weights: RewardWeights, tracking_weight: float) -> tuple:  # fmt: skip
    """The four weighted cost terms (see the module docstring), each of ``error``'s shape.

    Parameters
    ----------
    error : float or numpy.ndarray, shape (N,)
        Tracking error at the new state [rad or m].
    fins, fins_prev : numpy.ndarray, shape (m,) or (N, m)
        Fin commands of this step and of the step before [rad].
    thrust_n, surge_m_s : float or numpy.ndarray, shape (N,)
        Thrust [N] and surge speed [m/s] at the start of the step.
    dt_s : float
        Control period [s].
    weights : RewardWeights
    tracking_weight : float
        The tracking weight in force (the task's default when ``weights.tracking`` is None).
    """
    fins = np.asarray(fins, dtype=float)
    rate = (fins - np.asarray(fins_prev, dtype=float)) / dt_s
    tracking = tracking_weight * (error * error) * dt_s
    fin = weights.fin * np.sum(fins * fins, axis=-1) * dt_s
    fin_rate = weights.fin_rate * np.sum(rate * rate, axis=-1) * dt_s
    energy = weights.energy * (thrust_n * surge_m_s * dt_s) / 1000.0
    return tracking, fin, fin_rate, energy


def termination_cost(bound, remaining_s, tracking_weight: float):
    """``w_track bound^2 remaining`` (see the module docstring); arrays or scalars."""
    return tracking_weight * (bound * bound) * remaining_s


def reward(terms: tuple):
    """Minus the sum of :func:`cost_terms`."""
    tracking, fin, fin_rate, energy = terms
    return -(((tracking + fin) + fin_rate) + energy)
