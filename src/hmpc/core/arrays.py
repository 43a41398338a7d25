"""The array types of hmpc's signatures, one definition for the whole package.

Written against :data:`numpy.typing.NDArray` of a concrete scalar type only, never numpy's
internal generic parameters (shape tuples, ``number[_64Bit]``), which change between numpy
releases: a function that builds its result with arithmetic returns a ``FloatArray`` through
``np.asarray(..., dtype=np.float64)`` or an annotated local, not by hoping the inferred type
matches.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: float64 arrays: positions [m], times [s], covariances [m^2, ...], angles [rad].
FloatArray = NDArray[np.float64]
#: int64 arrays: identifiers, indices, counts.
IntArray = NDArray[np.int64]
#: boolean masks.
BoolArray = NDArray[np.bool_]

__all__ = ["BoolArray", "FloatArray", "IntArray"]
