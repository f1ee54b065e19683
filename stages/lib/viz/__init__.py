"""Shared visualisation: Foxglove scenes in MCAP, surface meshes of shapes, plot helpers."""
