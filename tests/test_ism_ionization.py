"""H/He ionization equilibrium (seed eqs. 2.10-2.12) and its lookup table."""
import numpy as np
import pytest

from hydro.ism import ThermalModel
from hydro.ism.abundances import composition_constants
from hydro.ism.ionization import electron_fraction

FLOOR = composition_constants("solar")["low_ip"]   # A_C + A_Si + A_Fe = 3.985e-4


def test_cie_high_T_fully_ionized():
    # H and He fully ionized: x_e = 1 + 2 y_He + C,Si,Fe floor = 1.1704; at 1e7 K the
    # residual He+ fraction is < 1e-4 (Voronov vs Verner-Ferland)
    x = electron_fraction(np.array([1e7, 1e8]), 1.0)
    np.testing.assert_allclose(x, 1 + 2 * 0.085 + FLOOR, rtol=1e-4)


def test_floor_at_low_T_high_n():
    # at 10 K and n = 1e3, cosmic rays (zeta/n = 1.8e-20 cm^3 s^-1) add only ~1 % of the
    # C+Si+Fe electrons: x_e sits on the floor from above
    x = electron_fraction(10.0, 1e3)
    assert FLOOR <= x < 1.02 * FLOOR


def test_floor_scales_with_Z_and_no_cr():
    # without cosmic rays and at 100 K hydrogen is neutral: x_e = Z * floor to 1e-6
    for Z in (0.1, 1.0, 3.0):
        x = electron_fraction(100.0, 1.0, zeta_cr=0.0, Z=Z, exact=True)
        assert x == pytest.approx(Z * FLOOR, rel=1e-6)


@pytest.mark.parametrize("T", [30.0, 300.0, 3000.0, 8000.0])
def test_xe_decreases_with_density(T):
    # at fixed zeta_CR the ionization per H falls as recombination (~n_e n) outpaces
    # cosmic-ray ionization (~n)
    n = np.logspace(-3, 3, 25)
    x = electron_fraction(np.full_like(n, T), n)
    assert np.all(np.diff(x) < 0)


def test_cr_dominated_balance():
    # at 100 K and n = 1, CR ionization balances radiative recombination: check
    # x(H+) n_e alpha_H = xi_CR x(H0) with the solved x_e (He contributes < 1 %)
    from hydro.ism.rates import recombination_rate, secondary_ionizations
    n, T, zeta = 1.0, 100.0, 1.8e-17
    x = electron_fraction(T, n, exact=True)
    xh = x - FLOOR
    fh, fhe = secondary_ionizations(x)
    xi = zeta * (1 + fh + fhe)
    lhs = xh * x * n * recombination_rate(T, "H+")
    assert lhs == pytest.approx(xi * (1 - xh), rel=0.02)


def test_table_matches_direct_solution():
    # trilinear table (0.0125 dex in T, 0.1 dex in zeta/n, 0.25 dex in the floor) against the
    # direct fixed-point solution: measured max error 1.1 %, bound 2 %
    rng = np.random.default_rng(3)
    N = 20000
    T = 10 ** rng.uniform(1, 8.9, N)
    n = 10 ** rng.uniform(-3, 3, N)
    Z = 10 ** rng.uniform(-1, 0.5, N)
    a = electron_fraction(T, n, Z=Z)
    b = electron_fraction(T, n, Z=Z, exact=True)
    assert np.max(np.abs(a / b - 1)) < 0.02


def test_models_xe_modes():
    # A and B: x_e = 0.1 below ~1.2e4 K, CIE above; DM: fixed at all T; D: solved
    T = np.array([100.0, 5000.0, 1e6])
    a = ThermalModel("A").electron_fraction(1.0, T)
    np.testing.assert_allclose(a[:2], 0.1)
    assert a[2] == pytest.approx(1.1704, rel=1e-3)
    np.testing.assert_allclose(ThermalModel("dalgarno-mccray", x_e=0.03).electron_fraction(1.0, T),
                               0.03)
    np.testing.assert_allclose(ThermalModel("D").electron_fraction(1.0, T),
                               electron_fraction(T, 1.0), rtol=1e-12)
