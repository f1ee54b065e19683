"""Grasp wrench spaces and their quality measures, and the choice of initial contacts that
maximises them (shared by the grasp-quality and contacts stages)."""
