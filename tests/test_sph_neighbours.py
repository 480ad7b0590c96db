"""Neighbour search (sph.neighbours, sph.tree) against brute-force O(N^2) minimum-image search."""
import numpy as np
import pytest

import sph


def _brute(x, box):
    d = x[:, None, :] - x[None, :, :]
    if box is not None:
        d -= box * np.round(d / box)
    return d, np.sqrt((d ** 2).sum(-1))


@pytest.mark.parametrize("ndim, box", [(3, 1.0), (3, None), (2, 1.0), (3, [1.0, 0.7, 1.3])])
def test_pairs_equal_brute_force(ndim, box):
    # every unordered pair with r < 2 max(h_i, h_j), variable h, seam crossings included
    rng = np.random.default_rng(ndim)
    L = None if box is None else np.broadcast_to(np.asarray(box, float), (ndim,))
    x = rng.random((400, ndim)) * (1.0 if L is None else L)
    h = rng.uniform(0.02, 0.12, 400)
    p = sph.pairs(x, h, box=box)
    d, r = _brute(x, L)
    hm = 2 * np.maximum(h[:, None], h[None, :])
    I, J = np.nonzero((r < hm) & np.triu(np.ones_like(r, dtype=bool), 1))
    assert (p.i < p.j).all()
    got = np.lexsort((p.j, p.i))
    np.testing.assert_array_equal(p.i[got], I)
    np.testing.assert_array_equal(p.j[got], J)
    # separations x_i - x_j by the minimum image: equal to round-off of the coordinates
    np.testing.assert_allclose(p.dx[got], d[I, J], rtol=0, atol=1e-15)
    np.testing.assert_allclose(p.r[got], r[I, J], rtol=0, atol=1e-15)


@pytest.mark.parametrize("box", [1.0, None])
def test_gather_lists_equal_brute_force(box):
    rng = np.random.default_rng(12)
    x = rng.random((500, 3))
    h = rng.uniform(0.03, 0.1, 500)
    nb = sph.neighbours(x, h, box=box)
    d, r = _brute(x, None if box is None else np.ones(3))
    mask = (r < 2 * h[:, None]) & ~np.eye(500, dtype=bool)
    np.testing.assert_array_equal(nb.counts, mask.sum(1))
    I, J = np.nonzero(mask)
    owner = nb.owners()
    got = np.lexsort((nb.indices, owner))
    np.testing.assert_array_equal(owner[got], I)
    np.testing.assert_array_equal(nb.indices[got], J)
    np.testing.assert_allclose(nb.dx[got], d[I, J], rtol=0, atol=1e-15)


def test_estimate_neighbours_are_the_support_lists():
    rng = np.random.default_rng(13)
    x = rng.random((600, 3))
    est = sph.estimate(x, 1.0, box=1.0, pairs=True)
    ref = sph.neighbours(x, est.h, box=1.0)
    np.testing.assert_array_equal(est.neighbours.offsets, ref.offsets)
    a = np.lexsort((est.neighbours.indices, est.neighbours.owners()))
    b = np.lexsort((ref.indices, ref.owners()))
    np.testing.assert_array_equal(est.neighbours.indices[a], ref.indices[b])
    p = sph.pairs(x, est.h, box=1.0)
    np.testing.assert_array_equal(np.sort(est.pairs.i * 600 + est.pairs.j), np.sort(p.i * 600 + p.j))
    # a uniform set holds about N_nb = 50 particles in each support (the convention of eq. 2.6
    # with H = 2h); Poisson sets fewer, because their density estimate is biased high
    assert 35 < est.neighbours.counts.mean() + 1 < 55


@pytest.mark.parametrize("box", [1.0, None])
@pytest.mark.parametrize("ndim", [2, 3])
def test_lists_emitted_by_the_h_solve_match_the_tree_walk(box, ndim):
    """The gather lists come out of the h solve and the pairs are derived from them; both must
    equal the separate tree walks (sph.neighbours, sph.pairs) entry for entry, including
    particles whose first search radius was too short (guess 0.6 h: solved on their own)."""
    rng = np.random.default_rng(5)
    n = 1500
    x = rng.random((n, ndim))
    x[:300] = 0.45 + 0.1 * x[:300]                 # a clump: h varies by ~3x
    m = rng.uniform(0.5, 2.0, n)
    h0 = sph.estimate(x, m, box=box).h
    est = sph.estimate(x, m, box=box, h_guess=0.6 * h0, pairs=True)
    assert est.gathers.max() > 1                   # the grow-and-regather path ran
    ref = sph.neighbours(x, est.h, box=box)
    np.testing.assert_array_equal(est.neighbours.offsets, ref.offsets)
    a = np.lexsort((est.neighbours.indices, est.neighbours.owners()))
    b = np.lexsort((ref.indices, ref.owners()))
    np.testing.assert_array_equal(est.neighbours.indices[a], ref.indices[b])
    np.testing.assert_allclose(est.neighbours.dx[a], ref.dx[b], rtol=0, atol=1e-15)
    p = sph.pairs(x, est.h, box=box)
    a, b = np.lexsort((est.pairs.j, est.pairs.i)), np.lexsort((p.j, p.i))
    np.testing.assert_array_equal(est.pairs.i[a], p.i[b])
    np.testing.assert_array_equal(est.pairs.j[a], p.j[b])
    np.testing.assert_allclose(est.pairs.dx[a], p.dx[b], rtol=0, atol=1e-15)


def test_separations_minimum_image():
    x = np.array([[0.05, 0.5, 0.5], [0.95, 0.5, 0.5], [0.5, 0.5, 0.5], [0.5, 0.02, 0.97]])
    dx, r = sph.separations(x, [0, 0, 3], [1, 2, 2], box=1.0)
    np.testing.assert_allclose(dx, [[0.1, 0, 0], [-0.45, 0, 0], [0, -0.48, 0.47]], atol=1e-15)
    np.testing.assert_allclose(r, np.sqrt((dx ** 2).sum(1)), rtol=1e-15)


def test_support_beyond_half_box_is_refused():
    x = np.random.default_rng(14).random((50, 3))
    with pytest.raises(ValueError, match="exceed half the shortest box side"):
        sph.pairs(x, 0.3, box=1.0)
    with pytest.raises(ValueError, match="not finite and positive"):
        sph.neighbours(x, np.r_[np.ones(49) * 0.1, -1.0])


@pytest.mark.parametrize("ndim", [2, 3])
@pytest.mark.parametrize("offset", [1e4, 1e6])
def test_pairs_far_from_origin_at_the_support_edge(ndim, offset):
    """Node boxes are rounded to the float grid at the coordinates (1.2e-10 at 1e6), far
    coarser than the pruning slack 1e-12 R: before their half-widths were padded
    (sph.tree._node_boxes), partners placed one ulp inside the support of particles 1e4-1e6
    from the origin were missed (measured: 8-16 of 3000 per case). Same criterion as the
    tree: |dx|^2 < (2h)^2 on the same rounded coordinates."""
    rng = np.random.default_rng(3)
    n, h = 3000, 0.005
    x = rng.random((n, ndim)) + offset
    y = x.copy()
    ax = rng.integers(0, ndim, n)
    y[np.arange(n), ax] = np.nextafter(x[np.arange(n), ax] + 2 * h, -np.inf)
    z = np.vstack([x, y])
    inside = ((z[n:] - z[:n]) ** 2).sum(axis=1) < (2 * h) ** 2
    assert inside.sum() > 0.9 * n
    p = sph.pairs(z, h)
    found = np.isin(np.arange(n) * 2 * n + np.arange(n, 2 * n), p.i * 2 * n + p.j)
    np.testing.assert_array_equal(found, inside)


def test_zero_radius_query_far_from_origin():
    """The h solve's duplicate backstop (sph.smoothing.coincident) queries a radius of 1e-150;
    at 1e4 from the origin it missed partners before node boxes were padded (measured: 361
    of 500 coincident pairs found)."""
    from sph import smoothing, tree
    x = np.random.default_rng(0).random((20000, 3)) + 1e4
    x[1::40] = x[0::40]
    t = tree.build(x, None)
    rows = np.flatnonzero(t.row_orig % 40 == 1)
    found = np.sort(t.row_orig[np.array(smoothing.coincident(t, rows))], axis=1)
    assert sorted(found[:, 0].tolist()) == list(range(0, 20000, 40))
    assert (found[:, 1] == found[:, 0] + 1).all()
