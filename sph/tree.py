"""A binary tree over Morton-ordered particles, and the range queries the SPH sums need.

The particles are sorted along the Morton (Z-order) curve of the periodic box, or of the
bounding box of an open set; a node covers a contiguous range of that order and is split where
the next Morton bit changes, so every node is a cell of the implicit octree (halved along one
axis at a time) and carries the tight bounding box of its particles. A leaf holds at most
``leaf_size`` particles (more only for coincident positions, whose keys cannot be split).

Storage order. With ``sort=True`` (the default) the positions are copied in tree order, so a
leaf's particles are adjacent in memory; with ``sort=False`` they stay in input order and the
tree reaches them through ``perm`` (used only to measure what the sort buys). "Rows" below are
storage rows; ``row_orig`` maps a row to the caller's particle index.

Periodic boxes use the minimum image, so a query radius must not exceed half the shortest box
side (the caller checks). For an open set ``box`` is +inf, which switches the wrap off.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from dtfe import extent

Tree = namedtuple("Tree", ["pos", "perm", "row_orig", "start", "end", "child", "leaves",
                           "center", "half", "box", "hbox"])

_STACK = 256     # traversal stack; the tree is at most 64 levels deep
_PRUNE = 1e-12   # relative slack on node pruning, so round-off never drops a particle
_ROUND = 8 * 2.0 ** -53   # node half-widths padded by this times |x| (see _node_boxes)


@njit(cache=True)
def _spread3(v):
    v &= 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


@njit(cache=True)
def _spread2(v):
    v &= 0x7FFFFFFF
    v = (v | (v << 16)) & 0x0000FFFF0000FFFF
    v = (v | (v << 8)) & 0x00FF00FF00FF00FF
    v = (v | (v << 4)) & 0x0F0F0F0F0F0F0F0F
    v = (v | (v << 2)) & 0x3333333333333333
    v = (v | (v << 1)) & 0x5555555555555555
    return v


@njit(cache=True)
def morton_keys(x, lo, ext):
    """Morton keys (int64) of positions x scaled to [0, 1) by lo and ext."""
    n, ndim = x.shape
    bits = 21 if ndim == 3 else 31
    top = (1 << bits) - 1
    scale = float(1 << bits)
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = 0
        for a in range(ndim):
            c = int((x[i, a] - lo[a]) / ext[a] * scale)
            c = min(max(c, 0), top)
            k |= (_spread3(c) if ndim == 3 else _spread2(c)) << a
        keys[i] = k
    return keys


@njit(cache=True)
def _build_nodes(keys, leaf_size, topbit):
    n = keys.size
    cap = 2 * n + 1
    start = np.empty(cap, dtype=np.int64)
    end = np.empty(cap, dtype=np.int64)
    child = np.full(cap, -1, dtype=np.int64)
    bit = np.empty(cap, dtype=np.int64)
    start[0], end[0], bit[0] = 0, n, topbit
    nn = 1
    stack = np.empty(_STACK, dtype=np.int64)
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        s, e = start[node], end[node]
        if e - s <= leaf_size:
            continue
        # all keys of the node share the bits above b, so bit b is 0...0 1...1 along it
        b = bit[node]
        m = -1
        while b >= 0:
            lo, hi = s, e
            while lo < hi:
                mid = (lo + hi) // 2
                if (keys[mid] >> b) & 1:
                    hi = mid
                else:
                    lo = mid + 1
            if s < lo < e:
                m = lo
                break
            b -= 1
        if m < 0:
            continue  # identical keys: an oversized leaf
        c = nn
        nn += 2
        start[c], end[c], bit[c] = s, m, b - 1
        start[c + 1], end[c + 1], bit[c + 1] = m, e, b - 1
        child[node] = c
        stack[sp] = c
        stack[sp + 1] = c + 1
        sp += 2
    return start[:nn].copy(), end[:nn].copy(), child[:nn].copy()


@njit(cache=True)
def _node_boxes(pos, perm, start, end, child):
    nn = start.size
    ndim = pos.shape[1]
    lo = np.empty((nn, ndim))
    hi = np.empty((nn, ndim))
    for node in range(nn - 1, -1, -1):  # children are numbered after their parent
        c = child[node]
        if c < 0:
            for a in range(ndim):
                lo[node, a] = np.inf
                hi[node, a] = -np.inf
            for t in range(start[node], end[node]):
                r = perm[t]
                for a in range(ndim):
                    lo[node, a] = min(lo[node, a], pos[r, a])
                    hi[node, a] = max(hi[node, a], pos[r, a])
        else:
            for a in range(ndim):
                lo[node, a] = min(lo[c, a], lo[c + 1, a])
                hi[node, a] = max(hi[c, a], hi[c + 1, a])
    # The centre (lo + hi)/2 and half-width (hi - lo)/2 are rounded to the float grid at the
    # coordinates, |x| ~ max(|lo|, |hi|), and a query adds one more rounding there (xq - centre);
    # pad the half-width by _ROUND |x| so the box always contains its particles as seen by
    # the pruning test. Without it a node can be pruned from a query it touches when |x| is
    # large against the query radius (an open set 1e4-1e6 of its extent from the origin:
    # 0.3-0.5 % of partners one ulp inside a support were missed, and a zero-radius query
    # found 361 of 500 coincident pairs). The densities did not notice (W(2h) = 0).
    pad = _ROUND * np.maximum(np.abs(lo), np.abs(hi))
    return 0.5 * (lo + hi), 0.5 * (hi - lo) + pad


@njit(cache=True)
def node_max(tree, values):
    """Per-node maximum of a per-row quantity (e.g. the kernel support 2h)."""
    start, end, child, perm = tree.start, tree.end, tree.child, tree.perm
    nn = start.size
    out = np.empty(nn)
    for node in range(nn - 1, -1, -1):
        c = child[node]
        if c < 0:
            v = -np.inf
            for t in range(start[node], end[node]):
                v = max(v, values[perm[t]])
            out[node] = v
        else:
            out[node] = max(out[c], out[c + 1])
    return out


def build(x: np.ndarray, box, leaf_size: int = 12, sort: bool = True) -> Tree:
    """Tree over positions x (N, D), already validated; box None (open) or (D,) side lengths."""
    n, ndim = x.shape
    if box is None:
        lo, hi = extent.bounds(x)
        ext = hi - lo
        ext[ext <= 0] = 1.0
        ext *= 1.0 + 1e-12
        b = np.full(ndim, np.inf)
    else:
        lo = np.zeros(ndim)
        ext = np.asarray(box, dtype=np.float64)
        b = ext.copy()
    keys = morton_keys(x, lo, ext)
    order = np.argsort(keys, kind="stable")
    topbit = 62 if ndim == 3 else 61
    start, end, child = _build_nodes(keys[order], int(leaf_size), topbit)
    if sort:
        pos, perm, row_orig = np.ascontiguousarray(x[order]), np.arange(n), order
    else:
        pos, perm, row_orig = x, order, np.arange(n)
    center, half = _node_boxes(pos, perm, start, end, child)
    leaves = np.flatnonzero(child < 0)
    leaves = leaves[np.argsort(start[leaves])]
    return Tree(pos, perm, row_orig, start, end, child, leaves, center, half, b, 0.5 * b)


def refit(tree: Tree, x: np.ndarray) -> Tree:
    """The tree's topology (its build's Morton order, nodes and leaves) at new positions x of
    the same particles, with every node's box made tight around its members' new positions.

    Queries stay exact at any positions, since a node's box bounds its members wherever they
    have moved (a member that crossed a periodic face widens its node's box to the whole
    side, which only disables pruning there); they get slower as the particles drift from
    the order of the build, which is the caller's cue to build anew. Sums come in the tree's
    order, so results equal those of a new tree to round-off, not bit for bit. O(N + nodes):
    a gather and one pass over the nodes, no sort (about a tenth of a build)."""
    if x.shape != tree.pos.shape:
        raise ValueError(f"refit needs positions of the tree's {tree.pos.shape[0]} particles in "
                         f"{tree.pos.shape[1]} dimensions; got {x.shape} (build a new tree when "
                         "particles are added or removed)")
    pos = np.ascontiguousarray(x[tree.row_orig])
    center, half = _node_boxes(pos, tree.perm, tree.start, tree.end, tree.child)
    return tree._replace(pos=pos, center=center, half=half)


@njit(cache=True, inline="always")
def wrap(dx, box, hbox):
    """Minimum-image component (|dx| < box on input); a no-op for an open set (box = inf)."""
    if dx > hbox:
        return dx - box
    if dx < -hbox:
        return dx + box
    return dx


@njit(cache=True, inline="always")
def _point_misses(xq, node, radius, node_support, use_support, center, half, box, hbox, ndim):
    """True if no particle of ``node`` can lie within the search radius of the point xq
    (or, with use_support, within the node's largest support), with a relative slack
    _PRUNE so that round-off never drops a particle."""
    rn = radius
    if use_support and node_support[node] > rn:
        rn = node_support[node]
    rn *= 1.0 + _PRUNE
    s = 0.0
    for a in range(ndim):
        d = abs(wrap(xq[a] - center[node, a], box[a], hbox[a])) - half[node, a]
        if d > 0.0:
            s += d * d
    return s >= rn * rn


@njit(cache=True)
def collect(tree, xq, radius, support, node_support, use_support, stack, out_row, out_d2):
    """Rows j with |xq - x_j| < radius, or (use_support) < max(radius, support[j]).

    Writes up to out_row.size hits (row, squared distance) and returns the number of hits; if
    that exceeds the buffer the caller enlarges it and asks again. ``node_support`` is
    node_max(tree, support) (unused unless use_support).
    """
    # the tree's arrays are taken out of the tuple once: attribute access inside the loops
    # costs a reference-count update each time
    pos, perm, start, end, child = tree.pos, tree.perm, tree.start, tree.end, tree.child
    center, half, box, hbox = tree.center, tree.half, tree.box, tree.hbox
    ndim = pos.shape[1]
    r2 = radius * radius
    cap = out_row.size
    cnt = 0
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if _point_misses(xq, node, radius, node_support, use_support, center, half, box,
                         hbox, ndim):
            continue
        c = child[node]
        if c >= 0:
            stack[sp] = c
            stack[sp + 1] = c + 1
            sp += 2
            continue
        for t in range(start[node], end[node]):
            row = perm[t]
            d2 = 0.0
            for a in range(ndim):
                d = wrap(xq[a] - pos[row, a], box[a], hbox[a])
                d2 += d * d
            lim = r2
            if use_support:
                sj = support[row]
                if sj * sj > lim:
                    lim = sj * sj
            if d2 < lim:
                if cnt < cap:
                    out_row[cnt] = row
                    out_d2[cnt] = d2
                cnt += 1
    return cnt


# ---------------------------------------------------------------------------- leaf groups
# The queries of the particles of one leaf share one tree walk: every particle that can lie
# within the radius of any member is collected once, with its periodic image nearest to the
# leaf, into structure-of-arrays buffers; each member then measures distances to that list in
# a branch-free loop. This was measured to be faster than a walk per particle (bench_sph.py).

@njit(cache=True)
def collect_group(tree, leaf, radius, support, node_support, use_support, stack, out_row,
                  out_pos):
    """Rows j whose distance to the bounding box of ``leaf`` is below ``radius`` (or, with
    use_support, below max(radius, support[j])); out_pos[:, k] is the image of x_j nearest to
    the leaf. Returns the number of hits (more than the buffer: enlarge and ask again)."""
    pos, perm, start, end, child = tree.pos, tree.perm, tree.start, tree.end, tree.child
    center, half, box, hbox = tree.center, tree.half, tree.box, tree.hbox
    ndim = pos.shape[1]
    cap = out_row.size
    cnt = 0
    lc = np.empty(3)
    lw = np.empty(3)
    sh = np.zeros(3)
    for a in range(ndim):
        lc[a] = center[leaf, a]
        lw[a] = half[leaf, a]
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        rn = radius
        if use_support and node_support[node] > rn:
            rn = node_support[node]
        rn *= 1.0 + _PRUNE
        s = 0.0
        for a in range(ndim):
            d = abs(wrap(center[node, a] - lc[a], box[a], hbox[a])) - half[node, a] - lw[a]
            if d > 0.0:
                s += d * d
        if s >= rn * rn:
            continue
        c = child[node]
        if c >= 0:
            stack[sp] = c
            stack[sp + 1] = c + 1
            sp += 2
            continue
        for t in range(start[node], end[node]):
            row = perm[t]
            s = 0.0
            for a in range(ndim):
                d = pos[row, a] - lc[a]
                sh[a] = 0.0
                if d > hbox[a]:
                    sh[a] = -box[a]
                elif d < -hbox[a]:
                    sh[a] = box[a]
                d = abs(d + sh[a]) - lw[a]
                if d > 0.0:
                    s += d * d
            lim = radius
            if use_support and support[row] > lim:
                lim = support[row]
            lim *= 1.0 + _PRUNE
            if s < lim * lim:
                if cnt < cap:
                    out_row[cnt] = row
                    for a in range(ndim):
                        out_pos[a, cnt] = pos[row, a] + sh[a]
                cnt += 1
    return cnt


@njit(cache=True)
def group_needs_wrap(tree, leaf, radius):
    """True if member-candidate separations within ``radius`` of the leaf can exceed half the
    box, so that the nearest image to the leaf is not always the minimum image."""
    for a in range(tree.pos.shape[1]):
        if 2.0 * tree.half[leaf, a] + radius > tree.hbox[a]:
            return True
    return False


@njit(cache=True)
def member_distance2(tree, xi, cpos, cnt, needs_wrap, out):
    """Squared distances from xi to the collected candidates cpos[:, :cnt]."""
    if needs_wrap:
        box, hbox = tree.box, tree.hbox
        for k in range(cnt):
            s = 0.0
            for a in range(xi.size):
                d = wrap(xi[a] - cpos[a, k], box[a], hbox[a])
                s += d * d
            out[k] = s
    elif xi.size == 3:
        x0, x1, x2 = xi[0], xi[1], xi[2]
        c0, c1, c2 = cpos[0], cpos[1], cpos[2]
        for k in range(cnt):
            d0 = x0 - c0[k]
            d1 = x1 - c1[k]
            d2 = x2 - c2[k]
            out[k] = d0 * d0 + d1 * d1 + d2 * d2
    else:
        x0, x1 = xi[0], xi[1]
        c0, c1 = cpos[0], cpos[1]
        for k in range(cnt):
            d0 = x0 - c0[k]
            d1 = x1 - c1[k]
            out[k] = d0 * d0 + d1 * d1


@njit(cache=True)
def collect_near(tree, leaf, xq, radius, support, node_support, use_support, needs_wrap, stack,
                 out_row, out_pos, out_d2):
    """As collect_group followed by member_distance2, for the one member at xq of ``leaf``:
    rows j with |xq - x_j| below ``radius`` (or, with use_support, below max(radius,
    support[j])), pruned by the distance to xq instead of the leaf's box, so that ~4 times
    fewer candidates are kept than the group would collect.

    out_pos[:, k] is the image of x_j nearest to the leaf (as collect_group stores it) and
    out_d2[k] the squared distance from xq to it as member_distance2 computes it with
    ``needs_wrap`` (which must hold for the leaf within the largest radius asked for, see
    group_needs_wrap): the hits within ``radius`` come in the same order with bit-identical
    squared distances as from the group. The image shift is decided per tree leaf where the
    leaf's box lies clearly on one side of the half-box line, else per particle."""
    pos, perm, start, end, child = tree.pos, tree.perm, tree.start, tree.end, tree.child
    center, half, box, hbox = tree.center, tree.half, tree.box, tree.hbox
    ndim = pos.shape[1]
    cap = out_row.size
    cnt = 0
    nsh = np.zeros(3)
    per = np.zeros(3, dtype=np.bool_)
    cp = np.zeros(3)
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if _point_misses(xq, node, radius, node_support, use_support, center, half, box,
                         hbox, ndim):
            continue
        c = child[node]
        if c >= 0:
            stack[sp] = c
            stack[sp + 1] = c + 1
            sp += 2
            continue
        for a in range(ndim):   # the shift collect_group would give, for the whole leaf
            nsh[a] = 0.0
            per[a] = False
            if hbox[a] < np.inf:
                dc = center[node, a] - center[leaf, a]
                w = half[node, a] + 1e-9 * box[a]
                if dc - w > hbox[a]:
                    nsh[a] = -box[a]
                elif dc + w < -hbox[a]:
                    nsh[a] = box[a]
                elif not (dc + w <= hbox[a] and dc - w >= -hbox[a]):
                    per[a] = True
        for t in range(start[node], end[node]):
            row = perm[t]
            s = 0.0
            for a in range(ndim):
                sh = nsh[a]
                if per[a]:
                    dd = pos[row, a] - center[leaf, a]
                    sh = 0.0
                    if dd > hbox[a]:
                        sh = -box[a]
                    elif dd < -hbox[a]:
                        sh = box[a]
                cp[a] = pos[row, a] + sh
                d = xq[a] - cp[a]
                if needs_wrap:
                    d = wrap(d, box[a], hbox[a])
                s += d * d
            lim = radius
            if use_support and support[row] > lim:
                lim = support[row]
            lim *= 1.0 + _PRUNE
            if s < lim * lim:
                if cnt < cap:
                    out_row[cnt] = row
                    out_d2[cnt] = s
                    for a in range(ndim):
                        out_pos[a, cnt] = cp[a]
                cnt += 1
    return cnt
