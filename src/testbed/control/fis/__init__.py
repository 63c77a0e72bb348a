"""Mamdani fuzzy inference: structures, exact batched evaluation, references and files."""
