"""Hypothesis strategies for random serial chains."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from robocal.model import SerialChain

finite = st.floats(-500, 500, allow_nan=False, allow_infinity=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False, allow_infinity=False)


@st.composite
def chains(draw: st.DrawFn, max_joints: int = 7) -> SerialChain:
    n = draw(st.integers(1, max_joints))
    vec = lambda el: st.lists(el, min_size=n, max_size=n)  # noqa: E731
    return SerialChain(
        theta=draw(vec(angle)),
        d=draw(vec(finite)),
        a=draw(vec(finite)),
        alpha=draw(vec(angle)),
        tool=draw(st.lists(finite, min_size=3, max_size=3)),
        convention=draw(st.sampled_from(["dh", "mdh"])),
    )


seeds = st.integers(0, 2**32 - 1)
