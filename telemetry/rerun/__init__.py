"""rerun streaming of runs: :mod:`telemetry.rerun.sink` (the sink, recordings),
:mod:`telemetry.rerun.geometry` (what the 3-D view draws of the hull and the ocean) and
:mod:`telemetry.rerun.viewer` (viewer processes); imports nothing from :mod:`auvsim`."""
