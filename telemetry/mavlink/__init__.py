"""The one MAVLink wire layer of :mod:`telemetry`; imports nothing from :mod:`auvsim`.

- :mod:`telemetry.mavlink.transport`: every MAVLink socket (UDP and TCP, client and
  server, one peer or many), URL parsing and the default URL of each endpoint kind.
- :mod:`telemetry.mavlink.messages`: message builders of a state row (HEARTBEAT once,
  ``time_usec`` once, int16 packing once), the actuator <-> PWM scaling.
- :mod:`telemetry.mavlink.geodesy`: NED <-> latitude/longitude, hydrostatic and
  standard-atmosphere pressure.

The protocols that use it live beside it: :mod:`telemetry.gcs` (the ground-station side)
and :mod:`telemetry.autopilots` (the PX4 HIL bridge; the ArduPilot JSON backend is not
MAVLink and keeps its own UDP socket).
"""
