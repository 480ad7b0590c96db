"""Galaxy initial conditions (hydro.ic.galaxy): sampled profiles against the analytic ones,
exact masses, the gas rotation, a short equilibrium run, the cache, the scene."""
from __future__ import annotations

import time

import numpy as np
import pytest

from hydro.ic import galaxy as G
from hydro.particles import GAS, STAR

HALO = {"profile": "cored-gaussian", "rho0": 2e7, "r_core": 2.0, "r_cut": 20.0}
GRAV = {"softening_star": 0.03, "softening_gas": 0.03}
# 4 sigma of the Poisson (binomial) scatter per bin: with ~10 bins a false alarm ~ 6e-4
NSIG = 4.0


def _check_counts(x, edges, cdf, n):
    """Counts of x in the bins against n (cdf(b) - cdf(a)), within NSIG binomial sigmas."""
    counts, _ = np.histogram(x, edges)
    p = np.diff(cdf(edges))
    expect = n * p
    sigma = np.sqrt(n * p * (1 - p))
    assert np.all(np.abs(counts - expect) < NSIG * sigma), (counts, expect.round(1))


def test_exponential_disk_radii_and_sech2_heights():
    rng = np.random.default_rng(1)
    n, Rd, Rmax = 40000, 0.5, 2.5
    R = G.sample_exponential_radii(rng.random(n), Rd, Rmax)
    assert R.max() <= Rmax
    fmax = G.exp_mass_fraction(Rmax / Rd)
    _check_counts(R, np.linspace(0, Rmax, 13),
                  lambda r: G.exp_mass_fraction(r / Rd) / fmax, n)
    z = G.sample_sech2(rng.uniform(1e-12, 1, n), 0.2)
    _check_counts(z, np.linspace(-0.8, 0.8, 17), lambda x: 0.5 * (1 + np.tanh(x / 0.2)), n)
    # the inverse is exact: u -> R -> M(<R) gives u back
    u = np.linspace(0.01, 0.99, 50)
    back = G.exp_mass_fraction(G.sample_exponential_radii(u, Rd, Rmax) / Rd) / fmax
    assert np.allclose(back, u, atol=1e-12)


@pytest.mark.parametrize("taper", [0.0, 0.25])
def test_gas_disk_profile(taper):
    rng = np.random.default_rng(2)
    n, Rg, Rt = 40000, 0.98, 3.0
    Rtab, c = G.gas_table(Rg, Rt, taper)
    R = np.interp(rng.random(n) * c[-1], c, Rtab)
    # analytic CDF of the sharp truncation: 2 pi Sigma R_g^2 (x - ln(1 + x))
    if taper == 0.0:
        f = lambda r: (r / Rg - np.log1p(r / Rg)) / (Rt / Rg - np.log1p(Rt / Rg))  # noqa
        assert np.allclose(np.interp(Rtab, Rtab, c) / c[-1], f(Rtab), atol=1e-9)
    else:   # the Fermi taper (eq. 5.5) by fine quadrature
        r = np.linspace(0, G.gas_extent(Rt, taper), 200001)
        w = 2 * np.pi * r * G.gas_shape(r, Rg, Rt, taper)
        cum = np.concatenate([[0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(r))])
        f = lambda x: np.interp(x, r, cum / cum[-1])  # noqa
    _check_counts(R, np.linspace(0, R.max(), 13), f, n)


def test_masses_exact_and_ages():
    p, info = G.build({"n_gas": 3000, "n_star": 2000, "gas_mass": 2e8, "star_mass": 1.5e8},
                      HALO, GRAV)
    assert np.isclose(p.mass[p.kind == GAS].sum(), 2e8, rtol=1e-13)
    assert np.isclose(p.mass[p.kind == STAR].sum(), 1.5e8, rtol=1e-13)
    assert (p.kind[:3000] == GAS).all() and (p.kind[3000:] == STAR).all()
    age = -p.fields["BirthTime"][p.kind == STAR]
    assert np.isnan(p.fields["BirthTime"][:3000]).all()
    assert 0 <= age.min() and age.max() <= 12 * G._GYR
    # uniform ages: mean 6 Gyr within 4 sigma (12/sqrt(12 n) Gyr)
    assert abs(age.mean() / G._GYR - 6) < NSIG * 12 / np.sqrt(12 * 2000)
    # ch. 2 ages: SFR ~ exp(-t/5.2 Gyr) over 12 Gyr for 1e10 Msun: present SFR 0.21 Msun/yr
    a = G.star_ages(200000, "exponential", 12 * G._GYR, 5.2 * G._GYR,
                    np.random.default_rng(3))
    young = (a < 0.5 * G._GYR).mean() * 1e10 / 0.5e9
    assert abs(young - 0.217) < 0.01       # exact: 0.217 for the last 0.5 Gyr; 4 sigma 0.004
    # Sigma_0 = M / (2 pi R_d^2 f(5)): 99.5 Msun/pc^2 (the seed's 300 gives 4.7e8 Msun)
    assert np.isclose(info["sigma0_star"], 1.5e8 / (2 * np.pi * 0.25 * 0.9596), rtol=1e-3)


def test_gas_rotation_and_rotation_curve():
    """Mid-plane v_c of the particles + halo against the halo + a razor-thin exponential
    disk (Freeman 1970) for a star-only disk, and the gas v_phi against v_c with the
    pressure correction."""
    from scipy.special import i0, i1, k0, k1
    from hydro.effects.gravity import Halo
    p, info = G.build({"n_gas": 0, "n_star": 20000, "star_scale_height": 0.05}, HALO, GRAV)
    rot = info["rotation"]
    halo = Halo.make_potential({**Halo.defaults, **HALO}, G.CODE.G)
    R = np.array([0.5, 0.75, 1.0, 1.5, 2.0])
    y = R / (2 * 0.5)
    S0 = info["sigma0_star"]
    vd2 = 4 * np.pi * G.CODE.G * S0 * 0.5 * y ** 2 * (i0(y) * k0(y) - i1(y) * k1(y))
    v_ref = np.sqrt(halo.circular_velocity(R) ** 2 + vd2)
    v = np.sqrt(rot.vc2(R))
    # measured: -4.4 % at 0.5 kpc falling to +0.2 % at 2 kpc (the 50 pc thickness and 30 pc
    # softening weaken the inner pull of the razor-thin disk)
    assert np.all(np.abs(v / v_ref - 1) < 0.06), v / v_ref
    assert np.abs(v / v_ref - 1)[2:].max() < 0.02
    # gas: v_phi^2 = v_c^2(R, z) + c^2 dln rho/dln R (isothermal at T_init, no dispersion)
    p, info = G.build({"n_gas": 4000, "n_star": 2000}, HALO, GRAV)
    rot = info["rotation"]
    g = p.kind == GAS
    x, vel = p.pos[g], p.vel[g]
    R = np.hypot(x[:, 0], x[:, 1])
    vphi = (x[:, 0] * vel[:, 1] - x[:, 1] * vel[:, 0]) / R
    vc = np.sqrt(rot.vc2(R, x[:, 2]))
    # the correction from the analytic rho_g = Sigma_g/(2 h_g) sech^2(z/h_g), c^2 = (2/3) u
    c2 = 2.0 / 3.0 * info["u_gas"]
    h = G.gas_height(R, 0.1, 1.0, 6.0)
    xz = x[:, 2] / h
    dlnrho = -R / (0.75 + R) - R * (2 * 0.9 * R / 36) / h * (1 - 2 * xz * np.tanh(xz))
    pred = vc ** 2 + c2 * dlnrho
    ok = pred > 0
    assert ok.mean() > 0.95
    # exact but for the net velocity of the sampled gas, removed after the orbits are set:
    # |<v>| ~ v_rms / sqrt(N); bound 4 of those
    v_rms = np.sqrt((vel ** 2).sum(axis=1).mean())
    assert np.abs(vphi[ok] - np.sqrt(pred[ok])).max() < 4 * v_rms / np.sqrt(g.sum())
    mid = ok & (np.abs(xz) < 0.5) & (R > 1) & (R < 5)
    assert np.all(pred[mid] < vc[mid] ** 2)     # the pressure gradient points outwards


def test_star_disk_stays_in_equilibrium():
    """A small star-only disk over 200 Myr (~2.5 halo dynamical times, ~1 orbit at 1 kpc):
    the Lagrangian radii (25, 50, 75 % of the mass) and the median |z| move by less than the
    measured bound."""
    from hydro.effects import Gravity, Halo
    from hydro.simulation import Simulation
    p, _ = G.build({"n_gas": 0, "n_star": 4000}, HALO, GRAV)

    def radii(q):
        R = np.hypot(q.pos[:, 0], q.pos[:, 1])
        return np.r_[np.percentile(R, [25, 50, 75]), np.median(np.abs(q.pos[:, 2]))]
    r0 = radii(p)
    sim = Simulation(p, "sph", effects=[Gravity(softening_star=0.03), Halo(**HALO)],
                     units=G.CODE, timestepping="block", dt_max=5 * G._MYR)
    worst = 0.0
    for t in (50, 100, 150, 200):
        sim.run(t * G._MYR)
        worst = max(worst, np.abs(radii(sim.particles) / r0 - 1).max())
    # measured 0.041 (the DF disk; 0.033 with "moments": N = 4000, the Poisson scatter of a
    # median is ~1.3 / sqrt(N) ~ 2 %, too much to tell the two apart)
    assert worst < 0.06, worst


def test_settled_galaxy_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("HYDRO_CACHE_DIR", str(tmp_path))
    params = {"n_gas": 600, "n_star": 600, "settle_time": 2 * G._MYR}
    t0 = time.perf_counter()
    a, ia = G.build(params, HALO, GRAV)
    t1 = time.perf_counter()
    b, ib = G.build(params, HALO, GRAV)
    t2 = time.perf_counter()
    assert not ia["cached"] and ib["cached"] and ia["settle_steps"] > 0
    assert len(list(tmp_path.glob("galaxy_*.npz"))) == 1
    for f in ("pos", "vel", "mass", "entropy", "kind", "ids"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
    assert np.array_equal(a.fields["BirthTime"], b.fields["BirthTime"], equal_nan=True)
    assert t2 - t1 < 0.1 * (t1 - t0)
    # another parameter, another file
    G.build({**params, "toomre_q": 2.0}, HALO, GRAV)
    assert len(list(tmp_path.glob("galaxy_*.npz"))) == 2


def test_isothermal_effect_holds_the_temperature():
    from hydro.effects import Gravity, Halo, Isothermal
    from hydro.simulation import Simulation
    from hydro.thermo import specific_energy
    p, _ = G.build({"n_gas": 800, "n_star": 400}, HALO, GRAV)
    iso = Isothermal(temperature=1e4)
    sim = Simulation(p, "sph", effects=[Gravity(**GRAV), Halo(**HALO), iso], units=G.CODE,
                     timestepping="block", dt_max=G._MYR)
    sim.run(G._MYR)
    ng = sim.n_gas
    u = specific_energy(sim.particles.entropy[:ng], sim.dens.rho, sim.gamma)
    # reset at each step's end; the closing kick adds the viscous dA/dt of that step only
    assert np.allclose(u, iso.u, rtol=0.05)


def test_scene_dwarf_small_builds_and_steps():
    from hydro import scene as S
    r = S.load("dwarf-small", ["ic.n=1000", "ic.n_star=1000", "ic.settle_time=0",
                               "run.t_end='2.5 Myr'"])
    sim, q = S.build(r)
    assert sim.n_gas == 1000 and sim.particles.n == 2000
    assert np.isclose(sim.particles.mass.sum(), 3.5e8, rtol=1e-12)
    # initial stars have given what they released before t = 0: no burst at the first step
    e0 = sim.energy()
    sim.step()
    assert sim.energy()["injected"] < 1e-3 * abs(e0["total"])


@pytest.mark.parametrize("overrides, needle", [
    (["units.system='none'"], "physical units"),
    (["domain.periodic=true"], "open domain"),
    (["ic.gas_taper_width='7 kpc'"], "not below gas_r_trunc"),
    (["ic.star_r_max='0.4 kpc'"], "beyond its scale length"),
    (["ic.settle_dt_max='3 Myr'"], "must divide settle_time"),
    (["ic.star_sfr_timescale='3 Gyr'"], "no meaning with star_ages"),
    (["hydro.n_neighbours=60000"], "not fewer than the 20000 gas"),
    (["hydro.balsara=true"], "shear switch needs every particle's full set"),
])
def test_galaxy_scene_checks(overrides, needle):
    from hydro import scene as S
    from hydro.schema import InputError
    with pytest.raises(InputError, match=needle):
        S.load("dwarf-small", overrides)
