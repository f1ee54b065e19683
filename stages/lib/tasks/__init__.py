"""Shared task model: the object (shape, mass, inertia) and the motion a task describes,
expanded into goal poses at the task's time step."""
