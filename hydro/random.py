"""Counter-based random numbers: a draw is a function of (run seed, stream, particle id, step).

Effects that draw per particle (stochastic star formation, kinetic feedback directions) must
give the same numbers whether a run goes straight through or is resumed from a snapshot, and
whatever the thread count or the order of the particles in the arrays. A generator that is
advanced draw by draw cannot promise that; a hash of the draw's key can. Each key is mixed
with SplitMix64 (Steele, Lea & Flood 2014; the finaliser of Java's SplittableRandom, which
passes BigCrush), and the top 53 bits give a double in [0, 1).

    uniform(seed, stream, ids, step, k=0) -> (N,) floats in [0, 1)

``stream`` separates the users of one run (e.g. STREAM_SF, STREAM_FEEDBACK), ``k`` several
draws for the same particle and step. ``uniform_pairs`` keys a draw by two ids (a star and
one of its gas neighbours: a gas particle next to two stars gets two independent draws).
"""
from __future__ import annotations

import numpy as np
from numba import njit, uint64

STREAM_SF = 1
STREAM_FEEDBACK = 2



@njit(cache=True, inline="always")
def _mix(z):
    z = (z ^ (z >> uint64(30))) * uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> uint64(27))) * uint64(0x94D049BB133111EB)
    return z ^ (z >> uint64(31))


@njit(cache=True)
def _uniform(seed, stream, ids, ids2, step, k, out):
    g = uint64(0x9E3779B97F4A7C15)
    base = _mix(uint64(seed) * g + uint64(stream))
    base = _mix(base + uint64(step) * g)
    base = _mix(base + uint64(k) * g)
    for i in range(ids.size):
        z = _mix(base ^ (uint64(ids[i]) * g + g))
        if ids2.size:
            z = _mix(z ^ (uint64(ids2[i]) * g + g))
        out[i] = (z >> uint64(11)) * (1.0 / 9007199254740992.0)


def _key_ids(ids, what):
    ids = np.ascontiguousarray(ids, dtype=np.int64)
    if ids.size and ids.min() < 0:
        raise ValueError(f"random keys need non-negative {what}")
    return ids


def _check_keys(seed, stream, step, k):
    for name, v in (("seed", seed), ("stream", stream), ("step", step), ("k", k)):
        if int(v) < 0:
            raise ValueError(f"random key {name} must be a non-negative integer; got {v}")


def uniform(seed: int, stream: int, ids, step: int, k: int = 0) -> np.ndarray:
    """Uniform [0, 1) draws, one per id, keyed by (seed, stream, id, step, k); seed, ids and
    step must be non-negative integers."""
    ids = _key_ids(ids, "particle ids")
    _check_keys(seed, stream, step, k)
    out = np.empty(ids.size)
    _uniform(int(seed), int(stream), ids, np.zeros(0, np.int64), int(step), int(k), out)
    return out


def uniform_pairs(seed: int, stream: int, ids, ids2, step: int, k: int = 0) -> np.ndarray:
    """Uniform [0, 1) draws keyed by (seed, stream, ids[i], ids2[i], step, k)."""
    ids, ids2 = _key_ids(ids, "particle ids"), _key_ids(ids2, "particle ids")
    if ids.shape != ids2.shape:
        raise ValueError("uniform_pairs needs two id arrays of one length")
    _check_keys(seed, stream, step, k)
    out = np.empty(ids.size)
    _uniform(int(seed), int(stream), ids, ids2, int(step), int(k), out)
    return out


def directions(seed: int, stream: int, ids, ids2, step: int, ndim: int = 3) -> np.ndarray:
    """(N, ndim) isotropic unit vectors keyed like ``uniform_pairs`` (draws k = 0, 1)."""
    u1 = uniform_pairs(seed, stream, ids, ids2, step, 0)
    phi = 2.0 * np.pi * uniform_pairs(seed, stream, ids, ids2, step, 1)
    if ndim == 2:
        return np.stack([np.cos(phi), np.sin(phi)], axis=1)
    z = 2.0 * u1 - 1.0
    s = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
