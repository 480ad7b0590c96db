"""SPH interpolation at arbitrary points, grids and slices (sph.interpolate)."""
import numpy as np
import pytest

import sph

N = 4096


@pytest.fixture(scope="module")
def glass():
    x = sph.make_glass(N, 3, iterations=60, seed=1)
    m = np.full(N, 1.0 / N)
    rho, h = sph.density(x, m, n_neighbours=50, box=1.0)
    return x, m, rho, h, sph.Interpolator(x, m, rho, h, box=1.0)


def test_linear_field_in_glass_interior(glass):
    # f = a + b.x. The SPH interpolant is f(x) (sum_j V_j W_j) + grad f . sum_j V_j (x_j - x) W_j
    # (V_j = m_j / rho_j): the partition-of-unity defect times f plus a first-moment term that
    # vanishes for a symmetric kernel in an isotropic set. The defect is the quadrature error
    # of int W = 1 on the particles: 0.6 % at worst on a lattice with the same h (N_nb = 50),
    # 1.4 % measured here with the glass's disorder. Bound 2 %, away from the seam (where a
    # linear field is not periodic) by more than one support.
    x, m, rho, h, I = glass
    b = np.array([0.5, -0.3, 0.2])
    P = 0.3 + 0.4 * np.random.default_rng(0).random((2000, 3))
    exact = 1 + P @ b
    assert np.abs(I(1 + x @ b, P) / exact - 1).max() < 0.02
    assert np.abs(I(np.ones(N), P) - 1).max() < 0.02
    # a vector field (N, 3) is interpolated column by column
    both = I(np.stack([1 + x @ b, np.ones(N), x[:, 0]], 1), P)
    np.testing.assert_allclose(both[:, 0], I(1 + x @ b, P), rtol=1e-14)


def test_interpolated_density_integrates_to_total_mass(glass):
    # The scatter form sum_j m_j W(|x - x_j|, h_j) integrates to sum_j m_j = 1 exactly; on a
    # cell-centred 32^3 grid each kernel is integrated by the periodic midpoint rule with
    # dx = 0.44 h, whose error for the C2 M4 kernel is ~1e-5 (measured 2e-6). Bound 1e-3.
    x, m, rho, h, I = glass
    g = I.grid(rho, (32, 32, 32))
    assert g.shape == (32, 32, 32)
    assert abs(g.mean() - 1.0) < 1e-3
    np.testing.assert_allclose(I.density(np.array([[0.3, 0.4, 0.5]])),
                               I(rho, np.array([[0.3, 0.4, 0.5]])), rtol=1e-14)


def test_periodic_seam_and_images(glass):
    # points across the seam and the images of points give the same values; shifting the set
    # and the query points together changes nothing (to round-off)
    x, m, rho, h, I = glass
    P = np.array([[0.001, 0.5, 0.5], [0.999, 0.999, 0.001], [0.5, 0.0, 0.7]])
    np.testing.assert_allclose(I(rho, P + [1.0, -1.0, 2.0]), I(rho, P), rtol=1e-12)
    s = np.array([0.5, 0.31, 0.77])
    J = sph.Interpolator(np.mod(x + s, 1.0), m, rho, h, box=1.0)
    np.testing.assert_allclose(J(rho, np.mod(P + s, 1.0)), I(rho, P), rtol=1e-12)


def test_slice_matches_point_interpolation(glass):
    x, m, rho, h, I = glass
    img, extent = I.slice(rho, axis=1, at=0.25, resolution=(8, 6))
    assert img.shape == (8, 6) and extent == (0.0, 1.0, 0.0, 1.0)
    # pixel (i, j) is at the centre of cell i along x and cell j along z, y = 0.25
    p = np.array([[(2 + 0.5) / 8, 0.25, (3 + 0.5) / 6]])
    np.testing.assert_allclose(img[2, 3], I(rho, p)[0], rtol=1e-14)


def test_open_set_falls_to_zero_outside():
    rng = np.random.default_rng(3)
    x = rng.random((800, 2))
    rho, h = sph.density(x, 1.0 / 800, n_neighbours=30)
    I = sph.Interpolator(x, 1.0 / 800, rho, h)
    far = np.array([[5.0, 5.0], [-3.0, 0.5]])
    assert (I(rho, far) == 0.0).all()
    g = I.grid(rho, (16, 16))                       # over the bounding box by default
    assert g.shape == (16, 16) and (g > 0).all()
    with pytest.raises(ValueError, match="slice"):
        I.slice(rho)
    with pytest.raises(ValueError, match="one value"):
        I(np.ones(5), far)
