"""rerun streaming of runs: :mod:`telemetry.rerun.sink` (the sink, recordings) and
:mod:`telemetry.rerun.viewer` (viewer processes); imports nothing from :mod:`auvsim`."""
