"""Buffers of numba kernels: growing them, and large ones written only in part.

Copying rows element by element, not by slice assignment: numba compiles ``a[:n] = b``
into seconds of code per kernel that uses it (1.8 s for a 1-D copy, 2.6 s for a 2-D one,
measured on a cold cache), and every kernel compiled on a user's first run counts.
"""

from __future__ import annotations

import math
import mmap

import numpy as np
from numba import njit


def sparse_zeros(shape: tuple[int, ...], dtype) -> np.ndarray:
    """Zeros whose memory is taken only where they are written, in small pages.

    numpy asks the kernel for huge pages (2 MiB) for a large array, so the first write
    anywhere in one costs the whole page: the memory, and the time to clear it, which on a
    virtual machine whose free memory went back to its host was 2.3 s for 0.8 GB. An
    array written in scattered pieces (the colonies' pheromone: a few percent of its
    tiles) is better in an anonymous mapping of small pages, which reads as zeros and is
    backed page by page as it is written."""
    count = math.prod(shape)
    buffer = mmap.mmap(-1, max(count * np.dtype(dtype).itemsize, 1))
    if hasattr(mmap, "MADV_NOHUGEPAGE"):  # Linux
        buffer.madvise(mmap.MADV_NOHUGEPAGE)
    return np.frombuffer(buffer, dtype=dtype, count=count).reshape(shape)


@njit(cache=True)
def grown(a, n):
    """A float array twice as long as ``a`` (at least 1), its first ``n`` items ``a``'s."""
    out = np.empty(max(2 * a.shape[0], 1))
    for k in range(n):
        out[k] = a[k]
    return out


@njit(cache=True)
def grown_rows(a, n):
    """A float array of twice ``a``'s rows (at least 1), its first ``n`` rows ``a``'s."""
    out = np.empty((max(2 * a.shape[0], 1), a.shape[1]))
    for k in range(n):
        for c in range(a.shape[1]):
            out[k, c] = a[k, c]
    return out
