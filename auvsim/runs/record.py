"""A run's record, kept whatever ends the run, and the state channels of one row."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from auvsim.errors import AuvsimError
from auvsim.physics.simulator import VehicleState
from telemetry.record import STATE_CHANNELS, RecordBuffer, RunRecord

__all__ = ["STATE_CHANNELS", "RecordKeeper", "state_row"]


def state_row(state: VehicleState) -> list[float]:
    """The :data:`STATE_CHANNELS` values of one state, in order."""
    return [
        *state.position_ned_m.tolist(),
        *state.euler_rad.tolist(),
        *state.nu.tolist(),
        state.rudder_rad,
        state.stern_rad,
        state.thrust_n,
    ]


class RecordKeeper:
    """Context manager that keeps a run's record whatever ends it.

    On exit the record is built with ``metadata["outcome"]`` = ``"completed"``,
    ``"diverged: ..."`` or ``"interrupted"`` and, if ``path`` is given, saved there;
    exceptions propagate after the record is saved. Inside, ``append(t_s, row)`` records
    a row and hands it, by channel name, to every live ``observer(t_s, {channel: value})``.
    """

    def __init__(
        self,
        channels,
        metadata: dict | None = None,
        path: str | Path | None = None,
        observers: Sequence[Callable[[float, dict], object]] = (),
    ):
        self.channels = tuple(channels)
        self.buffer = RecordBuffer(self.channels)
        self.metadata = dict(metadata or {})
        self.path = Path(path) if path is not None else None
        self.observers = tuple(observers)
        self.record: RunRecord | None = None

    def __enter__(self) -> RecordKeeper:
        return self

    def __len__(self) -> int:
        """Rows recorded so far."""
        return len(self.buffer)

    def append(self, t_s: float, row) -> None:
        """Record one row (values in :attr:`channels` order) and notify the observers."""
        self.buffer.append(t_s, row)
        if self.observers:
            named = dict(zip(self.channels, row, strict=True))
            for observer in self.observers:
                observer(t_s, named)

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close(exc)
        return False

    def close(self, exc: BaseException | None = None) -> RunRecord:
        """Build the record (``outcome`` from ``exc``: None is ``"completed"``), save it,
        attach it to ``exc`` (an auvsim error or Ctrl-C); returns it."""
        if exc is None:
            outcome = "completed"
        elif isinstance(exc, KeyboardInterrupt):
            outcome = "interrupted"
        else:
            outcome = f"{type(exc).__name__}: {exc}"
        self.record = self.buffer.to_record({**self.metadata, "outcome": outcome})
        if self.path is not None:
            self.record.save(self.path)
        if isinstance(exc, AuvsimError | KeyboardInterrupt):
            exc.record = self.record  # the partial record travels with the error
        return self.record
