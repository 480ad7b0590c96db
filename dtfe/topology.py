"""Combinatorics of a tessellation: face adjacency and degenerate (cospherical) cells.

Degenerate input (a lattice is the classic case) has Delaunay cells that are not simplices:
a cube of a cubic lattice has 8 cospherical vertices and Qhull splits it into simplices in an
arbitrary way (some of them flat). The contiguous Voronoi volume of a vertex then depends on
that arbitrary choice. We remove the arbitrariness: simplices whose vertices lie on one common
sphere are merged into a Delaunay polytope P, and each of its k_P vertices receives the same
share (D+1) V_P / k_P of its volume. For a simplex k_P = D + 1, which is the usual rule
(each vertex gets V). The total over vertices is unchanged, so the DTFE normalisation
sum_i W_i = (D+1) V_total still holds, and a lattice gets the exact density.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from . import arrays
from .geometry import cospherical_pairs, simplex_geometry

COSPHERICAL_RTOL = 5e-11   # |d - R| in units of the simplex's longest edge


def match_faces(S: np.ndarray, rows: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """Among the faces (rows[q], opposite vertex ks[q]) of simplices S, find matching pairs.

    Returns, for each listed face, the simplex on its other side (-1 if that face has no
    partner in the list).
    """
    D1 = S.shape[1]
    keep = np.ones((len(rows), D1), dtype=bool)
    keep[np.arange(len(rows)), ks] = False
    faces = np.sort(S[rows][keep].reshape(len(rows), D1 - 1), axis=1)
    order = np.lexsort(faces.T[::-1])
    f = faces[order]
    same = (f[1:] == f[:-1]).all(axis=1)
    a, b = order[:-1][same], order[1:][same]
    out = np.full(len(rows), -1, dtype=np.int64)
    out[a] = rows[b]
    out[b] = rows[a]
    return out


def face_neighbors(S: np.ndarray) -> np.ndarray:
    """Neighbour table of a simplex list: nbr[s, k] = simplex sharing the face opposite k."""
    M, D1 = S.shape
    rows = np.repeat(np.arange(M), D1)
    ks = np.tile(np.arange(D1), M)
    return match_faces(S, rows, ks).reshape(M, D1)


def polytope_labels(points, S, nbr, cen=None, r2=None, flat=None, atol=0.0):
    """Label each simplex with its Delaunay polytope; returns (labels, n_merged_simplices).

    labels[s] == s for simplices in general position. ``n_merged_simplices`` is 0 unless the
    input has cospherical (degenerate) configurations. ``atol`` (length) widens the test for
    vertices known to be offset by that much (the ghost images of dtfe.periodic).
    """
    if cen is None:
        _, cen, r2, flat = simplex_geometry(points, S)
    pairs = cospherical_pairs(points, S, nbr, cen, r2, flat, COSPHERICAL_RTOL, atol)
    M = len(S)
    if len(pairs) == 0:
        return np.arange(M), 0
    # merge only what is connected by cospherical pairs (connected_components needs a graph)
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(M, M))
    _, lab = connected_components(g, directed=False)
    # relabel so that each polytope is named by its smallest simplex index
    first = np.full(lab.max() + 1, M, dtype=np.int64)
    np.minimum.at(first, lab, np.arange(M))
    labels = first[lab]
    return labels, int(arrays.unique(pairs).size)


def polytope_vertex_shares(S, vol, labels):
    """Volume shares for the contiguous Voronoi volume with Delaunay polytopes.

    Returns (vertex, share) arrays: vertex ``vertex[q]`` receives ``share[q]``. For a simplex in
    general position these are its D+1 vertices each with its volume V; for a polytope with
    k_P distinct vertices, each gets (D+1) V_P / k_P.
    """
    M, D1 = S.shape
    single = np.bincount(labels, minlength=M)[labels] == 1
    v1 = S[single].ravel()
    s1 = np.repeat(vol[single], D1)
    if single.all():
        return v1, s1
    multi = ~single
    lab = labels[multi]
    vp = np.bincount(lab, weights=vol[multi], minlength=M)
    key = arrays.unique(np.repeat(lab, D1) * (S.max() + 1) + S[multi].ravel())
    plab, pv = key // (S.max() + 1), key % (S.max() + 1)
    k = np.bincount(plab, minlength=M)
    share = D1 * vp[plab] / k[plab]
    return np.concatenate([v1, pv]), np.concatenate([s1, share])
