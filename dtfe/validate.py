"""Input checks for particle sets, shared by the ``dtfe`` and ``sph`` estimators.

Every check raises ``ValueError`` with a message that names the offending particle indices
(the first few and the count) and says how to fix the input. Nothing here modifies its
arguments: arrays are copied to contiguous float64 when they are not already.

Two checks look at the set as a whole and are shared so that DTFE and SPH say the same thing:
:func:`check_distinct` finds exactly coincident positions by sorting the coordinate rows
(O(N log N), never inferred from a tessellation's output), and :func:`check_full_dimensional`
refuses sets that span fewer than D dimensions (all points on a plane in 3D, on a line in
2D), from the singular values of the separations (O(N D^2)).
"""
from __future__ import annotations

import numpy as np

from . import extent

_SHOW = 8  # how many offending indices a message lists

#: A set counts as flat (spanning fewer than D dimensions) when the smallest singular value of
#: its separations is at most FLAT_RTOL times the largest, i.e. when its thickness across the
#: thinnest direction is below ~1e-10 of its extent. Measured on 5000 uniform points in a
#: randomly tilted slab (Qhull after centring), the summed simplex volumes and the convex
#: hull's volume (both computed in double precision) differ by 4e-7 at a thickness ratio of
#: 8e-11, by 1e-4 at 5e-12 and by 7e-3 at 9e-13, and Qhull fails outright below ~1e-13; a
#: plane rounded to double precision at an offset of 1e6 extents is flat to ~1e-10 at best.
#: So below 1e-10 the set is a plane (line) to the precision that the tessellation can use,
#: and the dimension it lacks carries no information.
FLAT_RTOL = 1e-10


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
    if np.isfinite(x.sum()):      # fast path: a NaN or inf makes the sum non-finite
        return x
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


def as_indices(selection, n: int, name: str = "indices") -> np.ndarray:
    """Particle indices (int64, in the given order) from an index array or an (n,) boolean
    mask, e.g. the active set of a block time step. Raises ValueError naming ``name``."""
    a = np.asarray(selection)
    if a.dtype == np.bool_:
        if a.shape != (n,):
            raise ValueError(f"a boolean {name} mask must have shape ({n},); got {a.shape}")
        return np.flatnonzero(a).astype(np.int64)
    if a.ndim != 1 or (a.size and not np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"{name} must be a 1-d array of particle indices or an ({n},) boolean "
                         f"mask; got dtype {a.dtype}, shape {a.shape}")
    a = a.astype(np.int64)
    bad = (a < 0) | (a >= n)
    if bad.any():
        raise ValueError(f"{name} {indices_text(a[bad])} are not particle indices in [0, {n}); "
                         "pass indices of the particles given")
    return np.ascontiguousarray(a)


def raise_duplicates(pairs) -> None:
    """Raise ValueError for duplicate positions, given (i, j) pairs of coincident particles."""
    pairs = np.asarray(pairs).reshape(-1, 2)
    idx = np.unique(pairs)
    shown = "; ".join(f"{int(a)} = {int(b)}" for a, b in pairs[:_SHOW])
    more = f" ... ({len(pairs)} pairs in all)" if len(pairs) > _SHOW else ""
    raise ValueError(f"particles {indices_text(idx)} have duplicate positions ({shown}{more});"
                     " merge duplicates (adding their masses) or displace them slightly")


def find_duplicates(x: np.ndarray) -> np.ndarray:
    """Pairs (i, j), i < j, of particles with identical coordinates, (K, 2) int64, sorted.

    Exact comparison (``==`` per coordinate, so -0.0 equals 0.0) after a lexicographic sort of
    the rows that share a first coordinate with another row, O(N log N). In a group of k
    coincident particles the smallest index i is paired with each of the k - 1 others.
    """
    # fast path: coincident rows share their first coordinate, and in general position no
    # two particles do (one float sort, ~4x cheaper than the full lexicographic sort)
    first = np.sort(x[:, 0])
    tie = first[1:] == first[:-1]
    if not tie.any():
        return np.empty((0, 2), dtype=np.int64)
    cand = np.flatnonzero(np.isin(x[:, 0], first[1:][tie]))
    order = cand[np.lexsort(x[cand].T[::-1])]
    y = x[order]
    same = (y[1:] == y[:-1]).all(axis=1)
    if not same.any():
        return np.empty((0, 2), dtype=np.int64)
    run = np.concatenate(([0], np.cumsum(~same)))        # run id along the sorted order
    start = np.flatnonzero(np.concatenate(([True], ~same)))
    # lexsort is stable: the first row of a run is the run's smallest particle index
    member = np.flatnonzero(np.concatenate(([False], same)))
    pairs = np.stack([order[start[run[member]]], order[member]], axis=1).astype(np.int64)
    return pairs[np.lexsort(pairs.T[::-1])]


def check_distinct(x: np.ndarray) -> None:
    """Raise ValueError (via :func:`raise_duplicates`) if two particles share a position."""
    pairs = find_duplicates(x)
    if len(pairs):
        raise_duplicates(pairs)


def check_full_dimensional(x: np.ndarray, box=None) -> None:
    """Raise ValueError if the positions span fewer than D dimensions.

    With d_j = x_j - x_0 (for a periodic box the minimum-image separation, each component
    wrapped into [-L/2, L/2]) and s_1 >= ... >= s_D the singular values of the (N, D) matrix
    of the d_j, the set spans r = #{k : s_k > FLAT_RTOL s_1} dimensions; r < D is refused.
    Open sets: this is the affine rank of the points. Periodic boxes: a set flat along a
    coordinate plane (all z equal: the images are parallel sheets one box apart, between
    which every Delaunay cell stretches across the whole box) or on a diagonal plane such as
    x = y, and sets on a line, have minimum-image separations in a subspace and are refused.
    A plane that winds around the torus more often (normal (1, 2, 0) or steeper, in box units)
    has images on parallel sheets L / |n| apart, like the planes of a lattice: such a layered
    set has a well-defined (if anisotropic) tessellation and is not refused here.
    """
    n, D = x.shape
    # fast path: the Gram matrix of the separations has the squared singular values as
    # eigenvalues, to round-off eps * s_1^2; a smallest one above 1e-6 s_1^2 is full rank
    # beyond doubt (the SVD below decides the rest, to FLAT_RTOL)
    L = np.zeros(D) if box is None else np.broadcast_to(np.asarray(box, float), (D,))
    ev = np.linalg.eigvalsh(extent.separation_gram(x, np.ascontiguousarray(L)))
    if ev[-1] > 0 and ev[0] > 1e-6 * ev[-1]:
        return
    d = x - x[0]
    if box is not None:
        d -= box * np.rint(d / box)
    s = np.linalg.svd(d, compute_uv=False)
    if s[0] == 0.0:
        return      # all particles coincide: check_distinct reports them
    rank = int((s > FLAT_RTOL * s[0]).sum())
    if rank == D:
        return
    where = "on one line" if rank == 1 else "in one plane"
    if box is not None:
        where += " (of the periodic box, by minimum-image separations)"
    fix = ("pass a 2D set (e.g. positions[:, :2] for a set at constant z) or " if rank == 2
           else "a set on a line is not supported (2D and 3D only): ")
    raise ValueError(f"positions span only {rank} of {D} dimensions: all particles lie {where}, "
                     f"the smallest singular value of their separations being {s[-1] / s[0]:.1e}"
                     f" of the largest (flat below {FLAT_RTOL:.0e}); DTFE and SPH need particles "
                     f"that fill all {D} dimensions: {fix}give the set an extent in every "
                     "dimension")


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
