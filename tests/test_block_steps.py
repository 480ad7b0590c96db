"""Individual (block) time steps: the level rules, the limiter, agreement with global steps,
the Sedov blast with and without the Saitoh-Makino limiter, restarts and thread counts."""
from __future__ import annotations

import numpy as np
import pytest

from hydro import scene as S
from hydro.analytic.sedov import kinetic_radius
from hydro.blocks import BlockTimeline
from hydro.effects.base import Effect
from hydro.ic import glass
from hydro.particles import Particles
from hydro.run import Runner
from hydro.simulation import Simulation


def test_levels_are_aligned_and_rise_one_at_a_time():
    b = BlockTimeline(4, dt_max=1.0, max_level=10, limiter=None)
    b.assign(np.arange(4), np.array([1.0, 0.3, 0.01, 2e-3]))
    assert b.level.tolist() == [0, 2, 7, 9]
    assert (b.ti_end - b.ti == 2 ** (10 - b.level)).all()
    # particle 3 ends first (at 2^-9); it wants dt_max now but may rise one level only
    b.to_open()
    b.advance()
    idx, dt_step, _ = b.ending()
    assert idx.tolist() == [3] and dt_step[0] == 2.0 ** -9
    b.assign(idx, np.array([1.0]))
    assert b.level[3] == 9          # 2^-9 is not a multiple of the level-8 step: stays
    b.to_open()
    b.advance()
    idx, _, _ = b.ending()
    b.assign(idx, np.array([1.0]))
    assert b.level[3] == 8          # now at t = 2^-8: one level up
    with pytest.raises(ValueError, match="below dt_max / 2\\^10"):
        b.assign(idx, np.array([1e-4]))


def test_limiter_wakes_a_neighbour_with_a_long_step():
    b = BlockTimeline(3, dt_max=1.0, max_level=10, limiter=4.0)
    pairs = (np.array([0, 1]), np.array([1, 2]))
    b.assign(np.arange(3), np.array([1.0, 1.0, 0.5]), pairs)
    assert b.level.tolist() == [0, 0, 1]
    b.to_open()
    b.advance()                       # t = 0.5: particle 2 ends and drops to a tiny step
    idx, _, _ = b.ending()
    woken = b.assign(idx, np.array([1e-3]), pairs)
    assert b.level[2] == 10
    # its neighbour 1 may step at most 4x longer: level 8, woken now; 0 follows at level 6
    assert sorted(woken.tolist()) == [0, 1] and b.level.tolist() == [6, 8, 10]
    s = 2 ** (10 - b.level)
    assert (b.ti_end[:2] == (b.ti // s[:2] + 1) * s[:2]).all() and (b.ti_end[:2] > b.ti).all()


def _random_gas(n=512, seed=8, sigma=0.3):
    rng = np.random.default_rng(seed)
    return Particles(glass(n, 1.0, seed=3), sigma * rng.standard_normal((n, 3)), 1.0 / n, 1.0)


def test_block_steps_on_one_level_are_global_steps():
    """With every particle on level 0 (dt_max below all their limits) a block step is the
    global KDK step of length dt_max, bit for bit."""
    glob = Simulation(_random_gas(), "sph", box=1.0)
    dt = 0.25 * glob.timestep()
    block = Simulation(_random_gas(), "sph", box=1.0, timestepping="block", dt_max=dt)
    for _ in range(6):
        glob.step(dt)
        block.step()
        assert block.synchronised and block.blocks.level.max() == 0
    assert block.t == 6 * dt
    for name in ("pos", "vel", "entropy"):
        np.testing.assert_array_equal(getattr(glob.particles, name), getattr(block.particles, name))


def _sedov(mode, limiter="4.0", n=4096, t_end=0.02, rebuild_fraction=None, out=None):
    r = S.load("sedov", [f"ic.n={n}", f"run.timestepping='{mode}'", f"run.limiter={limiter}",
                         f"run.t_end={t_end}", "run.snapshot_every=0.01"])
    sim, _ = S.build(r)
    if rebuild_fraction is not None:
        sim.estimator.rebuild_fraction = rebuild_fraction
    if out is not None:
        out.append(sim)
    E0 = sim.energy()["total"]
    steps = 0
    while sim.t < t_end * (1 - 1e-12):
        sim.step(None if sim.blocks else min(sim.timestep(), t_end - sim.t))
        steps += 1
    p = sim.particles
    R = kinetic_radius(p.pos, p.vel, p.mass, np.full(3, 0.5), box=1.0)
    updates = sim.blocks.updates if sim.blocks else steps * p.n
    return R, sim.energy()["total"] / E0 - 1, updates


def test_sedov_with_block_steps_and_the_limiter():
    """The point blast into cold gas (seed ch. 3.4) is the case the Saitoh-Makino limiter is
    for: without it the cold particles sleep on long steps while the shock arrives."""
    R_g, dE_g, upd_g = _sedov("global")
    R_b, dE_b, upd_b = _sedov("block")
    R_off, dE_off, _ = _sedov("block", "'off'")
    # measured (N = 4096, t = 0.02): global R_K 0.24870, dE +1.11e-3; block R_K 0.24868
    # (-1.1e-4), dE +1.30e-3, with 0.129 of the particle updates; without the limiter R_K
    # 0.24449 (-1.7 %), dE -3.1e-2. Bounds: the 1 % on R_K tightened to what the
    # global run's own energy error allows; the limiter-off failure at half its size.
    assert abs(R_b / R_g - 1) < 1e-3 and abs(dE_b) < 2.5e-3
    assert upd_b < 0.2 * upd_g
    assert dE_off < -1.4e-2 and R_off / R_g - 1 < -0.7e-2


def test_kept_density_tree_changes_only_round_off():
    """The SPH tree kept between substeps and refit (hydro.estimators.sph_estimator) against
    a new tree on every substep (rebuild_fraction 0): the blast's radius and energy error
    agree to round-off amplified over the run, while most substeps refit."""
    kept, new = [], []
    R_k, dE_k, upd_k = _sedov("block", out=kept)
    R_n, dE_n, upd_n = _sedov("block", rebuild_fraction=0.0, out=new)
    ek, en = kept[0].estimator, new[0].estimator
    assert en.refits == 0 and ek.refits > 2 * ek.builds    # measured: 71 refits, 16 builds
    assert upd_k == upd_n
    # measured: R_K equal to the last bit, |Delta dE| 2.2e-16
    assert abs(R_k / R_n - 1) < 1e-12 and abs(dE_k - dE_n) < 1e-12


def test_block_steps_resume_bit_for_bit(tmp_path):
    """Stopped at a synchronisation point (max_steps waits for one) and resumed: the same
    particles as straight through, with cooling acting on each particle's own steps."""
    ov = ["ic.n=400", "run.t_end='8 Myr'", "run.snapshot_every='4 Myr'",
          "run.timestepping='block'", "run.dt_max='2 Myr'"]
    r = S.load("two-phase-box-small", ov)
    straight = Runner(r, out=tmp_path / "s", quiet=True)
    straight.run()
    first = Runner(r, out=tmp_path / "r", quiet=True)
    first.run(max_steps=3)
    assert first.sim.synchronised and 0 < first.sim.t < 0.9 * first.t_end
    assert first.sim.blocks.level.max() > 0           # the hierarchy is in use
    again = Runner(r, out=tmp_path / "r", resume=True, quiet=True)
    again.run()
    for name in ("pos", "vel", "entropy", "ids"):
        assert np.array_equal(getattr(straight.sim.particles, name),
                              getattr(again.sim.particles, name)), name
    assert np.array_equal(straight.sim.blocks.level, again.sim.blocks.level)
    assert straight.sim.blocks.updates == again.sim.blocks.updates


def test_block_steps_do_not_depend_on_the_thread_count(monkeypatch):
    from sph import parallel
    out = []
    for t in (1, 3):
        monkeypatch.setattr(parallel, "threads", lambda n_threads=None, t=t: t)
        sim = Simulation(_random_gas(343, sigma=0.5), "sph", box=1.0, timestepping="block",
                         dt_max=0.05)
        for _ in range(12):
            sim.step()
        assert sim.blocks.level.max() > sim.blocks.level.min()
        out.append((sim.particles.pos.copy(), sim.particles.vel.copy(),
                    sim.particles.entropy.copy()))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


class _UniformField(Effect):
    """A uniform acceleration g: in its presence the same flow runs in a frame falling with
    g (Galilean invariance), so v_with - v_without = g t for every particle."""
    name = "uniform-field"

    def __init__(self, g):
        super().__init__()
        self.g = np.asarray(g, dtype=float)

    def accelerations(self, sim):
        return np.broadcast_to(self.g, sim.particles.pos.shape).copy()


def test_woken_particles_keep_the_kick_consistent():
    """A hot particle in a glass (blast): its neighbours are woken by the limiter. Run with
    and without a uniform field g: measured max |v_g - v_0 - g t| / (g t) = 1.4e-3 (6e-4
    without the limiter: round-off amplified by the blast); dropping the woken particles'
    kick correction gives 2.9e-2."""
    g = np.array([2.0, 0.0, 0.0])
    out = []
    for field in (g, 0.0 * g):
        A = np.ones(512)
        A[0] = 300.0
        sim = Simulation(Particles(glass(512, 1.0, seed=3), 0.0, 1 / 512, A), "sph", box=1.0,
                         timestepping="block", dt_max=0.05, effects=[_UniformField(field)])
        while sim.t < 0.1 - 1e-12:
            sim.step()
        assert sim.synchronised and sim.blocks.level.max() - sim.blocks.level.min() >= 3
        out.append(sim.particles.vel.copy())
    err = np.abs(out[0] - out[1] - g * 0.1).max() / (2.0 * 0.1)
    assert err < 4e-3


@pytest.mark.parametrize("shape", ["clustered", "scattered"])
def test_active_substep_forces_equal_the_full_forces(shape):
    """A substep that recomputes 10 % of the particles (their densities, Jacobian rows, the
    inactive rows' entries they need, viscosity, tree gravity) gives them the accelerations
    and entropy rates of the all-active computation at the same state (inactive neighbours
    then hold exactly the full computation's rho, h, f): measured 2.5e-16 of the largest
    |a| (round-off of the different summation order), bound 1e-13."""
    r = S.load("evrard", ["ic.n=3000", "run.timestepping='block'", "run.t_end=1.0",
                          "run.snapshot_every=0.25"])
    sim, _ = S.build(r)
    p = sim.particles
    rng = np.random.default_rng(3)
    p.vel[:] = 0.1 * rng.normal(size=p.vel.shape)          # approaching pairs: viscosity
    sim.compute()
    acc, dAdt = sim.acc.copy(), sim.forces.dAdt.copy()
    n = p.n
    if shape == "clustered":
        idx = np.sort(np.argsort((p.pos ** 2).sum(axis=1))[:n // 10])
    else:
        idx = np.sort(rng.choice(n, n // 10, replace=False))
    sim.active, sim.active_gas = idx, idx
    sim._density()
    sim._forces()
    scale = np.abs(acc).max()
    assert np.abs(sim.acc[idx] - acc[idx]).max() < 1e-13 * scale
    assert np.abs(sim.forces.dAdt[idx] - dAdt[idx]).max() < 1e-13 * np.abs(dAdt).max()
