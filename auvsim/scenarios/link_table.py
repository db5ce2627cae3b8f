"""The ``[link]`` table of a scenario: the impairment of each link, as ``--link-impair``.

One sub-table per link, with the spec's keys (:mod:`telemetry.mavlink.impairment`):
``latency_ms``, ``jitter_ms``, ``loss``, ``duplicate``, ``reorder`` for both directions,
``out`` and ``in`` sub-tables (what auvsim sends, what it receives) for one, and ``seed``::

    [link.gcs]                  # the ground-station link (auvsim vehicle)
    loss = 0.05                 # 0..1 (below 1), each datagram
    jitter_ms = 50.0            # uniform extra delay [ms]
    seed = 3                    # integer >= 0
    [link.gcs.out]              # what the vehicle sends only
    latency_ms = 200.0

    [link.autopilot]            # an autopilot scenario's link: PX4's HIL link (auvsim hil),
    loss = 0.05                 # the JSON link to ArduPilot SITL (auvsim sitl)

A ``--link-impair`` given on the command line replaces the table of its link as a whole.
Every error is a :class:`~auvsim.errors.ConfigError` naming the file, the table and the key.
"""

from __future__ import annotations

from auvsim.errors import ConfigError
from auvsim.scenarios.tomlconfig import nearest
from telemetry.mavlink.impairment import ImpairmentError, LinkImpairment, impairment_from_table

#: The links of a steering or path scenario (the ground-station vehicle's).
VEHICLE_LINKS = ("gcs",)
#: The links of an autopilot (bridged) scenario.
AUTOPILOT_LINKS = ("autopilot",)


def parse_link(source: str, table, links: tuple[str, ...]) -> dict[str, LinkImpairment]:
    """``{link name: LinkImpairment}`` of a ``[link]`` table whose sub-tables may name
    ``links``.

    Raises
    ------
    auvsim.errors.ConfigError
        ``source``, ``[link.NAME]`` and the bad key or value; an unknown link with the
        nearest valid name.
    """
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [link]: expected a table of links ({', '.join(links)})")
    out = {}
    for name, sub in table.items():
        if name not in links:
            raise ConfigError(f"{source}: [link] unknown link {name!r}; {nearest(name, links)}")
        try:
            out[name] = impairment_from_table(sub, f"{source}: [link.{name}]")
        except ImpairmentError as exc:
            raise ConfigError(str(exc)) from None
    return out
