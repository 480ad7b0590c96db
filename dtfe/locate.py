"""Point location in a tessellation by a visibility walk (numba).

From a start simplex, step to the neighbour across a face whose barycentric coordinate is
negative until all coordinates are >= -EPS. The first half of the step budget crosses the
face with the most negative coordinate (short paths); the second half picks among the
negative faces at random, the stochastic walk of Devillers, Pion & Teillaud (2002), which
terminates with probability one even where round-off in thin simplices would make a
deterministic walk cycle. Flat simplices of degenerate input are crossed by a neighbour we
did not come from. Leaving the tessellation (neighbour -1) means the point is outside it;
an exhausted budget returns -2 and the caller decides (``scan`` tests every simplex).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .geometry import barycentric

EPS = 1e-12
OUTSIDE = -1
UNKNOWN = -2


@njit(cache=True)
def _walk(P, S, nbr, x, s, lam, max_steps, seed):
    D1 = S.shape[1]
    prev = -1
    state = np.uint64(seed) * np.uint64(6364136223846793005) + np.uint64(1442695040888963407)
    for step in range(max_steps):
        if not barycentric(P, S, s, x, lam):
            nxt = -1
            for k in range(D1):
                t = nbr[s, (k + step) % D1]
                if t >= 0 and t != prev:
                    nxt = t
                    break
            if nxt < 0:
                return OUTSIDE
            prev, s = s, nxt
            continue
        kmin = 0
        for k in range(1, D1):
            if lam[k] < lam[kmin]:
                kmin = k
        if lam[kmin] >= -EPS:
            return s
        if step >= max_steps // 2:
            # stochastic choice among the faces that separate the point
            state = state * np.uint64(6364136223846793005) + np.uint64(1442695040888963407)
            r = int(state >> np.uint64(33)) % D1
            for k in range(D1):
                kk = (r + k) % D1
                if lam[kk] < -EPS:
                    kmin = kk
                    break
        t = nbr[s, kmin]
        if t < 0:
            return OUTSIDE
        prev, s = s, t
    return UNKNOWN


@njit(cache=True, parallel=True)
def locate(P, S, nbr, X, start, max_steps):
    """Simplex containing each query point (-1 outside, -2 undecided) and barycentric weights."""
    Q = X.shape[0]
    D1 = S.shape[1]
    out = np.empty(Q, dtype=np.int64)
    bary = np.zeros((Q, D1))
    for q in prange(Q):
        lam = np.empty(D1)
        s = _walk(P, S, nbr, X[q], start[q], lam, max_steps, q + 1)
        out[q] = s
        if s >= 0:
            for k in range(D1):
                bary[q, k] = lam[k]
    return out, bary


@njit(cache=True, parallel=True)
def scan(P, S, X):
    """Brute-force location: test every simplex (for the rare undecided walks)."""
    Q = X.shape[0]
    D1 = S.shape[1]
    out = np.full(Q, OUTSIDE, dtype=np.int64)
    bary = np.zeros((Q, D1))
    for q in prange(Q):
        lam = np.empty(D1)
        for s in range(S.shape[0]):
            if barycentric(P, S, s, X[q], lam):
                mn = lam[0]
                for k in range(1, D1):
                    mn = min(mn, lam[k])
                if mn >= -EPS:
                    out[q] = s
                    for k in range(D1):
                        bary[q, k] = lam[k]
                    break
    return out, bary
