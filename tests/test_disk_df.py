"""hydro.ic.disk_df: orbits at uniform time phase, the epicycle limit, and a disk drawn from
the DF staying put in its (fixed) potential where a moment-based disk breathes."""
import numpy as np
import pytest

from hydro.effects.gravity import Halo
from hydro.ic import disk_df as D
from hydro.units import CODE

HALO = {"profile": "cored-gaussian", "rho0": 2e7, "r_core": 2.0, "r_cut": 20.0}
RN = np.linspace(0.0, 20.0, 8193)


def halo_potential():
    halo = Halo.make_potential({**Halo.defaults, **HALO}, CODE.G)
    return D.PlanarPotential(RN, np.r_[0.0, CODE.G * halo.enclosed_mass(RN[1:]) / RN[1:] ** 2])


def signs(rng, n):
    return np.where(rng.random(n) < 0.5, -1.0, 1.0)


def test_harmonic_orbit_phases_are_uniform_in_time():
    """In Phi = Omega^2 R^2 / 2 every orbit is a centred ellipse with
    R^2(t) = A + B cos(2 Omega t), A = E/Omega^2, B = sqrt(A^2 - L^2/Omega^2): R^2 at a phase
    uniform in time has the arcsine law. L exact, E to the table's interpolation."""
    om = 30.0
    pot = D.PlanarPotential(RN, om ** 2 * RN)
    n = 40000
    rng = np.random.default_rng(3)
    R, vR, vphi = D.place_on_orbits(pot, np.ones(n), np.full(n, 0.3 * om ** 2), rng.random(n),
                                    signs(rng, n))
    L, E = om, 1.3 * om ** 2
    assert np.abs(R * vphi / L - 1).max() < 1e-14
    # measured 5.5e-7: linear interpolation of Phi on the 8193 nodes
    assert np.abs((0.5 * (vR ** 2 + vphi ** 2) + pot.phi(R)) / E - 1).max() < 2e-6
    A = E / om ** 2
    B = np.sqrt(A * A - L * L / om ** 2)
    x = np.sort(R ** 2)
    F = np.arccos(np.clip((A - x) / B, -1, 1)) / np.pi
    ks = np.abs((np.arange(n) + 0.5) / n - F).max()
    # measured 0.0038; the Kolmogorov statistic's 1 % point is 1.63/sqrt(n) = 0.0081
    assert ks < 1.63 / np.sqrt(n), ks
    assert np.mean(vR > 0) == pytest.approx(0.5, abs=4 * 0.5 / np.sqrt(n))


@pytest.mark.parametrize("R_L", [0.5, 1.0, 3.0])
def test_epicycle_limit(R_L):
    """E_R ~ Exp(s^2) with s = 0.5 km/s << v_c (9-38 km/s): the epicycle's
    <v_R^2> = s^2 and <(R - R_L)^2> = s^2 / kappa^2 (kappa^2 = R^-3 dL^2/dR)."""
    pot = halo_potential()
    n, s2 = 200000, 0.25
    rng = np.random.default_rng(int(10 * R_L))
    E_R = -np.log1p(-rng.random(n)) * s2
    R, vR, vphi = D.place_on_orbits(pot, np.full(n, R_L), E_R, rng.random(n), signs(rng, n))
    h = 1e-4
    k2 = (pot.vc2(R_L + h) * (R_L + h) ** 2 - pot.vc2(R_L - h) * (R_L - h) ** 2) / (2 * h) \
        / R_L ** 3
    # v_R^2 = 2 E_R sin^2(theta) has relative scatter sqrt(2): standard error 0.32 %;
    # measured within 0.6 % at n = 1e5
    assert np.mean(vR ** 2) / s2 == pytest.approx(1.0, abs=0.015)
    assert np.mean((R - R_L) ** 2) * k2 / s2 == pytest.approx(1.0, abs=0.02)


def ring_counts(R, edges):
    return np.histogram(R, edges)[0].astype(float)


def leapfrog(pot, R, vR, vphi, rng, t_end, dt=1e-3):
    """Planar orbits in the fixed potential (kick-drift-kick, dt = 1 Myr); the ring
    counts every 100 Myr (code time unit 0.978 Gyr)."""
    ph = rng.uniform(0, 2 * np.pi, len(R))
    x = np.c_[R * np.cos(ph), R * np.sin(ph)]
    v = np.c_[vR * np.cos(ph) - vphi * np.sin(ph), vR * np.sin(ph) + vphi * np.cos(ph)]

    def acc(x):
        r = np.hypot(x[:, 0], x[:, 1])
        return -(pot.dphi(r) / np.maximum(r, 1e-12))[:, None] * x
    a = acc(x)
    out = []
    n_steps = int(round(t_end / dt))
    every = int(round(0.1 / 0.978 / dt))
    for step in range(1, n_steps + 1):
        v += 0.5 * dt * a
        x += dt * v
        a = acc(x)
        v += 0.5 * dt * a
        if step % every == 0:
            out.append(np.hypot(x[:, 0], x[:, 1]))
    return out


def test_df_disk_matches_its_targets_and_stays_put():
    """An exponential disk (R_d 0.5 kpc, cut at 2.5 kpc, sigma_R = 8 km/s e^(-R/2R_d); the ch. 4
    dwarf's shape, cooler because the halo alone, without the disk, gives v_c = 9 km/s at
    R_d) in the cored halo: after the DF's corrections Sigma and sigma_R match
    the targets; integrated 400 Myr in the fixed potential the ring counts stay within their
    Poisson scatter. The same disk with 20 % too much radial velocity (the kind of mismatch
    a moment-based disk has) breathes beyond it."""
    pot = halo_potential()
    Rd, Rmax, n = 0.5, 2.5, 40000
    tgt = lambda R: np.where(R <= Rmax, np.exp(-R / Rd), 0.0)
    s2 = lambda R: 8.0 ** 2 * np.exp(-R / Rd)
    rng = np.random.default_rng(5)
    R, vR, vphi, info = D.sample_disk(pot, tgt, s2, Rmax, n, rng)
    res_sig, res_s2 = info["residual"][-1]
    # measured rms over the 40 fit rings (60000 orbits, ~1500 per ring; smoothed over 5):
    # Sigma 0.014, sigma_R^2 0.02 (from 0.71 and 0.4 before the corrections)
    assert res_sig < 0.03 and res_s2 < 0.04, info["residual"][-1]
    edges = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0])
    c0 = ring_counts(R, edges)
    from hydro.ic.galaxy import exp_mass_fraction
    expect = np.diff(exp_mass_fraction(edges / Rd)) / exp_mass_fraction(Rmax / Rd) * n
    # the drawn stars against the exponential: measured within 2.1 % (the innermost ring holds
    # ~1850 stars: Poisson 2.3 %)
    assert np.abs(c0 / expect - 1).max() < 0.06, c0 / expect
    k = np.digitize(R, edges) - 1
    sr = np.array([vR[k == i].std() for i in range(len(c0))])
    # measured within 4.9 % (the standard error of a std from 1850 stars is 1.6 %)
    assert np.abs(sr / np.sqrt(s2(0.5 * (edges[1:] + edges[:-1]))) - 1).max() < 0.06
    def chi2(fac):
        return max(np.sum((ring_counts(r, edges) - c0) ** 2 / c0)
                   for r in leapfrog(pot, R, fac * vR, vphi, np.random.default_rng(6), 0.41))
    # counts of a stationary disk at two times: each difference has variance <= 2 c (two
    # independent Poisson draws; less, as most stars stay in their ring), so chi2 <= 2 chi2_7,
    # whose 99.9 % point is 2 x 24.3. Measured 10.9 (max over 100-400 Myr)
    bound = 2 * 24.3
    assert chi2(1.0) < bound
    # 20 % too much radial velocity: measured 136
    assert chi2(1.2) > 2 * bound


def test_hot_centre_draws_only_bound_orbits():
    """The radial-energy exponential is truncated where the apocentre would pass the
    potential table's end: a disk whose central sigma_R (60 km/s e^(-R/R_d), against an
    escape speed from the centre of the cored halo's table of about 80 km/s) would otherwise
    draw unbound orbits. Before the truncation such orbits were placed out to 2^200 R_L (the
    disk scene had 6 of 2e4 stars at 1e57-1e59 kpc). Every star now lies inside the table, its
    energy below Phi_eff at the table's end, and the cold bulk is drawn as before (for
    e_max > 38 the truncated inverse CDF is -log1p(-u) to the last bit). Without the
    truncation 4578 of these 20000 stars were placed beyond the table, out to 3.5e60 kpc."""
    pot = halo_potential()
    Rd, Rmax, n = 1.0, 5.0, 20000
    tgt = lambda R: np.where(R <= Rmax, np.exp(-R / Rd), 0.0)
    s2 = lambda R: 60.0 ** 2 * np.exp(-R / Rd)
    R, vR, vphi, info = D.sample_disk(pot, tgt, s2, Rmax, n, np.random.default_rng(8),
                                      n_iter=2, n_fit=20000)
    E = 0.5 * (vR ** 2 + vphi ** 2) + pot.phi(R)
    L = R * vphi
    cap = pot.phi(pot.r_end) + 0.5 * (L / pot.r_end) ** 2
    assert np.isfinite(R).all() and R.max() < pot.r_end
    assert (E <= cap * (1 + 1e-12)).all()
    # the hot centre does reach the truncation: some orbits have apocentres beyond 2 R_max
    r_p, r_a = D.turning_points(pot, L, E, info["R_L"])
    assert (r_a > 2 * Rmax).sum() > 10
    u = np.linspace(0.01, 0.99, 99)
    assert np.array_equal(-np.log1p(u * np.expm1(-38.5)), -np.log1p(-u))
