"""The optional H2 cooling (seed ch. 6 [L2021]; Fi's H2.Hcool after Le Bourlot et al. 1999):
the table as read, its interpolation, the term it adds to Lambda, the integrator and the
cooling effect passing x_H2 = f_H2 / 2 through."""
import numpy as np
import pytest

from hydro import scene as S
from hydro.ism import ThermalModel, implicit_step
from hydro.ism.cooling import h2_cooling_function
from hydro.ism.tables import DATA_DIR
from hydro.schema import InputError


def file_rows():
    with open(DATA_DIR / "H2.Hcool") as fh:
        fh.readline()
        return np.loadtxt(fh, max_rows=61 * 9)


def test_table_nodes_are_the_file_and_the_interpolation_is_fis():
    rows = file_rows()
    T, n = 10.0 ** rows[:, 0], 10.0 ** rows[:, 1]
    got = np.log10(h2_cooling_function(T, n))
    assert np.abs(got - rows[:, 2]).max() < 1e-9
    # linear in T between the 0.05-dex nodes and linear in n between the 0.5-dex density
    # nodes (as Fi); n clamped to [2, 2e4], T above 1e4 K held at 1e4 K
    n0, n1 = 10 ** 0.30103, 10 ** 0.80103
    a, b = h2_cooling_function(1000.0, n0), h2_cooling_function(1000.0, n1)
    assert h2_cooling_function(1000.0, 0.3 * n0 + 0.7 * n1) == pytest.approx(
        0.3 * a + 0.7 * b, rel=1e-12)
    t0, t1 = 10 ** 3.0, 10 ** 3.05
    c, d = h2_cooling_function(t0, 10.0), h2_cooling_function(t1, 10.0)
    assert h2_cooling_function(0.5 * (t0 + t1), 10.0) == pytest.approx(0.5 * (c + d),
                                                                          rel=1e-12)
    assert h2_cooling_function(1000.0, 0.1) == h2_cooling_function(1000.0, 10 ** 0.30103)
    assert h2_cooling_function(1000.0, 1e6) == h2_cooling_function(1000.0, 10 ** 4.30103)
    assert h2_cooling_function(3e4, 10.0) == h2_cooling_function(1e4, 10.0)


def test_low_density_limit_against_galli_palla():
    """Against the independent fit of Galli & Palla (1998, A&A 335, 403) to the H2-H
    low-density cooling: log L = -103 + 97.59 lt - 48.05 lt^2 + 10.80 lt^3 - 0.9032 lt^4.
    Le Bourlot's rates lie below it by a factor 1.5 (100 K) to 2.4 (1000 K) here; a unit
    or per-molecule/per-H slip (x2, x10) would leave this band."""
    T = np.array([100.0, 200.0, 300.0, 500.0, 1000.0])
    lt = np.log10(T)
    gp = 10 ** (-103.0 + 97.59 * lt - 48.05 * lt ** 2 + 10.80 * lt ** 3 - 0.9032 * lt ** 4)
    ratio = h2_cooling_function(T, 2.0) / gp
    assert np.all((ratio > 0.35) & (ratio < 0.8)), ratio


def test_rates_add_n2_xh2_L_and_nothing_without_the_option():
    m = ThermalModel(model="D", Z=0.2, h2_cooling=True)
    m0 = ThermalModel(model="D", Z=0.2)
    n = np.array([1.0, 10.0, 100.0])
    for T in (100.0, 1000.0, 3000.0):
        extra = m.rates(n, T, x_H2=0.25).Lambda - m0.rates(n, T).Lambda
        assert np.allclose(extra, n * n * 0.25 * h2_cooling_function(T, n), rtol=1e-12)
        assert np.array_equal(m.rates(n, T).Lambda, m0.rates(n, T).Lambda)   # x_H2 = 0
        assert np.array_equal(m0.rates(n, T, x_H2=0.25).Lambda, m0.rates(n, T).Lambda)
        # the heating and the ionisation do not see H2
        assert np.array_equal(m.rates(n, T, x_H2=0.25).Gamma, m0.rates(n, T).Gamma)
    with pytest.raises(ValueError, match="f_H2 / 2"):
        m.rates(1.0, 100.0, x_H2=0.8)
    with pytest.raises(ValueError, match="x_H2"):
        m.rates(1.0, 100.0, x_H2=-0.1)


def test_integrator_sees_the_h2_term():
    """A short implicit step: (u1 - u0)/dt -> net(T0)/rho with the H2 term (first order:
    dt = 1e-4 t_cool); equilibrium with H2 at a root of the full net rate, and colder."""
    m = ThermalModel(model="D", Z=0.2, h2_cooling=True)
    n, T0, x = np.array([1.0, 3.0, 10.0]), 2000.0, 0.25
    r = m.rates(n, T0, x_H2=x)
    dt = 1e-4 * r.t_cool
    T1, u1 = implicit_step(m, n, dt, u=r.u, x_H2=x)
    assert np.allclose((u1 - r.u) / dt, r.net / r.rho, rtol=2e-3)
    T1_0, u1_0 = implicit_step(m, n, dt, u=r.u)
    assert np.all(u1 < u1_0)
    Teq = m.equilibrium_temperature(n, T_start=8000.0, x_H2=x)
    Teq0 = m.equilibrium_temperature(n, T_start=8000.0)
    rq = m.rates(n, Teq, x_H2=x)
    assert np.all(np.abs(rq.net) < 1e-6 * rq.Lambda)
    # measured at n = 1: 279 K against 462 K without H2 (weaker at higher n)
    assert Teq[0] < 0.7 * Teq0[0] and np.all(Teq <= Teq0)


BOX = ["ic.n=512", "run.t_end='0.5 Myr'", "effects.h2.dispersion=fixed",
       "effects.h2.sigma_fixed=3.0", "effects.h2.f_initial=0.2"]


def test_cooling_effect_passes_half_the_h2_fraction():
    r = S.load("two-phase-box-small", BOX + ["effects.cooling.h2_cooling=true"])
    sim, _ = S.build(r)
    cool = next(e for e in sim.effects if e.name == "cooling")
    assert cool.model.h2_cooling
    sim.particles.fields["H2Fraction"][:sim.n_gas] = np.linspace(0.0, 0.9, sim.n_gas)
    n_H, u0 = cool._state(sim)
    dt = 0.01
    expect_T, _ = implicit_step(cool.model, n_H, sim.units.to_cgs(dt, "time"), u=u0,
                                G0=cool._G0(sim),
                                x_H2=0.5 * sim.particles.fields["H2Fraction"][:sim.n_gas])
    cool.sources(sim, dt)
    assert np.allclose(sim.particles.fields["Temperature"][:sim.n_gas], expect_T, rtol=1e-12)


def test_h2_cooling_needs_the_h2_effect():
    with pytest.raises(InputError, match="h2 effect"):
        S.load("two-phase-box-small", ["effects.cooling.h2_cooling=true"])
