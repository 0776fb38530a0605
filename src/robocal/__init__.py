"""robocal — kinematic calibration of serial robots from low-cost measurements.

Data flows one way: robot model (:mod:`robocal.model`) → calibration plan (:mod:`robocal.plan`)
→ measurement from video (:mod:`robocal.video`: decode, track; :mod:`robocal.tracker`: Tracker
projects; :mod:`robocal.camera`: the lens; :mod:`robocal.measure`: pixels → plane mm) →
synchronisation with the joint log (:mod:`robocal.sync`) → identification
(:mod:`robocal.identify`) → validation (:mod:`robocal.validate`) → report
(:mod:`robocal.report`); :mod:`robocal.pipeline` runs the whole chain for a project and
:mod:`robocal.simulate` / :mod:`robocal.demo` reproduce the experiment in silico.
Lengths in mm, angles in radians in the API.
"""

from robocal.errors import IdentifiabilityError, InputError, RobocalError, RobotModelError
from robocal.identify import (
    IdentificationResult,
    identify,
    identify_lengths,
    predict_uncertainty,
    resolve_parameters,
)
from robocal.io import load_robot, read_observations_csv, read_robot_yaml, write_robot_yaml
from robocal.model import (
    SerialChain,
    builtin_robot,
    builtin_robot_names,
    forward_kinematics,
    length_regressor,
    position_jacobian,
    tcp_position,
)
from robocal.observations import DistanceObservations, Observations, stack_observations
from robocal.validate import compare_models, metrics

__version__ = "0.1.0"

__all__ = [
    "DistanceObservations",
    "IdentifiabilityError",
    "IdentificationResult",
    "InputError",
    "Observations",
    "RobocalError",
    "RobotModelError",
    "SerialChain",
    "__version__",
    "builtin_robot",
    "builtin_robot_names",
    "compare_models",
    "forward_kinematics",
    "identify",
    "identify_lengths",
    "length_regressor",
    "load_robot",
    "metrics",
    "position_jacobian",
    "predict_uncertainty",
    "read_observations_csv",
    "read_robot_yaml",
    "resolve_parameters",
    "stack_observations",
    "tcp_position",
    "write_robot_yaml",
]
