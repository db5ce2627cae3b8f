"""The ground-station side of MAVLink; imports nothing from :mod:`auvsim`.

- :mod:`telemetry.gcs.stream`: the one-way telemetry stream of ``auvsim run --mavlink``
  (:class:`telemetry.gcs.stream.MavlinkSink`).
- :mod:`telemetry.gcs.vehicle_endpoint`: the two-way endpoint of the simulated vehicle
  (``auvsim vehicle``), dispatching to :mod:`telemetry.gcs.mission`,
  :mod:`telemetry.gcs.params` and :mod:`telemetry.gcs.commands`;
  :mod:`telemetry.gcs.identity` is who the vehicle says it is (modes, HEARTBEAT, versions).

Sockets and message fields come from :mod:`telemetry.mavlink`.
"""
