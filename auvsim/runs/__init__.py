"""Closed-loop runs: the one run loop (state -> guidance -> controllers -> actuators ->
record), the controller factory and the record that survives divergence or interruption.

Imports :mod:`auvsim.physics` and :mod:`auvsim.scenarios`, nothing above.
"""
