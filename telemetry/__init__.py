"""Records, telemetry and the autopilot wire; imports nothing from :mod:`auvsim`.

- :mod:`telemetry.record`: run records (NPZ) and the attitude of a state row.
- :mod:`telemetry.rerun`: the rerun sink and viewer processes.
- :mod:`telemetry.mavlink`: the one MAVLink wire layer (sockets, message builders, time,
  geodesy) under the protocols that use it:
- :mod:`telemetry.gcs`: the ground-station side (GCS stream, vehicle endpoint, mission,
  parameters, commands, modes);
- :mod:`telemetry.autopilots`: the PX4 HIL bridge, the ArduPilot JSON SITL backend, their
  actuator maps and the shipped autopilot files.

Sinks and bridges take plain arrays, rows and :class:`telemetry.record.RunRecord` objects;
instrument models live in ``auvsim.physics.inertial_sensors`` and
``auvsim.physics.navigation_sensors`` and are handed in.
"""
