"""What a configuration accepts as a number (SPEC §4), for the scenario schema
(``config``) and the dispersions (``dispersions``) alike.

A number is an ``int`` or a ``float`` (never a bool, a string or None), finite,
and at most ``MAX_MAGNITUDE`` in magnitude; a list of numbers is a nested list
of them, rectangular, of a given depth. A value that must be positive is also
at least ``MIN_POSITIVE``. The models multiply and divide pairs of these
numbers (``F_MAX / m_c``, ``t_max / dt``, a shell's radius cubed, ``r / keep_out``)
and so stay within float64's range (about 1e±308) with room to spare: without
the bounds, ``1e308`` or a subnormal ``5e-324`` loaded and overflowed later,
and an integer too large for a float raised ``OverflowError``. The bounds are
far outside any physical value in SI units (the largest default is 1500 s, the
smallest 1e-3 rad/s).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["MAX_MAGNITUDE", "MIN_POSITIVE", "NotANumber", "as_float", "as_array"]

MAX_MAGNITUDE = 1e12
MIN_POSITIVE = 1e-12


class NotANumber(ValueError):
    """Why a value is not an accepted number (``str(e)``, one phrase)."""


def _is_number(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool | np.bool_)


def as_float(x) -> float:
    """``x`` as a finite float of magnitude <= ``MAX_MAGNITUDE`` (else ``NotANumber``)."""
    if not _is_number(x):
        raise NotANumber("expected a number")
    try:
        f = float(x)
    except OverflowError:  # an int beyond float64
        f = math.inf
    if math.isnan(f) or (math.isinf(f) and isinstance(x, float)):
        raise NotANumber("must be finite")
    if not abs(f) <= MAX_MAGNITUDE:
        raise NotANumber(f"magnitude must be <= {MAX_MAGNITUDE:.0e} (larger numbers overflow the models)")
    return f


def as_array(value, ndim: int | None = None, what: str | None = None) -> np.ndarray:
    """A (nested) list of numbers as a float64 array, checked leaf by leaf.

    ``ndim``: the depth the value must have (None: a scalar or a list of any
    depth up to 2). ``what``: the phrase of the "expected ..." message.
    Raises ``NotANumber``.
    """
    what = what or (f"a {ndim}-d list of numbers" if ndim else "a number or a list of numbers")
    if isinstance(value, np.ndarray):
        value = value.tolist()
    depth = _depth(value, what, ndim if ndim is not None else 2)
    if ndim is not None and depth != ndim:
        raise NotANumber(f"expected {what}")
    floats = _floats(value)
    try:
        return np.asarray(floats, dtype=float)
    except ValueError:  # ragged rows
        raise NotANumber(f"expected {what} (rows of equal length)") from None


def _depth(v, what: str, max_depth: int) -> int:
    """The nesting depth of a list of numbers (every leaf a number)."""
    if isinstance(v, list | tuple):
        if max_depth == 0 or not v:
            raise NotANumber(f"expected {what}")
        depths = {_depth(x, what, max_depth - 1) for x in v}
        if len(depths) != 1:
            raise NotANumber(f"expected {what}")
        return depths.pop() + 1
    if not _is_number(v):
        raise NotANumber(f"expected {what}")
    return 0


def _floats(v):
    return [_floats(x) for x in v] if isinstance(v, list | tuple) else as_float(v)
