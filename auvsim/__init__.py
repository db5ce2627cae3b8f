"""auvsim: a MuJoCo testbed for the INFANTE flat-fish AUV.

Layout: :mod:`auvsim.physics.vehicle` loads the MJCF model and its coefficients,
:mod:`auvsim.physics.hydrodynamics` is the pure 6-DOF force model, :mod:`auvsim.physics.simulator`
is the thin MuJoCo adapter, :mod:`auvsim.runs.loop` composes simulator, controllers and
telemetry sinks, :mod:`auvsim.cli` is the command line.
"""

from auvsim.errors import AuvsimError, ConfigError, ModelError, SimulationDiverged

__all__ = ["AuvsimError", "ConfigError", "ModelError", "SimulationDiverged"]
__version__ = "0.1.0"
