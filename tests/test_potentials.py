"""Static halo potentials (hydro.gravity.potentials) against the reference sheet's derived values
(reference/galaxy-model.md section 1.3, [D] items), closed forms, quadrature and Poisson."""
import numpy as np
import pytest
from scipy.integrate import quad

from hydro import gravity
from hydro.units import G_CODE

CG = dict(rho0=2e7, r_core=2.0, r_cut=20.0)     # ch. 3/4/6 dIrr halo (and ch. 5 halo B)
HALO_A = dict(rho0=3.2e8, r_core=0.4, r_cut=20.0)  # ch. 5 halo A: 0.32 Msun/pc^3


def _within_quoted(value, quoted, last_digit):
    # the sheet's numbers are rounded: the true value lies within half a unit of the last digit
    return abs(value - quoted) <= 0.5 * last_digit


def test_code_G_is_the_sheet_value():
    # the sheet derives its numbers with 4.30091e-6; ours (CODATA G, IAU Msun) differs by 2e-6
    assert abs(G_CODE / 4.30091e-6 - 1) < 5e-6


@pytest.mark.parametrize("params, M_tot, radii, v_c", [
    (CG, 1.50e10, [1, 2, 6], [17.7, 30.4, 49.2]),
    (HALO_A, 1.10e10, [1, 2, 6], [38.1, 44.7, 49.1]),
])
def test_cored_gaussian_sheet_values(params, M_tot, radii, v_c):
    h = gravity.CoredGaussian(**params)
    assert _within_quoted(h.total_mass, M_tot, 0.01e10)
    v = h.circular_velocity(np.array(radii, dtype=float))
    for vi, qi in zip(v, v_c):
        assert _within_quoted(vi, qi, 0.1), (vi, qi)
    # the table integrates to the closed-form total mass (8-point Gauss-Legendre per log
    # interval of a smooth integrand: round-off level; measured 4e-16 and 2e-15)
    assert abs(h.table_mass / h.total_mass - 1) < 1e-12


def test_cored_gaussian_peak_and_centre():
    h = gravity.CoredGaussian(**CG)
    r = np.linspace(5.0, 20.0, 15001)
    v = h.circular_velocity(r)
    assert _within_quoted(v.max(), 53.6, 0.1)
    assert _within_quoted(r[v.argmax()], 12.4, 0.1)
    # central limit a -> -(4 pi / 3) G rho0 r (harmonic core); at r = 1e-3 r_core the density
    # differs from rho0 by (r/r_core)^2 = 1e-6, and M(<r) by 3/5 of that
    x = np.array([[1e-3, 0.0, 0.0]]) * CG["r_core"]
    a = h.acceleration(x)[0, 0]
    assert abs(a / (-(4 * np.pi / 3) * G_CODE * CG["rho0"] * x[0, 0]) - 1) < 2e-6
    assert np.all(h.acceleration(np.zeros(3)) == 0)


def test_cored_gaussian_mass_by_quadrature():
    # M(r) = 4 pi rho0 r_core^2 [(sqrt(pi)/2) r_cut erf(r/r_cut) - int_0^r e^{-s^2/r_cut^2} /
    # (1 + s^2/r_core^2) ds] (the sheet's formula), with the last integral by adaptive quadrature
    from scipy.special import erf
    rho0, a, c = CG["rho0"], CG["r_core"], CG["r_cut"]
    h = gravity.CoredGaussian(**CG)
    for r in [0.01, 0.37, 2.0, 7.3, 19.0, 55.0]:
        I = quad(lambda s: np.exp(-(s / c) ** 2) / (1 + (s / a) ** 2), 0, r, epsrel=1e-13)[0]
        M = 4 * np.pi * rho0 * a * a * (0.5 * np.sqrt(np.pi) * c * erf(r / c) - I)
        # Hermite interpolation between nodes 0.4 % apart: error ~ (dln r)^4 / 384 ~ 1e-12
        assert abs(h.enclosed_mass(r) / M - 1) < 1e-9, r


def test_nfw_sheet_values():
    h = gravity.NFW(4e7, 6.0)
    v = h.circular_velocity(np.array([2.0, 5.0, 9.0, 14.0, 20.0]))
    for vi, qi in zip(v, [93.8, 119.0, 128.1, 129.7, 127.6]):
        assert _within_quoted(vi, qi, 0.1), (vi, qi)
    assert _within_quoted(h.enclosed_mass(14.0), 5.47e10, 0.01e10)
    # small-x series continues the closed form (switch at x = 1e-3): relative jump < 1e-9
    x = 1e-3 * 6.0
    assert abs(h.enclosed_mass(x * (1 - 1e-12)) / h.enclosed_mass(x * (1 + 1e-12)) - 1) < 1e-9
    # central potential -4 pi G rho_s r_s^2 and finite central force 2 pi G rho_s r_s
    assert h.potential(0.0) == pytest.approx(-4 * np.pi * G_CODE * 4e7 * 36, rel=1e-14)
    g = np.linalg.norm(h.acceleration(np.array([1e-7, 0, 0])))
    assert g == pytest.approx(2 * np.pi * G_CODE * 4e7 * 6, rel=1e-6)


HALOES = {
    "cored-gaussian": lambda: gravity.CoredGaussian(**CG),
    "halo-A": lambda: gravity.CoredGaussian(**HALO_A),
    "nfw": lambda: gravity.NFW(4e7, 6.0),
    "plummer": lambda: gravity.Plummer(1e10, 2.0),
    "hernquist": lambda: gravity.Hernquist(1e10, 2.0),
}
DIRECTION = np.array([1.0, 2.0, 2.0]) / 3.0   # oblique, so no axis is special


def _phi3(h, x):
    return h.potential(np.sqrt((np.asarray(x) ** 2).sum(-1)))


@pytest.mark.parametrize("name", sorted(HALOES))
def test_poisson_equation(name):
    # 7-point Laplacian of Phi(|x|) in 3D, Richardson-extrapolated from steps 1e-2 r and
    # 5e-3 r (the O(h^2) truncation, 1e-4 at h = 3e-3 r in the steep Plummer tail, cancels),
    # against 4 pi G rho. Radii up to 1.5 r_cut, where rho is still e^-2.25 of the core law.
    h = HALOES[name]()
    eye = np.eye(3)
    for r in [0.05, 0.3, 1.0, 3.0, 10.0, 30.0]:
        x = r * DIRECTION
        lap = []
        for step in (1e-2 * r, 5e-3 * r):
            s = -6 * _phi3(h, x) + sum(_phi3(h, x + step * e) + _phi3(h, x - step * e)
                                       for e in eye)
            lap.append(s / step ** 2)
        L = (4 * lap[1] - lap[0]) / 3
        assert abs(L / (4 * np.pi * h.G * h.density(r)) - 1) < 1e-5, (name, r)


@pytest.mark.parametrize("name", sorted(HALOES))
def test_acceleration_is_minus_grad_phi(name):
    # central differences with step 1e-4 r: truncation ~1e-8 r^2 Phi''', round-off
    # 1e-16 Phi / 1e-4; measured < 1e-8 relative for all haloes
    h = HALOES[name]()
    for r in [0.05, 1.0, 10.0, 80.0]:
        x = r * DIRECTION
        step = 1e-4 * r
        grad = np.array([(_phi3(h, x + step * e) - _phi3(h, x - step * e)) / (2 * step)
                         for e in np.eye(3)])
        a = h.acceleration(x)
        assert np.abs(a + grad).max() < 3e-8 * np.abs(a).max(), (name, r)


@pytest.mark.parametrize("cls", [gravity.Plummer, gravity.Hernquist])
def test_tabulated_matches_closed_forms(cls):
    # Tabulated quadrature of the closed-form density. Measured (Plummer / Hernquist): on the
    # table M 2e-10 / 3e-11 and Phi 4e-12 / 5e-7 relative (Hernquist's Phi error is the r^-4
    # tail beyond r_max = 1e3 a, whose slope is still 4 - 3a/r_max); bounds 1e-9 and 1e-6.
    # Inside r_min the power law M ~ r^q with the local slope q at r_min (2 - 3e-4 for
    # Hernquist's cusp) is off by 6.5e-4 at r = 1e-6 (bound 1e-3); Phi there by 1e-8.
    exact = cls(3.0, 0.7, G=1.0)
    r_min, r_max = 1e-4 * 0.7, 1e3 * 0.7
    tab = gravity.Tabulated(exact.density, r_min, r_max, n=3000, G=1.0)
    r = np.geomspace(r_min, r_max, 300)
    assert np.abs(tab.enclosed_mass(r) / exact.enclosed_mass(r) - 1).max() < 1e-9
    assert np.abs(tab.potential(r) / exact.potential(r) - 1).max() < 1e-6
    assert np.abs(tab.circular_velocity(r) / exact.circular_velocity(r) - 1).max() < 1e-9
    inner = np.array([1e-6, 3e-5])
    assert np.abs(tab.enclosed_mass(inner) / exact.enclosed_mass(inner) - 1).max() < 1e-3
    assert np.abs(tab.potential(inner) / exact.potential(inner) - 1).max() < 2e-8
    assert tab.enclosed_mass(0.0) == 0 and np.isfinite(tab.potential(0.0))
    # the power-law continuation beyond r_max recovers the total mass (measured 2e-12 / 3e-6)
    assert abs(tab.total_mass / 3.0 - 1) < 1e-5
    far = 1e4 * 0.7
    assert tab.potential(far) == pytest.approx(-tab.total_mass / far, rel=1e-14)


def test_bad_input():
    with pytest.raises(ValueError, match="rho0"):
        gravity.CoredGaussian(-1.0, 2.0, 20.0)
    with pytest.raises(ValueError, match="r_s"):
        gravity.NFW(4e7, 0.0)
    with pytest.raises(ValueError, match="radii"):
        gravity.NFW(4e7, 6.0).enclosed_mass(np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="shape"):
        gravity.Plummer(1.0, 1.0).acceleration(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="diverges"):
        gravity.Tabulated(lambda r: 1.0 / (r * (1 + r) ** 2), 1e-3, 1e3)  # NFW: ln divergence
    with pytest.raises(ValueError, match="n >= 2000"):
        gravity.Tabulated(gravity.Plummer(1.0, 1.0).density, 1e-3, 1e3, n=100)
