"""Link impairment: latency, jitter, loss, duplication and reordering, per direction, seeded.

Imports nothing from :mod:`auvsim`. The one wire layer applies it where bytes cross the
socket: :class:`telemetry.mavlink.transport.Transport` (the ground-station link, the PX4
HIL link, the ArduSub navigation link) and
:class:`telemetry.autopilots.ardupilot_json.JsonSitlEndpoint` (the ArduPilot JSON link).
Each unit is what one socket call moves: a UDP datagram, or one MAVLink frame written to a
TCP connection (:class:`~telemetry.mavlink.transport.MavlinkLink` writes a frame per call).

Per unit, in this order, with one draw each from the direction's generator (so that the
same seed gives the same impairment whatever the probabilities): lost with probability
``loss``; else sent twice with probability ``duplicate``; each copy due after ``latency_s``
plus a uniform ``[0, jitter_s]``; held back behind the next unit with probability
``reorder``. A byte stream received (TCP reads, which cut frames anywhere) takes latency and
jitter only, in order: losing or reordering its pieces would corrupt the frames rather than
lose them, and TCP does not lose (:class:`ImpairedQueue` refuses that).

Spec text (:func:`parse_impairment`, the ``--link-impair`` option): comma-separated
``KEY=VALUE`` with keys ``latency_ms``, ``jitter_ms``, ``loss``, ``duplicate``,
``reorder`` (probabilities 0..1) for both directions, prefixed ``out.`` (what this program
sends) or ``in.`` (what it receives) for one, and ``seed``; e.g.
``loss=0.05,jitter_ms=50`` or ``in.loss=0.1,out.latency_ms=200,seed=3``.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np

KEYS = ("latency_ms", "jitter_ms", "loss", "duplicate", "reorder")
DIRECTIONS = ("out", "in")


class ImpairmentError(ValueError):
    """A link impairment spec or value that is not accepted; the message says why."""


@dataclass(frozen=True)
class Impairment:
    """One direction's impairment: ``latency_s``, ``jitter_s`` [s] (uniform extra delay),
    and the probabilities ``loss``, ``duplicate``, ``reorder`` (0..1)."""

    latency_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            high = math.inf if f.name.endswith("_s") else 1.0
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and 0 <= value <= high
            ):
                what = "a delay >= 0 s" if high == math.inf else "a probability in 0..1"
                raise ImpairmentError(f"link impairment {f.name} = {value!r}: expected {what}")
        if self.loss >= 1.0:
            raise ImpairmentError(f"link impairment loss = {self.loss!r}: expected < 1")

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) for f in fields(self))

    @property
    def reorders(self) -> bool:
        """Can change the order or the number of units (loss, duplication, reordering)."""
        return bool(self.loss or self.duplicate or self.reorder)


@dataclass(frozen=True)
class LinkImpairment:
    """Both directions of one link: ``outgoing`` (what this side sends), ``incoming``
    (what it receives), and the seed of their generators (independent streams)."""

    outgoing: Impairment = Impairment()
    incoming: Impairment = Impairment()
    seed: int = 0

    @property
    def active(self) -> bool:
        return self.outgoing.active or self.incoming.active

    def queues(self, clock: Callable[[], float] = time.monotonic, stream_in: bool = False):
        """``(outgoing, incoming)`` :class:`ImpairedQueue` (None for an inactive direction);
        ``stream_in``: the incoming units are pieces of a byte stream (TCP reads)."""
        out_rng, in_rng = np.random.SeedSequence([int(self.seed), 2]).spawn(2)
        out = ImpairedQueue(self.outgoing, out_rng, clock) if self.outgoing.active else None
        inc = None
        if self.incoming.active:
            inc = ImpairedQueue(self.incoming, in_rng, clock, in_order=stream_in)
        return out, inc

    def describe(self) -> dict:
        return {"seed": self.seed, "out": vars(self.outgoing), "in": vars(self.incoming)}


def parse_impairment(text: str) -> LinkImpairment:
    """The :class:`LinkImpairment` of a spec (module docstring).

    Raises
    ------
    ImpairmentError
        Quoting the spec and naming the bad key or value.
    """
    pairs = []
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        key, sep, value = part.partition("=")
        if not sep:
            raise ImpairmentError(f"link impairment {text!r}: {part!r}: expected KEY=VALUE")
        pairs.append((key.strip(), value.strip()))
    return _link(pairs, f"link impairment {text!r}", _number_text)


def impairment_from_table(table, where: str = "link impairment") -> LinkImpairment:
    """The :class:`LinkImpairment` of a TOML table, the spec's keys as a table's: the five
    keys for both directions, sub-tables ``out`` and ``in`` with the five keys for one
    (``[link.gcs.out]``), ``seed``; e.g. ``{"loss": 0.05, "jitter_ms": 50, "out":
    {"latency_ms": 200}}`` is the spec ``loss=0.05,jitter_ms=50,out.latency_ms=200``.

    Raises
    ------
    ImpairmentError
        ``where`` and the bad key or value.
    """
    if not isinstance(table, dict):
        raise ImpairmentError(f"{where}: expected a table of {', '.join(KEYS)}, out, in, seed")
    pairs = []
    for key, value in table.items():
        if key in DIRECTIONS:
            if not isinstance(value, dict):
                raise ImpairmentError(
                    f"{where}: {key} = {value!r}: expected a table of {', '.join(KEYS)}"
                )
            pairs += [(f"{key}.{k}", v) for k, v in value.items()]
        else:
            pairs.append((key, value))
    return _link(pairs, where, _number_value)


def _number_text(value: str) -> float:
    return float(value)


def _number_value(value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(value)
    return float(value)


def _seed(value) -> int | None:
    if isinstance(value, str):
        return int(value) if value.isdigit() else None
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return value
    return None


def _link(pairs, where: str, number) -> LinkImpairment:
    """The :class:`LinkImpairment` of ``(key, value)`` pairs (``out.``/``in.`` prefixed or
    not, and ``seed``), a later pair over an earlier; ``number`` reads a value."""
    values = {d: {} for d in DIRECTIONS}
    seed = 0
    for key, value in pairs:
        if key == "seed":
            seed = _seed(value)
            if seed is None:
                raise ImpairmentError(f"{where}: seed = {value!r}: an integer >= 0")
            continue
        direction, dot, name = key.partition(".")
        targets = (direction,) if dot else DIRECTIONS
        name = name if dot else key
        if (dot and direction not in DIRECTIONS) or name not in KEYS:
            raise ImpairmentError(
                f"{where}: unknown key {key!r}; expected "
                f"{', '.join(KEYS)}, each optionally prefixed out. or in., and seed"
            )
        try:
            value = number(value)
        except ValueError:
            raise ImpairmentError(f"{where}: {key} = {value!r}: not a number") from None
        delay = name.endswith("_ms")
        high = math.inf if delay else (1.0 if name != "loss" else math.nextafter(1.0, 0.0))
        if not (math.isfinite(value) and 0.0 <= value <= high):
            what = "a delay >= 0 ms" if delay else "a probability in 0..1"
            what += " (below 1: a link that loses everything is no link)" * (name == "loss")
            raise ImpairmentError(f"{where}: {key} = {value!r}: expected {what}")
        for target in targets:
            values[target][name] = value
    return LinkImpairment(*(_impairment(values[d]) for d in DIRECTIONS), seed)


def _impairment(values: dict) -> Impairment:
    ms = {"latency_ms": "latency_s", "jitter_ms": "jitter_s"}
    return Impairment(**{ms.get(k, k): v / 1000.0 if k in ms else v for k, v in values.items()})


class ImpairedQueue:
    """One direction of an impaired link: units go in with :meth:`push`, come out of
    :meth:`due` when their time comes (module docstring); :attr:`counts` says what happened
    to them.

    Parameters
    ----------
    impairment : Impairment
    seed : int or numpy.random.SeedSequence
    clock : callable
        Wall clock [s].
    in_order : bool
        A byte stream: latency and jitter only, delivered in order (loss, duplication and
        reordering refused).
    """

    def __init__(self, impairment: Impairment, seed=0, clock=time.monotonic, in_order=False):
        if in_order and impairment.reorders:
            raise ImpairmentError(
                "link impairment loss/duplicate/reorder on a received byte stream (TCP): "
                "TCP neither loses nor reorders; give latency and jitter only (in.latency_ms, "
                "in.jitter_ms), or impair what this side sends (out.)"
            )
        self.impairment, self.clock, self.in_order = impairment, clock, in_order
        self.rng = np.random.default_rng(seed)
        self._heap: list = []
        self._seq = 0
        self._held = None  # a unit held back behind the next one (reorder)
        self._last_due = -math.inf
        self.counts = {"units": 0, "lost": 0, "duplicated": 0, "reordered": 0, "delivered": 0}

    def push(self, unit) -> None:
        """Take one unit (a datagram, a frame, a piece of a stream) now."""
        m = self.impairment
        lose, twice, jitter, hold = self.rng.random(4)
        self.counts["units"] += 1
        if lose < m.loss:
            self.counts["lost"] += 1
            return
        copies = 1
        if twice < m.duplicate:
            copies = 2
            self.counts["duplicated"] += 1
        due = self.clock() + m.latency_s + jitter * m.jitter_s
        if self.in_order:
            due = self._last_due = max(due, self._last_due)
        held, self._held = self._held, None
        for _ in range(copies):
            self._schedule(due, unit)
        if held is not None:  # the unit held back goes after this one
            self._schedule(max(due, held[0]), held[1])
        elif hold < m.reorder:
            self.counts["reordered"] += 1
            self._heap = [e for e in self._heap if e[2] is not unit]  # hold it instead
            heapq.heapify(self._heap)
            self._held = (due, unit)

    def _schedule(self, due: float, unit) -> None:
        heapq.heappush(self._heap, (due, self._seq, unit))
        self._seq += 1

    def due(self) -> list:
        """The units whose time has come, in delivery order."""
        now, out = self.clock(), []
        while self._heap and self._heap[0][0] <= now:
            out.append(heapq.heappop(self._heap)[2])
        self.counts["delivered"] += len(out)
        return out

    def next_due_s(self) -> float | None:
        """When the next unit is due [s, the clock's], None if none waits (a held one
        waits for the next push)."""
        return self._heap[0][0] if self._heap else None

    def release(self) -> None:
        """Let a unit held back go now (nothing came after it, e.g. at the end)."""
        if self._held is not None:
            due, unit = self._held
            self._held = None
            self._schedule(due, unit)


def bounded_wait(timeout_s: float, *queues) -> float:
    """``timeout_s`` [s], shortened to the next unit due in any of ``queues`` (None skipped)."""
    now = None
    for queue in queues:
        if queue is None:
            continue
        next_s = queue.next_due_s()
        if next_s is not None:
            now = queue.clock() if now is None else now
            timeout_s = min(timeout_s, max(0.0, next_s - now))
    return timeout_s


def with_seed(link: LinkImpairment, seed: int) -> LinkImpairment:
    return replace(link, seed=int(seed))
