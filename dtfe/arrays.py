"""Sorted unique values of 1-D integer arrays by sorting.

numpy 2.4's ``np.unique`` of an integer array without ``return_*`` takes a hash path that was
measured here to be 16x slower than a sort (2e5 int64: 49 ms against 3 ms; with
``return_inverse`` 11 ms against 4 ms). These helpers give the same results as
``np.unique`` (ascending values; ``first`` is each value's first occurrence) through
``np.sort`` / ``np.argsort``, for the per-step paths (particle bookkeeping, the feedback's
neighbour sets, the periodic tessellation's image sets).
"""
from __future__ import annotations

import numpy as np


def _heads(s):
    flag = np.empty(s.size, dtype=bool)
    if s.size:
        flag[0] = True
        np.not_equal(s[1:], s[:-1], out=flag[1:])
    return flag


def unique(a) -> np.ndarray:
    """np.unique(a) for a 1-D array (ravelled otherwise)."""
    s = np.sort(np.ravel(a))
    return s[_heads(s)]


def unique_inverse(a):
    """(np.unique(a), inverse) with a == values[inverse]."""
    a = np.ravel(a)
    order = np.argsort(a)
    s = a[order]
    flag = _heads(s)
    inv = np.empty(a.size, dtype=np.int64)
    inv[order] = np.cumsum(flag) - 1
    return s[flag], inv


def unique_first(a):
    """(np.unique(a), the index of each value's first occurrence in a)."""
    a = np.ravel(a)
    order = np.argsort(a, kind="stable")
    s = a[order]
    flag = _heads(s)
    return s[flag], order[flag]


def all_distinct(a) -> bool:
    """True if no value of a repeats."""
    s = np.sort(np.ravel(a))
    return bool((s[1:] != s[:-1]).all())
