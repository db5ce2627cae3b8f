"""Pacing a loop against the wall clock: at most K times real time."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from auvsim.errors import ConfigError


class Pacer:
    """Sleep so that simulated time runs at most ``factor`` times wall-clock time.

    Parameters
    ----------
    factor : float or None
        Maximum ratio sim time / wall time (1 = real time); None or inf: never sleep.
    clock, sleep : callables
        Monotonic wall clock [s] and sleep (replaceable in tests).
    max_lag_s : float
        A loop that falls further behind its schedule than this [s, wall] (a stalled
        autopilot, a slow step) is paced afresh from where it is: it never runs faster than
        ``factor`` to catch up.

    Call :meth:`wait` with each step's simulated time, or use the pacer itself as a run
    observer (``pacer(t_s, row)``); simulated time going backwards (a new run) restarts the
    schedule.
    """

    def __init__(
        self,
        factor: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        max_lag_s: float = 0.05,
    ):
        if factor is not None and not (factor > 0 and not math.isnan(factor)):
            raise ConfigError(f"speed factor = {factor!r}: expected a value > 0 (or none)")
        self.factor = None if factor is None or math.isinf(factor) else float(factor)
        self._clock, self._sleep = clock, sleep
        self.max_lag_s = float(max_lag_s)
        self._origin: tuple[float, float] | None = None
        self._last_t_s = -math.inf

    def __call__(self, t_s: float, row=None) -> None:
        """Run-observer form of :meth:`wait` (``row`` is ignored)."""
        self.wait(t_s)

    def rebase(self, t_s: float, factor: float | None = ...) -> None:
        """Start pacing afresh from sim time ``t_s`` now (optionally with a new factor)."""
        if factor is not ...:
            self.factor = None if factor is None or math.isinf(factor) else float(factor)
        self._origin = (t_s, self._clock())

    def wait(self, t_s: float) -> float:
        """Sleep until sim time ``t_s`` is due; returns the time slept [s]."""
        if self.factor is None:
            return 0.0
        restart = t_s < self._last_t_s
        self._last_t_s = float(t_s)
        if self._origin is None or restart:
            self.rebase(t_s)
            return 0.0
        t0, wall0 = self._origin
        now = self._clock()
        delay = wall0 + (t_s - t0) / self.factor - now
        if delay > 0:
            self._sleep(delay)
            return delay
        if delay < -self.max_lag_s:
            self._origin = (t_s, now)
        return 0.0
