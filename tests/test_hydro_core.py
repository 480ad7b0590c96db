"""The Lagrangian hydro core: one equation of motion for both estimators (seed ch. 7.4)."""
from __future__ import annotations

import numpy as np
import pytest

import dtfe
import sph
from hydro.estimators import get_estimator
from hydro.forces import Viscosity, hydro_forces, pressure_acceleration
from hydro.ic import glass
from hydro.particles import Particles
from hydro.simulation import Simulation, SimulationError
from sph.kernel import dW_dr


def clumpy(n, rng):
    x = np.vstack([rng.random((n // 2, 3)), 0.5 + 0.06 * rng.standard_normal((n - n // 2, 3))])
    return np.mod(x, 1.0)


def test_dtfe_uniform_pressure_gives_zero_force():
    """Seed eq. 7.10: equal pressures give exactly zero DTFE acceleration (to round-off)."""
    rng = np.random.default_rng(1)
    x = clumpy(2000, rng)
    m = 0.5 + rng.random(len(x))
    r = get_estimator("dtfe").compute(x, m, np.ones(3))
    P = np.full(len(x), 2.5)
    a = pressure_acceleration(r.jacobian, m, P, r.rho)
    scale = P / (r.rho * r.h)
    # the bound: max |a_i| below 1e-10 of P / (rho h)
    assert (np.abs(a).max(axis=1) / scale).max() < 1e-10


def test_jacobian_rows_sum_to_zero():
    """sum_i d rho_j / d x_i = 0 (translation invariance): momentum conservation."""
    rng = np.random.default_rng(2)
    x = clumpy(800, rng)
    m = 0.5 + rng.random(len(x))
    for name in ("sph", "dtfe"):
        jac = get_estimator(name).compute(x, m, np.ones(3)).jacobian
        assert jac.row_sum_error() < 1e-12


def test_dtfe_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    x = clumpy(300, rng)
    m = 0.5 + rng.random(len(x))
    r = get_estimator("dtfe").compute(x, m, np.ones(3))
    J = r.jacobian
    eps = 1e-7
    worst = 0.0
    for j in (0, 211):
        for k in range(J.ptr[j], J.ptr[j + 1]):
            i = J.col[k]
            fd = np.empty(3)
            for d in range(3):
                xp, xm = x.copy(), x.copy()
                xp[i, d] += eps
                xm[i, d] -= eps
                fd[d] = (dtfe.density(np.mod(xp, 1), m, box=1.0)[j]
                         - dtfe.density(np.mod(xm, 1), m, box=1.0)[j]) / (2 * eps)
            worst = max(worst, np.abs(fd - J.vec[k]).max() / np.abs(J.vec[J.ptr[j]:J.ptr[j + 1]]).max())
    # central differences with eps = 1e-7: truncation ~eps^2, round-off ~1e-16/eps
    assert worst < 1e-6


def test_dtfe_jacobian_in_a_box_few_spacings_wide():
    """Rows are laid out by Euler's count (F/2 + 3 columns for F simplices around j). In a box
    of 20 particles the link of a particle holds several images of one neighbour, the count is
    too high, and those rows must be counted again exactly: every row still matches finite
    differences."""
    rng = np.random.default_rng(7)
    n = 20
    x = rng.random((n, 3))
    m = 0.5 + rng.random(n)
    J = get_estimator("dtfe").compute(x, m, np.ones(3)).jacobian
    S = dtfe.Tessellation(x, box=1.0).simplices
    euler = np.bincount(S[S < n], minlength=n) // 2 + 3
    assert (np.diff(J.ptr) != euler).any() and (np.diff(J.ptr) == euler).any()
    eps = 1e-7
    worst = 0.0
    for j in range(n):
        row = J.vec[J.ptr[j]:J.ptr[j + 1]]
        for k in range(J.ptr[j], J.ptr[j + 1]):
            fd = np.empty(3)
            for d in range(3):
                xp, xm = x.copy(), x.copy()
                xp[J.col[k], d] += eps
                xm[J.col[k], d] -= eps
                fd[d] = (dtfe.density(np.mod(xp, 1), m, box=1.0)[j]
                         - dtfe.density(np.mod(xm, 1), m, box=1.0)[j]) / (2 * eps)
            worst = max(worst, np.abs(fd - J.vec[k]).max() / np.abs(row).max())
    assert worst < 1e-6      # measured 6e-9
    assert J.row_sum_error() < 1e-14


@pytest.mark.parametrize("mass_form", ["own", "mean"])
def test_sph_jacobian_matches_finite_differences(mass_form):
    """d rho_j / d x_i of the SPH estimator against central differences of sph.estimate's
    density, with h re-solved at each displaced position (so the grad-h factor f_j is
    tested too, independently of its formula). Unequal masses and a density floor; both
    forms of the constraint (N_nb m_j or N_nb m_bar: f_j has the same form in both).

    eps = 1e-6: truncation ~eps^2 |d^3 rho/dx^3| ~ 1e-12 relative; the h solve (residual
    1e-13) adds ~1e-13 / eps = 1e-7 of rho, i.e. ~1e-8 of the largest entry (~rho / h).
    Measured worst 4.7e-10 of the row's largest entry; bound 1e-7. Dropping the floor from
    f's denominator gives 1.4e-3, f = 1 (no grad-h term) 1.0.
    """
    rng = np.random.default_rng(6)
    x = clumpy(300, rng)
    m = 0.5 + rng.random(len(x))
    floor = 0.05 * m.sum()
    J = get_estimator("sph", rho_floor=floor, mass_form=mass_form).compute(x, m, np.ones(3)).jacobian
    eps = 1e-6
    worst = 0.0
    for j in (0, 157):
        row = slice(J.ptr[j], J.ptr[j + 1])
        scale = np.abs(J.vec[row]).max()
        for k in range(J.ptr[j], J.ptr[j + 1]):
            i = J.col[k]
            fd = np.empty(3)
            for d in range(3):
                xp, xm = x.copy(), x.copy()
                xp[i, d] += eps
                xm[i, d] -= eps
                rp, rm = (sph.estimate(np.mod(y, 1), m, n_neighbours=50, box=1.0,
                                       rho_floor=floor, neighbours=False,
                                       mass_form=mass_form).rho[j]
                          for y in (xp, xm))
                fd[d] = (rp - rm) / (2 * eps)
            worst = max(worst, np.abs(fd - J.vec[k]).max() / scale)
    assert worst < 1e-7


def test_generic_eom_with_sph_jacobian_is_springel_hernquist():
    """The generic EOM with the SPH Jacobian equals a direct evaluation of seed eq. 2.7."""
    rng = np.random.default_rng(4)
    x = clumpy(600, rng)
    m = 0.5 + rng.random(len(x))
    A = 0.5 + rng.random(len(x))
    gamma = 5.0 / 3.0
    r = get_estimator("sph").compute(x, m, np.ones(3))
    est = sph.estimate(x, m, n_neighbours=50, box=1.0)
    P = A * r.rho**gamma
    a_generic = pressure_acceleration(r.jacobian, m, P, r.rho)
    # direct eq. 2.7: a_i = -sum_j m_j [f_i P_i/rho_i^2 gW(h_i) + f_j P_j/rho_j^2 gW(h_j)]
    pr = sph.pairs(x, est.h, box=1.0)
    i, j, dx, rr = pr.i, pr.j, pr.dx, pr.r
    e = dx / rr[:, None]                         # grad_i W(r_ij, h) = W'(r, h) e_ij
    gi = dW_dr(rr, est.h[i])[:, None] * e
    gj = dW_dr(rr, est.h[j])[:, None] * e
    qi = (est.f * P / est.rho**2)[i][:, None]
    qj = (est.f * P / est.rho**2)[j][:, None]
    a = np.zeros_like(x)
    np.add.at(a, i, -(m[j][:, None] * (qi * gi + qj * gj)))
    np.add.at(a, j, +(m[i][:, None] * (qi * gi + qj * gj)))
    assert np.allclose(a_generic, a, rtol=0, atol=1e-11 * np.abs(a).max())


@pytest.mark.parametrize("name,n", [("sph", 512), ("dtfe", 343)])
def test_momentum_conserved_over_100_steps(name, n):
    rng = np.random.default_rng(5)
    x = glass(n, 1.0, seed=3)
    m = 0.5 + rng.random(n)
    v = 0.3 * rng.standard_normal((n, 3))
    p = Particles(x, v, m / m.sum(), 1.0 + 0.3 * rng.random(n))
    sim = Simulation(p, name, box=1.0)
    p0 = sim.momentum()
    scale = (p.mass * np.abs(p.vel).sum(axis=1)).sum()
    for _ in range(100):
        sim.step()
    # pairwise antisymmetric forces: conserved to round-off (~1e-16 per step and particle)
    assert np.abs(sim.momentum() - p0).max() < 1e-13 * scale


@pytest.mark.parametrize("name", ["sph", "dtfe"])
def test_steps_do_not_depend_on_the_thread_count(name, monkeypatch):
    """Every pass writes its own slots or returns partial sums over a fixed chunking
    (sph.parallel), so 1 and 3 worker threads give bit-identical trajectories."""
    from sph import parallel
    rng = np.random.default_rng(8)
    n = 343
    x = glass(n, 1.0, seed=3)
    v = 0.3 * rng.standard_normal((n, 3))
    out = []
    for t in (1, 3):
        monkeypatch.setattr(parallel, "threads", lambda n_threads=None, t=t: t)
        sim = Simulation(Particles(x, v, 1.0 / n, 1.0), name, box=1.0)
        for _ in range(5):
            sim.step()
        out.append((sim.particles.pos.copy(), sim.particles.vel.copy(),
                    sim.particles.entropy.copy()))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


def _sound_wave(n_side_glass=512, amp=1e-3):
    x = glass(n_side_glass, 1.0, seed=7)
    k = 2 * np.pi
    # a small-amplitude standing sound wave: velocity only, uniform entropy (smooth, adiabatic)
    v = np.zeros_like(x)
    v[:, 0] = amp * np.sin(k * x[:, 0])
    return Particles(x, v, 1.0 / len(x), 1.0)


def test_sph_energy_conserved_to_second_order_without_viscosity():
    """KDK leapfrog: in smooth adiabatic flow the energy error is O(dt^2)."""
    errs = []
    for dt in (4e-3, 2e-3):
        p = _sound_wave()
        sim = Simulation(p, "sph", box=1.0, viscosity=None)
        e0 = sim.energy()["total"]
        for _ in range(int(round(0.2 / dt))):
            sim.step(dt)
        errs.append(abs(sim.energy()["total"] - e0) / e0)
    # halving dt cuts the error by ~4 (second order); allow 2.5..6.5 for the oscillating
    # leapfrog error, and an absolute bound well below the wave's energy (amp^2 ~ 1e-6)
    assert 2.5 < errs[0] / errs[1] < 6.5
    assert errs[0] < 1e-7


def _energy_rates(sim, viscosity):
    """(dE_kin/dt, dE_th/dt) of the semi-discrete equations at the current state.

    dE_kin/dt = sum_i m_i v_i . a_i; dE_th/dt = sum_j m_j [(P_j/rho_j^2) d rho_j/dt + du_j/dt]
    with d rho_j/dt = sum_i (d rho_j/d x_i) . v_i (the Jacobian's own product) and du_j/dt the
    viscous heating, recovered from the entropy rate as dA/dt rho^(gamma-1)/(gamma-1).
    """
    p, g = sim.particles, sim.gamma
    rho = sim.dens.rho
    f = hydro_forces(sim.dens, p.vel, p.mass, p.entropy, g, viscosity)
    kin = p.mass * (p.vel * f.acc).sum(axis=1)
    adiabatic = p.mass * f.pressure / rho**2 * sim.dens.jacobian.dot(p.vel)
    heat = p.mass * f.dAdt * rho ** (g - 1.0) / (g - 1.0)
    return kin, adiabatic + heat, heat


def test_viscosity_converts_kinetic_to_thermal_energy():
    """Pi_ij heats exactly what it decelerates: total energy conserved in a strong shock."""
    n = 512
    x = glass(n, 1.0, seed=2)
    v = np.zeros_like(x)
    v[:, 0] = np.where(x[:, 0] < 0.5, 1.0, -1.0)   # colliding flows, Mach ~ 1e3
    p = Particles(x, v, 1.0 / n, 1e-6)
    sim = Simulation(p, "sph", box=1.0, viscosity=Viscosity())
    e0 = sim.energy()["total"]
    sim.run(0.05)
    # At fixed positions the equations conserve energy exactly: the viscous force removes
    # sum_pairs Pi_ij v_ij.B_ij of kinetic energy per unit time and the pair heating returns
    # it (half to each particle), and the pressure work equals the adiabatic change of u.
    # Measured: zero to the last bit (|sum| / sum|terms| = 0 and 4e-17 for SPH and DTFE);
    # bound 1e-13. Losing 2 % of the heating (a factor 0.49 for 1/2) leaves 2e-2.
    kin_v, th_v, heat = _energy_rates(sim, Viscosity())
    kin_0, th_0, _ = _energy_rates(sim, None)
    kin_visc = kin_v.sum() - kin_0.sum()
    assert heat.sum() > 0.1 * np.abs(kin_v).sum()    # a shock: the viscosity does work
    assert abs(kin_visc + heat.sum()) < 1e-13 * heat.sum()
    assert abs(kin_v.sum() + th_v.sum()) < 1e-13 * (np.abs(kin_v).sum() + np.abs(th_v).sum())
    sim.run(0.15)
    e = sim.energy()
    assert e["thermal"] > 0.2 * e0          # the shock has heated the gas
    # no NaN, positive entropies (checked every step by the simulation) and energy kept:
    # the residual is the leapfrog error of the Courant-limited shock step (4.7e-3 measured,
    # O(dt^2), so it does not resolve a small error in the heating; the rates above do)
    assert abs(e["total"] - e0) / e0 < 0.01


@pytest.mark.parametrize("balsara", [False, True])
def test_viscosity_matches_direct_evaluation(balsara):
    """Seed eqs. 3.2-3.5 and the signal velocity, evaluated pair by pair with numpy.

    Brute-force pairs (all i < j with r_ij < 2 max(h_i, h_j), minimum image), the pair
    vector B_ij = m_i m_j (W'(r, h_i) + W'(r, h_j))/2 e_ij, mu_ij, Pi_ij, the accelerations,
    du/dt and v_sig against hydro_forces (viscous part = with minus without viscosity).
    Same formulas, different summation order: measured agreement 1e-15 relative; bound
    1e-12. A swapped h, a wrong sign or a missing 1/2 anywhere is an O(1) error. With the
    Balsara switch, f_i from the matrix-corrected gradient in numpy (np.linalg.solve) and
    Pi_ij scaled by (f_i + f_j)/2: f_i alone or f_i f_j is an O(1) error (f spans 0.05-0.72,
    5-95 %, for these random velocities).
    """
    rng = np.random.default_rng(11)
    n = 300
    x = clumpy(n, rng)
    m = 0.5 + rng.random(n)
    A = 0.5 + rng.random(n)
    v = rng.standard_normal((n, 3))
    gamma = 5.0 / 3.0
    visc = Viscosity(alpha=0.7, beta=1.3, eta=0.1, balsara=balsara)
    dens = get_estimator("sph").compute(x, m, np.ones(3))
    fv = hydro_forces(dens, v, m, A, gamma, visc)
    f0 = hydro_forces(dens, v, m, A, gamma, None)
    rho, h = dens.rho, dens.h
    c = np.sqrt(gamma * A * rho ** (gamma - 1.0))
    i, j = np.triu_indices(n, 1)
    dx = x[i] - x[j]
    dx -= np.rint(dx)
    r = np.sqrt((dx**2).sum(axis=1))
    near = r < 2.0 * np.maximum(h[i], h[j])
    i, j, dx, r = i[near], j[near], dx[near], r[near]
    e = dx / r[:, None]
    B = (m[i] * m[j] * 0.5 * (dW_dr(r, h[i]) + dW_dr(r, h[j])))[:, None] * e
    vij = v[i] - v[j]
    vr = (vij * dx).sum(axis=1)
    hb = 0.5 * (h[i] + h[j])
    mu = np.where(vr < 0, hb * vr / (r**2 + visc.eta**2 * hb**2), 0.0)
    Pi = (-visc.alpha * mu * 0.5 * (c[i] + c[j]) + visc.beta * mu**2) / (0.5 * (rho[i] + rho[j]))
    if balsara:
        VB, XB = np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
        for a in (i, j):
            np.add.at(VB, a, vij[:, :, None] * B[:, None, :])
            np.add.at(XB, a, dx[:, :, None] * B[:, None, :])
        G = np.linalg.solve(XB.transpose(0, 2, 1), VB.transpose(0, 2, 1)).transpose(0, 2, 1)
        div = np.abs(np.trace(G, axis1=1, axis2=2))
        w = np.stack([G[:, 2, 1] - G[:, 1, 2], G[:, 0, 2] - G[:, 2, 0],
                      G[:, 1, 0] - G[:, 0, 1]], axis=1)
        f = div / (div + np.sqrt((w**2).sum(axis=1)) + 1e-4 * c / h)
        assert 0.05 < np.median(f) < 0.9
        Pi = Pi * 0.5 * (f[i] + f[j])
    acc = np.zeros_like(x)
    np.add.at(acc, i, -(Pi / m[i])[:, None] * B)
    np.add.at(acc, j, (Pi / m[j])[:, None] * B)
    heat = 0.5 * Pi * (vij * B).sum(axis=1)
    dudt = np.bincount(i, heat / m[i], n) + np.bincount(j, heat / m[j], n)
    vs = c[i] + c[j] - 3.0 * np.minimum(0.0, vr / r)
    vsig = 2.0 * c
    np.maximum.at(vsig, i, vs)
    np.maximum.at(vsig, j, vs)
    assert (mu < 0).sum() > 1000                         # plenty of approaching pairs
    a_visc = fv.acc - f0.acc
    assert np.abs(a_visc - acc).max() < 1e-12 * np.abs(acc).max()
    du = fv.dAdt * rho ** (gamma - 1.0) / (gamma - 1.0)
    assert np.abs(du - dudt).max() < 1e-12 * np.abs(dudt).max()
    np.testing.assert_allclose(fv.vsig, vsig, rtol=1e-13, atol=0)


@pytest.mark.parametrize("name", ["sph", "dtfe"])
def test_viscosity_pairs_are_minimum_image_and_central(name):
    """Each estimator's pairs: dx_ij = x_i - x_j wrapped to the nearest image (compared with
    numpy's rint wrap, to round-off), and a central pair vector pointing from i to j
    (B_ij . dx_ij = -|B_ij| |dx_ij|), so that B_ij . v_ij > 0 for approaching pairs and the
    viscous heating is never negative. The set straddles the seam (a clump at the corner)."""
    rng = np.random.default_rng(12)
    x = np.mod(np.vstack([rng.random((300, 3)), 0.07 * rng.standard_normal((200, 3))]), 1.0)
    m = 0.5 + rng.random(len(x))
    pr = get_estimator(name).compute(x, m, np.ones(3)).pairs
    dx = x[pr.i] - x[pr.j]
    dx -= np.rint(dx)
    assert np.abs(pr.dx - dx).max() < 1e-14
    assert np.abs(pr.dx).max() <= 0.5
    crosses = (np.abs(x[pr.i] - x[pr.j]) > 0.5).any(axis=1)
    assert crosses.sum() > 100                           # many pairs wrap around the seam
    r = np.sqrt((pr.dx**2).sum(axis=1))
    b = np.sqrt((pr.vec**2).sum(axis=1))
    cos = (pr.vec * pr.dx).sum(axis=1) / (r * np.maximum(b, 1e-300))
    assert np.all(cos[b > 0] < -1.0 + 1e-12)


def test_drift_wraps_into_the_box():
    """x -> x + v dt mod L per side of a non-cubic box; a position that rounds to L goes to 0.

    The forces of the first half kick are zeroed so that the drift is exactly x + v dt; the
    lattice includes the plane x = 0, whose particles move by -1e-19 (below the rounding of
    x mod L, which would give exactly L)."""
    from hydro.ic import lattice
    box = np.array([1.0, 0.5, 2.0])
    x = lattice(10, box) - 0.5 * box / 10          # the lattice planes at 0, L/10, ...
    v = np.array([-1e-17, 30.0, -70.0])
    p = Particles(x.copy(), v, 1.0 / len(x), 1.0)
    sim = Simulation(p, "sph", box=box, viscosity=None)
    sim.compute()
    sim.acc = np.zeros_like(sim.acc)
    dt = 0.01
    sim.step(dt)
    assert ((p.pos >= 0) & (p.pos < box)).all()
    np.testing.assert_array_equal(p.pos[:, 0], x[:, 0])   # -1e-19 is below the rounding
    for d in (1, 2):
        moved = p.pos[:, d] - (x[:, d] + v[d] * dt)
        # an integer number of periods, to round-off
        k = moved / box[d]
        assert np.abs(k - np.rint(k)).max() < 1e-13
        assert np.abs(np.rint(k)).max() >= 1                  # some particles did wrap


def _dtfe_energy_drift(flip_correction, steps=40):
    rng = np.random.default_rng(5)
    n = 343
    x = glass(n, 1.0, seed=3)
    p = Particles(x, 0.3 * rng.standard_normal((n, 3)), 1.0 / n, 1.0)
    sim = Simulation(p, "dtfe", box=1.0, flip_correction=flip_correction)
    e0 = sim.energy()["total"]
    worst = 0.0
    for _ in range(steps):
        sim.step()
        worst = max(worst, abs(sim.energy()["total"] / e0 - 1.0))
    return worst


def test_flip_correction_keeps_dtfe_energy():
    """Random motions at Mach ~0.4 in a DTFE glass: tessellation flips every step.

    With the flip correction u stays continuous across a flip, and the energy error is the
    integrator's (measured max 2.0e-4 over 40 steps, ~0.4 sound crossings; bound 6e-4).
    Without it the flips pump energy in: 2.6e-2 (the control below). A correction with the
    exponent gamma instead of gamma - 1 gives 4.8e-2, one that counts the old rate fully
    instead of half (no trapezoid) 4.1e-3.
    """
    assert _dtfe_energy_drift(True) < 6e-4
    assert _dtfe_energy_drift(False) > 1e-2


def test_high_speed_seam_crossing_is_galilean():
    """A bulk flow at 20 sound speeds across the periodic seam leaves the gas unchanged."""
    n = 512
    x = glass(n, 1.0, seed=4)
    for name in ("sph", "dtfe"):
        p = Particles(x, np.array([20.0, -13.0, 7.0]), 1.0 / n, 1.0)
        sim = Simulation(p, name, box=1.0)
        sim.compute()
        rho0 = sim.dens.rho.copy()
        sim.run(0.3)                              # ~6 crossings of the box
        v = p.vel - np.array([20.0, -13.0, 7.0])
        c = np.sqrt(5 / 3 * np.mean(sim.forces.pressure / sim.dens.rho))
        # the relative motion stays a small fraction of the sound speed
        assert np.sqrt((v**2).sum(axis=1).mean()) < 0.1 * c
        assert abs(np.mean(sim.dens.rho) / np.mean(rho0) - 1.0) < 0.02


def test_lattice_start_runs_with_dtfe():
    """An exact lattice (degenerate Delaunay) in uniform pressure stays exactly at rest."""
    from hydro.ic import lattice
    x = lattice(7, 1.0)
    p = Particles(x, 0.0, 1.0 / len(x), 1.0)
    sim = Simulation(p, "dtfe", box=1.0)
    sim.compute()
    assert np.abs(sim.acc).max() < 1e-10
    for _ in range(5):
        sim.step()
    assert np.abs(p.vel).max() < 1e-10


def test_bad_input_is_refused_clearly():
    x = np.random.default_rng(0).random((100, 3))
    with pytest.raises(ValueError, match="entropy"):
        Particles(x, 0.0, 0.01, np.where(np.arange(100) == 5, -1.0, 1.0))
    with pytest.raises(ValueError, match="mass"):
        Particles(x, 0.0, np.where(np.arange(100) == 9, 0.0, 0.01), 1.0)
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        Particles(bad, 0.0, 0.01, 1.0)
    p = Particles(x, 0.0, 0.01, 1.0)
    with pytest.raises(ValueError, match="valid names"):
        Simulation(p, "mesh-free-magic", box=1.0)
    with pytest.raises(ValueError, match="periodic box"):
        Simulation(p, "dtfe", box=None).compute()
    with pytest.raises(ValueError, match="outside the periodic box"):
        Simulation(Particles(x * 2.0, 0.0, 0.01, 1.0), "sph", box=1.0)


def test_blowup_stops_with_a_message():
    x = glass(343, 1.0, seed=5)
    p = Particles(x, 0.0, 1.0 / 343, 1.0)
    sim = Simulation(p, "sph", box=1.0, dt_min=1e-3)
    p.entropy[10] = 1e12                         # a particle 1e12 times hotter: dt collapses
    sim.compute()
    with pytest.raises(SimulationError, match="dt_min"):
        sim.step()


def test_dtfe_restart_fields_reproduce_the_hinted_tessellation():
    """Each DTFE step starts its tessellation from the last step's ghost images, which moves
    the round-off (1e-15 here); the mask the snapshot keeps (restart_fields: the one the
    last tessellation started from) makes a fresh estimator reproduce that step bit for bit,
    and hand the same mask to the next."""
    from estimator_contract import clustered
    rng = np.random.default_rng(4)
    x = clustered(4000, rng)
    m = 0.5 + rng.random(len(x))
    y = np.mod(x + 2e-3 * rng.standard_normal(x.shape), 1.0)
    box = np.ones(3)
    straight = get_estimator("dtfe")
    straight.compute(x, m, box)
    a = straight.compute(y, m, box)
    saved = straight.restart_fields()           # written with the snapshot at y
    assert set(saved) == set(straight.restart_names)
    resumed = get_estimator("dtfe")             # a resumed run recomputes at y
    resumed.restore_fields(saved)
    b = resumed.compute(y, m, box)
    assert np.array_equal(a.rho, b.rho) and np.array_equal(a.jacobian.vec, b.jacobian.vec)
    assert np.array_equal(straight.restart_fields()["PeriodicImages"],
                          resumed.restart_fields()["PeriodicImages"])
    c = get_estimator("dtfe").compute(y, m, box)              # no mask: other round-off
    assert not np.array_equal(a.rho, c.rho)
    assert np.abs(a.rho / c.rho - 1).max() < 1e-13
