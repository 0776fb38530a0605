"""Read-only arrays: the one helper that freezes the arrays of robocal's value types."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

__all__ = ["readonly"]


def readonly(values: ArrayLike, dtype: DTypeLike | None = None) -> NDArray:
    """A read-only copy of ``values``.

    Parameters
    ----------
    values : array_like
        Any shape.
    dtype : data-type, optional
        Convert to it (default: keep the dtype NumPy gives ``values``).

    Returns
    -------
    ndarray
        A new array, same shape as ``values``, with ``flags.writeable`` False: a frozen value
        type can hand it out without a copy, and a caller's later change to ``values`` does
        not reach it.

    Examples
    --------
    >>> a = readonly([1.0, 2.0])
    >>> a.flags.writeable
    False
    """
    out = np.array(values, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out
