"""Run a numba kernel over work items on several threads.

The per-particle passes are compiled as serial ``nogil`` numba functions that take a range of
work items [start, stop) and write their own slots of preallocated outputs; this module
splits the items into chunks and runs them on a thread pool. Compared with ``prange`` this
halves the compile time of every pass (numba's parallel back end compiles each function
twice) and lets the caller choose the thread count. Results do not depend on the number of
threads or on the chunking: every item is computed by the same code from the same inputs.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numba

_CHUNKS_PER_THREAD = 8  # small chunks balance uneven work (clustered particles)


def threads(n: int | None = None) -> int:
    """The thread count to use: ``n`` or numba's (NUMBA_NUM_THREADS / set_num_threads)."""
    if n is None:
        return numba.get_num_threads()
    n = int(n)
    if n < 1:
        raise ValueError(f"threads must be at least 1; got {n}")
    return n


REDUCE_CHUNKS = 8         # fixed chunk count for reductions (see run)


def run(kernel, n_items: int, *args, n_threads: int | None = None,
        chunks: int | None = None) -> list:
    """Call ``kernel(start, stop, *args)`` over chunks covering range(n_items); returns the
    kernel's return values in chunk order (contiguous item ranges, so concatenating
    per-chunk outputs gives the same arrays for any thread count).

    ``chunks`` fixes the number of chunks whatever the thread count: kernels that return
    partial sums to be added up need it, so that the summation order, and hence the
    round-off, does not depend on the number of threads.
    """
    t = threads(n_threads)
    if chunks is None and (t == 1 or n_items <= 1):
        return [kernel(0, n_items, *args)]
    n_chunks = max(1, min(n_items, chunks if chunks is not None else t * _CHUNKS_PER_THREAD))
    edges = [(k * n_items) // n_chunks for k in range(n_chunks + 1)]
    return each(kernel, [(a, b, *args) for a, b in zip(edges[:-1], edges[1:])], t)


def each(kernel, arg_tuples, n_threads: int | None = None) -> list:
    """Call ``kernel(*args)`` for every tuple in ``arg_tuples`` on the pool; results in order.
    For per-chunk outputs of an earlier :func:`run` that are processed chunk by chunk."""
    t = threads(n_threads)
    if t == 1 or len(arg_tuples) <= 1:
        return [kernel(*a) for a in arg_tuples]
    pool = _pool(t)
    return [f.result() for f in [pool.submit(kernel, *a) for a in arg_tuples]]


_POOLS: dict = {}


def _pool(t: int) -> ThreadPoolExecutor:
    """One long-lived pool per thread count (starting threads costs ~5 ms a pass)."""
    if t not in _POOLS:
        _POOLS[t] = ThreadPoolExecutor(max_workers=t, thread_name_prefix="sph")
    return _POOLS[t]
