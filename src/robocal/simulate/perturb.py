"""Perturbations that turn a nominal robot into a simulated "true" one.

Apply them with :meth:`robocal.model.SerialChain.shifted`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robocal.model.chain import SerialChain, parse_parameter_name

__all__ = ["PAPER_CLEARANCES", "random_deltas"]

#: The paper's §3 scenario for the IRB 120: 0.5 mm misalignments at the junctions of links
#: 1–2, 3–4 and 5–6, i.e. along d1, d4 and d6 (mm).
PAPER_CLEARANCES: dict[str, float] = {"d1": 0.5, "d4": 0.5, "d6": 0.5}


def random_deltas(
    chain: SerialChain,
    names: Sequence[str],
    tolerance: float,
    rng: np.random.Generator,
    *,
    distribution: str = "uniform",
) -> dict[str, float]:
    """Seeded random parameter deltas.

    Parameters
    ----------
    chain : SerialChain
        Robot the names refer to.
    names : sequence of str
        Parameters to perturb.
    tolerance : float
        Half-width of the uniform interval, or standard deviation of the normal — mm for
        lengths, radians for angles (the same number for all names).
    rng : numpy.random.Generator
    distribution : {"uniform", "normal"}

    Returns
    -------
    dict of str to float
    """
    for n in names:
        parse_parameter_name(n, chain.n_joints)
    if distribution == "uniform":
        values = rng.uniform(-tolerance, tolerance, size=len(names))
    elif distribution == "normal":
        values = rng.normal(0.0, tolerance, size=len(names))
    else:
        raise ValueError(f"distribution must be 'uniform' or 'normal', got {distribution!r}")
    return {n: float(v) for n, v in zip(names, values, strict=True)}
