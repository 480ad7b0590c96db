"""Per-simplex geometry of a Delaunay tessellation (numba kernels, D = 2 and 3).

For a simplex with vertices p_0..p_D, edge vectors e_k = p_k - p_0 and d = det[e_1..e_D]:

    V = |d| / D!                                     (volume, area in 2D)
    dV/dp_k = sign(d) / D! * d(det)/dp_k             (k = 1..D; dV/dp_0 = -sum_k dV/dp_k)

In 3D d(det)/dp_1 = e_2 x e_3 (cyclic), so |dV/dp_k| = (area of the face opposite k) / 3 and
it points from that face towards p_k; in 2D |dV/dp_k| = (length of the opposite edge) / 2.
The same vectors give barycentric coordinates and linear gradients:

    lambda_k(x) = (dV/dp_k) . (x - p_0) / V   (k >= 1),   grad f = sum_k f_k (dV/dp_k) / V

which is the per-simplex linear interpolation of the seed's eq. 7.5. The circumcentre
c = p_0 + c' solves 2 e_k . c' = |e_k|^2.

A simplex is *flat* (zero volume: Qhull's triangulated output of cospherical input, e.g. a
lattice, contains such simplices) when |d| <= FLAT_TOL * (longest edge)^D; flat simplices get
volume 0, an infinite circumradius and no barycentric coordinates.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

FLAT_TOL = 1e-10


@njit(cache=True, inline="always")
def _tet(P, S, q):
    """Simplex q of a 3D tessellation: the edge vectors a, b, c = p_1, p_2, p_3 - p_0, the
    cross products b x c, c x a, a x b (d det / d p_1, p_2, p_3) and det = a . (b x c)."""
    i0, i1, i2, i3 = S[q, 0], S[q, 1], S[q, 2], S[q, 3]
    ax, ay, az = P[i1, 0] - P[i0, 0], P[i1, 1] - P[i0, 1], P[i1, 2] - P[i0, 2]
    bx, by, bz = P[i2, 0] - P[i0, 0], P[i2, 1] - P[i0, 1], P[i2, 2] - P[i0, 2]
    cx, cy, cz = P[i3, 0] - P[i0, 0], P[i3, 1] - P[i0, 1], P[i3, 2] - P[i0, 2]
    bcx, bcy, bcz = by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx
    cax, cay, caz = cy * az - cz * ay, cz * ax - cx * az, cx * ay - cy * ax
    abx, aby, abz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    det = ax * bcx + ay * bcy + az * bcz
    return ax, ay, az, bx, by, bz, cx, cy, cz, bcx, bcy, bcz, cax, cay, caz, abx, aby, abz, det


@njit(cache=True, inline="always")
def _longest_edge2(ax, ay, az, bx, by, bz, cx, cy, cz):
    """The squared length of the longest of the six edges (a, b, c from p_0)."""
    return max(ax * ax + ay * ay + az * az, bx * bx + by * by + bz * bz,
               cx * cx + cy * cy + cz * cz,
               (bx - ax) ** 2 + (by - ay) ** 2 + (bz - az) ** 2,
               (cx - ax) ** 2 + (cy - ay) ** 2 + (cz - az) ** 2,
               (cx - bx) ** 2 + (cy - by) ** 2 + (cz - bz) ** 2)


@njit(cache=True, parallel=True)
def simplex_geometry(P, S):
    """Volumes, circumcentres and squared circumradii of all simplices.

    P: (n, D) vertex positions; S: (M, D+1) vertex indices.
    Returns vol (M,), centre (M, D), r2 (M,), flat (M,) bool. Flat simplices get vol 0,
    centre +inf and r2 +inf.
    """
    M, D1 = S.shape
    D = D1 - 1
    vol = np.empty(M)
    cen = np.empty((M, D))
    r2 = np.empty(M)
    flat = np.zeros(M, dtype=np.bool_)
    for q in prange(M):
        i0 = S[q, 0]
        if D == 3:
            (ax, ay, az, bx, by, bz, cx, cy, cz, bcx, bcy, bcz, cax, cay, caz, abx, aby, abz,
             det) = _tet(P, S, q)
            la = ax * ax + ay * ay + az * az
            lb = bx * bx + by * by + bz * bz
            lc = cx * cx + cy * cy + cz * cz
            lmax = _longest_edge2(ax, ay, az, bx, by, bz, cx, cy, cz)
            if abs(det) <= FLAT_TOL * lmax ** 1.5:
                flat[q] = True
                vol[q] = 0.0
                r2[q] = np.inf
                cen[q, 0] = np.inf
                cen[q, 1] = np.inf
                cen[q, 2] = np.inf
            else:
                vol[q] = abs(det) / 6.0
                f = 0.5 / det
                ox = (la * bcx + lb * cax + lc * abx) * f
                oy = (la * bcy + lb * cay + lc * aby) * f
                oz = (la * bcz + lb * caz + lc * abz) * f
                cen[q, 0] = P[i0, 0] + ox
                cen[q, 1] = P[i0, 1] + oy
                cen[q, 2] = P[i0, 2] + oz
                r2[q] = ox * ox + oy * oy + oz * oz
        else:
            i1, i2 = S[q, 1], S[q, 2]
            ax, ay = P[i1, 0] - P[i0, 0], P[i1, 1] - P[i0, 1]
            bx, by = P[i2, 0] - P[i0, 0], P[i2, 1] - P[i0, 1]
            det = ax * by - ay * bx
            la = ax * ax + ay * ay
            lb = bx * bx + by * by
            lmax = max(la, lb, (ax - bx) ** 2 + (ay - by) ** 2)
            if abs(det) <= FLAT_TOL * lmax:
                flat[q] = True
                vol[q] = 0.0
                r2[q] = np.inf
                cen[q, 0] = np.inf
                cen[q, 1] = np.inf
            else:
                vol[q] = 0.5 * abs(det)
                f = 0.5 / det
                ox = (by * la - ay * lb) * f
                oy = (ax * lb - bx * la) * f
                cen[q, 0] = P[i0, 0] + ox
                cen[q, 1] = P[i0, 1] + oy
                r2[q] = ox * ox + oy * oy
    return vol, cen, r2, flat


@njit(cache=True, parallel=True)
def volume_gradients(P, S, flat_sign):
    """dV/dp_k for every vertex k of every simplex: array (M, D+1, D).

    V is the volume; each vector is (area of the face opposite k)/D times the unit normal
    pointing from that face towards p_k. A flat simplex (zero volume, degenerate input) has no
    sign of its own; ``flat_sign`` (from ``flat_orientations``) gives it the orientation that is
    consistent with its neighbours, so that the stars of the vertices stay closed to first
    order (0 switches a flat simplex off).
    """
    M, D1 = S.shape
    D = D1 - 1
    G = np.empty((M, D1, D))
    for q in prange(M):
        i0 = S[q, 0]
        if D == 3:
            (ax, ay, az, bx, by, bz, cx, cy, cz, bcx, bcy, bcz, cax, cay, caz, abx, aby, abz,
             det) = _tet(P, S, q)
            lmax = _longest_edge2(ax, ay, az, bx, by, bz, cx, cy, cz)
            if abs(det) <= FLAT_TOL * lmax ** 1.5:
                sgn = flat_sign[q] / 6.0
            else:
                sgn = 1.0 / 6.0 if det > 0 else -1.0 / 6.0
            G[q, 1, 0], G[q, 1, 1], G[q, 1, 2] = sgn * bcx, sgn * bcy, sgn * bcz
            G[q, 2, 0], G[q, 2, 1], G[q, 2, 2] = sgn * cax, sgn * cay, sgn * caz
            G[q, 3, 0], G[q, 3, 1], G[q, 3, 2] = sgn * abx, sgn * aby, sgn * abz
            for k in range(3):
                G[q, 0, k] = -(G[q, 1, k] + G[q, 2, k] + G[q, 3, k])
        else:
            i1, i2 = S[q, 1], S[q, 2]
            ax, ay = P[i1, 0] - P[i0, 0], P[i1, 1] - P[i0, 1]
            bx, by = P[i2, 0] - P[i0, 0], P[i2, 1] - P[i0, 1]
            det = ax * by - ay * bx
            if abs(det) <= FLAT_TOL * max(ax * ax + ay * ay, bx * bx + by * by,
                                          (ax - bx) ** 2 + (ay - by) ** 2):
                sgn = flat_sign[q] / 2.0
            else:
                sgn = 0.5 if det > 0 else -0.5
            G[q, 1, 0] = sgn * by
            G[q, 1, 1] = -sgn * bx
            G[q, 2, 0] = -sgn * ay
            G[q, 2, 1] = sgn * ax
            G[q, 0, 0] = -(G[q, 1, 0] + G[q, 2, 0])
            G[q, 0, 1] = -(G[q, 1, 1] + G[q, 2, 1])
    return G


@njit(cache=True)
def coincident_vertices(P, S):
    """Pairs of distinct vertices of one simplex with identical coordinates, (K, 2)."""
    M, D1 = S.shape
    out = []
    for q in range(M):
        for a in range(D1):
            for b in range(a + 1, D1):
                i, j = S[q, a], S[q, b]
                same = True
                for d in range(P.shape[1]):
                    if P[i, d] != P[j, d]:
                        same = False
                        break
                if same:
                    out.append((min(i, j), max(i, j)))
    res = np.empty((len(out), 2), dtype=np.int64)
    for k in range(len(out)):
        res[k, 0] = out[k][0]
        res[k, 1] = out[k][1]
    return res


@njit(cache=True)
def _face_parity(S, q, k):
    """Parity (+1/-1) of the permutation from S[q]'s order to (sorted face opposite k, S[q, k])."""
    D1 = S.shape[1]
    order = np.empty(D1, dtype=np.int64)
    m = 0
    for a in range(D1):
        if a != k:
            order[m] = S[q, a]
            m += 1
    # insertion sort of the face, counting swaps
    swaps = 0
    for a in range(1, D1 - 1):
        b = a
        while b > 0 and order[b - 1] > order[b]:
            t = order[b - 1]
            order[b - 1] = order[b]
            order[b] = t
            swaps += 1
            b -= 1
    order[D1 - 1] = S[q, k]
    # parity of the permutation S[q] -> order: count inversions of positions
    pos = np.empty(D1, dtype=np.int64)
    for a in range(D1):
        for b in range(D1):
            if S[q, b] == order[a]:
                pos[a] = b
    inv = 0
    for a in range(D1):
        for b in range(a + 1, D1):
            if pos[a] > pos[b]:
                inv += 1
    return 1.0 if inv % 2 == 0 else -1.0


@njit(cache=True)
def flat_orientations(P, S, nbr, flat):
    """Orientation (+1/-1 in the vertex order of S) for flat simplices, 0 elsewhere.

    Two simplices T, T' sharing a face F lie on opposite sides of it, so with eps the parity of
    putting each into the order (sorted F, opposite vertex), sign(T) eps_T = -sign(T') eps_T'.
    Signs spread from the non-flat simplices (whose sign is that of their determinant) through
    chains of flat ones.
    """
    M, D1 = S.shape
    D = D1 - 1
    sign = np.zeros(M)
    known = np.zeros(M, dtype=np.bool_)
    for q in range(M):
        if not flat[q]:
            p0 = P[S[q, 0]]
            if D == 3:
                a = P[S[q, 1]] - p0
                b = P[S[q, 2]] - p0
                c = P[S[q, 3]] - p0
                det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) \
                    + a[2] * (b[0] * c[1] - b[1] * c[0])
            else:
                a = P[S[q, 1]] - p0
                b = P[S[q, 2]] - p0
                det = a[0] * b[1] - a[1] * b[0]
            sign[q] = 1.0 if det > 0 else -1.0
            known[q] = True
    changed = True
    while changed:
        changed = False
        for q in range(M):
            if known[q]:
                continue
            for k in range(D1):
                t = nbr[q, k]
                if t < 0 or not known[t]:
                    continue
                kt = -1
                for a in range(D1):
                    if nbr[t, a] == q:
                        kt = a
                        break
                if kt < 0:
                    continue
                sign[q] = -sign[t] * _face_parity(S, t, kt) * _face_parity(S, q, k)
                known[q] = True
                changed = True
                break
    out = np.zeros(M)
    for q in range(M):
        if flat[q]:
            out[q] = sign[q]
    return out


@njit(cache=True, parallel=True)
def linear_gradients(P, S, f):
    """Gradient of the linear interpolant of vertex values f in each simplex: (M, D).

    grad f = sum_k f_k (dV/dp_k) / V  (seed eq. 7.5); NaN for flat simplices.
    """
    M, D1 = S.shape
    D = D1 - 1
    out = np.empty((M, D))
    for q in prange(M):
        if D == 3:
            (ax, ay, az, bx, by, bz, cx, cy, cz, bcx, bcy, bcz, cax, cay, caz, abx, aby, abz,
             det) = _tet(P, S, q)
            lmax = max(ax * ax + ay * ay + az * az, bx * bx + by * by + bz * bz,
                       cx * cx + cy * cy + cz * cz)
            if abs(det) <= FLAT_TOL * lmax ** 1.5:
                for k in range(3):
                    out[q, k] = np.nan
                continue
            f0 = f[S[q, 0]]
            d1 = (f[S[q, 1]] - f0) / det
            d2 = (f[S[q, 2]] - f0) / det
            d3 = (f[S[q, 3]] - f0) / det
            out[q, 0] = d1 * bcx + d2 * cax + d3 * abx
            out[q, 1] = d1 * bcy + d2 * cay + d3 * aby
            out[q, 2] = d1 * bcz + d2 * caz + d3 * abz
        else:
            p0 = P[S[q, 0]]
            a = P[S[q, 1]] - p0
            b = P[S[q, 2]] - p0
            det = a[0] * b[1] - a[1] * b[0]
            if abs(det) <= FLAT_TOL * max(a @ a, b @ b):
                out[q, 0] = np.nan
                out[q, 1] = np.nan
                continue
            f0 = f[S[q, 0]]
            d1 = (f[S[q, 1]] - f0) / det
            d2 = (f[S[q, 2]] - f0) / det
            out[q, 0] = d1 * b[1] - d2 * a[1]
            out[q, 1] = -d1 * b[0] + d2 * a[0]
    return out


@njit(cache=True)
def barycentric(P, S, q, x, out):
    """Barycentric coordinates of point x in simplex q, written to out (D+1,).

    Returns False (and leaves out undefined) if the simplex is flat.
    """
    D = P.shape[1]
    i0 = S[q, 0]
    if D == 3:
        (ax, ay, az, bx, by, bz, cx, cy, cz, bcx, bcy, bcz, cax, cay, caz, abx, aby, abz,
         det) = _tet(P, S, q)
        lmax = max(ax * ax + ay * ay + az * az, bx * bx + by * by + bz * bz,
                   cx * cx + cy * cy + cz * cz)
        if abs(det) <= FLAT_TOL * lmax ** 1.5:
            return False
        rx, ry, rz = x[0] - P[i0, 0], x[1] - P[i0, 1], x[2] - P[i0, 2]
        out[1] = (bcx * rx + bcy * ry + bcz * rz) / det
        out[2] = (cax * rx + cay * ry + caz * rz) / det
        out[3] = (abx * rx + aby * ry + abz * rz) / det
        out[0] = 1.0 - out[1] - out[2] - out[3]
    else:
        i1, i2 = S[q, 1], S[q, 2]
        ax, ay = P[i1, 0] - P[i0, 0], P[i1, 1] - P[i0, 1]
        bx, by = P[i2, 0] - P[i0, 0], P[i2, 1] - P[i0, 1]
        det = ax * by - ay * bx
        if abs(det) <= FLAT_TOL * max(ax * ax + ay * ay, bx * bx + by * by):
            return False
        r0 = x[0] - P[i0, 0]
        r1 = x[1] - P[i0, 1]
        out[1] = (by * r0 - bx * r1) / det
        out[2] = (-ay * r0 + ax * r1) / det
        out[0] = 1.0 - out[1] - out[2]
    return True


@njit(cache=True, parallel=True)
def _cospherical_flags(P, S, nbr, cen, r2, flat, rtol, atol):
    """flags[s, k]: non-flat s and its non-flat neighbour t = nbr[s, k] (t > s) share a sphere."""
    M, D1 = S.shape
    out = np.zeros((M, D1), dtype=np.bool_)
    for s in prange(M):
        if flat[s]:
            continue
        for k in range(D1):
            t = nbr[s, k]
            if t <= s or flat[t]:
                continue
            out[s, k] = _same_sphere(P, S, cen, r2, s, t, rtol, atol)
    return out


@njit(cache=True)
def _same_sphere(P, S, cen, r2, s, t, rtol, atol):
    """Do the circumspheres of non-flat simplices s and t coincide (to the tolerance)?

    Tolerance in units of s's longest edge, not of its sphere, so that slivers with huge
    circumspheres (open hulls) are not merged; ``atol`` is an absolute length on top.
    """
    D1 = S.shape[1]
    D = D1 - 1
    dc = 0.0
    for j in range(D):
        dc += (cen[s, j] - cen[t, j]) ** 2
    dc = np.sqrt(dc)
    dr = abs(np.sqrt(r2[s]) - np.sqrt(r2[t]))
    # every edge is a chord of s's sphere, so the tolerance is at most rtol 2 R + atol:
    # reject on that first (almost every pair), without the edges
    loose = rtol * 2.000001 * np.sqrt(r2[s]) + atol
    if dc > loose or dr > loose:
        return False
    l2 = 0.0
    for a in range(D1):
        for b in range(a + 1, D1):
            e = 0.0
            for j in range(D):
                e += (P[S[s, a], j] - P[S[s, b], j]) ** 2
            l2 = max(l2, e)
    tol = rtol * np.sqrt(l2) + atol
    return dc <= tol and dr <= tol


@njit(cache=True)
def _pairs_across_flat(P, S, cen, r2, cluster, nb_flat, nb_other, rtol, atol):
    """Among non-flat simplices touching the same cluster of flat simplices, pairs with one
    sphere. cluster/nb_flat/nb_other: (flat simplex, non-flat neighbour) list sorted by the
    flat simplex's cluster id."""
    out_s = []
    out_t = []
    m = cluster.size
    i = 0
    while i < m:
        j = i
        while j < m and cluster[j] == cluster[i]:
            j += 1
        for a in range(i, j):
            for b in range(a + 1, j):
                sa, sb = nb_other[a], nb_other[b]
                if sa != sb and _same_sphere(P, S, cen, r2, sa, sb, rtol, atol):
                    out_s.append(min(sa, sb))
                    out_t.append(max(sa, sb))
        i = j
    res = np.empty((len(out_s), 2), dtype=np.int64)
    for q in range(len(out_s)):
        res[q, 0] = out_s[q]
        res[q, 1] = out_t[q]
    return res


def cospherical_pairs(P, S, nbr, cen, r2, flat, rtol, atol=0.0):
    """Pairs (s, t) of non-flat simplices of one Delaunay polytope (a common circumsphere).

    Adjacent non-flat simplices are paired when their spheres coincide to
    rtol * (longest edge) + atol. Flat simplices (zero volume, from Qhull's triangulated output
    of cospherical input) never join a polytope themselves: they lie on a polytope's faces or
    inside it, so the non-flat simplices around one cluster of adjacent flat ones are paired
    when their spheres coincide. Returns an (K, 2) int64 array (K = 0 in general position).
    """
    flags = _cospherical_flags(P, S, nbr, cen, r2, flat, rtol, atol)
    s, k = np.nonzero(flags)
    direct = np.stack([s, nbr[s, k]], axis=1).astype(np.int64)
    if not flat.any():
        return direct
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    fs, fk = np.nonzero(flat[:, None] & (nbr >= 0))
    ft = nbr[fs, fk]
    ff = flat[ft]
    M = len(S)
    g = coo_matrix((np.ones(ff.sum()), (fs[ff], ft[ff])), shape=(M, M))
    _, comp = connected_components(g, directed=False)
    a, b = fs[~ff], ft[~ff]           # flat simplex a touches non-flat simplex b
    order = np.argsort(comp[a], kind="stable")
    across = _pairs_across_flat(P, S, cen, r2, comp[a][order], a[order], b[order], rtol, atol)
    return np.concatenate([direct, across])
