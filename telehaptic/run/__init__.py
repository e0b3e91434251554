"""Processes: `telehaptic run`'s supervisor of three roles, the relay's role, the progress
line, and the container's entry point and health check. Imports drivers and below, never
experiments or cli."""
