"""Terrain: elevation maps (synthetic, files, DEMs), traversability analysis, nearest obstacles."""
