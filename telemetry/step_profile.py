"""Where the wall time of a lockstep loop goes: one lap timer shared by the loop's parts.

Imports nothing from :mod:`auvsim`. Each part of a lockstep step calls :meth:`StepProfile.lap`
when it finishes a piece of work, naming the phase that piece belongs to; the time since the
previous lap (of any part) is added to that phase, both wall time (``time.perf_counter``) and
this thread's CPU time (``time.thread_time``, user + kernel). Every instant between
:meth:`start` and the last lap is so attributed to exactly one phase, and the phases add up
to the wall time. A lap costs two clock reads and two dict updates (about 1 us on the shared
2-core machine), so the profile is always on.

Wall time minus CPU time is time off the CPU: blocked until the autopilot's reply arrives,
or runnable while another process -- the autopilot itself, on a machine with fewer free
cores than busy processes, or anyone else's -- holds the CPU. So on a loaded machine a
socket send can take hundreds of microseconds of wall time (the woken autopilot runs first)
while its CPU time stays a few microseconds; the CPU times are what auvsim costs.

Phases and who laps them:

- ``core``: the stepping core between two steps -- physics, the state, the record row,
  pacing (``auvsim.runs.core``; lapped by the command source when it is called again);
- ``sensors``: the state row, the sensor and navigation models;
- ``encode``: message fields and their bytes (MAVLink frames, ArduPilot JSON);
- ``send``: the socket calls that send;
- ``wait``: blocked until the autopilot's reply is readable;
- ``receive``: the socket calls that read what is waiting;
- ``decode``: parsing the reply and turning it into a command.

Groups (CPU time): ``auvsim`` = core + sensors + encode + decode, ``link`` = send + receive
(the kernel's loopback work included); ``off_cpu`` = wall - CPU of every phase (the autopilot
and the rest of the machine).
"""

from __future__ import annotations

import time
from collections.abc import Callable

PHASES = ("core", "sensors", "encode", "send", "wait", "receive", "decode")
GROUPS = {
    "auvsim": ("core", "sensors", "encode", "decode"),
    "link": ("send", "receive"),
}


class StepProfile:
    """Accumulated wall and CPU time per phase (module docstring).

    Parameters
    ----------
    clock, cpu_clock : callable
        Wall clock and this thread's CPU clock [s] (default ``time.perf_counter``,
        ``time.thread_time``).

    Attributes
    ----------
    wall, cpu : dict
        Seconds per phase since :meth:`start`.
    steps, laps : int
        Steps counted (:meth:`step`) and laps taken since :meth:`start`.
    started : bool
        :meth:`start` was called.
    """

    def __init__(
        self,
        clock: Callable[[], float] = time.perf_counter,
        cpu_clock: Callable[[], float] = time.thread_time,
    ):
        self._clock, self._cpu_clock = clock, cpu_clock
        self.started = False
        self._zero()

    def _zero(self) -> None:
        self.wall = dict.fromkeys(PHASES, 0.0)
        self.cpu = dict.fromkeys(PHASES, 0.0)
        self.steps = self.laps = 0
        self._last, self._last_cpu = self._clock(), self._cpu_clock()

    def start(self) -> None:
        """Zero the totals and start timing from now."""
        self.started = True
        self._zero()

    def lap(self, phase: str) -> None:
        """Add the time since the previous lap to ``phase`` (one of :data:`PHASES`)."""
        now, cpu = self._clock(), self._cpu_clock()
        self.wall[phase] += now - self._last
        self.cpu[phase] += cpu - self._last_cpu
        self._last, self._last_cpu = now, cpu
        self.laps += 1

    def step(self) -> None:
        """Count one lockstep step."""
        self.steps += 1

    def summary(self, sim_s: float | None = None) -> dict:
        """The profile as plain numbers (for a record's metadata).

        Parameters
        ----------
        sim_s : float, optional
            Simulated time the steps covered [s]: adds ``sim_s`` and ``real_time_factor``.

        Returns
        -------
        dict
            ``steps``, ``laps``, ``wall_s``, ``cpu_s``; per step [us]: ``wall_us`` and
            ``cpu_us`` (phase -> mean), ``groups_us`` (auvsim / link: CPU, off_cpu: wall -
            CPU, wait: the wall time blocked on the reply, total: wall); ``shares`` (the
            same groups as fractions of the wall time).
        """
        wall, cpu = sum(self.wall.values()), sum(self.cpu.values())
        n = max(self.steps, 1)
        groups = {g: sum(self.cpu[p] for p in phases) for g, phases in GROUPS.items()}
        groups.update(off_cpu=wall - cpu, wait=self.wall["wait"], total=wall)
        out = {
            "steps": self.steps,
            "laps": self.laps,
            "wall_s": wall,
            "cpu_s": cpu,
            "wall_us": {p: self.wall[p] / n * 1e6 for p in PHASES},
            "cpu_us": {p: self.cpu[p] / n * 1e6 for p in PHASES},
            "groups_us": {g: v / n * 1e6 for g, v in groups.items()},
            "shares": {g: (v / wall if wall > 0 else 0.0) for g, v in groups.items()},
        }
        if sim_s is not None:
            out["sim_s"] = float(sim_s)
            out["real_time_factor"] = sim_s / wall if wall > 0 else 0.0
        return out


def format_summary(summary: dict, indent: str = "  ") -> list[str]:
    """Lines of text of a :meth:`StepProfile.summary` (``auvsim hil/sitl --profile``)."""
    lines = []
    if "real_time_factor" in summary:
        lines.append(
            f"{indent}{summary['steps']} lockstep steps, {summary['sim_s']:.2f} s simulated in "
            f"{summary['wall_s']:.2f} s: {summary['real_time_factor']:.2f} x real time"
        )
    g, shares, cpu = summary["groups_us"], summary["shares"], summary["cpu_us"]

    def line(name, value, share, detail):
        return f"{indent}{name:<9} {value:8.1f} us/step {100 * share:5.1f} %  {detail}"

    for group, phases in GROUPS.items():
        parts = ", ".join(f"{p} {cpu[p]:.1f}" for p in phases)
        lines.append(line(group, g[group], shares[group], f"CPU ({parts})"))
    lines.append(
        line("off-CPU", g["off_cpu"], shares["off_cpu"],
             f"the autopilot, other processes (blocked on the reply: {g['wait']:.1f})")
    )  # fmt: skip
    lines.append(line("step", g["total"], 1.0, "wall clock"))
    return lines
