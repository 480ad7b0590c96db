"""Thermal-equilibrium curves and the unstable pressure range (seed ch. 2.4)."""
import numpy as np
import pytest

from hydro.ism import ThermalModel, equilibrium_curve, equilibrium_roots


def test_koyama_inutsuka_pmin_pmax():
    # ism-data.md 9 (derived for the KI02 function, P/k = n T with n = n_H):
    # P_min/k = 1.60e3 at n = 8.7, P_max/k = 5.01e3 at n = 0.99 — quoted to 2-3 digits, so 1 %
    c = equilibrium_curve(ThermalModel("koyama-inutsuka"))
    assert c.P_min_over_k == pytest.approx(1.60e3, rel=0.01)
    assert c.n_at_P_min == pytest.approx(8.7, rel=0.01)
    assert c.P_max_over_k == pytest.approx(5.01e3, rel=0.01)
    assert c.n_at_P_max == pytest.approx(0.99, rel=0.01)


@pytest.fixture(scope="module")
def abcd():
    return {k: equilibrium_curve(ThermalModel(k, G0=10), num=121) for k in "ABCD"}


def test_model_D_has_narrowest_unstable_range(abcd):
    # seed ch. 2.4.1: "the range of pressures for which the ISM is unstable will be much
    # greater in the simpler models" (Fig. 2.6, G0 = 10); widths compared in log P
    w = {k: np.log10(c.P_max_over_k / c.P_min_over_k) for k, c in abcd.items()}
    assert all(w["D"] < w[k] for k in "ABC"), w


def test_model_D_branches(abcd):
    # seed ch. 4.2.1 / Fig. 2.6: warm (T ~ 1e4 K, x_e ~ 0.1) at low n, cold (T < 100 K,
    # x_e < 1e-3) at high n; bounds a factor 2-3 around the quoted values
    c = abcd["D"]
    lo, hi = c.n <= 3e-3, c.n >= 1e3
    assert np.all((c.T[lo] > 5e3) & (c.T[lo] < 2e4))
    assert np.all((c.x_e[lo] > 0.05) & (c.x_e[lo] < 0.3))
    assert np.all(c.T[hi] < 100) and np.all(c.x_e[hi] < 1e-3)
    # A and B (x_e = 0.1) overestimate the ionization, hence the cooling, at high n: their
    # cold branch is colder than D's (seed ch. 2.4.1)
    assert abcd["A"].T[-1] < c.T[-1] and abcd["B"].T[-1] < abcd["D"].T[-1]


def test_unstable_range_is_where_dP_dn_negative(abcd):
    # between n(P_max) and n(P_min) the curve's P decreases, outside it increases nearby
    c = abcd["D"]
    inside = (c.n > c.n_at_P_max * 1.05) & (c.n < c.n_at_P_min / 1.05)
    assert inside.sum() > 3
    assert np.all(np.diff(c.P_over_k[inside]) < 0)
    assert c.P_min_over_k < c.P_max_over_k and c.n_at_P_max < c.n_at_P_min


def test_curve_points_are_equilibria():
    # Gamma = Lambda on the curve (to the root tolerance) and each point is a stable root
    m = ThermalModel("C", G0=3.0)
    c = equilibrium_curve(m, num=31)
    r = m.rates(c.n, c.T)
    np.testing.assert_allclose(r.Gamma, r.Lambda, rtol=1e-8)
    roots, stable = equilibrium_roots(m, c.n)
    for i in range(c.n.size):
        k = np.nanargmin(np.abs(roots[i] - c.T[i]))
        assert stable[i, k]


def test_dm_fit_unstable_range_depends_on_xe():
    # the two-phase-box model family: lower x_e -> less cooling -> higher pressures
    c01 = equilibrium_curve(ThermalModel("dalgarno-mccray", G0=1.7, x_e=0.01), num=81)
    c1 = equilibrium_curve(ThermalModel("dalgarno-mccray", G0=1.7, x_e=0.1), num=81)
    assert c01.P_max_over_k > c1.P_max_over_k and c01.P_min_over_k > c1.P_min_over_k


def test_json_dict_keys():
    c = equilibrium_curve(ThermalModel("D"), num=41)
    d = c.to_dict()
    for k in ("n", "T", "P_over_k", "x_e", "P_min_over_k", "n_at_P_min", "P_max_over_k",
              "n_at_P_max"):
        assert k in d
