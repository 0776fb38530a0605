"""Robot models: serial chains, built-in robots, batched kinematics."""

from typing import TYPE_CHECKING

from robocal.lazy import lazy_exports

if TYPE_CHECKING:
    from robocal.model.chain import SerialChain, check_joint_angles, parse_parameter_name
    from robocal.model.ik import IKResult, irb120_ik, joint_jacobian, solve_ik
    from robocal.model.ik_paths import follow_path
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
    "IKResult",
    "SerialChain",
    "all_length_names",
    "builtin_robot",
    "builtin_robot_names",
    "check_joint_angles",
    "follow_path",
    "forward_kinematics",
    "irb120_ik",
    "joint_frames",
    "joint_jacobian",
    "length_regressor",
    "parse_parameter_name",
    "position_jacobian",
    "solve_ik",
    "tcp_position",
]

# the names load on first use: importing one module of the package loads only that one
__getattr__, __dir__ = lazy_exports(
    globals(),
    {
        "SerialChain": "robocal.model.chain",
        "check_joint_angles": "robocal.model.chain",
        "parse_parameter_name": "robocal.model.chain",
        "IKResult": "robocal.model.ik",
        "irb120_ik": "robocal.model.ik",
        "joint_jacobian": "robocal.model.ik",
        "solve_ik": "robocal.model.ik",
        "follow_path": "robocal.model.ik_paths",
        "all_length_names": "robocal.model.kinematics",
        "forward_kinematics": "robocal.model.kinematics",
        "joint_frames": "robocal.model.kinematics",
        "length_regressor": "robocal.model.kinematics",
        "position_jacobian": "robocal.model.kinematics",
        "tcp_position": "robocal.model.kinematics",
        "builtin_robot": "robocal.model.robots",
        "builtin_robot_names": "robocal.model.robots",
    },
)
