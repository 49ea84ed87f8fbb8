"""One angle wrap for the whole project: angles to [-pi, pi), for Python floats and numpy arrays alike."""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap(a):
    """``a`` wrapped to [-pi, pi): a Python float for a float, an array (same dtype) for an array.

    Arrays take floor rather than numpy's float modulo, several times faster on the filters' particle arrays.
    """
    if isinstance(a, float | int):
        return (a + math.pi) % TWO_PI - math.pi
    return a - TWO_PI * np.floor((a + np.pi) * (1.0 / TWO_PI))
