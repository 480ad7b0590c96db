"""Supernova feedback: the SPH estimate at a star (sph.points), the three methods' formulae
(hydro.stars.feedback) against brute force and conservation laws, the block-step wake-up,
and the feedback effect in the Sedov test of seed ch. 3.4 (energy and momentum budgets,
shock radius), restart and snapshots."""
from __future__ import annotations

import numpy as np
import pytest

from hydro import scene as S
from hydro.analytic import sedov
from hydro.blocks import BlockTimeline
from hydro.particles import STAR
from hydro.stars import feedback as FB
import sph
from sph.kernel import W, dW_dh
from sph.points import PointTree, estimate_at, estimate_in_tree

GAMMA = 5.0 / 3.0


def _brute(x, m, p, h, box):
    d = x - p
    if box is not None:
        d -= box * np.round(d / box)
    r = np.sqrt((d ** 2).sum(axis=1))
    return r, (m * W(r, h)).sum(), (m * dW_dh(r, h)).sum()


@pytest.mark.parametrize("box", [1.0, None])
def test_point_estimate_in_the_density_tree_is_estimate_at(box, monkeypatch):
    """sph.points.estimate_in_tree, in the tree sph.estimate built for the particles' own
    densities, gives estimate_at's neighbours and densities (points in the bulk, in a void
    that needs a second, larger search and at the seam), whatever the first search radius:
    none, 1e-8, the whole box, and whatever candidate level it starts at: bit for bit the
    same numbers."""
    rng = np.random.default_rng(4)
    n = 4000
    x = rng.random((n, 3)) if box else rng.normal(size=(n, 3))
    if box:
        x = x[np.linalg.norm(x - 0.5, axis=1) > 0.3]           # a void at the centre
    m = rng.uniform(0.5, 1.5, len(x))
    pts = np.vstack([rng.random((20, 3)) if box else 0.5 * rng.normal(size=(20, 3)),
                     [[0.5, 0.5, 0.5]], [[0.999, 0.001, 0.5]] if box else [[3.0, 0, 0]]])
    tree = sph.estimate(x, m, 50, box=box).tree
    ref = estimate_at(pts, PointTree(x, box), m, 50)
    runs = [estimate_in_tree(pts, tree, m, 50, radius_guess=g, start_level=lv)
            for g, lv in ((None, None), (np.full(len(pts), 1e-8), np.full(len(pts), 3)),
                          (np.full(len(pts), 10.0), np.arange(len(pts)) % 3))]
    e = runs[0]
    assert np.array_equal(e.offsets, ref.offsets) and np.array_equal(e.index, ref.index)
    assert np.abs(e.rho / ref.rho - 1).max() < 1e-14
    assert np.abs(e.h / ref.h - 1).max() < 1e-14
    assert np.abs(e.f / ref.f - 1).max() < 1e-12
    far = 20 if box else 21                    # the void's centre, the open set's outskirt
    assert e.reach[far] > 1.3 * e.reach[:20].max()
    for o in runs[1:]:
        for a in ("h", "rho", "f", "dx", "r", "index", "reach", "level"):
            assert np.array_equal(getattr(e, a), getattr(o, a))
    assert e.level[far] >= (1 if box else 0)   # the void needs more than k_0 candidates
    # the ball searches run in one chunk per thread (from 64 points): the same bits on 3
    from sph import parallel
    many = np.vstack([pts, rng.random((200, 3)) if box else rng.normal(size=(200, 3))])
    one = estimate_in_tree(many, tree, m, 50)
    monkeypatch.setattr(parallel, "threads", lambda n_threads=None: 3)
    o = estimate_in_tree(many, tree, m, 50)
    for a in ("h", "rho", "f", "dx", "r", "index", "reach", "level"):
        assert np.array_equal(getattr(one, a), getattr(o, a))


def test_point_estimate_in_tree_orders_ties_by_index():
    """On a BCC lattice a point at a lattice site has shells of equidistant particles: the
    order of each shell (and so every sum) must not depend on the search radius."""
    from hydro.ic import bcc_lattice
    x = bcc_lattice(8, 1.0)
    m = np.ones(len(x))
    tree = sph.estimate(x, m, 50, box=1.0).tree
    p = x[[0, 100]] + 1e-3 * np.array([[0.0, 0, 0], [1.0, 0, 0]])
    a = estimate_in_tree(p, tree, m, 50)
    b = estimate_in_tree(p, tree, m, 50, radius_guess=np.full(2, 0.49))
    for k in ("h", "rho", "index", "r", "reach"):
        assert np.array_equal(getattr(a, k), getattr(b, k))
    row = a.index[a.offsets[0]:a.offsets[1]]
    r = a.r[a.offsets[0]:a.offsets[1]]
    tied = r[1:] == r[:-1]
    assert tied.sum() > 10 and (row[1:][tied] > row[:-1][tied]).all()


@pytest.mark.parametrize("box", [1.0, None])
def test_point_estimate_matches_brute_force(box):
    """h solves c_D (2h)^3 rho = N_nb m_mean at points that are not particles (near the
    periodic seam too); rho, d rho/dh and the neighbour lists equal the direct sums."""
    rng = np.random.default_rng(2)
    x = rng.random((3000, 3))
    m = rng.uniform(0.5, 1.5, 3000) / 3000
    pts = np.vstack([rng.uniform(0.2, 0.8, (6, 3)), [[0.999, 0.001, 0.5]] if box else
                     [[0.5, 0.5, 0.5]]])
    e = estimate_at(pts, PointTree(x, box), m, 40.0)
    b = None if box is None else np.full(3, box)
    for k in range(len(pts)):
        r, rho, drho = _brute(x, m, pts[k], e.h[k], b)
        assert abs(e.rho[k] / rho - 1) < 1e-13
        assert abs(e.drho_dh[k] / drho - 1) < 1e-12
        assert abs(4 * np.pi / 3 * (2 * e.h[k]) ** 3 * rho / (40 * m.mean()) - 1) < 1e-12
        row = slice(e.offsets[k], e.offsets[k + 1])
        assert set(e.index[row]) == set(np.flatnonzero(r < 2 * e.h[k]))
        assert np.all(np.diff(e.r[row]) >= 0)                  # nearest first
        assert np.allclose(np.sqrt((e.dx[row] ** 2).sum(axis=1)), e.r[row], rtol=1e-14)
    assert not e.capped.any()
    assert np.allclose(e.f, 1 / (1 + e.h * e.drho_dh / (3 * e.rho)), rtol=1e-15)


def test_point_estimate_in_a_cavity_is_capped_at_a_quarter_box():
    """A star in an empty sphere of radius 0.45 in a unit box: no root inside half the box,
    so h = L/4, f = 1 and rho is the kernel sum there."""
    rng = np.random.default_rng(0)
    x = rng.random((3000, 3))
    x = x[((x - 0.5) ** 2).sum(axis=1) > 0.45 ** 2]
    m = np.full(len(x), 1.0 / len(x))
    e = estimate_at([[0.5, 0.5, 0.5]], PointTree(x, 1.0), m, 50)
    assert e.capped[0] and abs(e.h[0] - 0.25) < 1e-9 and e.f[0] == 1.0
    r, rho, _ = _brute(x, m, np.full(3, 0.5), e.h[0], np.ones(3))
    assert abs(e.rho[0] / rho - 1) < 1e-13 and e.counts[0] == (r < 0.5).sum() > 0


def test_pressure_particle_force_is_the_gradient_of_its_energy():
    """a_i = -(1/m_i) d E_PP / d x_i with E_PP = A rho_PP^(gamma-1)/(gamma-1) and h_PP
    re-solved: the Lagrangian force of eq. 3.10 (central differences, measured agreement
    4e-9)."""
    rng = np.random.default_rng(3)
    x = rng.random((3000, 3))
    m = rng.uniform(0.8, 1.2, 3000) / 3000
    pt = np.array([[0.5, 0.5, 0.5]])
    A = 2.0 / 3.0

    def energy(y):
        e = estimate_at(pt, PointTree(y, 1.0), m, 50)
        return FB.pp_energy(A, e.rho, GAMMA)[0], e

    E0, e = energy(x)
    a = FB.pp_accelerations(e, np.array([A]), GAMMA)
    for k in (0, 7, 25, e.counts[0] - 1):
        i = e.index[k]
        num = np.zeros(3)
        for c in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, c] += 1e-6
            xm[i, c] -= 1e-6
            num[c] = -(energy(xp)[0] - energy(xm)[0]) / 2e-6 / m[i]
        # round-off of the difference quotient: ~eps E_PP / (2 d m_i), here 2e-7
        assert np.allclose(a[k], num, rtol=1e-7, atol=100 * 2.2e-16 * E0 / (2e-6 * m[i]))
        assert (a[k] * e.dx[k]).sum() > 0                      # pushes outward


def test_thermal_and_pp_entropies_hold_the_energy():
    m, rho, E = 0.37, 2.5, 1.7
    dA = FB.thermal_entropy(E, m, rho, GAMMA)                 # eq. 3.6
    assert abs(m * dA * rho ** (GAMMA - 1) / (GAMMA - 1) / E - 1) < 1e-15
    assert abs(FB.pp_energy(FB.pp_entropy(E, rho, GAMMA), rho, GAMMA) / E - 1) < 1e-15
    assert abs(FB.pp_entropy(1.0, 1.0, GAMMA) - 2.0 / 3.0) < 3e-16   # the Sedov test's A


def test_kinetic_kicks_carry_exactly_the_energy_and_no_momentum():
    """Two overlapping stars kick moving gas: each star's kicks carry no momentum and raise
    the kinetic energy by exactly its energy (taken one star after the other)."""
    from hydro.random import directions
    rng = np.random.default_rng(4)
    n = 4000
    x = rng.random((n, 3))
    m = rng.uniform(0.5, 1.5, n) / n
    v = rng.normal(0.0, 0.3, (n, 3))
    pts = np.array([[0.5, 0.5, 0.5], [0.52, 0.5, 0.5]])
    e = estimate_at(pts, PointTree(x, 1.0), m, 50)
    dirs = directions(7, 2, np.repeat([10, 11], e.counts), e.index, 5)
    assert np.allclose((dirs ** 2).sum(axis=1), 1.0, rtol=1e-15)
    E = np.array([0.8, 0.3])
    dv = FB.kinetic_kicks(e, E, m, v, dirs)
    v1 = v.copy()
    ke = [0.5 * (m[:, None] * v1 ** 2).sum()]
    for k in range(2):
        row = slice(e.offsets[k], e.offsets[k + 1])
        P = (m[e.index[row], None] * dv[row]).sum(axis=0)
        assert np.abs(P).max() < 1e-15 * np.abs(m[e.index[row], None] * dv[row]).sum()
        np.add.at(v1, e.index[row], dv[row])
        ke.append(0.5 * (m[:, None] * v1 ** 2).sum())
    assert np.allclose(np.diff(ke), E, rtol=1e-11)
    # each kick is along its random direction to within the (small) momentum correction
    cos = (dv * dirs).sum(axis=1) / np.sqrt((dv ** 2).sum(axis=1))
    assert np.median(cos) > 0.95


def test_directions_are_isotropic_and_keyed():
    from hydro.random import directions
    ids = np.arange(200000)
    d = directions(1, 2, ids, ids[::-1].copy(), 3)
    assert np.abs(d.mean(axis=0)).max() < 4 / np.sqrt(3 * ids.size)   # 4 sigma
    assert np.allclose((d ** 2).mean(axis=0), 1 / 3, atol=4 * np.sqrt(4 / 45 / ids.size))
    assert np.array_equal(d[:10], directions(1, 2, ids[:10], ids[::-1][:10].copy(), 3))
    assert not np.array_equal(d[:10], directions(1, 2, ids[:10], ids[::-1][:10].copy(), 4))


@pytest.mark.parametrize("mode", ["kernel", "antipodal"])
def test_momentum_corrections_give_back_the_momentum(mode):
    """sum_i m_i a_i dt_i equals the requested momentum for each point, over the eligible
    neighbours only; antipodal puts it all on the neighbour along the momentum."""
    rng = np.random.default_rng(5)
    n = 3000
    x = rng.random((n, 3))
    m = rng.uniform(0.5, 1.5, n) / n
    e = estimate_at([[0.3, 0.3, 0.3], [0.7, 0.6, 0.5]], PointTree(x, 1.0), m, 50)
    P = np.array([[1.0, -2.0, 0.5], [0.0, 0.3, -0.1]])
    dt = rng.uniform(0.5, 2.0, e.index.size)
    ok = rng.random(e.index.size) < 0.7
    a = FB.correction_accelerations(e, P, m, dt, mode, ok)
    assert np.all(a[~ok] == 0)
    for k in range(2):
        row = slice(e.offsets[k], e.offsets[k + 1])
        got = (m[e.index[row], None] * a[row] * dt[row, None]).sum(axis=0)
        assert np.allclose(got, P[k], rtol=1e-13, atol=1e-15)
        if mode == "antipodal":
            hit = np.flatnonzero((a[row] != 0).any(axis=1))
            cos = (e.dx[row] @ P[k]) / (e.r[row] * np.linalg.norm(P[k]))
            assert hit.size == 1 and hit[0] == np.argmax(np.where(ok[row], cos, -2))


def test_block_wake_cuts_running_and_new_steps():
    """wake: a running step ends at the next boundary of the deeper level, a step just
    begun is shortened, a shallower request changes nothing (as the limiter wakes)."""
    b = BlockTimeline(4, 1.0, max_level=10)
    b.assign(np.arange(4), np.array([1.0, 1.0, 0.25, 1.0]))
    b.ti = 3 * 2 ** 10 // 8                              # t = 3/8, mid-step for 0, 1, 3
    moved = b.wake(np.array([0, 2, 3]), np.array([0.1, 1.0, 0.5]))
    assert set(moved) == {0, 3}
    assert b.level[0] == 4 and b.ti_end[0] == 448             # next multiple of 2^6 ticks
    assert b.ti_end[3] == 2 ** 9 and b.level[3] == 1           # next boundary of dt = 1/2
    assert b.level[2] == 2 and b.ti_end[1] == 2 ** 10          # untouched
    b2 = BlockTimeline(2, 1.0, max_level=10)
    b2.assign(np.arange(2), np.array([1.0, 1.0]))              # steps just begun at t = 0
    b2.wake(np.array([1]), 0.3)
    assert b2.level[1] == 2 and b2.ti_end[1] == 2 ** 8


# ------------------------------------------------------------------ the effect
def _sedov(method, n=4096, timestepping="block", extra=(), star_velocity=None):
    r = S.load("sedov-feedback", [f"ic.n={n}", f"effects.feedback.method={method}",
                                  f"run.timestepping={timestepping}", *extra])
    sim, _ = S.build(r)
    if star_velocity is not None:
        sim.particles.vel[sim.n_gas] = star_velocity
    e = sim.energy()
    c0 = e["total"] - e["injected"]
    worst = 0.0
    while sim.t < 0.04 * (1 - 1e-12):
        sim.step() if sim.blocks is not None else sim.step(min(sim.timestep(), 0.04 - sim.t))
        if sim.synchronised:
            e = sim.energy()
            worst = max(worst, abs(e["total"] - e["injected"] - c0))
    return sim, worst


# Global steps at N = 4096, block steps at the N = 32768 (the seed's 64000 is in
# experiments/sedov_feedback.py). Largest |E - E_injected - E_0| over the synchronisation
# points, measured: global SP 2.5e-4, KF 3.3e-4, PP 4.1e-3 (PP's stiff start: the error
# falls as dt^2 with C_cfl and C_acc halved, 1.1e-3 and 2.6e-4); block (32768) SP 6.4e-4,
# KF 2.1e-3, PP 2.5e-3. The bounds are 2-2.5x these (the bound is 1 %). R_K/R - 1:
# global SP +2.1 %, KF -2.0 %, PP +1.6 %; block (32768) -1.96 %, -1.87 %, -2.18 %.
ENERGY_BOUND = {("global", "sp"): 1e-3, ("global", "kf"): 1e-3, ("global", "pp"): 1e-2,
                ("block", "sp"): 1.5e-3, ("block", "kf"): 5e-3, ("block", "pp"): 6e-3}


@pytest.mark.parametrize("method", ["sp", "kf", "pp"])
@pytest.mark.parametrize("timestepping", ["global", "block"])
def test_sedov_feedback_conserves_energy_and_finds_the_shock(method, timestepping):
    n = 4096 if timestepping == "global" else 32768
    sim, worst = _sedov(method, n=n, timestepping=timestepping)
    e = sim.energy()
    assert abs(e["injected"] - 1.0) < 1e-12   # PP: no work (star at rest, no correction)
    assert worst < ENERGY_BOUND[timestepping, method]
    ng = sim.n_gas
    p = sim.particles
    RK = sedov.kinetic_radius(p.pos[:ng], p.vel[:ng], p.mass[:ng], p.pos[ng], sim.box)
    assert abs(RK / sedov.shock_radius(0.04) - 1) < 0.03
    # the energy has reached the gas: kinetic fraction near the self-similar 0.28
    assert 0.25 < e["kinetic"] < 0.36
    if method == "pp":
        assert 0.05 < e["effects"] < 0.3         # what the pressure particle still holds


@pytest.mark.parametrize("mode", ["kernel", "antipodal"])
def test_pp_momentum_correction_conserves_momentum(mode):
    """Global steps: with the correction the gas's momentum stays at round-off (measured
    1.5e-17); without it the pinned pressure particle gives it 6e-4 (glass asymmetry)."""
    sim, worst = _sedov("pp", timestepping="global",
                        extra=[f"effects.feedback.momentum_correction={mode}"])
    assert np.abs(sim.momentum()).max() < 1e-14
    assert worst < 1e-2


# A star moving through the glass at 5 box lengths per time unit (0.2 of the box by t = 0.04):
# the gas gains momentum asymmetrically, the antipodal correction gives it back to one
# particle at a time, and the moving PP does work. Largest |E - E_injected - E_0| of ~1.3-1.7
# injected, measured: the bookkeeping of hydro.effects.feedback (work over the two half
# kicks) global / block antipodal 4.4e-3 / 1.25e-3 (the global one is the PP's stiff start:
# 4.1e-3 for a star at rest), no correction (block) 1.26e-3. With the correction's work at
# the predicted velocity: 3.4e-2 / 7.7e-2; with the moving PP's work over the ending step
# (right endpoint): no correction (block) 6.3e-3, antipodal (block) 4.9e-3.
@pytest.mark.parametrize("mode,timestepping,bound", [("antipodal", "global", 6e-3),
                                                     ("antipodal", "block", 2.5e-3),
                                                     ("none", "block", 2.5e-3)])
def test_moving_pp_and_its_correction_are_in_the_budget(mode, timestepping, bound):
    sim, worst = _sedov("pp", timestepping=timestepping, star_velocity=[5.0, 0.0, 0.0],
                        extra=[f"effects.feedback.momentum_correction={mode}"])
    e = sim.energy()
    assert 1.25 < e["injected"] < 1.8        # the moving star's PP does work on the gas
    assert worst < bound
    ng = sim.n_gas
    p_gas = (sim.particles.mass[:ng, None] * sim.particles.vel[:ng]).sum(axis=0)
    # global: round-off; block: the correction acts on the active neighbours only (measured
    # 1.2e-2); without it 6.4e-2
    expect = {"global": 1e-12, "block": 2e-2} if mode != "none" else {"block": 0.1}
    assert np.abs(p_gas).max() < expect[timestepping]
    if mode == "none":
        assert np.abs(p_gas).max() > 0.05


def test_pp_without_correction_gives_the_gas_momentum():
    r = S.load("sedov-feedback", ["ic.n=4096", "run.timestepping=global", "run.t_end=0.01"])
    sim, _ = S.build(r)
    sim.run(0.01)
    assert np.abs(sim.momentum()).max() > 1e-4


def test_budget_of_the_continuous_schedule():
    """eq. 3.16: a star of 500 Msun has given eps_sn n_sn E_sn m_* (t - t_lag)/(dt_sn - t_lag)
    in code units at each age, 4.5e50 erg after dt_sn, nothing before the lag."""
    from hydro.units import MYR
    r = S.load("feedback-cold-cloud", ["ic.n=1000", "effects.feedback.t_lag='3 Myr'"])
    sim, _ = S.build(r)
    fb = next(e for e in sim.effects if e.name == "feedback")
    s = np.flatnonzero(sim.particles.kind == STAR)
    erg = sim.units.energy
    for age, frac in ((1.0, 0.0), (3.0, 0.0), (16.5, 0.5), (30.0, 1.0), (45.0, 1.0)):
        sim.t = age * MYR / sim.units.time
        got = fb.due(sim, s)[0] * erg
        assert abs(got - 0.1 * 0.009 * 1e51 * 500 * frac) <= 1e-12 * 4.5e50, age


def test_pressure_particles_in_snapshots_and_restart_bit_for_bit(tmp_path):
    """PP feedback with block steps, stopped and resumed: the same state bit for bit; each
    snapshot has the live pressure particle as PartType5 (not read back as a particle)."""
    import h5py
    from hydro.run import Runner
    from hydro.snapshot import Snapshot
    ov = ["ic.n=2000", "run.t_end=0.02", "run.snapshot_every=0.01",
          "effects.feedback.momentum_correction=kernel"]
    r = S.load("sedov-feedback", ov)
    straight = Runner(r, out=tmp_path / "s", quiet=True)
    straight.run()
    first = Runner(r, out=tmp_path / "r", quiet=True)
    first.run(max_steps=3)
    assert first.sim.t < 0.02
    again = Runner(r, out=tmp_path / "r", resume=True, quiet=True)
    again.run()
    a, b = straight.sim.particles, again.sim.particles
    for name in ("pos", "vel", "mass", "entropy", "ids"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.fields["PPEntropy"], b.fields["PPEntropy"])
    snap = sorted((tmp_path / "s").glob("snapshot_*.hdf5"))[-1]
    with h5py.File(snap) as f:
        assert f["Header"].attrs["NumPart_ThisFile"][5] == 1
        assert [int(f["Header"].attrs[k]) for k in ("Flag_Feedback", "Flag_StellarAge",
                                                    "Flag_Cooling", "Flag_Sfr")] == [1, 1, 0, 0]
        g = f["PartType5"]
        assert g["Masses"][0] == 0 and abs(g["Entropies"][0] - 2 / 3) < 0.02
        assert np.array_equal(g["Coordinates"][0], f["PartType4"]["Coordinates"][0])
    assert Snapshot(snap).particles().n == 2001


@pytest.mark.parametrize("method", ["sp", "kf", "pp"])
def test_feedback_in_cold_dense_gas_is_stable(method):
    """The hard case (feedback-cold-cloud: a 500 Msun star in n_H = 100 cm^-3 gas at 50 K,
    model D cooling) at N = 2000 for 3 Myr with block steps: no NaN, negative entropy or
    step below dt_min, and total - injected - radiated conserved (measured: SP 1e-6, KF
    2.8e-3, PP 4.3e-3 of the injected energy)."""
    r = S.load("feedback-cold-cloud", ["ic.n=2000", f"effects.feedback.method={method}"])
    sim, _ = S.build(r)
    e = sim.energy()
    c0 = e["total"] - e["injected"]
    from hydro.units import MYR
    sim.run(3.0 * MYR / sim.units.time)
    e = sim.energy()
    fb = next(x for x in sim.effects if x.name == "feedback")
    assert abs(fb.injected * sim.units.energy / 4.5e49 - 1) < 1e-12      # 3 of 30 Myr
    assert abs(e["total"] - e["injected"] - c0) < 0.015 * fb.injected


def test_pp_raise_acts_on_the_opening_kick():
    """A raise of A_PP comes after the forces (events). The gas whose step has just ended must
    take its opening kick with the raised force, or E_PP (booked at the raise) runs ahead of
    the work the gas receives: a first-order loss. feedback-cold-cloud, N = 2000, global
    steps, 6 Myr (60 steps, 9e49 erg): |E - E_inj - E_0| / E_inj measured 5.7e-5, and 4.8e-3
    with the opening kick at the old force (the 15 Myr run: 2.9e-4 against 4.0e-3; in BCD A1
    over 20-30 Myr the drift fell from -3.3 % to -0.3 % of the injected energy)."""
    from hydro.units import MYR
    r = S.load("feedback-cold-cloud", ["ic.n=2000", "effects.feedback.method=pp",
                                       "run.timestepping=global"])
    sim, _ = S.build(r)
    e = sim.energy()
    c0 = e["total"] - e["injected"]
    t_end = 6.0 * MYR / sim.units.time
    worst = 0.0
    while sim.t < t_end * (1 - 1e-12):
        sim.step(min(sim.timestep(), t_end - sim.t))
        e = sim.energy()
        worst = max(worst, abs(e["total"] - e["injected"] - c0))
    fb = next(x for x in sim.effects if x.name == "feedback")
    assert abs(fb.injected * sim.units.energy / 9e49 - 1) < 1e-12
    assert worst < 3e-4 * fb.injected


def test_summary_of_a_feedback_blast(tmp_path):
    """hydro sweep's headline numbers for sedov-feedback: R_K about the star, against the
    shock radius of the feedback's energy."""
    from hydro.summary import summary
    r = S.load("sedov-feedback", ["ic.n=2000", "run.t_end=0.01", "effects.feedback.energy=2.0"])
    sim, _ = S.build(r)
    sim.run(0.01)
    ng = sim.n_gas
    p = sim.particles
    got = summary(sim, r, tmp_path)
    RK = sedov.kinetic_radius(p.pos[:ng], p.vel[:ng], p.mass[:ng], p.pos[ng], sim.box)
    assert got["R_K"] == RK
    assert got["R_K_rel_error"] == RK / sedov.shock_radius(0.01, 2.0) - 1


def test_woken_particle_keeps_the_entropy_integral():
    """A gas particle woken in mid-step (Simulation.limit_steps) ends its cut step with
    A = A_start + dt/2 (dA/dt_start + dA/dt_end): the opening kick it did not use is given
    back (before the sources act), as for the limiter's wake-ups."""
    from hydro import ic
    from hydro.particles import Particles
    from hydro.simulation import Simulation
    x = ic.glass(512, 1.0, seed=0)
    v = -0.3 * (x - 0.5)                          # converging: viscous heating, dA/dt > 0
    hot = np.argsort(((x - 0.3) ** 2).sum(axis=1))[:6]
    v[hot] *= 10.0                                # a few particles on deeper levels
    sim = Simulation(Particles(x, v, 1.0 / 512, 1e-3), "sph", box=1.0,
                     timestepping="block", dt_max=0.05, max_level=12, limiter=None)
    sim.compute()
    A_s, d_s = sim.particles.entropy.copy(), sim.forces.dAdt.copy()
    sim.step()
    b = sim.blocks
    mid = np.flatnonzero((b.ti_end > b.ti) & (b.level == b.level.min()) & (d_s > 0))
    k = int(mid[np.argmax(d_s[mid])])
    sim.limit_steps([k], 2.5 * sim.t)                # cut its step: it ends soon
    assert b.ti_end[k] < b.ti + b.step_ticks(b.level.min())
    while b.ti_end[k] > b.ti or sim.t == 0:
        sim.step()
        if b.ti_begin[k] == b.ti:
            break
    dt = sim.t
    expect = A_s[k] + 0.5 * dt * (d_s[k] + sim.forces.dAdt[k])
    assert abs(sim.particles.entropy[k] / expect - 1) < 1e-12
    assert abs(dt - b.dt_max) > 0.1 * b.dt_max      # the step was cut


def test_stars_older_than_the_run_count_their_past_energy_as_given():
    """A 15 Myr old star at t = 0 has given half its budget before the run: the run gives
    it only the rest (none of it at the start)."""
    from hydro.units import MYR
    r = S.load("feedback-cold-cloud", ["ic.n=1000", "ic.star_age='15 Myr'"])
    sim, _ = S.build(r)
    fb = next(e for e in sim.effects if e.name == "feedback")
    s = np.flatnonzero(sim.particles.kind == STAR)
    erg = sim.units.energy
    assert fb.injected == 0.0
    assert abs(sim.particles.fields["FeedbackEnergy"][s[0]] * erg / 2.25e50 - 1) < 1e-12
    sim.run(1.0 * MYR / sim.units.time)
    assert abs(fb.injected * erg / (4.5e50 / 30) - 1) < 1e-12
