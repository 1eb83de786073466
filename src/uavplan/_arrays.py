"""Growing the buffers of numba kernels.

Copying rows element by element, not by slice assignment: numba compiles ``a[:n] = b``
into seconds of code per kernel that uses it (1.8 s for a 1-D copy, 2.6 s for a 2-D one,
measured on a cold cache), and every kernel compiled on a user's first run counts.
"""

from __future__ import annotations

import numpy as np
from numba import njit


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
