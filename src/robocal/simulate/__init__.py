"""The robot in silico: a "CAD with errors" and the measurements it would give."""

from robocal.simulate.observe import PLANES, simulate_observations
from robocal.simulate.perturb import PAPER_CLEARANCES, random_deltas

__all__ = ["PAPER_CLEARANCES", "PLANES", "random_deltas", "simulate_observations"]
