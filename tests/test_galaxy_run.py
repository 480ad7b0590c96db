"""A short dwarf-small run in the default test run (issue 15): the seed's ch. 4 dwarf at
2000 + 2000 particles, unsettled, with the star-formation threshold lowered so that stars
form within 10 Myr: mass is conserved, stars form and feed back, and the energy (kinetic,
thermal, self-gravity and halo potential, pressure particles) minus what was injected and
radiated stays put."""
from __future__ import annotations

import numpy as np

from hydro import scene as S
from hydro.particles import STAR
from hydro.units import MYR


def test_dwarf_small_forms_stars_and_conserves():
    r = S.load("dwarf-small", ["ic.n=2000", "ic.n_star=2000", "ic.settle_time=0",
                               "effects.star_formation.m_ref='1e9 Msun'",
                               "effects.star_formation.f_sf=0.3", "run.t_end='10 Myr'"])
    sim, _ = S.build(r)
    p = sim.particles
    n_star0 = int((p.kind == STAR).sum())
    e = sim.energy()
    c0 = e["total"] - e["injected"]
    m0 = p.mass.sum()
    sim.run(10.0 * MYR / sim.units.time)
    p = sim.particles
    e = sim.energy()
    fb = next(x for x in sim.effects if x.name == "feedback")
    assert abs(p.mass.sum() / m0 - 1) < 1e-14
    assert (p.kind == STAR).sum() - n_star0 > 10            # measured: 36 new stars
    assert fb.injected > 0 and (p.fields["PPEntropy"] > 0).sum() > 0
    # measured 8.3e-5 of |E| (dominated by the halo's potential energy) after 10 Myr
    assert abs(e["total"] - e["injected"] - c0) < 2e-4 * abs(c0)
    # the halo is an external field, so momentum is not conserved: it pulls on a centre of
    # mass that wanders by ~R_half/sqrt(N) from its centre with M Omega_h^2 d. Bound: twice
    # that impulse over the run (5.0e-3 of sum m |v| here); measured 2.1e-3 with the DF disk
    # (7.4e-4 with the moment disk: the wander is a random walk, not a systematic drift)
    P = np.linalg.norm(sim.momentum())
    halo = next(x for x in sim.effects if x.name == "halo")
    R = np.sqrt((p.pos ** 2).sum(axis=1))
    d = np.median(R) / np.sqrt(p.n)
    om2 = np.linalg.norm(halo.potential.acceleration(np.array([[d, 0.0, 0.0]]))) / d
    t = 10.0 * MYR / sim.units.time
    assert P < 2 * p.mass.sum() * om2 * d * t


def test_dwarf_small_resumes_bit_for_bit(tmp_path, monkeypatch):
    """Block steps with gravity, star formation, PP feedback and the FUV field, whose trees
    are kept between substeps and refreshed (hydro.effects.gravity, uv_field): stopped at a
    synchronisation point and resumed, the run ends in the same state bit for bit. (dt_max
    5 Myr and rebuild_fraction 1 so that the 1000 gas particles' few substeps refresh.)"""
    from hydro.run import Runner
    r = S.load("dwarf-small", ["ic.n=1000", "ic.n_star=1000", "ic.settle_time=0",
                               "effects.star_formation.m_ref='1e9 Msun'",
                               "effects.star_formation.f_sf=0.3", "run.t_end='15 Myr'",
                               "run.dt_max='5 Myr'", "run.snapshot_every='15 Myr'",
                               "effects.uv_field.rebuild_fraction=1"])
    straight = Runner(r, out=tmp_path / "s", quiet=True)
    straight.run()
    first = Runner(r, out=tmp_path / "r", quiet=True)
    first.run(max_steps=10)           # stops at the synchronisation point of 10 Myr
    assert first.sim.synchronised and 0 < first.sim.t < 0.8 * first.t_end
    # live pressure particles in the snapshot (measured 10): the resumed simulation's setup
    # meets them (the cooling effect once computed forces before the feedback was set up)
    assert (first.sim.particles.fields["PPEntropy"] > 0).sum() >= 5
    # the resumed run is built on the snapshot's particles: no galaxy IC (a settling of up
    # to an hour when not cached); snapshots written before the field list name the same
    # fields (those in every particle group, less the per-particle outputs)
    from hydro.ic import galaxy as G
    from hydro.snapshot import Snapshot
    last = Snapshot(sorted((tmp_path / "r").glob("snapshot_*.hdf5"))[-1])
    listed = last.state["ParticleFields"]
    assert {"BirthTime", "PPEntropy", "Potential", "InitialMass"} <= set(listed)
    del last.state["ParticleFields"]
    assert sorted(Runner._resume_start(last)[0].fields) == sorted(listed)
    monkeypatch.setattr(G, "build", None)
    again = Runner(r, out=tmp_path / "r", resume=True, quiet=True)
    again.run()
    uv = next(x for x in again.sim.effects if x.name == "uv_field")
    assert uv.refreshes > 0                             # the kept tree is in use
    a, b = straight.sim.particles, again.sim.particles
    assert (a.kind == STAR).sum() > 1050                # stars formed (measured 93)
    for name in ("pos", "vel", "entropy", "mass", "ids"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for f in ("G0", "PPEntropy", "BirthTime"):
        assert np.array_equal(a.fields[f], b.fields[f], equal_nan=True), f


def test_step_limits_of_a_subset_equal_the_full_calls():
    """Block substeps ask for the step limits of the particles whose steps end only
    (Simulation.particle_timesteps(idx) and the effects' timestep(sim, idx) hooks: halo,
    self-gravity's stars, the pressure particles' neighbours and young stars, cooling):
    the values equal the full call's [idx] bit for bit, gas and stars, any order."""
    r = S.load("dwarf-small", ["ic.n=1000", "ic.n_star=1000", "ic.settle_time=0",
                               "effects.star_formation.m_ref='1e9 Msun'",
                               "effects.star_formation.f_sf=0.3",
                               "effects.cooling.timestep_fraction=0.3"])
    sim, _ = S.build(r)
    while not (sim.particles.fields["PPEntropy"] > 0).any() or not sim.synchronised:
        sim.step()                    # to live pressure particles and young stars
    hooks = {e.name for e in sim._hooks["timestep"]}
    assert {"halo", "gravity", "feedback", "cooling"} <= hooks
    full = sim.particle_timesteps()
    own = {e.name: e.timestep(sim) for e in sim._hooks["timestep"]}
    rng = np.random.default_rng(3)
    n = sim.particles.n
    limited = np.flatnonzero(np.isfinite(own["feedback"]))[::-1]
    for idx in (rng.permutation(n)[:300], limited, np.array([n - 1, 0]), np.zeros(0, np.int64)):
        np.testing.assert_array_equal(sim.particle_timesteps(idx), full[idx])
        for e in sim._hooks["timestep"]:
            np.testing.assert_array_equal(e.timestep(sim, idx), own[e.name][idx], e.name)
    # each hook's limits vary from particle to particle where they apply (a constant or
    # an all-inf hook would pass the comparison); measured: 2000 / 1000 / 1000 / 19 values
    ng = sim.n_gas
    assert np.unique(own["halo"]).size == n
    assert np.unique(own["gravity"][ng:]).size == n - ng and np.isinf(own["gravity"][:ng]).all()
    assert np.unique(own["cooling"][:ng]).size > 0.9 * ng
    assert 10 < limited.size < n
