"""auvsim: a MuJoCo testbed for the INFANTE flat-fish AUV.

Layout: :mod:`auvsim.vehicle` loads the MJCF model and its coefficients,
:mod:`auvsim.hydrodynamics` is the pure 6-DOF force model, :mod:`auvsim.simulator`
is the thin MuJoCo adapter, :mod:`auvsim.runner` composes simulator, controllers and
telemetry sinks, :mod:`auvsim.cli` is the command line.
"""

from auvsim.errors import AuvsimError, ConfigError, ModelError, SimulationDiverged

__all__ = ["AuvsimError", "ConfigError", "ModelError", "SimulationDiverged"]
__version__ = "0.1.0"
