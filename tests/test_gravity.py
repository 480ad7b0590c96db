"""Self-gravity (hydro.gravity): spline softening, direct summation, bad input."""
import numpy as np
import pytest
from scipy.integrate import quad

from hydro import gravity
from hydro.gravity import softening
from sph.kernel import W

# ------------------------------------------------------------------------ softening kernels

H = 0.37   # an arbitrary support eps_i + eps_j


def _spline_mass_and_potential(r, H):
    # the spline mass distribution rho = W(s, H/2) of unit mass (sph.kernel's M4, support H):
    # M(<r) = 4 pi int_0^r s^2 rho ds, Phi/G = -M/r - 4 pi int_r^H s rho ds; split at the
    # kernel's break s = H/2 so adaptive quadrature of the polynomial pieces is exact to 1e-13
    def integral(f, a, b):
        pts = [a] + [p for p in (H / 2,) if a < p < b] + [b]
        return sum(quad(f, lo, hi, epsabs=0, epsrel=1e-13)[0] for lo, hi in zip(pts, pts[1:]))
    rho = lambda s: float(W(s, H / 2))   # noqa: E731
    M = integral(lambda s: 4 * np.pi * s * s * rho(s), 0.0, r)
    outer = integral(lambda s: 4 * np.pi * s * rho(s), r, H) if r < H else 0.0
    return M, -M / r - outer


def test_softening_matches_spline_mass_distribution():
    for u in [0.013, 0.2, 0.4999, 0.5, 0.5001, 0.73, 0.99, 1.0]:
        r = u * H
        M, phi = _spline_mass_and_potential(r, H)
        assert abs(softening.force_factor(r, H) * r ** 3 / M - 1) < 1e-12, u
        assert abs(softening.potential_factor(r, H) / phi - 1) < 1e-12, u
    # centre: f(0) = 32/3 / H^3 (the density 8/(pi H^3) times 4 pi / 3), p(0) = -2.8 / H
    assert softening.force_factor(0.0, H) == pytest.approx(32 / 3 / H ** 3, rel=1e-15)
    assert softening.potential_factor(0.0, H) == pytest.approx(-2.8 / H, rel=1e-15)


def test_softening_exactly_newtonian_beyond_support():
    r = H * np.array([1.0, 1.0 + 1e-15, 1.5, 10.0, 1e6])
    assert np.array_equal(softening.force_factor(r, H), 1.0 / r ** 3)
    assert np.array_equal(softening.potential_factor(r, H), -1.0 / r)
    # H = 0: the Newtonian point mass everywhere
    assert softening.force_factor(0.5, 0.0) == 8.0 and softening.potential_factor(0.5, 0.0) == -2.0


def test_softening_force_is_minus_potential_derivative():
    # a = -grad Phi = -G m (dp/dr) x / r, so f = (1/r) dp/dr; central differences with step 1e-6 H: truncation ~1e-12 relative away
    # from the break points (the third derivative jumps at u = 1/2 and 1), round-off ~1e-10
    u = np.array([0.05, 0.21, 0.37, 0.49, 0.51, 0.66, 0.8, 0.97, 1.3])
    r, d = u * H, 1e-6 * H
    dp = (softening.potential_factor(r + d, H) - softening.potential_factor(r - d, H)) / (2 * d)
    f = softening.force_factor(r, H)
    assert np.abs(dp / r / f - 1).max() < 1e-8
    # C1 at the break points: value and slope continuous
    for ub in (0.5, 1.0):
        lo, hi = ub * H * (1 - 1e-12), ub * H * (1 + 1e-12)
        assert abs(softening.force_factor(lo, H) / softening.force_factor(hi, H) - 1) < 1e-10
        assert abs(softening.potential_factor(lo, H) / softening.potential_factor(hi, H) - 1) < 1e-10


def test_self_potential_convention():
    # -1.4 G m / eps: the spline self-potential with H = eps + eps
    assert gravity.self_potential(2.0, 0.5, 3.0) == pytest.approx(3.0 * 2.0 * -2.8 / 1.0)


# ------------------------------------------------------------------------ direct summation

def test_two_particles_newtonian_beyond_softening():
    m = np.array([2.0, 5.0])
    eps = np.array([0.1, 0.3])     # pair support H = 0.4
    for d in [0.4, 0.41, 3.0]:
        x = np.array([[0.1, -0.2, 0.3], [0.1 + d * 0.6, -0.2 + d * 0.8, 0.3]])
        acc, pot = gravity.direct(x, m, eps, G=1.7)
        n = (x[1] - x[0]) / d
        # exactly Newtonian (to the last bits of the separation's round-off)
        assert np.allclose(acc[0], 1.7 * 5.0 / d ** 2 * n, rtol=1e-14, atol=0)
        assert np.allclose(acc[1], -1.7 * 2.0 / d ** 2 * n, rtol=1e-14, atol=0)
        assert pot[0] == pytest.approx(-1.7 * 5.0 / d, rel=1e-14)
        assert pot[1] == pytest.approx(-1.7 * 2.0 / d, rel=1e-14)
    # inside the support: the spline, with the same H for both (equal and opposite forces)
    x = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    acc, pot = gravity.direct(x, m, eps, G=1.0)
    f = softening.force_factor(0.1, 0.4)
    assert acc[0, 0] == pytest.approx(5.0 * f * 0.1, rel=1e-14)
    assert acc[0, 0] < 5.0 / 0.1 ** 2          # weaker than Newtonian
    assert 2.0 * acc[0, 0] == pytest.approx(-5.0 * acc[1, 0], rel=1e-14)
    assert pot[0] == pytest.approx(5.0 * softening.potential_factor(0.1, 0.4), rel=1e-14)


def test_cube_centre_exact():
    # a particle at the centre of 8 equal masses on the vertices of a cube of side 2:
    # Phi = -G 8 m / sqrt(3), a = 0 by symmetry (round-off only)
    v = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    x = np.vstack([[0.0, 0.0, 0.0], v + 0.25]) - [0.0, 0.0, 0.0]
    x[0] = 0.25
    acc, pot = gravity.direct(x, np.r_[1.0, np.full(8, 3.0)], 0.01, G=2.0)
    assert pot[0] == pytest.approx(-2.0 * 8 * 3.0 / np.sqrt(3.0), rel=1e-14)
    assert np.abs(acc[0]).max() < 1e-14 * 2.0 * 3.0


def test_momentum_conservation():
    rng = np.random.default_rng(3)
    n = 500
    x = rng.normal(size=(n, 3))
    m = rng.uniform(0.5, 2.0, n)
    eps = rng.uniform(0.0, 0.3, n)      # many pairs inside their softening
    acc, _ = gravity.direct(x, m, eps, G=1.0)
    total = (m[:, None] * acc).sum(axis=0)
    scale = (m[:, None] * np.abs(acc)).sum(axis=0)
    # each pair force is equal and opposite to round-off: |sum| / sum |.| ~ 1e-16 sqrt(N)
    assert np.abs(total / scale).max() < 1e-14


@pytest.fixture(scope="module")
def plummer():
    # Plummer sphere M = a = G = 1, N = 1e4, eps = 1e-3 (far below the spacing ~0.05 at the
    # centre), with its direct-sum forces: the reference for the tree tests as well
    n = 10000
    x = gravity.Plummer(1.0, 1.0, G=1.0).sample(n, seed=0)
    m = np.full(n, 1.0 / n)
    acc, pot = gravity.direct(x, m, 1e-3, G=1.0)
    return x, m, 1e-3, acc, pot


def test_plummer_potential_against_analytic(plummer):
    x, m, eps, acc, pot = plummer
    n = len(m)
    P = gravity.Plummer(1.0, 1.0, G=1.0)
    r = np.linalg.norm(x, axis=1)
    # E[Phi_i | x_i] = (N-1)/N Phi(r_i) (the N-1 other particles sample the density); over five
    # seeds the mean ratio scattered by 2e-3 and the per-particle rms was 0.0055-0.0067
    ratio = pot / ((n - 1) / n * P.potential(r))
    assert abs(ratio.mean() - 1) < 5e-3
    assert ratio.std() < 1e-2
    # total potential energy 1/2 sum m Phi against -3 pi G M^2 / (32 a) (seed-to-seed 5e-3)
    W = 0.5 * (m * pot).sum()
    assert abs(W / (-3 * np.pi / 32 * (n - 1) / n) - 1) < 1.2e-2
    # radial acceleration against -G M(<r) / r^2 (median: the mean has a heavy noise tail)
    ar = (acc * x).sum(1) / r
    assert abs(np.median(ar / (-(n - 1) / n * P.enclosed_mass(r) / r ** 2)) - 1) < 1e-2


def test_direct_thread_count_and_targets():
    rng = np.random.default_rng(7)
    n = 3000
    x = rng.normal(size=(n, 3))
    m = rng.uniform(0.5, 2.0, n)
    a1, p1 = gravity.direct(x, m, 0.05, G=1.0, n_threads=1)
    a2, p2 = gravity.direct(x, m, 0.05, G=1.0, n_threads=2)
    assert np.array_equal(a1, a2) and np.array_equal(p1, p2)
    idx = np.array([5, 2999, 0, 17, 5])
    at, pt = gravity.direct(x, m, 0.05, G=1.0, targets=idx, n_threads=2)
    assert np.array_equal(at, a1[idx]) and np.array_equal(pt, p1[idx])
    mask = np.zeros(n, bool)
    mask[[3, 9]] = True
    at, _ = gravity.direct(x, m, 0.05, G=1.0, targets=mask)
    assert np.array_equal(at, a1[[3, 9]])


# ------------------------------------------------------------------------ bad input

@pytest.mark.parametrize("solver", ["direct"])
def test_bad_input(solver):
    f = getattr(gravity, solver)
    x = np.random.default_rng(0).normal(size=(10, 3))
    bad = x.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match=r"positions of particles \[4\] are NaN"):
        f(bad, 1.0, 0.1)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        f(x[:, :2], 1.0, 0.1)
    with pytest.raises(ValueError, match=r"masses of particles \[2\] are negative"):
        f(x, np.r_[1.0, 1.0, -1.0, np.ones(7)], 0.1)
    with pytest.raises(ValueError, match=r"masses must be a scalar or have shape \(10,\)"):
        f(x, np.ones(9), 0.1)
    with pytest.raises(ValueError, match=r"softening lengths of particles \[0\] are negative"):
        f(x, 1.0, np.r_[-0.1, np.full(9, 0.1)])
    with pytest.raises(ValueError, match=r"softening lengths of particles \[9\] are NaN"):
        f(x, 1.0, np.r_[np.full(9, 0.1), np.inf])
    with pytest.raises(ValueError, match="G must be finite and positive"):
        f(x, 1.0, 0.1, G=-1.0)
    with pytest.raises(ValueError, match=r"targets \[10\] are not particle indices"):
        f(x, 1.0, 0.1, targets=[0, 10])
    with pytest.raises(ValueError, match="boolean targets mask"):
        f(x, 1.0, 0.1, targets=np.ones(3, bool))
