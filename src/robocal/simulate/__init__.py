"""The robot in silico: a "CAD with errors", the measurements it would give, tolerance studies."""

from typing import TYPE_CHECKING, Any

from robocal.simulate.observe import simulate_observations
from robocal.simulate.perturb import PAPER_CLEARANCES, random_deltas

if TYPE_CHECKING:
    from robocal.simulate.study import StudyResult, run_study

__all__ = [
    "PAPER_CLEARANCES",
    "StudyResult",
    "random_deltas",
    "run_study",
    "simulate_observations",
]


def __getattr__(name: str) -> Any:
    # the study imports identification and validation, which import the planning code, which
    # imports robocal.simulate.observe: importing the study on first use keeps that cycle open
    if name in ("StudyResult", "run_study"):
        from robocal.simulate import study

        return getattr(study, name)
    raise AttributeError(f"module 'robocal.simulate' has no attribute {name!r}")
