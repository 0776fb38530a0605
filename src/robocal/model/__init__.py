"""Robot models: serial chains, built-in robots, batched kinematics."""

from robocal.model.chain import SerialChain, check_joint_angles, parse_parameter_name
from robocal.model.kinematics import (
    all_length_names,
    forward_kinematics,
    joint_frames,
    length_regressor,
    position_jacobian,
    tcp_position,
)
from robocal.model.robots import builtin_robot, builtin_robot_names

__all__ = [
    "SerialChain",
    "all_length_names",
    "builtin_robot",
    "builtin_robot_names",
    "check_joint_angles",
    "forward_kinematics",
    "joint_frames",
    "length_regressor",
    "parse_parameter_name",
    "position_jacobian",
    "tcp_position",
]
