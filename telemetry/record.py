"""Run record: named scalar channels sampled on one time base, saved as NPZ.

A :class:`RecordBuffer` appends a run's rows while it goes, into preallocated arrays that
double when full (no per-step regrowth); :class:`RunRecord` is the finished, immutable
record it gives, written with :meth:`RunRecord.save` and read back with
:meth:`RunRecord.load`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TIME = "t_s"
#: ZYX Euler channels of the attitude body FRD -> NED, in scipy's "ZYX" order (yaw first).
EULER_ZYX = ("yaw_rad", "pitch_rad", "roll_rad")
#: The vehicle state every run record carries besides ``t_s`` (NED position [m], ZYX Euler
#: angles [rad], Fossen body velocities, fin angles [rad], thrust [N]); the sinks rely on it.
STATE_CHANNELS = (
    "north_m",
    "east_m",
    "down_m",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "u_m_s",
    "v_m_s",
    "w_m_s",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "rudder_rad",
    "stern_rad",
    "thrust_n",
)


@dataclass(frozen=True)
class RunRecord:
    """Channels of one run, each a 1-D float array of the same length.

    Attributes
    ----------
    channels : dict[str, numpy.ndarray]
        Always contains ``"t_s"`` (simulation time [s]); other names carry their unit.
    metadata : dict
        JSON-serialisable run description (scenario, seed, outcome, ...).
    """

    channels: dict[str, np.ndarray]
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        if TIME not in self.channels:
            raise ValueError(f"a run record needs a {TIME!r} channel")
        lengths = {name: len(values) for name, values in self.channels.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"channels have different lengths: {lengths}")

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(f"no channel {name!r}; channels are {sorted(self.channels)}") from None

    def __len__(self) -> int:
        return len(self.channels[TIME])

    @property
    def names(self) -> list[str]:
        return list(self.channels)

    def save(self, path: str | Path) -> Path:
        """Write the record as a compressed NPZ (``metadata`` as JSON inside)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, __metadata__=np.array(json.dumps(self.metadata)), **self.channels)
        return path

    @classmethod
    def load(cls, path: str | Path) -> RunRecord:
        """Read a record written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as archive:
            metadata = json.loads(str(archive["__metadata__"]))
            channels = {k: archive[k] for k in archive.files if k != "__metadata__"}
        return cls(channels, metadata)


class RecordBuffer:
    """Append-only buffer of the rows of named scalar channels; :meth:`to_record` gives the
    :class:`RunRecord`.

    Rows given as a list or tuple (the per-step path) are kept as Python tuples and moved
    into the float64 array :attr:`BLOCK` rows at a time (one conversion per block instead
    of one per row: the same values); rows by name are written at once.

    Parameters
    ----------
    names : sequence of str
        Channel names besides ``"t_s"``.
    capacity : int
        Initial number of rows; doubles when exceeded.
    """

    #: Rows buffered before they are moved into the array.
    BLOCK = 256

    def __init__(self, names: Sequence[str], capacity: int = 1024):
        self.names = [TIME, *names]
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"duplicate channel names in {self.names}")
        self._index = {name: i for i, name in enumerate(self.names)}
        self._width = len(self.names) - 1
        self._rows = np.empty((max(1, capacity), len(self.names)))
        self._count = 0  # rows in the array
        self._pending: list[tuple] = []  # rows (t_s, *values) not yet in the array

    def append(self, t_s: float, values: Mapping[str, float] | Sequence[float]) -> None:
        """Add one row; ``values`` in the order of ``names`` (without t_s) or by name."""
        if isinstance(values, list | tuple):  # the per-step path: no ABC check
            if len(values) != self._width:
                raise ValueError(
                    f"row at t = {t_s} s has {len(values)} values, expected {self._width} "
                    f"({self.names[1:]})"
                )
            self._pending.append((t_s, *values))
            if len(self._pending) >= self.BLOCK:
                self._flush()
            return
        self._flush()
        self._reserve(1)
        row = self._rows[self._count]
        row[0] = t_s
        if isinstance(values, Mapping):
            missing = set(self.names[1:]) - set(values)
            if missing:
                raise KeyError(f"row at t = {t_s} s lacks channel(s) {sorted(missing)}")
            for name, value in values.items():
                row[self._index[name]] = value
        else:
            row[1:] = values
        self._count += 1

    def _reserve(self, n: int) -> None:
        """Room for ``n`` more rows in the array (doubling it as often as needed)."""
        while self._count + n > len(self._rows):
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])

    def _flush(self) -> None:
        """Move the buffered rows into the array."""
        if not self._pending:
            return
        block = np.array(self._pending, dtype=float)
        self._pending.clear()
        self._reserve(len(block))
        self._rows[self._count : self._count + len(block)] = block
        self._count += len(block)

    def __len__(self) -> int:
        return self._count + len(self._pending)

    def to_record(self, metadata: dict | None = None) -> RunRecord:
        """The rows so far as a :class:`RunRecord` (copies: appending may go on)."""
        self._flush()
        rows = self._rows[: self._count]
        return RunRecord({n: rows[:, i].copy() for n, i in self._index.items()}, metadata or {})
