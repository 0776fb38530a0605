"""The robot in silico: a "CAD with errors", the measurements it would give, tolerance studies."""

from robocal.simulate.observe import simulate_observations
from robocal.simulate.perturb import PAPER_CLEARANCES, random_deltas
from robocal.simulate.study import StudyResult, run_study

__all__ = [
    "PAPER_CLEARANCES",
    "StudyResult",
    "random_deltas",
    "run_study",
    "simulate_observations",
]
