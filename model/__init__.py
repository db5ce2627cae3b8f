"""The INFANTE model folder as package data: ``auvsim.model``.

This folder stays at the top of the repository (``model/``, menagerie style: the model,
``scene.xml`` and ``README.md`` of provenance); ``setup.py`` maps the package
``auvsim.model`` onto it, so that a wheel carries it as ``auvsim/model/`` and
:data:`auvsim.physics.vehicle.MODEL_DIR` finds it through :mod:`importlib.resources` in an
editable install and an installed wheel alike. There is no code here.
"""
