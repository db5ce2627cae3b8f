"""The vehicle and its physics: model loading, hydrodynamics (pure and compiled), the MuJoCo
simulator, frame conversions of the free joint, linearisation, trim and disturbance noise.

Imports nothing from the other sub-packages of :mod:`auvsim`.
"""
