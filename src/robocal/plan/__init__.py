"""Calibration plans: planar trajectories, excitation measures, pose selection, robot programs."""
