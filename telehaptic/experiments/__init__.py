"""Experiment files: grids of simulated sessions run in worker processes, and their
figures. Imports drivers and below, never run or cli."""
