"""Package discovery for setuptools; everything else is in pyproject.toml.

``model/`` stays at the top of the repository (the design card), and is shipped as the
package ``auvsim.model`` (``model/__init__.py``): ``package_dir`` maps that one package onto
the folder, which ``[tool.setuptools.packages.find]`` in pyproject.toml cannot express
(discovery only finds packages under their own names). The same mapping serves editable
installs (setuptools' import finder) and wheels (the files land in ``auvsim/model/``).
Namespace discovery, as pyproject's ``find`` did, also lists the data folders without an
``__init__.py`` (``auvsim/physics/native``, ``telemetry/autopilots/px4``, ...).
"""

from setuptools import find_namespace_packages, setup

PACKAGES = find_namespace_packages(include=["auvsim*", "controllers*", "telemetry*"])

setup(packages=[*PACKAGES, "auvsim.model"], package_dir={"auvsim.model": "model"})
