"""Atomic rates, heating efficiencies and cooling functions against published/derived values.

Check values "derived" are those of /work/shared/reference/ism-data.md (computed there from
the published fits and quoted to 3 significant digits, hence the 0.5 % tolerances).
"""
import numpy as np
import pytest

from hydro.ism import ThermalModel
from hydro.ism.abundances import ELEMENTS, abundances
from hydro.ism.cooling import dalgarno_mccray_lambda, koyama_inutsuka_lambda
from hydro.ism.heating import cr_heat_per_ionization, photoelectric_efficiency
from hydro.ism.rates import (collisional_ionization_rate, dielectronic_hep,
                             recombination_rate, secondary_ionizations)
from hydro.ism.tables import T_GRID, element_cooling, element_tables

RTOL_3DIGITS = 5e-3  # values quoted to 3 significant digits


@pytest.mark.parametrize("species, T, ref", [
    ("H", 1e4, 7.46e-16), ("H", 2e4, 3.00e-12), ("He", 2e4, 1.94e-15)])
def test_voronov_check_values(species, T, ref):
    # ism-data.md 1, derived from Voronov (1997) Table 1
    assert collisional_ionization_rate(T, species) == pytest.approx(ref, rel=RTOL_3DIGITS)


def test_voronov_cut_at_large_U():
    # Fi sets the rate to 0 for U = dE/kT > 80 (H: T < 1973 K); rate must be exactly 0 there
    assert collisional_ionization_rate(1500.0, "H") == 0.0


@pytest.mark.parametrize("species, ref", [("H+", 2.68e-13), ("He++", 2.19e-12)])
def test_verner_ferland_at_1e4(species, ref):
    # ism-data.md 2a, derived at 1e4 K for the Fi "case b" H set and the He++ set
    assert recombination_rate(1e4, species) == pytest.approx(ref, rel=RTOL_3DIGITS)


def test_verner_ferland_hep_radiative_at_1e4():
    # ism-data.md 2a: 4.84e-13 for the 9.356e-10 set; the DR term is negligible at 1e4 K
    rad = recombination_rate(1e4, "He+", dielectronic=False)
    assert rad == pytest.approx(4.84e-13, rel=RTOL_3DIGITS)
    assert recombination_rate(1e4, "He+") == pytest.approx(rad, rel=1e-12)


def test_h_recombination_close_to_case_b():
    # Osterbrock & Ferland: alpha_B(1e4 K) = 2.59e-13; the Fi set is a fit, 5 % is its accuracy
    assert recombination_rate(1e4, "H+") == pytest.approx(2.59e-13, rel=0.05)


def test_dielectronic_hep_at_1e5():
    # ism-data.md 2b: the T form of Aldrovandi & Pequignot gives 6.11e-13 at 1e5 K
    assert dielectronic_hep(1e5) == pytest.approx(6.11e-13, rel=RTOL_3DIGITS)


def test_secondary_ionizations_neutral_limit():
    # phi_H(x -> 0) = (E/13.6 - 1) 0.39 and phi_He = (E/24.6 - 1) 0.055 at E = 35 eV (exact)
    fh, fhe = secondary_ionizations(np.array([0.0, 1.0]))
    assert fh[0] == pytest.approx((35 / 13.6 - 1) * 0.39, rel=1e-12)
    assert fhe[0] == pytest.approx((35 / 24.6 - 1) * 0.055, rel=1e-12)
    assert fh[1] == 0.0 and fhe[1] == 0.0   # no secondaries in fully ionized gas


@pytest.mark.parametrize("G0, T, ne, ref", [(1.7, 100.0, 0.01, 0.0267), (1.7, 8000.0, 0.02, 0.0257)])
def test_photoelectric_efficiency_check_values(G0, T, ne, ref):
    # ism-data.md 8 (eq. 2.16 without Fi's cutoff)
    assert photoelectric_efficiency(G0, T, ne) == pytest.approx(ref, rel=RTOL_3DIGITS)


def test_photoelectric_cutoff_factor():
    # Fi's exp(-(T/2e4)^2): exactly exp(-1/4) at 1e4 K
    e0 = photoelectric_efficiency(1.7, 1e4, 0.02)
    assert photoelectric_efficiency(1.7, 1e4, 0.02, cutoff=True) == pytest.approx(
        e0 * np.exp(-0.25), rel=1e-12)


def test_cr_heat_per_ionization_limits():
    # fully ionized gas: all of the 35 eV goes to heat (f1 -> 0.9971, 1/(1 - f1) dominates);
    # weakly ionized: a fraction of ~0.1-0.2 (Dalgarno & McCray 1972; Wolfire et al. 1995)
    x = np.array([1e-4, 1e-3, 1e-2, 0.1, 1.0])
    eh = cr_heat_per_ionization(x)
    assert eh[-1] == pytest.approx(35.0, rel=0.01)
    assert 0.1 * 35 < eh[0] < 0.25 * 35
    assert np.all(np.diff(eh) > 0)


def test_koyama_inutsuka_function():
    # KI02 corrected: Lambda/Gamma = 1e7 exp(-1.184e5/(T+1000)) + 1.4e-2 sqrt(T) exp(-92/T)
    T = np.array([20.0, 184.0, 5040.0])
    ref = 2e-26 * (1e7 * np.exp(-1.184e5 / (T + 1e3)) + 1.4e-2 * np.sqrt(T) * np.exp(-92 / T))
    np.testing.assert_allclose(koyama_inutsuka_lambda(T), ref, rtol=1e-12)
    # ism-data.md 9: n = Gamma/Lambda at the extrema, n(184 K) = 8.7, n(5040 K) = 0.99
    np.testing.assert_allclose(2e-26 / koyama_inutsuka_lambda(T[1:]), [8.7, 0.99], rtol=0.01)


def test_dm_fit_against_dm72_curve():
    # The x_e = 0.01 DM72 curve (piecewise fit in ism-data.md 5b) between 50 K and 1e4 K;
    # a factor of 2 covers the different abundances (DM72 vs GS98) and the ions (N, S, Ne
    # fine-structure lines) that our fit leaves out.
    T = np.array([50.0, 100.0, 300.0, 1e3, 3e3, 6e3, 9e3])
    dm72 = np.array([1.52e-28 * 50**0.997, 1.52e-28 * 100**0.997, 3.06e-27 * 300**0.431,
                     5.28e-27 * 1e3**0.352, 5.28e-27 * 3e3**0.352, 2.64e-26 * 6e3**0.152,
                     3.13e-27 * 9e3**0.396])
    ratio = dalgarno_mccray_lambda(T, x_e=0.01) / dm72
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio


def test_dm_fit_terms_scale_with_xe():
    # electron-impact terms are linear in x_e; H-impact terms do not depend on it
    T = np.array([100.0, 3000.0])
    l0, l1, l2 = (dalgarno_mccray_lambda(T, x_e=x) for x in (0.0, 0.1, 0.2))
    np.testing.assert_allclose(l2 - l0, 2 * (l1 - l0), rtol=1e-12)
    assert np.all(l0 > 0)


def test_tables_at_nodes_and_missing_H_terms():
    # at grid nodes the interpolant returns the tabulated value; H, He, N, Ne have no H term
    le, lh = element_tables()
    i = np.array([20, 60, 100])
    np.testing.assert_allclose(element_cooling(T_GRID[i], "C", "e"), le[2, i], rtol=1e-10)
    for el in ("H", "He", "N", "Ne"):
        assert not lh[ELEMENTS.index(el)].any()


def test_model_cooling_is_eq_2_14():
    # Lambda / n_H^2 of model D equals sum_X A_X (x_e L^e_X + L^H_X) with its own x_e
    m = ThermalModel("D", Z=0.5)
    T = np.array([30.0, 300.0, 3e3, 8e3, 3e4, 1e6])
    n = 0.7
    r = m.rates(n, T)
    a = abundances("solar", 0.5)
    ref = sum(a[i] * (r.x_e * element_cooling(T, el, "e") + element_cooling(T, el, "H"))
              for i, el in enumerate(ELEMENTS))
    np.testing.assert_allclose(r.Lambda / n**2, ref, rtol=1e-10)


def test_heating_formula_model_A():
    # eq. 2.15 with eps = 0.05 and Fi's cutoff, plus CR heating (eq. 2.17) at x_e = 0.1
    from hydro.units import EV
    m = ThermalModel("A", G0=3.0)
    n, T = 2.0, 500.0
    r = m.rates(n, T)
    ref = 1e-24 * 0.05 * np.exp(-(T / 2e4) ** 2) * n * 3.0 \
        + n * 1.8e-17 * cr_heat_per_ionization(0.1) * EV
    assert r.Gamma == pytest.approx(ref, rel=1e-12)
