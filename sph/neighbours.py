"""Neighbour lists and neighbour pairs for kernel sums, open or periodic (minimum image).

Two kinds of neighbourhood, both for a kernel of support H_i = 2 h_i (sph.kernel):

- gather lists (``neighbours``): for each particle i the particles j != i with r_ij < 2 h_i,
  as CSR arrays (``offsets``, ``indices``) with the separations x_i - x_j and distances; the
  density sum of seed eq. 2.3 runs over these (plus the particle itself);
- pairs (``pairs``): every unordered pair i < j with r_ij < 2 max(h_i, h_j), i.e. every pair
  in which either kernel reaches the other particle, as needed by the symmetric equation of
  motion (seed eq. 2.7) and the symmetrised density (eq. 7.2).

The search runs on sph.tree (Morton-ordered binary tree, numba). It was chosen over scipy's
cKDTree k-nearest query by measurement: see experiments/bench_sph.py.

Periodic boxes: positions in [0, L)^D, separations by the minimum image, which is exact only
while 2 h_i <= L/2 (shortest side); larger supports raise ValueError.
Units: positions and h in one length unit; dx and r in the same.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from dtfe import validate

from . import parallel
from . import tree as _tree
from .kernel import SUPPORT


@dataclass
class Neighbours:
    """Gather lists in CSR form: the neighbours of particle i are
    ``indices[offsets[i]:offsets[i+1]]`` (the particle itself excluded), with separations
    ``dx`` = x_i - x_j (minimum image, shape (P, D)) and distances ``r`` = |dx|."""
    offsets: np.ndarray
    indices: np.ndarray
    dx: np.ndarray
    r: np.ndarray

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    def owners(self) -> np.ndarray:
        """The particle i of every entry (the row index expanded to the entries)."""
        return np.repeat(np.arange(self.offsets.size - 1), self.counts)


@dataclass
class Pairs:
    """Unordered neighbour pairs (i < j) with dx = x_i - x_j (minimum image) and r = |dx|."""
    i: np.ndarray
    j: np.ndarray
    dx: np.ndarray
    r: np.ndarray

    @property
    def n(self) -> int:
        return self.i.size


# ---------------------------------------------------------------------------- numba passes
# A count pass and a fill pass, each walking the tree once per leaf (sph.tree.collect_group)
# and testing the leaf's members against the collected candidates. mode 0: gather lists
# (r < H_i, j != i); mode 1: pairs (r < max(H_i, H_j), j after i in the caller's order).

@njit(cache=True)
def buffers(cap, ndim):
    """Candidate buffers: rows, positions (ndim, cap), squared distances."""
    return np.empty(cap, dtype=np.int64), np.empty((ndim, cap)), np.empty(cap)


@njit(cache=True)
def group(tree, leaf, radius, support, node_support, use_support, stack, rows, cpos, d2):
    """collect_group with buffers enlarged as needed; returns (count, rows, cpos, d2)."""
    cnt = _tree.collect_group(tree, leaf, radius, support, node_support, use_support, stack,
                              rows, cpos)
    if cnt > rows.size:
        rows, cpos, d2 = buffers(2 * cnt, tree.pos.shape[1])
        cnt = _tree.collect_group(tree, leaf, radius, support, node_support, use_support,
                                  stack, rows, cpos)
    return cnt, rows, cpos, d2


@njit(cache=True)
def near(tree, leaf, xq, radius, support, node_support, use_support, needs_wrap, stack, rows,
         cpos, d2):
    """collect_near (one member's walk, with its squared distances d2) with buffers enlarged
    as needed, as :func:`group`."""
    cnt = _tree.collect_near(tree, leaf, xq, radius, support, node_support, use_support,
                             needs_wrap, stack, rows, cpos, d2)
    if cnt > rows.size:
        rows, cpos, d2 = buffers(2 * cnt, tree.pos.shape[1])
        cnt = _tree.collect_near(tree, leaf, xq, radius, support, node_support, use_support,
                                 needs_wrap, stack, rows, cpos, d2)
    return cnt, rows, cpos, d2


@njit(cache=True)
def leaf_max(tree, leaf, values):
    perm = tree.perm
    v = 0.0
    for t in range(tree.start[leaf], tree.end[leaf]):
        v = max(v, values[perm[t]])
    return v


@njit(cache=True)
def _hit(orig, mode, r, j, d2, Hr, Hj):
    # mode 0: j != i within H_i; mode 1: j after i (caller's order) within max(H_i, H_j)
    if mode == 0:
        return j != r and d2 < Hr * Hr
    lim = max(Hr, Hj)
    return d2 < lim * lim and orig[j] > orig[r]


@njit(nogil=True, cache=True)
def _lists_pass(l0, l1, tree, H, node_H, mode, fill, counts, row_offset, out_i, out_j, out_dx,
                out_r):
    """Leaves l0..l1: count the hits of every member (fill=False) or write them (fill=True)."""
    pos, perm, start, end, leaves, orig = (tree.pos, tree.perm, tree.start, tree.end,
                                           tree.leaves, tree.row_orig)
    box, hbox = tree.box, tree.hbox
    ndim = pos.shape[1]
    reach = node_H[0] if mode == 1 else 0.0
    stack = np.empty(_tree._STACK, dtype=np.int64)
    rows, cpos, d2 = buffers(256, ndim)
    write_i = out_i.size > 0
    for li in range(l0, l1):
        leaf = leaves[li]
        R = leaf_max(tree, leaf, H)
        cnt, rows, cpos, d2 = group(tree, leaf, R, H, node_H, mode == 1, stack, rows, cpos, d2)
        wr = _tree.group_needs_wrap(tree, leaf, max(R, reach))
        for t in range(start[leaf], end[leaf]):
            r = perm[t]
            xi = pos[r]
            _tree.member_distance2(tree, xi, cpos, cnt, wr, d2)
            Hr = H[r]
            if not fill:
                c = 0
                for k in range(cnt):
                    if _hit(orig, mode, r, rows[k], d2[k], Hr, H[rows[k]]):
                        c += 1
                counts[r] = c
                continue
            p = row_offset[r]
            oi = orig[r]
            for k in range(cnt):
                j = rows[k]
                if not _hit(orig, mode, r, j, d2[k], Hr, H[j]):
                    continue
                if write_i:
                    out_i[p] = oi
                out_j[p] = orig[j]
                for a in range(ndim):
                    dd = xi[a] - cpos[a, k]
                    if wr:
                        dd = _tree.wrap(dd, box[a], hbox[a])
                    out_dx[p, a] = dd
                out_r[p] = np.sqrt(d2[k])
                p += 1


@njit(nogil=True, cache=True)
def _row_counts(row, ne, count):
    """Add the entries of each storage row in one emitted chunk (rows are disjoint)."""
    for k in range(ne):
        count[row[k]] += 1


@njit(nogil=True, cache=True)
def _csr_fill(row, j, dx, r, ne, orig, offsets, idx, dx2, r2):
    """Copy one emitted chunk (grouped by storage row) into the CSR rows (caller's order)."""
    p = 0
    for k in range(ne):
        if k == 0 or row[k] != row[k - 1]:
            p = offsets[orig[row[k]]]
        idx[p] = orig[j[k]]
        for a in range(dx.shape[1]):
            dx2[p, a] = dx[k, a]
        r2[p] = r[k]
        p += 1


@njit(nogil=True, cache=True)
def _in_row(offsets, indices, b, a):
    for k in range(offsets[b], offsets[b + 1]):
        if indices[k] == a:
            return True
    return False


@njit(nogil=True, cache=True)
def _pairs_pass(a0, a1, offsets, indices, dx, r, H, fill, pstart, I, J, DX, R):
    """Rows a0..a1: each entry a -> b makes the pair {a, b} unless b < a and b's own list
    holds a (then b's row makes it). Counts into pstart (fill=False) or writes (fill=True)
    the pair as (min, max) with dx = x_min - x_max. Whether b's list holds a is r < H_b,
    except within round-off of H_b, where b's list is searched."""
    for a in range(a0, a1):
        m = pstart[a] if fill else 0
        for k in range(offsets[a], offsets[a + 1]):
            b = indices[k]
            if b < a:
                if abs(r[k] - H[b]) > 1e-12 * H[b]:
                    if r[k] < H[b]:
                        continue
                elif _in_row(offsets, indices, b, a):
                    continue
            if fill:
                if a < b:
                    I[m], J[m] = a, b
                    for c in range(dx.shape[1]):
                        DX[m, c] = dx[k, c]
                else:
                    I[m], J[m] = b, a
                    for c in range(dx.shape[1]):
                        DX[m, c] = -dx[k, c]
                R[m] = r[k]
            m += 1
        if not fill:
            pstart[a] = m


def from_solve(tree, chunks, n_threads=None):
    """Neighbours (CSR, caller's order) from the per-chunk gather lists of the h solve."""
    n = tree.pos.shape[0]
    count = np.zeros(n, dtype=np.int64)
    parallel.each(_row_counts, [(c[0], c[4], count) for c in chunks], n_threads)
    per_particle = np.empty(n, dtype=np.int64)
    per_particle[tree.row_orig] = count
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(per_particle, out=offsets[1:])
    P = int(offsets[-1])
    D = tree.pos.shape[1]
    idx, dx2, r2 = np.empty(P, dtype=np.int64), np.empty((P, D)), np.empty(P)
    parallel.each(_csr_fill, [c + (tree.row_orig, offsets, idx, dx2, r2) for c in chunks],
                  n_threads)
    return Neighbours(offsets, idx, dx2, r2)


def pairs_from_gather(nb: Neighbours, H, n_threads=None, scatter=None) -> Pairs:
    """Every unordered pair that appears in either gather list, once, as (i < j) with
    dx = x_i - x_j: exactly the pairs with r_ij < 2 max(h_i, h_j), as :func:`pairs` finds
    them with a tree walk, here without one (grouped by the row that supplies them).
    H: the supports 2 h the lists were cut with (caller's order); 0 for a particle whose
    row was not gathered (an inactive one, sph.estimate(active=...)), so that its pairs are
    kept from the other member's row.

    ``scatter``: None or (tree, per-chunk scatter entries of the active-subset h solve,
    sph.smoothing.solve with H_scatter): an active i and an inactive j with
    2 h_i <= r_ij < 2 h_j, each found once (only i's walk can find it), appended after the
    gather pairs."""
    n = nb.offsets.size - 1
    H = np.ascontiguousarray(H, dtype=np.float64)
    cnt = np.zeros(n, dtype=np.int64)
    none_i, none_f = np.empty(0, dtype=np.int64), np.empty(0)
    parallel.run(_pairs_pass, n, nb.offsets, nb.indices, nb.dx, nb.r, H, False, cnt, none_i,
                 none_i, np.empty((0, nb.dx.shape[1])), none_f, n_threads=n_threads)
    pstart = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(cnt, out=pstart[1:])
    P = int(pstart[-1])
    chunks = [] if scatter is None else scatter[1]
    P_all = P + sum(int(c[4]) for c in chunks)
    I, J, DX, R = (np.empty(P_all, dtype=np.int64), np.empty(P_all, dtype=np.int64),
                   np.empty((P_all, nb.dx.shape[1])), np.empty(P_all))
    parallel.run(_pairs_pass, n, nb.offsets, nb.indices, nb.dx, nb.r, H, True, pstart, I, J, DX,
                 R, n_threads=n_threads)
    for c in chunks:
        _orient(*c, scatter[0].row_orig, P, I, J, DX, R)
        P += int(c[4])
    return Pairs(I, J, DX, R)


@njit(nogil=True, cache=True)
def _orient(row, jrow, dx, r, ne, orig, p, I, J, DX, R):
    """Scatter entries (storage rows a -> b, dx = x_a - x_b) as pairs (min, max) in the
    caller's order with dx = x_min - x_max, written from slot p on."""
    for k in range(ne):
        a, b = orig[row[k]], orig[jrow[k]]
        if a < b:
            I[p], J[p] = a, b
            for c in range(dx.shape[1]):
                DX[p, c] = dx[k, c]
        else:
            I[p], J[p] = b, a
            for c in range(dx.shape[1]):
                DX[p, c] = -dx[k, c]
        R[p] = r[k]
        p += 1


@njit(cache=True)
def _separations(x, i, j, box, hbox):
    p, ndim = i.size, x.shape[1]
    dx = np.empty((p, ndim))
    r = np.empty(p)
    for k in range(p):
        s = 0.0
        for a in range(ndim):
            d = _tree.wrap(x[i[k], a] - x[j[k], a], box[a], hbox[a])
            dx[k, a] = d
            s += d * d
        r[k] = np.sqrt(s)
    return dx, r


# ---------------------------------------------------------------------------- helpers
def support_radii(h, n: int) -> np.ndarray:
    """Kernel supports H = 2 h as a float64 (n,) array; h may be a scalar."""
    h = np.asarray(h, dtype=np.float64)
    if h.ndim == 0:
        h = np.full(n, float(h))
    if h.shape != (n,):
        raise ValueError(f"h must be a scalar or have shape ({n},); got {h.shape}")
    bad = ~(np.isfinite(h) & (h > 0))
    if bad.any():
        which = validate.indices_text(np.flatnonzero(bad))
        raise ValueError(f"smoothing lengths of particles {which} are not finite and positive")
    return SUPPORT * h


def check_support(H, box) -> None:
    """Raise ValueError where a kernel support exceeds half the periodic box."""
    if box is None:
        return
    bad = H > 0.5 * box.min()
    if bad.any():
        which = validate.indices_text(np.flatnonzero(bad))
        raise ValueError(f"kernel supports 2h of particles {which} "
                         f"exceed half the shortest box side ({0.5 * box.min():g}); the minimum "
                         "image is then ambiguous: use more particles or smaller h")


def _rows_to_offsets(tree, counts_by_row):
    n = counts_by_row.size
    counts = np.empty(n, dtype=np.int64)
    counts[tree.row_orig] = counts_by_row
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets, offsets[:-1][tree.row_orig]


def _lists(tree, H_rows, mode, n_threads):
    node_H = _tree.node_max(tree, H_rows) if mode == 1 else H_rows
    n, ndim = tree.pos.shape
    nl = tree.leaves.size
    counts = np.zeros(n, dtype=np.int64)
    none_i, none_f = np.empty(0, dtype=np.int64), np.empty(0)
    parallel.run(_lists_pass, nl, tree, H_rows, node_H, mode, False, counts, none_i, none_i,
                 none_i, np.empty((0, ndim)), none_f, n_threads=n_threads)
    offsets, row_offset = _rows_to_offsets(tree, counts)
    p = int(offsets[-1])
    i = np.empty(p if mode == 1 else 0, dtype=np.int64)
    j, dx, r = np.empty(p, dtype=np.int64), np.empty((p, ndim)), np.empty(p)
    parallel.run(_lists_pass, nl, tree, H_rows, node_H, mode, True, counts, row_offset, i, j,
                 dx, r, n_threads=n_threads)
    return offsets, i, j, dx, r


def gather_lists(tree, H_rows, n_threads=None) -> Neighbours:
    """CSR gather lists (r_ij < H_i, j != i) for supports H given in storage-row order."""
    offsets, _, j, dx, r = _lists(tree, H_rows, 0, n_threads)
    return Neighbours(offsets, j, dx, r)


def pair_lists(tree, H_rows, n_threads=None) -> Pairs:
    """Pairs i < j with r_ij < max(H_i, H_j) for supports H in storage-row order."""
    _, i, j, dx, r = _lists(tree, H_rows, 1, n_threads)
    return Pairs(i, j, dx, r)


# ---------------------------------------------------------------------------- public API
def neighbours(positions, h, box=None, threads=None) -> Neighbours:
    """Gather lists: for each particle i, every j != i with |x_i - x_j| < 2 h_i.

    positions (N, D), h scalar or (N,), box None (open) or periodic side lengths.
    """
    x, _, b = validate.particle_set(positions, None, box)
    H = support_radii(h, len(x))
    check_support(H, b)
    t = _tree.build(x, b)
    return gather_lists(t, H[t.row_orig], threads)


def pairs(positions, h, box=None, threads=None) -> Pairs:
    """Every unordered pair i < j with |r_ij| < 2 max(h_i, h_j), with dx = x_i - x_j (minimum
    image) and r = |dx|, as flat arrays ordered by i."""
    x, _, b = validate.particle_set(positions, None, box)
    H = support_radii(h, len(x))
    check_support(H, b)
    t = _tree.build(x, b)
    return pair_lists(t, H[t.row_orig], threads)


def separations(positions, i, j, box=None):
    """dx = x_i - x_j (minimum image in a periodic box) and r = |dx| for index arrays i, j."""
    x = validate.as_positions(positions)
    b = validate.as_box(box, x.shape[1])
    bb = np.full(x.shape[1], np.inf) if b is None else b
    i = np.ascontiguousarray(i, dtype=np.int64)
    j = np.ascontiguousarray(j, dtype=np.int64)
    return _separations(x, i, j, bb, 0.5 * bb)
