"""Declared spaces of the environments and the check of every action against them.

Actions are fin commands [rad] in ``[-fin_limit, +fin_limit]`` (the scenario's
``[controller] fin_limit_deg``), float64; an action of the wrong shape, outside that box or
not finite is refused with one :class:`ActionError` naming what was expected (no silent
clipping: a learner whose outputs leave the box should clip them itself, as
stable-baselines3 does for a Box).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from auvsim.errors import AuvsimError


class ActionError(AuvsimError, ValueError):
    """An action that is not in the environment's action space."""


def fin_box(names: tuple[str, ...], limit_rad: float) -> spaces.Box:
    """Box of ``len(names)`` fin commands in ``[-limit_rad, limit_rad]`` [rad]."""
    n = len(names)
    return spaces.Box(-limit_rad, limit_rad, shape=(n,), dtype=np.float64)


def observation_box(bounds: tuple[tuple[float, float], ...]) -> spaces.Box:
    """Box of per-component ``(low, high)`` bounds (``inf`` where a quantity has none)."""
    low = np.array([b[0] for b in bounds], dtype=np.float64)
    high = np.array([b[1] for b in bounds], dtype=np.float64)
    return spaces.Box(low, high, dtype=np.float64)


def check_action(action, names: tuple[str, ...], limit_rad: float, where: str) -> np.ndarray:
    """``action`` as a float64 array of shape ``(len(names),)``, checked.

    Raises
    ------
    ActionError
        Not numeric, of another shape, NaN or infinite, or outside ``[-limit, limit]``.
    """
    n = len(names)
    expected = (
        f"expected {n} fin command{'s' if n > 1 else ''} [{', '.join(names)}] in "
        f"[-{limit_rad:.6g}, {limit_rad:.6g}] rad, shape ({n},)"
    )
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ActionError(f"{where}: action {action!r}: not numeric; {expected}") from exc
    if a.shape != (n,):
        raise ActionError(f"{where}: action of shape {a.shape}; {expected}")
    if not np.all(np.isfinite(a)):
        raise ActionError(f"{where}: action {a.tolist()} is not finite; {expected}")
    if np.any(np.abs(a) > limit_rad):
        bad = int(np.argmax(np.abs(a) > limit_rad))
        raise ActionError(
            f"{where}: action {names[bad]} = {a[bad]:.6g} rad "
            f"({math.degrees(a[bad]):.4g} deg) is outside the action space; {expected}"
        )
    return a


def check_actions(actions, n_envs: int, names: tuple[str, ...], limit_rad: float,
                  where: str) -> np.ndarray:  # fmt: skip
    """A batch ``(n_envs, len(names))`` of actions, checked as :func:`check_action`."""
    n = len(names)
    expected = (
        f"expected shape ({n_envs}, {n}): {n} fin command(s) [{', '.join(names)}] per vehicle"
    )
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ActionError(f"{where}: actions not numeric; {expected}") from exc
    if a.shape != (n_envs, n):
        raise ActionError(f"{where}: actions of shape {a.shape}; {expected}")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        raise ActionError(
            f"{where}: vehicle {int(np.argmax(bad))}'s action {a[np.argmax(bad)].tolist()} "
            f"is not finite; {expected} in [-{limit_rad:.6g}, {limit_rad:.6g}] rad"
        )
    out = np.abs(a) > limit_rad
    if out.any():
        k, j = np.argwhere(out)[0]
        raise ActionError(
            f"{where}: vehicle {k}'s {names[j]} = {a[k, j]:.6g} rad is outside the action "
            f"space [-{limit_rad:.6g}, {limit_rad:.6g}] rad"
        )
    return a
