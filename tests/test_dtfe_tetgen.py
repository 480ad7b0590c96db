"""The TetGen backend (dtfe.backends, ``backend="tetgen"``) against Qhull, the reference.

On points in general position the Delaunay tetrahedralisation is unique, so both must give the
same tetrahedra as sets (row order and orientation differ) and the same densities to the
round-off of the volume sums; on degenerate input (lattices, rotated lattices) any split of the
cospherical cells is valid and dtfe.topology merges them, so the densities are exact again."""
from __future__ import annotations

import numpy as np
import pytest

import dtfe
from dtfe.backends import triangulate
from estimator_contract import DensityEstimatorContract, clustered, lattice

pytest.importorskip("tetgenpy")


class TestDTFETetgenContract(DensityEstimatorContract):
    lattice_rtol = 1e-12
    invariance_rtol = 1e-12

    def estimate(self, positions, masses, box):
        return dtfe.density(positions, masses, box=box, backend="tetgen")


def _sets(S):
    return set(map(tuple, np.sort(S, axis=1).tolist()))


@pytest.mark.parametrize("kind", ["uniform", "clumps"])
def test_tetgen_gives_qhulls_tetrahedra_and_a_consistent_neighbour_table(kind):
    rng = np.random.default_rng(21)
    x = rng.random((4000, 3)) if kind == "uniform" else clustered(4000, rng)
    q, t = triangulate(x, "qhull"), triangulate(x, "tetgen")
    assert _sets(q.simplices) == _sets(t.simplices)
    assert len(t.dropped) == 0
    assert set(q.hull_vertices.tolist()) == set(t.hull_vertices.tolist())
    # neighbors[s, k] is the tetrahedron across the face opposite vertex k of s
    S, N = t.simplices, t.neighbors
    s, k = np.nonzero(N >= 0)
    face = np.sort(np.where(np.arange(4)[None, :] == k[:, None], -1, S[s]), axis=1)[:, 1:]
    other = np.sort(S[N[s, k]], axis=1)
    shared = (face[:, :, None] == other[:, None, :]).any(axis=2).all(axis=1)
    assert shared.all()
    assert (N < 0).sum() == (q.neighbors < 0).sum()     # the same hull faces


@pytest.mark.parametrize("box", [None, 1.0])
@pytest.mark.parametrize("kind", ["uniform", "sheet", "clumps"])
def test_tetgen_densities_equal_qhulls(kind, box):
    """Open (hull NaN in the same places) and periodic sets. Only the order in which simplex
    volumes are summed differs: measured up to 4e-16; bound 1e-13."""
    rng = np.random.default_rng(22)
    x = {"uniform": lambda: rng.random((3000, 3)), "clumps": lambda: clustered(3000, rng),
         "sheet": lambda: np.column_stack([rng.random((3000, 2)),
                                           np.mod(0.5 + 0.02 * rng.standard_normal(3000), 1)])
         }[kind]()
    m = 0.5 + rng.random(len(x))
    a = dtfe.density(x, m, box=box, backend="qhull")
    b = dtfe.density(x, m, box=box, backend="tetgen")
    assert (np.isnan(a) == np.isnan(b)).all()
    ok = ~np.isnan(a)
    assert np.abs(b[ok] / a[ok] - 1.0).max() < 1e-13


def test_tetgen_open_and_rotated_lattices_are_exact():
    """TetGen splits a cube of the lattice without flat tetrahedra (Qhull's split has them):
    another valid Delaunay tessellation, whose cospherical cells dtfe.topology merges, so the
    interior density is exact and the same as Qhull's."""
    x = lattice(8, 3)
    t = dtfe.Tessellation(x, backend="tetgen")
    rho = t.density(np.full(len(x), 1.0 / len(x)))
    assert np.abs(rho[~t.on_hull] - 1.0).max() < 1e-12
    assert np.isnan(rho[t.on_hull]).all() and t.on_hull.sum() == len(x) - 6 ** 3
    assert t.stats["degenerate_simplices"] > 0
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    y = lattice(10, 3) @ rot.T
    a, b = dtfe.density(y, 1.0), dtfe.density(y, 1.0, backend="tetgen")
    assert (np.isnan(a) == np.isnan(b)).all()
    assert np.nanmax(np.abs(b / a - 1.0)) < 1e-12


def test_tetgen_resolves_a_pair_qhull_drops():
    """Two particles 1e-13 of the extent apart in an open set: Qhull leaves one out (reported,
    test_dtfe's test_close_points_reported_for_what_they_are); TetGen's exact predicates keep
    both, the tetrahedra fill the convex hull (their volumes sum to its volume to 1e-12) and
    the pair gets finite densities."""
    from scipy.spatial import ConvexHull
    rng = np.random.default_rng(23)
    x = 0.1 + 0.8 * rng.random((3000, 3))
    x[1] = x[0] + 1e-13
    with pytest.raises(ValueError, match="too close"):
        dtfe.density(x, 1.0)
    tri = triangulate(x, "tetgen")
    P = x[tri.simplices]
    V = np.abs(np.einsum("ij,ij->i", np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]),
                         P[:, 3] - P[:, 0])).sum() / 6.0
    assert len(tri.dropped) == 0 and abs(V / ConvexHull(x).volume - 1.0) < 1e-12
    t = dtfe.Tessellation(x, backend="tetgen")
    rho = t.density(np.ones(len(x)))
    assert not t.on_hull[:2].any() and np.isfinite(rho[:2]).all()


def test_tetgen_in_the_hydro_step():
    """The DTFE estimator with backend tetgen: density, Jacobian and accelerations as with
    Qhull to round-off (1e-12 of the largest)."""
    from hydro.estimators import get_estimator
    from hydro.forces import pressure_acceleration
    rng = np.random.default_rng(24)
    x = clustered(1500, rng)
    m = 0.5 + rng.random(len(x))
    P = 1.0 + rng.random(len(x))
    ra = get_estimator("dtfe").compute(x, m, np.ones(3))
    rb = get_estimator("dtfe", backend="tetgen").compute(x, m, np.ones(3))
    assert np.abs(rb.rho / ra.rho - 1.0).max() < 1e-12
    aa = pressure_acceleration(ra.jacobian, m, P, ra.rho)
    ab = pressure_acceleration(rb.jacobian, m, P, rb.rho)
    assert np.abs(ab - aa).max() < 1e-12 * np.abs(aa).max()
