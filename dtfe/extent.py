"""One-pass extents of point sets, for the per-step paths (tree builds, input checks).

numpy's ``x.min(axis=0)`` on a C-ordered (N, D) array walks it with strides; measured here
6x slower than one numba pass that keeps both bounds (N = 4e4, D = 3: 2.4 ms against 0.4 ms
per bound on a loaded machine). These give the same values as numpy's reductions.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def bounds(x):
    """(lo, hi): per-axis minimum and maximum of x (N >= 1, D), as x.min(axis=0) and
    x.max(axis=0) for finite x."""
    n, D = x.shape
    lo = x[0].copy()
    hi = x[0].copy()
    for i in range(1, n):
        for d in range(D):
            v = x[i, d]
            if v < lo[d]:
                lo[d] = v
            if v > hi[d]:
                hi[d] = v
    return lo, hi


@njit(cache=True)
def separation_gram(x, box):
    """(D, D) sum_j d_j d_j^T of the separations d_j = x_j - x_0, each component wrapped into
    [-L/2, L/2] where box[k] > 0 (box[k] = 0: open along k). Its eigenvalues are the squared
    singular values of the (N, D) matrix of the d_j."""
    n, D = x.shape
    G = np.zeros((D, D))
    d = np.empty(D)
    for j in range(n):
        for a in range(D):
            v = x[j, a] - x[0, a]
            if box[a] > 0:
                v -= box[a] * np.rint(v / box[a])
            d[a] = v
        for a in range(D):
            for b in range(D):
                G[a, b] += d[a] * d[b]
    return G
