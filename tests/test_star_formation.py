"""Star formation (seed ch. 2.5.1): the Jeans criterion, the two schemes' rates in a medium
held at fixed density and temperature, and stars formed in a running simulation (mass and
momentum conserved, new ids, block steps)."""
import numpy as np
import pytest

from hydro import random as hrandom
from hydro.effects import StarFormation
from hydro.forces import Viscosity
from hydro.particles import GAS, STAR, Particles
from hydro.simulation import Simulation
from hydro.stars import formation as F
from hydro.ic import glass

M_H, K_B, G_CGS, MSUN = 1.6726e-24, 1.380649e-16, 6.674e-8, 1.98841e33


def test_jeans_mass_against_the_sheet():
    # galaxy-model.md 2.1 [D]: T = 100 K, mu = 1.3, rho = 1.4 m_H n, adiabatic sound speed
    for n, ref in ((100, 6.0e3), (50, 8.6e3), (10, 1.9e4), (1, 6.0e4)):
        s2 = 5 / 3 * K_B * 100 / (1.3 * M_H)
        assert F.jeans_mass(1.4 * M_H * n, s2, G_CGS) / MSUN == pytest.approx(ref, rel=0.01)
    # t_ff = 1/sqrt(4 pi G rho): 2.3 / 3.2 / 7.2 Myr at n = 100 / 50 / 10 (sheet)
    myr = 3.15576e13
    for n, ref in ((100, 2.3), (50, 3.2), (10, 7.2)):
        assert F.free_fall_time(1.4 * M_H * n, G_CGS) / myr == pytest.approx(ref, rel=0.03)


@pytest.mark.parametrize("scheme", ["delay", "stochastic"])
def test_rate_in_a_held_medium_follows_eq_2_23(scheme):
    """dM_*/dt = (eps_sf / tau_sf) M_gas (eq. 2.23): M_* = M0 (1 - exp(-eps t / tau)).
    Stochastic: the curve within 0.5 % of M0 everywhere (measured 0.2 %; 1e4 particles, 1 %
    binomial noise on the per-step count, which averages out in the sum). Delay: the whole
    population forms together (synchronised onset), each time its clock, restarted at the
    last event, has passed tau: event k lies within (tau, tau + dt] of event k - 1, and after
    it M_* = M0 (1 - (1 - eps)^k), a staircase whose e-folding is ln(1/(1 - eps)) / tau =
    1.15 eps / tau; after 3 tau_eff (12 tau, 11 events) M_* is 0.8 % above eq. 2.23's
    value (the issue's bound 3 %; experiments/star_formation_rates.py plots both)."""
    eps = 0.25
    curve, _, tau, _ = F.held_medium(scheme, n=10000, eps_sf=eps)
    t, ms = curve[:, 0], curve[:, 1] / 10000
    ref = 1 - np.exp(-eps * t / tau)
    assert abs(ms[-1] / ref[-1] - 1) < 0.03
    if scheme == "stochastic":
        assert np.abs(ms - ref).max() < 5e-3
    else:
        dt = t[1] - t[0]
        jump = np.flatnonzero(np.diff(np.r_[0.0, ms]) > 0)
        t_ev = t[jump]
        gaps = np.diff(np.r_[0.0, t_ev])
        assert jump.size == 11 and (gaps > tau).all() and (gaps <= tau + dt * (1 + 1e-9)).all()
        # every particle at once: after event k exactly the k-th level of the staircase
        assert np.allclose(ms[jump], 1 - (1 - eps) ** np.arange(1, 12), rtol=0, atol=1e-12)
        assert np.array_equal(np.unique(ms), np.unique(np.r_[0.0, ms[jump]]))


def test_stable_gas_forms_nothing_and_the_clock_resets():
    n = 100
    clock, last = np.zeros(n), np.full(n, -np.inf)
    formed, _ = F.decide("delay", 5.0, 0.1, np.ones(n), np.full(n, 1e3), np.ones(n), 1.0, 1.0,
                         clock, last, 1.0)
    assert not formed.any() and (clock == 5.0).all()
    formed, _ = F.decide("stochastic", 5.0, 100.0, np.ones(n), np.full(n, 1e3), np.ones(n), 1.0,
                         1.0, clock, last, 1.0, ids=np.arange(n))
    assert not formed.any()


def test_gas_above_rho_max_is_converted_whole_at_once():
    """Fi's forced conversion: above the density ceiling a particle becomes a star whole,
    stable or not and whatever its clock; below it nothing changes."""
    n = 6
    rho = np.array([0.5, 2.0, 5.0, 0.5, 2.0, 5.0])
    s2 = np.r_[np.full(3, 1e3), np.full(3, 1e-6)]           # stable, then unstable
    clock, last = np.zeros(n), np.full(n, -np.inf)
    formed, ms = F.decide("delay", 1e-3, 1e-3, rho, s2, np.full(n, 2.0), 2.0, 1.0, clock,
                          last, 1.0, rho_max=1.0)
    assert formed.tolist() == [False, True, True, False, True, True]
    assert (ms[formed] == 2.0).all()
    formed0, _ = F.decide("delay", 1e-3, 1e-3, rho, s2, np.full(n, 2.0), 2.0, 1.0,
                          np.zeros(n), np.full(n, -np.inf), 1.0)
    assert not formed0.any()                                  # the clocks have not run out


def test_random_draws_are_keyed():
    u = hrandom.uniform(3, hrandom.STREAM_SF, np.arange(200000), 11)
    assert abs(u.mean() - 0.5) < 3e-3 and abs(u.var() - 1 / 12) < 1e-3
    # the same key gives the same number whatever the order of the particles
    ids = np.array([5, 2, 9])
    assert np.array_equal(hrandom.uniform(3, 1, ids, 11)[[1, 0, 2]],
                          hrandom.uniform(3, 1, ids[[1, 0, 2]], 11))
    assert not np.array_equal(hrandom.uniform(3, 1, ids, 11), hrandom.uniform(3, 1, ids, 12))
    assert not np.array_equal(hrandom.uniform(3, 1, ids, 11), hrandom.uniform(4, 1, ids, 11))


def _cold_box(timestepping, scheme="stochastic", n=1000, estimator="sph"):
    x = glass(n, 1.0, seed=4)
    rng = np.random.default_rng(2)
    p = Particles(x, 0.01 * rng.normal(size=x.shape), 1.0 / n, 1e-3)
    # M_ref = N_nb m (the default with SPH; DTFE needs it given)
    sf = StarFormation(scheme=scheme, f_sf=1.0, eps_sf=0.25,
                       m_ref=None if estimator == "sph" else 50.0 / n)
    kw = dict(dt_max=0.05, limiter=4.0) if timestepping == "block" else {}
    return Simulation(p, estimator, box=1.0, viscosity=Viscosity(), effects=[sf],
                      timestepping=timestepping, seed=5, **kw)


@pytest.mark.parametrize("timestepping,estimator", [("global", "sph"), ("block", "sph"),
                                                    ("global", "dtfe")])
def test_stars_form_in_a_running_simulation(timestepping, estimator):
    """A cold periodic box (M_J << N_nb m): stars form; total mass and momentum conserved to
    round-off, ids unique and new ones above the old maximum, gas still first, and the energy
    the gas lost to stars accounted for (total - injected constant to the integrator's
    error)."""
    sim = _cold_box(timestepping, estimator=estimator)
    p0 = sim.particles
    M0, P0 = p0.mass.sum(), sim.momentum()
    e0 = sim.energy()
    while sim.t < 0.6 - 1e-12:
        sim.step(None if sim.blocks else min(sim.timestep(), 0.6 - sim.t))
    p = sim.particles
    stars = p.kind == STAR
    assert 50 < stars.sum() < p.n
    assert p.mass.sum() == pytest.approx(M0, rel=1e-13)
    assert np.abs(sim.momentum() - P0).max() < 1e-15
    assert np.unique(p.ids).size == p.n and p.ids[stars].min() >= 1000
    assert (p.kind[:sim.n_gas] == GAS).all() and not (p.kind[sim.n_gas:] == GAS).any()
    assert sim.dens.rho.size == sim.n_gas
    e = sim.energy()
    # the thermal energy of the gas that became stars is booked as injected (negative: 32 %
    # and 34 % of E0); the gas left keeps its u (its densities re-solved with the new
    # masses, Estimator.densities_at), and the balance holds to 7.5e-4 (global) and 3.8e-4
    # (block), against 1.3e-5 / 2.3e-6 without star formation (DTFE, whose density scales
    # with the particle's own mass: 1.3e-4). Keeping A instead of u:
    # -15 %; a first-order prediction of the density change instead of the re-solve: 7e-3.
    assert e["injected"] == -sim.effects[0].removed < -0.2 * e0["total"]
    assert abs((e["total"] - e["injected"]) / e0["total"] - 1) < 2e-3
    if sim.blocks is not None:
        assert sim.blocks.level.size == p.n


@pytest.mark.parametrize("scheme", ["delay", "stochastic"])
def test_star_formation_resumes_bit_for_bit(tmp_path, scheme):
    """Stopped at a synchronisation point and resumed: the same stars (ids, masses,
    positions) as straight through, with block steps and cooling; the particle count grows
    between the snapshot and the end."""
    from hydro import scene as S
    from hydro.run import Runner
    ov = ["ic.n=400", "run.t_end='8 Myr'", "run.snapshot_every='4 Myr'",
          "run.timestepping='block'", "run.dt_max='2 Myr'",
          f"effects.star_formation.scheme='{scheme}'", "effects.star_formation.f_sf=0.05",
          "effects.star_formation.m_ref='1e12 Msun'"]
    r = S.load("two-phase-box-small", ov)
    straight = Runner(r, out=tmp_path / "s", quiet=True)
    straight.run()
    first = Runner(r, out=tmp_path / "r", quiet=True)
    first.run(max_steps=3)
    n_stop = first.sim.particles.n
    again = Runner(r, out=tmp_path / "r", resume=True, quiet=True)
    again.run()
    a, b = straight.sim.particles, again.sim.particles
    assert (a.kind == STAR).sum() > 0 and a.n > n_stop
    for name in ("pos", "vel", "mass", "entropy", "ids", "kind"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # the event log (one row per star, cut back to the snapshot on resume) is the same
    from hydro import eventlog
    la = eventlog.read(tmp_path / "s" / "star_formation_events.csv")
    lb = eventlog.read(tmp_path / "r" / "star_formation_events.csv")
    assert la["star_id"].size == (a.kind == STAR).sum()
    assert set(la["star_id"].astype(int)) == set(a.ids[a.kind == STAR])
    for k in la:
        assert np.array_equal(la[k], lb[k], equal_nan=True), k
    assert np.all(np.isfinite(la["temperature"])) and np.all(la["star_mass"] > 0)
    born = a.fields["BirthTime"][a.kind == STAR]
    assert np.isfinite(born).all() and born.max() <= straight.sim.t


def test_star_formation_does_not_depend_on_the_thread_count(monkeypatch):
    """The cold box with block steps on 1 and 3 threads: the same stars, bit for bit."""
    from sph import parallel
    out = []
    for t in (1, 3):
        monkeypatch.setattr(parallel, "threads", lambda n_threads=None, t=t: t)
        sim = _cold_box("block")
        while sim.t < 0.3 - 1e-12:
            sim.step()
        out.append(sim.particles)
    a, b = out
    assert (a.kind == STAR).sum() > 10
    for name in ("pos", "vel", "mass", "entropy", "ids", "kind"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_event_log_has_the_birth_positions():
    """Each event row holds where its star formed (the new star's position at that step)."""
    from hydro import scene as S
    r = S.load("two-phase-box-small", ["ic.n=400", "effects.star_formation.f_sf=0.05",
                                       "effects.star_formation.m_ref='1e12 Msun'"])
    sim, _ = S.build(r)
    sf = next(e for e in sim.effects if e.name == "star_formation")
    for _ in range(200):
        sim.step(sim.timestep())
        rows = sf.take_events()
        if rows is not None:
            break
    assert rows is not None
    p = sim.particles
    at = {int(i): k for k, i in enumerate(p.ids)}
    k = np.array([at[int(i)] for i in rows["star_id"]])
    assert np.array_equal(np.stack([rows["x"], rows["y"], rows["z"]], axis=1), p.pos[k])
