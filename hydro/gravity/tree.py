"""Barnes-Hut oct-tree with monopole + traceless quadrupole moments (seed ch. 2.2, [L282-292]).

Build (O(N log N)). Positions are scaled into the bounding cube of the particles and sorted
along the Morton curve (21 bits per axis, sph.tree.morton_keys). A node is a contiguous range
of that order, and its cell is the *smallest* octree cell that holds all its particles (the
cell of the keys' common prefix), so chains of one-child cells are collapsed and every internal
node has 2-8 children: at most 2N nodes. A range of at most ``leaf_size`` particles (or of
identical keys) is a leaf. Nodes are numbered in depth-first preorder: the first child of node
k is k + 1 and ``next[k]`` = k + (size of k's subtree) is where a walk goes when it does not
open k, so the walk needs no stack. Moments are accumulated bottom-up: mass M, centre of mass
x_c, traceless quadrupole Q_ab = sum m (3 d_a d_b - d^2 delta_ab) with d = x - x_c (parallel-axis
rule from the children), the largest softening in the node eps_node, the cell side l and the
cell centre.

Refresh (``Tree.refresh``, O(N + nodes), about 6x cheaper than a build: 5.6 ms against
36 ms for 1e5 particles, 70 against 370 ms for 1e6, one thread). When the particles have
drifted, the topology (Morton order, node ranges, next, leaf, groups) is kept and the moments
are recomputed at the new positions (and softenings); masses are unchanged. A node's
particles then no longer lie in its octree cell, so a refreshed node's cell is the cube that
bounds them: the bounding boxes of the children are merged bottom-up, centre = the box's
centre, side = its largest extent (padded by a few ulps so that the rounded centre still
holds every particle; at least root side / 2^21, so that a cell of coincident particles keeps
a size). The box guard and the softening guard use that cell and hold as for a new tree. The
opening criteria use the length max(octree side at the build, bounding-cube side): at the
build's positions they are the build's criteria (the same bits at theta 0.5 on a 1e4
Plummer sphere; at 0.7 38 of 1e4 targets differ, through the tighter guards), and after a
drift a node opens where a new tree's would, or earlier.

Measured (experiments/gravity_refresh.py: 1e5 particles, group walk with quadrupoles, theta
0.5, every particle moved in a random direction by f local interparticle distances): median
error of the refreshed tree against a new tree at the new positions, Plummer sphere, f = 0.1
/ 0.3 / 1 / 3: 1.36e-4 / 1.21e-4 / 7.4e-5 / 2.7e-5 against 1.53e-4 / 1.48e-4 / 1.50e-4 /
1.47e-4, at 1.0 / 1.1 / 2.3 / 12x the new tree's interactions (its cells grow with the
drift); disk + bulge 2.96e-4 / 2.53e-4 / 1.44e-4 / 4.5e-5 against 2.55e-4 / 2.28e-4 / 2.69e-4
/ 2.56e-4 (the new tree's own error moves by 15 % from one drift to the next) at 1.0 / 1.1 /
1.8 / 6.9x. So a refreshed tree stays as accurate, and its walk grows more expensive with
the drift: hydro.effects.gravity rebuilds it after a set amount of substep work
(``rebuild_fraction``).

A new tree keeps octree cells. Bounding cubes in the build too (the refresh at the build's
positions, with their side in the criteria) open fewer nodes at the same theta: Plummer,
theta 0.5, 1.56e-4 / 1.01e-3 (median / 99th percentile) at 2420 interactions against
1.41e-4 / 7.2e-4 at 2697. Interpolated at equal interactions they are 7-20 % better in the
median (disk + bulge: 12-21 %, and 17-27 % at the 99th percentile) but at the Plummer's 99th
percentile between 17 % better and 19 % worse (theta 0.4-1.0). That gain would change what
theta means (larger errors at every given theta) and the bits of every run; left for a
retuning of theta.

Walk. For target particle i at x_i (d = x_i - x_c, r = |d|) a node is opened when

  - box guard (Fi): x_i lies inside the node's cell enlarged by 0.1 l on each side
    (|x_i - centre|_a < 0.6 l on all axes); this also keeps every node that holds i open;
  - softening guard: the distance from x_i to the node's cell is below eps_i + eps_node, so
    softened pairs are summed particle by particle and every accepted multipole stands for
    pairs that are all exactly Newtonian (Fi tests r < eps_i + eps_node with r to the centre
    of mass, which lets pairs inside their softening slip into a multipole);
  - and the accuracy criterion:
      Barnes-Hut (eq. 2.1, printed as 1/d > theta; l = cell side, or a refreshed tree's
      ``size``; d = r):   l / r > theta;
      relative (Springel et al. 2001, eq. 2.2, with G):  G M l^4 > alpha |a_old,i| r^6 with
      quadrupoles, G M l^2 > alpha |a_old,i| r^4 monopole only (Fi's gdgop). Particles whose
      |a_old| is 0 (the first step) use Barnes-Hut, as Fi does.

An accepted node contributes (G from the caller)

    Phi  += -G M / r - G (d.Q.d) / (2 r^5)
    a    += -G M d / r^3 + G Q.d / r^5 - (5/2) G (d.Q.d) d / r^7

(the quadrupole terms only with ``quadrupole=True``); an opened leaf is summed directly with the
spline-softened kernel of hydro.gravity.softening (support eps_i + eps_j, as direct.py), j != i
(coincident particles without softening are skipped, as in direct.py).

Two walks (``walk=``):

  - "particle": one walk per target with exactly the criteria above (d = |x_i - x_c|).
  - "group" (default): targets are walked together per group node (the largest nodes of at
    most ``group_size`` particles). The criteria are applied with d = the distance from x_c
    to the bounding box of the group's particles (<= d_i for every member), |a_old,i| -> the
    group's smallest (BH if any is 0); the box guard opens a node whose enlarged cell meets
    the group's box, and the softening guard one whose cell is nearer to the group's box than
    the group's largest softening + eps_node. So every accepted node satisfies each member's
    own criterion (the group walk is at least as accurate as the particle walk at the same
    theta or alpha, with more interactions), and the walk yields interaction lists (accepted
    nodes; particles Newtonian for every member; possibly softened particles) that each member
    then sums in branch-free, SIMD-vectorised loops. At equal median force error it is about
    6x faster than the particle walk on a Plummer sphere of 1e5 particles
    (experiments/bench_gravity.py).

Determinism. Every target is computed by the same serial code from the same tree (and, in the
group walk, from its group's lists, which depend on all members of the group, not on which
of them are targets); targets are split into chunks on sph.parallel's pool, so results are
bit-identical for any thread count and for any subset of targets (``targets=``: the
block-step active set; the tree holds all particles). The vectorised sums reassociate
additions (fastmath "reassoc"), which changes round-off against a serial loop but not from
run to run.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from dtfe import extent
from sph import parallel
from sph.tree import morton_keys

from hydro.units import G_CODE

from . import _validate
from .softening import spline_force, spline_potential

BITS = 21                    # Morton bits per axis
_STACK = 8 * BITS + 8        # pending ranges during the build (<= 7 per level + 1)


@njit(cache=True, inline="always")
def _compact3(v):
    v &= 0x1249249249249249
    v = (v | (v >> 2)) & 0x10C30C30C30C30C3
    v = (v | (v >> 4)) & 0x100F00F00F00F00F
    v = (v | (v >> 8)) & 0x1F0000FF0000FF
    v = (v | (v >> 16)) & 0x1F00000000FFFF
    v = (v | (v >> 32)) & 0x1FFFFF
    return v


@njit(cache=True, inline="always")
def _highbit(v):
    b = -1
    while v != 0:
        v >>= 1
        b += 1
    return b


@njit(cache=True)
def _build_nodes(keys, leaf_size):
    """Preorder nodes over sorted keys: (start, end, level, next, leaf) with level the octree
    level of the node's cell (cell side = root side / 2^level)."""
    n = keys.size
    cap = 2 * n + 1
    start = np.empty(cap, np.int64)
    end = np.empty(cap, np.int64)
    level = np.empty(cap, np.int64)
    parent = np.empty(cap, np.int64)
    leaf = np.zeros(cap, np.bool_)
    st_s = np.empty(_STACK, np.int64)
    st_e = np.empty(_STACK, np.int64)
    st_p = np.empty(_STACK, np.int64)
    st_s[0], st_e[0], st_p[0] = 0, n, -1
    sp = 1
    nn = 0
    while sp > 0:
        sp -= 1
        s, e, p = st_s[sp], st_e[sp], st_p[sp]
        node = nn
        nn += 1
        start[node], end[node], parent[node] = s, e, p
        x = keys[s] ^ keys[e - 1]          # sorted: all keys in [s, e) share this prefix
        if x == 0:
            level[node] = BITS
            leaf[node] = True
            continue
        lev = (3 * BITS - 1 - _highbit(x)) // 3     # common leading octal digits
        level[node] = lev
        if e - s <= leaf_size:
            leaf[node] = True
            continue
        shift = 3 * (BITS - lev - 1)       # the octant digit of level lev + 1
        # split points of the 8 octants by binary search (the digit is sorted along [s, e))
        cuts = np.empty(9, np.int64)
        cuts[0], cuts[8] = s, e
        for o in range(1, 8):
            lo, hi = s, e
            while lo < hi:
                mid = (lo + hi) // 2
                if ((keys[mid] >> shift) & 7) < o:
                    lo = mid + 1
                else:
                    hi = mid
            cuts[o] = lo
        for o in range(7, -1, -1):         # pushed in reverse: octant 0 is popped first
            if cuts[o + 1] > cuts[o]:
                st_s[sp], st_e[sp], st_p[sp] = cuts[o], cuts[o + 1], node
                sp += 1
    size = np.ones(nn, np.int64)
    for k in range(nn - 1, 0, -1):
        size[parent[k]] += size[k]
    nxt = np.arange(nn) + size
    return (start[:nn].copy(), end[:nn].copy(), level[:nn].copy(), nxt, leaf[:nn].copy())


_ULP4 = 4.0 * np.finfo(np.float64).eps    # relative rounding margin of a bounding cube


@njit(cache=True)
def _node_moments(keys, x, y, z, m, eps, start, end, level, nxt, leaf, lo, side0, boxes):
    """(M, com, q, emax, cen, side) of _moments_into, newly allocated (octree cells)."""
    nn = start.size
    M = np.empty(nn)
    com = np.empty((3, nn))
    q = np.empty((6, nn))          # xx, yy, zz, xy, xz, yz
    emax = np.empty(nn)
    cen = np.empty((3, nn))
    side = np.empty(nn)
    none = np.empty((3, 0))
    _moments_into(keys, x, y, z, m, eps, start, end, level, nxt, leaf, lo, side0, False,
                  M, com, q, emax, cen, side, none, none)
    return M, com, q, emax, cen, side


@njit(cache=True)
def _moments_into(keys, x, y, z, m, eps, start, end, level, nxt, leaf, lo, side0, boxes,
                  M, com, q, emax, cen, side, blo, bhi):
    """Mass, centre of mass, traceless quadrupole (6 components), max softening, cell centre
    and side, accumulated from the last node (deepest in preorder) to the root.

    The cell is the node's octree cell (from its keys and level) or, with ``boxes``, the
    bounding cube of its particles: the bounding boxes of the children (of the particles, in
    a leaf) are merged bottom-up, the centre is the box's centre and the side its largest
    extent, padded by a few ulps of the coordinates so that the rounded centre still holds
    every particle, and at least root side / 2^BITS (the octree's smallest cell, so that
    a cell of coincident particles keeps a positive size and the box guard still opens it
    for its own particles). ``keys``, ``level``, ``lo``, ``side0`` are unused then, and
    ``blo``, ``bhi`` (3, nodes) are work space for the boxes. Written into the arrays M (nn,),
    com (3, nn), q (6, nn: xx, yy, zz, xy, xz, yz), emax (nn,), cen (3, nn), side (nn,)."""
    nn = start.size
    unit = side0 / (1 << BITS)
    for k in range(nn - 1, -1, -1):
        s, e = start[k], end[k]
        if boxes:
            if leaf[k]:
                l0, l1, l2 = x[s], y[s], z[s]
                h0, h1, h2 = l0, l1, l2
                for j in range(s + 1, e):
                    l0, h0 = min(l0, x[j]), max(h0, x[j])
                    l1, h1 = min(l1, y[j]), max(h1, y[j])
                    l2, h2 = min(l2, z[j]), max(h2, z[j])
            else:
                c = k + 1
                l0, l1, l2 = blo[0, c], blo[1, c], blo[2, c]
                h0, h1, h2 = bhi[0, c], bhi[1, c], bhi[2, c]
                c = nxt[c]
                while c < nxt[k]:
                    l0, h0 = min(l0, blo[0, c]), max(h0, bhi[0, c])
                    l1, h1 = min(l1, blo[1, c]), max(h1, bhi[1, c])
                    l2, h2 = min(l2, blo[2, c]), max(h2, bhi[2, c])
                    c = nxt[c]
            blo[0, k], blo[1, k], blo[2, k] = l0, l1, l2
            bhi[0, k], bhi[1, k], bhi[2, k] = h0, h1, h2
            cen[0, k] = 0.5 * (l0 + h0)
            cen[1, k] = 0.5 * (l1 + h1)
            cen[2, k] = 0.5 * (l2 + h2)
            big = max(abs(l0), abs(h0), abs(l1), abs(h1), abs(l2), abs(h2))
            side[k] = max(h0 - l0, h1 - l1, h2 - l2) + _ULP4 * big
        else:
            lev = level[k]
            w = 1 << (BITS - lev)
            side[k] = side0 / (1 << lev)
            for a in range(3):
                c = (_compact3(keys[s] >> a) // w) * w
                cen[a, k] = lo[a] + (c + 0.5 * w) * unit
        mk = 0.0
        sx = 0.0
        sy = 0.0
        sz = 0.0
        em = 0.0
        if leaf[k]:
            for j in range(s, e):
                mk += m[j]
                sx += m[j] * x[j]
                sy += m[j] * y[j]
                sz += m[j] * z[j]
                em = max(em, eps[j])
        else:
            c = k + 1
            while c < nxt[k]:
                mk += M[c]
                sx += M[c] * com[0, c]
                sy += M[c] * com[1, c]
                sz += M[c] * com[2, c]
                em = max(em, emax[c])
                c = nxt[c]
        if mk > 0.0:
            gx, gy, gz = sx / mk, sy / mk, sz / mk
        else:
            gx, gy, gz = cen[0, k], cen[1, k], cen[2, k]
        M[k] = mk
        com[0, k], com[1, k], com[2, k] = gx, gy, gz
        emax[k] = em
        qxx = 0.0
        qyy = 0.0
        qzz = 0.0
        qxy = 0.0
        qxz = 0.0
        qyz = 0.0
        if leaf[k]:
            for j in range(s, e):
                dx, dy, dz = x[j] - gx, y[j] - gy, z[j] - gz
                d2 = dx * dx + dy * dy + dz * dz
                qxx += m[j] * (3.0 * dx * dx - d2)
                qyy += m[j] * (3.0 * dy * dy - d2)
                qzz += m[j] * (3.0 * dz * dz - d2)
                qxy += m[j] * 3.0 * dx * dy
                qxz += m[j] * 3.0 * dx * dz
                qyz += m[j] * 3.0 * dy * dz
        else:
            c = k + 1
            while c < nxt[k]:
                dx, dy, dz = com[0, c] - gx, com[1, c] - gy, com[2, c] - gz
                d2 = dx * dx + dy * dy + dz * dz
                mc = M[c]
                qxx += q[0, c] + mc * (3.0 * dx * dx - d2)
                qyy += q[1, c] + mc * (3.0 * dy * dy - d2)
                qzz += q[2, c] + mc * (3.0 * dz * dz - d2)
                qxy += q[3, c] + mc * 3.0 * dx * dy
                qxz += q[4, c] + mc * 3.0 * dx * dz
                qyz += q[5, c] + mc * 3.0 * dy * dz
                c = nxt[c]
        q[0, k], q[1, k], q[2, k] = qxx, qyy, qzz
        q[3, k], q[4, k], q[5, k] = qxy, qxz, qyz
    if boxes:
        smin = (side[0] if side[0] > 0.0 else 1.0) / (1 << BITS)
        for k in range(nn):
            side[k] = max(side[k], smin)


# node record for the walks, one row of 16 float64 per node (two cache lines):
R_COM, R_M, R_CEN, R_HL, R_L2, R_EPS, R_Q = 0, 3, 4, 7, 8, 9, 10
_HALF_OVER_HL = 0.5 / 0.6 * (1.0 + 1e-12)   # cell half side from the guard's 0.6 l, rounded up


def _records(M, com, q, emax, cen, side, size):
    """Walk records: the guards use the cell (cen, side), the opening criteria ``size``."""
    rec = np.empty((M.size, 16))
    _records_into(rec, M, com, q, emax, cen, side, size)
    return rec


@njit(cache=True)
def _records_into(rec, M, com, q, emax, cen, side, size):
    for k in range(M.size):
        for a in range(3):
            rec[k, R_COM + a] = com[a, k]
            rec[k, R_CEN + a] = cen[a, k]
        rec[k, R_M] = M[k]
        rec[k, R_HL] = 0.6 * side[k]
        rec[k, R_L2] = size[k] * size[k]
        rec[k, R_EPS] = emax[k]
        for c in range(6):
            rec[k, R_Q + c] = q[c, k]


@njit(cache=True)
def _gather(pos, order):
    """Columns x, y, z of pos[order] (tree order)."""
    n = order.size
    x = np.empty(n)
    y = np.empty(n)
    z = np.empty(n)
    for i in range(n):
        j = order[i]
        x[i] = pos[j, 0]
        y[i] = pos[j, 1]
        z[i] = pos[j, 2]
    return x, y, z


MODE_BH, MODE_REL = 0, 1


@njit(cache=True, nogil=True, error_model="numpy")
def _walk_range(k0, k1, trank, x, y, z, m, eps, aold, nxt, leaf, start, end, rec, mode,
                theta2, alpha, quad, G, acc, pot, counts):
    nn = nxt.size
    for k in range(k0, k1):
        i = trank[k]
        xi, yi, zi, ei = x[i], y[i], z[i], eps[i]
        rel = mode == MODE_REL and aold[i] > 0.0
        arel = alpha * aold[i] / G if rel else 0.0
        ax = 0.0
        ay = 0.0
        az = 0.0
        ph = 0.0
        n_node = 0
        n_part = 0
        node = 0
        while node < nn:
            hl, l2, Mn = rec[node, R_HL], rec[node, R_L2], rec[node, R_M]
            dx = xi - rec[node, 0]
            dy = yi - rec[node, 1]
            dz = zi - rec[node, 2]
            r2 = dx * dx + dy * dy + dz * dz
            if (abs(xi - rec[node, 4]) < hl and abs(yi - rec[node, 5]) < hl
                    and abs(zi - rec[node, 6]) < hl):
                opened = True
            elif rel:
                if quad:
                    opened = Mn * l2 * l2 > arel * r2 * r2 * r2
                else:
                    opened = Mn * l2 > arel * r2 * r2
            else:
                opened = l2 > theta2 * r2
            if not opened:
                # softening guard on the distance to the cell, so that every pair with the
                # node's particles is at r >= eps_i + eps_j (exactly Newtonian)
                se = ei + rec[node, R_EPS]
                hs = hl * _HALF_OVER_HL
                b = max(abs(xi - rec[node, 4]) - hs, 0.0)
                b2 = b * b
                b = max(abs(yi - rec[node, 5]) - hs, 0.0)
                b2 += b * b
                b = max(abs(zi - rec[node, 6]) - hs, 0.0)
                b2 += b * b
                opened = b2 < se * se
            if not opened:
                ir2 = 1.0 / r2
                ir = np.sqrt(ir2)
                mr3 = Mn * ir * ir2
                ph -= Mn * ir
                fx = -mr3 * dx
                fy = -mr3 * dy
                fz = -mr3 * dz
                if quad:
                    qxx, qyy, qzz = rec[node, 10], rec[node, 11], rec[node, 12]
                    qxy, qxz, qyz = rec[node, 13], rec[node, 14], rec[node, 15]
                    qdx = qxx * dx + qxy * dy + qxz * dz
                    qdy = qxy * dx + qyy * dy + qyz * dz
                    qdz = qxz * dx + qyz * dy + qzz * dz
                    dqd = dx * qdx + dy * qdy + dz * qdz
                    ir5 = ir * ir2 * ir2
                    ph -= 0.5 * dqd * ir5
                    c5 = 2.5 * dqd * ir5 * ir2
                    fx += qdx * ir5 - c5 * dx
                    fy += qdy * ir5 - c5 * dy
                    fz += qdz * ir5 - c5 * dz
                ax += fx
                ay += fy
                az += fz
                n_node += 1
                node = nxt[node]
            elif leaf[node]:
                for j in range(start[node], end[node]):
                    if j == i:
                        continue
                    ddx = xi - x[j]
                    ddy = yi - y[j]
                    ddz = zi - z[j]
                    r = np.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
                    H = ei + eps[j]
                    if r >= H:
                        if r == 0.0:
                            continue    # coincident and unsoftened: skipped, as in direct
                        ir = 1.0 / r
                        f = m[j] * ir * ir * ir
                        ph -= m[j] * ir
                    else:
                        f = m[j] * spline_force(r, H)
                        ph += m[j] * spline_potential(r, H)
                    ax -= f * ddx
                    ay -= f * ddy
                    az -= f * ddz
                n_part += end[node] - start[node]
                node = nxt[node]
            else:
                node += 1
        acc[k, 0] = G * ax
        acc[k, 1] = G * ay
        acc[k, 2] = G * az
        pot[k] = G * ph
        counts[k, 0] = n_node
        counts[k, 1] = n_part
    return 0



@njit(cache=True)
def _groups(start, end, nxt, leaf, group_size):
    """Group nodes: the largest nodes of at most ``group_size`` particles (and oversized
    leaves of identical keys), in preorder; they tile the particle order."""
    nn = nxt.size
    gs = np.empty(nn, np.int64)
    ge = np.empty(nn, np.int64)
    ng = 0
    node = 0
    while node < nn:
        if end[node] - start[node] <= group_size or leaf[node]:
            gs[ng], ge[ng] = start[node], end[node]
            ng += 1
            node = nxt[node]
        else:
            node += 1
    return gs[:ng].copy(), ge[:ng].copy()


@njit(cache=True, nogil=True, error_model="numpy")
def _group_lists(gs, ge, x, y, z, m, eps, aold, nxt, leaf, start, end, rec, mode, theta2,
                 alpha, G, quad, nb, pbuf, fbuf):
    """Interaction lists of one group (see Tree.accelerations, walk="group"): accepted nodes
    into nb (com x, y, z, M, q 6), far particles (Newtonian for every member) into pbuf
    (x, y, z, m), near particles (possibly softened, the group's own included) into fbuf
    (x, y, z, m, eps, sorted index). Returns the three counts, or -1 counts if a buffer is
    too small (the caller enlarges it and asks again)."""
    nn = nxt.size
    lo0, lo1, lo2 = np.inf, np.inf, np.inf
    hi0, hi1, hi2 = -np.inf, -np.inf, -np.inf
    eg = 0.0
    amin = np.inf
    for j in range(gs, ge):
        lo0, hi0 = min(lo0, x[j]), max(hi0, x[j])
        lo1, hi1 = min(lo1, y[j]), max(hi1, y[j])
        lo2, hi2 = min(lo2, z[j]), max(hi2, z[j])
        eg = max(eg, eps[j])
        if mode == MODE_REL:
            amin = min(amin, aold[j])
    rel = mode == MODE_REL and amin > 0.0
    arel = alpha * amin / G if rel else 0.0
    cap_n, cap_p, cap_f = nb.shape[1], pbuf.shape[1], fbuf.shape[1]
    nl = 0
    npf = 0
    npn = 0
    node = 0
    while node < nn:
        gx, gy, gz = rec[node, 0], rec[node, 1], rec[node, 2]
        d = max(lo0 - gx, gx - hi0, 0.0)
        d2 = d * d
        d = max(lo1 - gy, gy - hi1, 0.0)
        d2 += d * d
        d = max(lo2 - gz, gz - hi2, 0.0)
        d2 += d * d
        cx, cy, cz = rec[node, 4], rec[node, 5], rec[node, 6]
        hl, l2 = rec[node, 7], rec[node, 8]
        if (lo0 < cx + hl and hi0 > cx - hl and lo1 < cy + hl and hi1 > cy - hl
                and lo2 < cz + hl and hi2 > cz - hl):
            opened = True
        elif rel:
            if quad:
                opened = rec[node, 3] * l2 * l2 > arel * d2 * d2 * d2
            else:
                opened = rec[node, 3] * l2 > arel * d2 * d2
        else:
            opened = l2 > theta2 * d2
        if not opened:
            # softening guard on the distance between the group's box and the node's cell
            se = eg + rec[node, 9]
            hs = hl * _HALF_OVER_HL
            b = max(lo0 - (cx + hs), (cx - hs) - hi0, 0.0)
            b2 = b * b
            b = max(lo1 - (cy + hs), (cy - hs) - hi1, 0.0)
            b2 += b * b
            b = max(lo2 - (cz + hs), (cz - hs) - hi2, 0.0)
            b2 += b * b
            opened = b2 < se * se
        if not opened:
            if nl >= cap_n:
                return -1, -1, -1
            nb[0, nl] = gx
            nb[1, nl] = gy
            nb[2, nl] = gz
            nb[3, nl] = rec[node, 3]
            if quad:
                for c in range(6):
                    nb[4 + c, nl] = rec[node, 10 + c]
            nl += 1
            node = nxt[node]
        elif leaf[node]:
            for j in range(start[node], end[node]):
                # Newtonian for every member if the box distance exceeds eps_group + eps_j
                d = max(lo0 - x[j], x[j] - hi0, 0.0)
                s2 = d * d
                d = max(lo1 - y[j], y[j] - hi1, 0.0)
                s2 += d * d
                d = max(lo2 - z[j], z[j] - hi2, 0.0)
                s2 += d * d
                se = eg + eps[j]
                if s2 > se * se:
                    if npf >= cap_p:
                        return -1, -1, -1
                    pbuf[0, npf] = x[j]
                    pbuf[1, npf] = y[j]
                    pbuf[2, npf] = z[j]
                    pbuf[3, npf] = m[j]
                    npf += 1
                else:
                    if npn >= cap_f:
                        return -1, -1, -1
                    fbuf[0, npn], fbuf[1, npn], fbuf[2, npn] = x[j], y[j], z[j]
                    fbuf[3, npn], fbuf[4, npn], fbuf[5, npn] = m[j], eps[j], j
                    npn += 1
            node = nxt[node]
        else:
            node += 1
    return nl, npf, npn


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "nsz", "contract"})
def _sum_nodes(xi, yi, zi, nb, nl, quad):
    """Sum of accepted multipoles (see the module docstring), without G."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    gx, gy, gz, M = nb[0], nb[1], nb[2], nb[3]
    if quad:
        qxx, qyy, qzz, qxy, qxz, qyz = nb[4], nb[5], nb[6], nb[7], nb[8], nb[9]
        for k in range(nl):
            dx = xi - gx[k]
            dy = yi - gy[k]
            dz = zi - gz[k]
            ir2 = 1.0 / (dx * dx + dy * dy + dz * dz)
            ir = np.sqrt(ir2)
            mr3 = M[k] * ir * ir2
            qdx = qxx[k] * dx + qxy[k] * dy + qxz[k] * dz
            qdy = qxy[k] * dx + qyy[k] * dy + qyz[k] * dz
            qdz = qxz[k] * dx + qyz[k] * dy + qzz[k] * dz
            dqd = dx * qdx + dy * qdy + dz * qdz
            ir5 = ir * ir2 * ir2
            c5 = 2.5 * dqd * ir5 * ir2 + mr3
            ph -= M[k] * ir + 0.5 * dqd * ir5
            ax += qdx * ir5 - c5 * dx
            ay += qdy * ir5 - c5 * dy
            az += qdz * ir5 - c5 * dz
    else:
        for k in range(nl):
            dx = xi - gx[k]
            dy = yi - gy[k]
            dz = zi - gz[k]
            ir2 = 1.0 / (dx * dx + dy * dy + dz * dz)
            ir = np.sqrt(ir2)
            mr3 = M[k] * ir * ir2
            ph -= M[k] * ir
            ax -= mr3 * dx
            ay -= mr3 * dy
            az -= mr3 * dz
    return ax, ay, az, ph


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "nsz", "contract"})
def _sum_far(xi, yi, zi, pb, npf):
    """Newtonian sum over the far particles, without G."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    px, py, pz, pm = pb[0], pb[1], pb[2], pb[3]
    for k in range(npf):
        dx = xi - px[k]
        dy = yi - py[k]
        dz = zi - pz[k]
        ir2 = 1.0 / (dx * dx + dy * dy + dz * dz)
        ir = np.sqrt(ir2)
        mr3 = pm[k] * ir * ir2
        ph -= pm[k] * ir
        ax -= mr3 * dx
        ay -= mr3 * dy
        az -= mr3 * dz
    return ax, ay, az, ph


@njit(cache=True, nogil=True, error_model="numpy")
def _group_walk_range(g0, g1, groups, gstart, gend, active, x, y, z, m, eps, aold, nxt, leaf,
                      start, end, rec, mode, theta2, alpha, quad, G, acc, pot, counts):
    nq = 6 if quad else 0
    nb = np.empty((4 + nq, 4096))
    pbuf = np.empty((4, 4096))
    fbuf = np.empty((6, 1024))
    for g in range(g0, g1):
        gs, ge = gstart[groups[g]], gend[groups[g]]
        while True:
            nl, npf, npn = _group_lists(gs, ge, x, y, z, m, eps, aold, nxt, leaf, start, end,
                                        rec, mode, theta2, alpha, G, quad, nb, pbuf, fbuf)
            if nl >= 0:
                break
            nb = np.empty((nb.shape[0], 2 * nb.shape[1]))
            pbuf = np.empty((4, 2 * pbuf.shape[1]))
            fbuf = np.empty((6, 2 * fbuf.shape[1]))
        for i in range(gs, ge):
            if not active[i]:
                continue
            xi, yi, zi, ei = x[i], y[i], z[i], eps[i]
            ax, ay, az, ph = _sum_nodes(xi, yi, zi, nb, nl, quad)
            bx, by, bz, bp = _sum_far(xi, yi, zi, pbuf, npf)
            ax += bx
            ay += by
            az += bz
            ph += bp
            for k in range(npn):
                if fbuf[5, k] == i:
                    continue
                dx = xi - fbuf[0, k]
                dy = yi - fbuf[1, k]
                dz = zi - fbuf[2, k]
                r = np.sqrt(dx * dx + dy * dy + dz * dz)
                H = ei + fbuf[4, k]
                mj = fbuf[3, k]
                if r >= H:
                    if r == 0.0:
                        continue        # coincident and unsoftened: skipped, as in direct
                    ir = 1.0 / r
                    f = mj * ir * ir * ir
                    ph -= mj * ir
                else:
                    f = mj * spline_force(r, H)
                    ph += mj * spline_potential(r, H)
                ax -= f * dx
                ay -= f * dy
                az -= f * dz
            acc[i, 0] = G * ax
            acc[i, 1] = G * ay
            acc[i, 2] = G * az
            pot[i] = G * ph
            counts[i, 0] = nl
            counts[i, 1] = npf + npn
    return 0


class Tree:
    """Oct-tree over all particles; build once, walk many times (different targets, criteria),
    refresh when the particles have moved.

    pos (N, 3), mass scalar or (N,) >= 0, softening scalar or (N,) >= 0 (eps_i; pair support
    eps_i + eps_j as in hydro.gravity.direct). ``leaf_size``: most particles in a leaf;
    ``group_size``: most particles in a group of the group walk (8 and 64 were the fastest
    at equal error on a 1e5 Plummer sphere). The inputs are copied (in Morton order); later
    changes to the caller's arrays do not reach the tree. Build cost: 0.04 s for 1e5
    particles, 0.4 s for 1e6 (one core); ``refresh`` moves the tree to new positions for
    about 1/6 of that (module docstring).
    """

    def __init__(self, pos, mass, softening, leaf_size: int = 8, group_size: int = 64):
        x = _validate.positions(pos)
        n = x.shape[0]
        m = _validate.masses(mass, n)
        eps = _validate.softenings(softening, n)
        if int(leaf_size) < 1:
            raise ValueError(f"leaf_size must be at least 1; got {leaf_size}")
        self.n = n
        self.leaf_size = int(leaf_size)
        lo, hi = extent.bounds(x)
        side0 = float((hi - lo).max())
        side0 = side0 * (1.0 + 1e-9) if side0 > 0 else 1.0
        keys = morton_keys(x, lo, np.full(3, side0))
        order = np.argsort(keys, kind="stable")
        keys = keys[order]
        self.order = order
        self.rank = np.empty(n, np.int64)
        self.rank[order] = np.arange(n)
        self.x, self.y, self.z = (np.ascontiguousarray(x[order, a]) for a in range(3))
        self.m = np.ascontiguousarray(m[order])
        self.eps = np.ascontiguousarray(eps[order])
        start, end, level, nxt, leaf = _build_nodes(keys, self.leaf_size)
        M, com, q, emax, cen, side = _node_moments(keys, self.x, self.y, self.z, self.m,
                                                   self.eps, start, end, level, nxt, leaf,
                                                   lo, side0, False)
        self.start, self.end, self.level, self.next, self.leaf = start, end, level, nxt, leaf
        self.mass, self.com, self.quad, self.eps_max = M, com, q, emax
        self.centre, self.side = cen, side
        self.size = side
        self.refreshes = 0
        if int(group_size) < 1:
            raise ValueError(f"group_size must be at least 1; got {group_size}")
        self.group_size = int(group_size)
        self.group_start, self.group_end = _groups(start, end, nxt, leaf, self.group_size)
        self._rec = _records(M, com, q, emax, cen, side, side)

    def refresh(self, pos, softening=None, mass=None):
        """New positions (and softenings and masses, if given) for the same particles, keeping the
        topology: the Morton order (``order``, ``rank``), the nodes' ranges, ``next``,
        ``leaf`` and the groups. Recomputes every node's mass, centre of mass, quadrupole and
        largest softening, and makes its cell (``centre``, ``side``: the guards) the bounding
        cube of its particles at the new positions; the opening criteria take the length
        ``size`` = max(the node's octree side at the build, the bounding cube's side) (module
        docstring). O(N + nodes). ``mass``: new masses (the FUV field's stars, whose
        luminosities are this tree's masses, age between substeps). Returns self."""
        x = _validate.positions(pos)
        if x.shape[0] != self.n:
            raise ValueError(f"refresh needs positions of the tree's {self.n} particles; got "
                             f"{x.shape[0]} (build a new Tree when particles are added or "
                             "removed)")
        o = self.order
        self.x, self.y, self.z = _gather(x, o)
        if softening is not None:
            self.eps = np.ascontiguousarray(_validate.softenings(softening, self.n)[o])
        if mass is not None:
            self.m = np.ascontiguousarray(_validate.masses(mass, self.n)[o])
        nn = self.n_nodes
        if self.refreshes == 0:
            # the node arrays are rewritten in place from now on; the octree sides stay
            self._built_side = self.side
            self.side = np.empty(nn)
            self.size = np.empty(nn)
            self._blo, self._bhi = np.empty((3, nn)), np.empty((3, nn))
        none = np.empty(0, np.int64)
        _moments_into(none, self.x, self.y, self.z, self.m, self.eps, self.start, self.end,
                      none, self.next, self.leaf, np.zeros(3), 1.0, True, self.mass,
                      self.com, self.quad, self.eps_max, self.centre, self.side, self._blo,
                      self._bhi)
        np.maximum(self._built_side, self.side, out=self.size)
        _records_into(self._rec, self.mass, self.com, self.quad, self.eps_max, self.centre,
                      self.side, self.size)
        self.refreshes += 1
        return self

    @property
    def n_nodes(self) -> int:
        return int(self.next.size)

    def accelerations(self, theta: float = 0.5, alpha: float | None = None, a_old=None,
                      quadrupole: bool = True, G: float = G_CODE, targets=None,
                      n_threads: int | None = None, return_interactions: bool = False,
                      walk: str = "group"):
        """Accelerations and potentials of ``targets`` (None: all; indices or a boolean mask)
        by a walk of this tree; see the module docstring for the opening criteria.

        theta: Barnes-Hut opening angle (used when ``alpha`` is None, and for particles
        without a previous acceleration). alpha with a_old (N, 3) or (N,) |a| for *all*
        particles: the relative criterion of eq. 2.2; alpha without a_old: Barnes-Hut (Fi's
        first step). G in the units of the inputs. ``walk``: "group" (default) or
        "particle" (module docstring). Returns (acc (T, 3), potential (T,)) in target order,
        the self term excluded, and with ``return_interactions`` also (T, 2) counts of
        accepted nodes and of particle-particle terms per target.
        """
        theta = _validate.positive(theta, "theta")
        G = _validate.positive(G, "G")
        tgt = _validate.targets(targets, self.n)
        mode = MODE_BH
        aold = np.zeros(1)
        alpha_v = 0.0
        if alpha is not None:
            alpha_v = _validate.positive(alpha, "alpha")
            if a_old is not None:
                mode = MODE_REL
                aold = np.ascontiguousarray(_validate.old_accelerations(a_old, self.n)[self.order])
        elif a_old is not None:
            raise ValueError("a_old is given without alpha; pass alpha (e.g. 0.01) for the "
                             "relative criterion or drop a_old for Barnes-Hut")
        if walk == "group":
            return self._group_walk(tgt, mode, theta, alpha_v, aold, bool(quadrupole), G,
                                    n_threads, return_interactions)
        if walk != "particle":
            raise ValueError(f"walk must be 'group' or 'particle'; got {walk!r}")
        # walk the targets in tree order (neighbouring targets share the nodes they touch)
        tr = self.rank[tgt]
        srt = np.argsort(tr, kind="stable")
        trank = np.ascontiguousarray(tr[srt])
        nt = tgt.size
        acc_s = np.empty((nt, 3))
        pot_s = np.empty(nt)
        cnt_s = np.empty((nt, 2), np.int64)
        parallel.run(_walk_range, nt, trank, self.x, self.y, self.z, self.m, self.eps, aold,
                     self.next, self.leaf, self.start, self.end, self._rec, mode, theta * theta,
                     alpha_v, bool(quadrupole), G, acc_s, pot_s, cnt_s, n_threads=n_threads)
        acc = np.empty_like(acc_s)
        pot = np.empty_like(pot_s)
        cnt = np.empty_like(cnt_s)
        acc[srt], pot[srt], cnt[srt] = acc_s, pot_s, cnt_s
        if return_interactions:
            return acc, pot, cnt
        return acc, pot

    def _group_walk(self, tgt, mode, theta, alpha, aold, quad, G, n_threads, ret_cnt):
        n = self.n
        tr = self.rank[tgt]
        active = np.zeros(n, np.bool_)
        active[tr] = True
        # groups holding a target (the lists depend on the whole group, not on which of its
        # members are targets, so a subset gets the same numbers as the full walk)
        has = np.add.reduceat(active.astype(np.int64), self.group_start) > 0
        groups = np.flatnonzero(has).astype(np.int64)
        acc_s = np.zeros((n, 3))
        pot_s = np.zeros(n)
        cnt_s = np.zeros((n, 2), np.int64)
        parallel.run(_group_walk_range, groups.size, groups, self.group_start, self.group_end,
                     active, self.x, self.y, self.z, self.m, self.eps, aold, self.next,
                     self.leaf, self.start, self.end, self._rec, mode, theta * theta, alpha,
                     quad, G, acc_s, pot_s, cnt_s, n_threads=n_threads)
        if ret_cnt:
            return acc_s[tr], pot_s[tr], cnt_s[tr]
        return acc_s[tr], pot_s[tr]


def accelerations(pos, mass, softening, theta: float = 0.5, alpha: float | None = None,
                  a_old=None, quadrupole: bool = True, G: float = G_CODE, targets=None,
                  n_threads: int | None = None, walk: str = "group", leaf_size: int = 8,
                  group_size: int = 64):
    """Tree accelerations and potentials: ``Tree(pos, mass, softening).accelerations(...)``.

    Returns (acc (T, 3), potential (T,)) for the targets (default all particles), the self
    term excluded (see hydro.gravity.softening.self_potential). Units as hydro.gravity.direct.
    """
    tree = Tree(pos, mass, softening, leaf_size=leaf_size, group_size=group_size)
    return tree.accelerations(theta=theta, alpha=alpha, a_old=a_old, quadrupole=quadrupole,
                              G=G, targets=targets, n_threads=n_threads, walk=walk)
