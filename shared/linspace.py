"""``np.linspace(start, stop, num)`` of two floats, the same bits, without its general
machinery (a dozen numpy calls for the dtype, the shape and the output class: some 8 us
where the arithmetic takes 1). The world step, the planner's straight check and the
command guard make a few of these per control period.

numpy 1.26's way for scalars: ``step = (stop - start) / div`` (div = num - 1, or num
without the endpoint), ``y = arange(num) * step + start``, the endpoint set to ``stop``;
a zero step (``stop == start``, or an underflow) takes ``y = arange(num) / div * delta``
instead. Anything else (non-finite ends, num < 2) is handed to ``np.linspace`` itself.
``tests/world/test_linspace.py`` checks it against numpy.
"""
from __future__ import annotations

import math

import numpy as np


def linspace(start: float, stop: float, num: int, endpoint: bool = True) -> np.ndarray:
    """``np.linspace(start, stop, num, endpoint=endpoint)`` (float64), the same values."""
    start, stop, num = float(start), float(stop), int(num)
    div = num - 1 if endpoint else num
    if num < 2 or not (math.isfinite(start) and math.isfinite(stop)):
        return np.linspace(start, stop, num, endpoint=endpoint)
    delta = stop - start
    step = delta / div
    y = np.arange(num, dtype=float)
    if step == 0.0:                           # numpy's denormal handling (gh-5437)
        y /= div
        y *= delta
    else:
        y *= step
    y += start
    if endpoint:
        y[-1] = stop
    return y
