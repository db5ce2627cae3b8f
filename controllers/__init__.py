"""Control laws and their synthesis; imports nothing from :mod:`auvsim`
except the pure frame conventions :mod:`auvsim.physics.frames` (no MuJoCo).

Every runtime controller has the same call signature (:class:`controllers.base.Controller`),
so the simulator never branches on controller type.
"""
