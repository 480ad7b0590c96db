"""Input checks for particle sets, shared by the ``dtfe`` and ``sph`` estimators.

Every check raises ``ValueError`` with a message that names the offending particle indices
(the first few and the count) and says how to fix the input. Nothing here modifies its
arguments: arrays are copied to contiguous float64 when they are not already.

Duplicate positions are detected by each estimator from its own data structure (Qhull's
"coplanar" points for DTFE, zero-distance neighbour pairs for SPH) so that the check costs
nothing extra; both report through :func:`raise_duplicates`.
"""
from __future__ import annotations

import numpy as np

_SHOW = 8  # how many offending indices a message lists


def indices_text(idx) -> str:
    idx = np.asarray(idx).ravel()
    head = ", ".join(str(int(i)) for i in idx[:_SHOW])
    more = f", ... ({idx.size} in all)" if idx.size > _SHOW else ""
    return f"[{head}{more}]"


def as_positions(positions, ndims=(2, 3)) -> np.ndarray:
    """Return positions as a C-contiguous (N, D) float64 array, D in ``ndims``.

    Raises ValueError for a wrong shape, fewer than D + 1 points, or NaN/inf coordinates.
    """
    x = np.ascontiguousarray(positions, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] not in ndims:
        raise ValueError(f"positions must have shape (N, D) with D in {ndims}; got {x.shape}")
    n, d = x.shape
    if n < d + 1:
        raise ValueError(f"need at least D + 1 = {d + 1} particles in {d}D; got {n}")
    bad = ~np.isfinite(x).all(axis=1)
    if bad.any():
        raise ValueError(f"positions of particles {indices_text(np.flatnonzero(bad))} are "
                         "NaN or infinite; remove those particles or fix their coordinates")
    return x


def as_masses(masses, n: int) -> np.ndarray:
    """Return masses as a float64 array of length ``n``; a scalar is broadcast.

    Raises ValueError for a wrong length, NaN/inf, or non-positive masses.
    """
    m = np.asarray(masses, dtype=np.float64)
    if m.ndim == 0:
        m = np.full(n, float(m))
    if m.shape != (n,):
        raise ValueError(f"masses must be a scalar or have shape ({n},); got {m.shape}")
    bad = ~np.isfinite(m)
    if bad.any():
        raise ValueError(f"masses of particles {indices_text(np.flatnonzero(bad))} are NaN "
                         "or infinite; give every particle a finite positive mass")
    bad = m <= 0.0
    if bad.any():
        raise ValueError(f"masses of particles {indices_text(np.flatnonzero(bad))} are not "
                         "positive; remove massless particles or give them a positive mass")
    return np.ascontiguousarray(m)


def as_box(box, ndim: int):
    """Return the periodic box side lengths as a float64 (D,) array, or None if open.

    A scalar means a cube. Raises ValueError for non-positive or non-finite sides.
    """
    if box is None:
        return None
    b = np.asarray(box, dtype=np.float64)
    if b.ndim == 0:
        b = np.full(ndim, float(b))
    if b.shape != (ndim,):
        raise ValueError(f"box must be a scalar or have {ndim} side lengths; got {b.shape}")
    if not (np.isfinite(b).all() and (b > 0).all()):
        raise ValueError(f"box side lengths must be finite and positive; got {b}")
    return b


def check_inside_box(x: np.ndarray, box: np.ndarray) -> None:
    """Raise ValueError if any particle lies outside the periodic box [0, L)^D."""
    bad = ((x < 0.0) | (x >= box)).any(axis=1)
    if bad.any():
        raise ValueError(f"particles {indices_text(np.flatnonzero(bad))} lie outside the "
                         f"periodic box [0, L) with L = {box.tolist()}; wrap them first, e.g. "
                         "positions = np.mod(positions, box)")


def raise_duplicates(pairs) -> None:
    """Raise ValueError for duplicate positions, given (i, j) pairs of coincident particles."""
    pairs = np.asarray(pairs).reshape(-1, 2)
    idx = np.unique(pairs)
    shown = "; ".join(f"{int(a)} = {int(b)}" for a, b in pairs[:_SHOW])
    more = f" ... ({len(pairs)} pairs in all)" if len(pairs) > _SHOW else ""
    raise ValueError(f"particles {indices_text(idx)} have duplicate positions ({shown}{more});"
                     " merge duplicates (adding their masses) or displace them slightly")


def particle_set(positions, masses=None, box=None, ndims=(2, 3)):
    """Validate a particle set; returns (positions, masses or None, box or None)."""
    x = as_positions(positions, ndims)
    b = as_box(box, x.shape[1])
    if b is not None:
        check_inside_box(x, b)
    m = None if masses is None else as_masses(masses, len(x))
    return x, m, b


def plane_points(lo, hi, axis, at, resolution):
    """Pixel centres of a zero-thickness slice x_axis = at of the box [lo, hi] (3D), shape
    (resolution[0] * resolution[1], 3), ordered (i, j) over the two other axes in increasing
    order; shared by the DTFE and SPH slice helpers so their images line up pixel for pixel."""
    o = [a for a in range(3) if a != axis]
    u = lo[o[0]] + (np.arange(resolution[0]) + 0.5) * (hi[o[0]] - lo[o[0]]) / resolution[0]
    v = lo[o[1]] + (np.arange(resolution[1]) + 0.5) * (hi[o[1]] - lo[o[1]]) / resolution[1]
    U, V = np.meshgrid(u, v, indexing="ij")
    X = np.empty((U.size, 3))
    X[:, o[0]], X[:, o[1]], X[:, axis] = U.ravel(), V.ravel(), at
    return X
