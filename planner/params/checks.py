"""Validation helpers: every parameter set raises ValueError naming the field, value and range."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np


def _is_real(value: object) -> bool:
    """A Python or NumPy real number (a 0-d numeric array too); bools are not numbers."""
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:59] + "…"


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number.

    Args:
        name: Field or argument name used in the error message.
        value: The value to check.

    Returns:
        The value converted to ``float``.

    Raises:
        ValueError: If the value is not a real number (bools and strings are not, even
            ``True`` or ``"0.3"``), or is NaN or infinite.
    """
    if not _is_real(value):
        raise ValueError(f"{name} must be a finite real number, got {_shown(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a finite real number, got {_shown(value)}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} must be a finite real number, got {_shown(value)}")
    return out


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Check that ``value`` is finite and inside an interval.

    Args:
        name: Field or argument name used in the error message.
        value: The value to check.
        low: Lower bound.
        high: Upper bound.
        low_open: Exclude ``low`` itself.
        high_open: Exclude ``high`` itself.

    Returns:
        The value as a float.

    Raises:
        ValueError: Naming the field, the value and the allowed range.
    """
    out = check_finite(name, value)
    too_low = out <= low if low_open else out < low
    too_high = out >= high if high_open else out > high
    if too_low or too_high:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ValueError(f"{name} must be in {left}{low:g}, {high:g}{right}, got {value!r}")
    return out


def check_positive(name: str, value: float) -> float:
    """Check that ``value`` is finite and strictly positive."""
    return check_range(name, value, 0.0, math.inf, low_open=True)


def check_vector(name: str, value: Sequence[float], length: int | None = None) -> tuple[float, ...]:
    """Check a sequence of finite numbers, optionally of a fixed length.

    Args:
        name: Field or argument name used in the error message.
        value: Sequence to check.
        length: Required number of entries, or None for any non-empty length.

    Returns:
        The entries as a tuple of floats.

    Raises:
        ValueError: If it is not a sequence of finite numbers of the required length.
    """
    if isinstance(value, str | bytes) or (
        isinstance(value, Sequence) and not all(_is_real(v) for v in value)
    ):  # np.asarray would read "0.3" and True as numbers
        raise ValueError(f"{name} must be a sequence of finite numbers, got {_shown(value)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(
            f"{name} must be a sequence of finite numbers, got {_shown(value)}"
        ) from None
    if arr.ndim != 1 or arr.size == 0 or (length is not None and arr.size != length):
        want = f"{length} finite numbers" if length is not None else "a non-empty 1-D sequence"
        raise ValueError(f"{name} must be {want}, got {_shown(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite numbers, got {_shown(value)}")
    return tuple(float(v) for v in arr)
