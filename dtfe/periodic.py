"""Periodic Delaunay tessellations from ghost images, with a verified margin.

The tessellation of a periodic box [0, L)^D is the Delaunay tessellation of all periodic
images of the particles. We tessellate the originals plus a finite set of ghost images and
keep the simplices that touch an original. Such a simplex is correct if and only if no periodic
image of any particle lies strictly inside its circumsphere. This module makes sure that holds
for every kept simplex:

1. Initial ghosts. Each face of the box carries a margin field sampled on a grid of probes
   (about one per mean spacing): margin(y) = distance from the probe y to its k-th nearest
   particle (k = 12 in 2D, 24 in 3D). Images within that margin of the face are added. In a
   uniform region this is a layer ~1.8 spacings thick; next to a void it reaches across the
   void to the first particles that bound it.
2. Check. A circumsphere that leaves the box by less than the margin along every face it
   crosses holds only points whose images are all present, so it is empty (it is a sphere of
   their Delaunay tessellation). The margin here is local: the smallest margin among the
   probe cells under the sphere's footprint on that face (beyond face d the images present
   reach depth margin(cell) in each cell's column, and an image beyond two faces at once is
   present when its original is within the margin of both). For every other simplex that
   touches an original, the periodic k-d tree of the originals gives the nearest particle to
   the sphere's centre by minimum-image distance. The sphere is empty of every periodic
   image exactly when that distance is at least R (for any R, since no image is closer than
   the minimum image).
3. Repair. The nearest image inside an offending sphere is the one the check asks for (the
   deepest missing one, as in incremental Delaunay insertion). Those images are added and only
   the offending region is re-tessellated: the vertices of the offending simplices and of their
   neighbours, plus the added images, are tessellated on their own, and the new simplices that
   touch an original, lie in the offending region and pass the same emptiness check replace
   the offending ones. A new simplex whose sphere holds a particle the region lacks pulls that
   particle (or image) into the region; rounds repeat until every new simplex passes. By the
   Bowyer-Watson argument, simplices whose spheres contain no missing image stay Delaunay.
4. Closure. The kept simplices must tile the torus: sum over simplices of V_s times the number
   of original vertices equals (D+1) times the box volume to round-off. If the local repair
   fails that test (or a sphere is too large for a minimum-image query, R >= L/2), the whole set
   is re-tessellated with every image found so far, and the check repeats. If a full
   rebuild passes the check and still does not close, every image within a uniform margin
   (1/8 of the box, doubled while needed, up to 1/2) is added: the plain reference.

Images to start from. A caller that tessellates the same particles again after a small
move (the hydro step) can pass the images the last tessellation used (``image_mask``: per
particle a bit per shift code): they are added to the initial ghosts, so the check finds
(almost) nothing to repair. The simplices do not depend on the starting set (every kept
simplex passes the exact emptiness test, and the Delaunay tessellation is unique up to the
split of degenerate cells, which the polytopes absorb); their order, and so the round-off
of sums over them, does.

The result is independent of where the seam lies: shifting all particles by a constant and
wrapping gives the same simplices (in terms of originals and image shifts).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from . import arrays, backends
from .geometry import coincident_vertices, simplex_geometry
from .topology import match_faces, polytope_labels, polytope_vertex_shares

_INSIDE = 1.0 - 1e-9      # "strictly inside" a circumsphere, relative to its radius
KTH_PER_2D = 6            # margin probe neighbour rank k = KTH_PER_2D * 2^(D-1) (tuned, see README)
USE_RING = False          # add the offending simplices' neighbours to the first repair region
JITTER = 1e-11            # relative offset of ghost images (see _ImageSet.positions)
PERTURB = 1e-9            # relative symbolic-perturbation offset of every particle (idem)
OFFSET_TOL = 4.0 * (JITTER + PERTURB)   # lengths (in units of L) treated as "on the sphere"


def _hash_unit(k):
    """Deterministic pseudo-random numbers in [-0.5, 0.5) from uint64 keys (splitmix64)."""
    return (_hash_unit_bits(k) >> np.uint64(11)).astype(np.float64) / 2.0**53 - 0.5


@dataclass
class PeriodicResult:
    vertices: np.ndarray     # (n_all, D) originals first, then ghost images
    origin: np.ndarray       # (n_all,) index of the original each vertex is an image of
    shift: np.ndarray        # (n_all, D) integer image shift (vertex = original + shift * L)
    simplices: np.ndarray    # (M, D+1) kept simplices (touching an original)
    neighbors: np.ndarray    # (M, D+1) neighbour table within the kept set (-1: none kept)
    volumes: np.ndarray      # (M,) simplex volumes
    labels: np.ndarray       # (M,) Delaunay polytope of each simplex (see dtfe.topology)
    stats: dict = field(default_factory=dict)


def _shift_codes(D):
    """All 3^D integer shifts in {-1, 0, 1}^D; code c = sum_d (k_d + 1) 3^d."""
    k = np.array(np.meshgrid(*[[-1, 0, 1]] * D, indexing="ij")).reshape(D, -1).T
    codes = ((k + 1) * 3 ** np.arange(D)).sum(axis=1)
    order = np.argsort(codes)
    return k[order]


def _face_margins(x, box, tree, kth, nprobe):
    """Margin field per axis on an nprobe^(D-1) grid over the face x_d = 0 (= x_d = L).

    margin(y) = distance from the probe y to its kth-nearest particle: a few spacings in a
    uniform region, and just across the void to the first layer of particles next to one.
    """
    D = x.shape[1]
    fields = []
    for d in range(D):
        other = [a for a in range(D) if a != d]
        g = [(np.arange(nprobe) + 0.5) / nprobe * box[a] for a in other]
        Y = np.stack(np.meshgrid(*g, indexing="ij"), axis=-1).reshape(-1, D - 1)
        probes = np.zeros((len(Y), D))
        probes[:, other] = Y
        r, _ = tree.query(probes, k=kth)
        m = r[:, -1].reshape([nprobe] * (D - 1))
        fields.append(np.minimum(m, box[d]))
    return fields


@njit(cache=True)
def _beyond_margins(cen, R, box, F, nprobe):
    """Spheres that leave the box, along some face d, by at least the smallest margin of face
    d's probe cells under the sphere's footprint (module docstring, step 2): the ones to
    check. F[d] is face d's margin field as (nprobe, nprobe^(D-2)), over the other axes in
    increasing order; the footprint is widened by 1e-9 of a cell against round-off."""
    m, D = cen.shape
    out = np.zeros(m, dtype=np.bool_)
    lo = np.zeros(2, dtype=np.int64)
    hi = np.zeros(2, dtype=np.int64)
    for s in range(m):
        r = R[s]
        for d in range(D):
            over = max(r - cen[s, d], cen[s, d] + r - box[d])
            if over <= 0.0:
                continue
            k = 0
            for a in range(D):
                if a == d:
                    continue
                u0 = (cen[s, a] - r) / box[a] * nprobe - 1e-9
                u1 = (cen[s, a] + r) / box[a] * nprobe + 1e-9
                lo[k] = np.int64(np.floor(u0))
                hi[k] = np.int64(np.floor(u1))
                if hi[k] - lo[k] + 1 >= nprobe:
                    lo[k], hi[k] = 0, nprobe - 1
                k += 1
            if D == 2:
                lo[1], hi[1] = 0, 0
            mf = np.inf
            for i in range(lo[0], hi[0] + 1):
                for j in range(lo[1], hi[1] + 1):
                    v = F[d, i % nprobe, j % F.shape[2]]
                    if v < mf:
                        mf = v
            if over >= mf * (1.0 - 1e-12):
                out[s] = True
                break
    return out


def _initial_images(x, box, fields, nprobe):
    """Ghost images (original index, shift) within the face margin fields."""
    n, D = x.shape
    shifts = _shift_codes(D)
    lo = np.zeros((n, D), dtype=bool)   # near x_d = 0: its image with k_d = +1 lands above L
    hi = np.zeros((n, D), dtype=bool)   # near x_d = L: its image with k_d = -1 lands below 0
    for d in range(D):
        other = [a for a in range(D) if a != d]
        cell = tuple(np.minimum((x[:, a] / box[a] * nprobe).astype(np.int64), nprobe - 1)
                     for a in other)
        m = fields[d][cell]
        lo[:, d] = x[:, d] < m
        hi[:, d] = box[d] - x[:, d] < m
    orig, code = [], []
    for c, k in enumerate(shifts):
        if not k.any():
            continue
        sel = np.ones(n, dtype=bool)
        for d in range(D):
            if k[d] == 1:
                sel &= lo[:, d]
            elif k[d] == -1:
                sel &= hi[:, d]
        idx = np.flatnonzero(sel)
        orig.append(idx)
        code.append(np.full(idx.size, c))
    return np.concatenate(orig), np.concatenate(code), shifts


class _ImageSet:
    """The growing set of vertices: originals then ghost images, keyed by (original, shift).

    ``slot[orig * ncode + code]`` is the vertex index of a present image (-1: absent), so
    membership and look-up are O(1); the exact and the jittered positions are kept and
    extended as images are added (vertices are only ever appended).
    """

    def __init__(self, x, box, shifts):
        self.x, self.box, self.shifts = x, box, shifts
        self.n, self.D = x.shape
        self.ncode = len(shifts)
        self.zero = self.ncode // 2
        self.orig = np.arange(self.n)
        self.code = np.full(self.n, self.zero)
        self.slot = np.full(self.n * self.ncode, -1, dtype=np.int64)
        self.slot[self.orig * self.ncode + self.code] = self.orig
        self._exact = self._place(self.orig, self.code, False)
        self._jitter = self._place(self.orig, self.code, True)

    def add(self, orig, code):
        """Add images (original, shift code) not yet present; returns how many were new."""
        key = np.asarray(orig, dtype=np.int64) * self.ncode + code
        new = arrays.unique(key[self.slot[key] < 0])
        if new.size:
            o, c = new // self.ncode, new % self.ncode
            self.slot[new] = self.orig.size + np.arange(new.size)
            self.orig = np.concatenate([self.orig, o])
            self.code = np.concatenate([self.code, c])
            self._exact = np.concatenate([self._exact, self._place(o, c, False)])
            self._jitter = np.concatenate([self._jitter, self._place(o, c, True)])
        return new.size

    def codes_of(self, k):
        return ((k + 1) * 3 ** np.arange(self.D)).sum(axis=1)

    def present(self, orig, code):
        return self.slot[orig * self.ncode + code] >= 0

    def index_of(self, orig, code):
        """Vertex indices of present images."""
        return self.slot[orig * self.ncode + code]

    def positions(self, jitter=False):
        """Vertex positions: exact images, or (``jitter``) the offset positions given to Qhull.

        Qhull gets every particle moved by a deterministic offset of ~PERTURB * L that is the
        same for all images of a particle (a symbolic perturbation: degenerate input such as a
        lattice gets one generic triangulation, identical in every periodic copy, so each copy
        of a degenerate cell is split the same way), and the ghosts a further ~JITTER * L that
        differs between images (measured here, Qhull takes 1.5-2x longer on a set containing
        exact translates of its own points). All geometry (volumes, gradients, spheres) uses
        the exact images; the connectivity is that of the exact set unless five points are
        cospherical to ~1e-9 L, when both choices are Delaunay to that precision.
        """
        return self._jitter if jitter else self._exact

    def _place(self, orig, code, jitter):
        p = self.x[orig] + self.shifts[code] * self.box
        if not jitter:
            return p
        own = orig.astype(np.uint64)
        g = code != self.zero
        key = (orig[g] * self.ncode + code[g]).astype(np.uint64)
        for d in range(self.D):
            p[:, d] += PERTURB * self.box[d] * _hash_unit(own * np.uint64(2 * self.D) + np.uint64(d))
            p[g, d] += JITTER * self.box[d] * _hash_unit(key * np.uint64(self.D) + np.uint64(d))
        return p


def _closure_error(vol, simplices, n, box, labels=None):
    """Relative error of the summed contiguous volumes of the originals against (D+1) V_box.

    With Delaunay polytopes (degenerate input) the shares are per polytope (dtfe.topology),
    since different periodic copies of a degenerate cell may be split differently.
    """
    D = simplices.shape[1] - 1
    if labels is None:
        total = (vol * (simplices < n).sum(axis=1)).sum()
    else:
        v, share = polytope_vertex_shares(simplices, vol, labels)
        total = share[v < n].sum()
    ref = (D + 1) * np.prod(box)
    return abs(total - ref) / ref


def image_mask(res: PeriodicResult, n: int) -> np.ndarray:
    """(n,) int32: bit c of particle i set if its image with shift code c (_shift_codes) is a
    vertex of a kept simplex: the images to start the next tessellation from."""
    D = res.vertices.shape[1]
    g = arrays.unique(res.simplices[res.simplices >= n])
    code = ((res.shift[g] + 1) * 3 ** np.arange(D)).sum(axis=1)
    mask = np.zeros(n, dtype=np.int32)
    np.bitwise_or.at(mask, res.origin[g], (np.int32(1) << code).astype(np.int32))
    return mask


def mask_images(mask, D: int):
    """(original, shift code) pairs of an image mask (the inverse of image_mask)."""
    mask = np.asarray(mask)
    some = np.flatnonzero(mask)                  # most particles have no image
    row, code = np.nonzero((mask[some, None] >> np.arange(3 ** D)) & 1)
    return some[row].astype(np.int64), code.astype(np.int64)


def periodic_tessellation(x, box, backend="qhull", nprobe=None, max_rounds=40,
                          images=None) -> PeriodicResult:
    """Periodic Delaunay tessellation of particles x in [0, box)^D (see module docstring).

    ``images``: an (n,) image mask (``image_mask`` of an earlier tessellation of the same
    particles) whose images are added to the initial ghosts."""
    n, D = x.shape
    tree = cKDTree(x, boxsize=box)
    if nprobe is None:
        nprobe = int(np.clip(round(n ** (1.0 / D)), 2, 128))
    kth = min(int(KTH_PER_2D * 2 ** (D - 1)), n)
    fields = _face_margins(x, box, tree, kth, nprobe)
    m_min = min(f.min() for f in fields)
    F = np.stack([f.reshape(nprobe, -1) for f in fields])   # (D, nprobe, nprobe^(D-2))
    g_orig, g_code, shifts = _initial_images(x, box, fields, nprobe)
    imgs = _ImageSet(x, box, shifts)
    imgs.add(g_orig, g_code)
    if images is not None:
        mask = np.asarray(images)
        if mask.shape != (n,) or not np.issubdtype(mask.dtype, np.integer):
            raise ValueError(f"images must be an integer mask with one entry per particle "
                             f"({n}); got shape {mask.shape}, dtype {mask.dtype}")
        imgs.add(*mask_images(mask, D))
    stats = {"initial_ghosts": int(imgs.orig.size - n), "rebuilds": 0, "repair_rounds": 0}
    wide = 0.0   # uniform fallback margin (see the closure failure below)

    while True:
        pts = imgs.positions()
        t0 = time.perf_counter()
        tri = backends.triangulate(imgs.positions(jitter=True), backend)
        stats["time_tessellate"] = stats.get("time_tessellate", 0.0) + time.perf_counter() - t0
        if len(tri.dropped):
            backends.raise_dropped(tri.dropped, pts, imgs.orig)
        S, nbr = tri.simplices, tri.neighbors
        # the particles are distinct (checked exactly); an image x_j + k L can still equal
        # a particle by round-off when the two are within an ulp of L across the seam
        same = coincident_vertices(pts, S)     # Qhull saw them apart by the perturbation
        if len(same):
            _raise_periodic_duplicates(same, imgs.orig)
        vol, cen, r2, flat = simplex_geometry(pts, S)
        touches = (S < n).any(axis=1)
        R = np.sqrt(r2)
        with np.errstate(invalid="ignore"):
            outside = ((cen - R[:, None] < -m_min) | (cen + R[:, None] > box + m_min)).any(axis=1)
        cand = np.flatnonzero(touches & outside & ~flat)
        cand = cand[_beyond_margins(cen[cand], R[cand], box, F, nprobe)]
        stats["checked_spheres"] = stats.get("checked_spheres", 0) + int(cand.size)
        inside, j1, k1 = _nearest_inside(tree, x, box, cen[cand], R[cand])
        code = imgs.codes_of(k1)
        # a present vertex strictly inside a sphere of its own Delaunay tessellation can only be
        # round-off at a near-degenerate configuration; only missing images count
        asks = inside & ~imgs.present(j1, code)
        if not asks.any():
            try:
                return _finish(pts, imgs, S, nbr, touches, (vol, cen, r2, flat), n, box, stats)
            except _NotClosed:
                # the check passed but the cells do not tile the torus (seen once, next to a
                # void at a box corner in a 1e4-contrast ISM box): fall back to the plain
                # reference, every image within a uniform margin, widened until it closes
                wide = max(2.0 * wide, 0.125 * box.min())
                if wide > 0.5 * box.min():
                    raise
                stats["widened_margin"] = wide / box.min()
                imgs.add(*_initial_images(x, box, [np.full((nprobe,) * (D - 1), wide)] * D,
                                          nprobe)[:2])
                continue
        dirty = cand[asks]
        stats["dirty"] = stats.get("dirty", 0) + int(dirty.size)
        t0 = time.perf_counter()
        try:
            repaired = _repair(x, box, tree, imgs, pts, S, nbr, (vol, cen, r2, flat), touches,
                               dirty, j1[asks], code[asks], backend, max_rounds, stats)
        except _NotClosed:
            repaired = None
        stats["time_repair"] = stats.get("time_repair", 0.0) + time.perf_counter() - t0
        if repaired is not None:
            return repaired
        # the local repair did not close: re-tessellate everything with the images found
        stats["rebuilds"] += 1


def _nearest_inside(tree, x, box, centres, radii, strict=True):
    """For each sphere: is any periodic image strictly inside, and which is the nearest.

    Returns (inside, original, shift): the nearest particle to the centre by minimum-image
    distance and the shift of that image. This decides emptiness exactly for any radius.
    An inside image more than one box away means the set is far too sparse for its box:
    with ``strict`` that raises, otherwise such spheres come back with shift None-like
    marker (inside True, shift clipped) and the caller treats them as artefacts.
    """
    d1, j1 = tree.query(np.mod(centres, box), k=1)
    j1 = np.asarray(j1, dtype=np.int64).reshape(-1)
    # "strictly inside": by more than round-off and more than Qhull's input offsets
    tol = np.maximum(radii * (1.0 - _INSIDE), OFFSET_TOL * box.max())
    inside = np.asarray(d1).reshape(-1) < radii - tol
    k1 = np.rint((centres - x[j1]) / box).astype(np.int64)
    far = inside & (np.abs(k1) > 1).any(axis=1)
    if strict and far.any():
        raise ValueError("a Delaunay sphere reaches beyond the nearest periodic images: "
                         f"too few particles ({len(x)}) for a periodic tessellation in this box")
    k1[~inside] = 0
    k1 = np.clip(k1, -1, 1)
    return (inside, j1, k1) if strict else (inside, j1, k1, far)


def _finish(pts, imgs, S, nbr, keep, geom, n, box, stats):
    """Restrict to the kept simplices (grown to whole Delaunay polytopes), renumbered."""
    vol, cen, r2, flat = geom
    labels, merged = polytope_labels(pts, S, nbr, cen, r2, flat, atol=OFFSET_TOL * box.max())
    if merged:
        hit = np.zeros(len(S), dtype=bool)
        hit[labels[keep]] = True
        keep = hit[labels]
    idx = np.flatnonzero(keep)
    new = np.full(len(S), -1, dtype=np.int64)
    new[idx] = np.arange(idx.size)
    nb2 = np.where(nbr[idx] >= 0, new[np.maximum(nbr[idx], 0)], -1)
    # a polytope's label is its smallest simplex index, which is kept with it
    return _result(pts, imgs, S[idx], nb2, vol[idx], new[labels[idx]], n, box, stats, merged)


class _NotClosed(ValueError):
    """The kept simplices do not tile the torus."""


def _result(pts, imgs, S, nbr, vol, labels, n, box, stats, merged=1):
    # without merged polytopes every simplex is its own: the plain sum (no share gathers)
    err = _closure_error(vol, S, n, box, labels if merged else None)
    stats["closure_error"] = float(err)
    stats["ghosts"] = int(imgs.orig.size - n)
    if err > 1e-8:
        raise _NotClosed(f"the periodic tessellation of {n} particles does not tile the box "
                         f"(relative volume error {err:.2e}): too few particles for a periodic "
                         "tessellation in this box (images beyond the neighbouring boxes would "
                         "be needed); use more particles. If the set is large, please report it.")
    return PeriodicResult(vertices=pts, origin=imgs.orig.copy(),
                          shift=imgs.shifts[imgs.code].copy(), simplices=S, neighbors=nbr,
                          volumes=vol, labels=labels, stats=stats)


def _repair(x, box, tree, imgs, pts, S, nbr, geom, touches, dirty, seed_o, seed_c,
            backend, max_rounds, stats):
    """Re-tessellate only the region of the offending simplices; None if it does not close.

    Every candidate simplex that passes the exact emptiness test is a true periodic Delaunay
    simplex, so passing candidates accumulate over rounds; each round re-tessellates only the
    neighbourhood of the candidates that still fail, with the images and particles their
    spheres asked for. The repair is complete when the clean and accepted simplices tile the
    torus (closure test), which is exact because true Delaunay simplices never overlap.
    """
    from .locate import OUTSIDE, UNKNOWN, locate
    n, D = x.shape
    vol, cen, r2, flat = geom
    nbefore = imgs.orig.size
    imgs.add(seed_o, seed_c)
    clean = touches.copy()
    clean[dirty] = False
    clean_idx = np.flatnonzero(clean)
    # candidates equal to a clean simplex have their centroid inside it and are filtered out
    # by the cavity test below; only repeats of already accepted ones need a key test
    have_keys = _simplex_keys(np.empty((0, D + 1), dtype=np.int64))
    total = (vol[clean_idx] * (S[clean_idx] < n).sum(axis=1)).sum()
    target = (D + 1) * np.prod(box)
    v2s = np.zeros(len(pts), dtype=np.int64)
    v2s[S.ravel()] = np.repeat(np.arange(len(S)), D + 1)
    max_steps = 1024
    clean_hash = None
    ring = nbr[dirty].ravel() if USE_RING else np.empty(0, dtype=np.int64)
    region = arrays.unique(np.concatenate([S[dirty].ravel(), S[ring[ring >= 0]].ravel(),
                                       np.arange(nbefore, imgs.orig.size)]))
    accepted, acc_vol, acc_cen, acc_r2 = [], [], [], []
    closed = False
    for _ in range(max_rounds):
        stats["repair_rounds"] += 1
        stats.setdefault("region_sizes", []).append(int(region.size))
        allpts = imgs.positions()
        local = backends.triangulate(imgs.positions(jitter=True)[region], backend)
        if len(local.dropped):
            backends.raise_dropped(region[local.dropped], allpts, imgs.orig)
        LS = region[local.simplices]
        cand = np.flatnonzero((LS < n).any(axis=1))
        # only candidates in the offending region: centroid not inside a clean simplex
        cg = allpts[LS[cand]].mean(axis=1)
        # walk from a simplex at one of the candidate's originals (every candidate has one)
        first = LS[cand][np.arange(cand.size), np.argmax(LS[cand] < n, axis=1)]
        where, _ = locate(pts, S, nbr, cg, v2s[first], max_steps)
        undecided = where == UNKNOWN
        if undecided.any():
            # the walk could not decide (round-off in thin void simplices): keep those
            # candidates unless they repeat a clean simplex
            u = cand[undecided]
            if clean_hash is None:
                clean_hash = np.sort(_simplex_hash(S[clean_idx]))
            h = _simplex_hash(LS[u])
            pos = np.minimum(np.searchsorted(clean_hash, h), clean_hash.size - 1)
            rep = clean_hash[pos] == h
            where[np.flatnonzero(undecided)[rep]] = clean_idx[0] if clean_idx.size else 0
            where[np.flatnonzero(undecided)[~rep]] = OUTSIDE
        cand = cand[(where < 0) | ~clean[np.maximum(where, 0)]]
        if len(have_keys):
            cand = cand[~np.isin(_simplex_keys(LS[cand]), have_keys)]
        cv, cc, cr2, cflat = simplex_geometry(allpts, LS[cand])
        cand, cv, cc, cr2 = cand[~cflat], cv[~cflat], cc[~cflat], cr2[~cflat]
        cR = np.sqrt(cr2)
        inside, j1, k1, far = _nearest_inside(tree, x, box, cc, cR, strict=False)
        ok = ~inside
        accepted.append(LS[cand[ok]])
        acc_vol.append(cv[ok])
        acc_cen.append(cc[ok])
        acc_r2.append(cr2[ok])
        have_keys = np.concatenate([have_keys, _simplex_keys(LS[cand[ok]])])
        total += (cv[ok] * (LS[cand[ok]] < n).sum(axis=1)).sum()
        if abs(total - target) <= 1e-9 * target:
            closed = True
            break
        fix = inside & ~far
        if not fix.any():
            break
        fo, fc = j1[fix], imgs.codes_of(k1[fix])
        have = imgs.present(fo, fc)
        nimg = imgs.orig.size
        imgs.add(fo[~have], fc[~have])
        # next region: the failing candidates, their neighbours in this local tessellation,
        # the particles and images their spheres asked for
        bad = cand[fix]
        lnb = local.neighbors[bad].ravel()
        region = arrays.unique(np.concatenate([LS[bad].ravel(), LS[lnb[lnb >= 0]].ravel(),
                                           imgs.index_of(fo[have], fc[have]),
                                           np.arange(nimg, imgs.orig.size)]))
    stats["repair_added"] = int(imgs.orig.size - nbefore)
    if not closed:
        stats["failed_repairs"] = stats.get("failed_repairs", 0) + 1
        return None
    final_pts = imgs.positions()
    acc = np.concatenate(accepted)
    S_final = np.concatenate([S[clean_idx], acc])
    v_final = np.concatenate([vol[clean_idx], np.concatenate(acc_vol)])
    # neighbours: keep Qhull's between clean simplices, match the remaining faces
    new = np.full(len(S), -1, dtype=np.int64)
    new[clean_idx] = np.arange(clean_idx.size)
    nb = np.where(nbr[clean_idx] >= 0, new[np.maximum(nbr[clean_idx], 0)], -1)
    nb_final = np.concatenate([nb, np.full(acc.shape, -1, dtype=np.int64)])
    open_rows, open_k = np.nonzero(nb_final < 0)
    nb_final[open_rows, open_k] = match_faces(S_final, open_rows, open_k)
    c_final = np.concatenate([cen[clean_idx]] + acc_cen)
    r2_final = np.concatenate([r2[clean_idx]] + acc_r2)
    f_final = np.concatenate([flat[clean_idx], np.zeros(acc.shape[0], dtype=bool)])
    labels, merged = polytope_labels(final_pts, S_final, nb_final, c_final, r2_final, f_final,
                                     atol=OFFSET_TOL * box.max())
    return _result(final_pts, imgs, S_final, nb_final, v_final, labels, n, box, stats, merged)


def _simplex_hash(S):
    """A 64-bit hash of each simplex's sorted vertex tuple (collisions ~ 1e-19 per pair)."""
    s = np.sort(S, axis=1).astype(np.uint64)
    h = np.zeros(len(s), dtype=np.uint64)
    for c in range(s.shape[1]):
        h = _hash_unit_bits(h ^ s[:, c])
    return h


def _hash_unit_bits(k):
    with np.errstate(over="ignore"):
        z = k + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def _simplex_keys(S):
    """A hashable row key for each simplex (sorted vertex tuple) as a 1D structured array."""
    s = np.sort(S, axis=1).astype(np.int64)
    return np.ascontiguousarray(s).view([("", np.int64)] * s.shape[1]).ravel()


def _raise_periodic_duplicates(dup, orig):
    from .validate import raise_duplicates
    raise_duplicates(orig[np.asarray(dup)])
