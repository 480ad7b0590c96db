"""DTFE: periodic tessellation correctness, the DTFE identities, interpolation, backends."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

import dtfe
from dtfe.geometry import simplex_geometry, volume_gradients
from estimator_contract import DensityEstimatorContract, clustered, lattice


class TestDTFEContract(DensityEstimatorContract):
    # DTFE is exact on a lattice (dtfe.topology merges the cospherical cells) and independent
    # of order and seam position; only round-off in summing ~27 simplex volumes remains.
    lattice_rtol = 1e-12
    invariance_rtol = 1e-12

    def estimate(self, positions, masses, box):
        return dtfe.density(positions, masses, box=box)


def reference_volumes(x, box=1.0):
    """Contiguous Voronoi volumes from the tessellation of all 3^D periodic images (exact)."""
    n, D = x.shape
    shifts = np.array(np.meshgrid(*[[0, -1, 1]] * D, indexing="ij")).reshape(D, -1).T
    P = np.vstack([x + k * box for k in shifts])
    S = Delaunay(P).simplices
    E = P[S[:, 1:]] - P[S[:, :1]]
    V = np.abs(np.linalg.det(E)) / (6.0 if D == 3 else 2.0)
    return np.bincount(S.ravel(), np.repeat(V, D + 1), minlength=len(P))[:n]


def sheet(n, rng, ndim=3, sigma=0.02):
    x = rng.random((n, ndim))
    x[:, -1] = np.mod(0.5 + sigma * rng.standard_normal(n), 1.0)
    return x


def filament(n, rng, sigma=0.02):
    x = rng.random((n, 3))
    x[:, :2] = np.mod(0.5 + sigma * rng.standard_normal((n, 2)), 1.0)
    return x


@pytest.mark.parametrize("kind", ["uniform", "sheet", "filament", "clumps", "uniform2d",
                                  "sheet2d"])
def test_periodic_volumes_match_all_images(kind):
    """Ghosts from the verified margin give the same tessellation as all 3^D images."""
    rng = np.random.default_rng(7)
    n = 1200
    x = {"uniform": lambda: rng.random((n, 3)), "sheet": lambda: sheet(n, rng),
         "filament": lambda: filament(n, rng), "clumps": lambda: clustered(n, rng),
         "uniform2d": lambda: rng.random((n, 2)), "sheet2d": lambda: sheet(n, rng, 2)}[kind]()
    tess = dtfe.Tessellation(x, box=1.0)
    W = tess.contiguous_volumes
    # the same simplices: volumes agree to round-off
    assert np.abs(W / reference_volumes(x) - 1.0).max() < 1e-12
    # the kept simplices tile the box: sum_i W_i = (D+1) V_box
    D = x.shape[1]
    assert abs(W.sum() / (D + 1) - 1.0) < 1e-12
    # clustered sets need far fewer ghosts than replicating the box (26 N in 3D)
    assert tess.stats["ghosts"] < 2 * n


def test_unclosed_tessellation_falls_back_to_uniform_margin(monkeypatch):
    """If a checked tessellation still fails the closure test (seen once in a 1e4-contrast ISM
    box, next to a void at a corner), the plain reference with a uniform margin takes over
    and gives the exact volumes."""
    import dtfe.periodic as P
    real, calls = P._result, []

    def fails_twice(*args):
        calls.append(1)
        if len(calls) <= 2:
            raise P._NotClosed("forced")
        return real(*args)

    monkeypatch.setattr(P, "_result", fails_twice)
    x = sheet(1200, np.random.default_rng(3))
    tess = dtfe.Tessellation(x, box=1.0)
    assert len(calls) == 3 and tess.stats["widened_margin"] >= 0.125
    assert np.abs(tess.contiguous_volumes / reference_volumes(x) - 1.0).max() < 1e-12


def test_volume_identity_and_mass_integral():
    """sum_i m_i / rho_i = V_box and the interpolated field integrates to the total mass."""
    rng = np.random.default_rng(3)
    x = clustered(3000, rng)
    m = 0.2 + rng.random(len(x))
    tess = dtfe.Tessellation(x, box=1.0)
    rho = tess.density(m)
    # eq. 7.4: m_i / rho_i = W_i / (D+1), and the W_i tile the box D+1 times
    assert abs((m / rho).sum() - 1.0) < 1e-12
    # integral of the linear interpolant of rho = sum_s V_s <rho>_s = sum_i rho_i W_i/(D+1)
    assert abs(tess.integrate(rho) / m.sum() - 1.0) < 1e-12
    # midpoint sampling on a grid converges to the same integral
    grid = tess.grid(rho, (48, 48, 48))
    assert not np.isnan(grid).any()
    assert abs(grid.mean() / m.sum() - 1.0) < 0.02


@pytest.mark.parametrize("ndim", [2, 3])
def test_open_lattice_interior_exact_and_hull_flagged(ndim):
    x = lattice(8, ndim)
    tess = dtfe.Tessellation(x)
    rho = tess.density(np.full(len(x), 1.0 / len(x)))
    inner = ~tess.on_hull
    # degenerate Delaunay cells merged into polytopes: interior density is exact
    assert np.abs(rho[inner] - 1.0).max() < 1e-12
    # hull particles have unbounded Voronoi cells: NaN, never a silently wrong number
    assert np.isnan(rho[tess.on_hull]).all()
    assert tess.on_hull.sum() == len(x) - 6 ** ndim
    assert tess.stats["degenerate_simplices"] > 0


def test_linear_field_interpolated_exactly():
    """Linear interpolation inside simplices reproduces a linear field (eq. 7.5)."""
    rng = np.random.default_rng(4)
    x = rng.random((2000, 3))
    a, b = np.array([0.3, -1.2, 2.0]), 0.7
    f = x @ a + b
    tess = dtfe.Tessellation(x)
    q = 0.2 + 0.6 * rng.random((500, 3))
    assert np.abs(tess.interpolate(f, q) - (q @ a + b)).max() < 1e-10
    g = tess.simplex_gradients(f)
    assert np.abs(g - a).max() < 1e-7
    # outside the convex hull: NaN
    assert np.isnan(tess.interpolate(f, np.array([[1.5, 0.5, 0.5]]))).all()


def test_periodic_interpolation_across_seam():
    rng = np.random.default_rng(8)
    x = clustered(1500, rng)
    m = np.ones(len(x))
    tess = dtfe.Tessellation(x, box=1.0)
    rho = tess.density(m)
    q = rng.random((400, 3))
    # the field is periodic: a point and its image one box away get the same value
    v0 = tess.interpolate(rho, q)
    v1 = tess.interpolate(rho, q + np.array([1.0, -1.0, 2.0]))
    assert not np.isnan(v0).any()
    assert np.allclose(v0, v1, rtol=1e-12)
    # at the particles the interpolant returns the particle values
    assert np.allclose(tess.interpolate(rho, x), rho, rtol=1e-9)


@pytest.mark.parametrize("ndim", [2, 3])
def test_volume_gradients_match_finite_differences(ndim):
    rng = np.random.default_rng(9)
    P = rng.random((ndim + 1, ndim))
    S = np.arange(ndim + 1)[None, :]
    G = volume_gradients(P, S, np.zeros(1))[0]
    h = 1e-6
    for k in range(ndim + 1):
        for d in range(ndim):
            Pp, Pm = P.copy(), P.copy()
            Pp[k, d] += h
            Pm[k, d] -= h
            fd = (simplex_geometry(Pp, S)[0][0] - simplex_geometry(Pm, S)[0][0]) / (2 * h)
            assert abs(fd - G[k, d]) < 1e-8
    # sum over vertices vanishes (translation invariance): the momentum identity of ch. 7.4
    assert np.abs(G.sum(axis=0)).max() < 1e-15


def delaunay_reference(x, m):
    """DTFE density of an open set computed independently of dtfe: the simplices are taken
    from scipy's Qhull on positions relative to their mean, and *verified* to be the Delaunay
    tessellation (every circumsphere empty, the simplices tile the convex hull), then
    rho_i = (D+1) m_i / W_i with W_i summed by numpy (eq. 7.3-7.4); NaN on the hull."""
    from scipy.spatial import ConvexHull, cKDTree
    n, D = x.shape
    y = x - x.mean(axis=0)
    tri = Delaunay(y)
    S = tri.simplices
    E = y[S[:, 1:]] - y[S[:, :1]]
    V = np.abs(np.linalg.det(E)) / (6.0 if D == 3 else 2.0)
    # circumcentre c = p_0 + c' with 2 E c' = |e|^2 per edge
    c = y[S[:, 0]] + np.linalg.solve(2.0 * E, (E ** 2).sum(axis=2)[..., None])[..., 0]
    R = np.sqrt(((c - y[S[:, 0]]) ** 2).sum(axis=1))
    d, _ = cKDTree(y).query(c)
    spacing = (ConvexHull(y).volume / n) ** (1.0 / D)
    # empty spheres: the nearest particle to each centre is at R, to round-off (measured
    # -1.8e-15 (R + spacing)); a particle a Delaunay tessellation lacked would be inside by
    # a fraction of a spacing
    assert (d >= R - 1e-12 * (R + spacing)).all()
    # the simplices tile the hull (measured 4e-16)
    assert abs(V.sum() / ConvexHull(y).volume - 1.0) < 1e-12
    W = np.bincount(S.ravel(), np.repeat(V, D + 1), minlength=n)
    rho = (D + 1) * m / W
    rho[np.unique(tri.convex_hull)] = np.nan
    return rho


@pytest.mark.parametrize("ndim", [2, 3])
@pytest.mark.parametrize("offset", [0.0, 1e5])
def test_open_density_matches_independent_delaunay(ndim, offset):
    """Against the verified Delaunay tessellation of delaunay_reference (on the same rounded
    points), at the origin and at an offset where the old Qhull call failed. Only the round-off
    of the simplex volumes differs (explicit formula vs np.linalg.det, on other coordinates):
    measured up to 5.3e-15 (2D), bound 1e-13. Before issue 10 the offset 1e5 raised a false
    "duplicate positions" error in 2D and 3D."""
    rng = np.random.default_rng(1)
    x = rng.random((1500, ndim)) + offset
    m = 1.0 + rng.random(len(x))
    rho, ref = dtfe.density(x, m), delaunay_reference(x, m)
    assert (np.isnan(rho) == np.isnan(ref)).all()
    ok = ~np.isnan(ref)
    assert np.allclose(rho[ok], ref[ok], rtol=1e-13, atol=0)


@pytest.mark.parametrize("ndim", [2, 3])
@pytest.mark.parametrize("offset", [1e4, 1e5, 1e6])
def test_rotated_lattice_far_from_origin(ndim, offset):
    """Cospherical cells (a lattice rotated by 0.3 rad) are merged by comparing circumcentres
    to 5e-11 of an edge (dtfe.topology): from absolute coordinates, whose round-off at 1e6 is
    1e-10, densities of the translate differed by 50 % (2D) and 74 % (3D); from coordinates
    relative to the set they agree to round-off. Bound 1e-9 (issue 10): at 1e6 in 3D a few
    near-flat slivers (volume ~1e-10 of a cell) are merged in one frame and not in the other,
    because the rounded points are cospherical only to ~1e-10 (measured 7.5e-10); elsewhere
    measured 0 to 4e-16."""
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.eye(ndim)
    rot[:2, :2] = [[c, -s], [s, c]]
    x = lattice(10, ndim) @ rot.T
    moved = x + offset
    a, b = dtfe.density(moved, 1.0), dtfe.density(moved - offset, 1.0)
    assert (np.isnan(a) == np.isnan(b)).all()
    ok = ~np.isnan(b)
    assert np.abs(a[ok] / b[ok] - 1.0).max() <= 1e-9


@pytest.mark.parametrize("ndim", [2, 3])
def test_open_lattice_exact_far_from_origin(ndim):
    """A lattice at an exactly representable offset (2^20) keeps its exact interior density."""
    x = lattice(8, ndim) + 2.0 ** 20
    rho = dtfe.density(x, np.full(len(x), 1.0 / len(x)))
    assert np.nanmax(np.abs(rho - 1.0)) < 1e-12


def test_close_points_reported_for_what_they_are():
    """Points Qhull cannot resolve are distinct: named as too close, not as duplicates."""
    rng = np.random.default_rng(13)
    x = rng.random((3000, 3))
    x[17] = x[203] + np.array([1e-14, 0.0, 0.0])      # a lone pair below Qhull's 1e-13
    with pytest.raises(ValueError, match=r"particles \[17, 203\] are distinct but too close") as e:
        dtfe.density(x, 1.0)
    assert "duplicate" not in str(e.value)
    # a clump 1e-6 of the box across (neighbours 1e-8 apart): Qhull drops some of its points
    x = rng.random((3000, 3))
    x[:200] = 0.1 + 1e-6 * rng.random((200, 3))
    for box in (None, 1.0):
        with pytest.raises(ValueError, match="distinct but too close to one another") as e:
            dtfe.density(x, 1.0, box=box)
        assert "duplicate" not in str(e.value) and "\n" not in str(e.value)


@pytest.mark.skipif(not dtfe.cgal_available(), reason="optional CGAL bindings not installed")
@pytest.mark.parametrize("ndim", [2, 3])
@pytest.mark.parametrize("offset", [1e4, 1e6])
def test_cgal_agrees_far_from_origin(ndim, offset):
    """CGAL (exact predicates, its own isotropic map) and Qhull on the same translated set."""
    rng = np.random.default_rng(14)
    x = rng.random((3000, ndim)) + offset
    m = rng.random(len(x)) + 0.5
    a = dtfe.density(x, m, backend="qhull")
    b = dtfe.density(x, m, backend="cgal")
    assert (np.isnan(a) == np.isnan(b)).all()
    ok = ~np.isnan(a)
    assert np.allclose(a[ok], b[ok], rtol=1e-12, atol=0)


@pytest.mark.skipif(not dtfe.cgal_available(), reason="optional CGAL bindings not installed")
@pytest.mark.parametrize("ndim", [2, 3])
def test_cgal_periodic_shift_and_scaling(ndim):
    """The CGAL backend itself (no fallback to Qhull: warnings are errors) under a periodic
    shift and a change of length unit by 1e6 and 1e-6. Both move every coordinate by its
    rounding (1e-16 of the box, against spacings of 0.02 in 2D): measured up to 4.9e-14 (2D
    shift) and 4.2e-14 (2D scaling), 8e-15 in 3D; bound 1e-12."""
    import warnings
    rng = np.random.default_rng(15)
    x = rng.random((3000, ndim))
    m = rng.random(len(x)) + 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ref = dtfe.density(x, m, box=1.0, backend="cgal")
        shifted = dtfe.density(np.mod(x + np.array([0.37, 0.81, 0.52])[:ndim], 1.0), m, box=1.0,
                               backend="cgal")
        assert np.allclose(shifted, ref, rtol=1e-12, atol=0)
        for k in (1e-6, 1e6):
            big = dtfe.density(np.mod(k * x, k), m, box=k, backend="cgal")
            assert np.allclose(big * k ** ndim, ref, rtol=1e-12, atol=0)


def test_find_duplicates_exact():
    """Exact comparison: a triple, a pair with -0.0 = 0.0, and two pairs that are not (one
    ulp apart; sharing only the first coordinate)."""
    x = np.random.default_rng(16).random((50, 3))
    x[[9, 30, 4]] = x[4]
    x[12] = [0.0, 0.5, 0.25]
    x[40] = [-0.0, 0.5, 0.25]
    x[20] = np.nextafter(x[21], 2.0)
    x[25, 0] = x[26, 0]
    from dtfe import validate
    assert validate.find_duplicates(x).tolist() == [[4, 9], [4, 30], [12, 40]]


def test_unknown_backend():
    with pytest.raises(ValueError, match="qhull"):
        dtfe.Tessellation(np.random.default_rng(0).random((50, 3)), backend="voro")


def test_mesh_export_roundtrip(tmp_path):
    import meshio
    rng = np.random.default_rng(6)
    x = rng.random((600, 3))
    tess = dtfe.Tessellation(x, box=1.0)
    rho = tess.density(np.ones(600))
    vel = rng.standard_normal((600, 3))
    path = tess.write_vtu(tmp_path / "t.vtu", point_data={"density": rho, "velocity": vel},
                          cell_data={"gradient": tess.simplex_gradients(rho)})
    mesh = meshio.read(path)
    cells = mesh.cells_dict["tetra"]
    # one copy of every simplex: the exported cells tile the box once
    P = mesh.points[cells]
    V = np.abs(np.linalg.det(P[:, 1:] - P[:, :1])) / 6.0
    assert abs(V.sum() - 1.0) < 1e-12
    assert np.allclose(mesh.cell_data["volume"][0], V, rtol=1e-10)
    owner = mesh.point_data["particle"]
    assert np.allclose(mesh.point_data["density"], rho[owner])
    assert np.allclose(mesh.point_data["velocity"], vel[owner])
    orig = mesh.point_data["ghost"] == 0
    assert np.allclose(mesh.points[orig], x[owner[orig]])
    assert len(np.unique(owner[orig])) == 600


def test_xdmf_series_roundtrip(tmp_path):
    rng = np.random.default_rng(10)
    frames = []
    with dtfe.XdmfSeriesWriter(tmp_path / "run.xdmf") as w:
        for k in range(3):
            x = rng.random((300 + 50 * k, 3))
            tess = dtfe.Tessellation(x, box=1.0)
            rho = tess.density(np.ones(len(x)))
            w.add(0.1 * k, tess, point_data={"density": rho})
            frames.append((x, rho, dtfe.to_meshio(tess, {"density": rho})))
    back = dtfe.read_xdmf_series(tmp_path / "run.xdmf")
    assert len(back) == 3
    for (t, pts, cells, pd, cd), (x, rho, ref), k in zip(back, frames, range(3)):
        assert t == pytest.approx(0.1 * k)
        assert np.array_equal(pts, ref.points)
        assert np.array_equal(cells[0].data, ref.cells[0].data)
        assert np.allclose(pd["density"], ref.point_data["density"])
        assert np.allclose(cd["volume"][0], ref.cell_data["volume"][0])


def test_too_sparse_periodic_set_is_refused():
    x = np.array([[0.1, 0.1, 0.1], [0.6, 0.2, 0.3], [0.3, 0.7, 0.2], [0.2, 0.3, 0.8]])
    with pytest.raises(ValueError, match="too few particles"):
        dtfe.density(x, np.ones(4), box=1.0)


def test_sorted_unique_helpers_are_numpys_unique():
    """dtfe.arrays (sort-based, for numpy 2.4's slow hash path) returns np.unique's values,
    inverse and first occurrences, and all_distinct its size test, on repeats and on none."""
    from dtfe import arrays
    rng = np.random.default_rng(3)
    for a in (rng.integers(0, 50, 400), rng.permutation(300), np.zeros(0, np.int64),
              np.array([7, 7, 7])):
        v, first = np.unique(a, return_index=True)
        assert np.array_equal(arrays.unique(a), v)
        u, inv = arrays.unique_inverse(a)
        assert np.array_equal(u, v) and np.array_equal(u[inv], a)
        u, f = arrays.unique_first(a)
        assert np.array_equal(u, v) and np.array_equal(f, first)
        assert arrays.all_distinct(a) == (v.size == a.size)


def _simplex_set(t):
    """Kept simplices as sorted tuples of (original, shift code): backend- and order-free."""
    code = ((np.rint((t.vertices - t.vertices[t.origin % t.n]) / t.box).astype(int) + 1)
            * 3 ** np.arange(t.ndim)).sum(axis=1)
    key = t.origin * 27 + code
    rel = np.sort(key[t.simplices], axis=1)
    return {tuple(r) for r in rel}


def test_periodic_tessellation_from_last_images():
    """Started from the images an earlier tessellation used (the hydro step's image mask),
    the tessellation after a small move is the same set of simplices with the same volumes
    (densities to round-off), and the emptiness check finds (almost) nothing to repair."""
    rng = np.random.default_rng(4)
    x = clustered(4000, rng)
    m = 0.5 + rng.random(len(x))
    t0 = dtfe.Tessellation(x, box=1.0)
    y = np.mod(x + 2e-3 * rng.standard_normal(x.shape), 1.0)
    plain = dtfe.Tessellation(y, box=1.0)
    hinted = dtfe.Tessellation(y, box=1.0, images=t0.image_mask)
    assert _simplex_set(plain) == _simplex_set(hinted)
    np.testing.assert_allclose(hinted.density(m), plain.density(m), rtol=1e-13, atol=0)
    assert np.array_equal(plain.image_mask, hinted.image_mask)
    assert hinted.stats["initial_ghosts"] > plain.stats["initial_ghosts"]
    assert hinted.stats.get("dirty", 0) < 0.2 * max(plain.stats.get("dirty", 0), 1)
    # a mask of the wrong size is refused, and an open set has none
    with pytest.raises(ValueError, match="one entry per particle"):
        dtfe.Tessellation(y, box=1.0, images=t0.image_mask[:-1])
    with pytest.raises(ValueError, match="for periodic boxes"):
        dtfe.Tessellation(y, images=t0.image_mask)


def test_extent_matches_numpy_and_keeps_the_rank_decisions():
    """dtfe.extent: bounds equal numpy's min/max bit for bit; the Gram matrix of the wrapped
    separations has the squared singular values of numpy's SVD as eigenvalues (measured
    agreement 1e-15 of s_1^2; bound 1e-12). check_full_dimensional's Gram fast path decides
    only clear cases: a slab 1e-5 thick (s_3/s_1 ~ 3e-6, below the fast path's 1e-3) is
    still accepted by the SVD, one 1e-12 thick (below FLAT_RTOL) refused."""
    from dtfe import extent
    from dtfe.validate import check_full_dimensional
    rng = np.random.default_rng(5)
    x = rng.random((5000, 3)) * [1.0, 2.0, 3.0] - 0.7
    lo, hi = extent.bounds(x)
    assert np.array_equal(lo, x.min(axis=0)) and np.array_equal(hi, x.max(axis=0))
    box = np.array([1.0, 2.0, 0.0])          # periodic in x and y, open in z
    d = x - x[0]
    d[:, :2] -= box[:2] * np.rint(d[:, :2] / box[:2])
    ev = np.linalg.eigvalsh(extent.separation_gram(x, box))
    s2 = np.sort(np.linalg.svd(d, compute_uv=False) ** 2)
    assert np.abs(ev - s2).max() < 1e-12 * s2[-1]
    slab = rng.random((2000, 3))
    slab[:, 2] *= 1e-5
    check_full_dimensional(slab)
    slab[:, 2] *= 1e-7
    with pytest.raises(ValueError, match="span only 2 of 3"):
        check_full_dimensional(slab)


def test_local_margin_rule_checks_what_the_footprint_needs():
    """dtfe.periodic's check exempts a sphere only if, along each face it crosses, it leaves
    the box by less than the smallest margin of the probe cells under its footprint (the
    images present there reach that deep). Face x = 0 of a 4 x 4 probe grid on the unit
    cube has margin 0.3 everywhere but 0.05 in cell (y, z) = (3, 0):
    - a sphere over cell (0, 0) of radius 0.1 leaving by 0.08 reaches cell (3, 0) across
      the periodic seam in y: checked (0.08 >= 0.05), and exempt where it stays in cells of
      margin 0.3 (centre y = 0.375);
    - one leaving by 0.08 across the face x = 1 (the same field) and by 0.02 across z = 0:
      checked, for face x;
    - in 2D, the same on a 4-cell face."""
    from dtfe.periodic import _beyond_margins
    box = np.ones(3)
    F = np.full((3, 4, 4), 0.3)
    F[0, 3, 0] = 0.05
    cen = np.array([[0.02, 0.05, 0.2], [0.02, 0.375, 0.2], [0.98, 0.05, 0.08],
                    [0.5, 0.5, 0.5]])
    R = np.array([0.1, 0.1, 0.1, 0.1])
    np.testing.assert_array_equal(_beyond_margins(cen, R, box, F, 4),
                                  [True, False, True, False])
    F2 = np.full((2, 4, 1), 0.3)
    F2[0, 3, 0] = 0.05
    cen2 = np.array([[0.02, 0.05], [0.02, 0.375], [0.5, 0.98]])
    np.testing.assert_array_equal(_beyond_margins(cen2, np.full(3, 0.1), box[:2], F2, 4),
                                  [True, False, False])
