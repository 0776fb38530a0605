"""The Examples sections of the identification modules run as written (numpydoc doctests)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "robocal.identify.design",
    "robocal.identify.identifiability",
    "robocal.identify.linear",
    "robocal.identify.parameters",
    "robocal.identify.plausibility",
    "robocal.identify.registration",
    "robocal.identify.solver",
    "robocal.identify.uncertainty",
    "robocal.plan.placement",
    "robocal.simulate.realistic",
    "robocal.validate",
]


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
