"""Augmented random search (Mania, Guy and Recht 2018, "Simple random search provides a
competitive approach to reinforcement learning", ARS V1-t) on the fleet, in numpy.

Each iteration evaluates the policy ``W`` and ``2 D`` perturbations ``W +- nu delta_k``
(``delta_k`` standard normal, ``k = 1..D``) on the same ``E`` episode seeds, all at once on
one :class:`auvsim.envs.vector.HeadingVectorEnv` of ``(2 D + 1) E`` vehicles, and steps

    W <- W + alpha / (b sigma_R) sum over the b best k of (R_k+ - R_k-) delta_k

with R the episode returns, the best directions those of largest ``max(R_k+, R_k-)`` and
sigma_R the standard deviation of the 2 b returns used. The policy is
:class:`auvsim.envs.policies.PolynomialPolicy` (linear or a small polynomial of the scaled
observation). The learning curve is the mean return of the unperturbed ``W`` on each
iteration's seeds (fresh seeds every iteration, drawn from ``seed``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from auvsim.envs.policies import PolynomialPolicy, monomial_exponents
from auvsim.envs.vector import HeadingVectorEnv
from auvsim.errors import ConfigError

#: Observation scale of the heading task [v m/s, r rad/s, yaw error rad]: typical sizes
#: in the paper's runs (sway 0.2 m/s, yaw rate 0.1 rad/s, a 30 deg step).
HEADING_SCALE = (0.2, 0.1, 0.5)


@dataclass(frozen=True)
class ArsSettings:
    """Hyper-parameters of :func:`train` (Mania et al.'s names)."""

    iterations: int = 40
    directions: int = 16  # D
    best: int = 8  # b <= D
    step_size: float = 0.02  # alpha
    noise: float = 0.03  # nu
    episodes: int = 2  # E: seeds per direction and iteration
    degree: int = 1
    seed: int = 0

    def check(self) -> None:
        for name in ("iterations", "directions", "best", "episodes", "degree"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"ARS {name} = {value!r}: expected an integer >= 1")
        if self.best > self.directions:
            raise ConfigError(f"ARS best = {self.best}: expected <= directions = {self.directions}")
        for name in ("step_size", "noise"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ConfigError(f"ARS {name} = {value!r}: expected a finite number > 0")


@dataclass
class TrainingResult:
    """The trained policy, the curve (mean return of W per iteration) and the seeds used."""

    policy: PolynomialPolicy
    curve: list[float] = field(default_factory=list)
    train_seeds: list[int] = field(default_factory=list)
    vehicle_steps: int = 0


def _returns(venv, policy: PolynomialPolicy, weights: np.ndarray,
             seeds: list[int]) -> tuple[np.ndarray, int]:  # fmt: skip
    """Episode return of every vehicle (row i with weights[i]) until its episode ends."""
    obs, _ = venv.reset(seed=seeds)
    total = np.zeros(venv.num_envs)
    alive = np.ones(venv.num_envs, dtype=bool)
    steps = 0
    limit = policy.limit_rad
    while alive.any():
        a = np.einsum("nt,nt->n", policy.features(obs), weights)
        obs, reward, terminated, truncated, _ = venv.step(np.clip(a, -limit, limit)[:, None])
        total += np.where(alive, reward, 0.0)
        steps += int(alive.sum())
        alive &= ~(terminated | truncated)
    return total, steps


def train(
    scenario,
    settings: ArsSettings | None = None,
    *,
    progress: Callable[[int, float], object] | None = None,
    workers: int = 1,
    **env,
) -> TrainingResult:
    """Train a heading policy on ``scenario`` (as :class:`HeadingVectorEnv`, ``env`` its
    ``[env]`` overrides); ``progress(iteration, mean return)`` after each iteration.
    ``workers`` > 1: the fleet split over that many processes
    (:class:`auvsim.envs.split.SplitVectorEnv`; the same rows, so the same policy)."""
    settings = settings or ArsSettings()
    settings.check()
    d, e = settings.directions, settings.episodes
    n = (2 * d + 1) * e
    if workers > 1:
        from auvsim.envs.split import SplitVectorEnv

        venv = SplitVectorEnv(n, workers, scenario=scenario, autoreset=False, **env)
    else:
        venv = HeadingVectorEnv(n, scenario, autoreset=False, **env)
    limit = float(venv.single_action_space.high[0])
    terms = len(monomial_exponents(len(HEADING_SCALE), settings.degree))
    policy = PolynomialPolicy(np.zeros((1, terms)), HEADING_SCALE, settings.degree, limit)
    rng = np.random.default_rng(settings.seed)
    result = TrainingResult(policy)
    w = policy.weights[0].copy()
    for iteration in range(settings.iterations):
        seeds = rng.integers(0, 2**31 - 1, size=e).tolist()
        delta = rng.standard_normal((d, terms))
        rows = np.vstack([np.repeat(w[None], e, axis=0),
                          np.repeat(w + settings.noise * delta, e, axis=0),
                          np.repeat(w - settings.noise * delta, e, axis=0)])  # fmt: skip
        returns, steps = _returns(venv, policy, rows, seeds * (2 * d + 1))
        result.vehicle_steps += steps
        base, plus, minus = (returns[:e], returns[e : e + d * e], returns[e + d * e :])
        plus, minus = plus.reshape(d, e).mean(axis=1), minus.reshape(d, e).mean(axis=1)
        top = np.argsort(-np.maximum(plus, minus))[: settings.best]
        sigma = np.std(np.concatenate([plus[top], minus[top]]))
        if sigma > 0:
            w = w + settings.step_size / (settings.best * sigma) * (
                (plus[top] - minus[top]) @ delta[top]
            )
        result.curve.append(float(base.mean()))
        result.train_seeds.extend(seeds)
        if progress is not None:
            progress(iteration, result.curve[-1])
    venv.close()
    result.policy = PolynomialPolicy(w[None], HEADING_SCALE, settings.degree, limit)
    return result
