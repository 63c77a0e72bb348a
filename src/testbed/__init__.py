"""Decentralized multi-robot transport on planetary terrain with genetic fuzzy controllers."""
