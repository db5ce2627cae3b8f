"""A fleet vector environment split over worker processes: every core steps its own sub-fleet.

:class:`SplitVectorEnv` holds N vehicles as ``workers`` sub-fleets of consecutive vehicles
(sizes as ``numpy.array_split``), each a fleet vector environment (e.g.
:class:`auvsim.envs.vector.HeadingVectorEnv`) in its own spawned process, stepped at once:
the parent checks the actions, sends each worker its rows over a pipe, and joins the rows
that come back. Like ``gymnasium.vector.AsyncVectorEnv``, but over sub-fleets (one
``mj_step`` of N / workers vehicles per process and step) instead of one environment per
process.

Row i is vehicle i of the one-process fleet: the vehicles of a fleet are independent, so
the same seeds give the same rows (``tests/envs/test_split.py``); ``reset(seed=s)`` gives
vehicle i the seed ``s + i`` across the workers, ``options={"reset_mask": mask}``
restarts some, autoreset is the sub-environments'. Actions are checked in the parent,
before any worker steps (an error names the vehicle of the whole fleet); an error raised
in a worker (a bad scenario, a MuJoCo warning) is raised in the parent as it was raised
there, and after one in ``step`` the other sub-fleets have stepped: ``reset`` before
stepping again.
"""

from __future__ import annotations

import signal
from importlib import import_module
from multiprocessing import get_context

import numpy as np
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from auvsim.envs.spaces import check_actions
from auvsim.envs.vector import reset_arguments
from auvsim.errors import ConfigError

#: Seconds a worker gets to stop after ``close`` before it is terminated.
CLOSE_TIMEOUT_S = 10.0


def _serve(conn, entry_point: str, num_envs: int, kwargs: dict) -> None:
    """A worker: build the sub-fleet, then answer ``(command, payload)`` until ``close``.

    Every answer is ``("ok", value)`` or ``("error", exception)``.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        module, name = entry_point.split(":")
        env = getattr(import_module(module), name)(num_envs, **kwargs)
    except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
        conn.send(("error", exc))
        return
    names = tuple(env.single.task.actions)
    limit = float(env.single.fin_limit_rad)
    conn.send(("ok", (env.single_observation_space, env.single_action_space, env.metadata,
                      names, limit)))  # fmt: skip
    while True:
        command, payload = conn.recv()
        try:
            if command == "step":
                value = env.step(payload)
            elif command == "reset":
                value = env.reset(**payload)
            elif command == "close":
                env.close()
                conn.send(("ok", None))
                return
            else:
                raise ValueError(f"unknown command {command!r}")
        except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
            conn.send(("error", exc))
        else:
            conn.send(("ok", value))


class SplitVectorEnv(VectorEnv):
    """N vehicles of a fleet vector environment in ``workers`` processes (module docstring).

    Parameters
    ----------
    num_envs : int
        Vehicles N >= 1.
    workers : int
        Processes, 1 <= workers <= N (each steps about N / workers vehicles).
    entry_point : str
        ``"module:Class"`` of the fleet vector environment, built in each worker as
        ``Class(n_w, **env)`` (with ``single``, its single environment); default
        :class:`auvsim.envs.vector.HeadingVectorEnv`.
    **env
        Its keyword arguments (``scenario``, ``autoreset``, ``[env]`` keys), picklable.
    """

    def __init__(self, num_envs: int = 1, workers: int = 2, *,
                 entry_point: str = "auvsim.envs.vector:HeadingVectorEnv", **env):  # fmt: skip
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs = {num_envs!r}: expected an integer >= 1 (vehicles)")
        if (
            isinstance(workers, bool)
            or not isinstance(workers, int)
            or not (1 <= workers <= num_envs)
        ):
            raise ConfigError(
                f"workers = {workers!r}: expected an integer from 1 to num_envs = {num_envs}"
            )
        self.num_envs, self.workers = num_envs, workers
        sizes = [len(part) for part in np.array_split(np.arange(num_envs), workers)]
        self._bounds = np.cumsum([0, *sizes])
        self._where = f"{entry_point} split over {workers} workers"
        context = get_context("spawn")
        self._conns, self._processes = [], []
        for size in sizes:
            parent, child = context.Pipe()
            process = context.Process(target=_serve, args=(child, entry_point, size, env),
                                      daemon=True)  # fmt: skip
            process.start()
            child.close()
            self._conns.append(parent)
            self._processes.append(process)
        try:
            spaces = self._answers()
        except BaseException:
            self._stop()
            raise
        obs_space, act_space, metadata, self._names, self._limit_rad = spaces[0]
        self.single_observation_space, self.single_action_space = obs_space, act_space
        self.observation_space = batch_space(obs_space, num_envs)
        self.action_space = batch_space(act_space, num_envs)
        self.metadata = dict(metadata)
        self.render_mode = None
        self._closed_workers = False

    def _answers(self) -> list:
        """Every worker's answer, in order; the first error is raised (after all answered)."""
        answers = []
        for w, conn in enumerate(self._conns):
            try:
                answers.append(conn.recv())
            except EOFError:
                process = self._processes[w]
                process.join(CLOSE_TIMEOUT_S)
                raise RuntimeError(
                    f"{self._where}: worker {w} (vehicles {self._bounds[w]} to "
                    f"{self._bounds[w + 1] - 1}) exited with code {process.exitcode}"
                ) from None
        for status, value in answers:
            if status == "error":
                raise value
        return [value for _, value in answers]

    def _rows(self, values: list) -> tuple:
        """Join the workers' ``(obs, ..., info)`` tuples along the vehicles."""
        *arrays, infos = zip(*values, strict=True)
        joined = [np.concatenate(parts) for parts in arrays]
        info = {key: np.concatenate([i[key] for i in infos]) for key in infos[0]}
        return (*joined, info)

    def reset(self, *, seed=None, options: dict | None = None):
        """Start episodes (as the sub-environment's ``reset``, over all N vehicles)."""
        seeds, mask = reset_arguments(seed, options, self.num_envs)
        for w, conn in enumerate(self._conns):
            lo, hi = self._bounds[w], self._bounds[w + 1]
            part = None if seed is None else seeds[lo:hi]
            given = {**(options or {}), "reset_mask": mask[lo:hi]} if mask is not None else options
            conn.send(("reset", {"seed": part, "options": given}))
        return self._rows(self._answers())

    def step(self, actions):
        """One control period of every vehicle (row i: vehicle i's action)."""
        a = check_actions(actions, self.num_envs, self._names, self._limit_rad, self._where)
        for w, conn in enumerate(self._conns):
            conn.send(("step", a[self._bounds[w] : self._bounds[w + 1]]))
        return self._rows(self._answers())

    def _stop(self) -> None:
        for process in self._processes:
            process.join(CLOSE_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join()
        for conn in self._conns:
            conn.close()

    def close_extras(self, **kwargs):
        if self._closed_workers:
            return
        self._closed_workers = True
        for conn in self._conns:
            try:
                conn.send(("close", None))
                conn.recv()
            except (BrokenPipeError, EOFError, ConnectionResetError):
                pass  # already gone: _stop joins it
        self._stop()
