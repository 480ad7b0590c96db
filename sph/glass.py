"""Glass-like uniform particle sets in a periodic box, for tests and initial conditions.

A glass has no preferred directions (unlike a lattice) and none of the shot noise of a
Poisson set, so an SPH density on it is close to the true uniform density. We make one by
moving a Poisson set down the gradient of E = sum_ij W(r_ij, h) at a fixed h (the density
variance): each step displaces particle i along

    F_i = sum_j -dW/dr(r_ij, h) (x_i - x_j) / r_ij,

which pushes particles out of overdense regions, like the SPH pressure force at constant
pressure. Steps are scaled so that the rms displacement is a fraction ``step`` of the mean
spacing, decreasing geometrically to ``step/20`` over the run.
Units: positions in units of the box.
"""
from __future__ import annotations

import numpy as np

from . import neighbours as _nb
from .kernel import dW_dr
from .smoothing import volume_constant


def make_glass(n: int, ndim: int = 3, box=1.0, iterations: int = 200, n_neighbours: int = 40,
               step: float = 0.1, seed: int = 0) -> np.ndarray:
    """Return (n, ndim) glass-like positions in the periodic box [0, L)^ndim."""
    rng = np.random.default_rng(seed)
    L = np.broadcast_to(np.asarray(box, dtype=np.float64), (ndim,)).copy()
    x = rng.random((n, ndim)) * L
    volume = float(np.prod(L))
    spacing = (volume / n) ** (1.0 / ndim)
    # uniform h whose support holds n_neighbours particles
    h = 0.5 * (n_neighbours * volume / (n * volume_constant(ndim))) ** (1.0 / ndim)
    if 2 * h > 0.5 * L.min():
        raise ValueError(f"n = {n} is too few particles for n_neighbours = {n_neighbours}")
    decay = (1.0 / 20.0) ** (1.0 / max(iterations - 1, 1))
    for it in range(iterations):
        p = _nb.pairs(x, h, box=L)
        g = -dW_dr(p.r, h, ndim)[:, None] * p.dx / p.r[:, None]
        F = np.empty_like(x)
        for a in range(ndim):
            F[:, a] = (np.bincount(p.i, weights=g[:, a], minlength=n)
                       - np.bincount(p.j, weights=g[:, a], minlength=n))
        rms = np.sqrt((F ** 2).sum(axis=1).mean())
        if rms == 0:
            break
        x = np.mod(x + (step * decay ** it * spacing / rms) * F, L)
        x[x >= L] = 0.0  # np.mod can round up to L
    return x
