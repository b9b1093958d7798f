"""Input checks shared by the estimators (private).

The estimators never let a bad input turn into a NaN or a numpy warning: every check
here raises :class:`InvalidInput`, which the public functions catch and turn into a
result with ``valid=False`` and the message as ``reason``.  The fast paths (a float64
ndarray of shape (3,), a list/tuple of three Python floats, a Python float) avoid
``np.asarray`` because it dominates the cost of a single-contact estimate.
"""

import math

import numpy as np

__all__ = []  # private module

_isfinite = math.isfinite
_ndarray = np.ndarray
_REAL_KINDS = frozenset("fiu")


class InvalidInput(Exception):
    """Internal signal: an input is unusable; the message becomes ``reason``."""


def _describe(x):
    text = repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


def vec3(x, name):
    """Return ``x`` as a tuple of three finite Python floats or raise InvalidInput."""
    tx = type(x)
    if tx is _ndarray:
        if x.dtype.kind not in _REAL_KINDS:
            raise InvalidInput(f"{name} must hold real numbers, got an array of dtype {x.dtype}")
        if x.shape != (3,):
            if x.size == 3 and x.ndim == 2:  # accept column or row vectors
                x = x.reshape(3)
            else:
                raise InvalidInput(f"{name} must be a 3-vector of shape (3,), got shape {x.shape}")
        a, b, c = x.tolist()
        if x.dtype.kind != "f":
            a, b, c = float(a), float(b), float(c)
    elif (tx is list or tx is tuple) and len(x) == 3 and all(type(e) is float or type(e) is int for e in x):
        try:
            a, b, c = float(x[0]), float(x[1]), float(x[2])
        except OverflowError:  # Python ints beyond the float range
            raise InvalidInput(f"{name} must be finite, got {_describe(x)}") from None
    else:
        try:
            arr = np.asarray(x)
        except (TypeError, ValueError) as exc:  # ragged sequences, odd objects
            raise InvalidInput(f"{name} must be a 3-vector of real numbers, got {_describe(x)} "
                               f"({exc})") from None
        if arr.dtype.kind not in _REAL_KINDS:
            raise InvalidInput(f"{name} must be a 3-vector of real numbers, got {_describe(x)}")
        return vec3(arr, name)
    if not (_isfinite(a) and _isfinite(b) and _isfinite(c)):
        raise InvalidInput(f"{name} must be finite, got ({a!r}, {b!r}, {c!r})")
    return a, b, c


def scalar(x, name):
    """Return ``x`` as a finite Python float or raise InvalidInput."""
    if type(x) is float or type(x) is int:
        try:
            v = float(x)
        except OverflowError:
            raise InvalidInput(f"{name} must be finite, got {_describe(x)}") from None
    else:
        if isinstance(x, (bool, np.bool_)):
            raise InvalidInput(f"{name} must be a real number, got {x!r}")
        try:
            arr = np.asarray(x)
        except (TypeError, ValueError):
            raise InvalidInput(f"{name} must be a real number, got {_describe(x)}") from None
        if arr.shape != () or arr.dtype.kind not in _REAL_KINDS:
            raise InvalidInput(f"{name} must be a real scalar, got {_describe(x)}")
        v = float(arr)
    if not _isfinite(v):
        raise InvalidInput(f"{name} must be finite, got {v!r}")
    return v


def positive(x, name):
    """Finite float > 0 or InvalidInput."""
    v = scalar(x, name)
    if not v > 0.0:
        raise InvalidInput(f"{name} must be > 0, got {v!r}")
    return v


def nonnegative(x, name):
    """Finite float >= 0 or InvalidInput."""
    v = scalar(x, name)
    if not v >= 0.0:
        raise InvalidInput(f"{name} must be >= 0, got {v!r}")
    return v


def unit3(x, name):
    """Normalised 3-vector (tuple of floats) or InvalidInput for zero length."""
    a, b, c = vec3(x, name)
    n = math.sqrt(a * a + b * b + c * c)
    if not n > 1e-12:
        raise InvalidInput(f"{name} must be a non-zero direction, got ({a!r}, {b!r}, {c!r})")
    return a / n, b / n, c / n


def points(x, name):
    """Return ``x`` as a finite float array of shape (k, 3), k >= 1, or raise InvalidInput.

    A single 3-vector is accepted as one row.
    """
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a 3-vector or an array of shape (k, 3), "
                           f"got {_describe(x)}") from None
    if arr.dtype.kind not in _REAL_KINDS:
        raise InvalidInput(f"{name} must hold real numbers, got {_describe(x)}")
    if arr.shape == (3,):
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise InvalidInput(f"{name} must be a 3-vector or an array of shape (k, 3), got shape {arr.shape}")
    arr = arr.astype(float)
    if not np.isfinite(arr).all():
        raise InvalidInput(f"{name} must be finite, got {arr.tolist()}")
    return arr


def frozen(values):
    """Read-only float64 array from a sequence (the result types are immutable)."""
    out = np.array(values, dtype=float)
    out.flags.writeable = False
    return out
