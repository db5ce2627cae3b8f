"""Fleets: N vehicles per MuJoCo step, robustness campaigns, resumable results (issue 13).

- :mod:`auvsim.fleet.physics`: N free bodies in one MjModel, one compiled callback;
- :mod:`auvsim.fleet.control`: the steering laws and speed hold for all N at once;
- :mod:`auvsim.fleet.run`: the steering closed loop for N vehicles, metrics on the fly.
"""
