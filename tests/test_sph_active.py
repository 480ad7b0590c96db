"""sph.estimate(active=A): the quantities of an active subset (individual time steps) against
the full computation (bit for bit) and the pairs touching A against a brute-force search."""
import numpy as np
import pytest

import sph
from sph import smoothing

N = 1500
CASES = [(3, 1.0), (3, None), (2, 1.0), (2, None)]
SOLVED = ("h", "rho", "f", "drho_dh", "residual", "iterations", "gathers", "converged")


def _set(ndim, box, seed=5):
    """A uniform background with a dense clump (h varies by ~3x, so inactive supports reach
    active particles that do not reach them), unequal masses, and an h_guess 3 % off the
    converged h (as after a drift)."""
    rng = np.random.default_rng(seed + ndim)
    x = rng.random((N, ndim))
    x[:300] = 0.45 + 0.1 * x[:300]
    m = rng.uniform(0.5, 2.0, N)
    h0 = sph.estimate(x, m, box=box).h
    return x, m, h0, h0 * (1 + 0.03 * rng.uniform(-1, 1, N)), rng


def _active(kind, x, rng):
    if kind == "ball":   # clustered: a ball on the clump's edge, where h jumps
        return np.flatnonzero(((x - 0.55) ** 2).sum(1) < 0.1 ** 2)
    return np.flatnonzero(rng.random(len(x)) < kind)


def _brute_pairs(x, h, box, A):
    d = x[:, None, :] - x[None, :, :]
    if box is not None:
        d -= box * np.round(d / box)
    r = np.sqrt((d ** 2).sum(-1))
    act = np.zeros(len(x), bool)
    act[A] = True
    I, J = np.nonzero((r < 2 * np.maximum(h[:, None], h[None, :]))
                      & np.triu(np.ones_like(r, dtype=bool), 1) & (act[:, None] | act[None, :]))
    return I, J, d[I, J], r[I, J]


def _rows(nb, i):
    return slice(nb.offsets[i], nb.offsets[i + 1])


@pytest.mark.parametrize("kind", [0.01, 0.1, 1.0, "ball"])
@pytest.mark.parametrize("ndim, box", CASES)
def test_active_subset_equals_full_computation(ndim, box, kind):
    _check_against_full(ndim, box, kind, 1.0)


@pytest.mark.parametrize("kind", [0.1, "ball"])
@pytest.mark.parametrize("ndim, box", [(3, 1.0), (2, None)])
def test_short_guesses_regather_as_in_the_full_computation(ndim, box, kind):
    # active guesses 0.6 h: the first search radius is short, members are finished alone
    gathers = _check_against_full(ndim, box, kind, 0.6)
    assert gathers.max() > 1


def _check_against_full(ndim, box, kind, active_guess):
    x, m, _, hg, rng = _set(ndim, box)
    A = _active(kind, x, rng)
    act = np.zeros(N, bool)
    act[A] = True
    hg = np.where(act, active_guess * hg, hg)
    full = sph.estimate(x, m, box=box, h_guess=hg, pairs=True)
    est = sph.estimate(x, m, box=box, h_guess=hg, pairs=True, active=A)
    assert 0 < A.size and (kind != 1.0 or A.size == N)
    # same candidates in the same order: the solved quantities are bit-identical
    for k in SOLVED:
        np.testing.assert_array_equal(getattr(est, k)[act], getattr(full, k)[act], err_msg=k)
    # the inactive particles keep h_guess and get no new density
    np.testing.assert_array_equal(est.h[~act], hg[~act])
    for k in ("rho", "f", "drho_dh", "residual"):
        assert np.isnan(getattr(est, k)[~act]).all()
    assert (est.iterations[~act] == 0).all() and est.converged[~act].all()
    assert est.max_residual == np.abs(full.residual[act & full.converged]).max()
    # gather lists: the active rows entry for entry, the inactive rows empty
    nb, fb = est.neighbours, full.neighbours
    np.testing.assert_array_equal(nb.counts[~act], 0)
    np.testing.assert_array_equal(nb.counts[act], fb.counts[act])
    sel = np.concatenate([np.arange(fb.offsets[i], fb.offsets[i + 1]) for i in A])
    for k in ("indices", "dx", "r"):
        np.testing.assert_array_equal(getattr(nb, k), getattr(fb, k)[sel], err_msg=k)
    # pairs touching A, h of the inactive ones = h_guess, against the brute-force search
    h_mix = np.where(act, full.h, hg)
    I, J, dx, r = _brute_pairs(x, h_mix, box, A)
    p = est.pairs
    assert (p.i < p.j).all()
    o = np.lexsort((p.j, p.i))
    np.testing.assert_array_equal(p.i[o], I)
    np.testing.assert_array_equal(p.j[o], J)
    np.testing.assert_allclose(p.dx[o], dx, rtol=0, atol=1e-15)
    np.testing.assert_allclose(p.r[o], r, rtol=0, atol=1e-15)
    # the scatter pairs (outside the active member's support, inside the inactive one's)
    # are there and are the only pairs not in a gather list
    own = np.where(act[p.i], p.i, p.j)
    other = np.where(act[p.i], p.j, p.i)
    scatter = (p.r >= 2 * h_mix[own]) & ~act[other]
    if kind in (0.1, "ball"):
        assert scatter.sum() > 0
    if kind == 1.0:
        assert not scatter.any()
    return est.gathers[act]


@pytest.mark.parametrize("ndim, box", CASES)
def test_pairs_are_the_full_pairs_touching_the_subset(ndim, box):
    """With h_guess the converged h (the full call then leaves it unchanged) the pair set is
    the subset of the full call's pairs with a member in A; separations equal to round-off
    (bit for bit where both come from the same list, else x_i - x_j from either side)."""
    x, m, h0, _, rng = _set(ndim, box)
    full = sph.estimate(x, m, box=box, h_guess=h0, pairs=True)
    np.testing.assert_array_equal(full.h, h0)
    for kind in (0.01, 0.1, "ball"):
        A = _active(kind, x, rng)
        act = np.zeros(N, bool)
        act[A] = True
        p = sph.estimate(x, m, box=box, h_guess=h0, pairs=True, active=act).pairs
        q = full.pairs
        keep = act[q.i] | act[q.j]
        a, b = np.lexsort((p.j, p.i)), np.flatnonzero(keep)[np.lexsort((q.j[keep], q.i[keep]))]
        np.testing.assert_array_equal(p.i[a], q.i[b])
        np.testing.assert_array_equal(p.j[a], q.j[b])
        tol = 0 if box is None else 1e-15   # open set: x_i - x_j = -(x_j - x_i) exactly
        np.testing.assert_allclose(p.dx[a], q.dx[b], rtol=0, atol=tol)
        np.testing.assert_allclose(p.r[a], q.r[b], rtol=0, atol=tol)


@pytest.mark.parametrize("few", [0, 10 ** 6])
def test_per_member_and_group_walks_agree(monkeypatch, few):
    """Leaves with few active members walk the tree per member; either way the same result."""
    x, m, _, hg, rng = _set(3, 1.0)
    A = _active(0.1, x, rng)
    ref = sph.estimate(x, m, box=1.0, h_guess=hg, pairs=True, active=A)
    monkeypatch.setattr(smoothing, "ALONE_AT_MOST", few)
    est = sph.estimate(x, m, box=1.0, h_guess=hg, pairs=True, active=A)
    for k in SOLVED:
        np.testing.assert_array_equal(getattr(est, k), getattr(ref, k), err_msg=k)
    for k in ("offsets", "indices", "dx", "r"):
        np.testing.assert_array_equal(getattr(est.neighbours, k), getattr(ref.neighbours, k))
    for k in ("i", "j", "dx", "r"):
        np.testing.assert_array_equal(getattr(est.pairs, k), getattr(ref.pairs, k))


@pytest.mark.parametrize("kind", [0.01, "ball"])
def test_thread_count_does_not_change_results(kind):
    x, m, _, hg, rng = _set(3, 1.0)
    A = _active(kind, x, rng)
    one = sph.estimate(x, m, box=1.0, h_guess=hg, pairs=True, active=A, threads=1)
    two = sph.estimate(x, m, box=1.0, h_guess=hg, pairs=True, active=A)
    for k in SOLVED:
        np.testing.assert_array_equal(getattr(one, k), getattr(two, k), err_msg=k)
    for k in ("offsets", "indices", "dx", "r"):
        np.testing.assert_array_equal(getattr(one.neighbours, k), getattr(two.neighbours, k))
    for k in ("i", "j", "dx", "r"):
        np.testing.assert_array_equal(getattr(one.pairs, k), getattr(two.pairs, k))


def test_index_array_and_mask_agree():
    x, m, _, hg, rng = _set(2, 1.0)
    A = _active(0.1, x, rng)
    act = np.zeros(N, bool)
    act[A] = True
    a = sph.estimate(x, m, box=1.0, h_guess=hg, pairs=True, active=A)
    b = sph.estimate(x, m, box=1.0, h_guess=hg, pairs=True, active=act)
    np.testing.assert_array_equal(a.active, act)
    for k in ("h", "rho", "f"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    np.testing.assert_array_equal(a.pairs.j, b.pairs.j)


def test_duplicate_position_of_an_active_particle_is_refused():
    x, m, _, hg, _ = _set(3, 1.0)
    x[700] = x[900]
    with pytest.raises(ValueError) as full:
        sph.estimate(x, m, box=1.0, h_guess=hg)
    with pytest.raises(ValueError) as sub:
        sph.estimate(x, m, box=1.0, h_guess=hg, active=[3, 900])
    assert str(sub.value) == str(full.value) and "700" in str(sub.value)


def test_argument_checks():
    x, m, _, hg, _ = _set(3, 1.0)
    with pytest.raises(ValueError, match="h_guess"):
        sph.estimate(x, m, box=1.0, active=[1, 2])
    with pytest.raises(ValueError, match=r"\[0, 1500\)"):
        sph.estimate(x, m, box=1.0, h_guess=hg, active=[1, N])
    with pytest.raises(ValueError, match="shape"):
        sph.estimate(x, m, box=1.0, h_guess=hg, active=np.ones(N - 1, bool))
    with pytest.raises(ValueError, match="symmetrized"):
        sph.estimate(x, m, box=1.0, h_guess=hg, active=[1], symmetrized=True)
    big = hg.copy()
    big[5] = 0.3                       # an inactive support beyond half the box
    with pytest.raises(ValueError, match="half the shortest box side"):
        sph.estimate(x, m, box=1.0, h_guess=big, active=[1])
    sph.estimate(x, m, box=1.0, h_guess=big, active=[5])   # an active one's is only a guess


def test_empty_subset_and_scalar_guess():
    x, m, _, hg, _ = _set(3, None)
    e = sph.estimate(x, m, h_guess=hg, pairs=True, active=[])
    np.testing.assert_array_equal(e.h, hg)
    assert np.isnan(e.rho).all() and e.pairs.n == 0 and e.neighbours.indices.size == 0
    assert e.max_residual == 0.0 and e.n_unconverged == 0
    # a scalar h_guess: every inactive particle has that h
    h = float(np.median(hg))
    full = sph.estimate(x, m, h_guess=h, pairs=True)
    A = np.arange(0, N, 7)
    est = sph.estimate(x, m, h_guess=h, pairs=True, active=A)
    np.testing.assert_array_equal(est.rho[A], full.rho[A])
    assert (est.h[np.setdiff1d(np.arange(N), A)] == h).all()


@pytest.mark.parametrize("ndim", [2, 3])
def test_small_periodic_box_supports_near_half_the_box(ndim):
    # few particles in a non-cubic box: supports up to ~0.4 L, so leaves need the
    # minimum-image wrap for their members and for the scatter supports
    rng = np.random.default_rng(20 + ndim)
    n = 400 if ndim == 3 else 200
    L = np.array([1.0, 0.9, 1.1][:ndim])
    x = rng.random((n, ndim)) * L
    m = rng.uniform(0.5, 2.0, n)
    hg = sph.estimate(x, m, box=L, n_neighbours=40).h * (1 + 0.03 * rng.uniform(-1, 1, n))
    assert 2 * hg.max() > 0.33 * L.min()
    full = sph.estimate(x, m, box=L, n_neighbours=40, h_guess=hg, pairs=True)
    for frac in (0.02, 0.2):
        A = np.flatnonzero(rng.random(n) < frac)
        est = sph.estimate(x, m, box=L, n_neighbours=40, h_guess=hg, pairs=True, active=A)
        for k in SOLVED:
            np.testing.assert_array_equal(getattr(est, k)[A], getattr(full, k)[A], err_msg=k)
        I, J, dx, r = _brute_pairs(x, np.where(est.active, full.h, hg), L, A)
        o = np.lexsort((est.pairs.j, est.pairs.i))
        np.testing.assert_array_equal(est.pairs.i[o], I)
        np.testing.assert_array_equal(est.pairs.j[o], J)
        np.testing.assert_allclose(est.pairs.dx[o], dx, rtol=0, atol=1e-15)


@pytest.mark.parametrize("ndim, box", CASES)
@pytest.mark.parametrize("move", ["drift", "shuffle"])
def test_reused_tree_gives_the_new_trees_results(ndim, box, move):
    """A tree refit at moved positions (sph.tree.refit, what block substeps use) gives the
    results of a new tree: h and rho to round-off (the sums' order follows the tree), the
    same pairs and gather counts. "drift" moves every particle by up to 0.3 h (some cross a
    periodic face); "shuffle" gives every row another particle's position, so the kept
    order is no order at all: slower searches, the same answers."""
    x0, m, h0, _, rng = _set(ndim, box)
    old = sph.estimate(x0, m, box=box, h_guess=h0).tree
    if move == "drift":
        x = x0 + 0.3 * h0[:, None] * rng.uniform(-1, 1, x0.shape)
        x = np.mod(x, box) if box is not None else x
        if box is not None:
            assert (np.abs(x - x0) > 0.5).any()             # crossed a face
    else:
        x = x0[rng.permutation(N)]
    for A in (None, _active(0.1, x, rng)):
        new = sph.estimate(x, m, box=box, h_guess=h0, pairs=True, active=A)
        kept = sph.estimate(x, m, box=box, h_guess=h0, pairs=True, active=A, reuse=old)
        sel = slice(None) if A is None else A
        np.testing.assert_allclose(kept.h[sel], new.h[sel], rtol=1e-12, atol=0)
        np.testing.assert_allclose(kept.rho[sel], new.rho[sel], rtol=1e-12, atol=0)
        np.testing.assert_array_equal(kept.neighbours.counts, new.neighbours.counts)
        for e in (kept, new):
            e.key = np.sort(e.pairs.i * N + e.pairs.j)
        np.testing.assert_array_equal(kept.key, new.key)
        assert kept.tree.start is old.start               # the same topology, refit
    with pytest.raises(ValueError, match="another box"):
        sph.estimate(x0, m, box=2.0 if box is None else None, h_guess=h0, reuse=old)
    with pytest.raises(ValueError, match="refit needs positions"):
        sph.estimate(x[:-1], m[:-1], box=box, h_guess=h0[:-1], reuse=old)
