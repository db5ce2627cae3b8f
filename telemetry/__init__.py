"""Run recording and telemetry sinks; imports nothing from :mod:`auvsim`.

Sinks take plain arrays and :class:`telemetry.record.RunRecord` objects.
"""
