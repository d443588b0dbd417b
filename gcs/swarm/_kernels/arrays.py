"""Array conventions and small vector helpers shared by the swarm kernels.

Everything in ``gcs.swarm._kernels`` takes contiguous float64 / int64 / bool arrays and writes into a
caller-given output, so each kernel compiles once (``cache=True`` keeps the machine code between
processes); ``as_f64`` and ``as_bool`` make one kind of array for every caller.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_TINY = 1e-12


def as_f64(a: object) -> np.ndarray:
    """A C-contiguous, *writable* float64 array (copied only when needed).

    Numba compiles a separate specialisation for read-only arrays (and ``SwarmState`` holds
    read-only ones); passing one kind everywhere keeps it to one compile per kernel.
    """
    arr = np.asarray(a, dtype=np.float64)
    if not (arr.flags.c_contiguous and arr.flags.writeable):
        arr = np.array(arr, dtype=np.float64, order="C")
    return arr


def as_bool(a: object, n: int) -> np.ndarray:
    """A C-contiguous, writable (n,) bool array; None means all True."""
    if a is None:
        return np.ones(n, dtype=np.bool_)
    arr = np.asarray(a, dtype=np.bool_)
    if arr.shape != (n,):
        arr = np.broadcast_to(arr, (n,))
    if not (arr.flags.c_contiguous and arr.flags.writeable):
        arr = np.array(arr, dtype=np.bool_, order="C")
    return arr


@njit(cache=True)
def _norm3(x: float, y: float, z: float) -> float:
    return math.sqrt(x * x + y * y + z * z)


@njit(cache=True)
def unit_rows(v: np.ndarray, fallback: np.ndarray, out: np.ndarray) -> None:
    """out[i] = v[i]/|v[i]|, or fallback[i]/|fallback[i]| when v[i] is ~0 or not finite."""
    for i in range(v.shape[0]):
        x, y, z = v[i, 0], v[i, 1], v[i, 2]
        n = _norm3(x, y, z)
        if not (n > _TINY and math.isfinite(n)):
            x, y, z = fallback[i, 0], fallback[i, 1], fallback[i, 2]
            n = _norm3(x, y, z)
        out[i, 0] = x / n
        out[i, 1] = y / n
        out[i, 2] = z / n

