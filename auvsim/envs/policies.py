"""Policies ``policy(observation) -> action``: the designed laws and the learned ones.

:class:`ControllerPolicy` wraps any :class:`controllers.base.Controller` -- the NHSF law of
any Taylor order, with or without the options beyond the paper, the linear H-infinity law,
AFPID, a user's own by import path -- so that a learned policy and a designed law are
scored by the same episodes and the same metrics. It reads the environment's law
observation (``observation = "law"``), which is exactly the state the law gets inside
``auvsim run`` (:meth:`auvsim.runs.loop.OnboardLaws.inputs`), so the NHSF policy's episode
is that run's record (``tests/envs/test_policies.py``).

:class:`PolynomialPolicy` is what the learner (:mod:`auvsim.envs.ars`) trains: ``a =
clip(W phi(obs / scale))`` with ``phi`` the monomials of the observation up to a degree
(1: linear), batched over a fleet (observations of shape (N, n) give actions (N, m)).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError
from auvsim.runs.controller_factory import controllers_for, is_3d


class ControllerPolicy:
    """The designed laws of a task as a policy (see the module docstring).

    Parameters
    ----------
    steering, depth : Controller or None
        The rudder law (tasks that command the rudder) and the stern-plane law (tasks
        that command the stern plane), called as ``law(t_s, x)``.
    actions : tuple of str
        The task's action names (``rudder_rad``, ``stern_rad``), in order.
    control_period_s : float
        Time step of the policy's own clock [s], used when no time is given.
    """

    def __init__(self, steering, depth, actions: tuple[str, ...], control_period_s: float):
        for name, law in (("rudder_rad", steering), ("stern_rad", depth)):
            if name in actions and law is None:
                raise ConfigError(f"ControllerPolicy: the task commands {name} but no law given")
        self.steering, self.depth, self.actions = steering, depth, tuple(actions)
        self.control_period_s = float(control_period_s)
        self.reset()

    def reset(self) -> None:
        """Before an episode: the laws' state forgotten, the clock at 0."""
        self.k = 0
        for law in (self.steering, self.depth):
            if law is not None:
                law.reset()

    def __call__(self, observation, t_s: float | None = None) -> np.ndarray:
        """The action at ``observation`` (the task's law observation) at time ``t_s`` [s]
        (default: the policy's clock, k x control period)."""
        x = np.asarray(observation, dtype=float)
        t = self.k * self.control_period_s if t_s is None else float(t_s)
        self.k += 1
        out = []
        for name in self.actions:
            if name == "rudder_rad":
                out.append(self.steering(t, x[:3]))
            else:  # stern: depth observation [w, q, theta, z - z_D], after the steering one
                out.append(self.depth(t, x[3:7] if len(x) > 4 else x[:4]))
        return np.array(out, dtype=float)


def baseline_policy(env, kind: str | None = None, **controller) -> ControllerPolicy:
    """The designed law of ``env``'s scenario (``[controller]``) as a policy; ``kind``
    (``"nhsf"``, ``"linear"``, ``"afpid"``, ``"python"``) and any ``[controller]`` key
    (``order``, ``wsu``, ``integral``, ``factory``, ...) replace the scenario's.

    Raises
    ------
    ConfigError
        ``env`` observes its sensors (the laws need the law observation), or the law
        cannot be designed.
    """
    env = getattr(env, "unwrapped", env)
    if env.config.observation != "law":
        raise ConfigError(
            f"{env.task.env_id}: observation = {env.config.observation!r}: the designed laws "
            "read the law observation (observation = 'law')"
        )
    scenario = env.scenario
    config = replace(scenario.controller, **({"kind": kind} if kind else {}), **controller)
    steering, depth = controllers_for(
        config, env.vehicle.params, scenario.run.speed_m_s, follows_path=scenario.follows_path,
        depth=is_3d(scenario.path), scenario=replace(scenario, controller=config),
    )  # fmt: skip
    return ControllerPolicy(steering, depth, env.task.actions, env.control_period_s)


def monomial_exponents(n: int, degree: int) -> np.ndarray:
    """Exponents (T, n) of every monomial of n variables of degree 1..``degree``."""
    rows = []
    for d in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(n), d):
            e = np.zeros(n, dtype=np.int64)
            for i in combo:
                e[i] += 1
            rows.append(e)
    return np.array(rows)


class PolynomialPolicy:
    """``a = clip(W phi(obs / scale), -limit, limit)``: linear (degree 1) or polynomial.

    Parameters
    ----------
    weights : array_like, shape (m, T)
        Coefficients of the T monomials (:func:`monomial_exponents`) for each action.
    scale : array_like, shape (n,)
        Observation scale (the observation is divided by it first).
    degree : int
    limit_rad : float
        Action bound [rad].
    """

    def __init__(self, weights, scale, degree: int, limit_rad: float):
        self.scale = np.asarray(scale, dtype=float)
        self.degree = int(degree)
        self.exponents = monomial_exponents(self.scale.size, self.degree)
        self.weights = np.asarray(weights, dtype=float)
        if self.weights.ndim != 2 or self.weights.shape[1] != len(self.exponents):
            raise ConfigError(
                f"PolynomialPolicy: weights of shape {self.weights.shape}; expected "
                f"(actions, {len(self.exponents)}) for {self.scale.size} observations of "
                f"degree {self.degree}"
            )
        self.limit_rad = float(limit_rad)

    def features(self, observation) -> np.ndarray:
        """``phi(obs / scale)``, shape (T,) or (N, T)."""
        z = np.asarray(observation, dtype=float) / self.scale
        return np.prod(z[..., None, :] ** self.exponents, axis=-1)

    def __call__(self, observation, t_s: float | None = None) -> np.ndarray:
        a = self.features(observation) @ self.weights.T
        return np.clip(a, -self.limit_rad, self.limit_rad)

    def reset(self) -> None:
        """Stateless."""

    def to_dict(self) -> dict:
        return {"kind": "polynomial", "degree": self.degree, "scale": self.scale.tolist(),
                "limit_rad": self.limit_rad, "weights": self.weights.tolist()}  # fmt: skip

    def save(self, path: str | Path, **extra) -> None:
        """Write the policy (and ``extra`` metadata) as JSON."""
        Path(path).write_text(json.dumps({**self.to_dict(), **extra}, indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> PolynomialPolicy:
        """Read a policy written by :meth:`save`."""
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            return cls(data["weights"], data["scale"], data["degree"], data["limit_rad"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{path}: not a policy written by auvsim learn: {exc}") from exc
