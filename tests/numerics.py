"""Tolerances at a number format's resolution, for outputs computed on another machine.

A float32 network gives the same bits on the same machine, but another CPU (another MKL code
path: AMD against Intel; another instruction set: AVX2 against AVX-512) sums its products in
another order: the same outputs to a few units in the last place (ulp) of their *scale*, not of
each value (an output near 0 is a difference of terms near the scale). So a stored float32 output
is compared to ``ulps`` float32 ulps of the largest magnitude involved, and an exact comparison
is kept only where the reference is computed on the same machine in the same run.
"""

from __future__ import annotations

import numpy as np

#: float32's unit in the last place at 1.0 (2**-23)
FLOAT32_EPS = float(np.finfo(np.float32).eps)


def float32_resolution(scale: float, ulps: int = 8) -> float:
    """``ulps`` float32 ulps at ``scale`` (at least at 1.0): the round-off of a float32 sum."""
    return ulps * FLOAT32_EPS * max(1.0, abs(float(scale)))


def assert_float32_close(actual, desired, scale: float | None = None, ulps: int = 8, **kw) -> None:
    """``actual`` equals ``desired`` to ``ulps`` float32 ulps of ``scale`` (by default the
    largest magnitude in ``desired``); keyword arguments go to numpy's assert (``err_msg``)."""
    desired = np.asarray(desired)
    if scale is None:
        scale = float(np.max(np.abs(desired))) if desired.size else 1.0
    atol = float32_resolution(scale, ulps)
    np.testing.assert_allclose(actual, desired, rtol=0.0, atol=atol, **kw)
