"""Scenarios: the task (terrain, team, limits) as dataclasses, TOML files, generation, checks."""
