"""Implicit energy integration at fixed density, and the equilibrium-temperature solver."""
import numpy as np
import pytest

from hydro.ism import (MODELS, T_MAX, T_MIN, ThermalModel, cooling_timestep,
                       equilibrium_temperature, implicit_step)

MODEL_D = ThermalModel("D", G0=1.7)


def rk4_energy(model, n, T0, t_end, fraction=1e-3, G0=None):
    """Fine explicit reference: RK4 in u with steps fraction * t_cool (one particle)."""
    u = float(model.specific_energy(n, T0))
    rho = float(model.rates(n, T0).rho)
    t, ts, Ts = 0.0, [0.0], [T0]

    def f(u):
        T = float(np.clip(model.temperature(n, u), T_MIN, T_MAX))
        return float(model.net_rate(n, T, G0=G0)) / rho, T

    while t < t_end:
        k1, T = f(u)
        dt = min(fraction * rho * u / max(abs(k1 * rho), 1e-300), t_end - t)
        k2, _ = f(u + 0.5 * dt * k1)
        k3, _ = f(u + 0.5 * dt * k2)
        k4, _ = f(u + dt * k3)
        u += dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6
        t += dt
        ts.append(t)
        Ts.append(float(model.temperature(n, u)))
    return np.array(ts), np.array(Ts)


@pytest.mark.parametrize("n, T0", [(1.0, 3000.0), (0.05, 200.0), (30.0, 5e3), (1e-2, 1e6)])
def test_huge_dt_lands_on_equilibrium(n, T0):
    # dt = 1e6 t_cool (t_cool/dt = 1e-6): backward Euler's distance from T_eq scales as
    # t_relax/dt ~ 1e-6, so 1e-4 is a safe bound
    tc = float(MODEL_D.cooling_time(n, T0))
    T1 = implicit_step(MODEL_D, n, 1e6 * tc, T=T0)
    Teq = equilibrium_temperature(MODEL_D, n, T_start=T0)
    assert T1 == pytest.approx(Teq, rel=1e-4)
    assert abs(float(MODEL_D.net_rate(n, Teq))) < 1e-8 * float(MODEL_D.rates(n, Teq).Lambda)


@pytest.mark.parametrize("n, T0", [(1.0, 3000.0), (0.3, 1e4), (10.0, 300.0), (0.01, 1e6)])
def test_small_dt_matches_explicit(n, T0):
    # dt = t_cool / 1e3: the change of T in one step agrees with a fine RK4 integration to
    # 1 % (backward Euler's relative error in the increment is ~ dt / t_cool = 1e-3)
    tc = float(MODEL_D.cooling_time(n, T0))
    dt = tc / 1e3
    T1 = float(implicit_step(MODEL_D, n, dt, T=T0))
    _, Ts = rk4_energy(MODEL_D, n, T0, dt, fraction=1e-5)
    assert (T1 - T0) == pytest.approx(Ts[-1] - T0, rel=0.01)


def test_trajectory_from_1e7_K_follows_the_cooling_curve():
    # a particle at 1e2 K heated to 1e7 K (n = 1) cools back along the same curve as a fine
    # explicit integration: the times at which it passes given temperatures agree to 2 %
    # (implicit steps of 1 % of t_cool: first-order error ~0.5 % per cooling time, summed
    # over the ~4 cooling times of the passage)
    n = 1.0
    T_eq = float(equilibrium_temperature(MODEL_D, n, T_start=100.0))
    t_end = 40 * 3.15576e13
    ts_rk, T_rk = rk4_energy(MODEL_D, n, 1e7, t_end, fraction=2e-3)
    T, t, ts, Ti = np.array([1e7]), 0.0, [0.0], [1e7]
    while t < t_end:
        dt = min(float(cooling_timestep(MODEL_D, n, T[0], fraction=0.01)), t_end - t)
        T = implicit_step(MODEL_D, n, dt, T=T)
        t += dt
        ts.append(t)
        Ti.append(float(T[0]))
    ts, Ti = np.array(ts), np.array(Ti)
    assert np.all(np.diff(Ti) <= 0)   # monotone cooling (the explicit reference jitters at the end)
    for level in (3e6, 1e6, 3e5, 1e5, 3e4, 1e4, 3e3, 1e3):
        t_imp = np.interp(-np.log(level), -np.log(Ti), ts)
        t_rk = np.interp(-np.log(level), -np.log(T_rk), ts_rk)
        assert t_imp == pytest.approx(t_rk, rel=0.02), level
    assert Ti[-1] == pytest.approx(T_eq, rel=0.01)   # and it returns to the 1e2-K equilibrium
    assert Ti.min() >= T_eq * (1 - 1e-9)              # never undershoots it


@pytest.mark.parametrize("model", MODELS)
def test_root_solver_equals_integrator_end_point(model):
    # dt -> infinity: the implicit step lands on the first equilibrium in the direction of
    # the net rate, which is what equilibrium_temperature returns (agreement to 1e-6, the
    # solver tolerance being 1e-11 dex)
    m = ThermalModel(model, G0=1.7)
    rng = np.random.default_rng(7)
    n = 10 ** rng.uniform(-3, 3, 200)
    T0 = 10 ** rng.uniform(1, 7, 200)
    T1 = implicit_step(m, n, 1e30, T=T0)
    Teq = equilibrium_temperature(m, n, T_start=T0)
    np.testing.assert_allclose(T1, Teq, rtol=1e-6)


@pytest.mark.parametrize("model", MODELS)
def test_never_nan_negative_or_overshooting(model):
    # random states over many orders of magnitude (T outside the tables is clamped): T1 is
    # finite, inside [T_MIN, T_MAX] and between the (clamped) start and the equilibrium
    m = ThermalModel(model, G0=1.7)
    rng = np.random.default_rng(11)
    N = 5000
    n = 10 ** rng.uniform(-5, 5, N)
    T0 = 10 ** rng.uniform(0, 10, N)
    dt = np.where(rng.random(N) < 0.05, 0.0, 10 ** rng.uniform(0, 20, N))
    G0 = 10 ** rng.uniform(-2, 3, N)
    T1 = implicit_step(m, n, dt, T=T0, G0=G0)
    assert np.all(np.isfinite(T1)) and np.all(T1 >= T_MIN) and np.all(T1 <= T_MAX)
    Tc = np.clip(T0, T_MIN, T_MAX)
    Teq = equilibrium_temperature(m, n, T_start=Tc, G0=G0)
    lo, hi = np.minimum(Tc, Teq), np.maximum(Tc, Teq)
    assert np.all(T1 >= lo * (1 - 1e-9)) and np.all(T1 <= hi * (1 + 1e-9))
    assert np.all(T1[dt == 0] == Tc[dt == 0])


def test_energy_interface_consistent_with_temperature():
    # u in, (T, u) out: the same update as the T interface; u(T) round-trips to 1e-9
    rng = np.random.default_rng(5)
    n = 10 ** rng.uniform(-2, 2, 500)
    T0 = 10 ** rng.uniform(1.5, 6, 500)
    u0 = MODEL_D.specific_energy(n, T0)
    np.testing.assert_allclose(MODEL_D.temperature(n, u0), T0, rtol=1e-9)
    T1u, u1 = implicit_step(MODEL_D, n, 3e13, u=u0)
    T1 = implicit_step(MODEL_D, n, 3e13, T=T0)
    np.testing.assert_allclose(T1u, T1, rtol=1e-8)
    np.testing.assert_allclose(u1, MODEL_D.specific_energy(n, T1u), rtol=1e-12)


def test_floor_and_ceiling():
    # cooling below 10 K / heating above the ceiling within dt: clamped to the boundary
    m = ThermalModel("A", G0=0.0, cr_heating=False)    # no heating: cools to the floor
    assert implicit_step(m, 1e3, 1e20, T=50.0) == T_MIN
    assert implicit_step(m, 1e3, 1e20, T=3.0) == T_MIN   # start below the floor: clamped
    hot = ThermalModel("A", G0=1e6, pe_cutoff=False)    # absurd heating at n = 1e-4
    assert implicit_step(hot, 1e-4, 1e25, T=1e8) == T_MAX


def test_timestep_limiter():
    # cooling_timestep = fraction * rho u / |net|
    r = MODEL_D.rates(1.0, 5e3)
    assert cooling_timestep(MODEL_D, 1.0, 5e3, 0.1) == pytest.approx(0.1 * r.rho * r.u / abs(r.net))


def test_per_particle_arrays_equal_scalar_calls():
    # vectorised per-particle G0, Z give the same numbers as one-by-one calls
    n = np.array([0.1, 1.0, 10.0])
    T = np.array([8e3, 500.0, 60.0])
    G0 = np.array([1.0, 10.0, 100.0])
    Z = np.array([0.2, 1.0, 2.0])
    T1 = implicit_step(MODEL_D, n, 1e13, T=T, G0=G0, Z=Z)
    for i in range(3):
        assert T1[i] == implicit_step(MODEL_D, n[i], 1e13, T=T[i], G0=G0[i], Z=Z[i])
