"""Shared geometry: SO(3), analytic and mesh shapes, mass properties, the smooth penalty g."""
