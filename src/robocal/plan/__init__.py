"""Calibration plans: planar trajectories, excitation measures, pose selection, robot programs."""

from robocal.plan.defaults import PlanSpec, default_spec, plan_from_spec
from robocal.plan.excitation import Excitation, excitation, excitation_measures, observation_matrix
from robocal.plan.paths import Plane, named_plane, vertical_plane
from robocal.plan.rapid import rapid_module, write_rapid
from robocal.plan.selection import Selection, select_poses
from robocal.plan.trajectory import JointTrajectory, plan_planar, time_parametrise

__all__ = [
    "Excitation",
    "JointTrajectory",
    "PlanSpec",
    "Plane",
    "Selection",
    "default_spec",
    "excitation",
    "excitation_measures",
    "named_plane",
    "observation_matrix",
    "plan_from_spec",
    "plan_planar",
    "rapid_module",
    "select_poses",
    "time_parametrise",
    "vertical_plane",
    "write_rapid",
]
