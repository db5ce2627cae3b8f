"""The paper's experiments (§5), their metrics, campaigns, figures and the report.

Imports :mod:`auvsim.runs` and below, never :mod:`auvsim.cli`.
"""
