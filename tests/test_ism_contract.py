"""Contract every thermal model must satisfy (one shared suite, parametrised over models)."""
import numpy as np
import pytest

from hydro.ism import MODELS, T_MAX, T_MIN, ThermalModel, implicit_step
from hydro.units import K_B, M_H

RNG = np.random.default_rng(2)
N = 3000
n = 10 ** RNG.uniform(-3, 3, N)
T = 10 ** RNG.uniform(1, 8.9, N)


@pytest.fixture(params=MODELS, scope="module")
def model(request):
    return ThermalModel(request.param, G0=1.7)


def test_rates_finite_and_signed(model):
    r = model.rates(n, T)
    for a in (r.x_e, r.Gamma, r.Lambda, r.u, r.rho, r.mu):
        assert np.all(np.isfinite(a))
    assert np.all(r.Lambda > 0) and np.all(r.Gamma >= 0)
    assert np.all(r.x_e > 0) and np.all(r.x_e < 1.2)


def test_mean_molecular_weight(model):
    # mu between fully ionized (0.61) and neutral (1.25) solar gas; u = 3/2 kT/(mu m_H)
    r = model.rates(n, T)
    assert np.all((r.mu > 0.6) & (r.mu < 1.26))
    np.testing.assert_allclose(r.u, 1.5 * K_B * T / (r.mu * M_H), rtol=1e-12)


def test_neutral_and_ionized_mu():
    # derivation in hydro.ism.model: (1 + 3.971 y_He + metals) / (1 + y_He + metals + x_e)
    from hydro.ism.abundances import ATOMIC_WEIGHT, abundances
    a = abundances("solar")
    mass = (a * ATOMIC_WEIGHT / ATOMIC_WEIGHT[0]).sum()          # 1.3585 m_H per H
    m = ThermalModel("D")
    for dens, temp in ((1e3, 10.0), (1e-2, 1e8)):
        x = float(m.electron_fraction(dens, temp))
        ref = mass / (a.sum() + x)
        assert float(m.mean_molecular_weight(dens, temp)) == pytest.approx(ref, rel=1e-12)
    assert float(m.mean_molecular_weight(1e3, 10.0)) == pytest.approx(1.250, abs=1e-3)
    assert float(m.mean_molecular_weight(1e-2, 1e8)) == pytest.approx(0.602, abs=1e-3)


def test_u_of_T_monotone_and_invertible(model):
    Tg = np.logspace(1, 8.9, 400)
    for dens in (1e-3, 1.0, 1e3):
        u = model.specific_energy(dens, Tg)
        assert np.all(np.diff(u) > 0)
        np.testing.assert_allclose(model.temperature(dens, u), Tg, rtol=1e-9)


def test_step_bounded_and_zero_dt(model):
    dt = 10 ** RNG.uniform(5, 18, N)
    T1 = implicit_step(model, n, dt, T=T)
    assert np.all(np.isfinite(T1)) and np.all((T1 >= T_MIN) & (T1 <= T_MAX))
    # the step moves T the way the net rate points
    net = model.net_rate(n, T)
    assert np.all(np.sign(T1 - T)[np.abs(T1 - T) > 1e-9 * T] == np.sign(net)[np.abs(T1 - T) > 1e-9 * T])
    np.testing.assert_array_equal(implicit_step(model, n, 0.0, T=T), T)
