"""Scenario files (TOML): the shipped ones beside this module and the one loader."""
