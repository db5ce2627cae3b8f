"""Exceptions raised by auvsim; each names the file, field or quantity at fault."""

from __future__ import annotations

import numpy as np


class AuvsimError(Exception):
    """Base class of every auvsim error."""


class ModelError(AuvsimError):
    """The MJCF model or one of its coefficients is missing or invalid."""


class ConfigError(AuvsimError, ValueError):
    """A simulation or scenario setting is out of its allowed range."""


class SimulationDiverged(AuvsimError):
    """The state became non-finite or MuJoCo raised a warning.

    Attributes
    ----------
    time_s : float
        Simulation time of the last good state [s].
    qpos, qvel, act : numpy.ndarray
        The last good MuJoCo state (before the failing step).
    reason : str
        What was detected.
    """

    def __init__(self, reason: str, time_s: float, qpos, qvel, act):
        self.reason = reason
        self.time_s = float(time_s)
        self.qpos = np.array(qpos, copy=True)
        self.qvel = np.array(qvel, copy=True)
        self.act = np.array(act, copy=True)
        super().__init__(
            f"simulation diverged at t = {self.time_s:.3f} s: {reason} "
            f"(last good qpos = {np.array2string(self.qpos, precision=4)}, "
            f"qvel = {np.array2string(self.qvel, precision=4)})"
        )


class Terminated(KeyboardInterrupt):
    """A signal other than Ctrl-C (SIGTERM, SIGHUP) asked the program to stop.

    A :class:`KeyboardInterrupt`, so that every path that keeps a run's record on Ctrl-C
    keeps it here too; ``signal_name`` (e.g. ``"SIGTERM"``) and ``signal_number`` say
    which signal, and the command's exit status is ``128 + signal_number`` (as a shell
    reports a process killed by it).
    """

    def __init__(self, signal_number: int, signal_name: str):
        super().__init__(signal_name)
        self.signal_number = int(signal_number)
        self.signal_name = signal_name
