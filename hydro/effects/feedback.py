"""Supernova feedback (seed ch. 2.5.3, 3.3-3.4; galaxy-model.md 4) as an effect: the energy
of hydro.stars.feedback given to the gas by one of three methods.

Budget. A star of mass m_* and age a (BirthTime; stars without one give nothing) has
released E(a) = eps_sn n_sn E_sn m_* clip((a - t_lag)/(dt_sn - t_lag), 0, 1) (eq. 3.16,
``schedule = "continuous"``, physical units), or, with ``schedule = "instant"``, all of
``energy`` (default eps_sn n_sn E_sn m_*) at a >= 0: at birth (t = 0 for stars of the
initial condition born then: the Sedov test of ch. 3.4). Stars born before the run's start
(a galaxy's old population) count what they released by then as given. The field
FeedbackEnergy holds what a star has given so far; at the end of each of its steps it gives E(a) - FeedbackEnergy, so
the total is exact whatever the steps (``star_dt`` caps a young star's step to spread it).

Methods (hydro.stars.feedback for the formulae):

- "sp": the energy to the nearest gas particle as entropy (eq. 3.6).
- "kf": kicks to the star's SPH neighbours in random directions (eq. 3.9 with its missing
  1/rho), their momentum removed kernel-weighted and scaled so that the kinetic energy rises
  by exactly the energy (directions keyed by seed, star, gas particle and step: hydro.random).
- "pp": a pressure particle pinned to each star from its birth for ``pp_lifetime`` (default
  dt_sn): its entropy A_PP (field PPEntropy) rises by (gamma - 1) E / rho_PP^(gamma-1) with
  each energy (eq. 3.17) and is otherwise constant; its density and smoothing length come
  from the gas at the star (sph.points, the neighbour-number constraint) at every force
  evaluation, and it pushes the gas with a_i = -f_PP (gamma - 1) (E_PP / rho_PP) grad_i W
  (no viscosity). ``momentum_correction`` gives back the momentum the gas gains: "kernel"
  (over the neighbours, W-weighted: Fi's default), "antipodal" (to the neighbour opposite
  the gained momentum: the seed's ch. 5) or "none" (ch. 4). The correction is an
  acceleration evaluated with the PP's force, so with global steps every kick conserves
  momentum to round-off; with block steps it acts on the active neighbours with their steps'
  weights. Live pressure particles are written to snapshots as PartType5 (derived from the
  stars, which carry their state: restart is bit for bit).

Time steps. Gas the feedback heats or kicks is woken (Simulation.limit_steps) to the
Courant step of its new signal velocity (SP: 2 c_new for the heated particle, c_j + c_new
for the star's other neighbours; KF: v_sig + 3 (|dv_i| + max |dv|)); the neighbours of a
pressure particle keep steps below C_cfl h_i / (c_i + c_PP) (``timestep``), with c_PP the
sound speed of its energy shared by the gas mass in its support
(hydro.stars.feedback.pp_sound_speed).

Energy monitor. ``energy_change`` counts what the feedback gave: SP and KF exactly the
energies, PP each raise of E_PP, minus E_PP at a pressure particle's end, plus the work of
the forces that are not from the Lagrangian: a PP that moves with its star,
sum_i m_i a_PP,i . v_* dt_i, and the correction, sum_i m_i a_corr,i . v_i dt_i (zero for a star
at rest without correction, as in the Sedov test). Both are counted over the interval the
force acts on, the two half kicks it gives (the closing one of the step dt that ends now and
the opening one of the step dt' the particle takes next): the moving PP's as
m a_PP . v_* (dt + dt') / 2 (the midpoint rule: with the whole of dt at the step's end, the
right-endpoint rule, the count erred at first order, -0.4 % of the energy for a PP moving
through a glass at C_cfl = 0.3); the correction's at the mean velocities of the two kicks,
which is the kinetic energy they change exactly: m a_c . (v_c - a dt / 4) dt / 2 in the
closing kick, with v_c the velocity after it and a the particle's whole acceleration, and
m a_c . (v_c + a dt' / 4) dt' / 2 in the opening one. What the opening kicks add,
alpha dt' + beta dt'^2, is kept per particle (field PPOpeningWork) and counted when the step
dt' ends. At the force evaluation's predicted velocity the correction's count missed up to
(m a_c dt)^2 / (2 m) per kick, always positive; the antipodal correction, which gives a star's
whole momentum to one particle, made that large (+2.6 % of the injected energy in BCD A1
over 20-30 Myr, +5 % for the moving PP).
Raises and ends of A_PP come after the forces (``events``), so the gas whose step has just
ended gets the change of its PP force (and of its correction) added to the acceleration of
its opening kick (``_retune``), as if the change had come before the forces. Without that
the opening kick after each raise pushed with the old A_PP while E_PP was booked at the new
one, a first-order loss: -0.4 % of the energy in the cold cloud (global steps, 15 Myr),
-3 % of the injected energy in BCD A1's first burst (with it: +0.03 % and -0.3 %).
``energy`` is the E_PP the live pressure particles hold. So total - injected is conserved in a
run without cooling.

Units: the simulation's; the budget is converted from erg, Msun and Myr.
"""
from __future__ import annotations

import numpy as np

from dtfe import arrays

from sph import tree as sph_tree
from sph.points import estimate_in_tree

from .. import random as hrandom
from ..particles import STAR
from ..schema import InputError, Key, choice, positive, show
from ..stars import feedback as FB
from ..thermo import sound_speed, specific_energy
from ..units import MSUN, MYR
from .base import Effect


def _summed(inv, x, n) -> np.ndarray:
    """Rows of x (per listed entry) summed per group inv (an index in range(n))."""
    if x.ndim == 1:
        return np.bincount(inv, weights=x, minlength=n)
    return np.stack([np.bincount(inv, weights=x[:, c], minlength=n)
                     for c in range(x.shape[1])], axis=1)


class Feedback(Effect):
    name = "feedback"
    schema = {
        "method": choice(("sp", "kf", "pp"), "pp", "thermal to the nearest particle (SP, "
                         "eq. 3.6), random kicks (KF, eq. 3.9) or a pressure particle (PP, "
                         "eq. 3.10)"),
        "schedule": choice(("continuous", "instant"), "continuous",
                           "continuous: at a constant rate over dt_sn after t_lag (eq. 3.16, "
                           "physical units); instant: all at once at birth (t = 0 for the "
                           "initial stars: the Sedov test)"),
        "energy": positive("quantity:energy", None, "instant: energy per star (default "
                           "eps_sn n_sn E_sn m_*) [energy]", optional=True),
        "eps_sn": Key("float", FB.EPS_SN, "fraction of the supernova energy that reaches "
                      "the gas (seed: 0.1; ch. 4's weak run 0.05)", lo=0.0, hi=1.0),
        "n_sn": positive("float", FB.N_SN, "supernovae per Msun formed (seed: 0.009)"),
        "dt_sn": positive("quantity:time", None, "duration of the energy release (default "
                          "30 Myr, the life of an 8 Msun star) [time]", optional=True),
        "t_lag": Key("quantity:time", 0.0, "no energy before this age (ch. 5: 3 Myr) [time]",
                     lo=0.0),
        "pp_lifetime": positive("quantity:time", None, "pp: age at which the pressure "
                                "particle ends (default dt_sn; with units 'none' and no "
                                "dt_sn: never) [time]", optional=True),
        "momentum_correction": choice(("none", "kernel", "antipodal"), "none",
                                      "pp: give the gas's momentum back (kernel: Fi's "
                                      "default; antipodal: the seed's ch. 5; none: ch. 4)"),
        "n_neighbours": positive("float", None, "neighbours of a star's SPH estimate "
                                 "(default the SPH estimator's, else 50)", optional=True),
        "star_dt": positive("quantity:time", None, "longest step of a star while it gives "
                            "energy [time]", optional=True),
    }

    @classmethod
    def check_scene(cls, params, resolved, where):
        if params["schedule"] == "continuous" and resolved["units"]["system"] == "none":
            raise InputError(f"{where('schedule')} = 'continuous' needs physical units (the "
                             "budget is in erg per Msun over Myr): set [units] system = "
                             "'code', or use schedule = 'instant' with an energy")
        if (params["schedule"] == "instant" and params["energy"] is None and
                resolved["units"]["system"] == "none"):
            raise InputError(f"{where('energy')} is needed with schedule = 'instant' and units "
                             "'none' (the default eps_sn n_sn E_sn m_* is in erg per Msun); "
                             "set an energy per star")
        if params["t_lag"] and params["schedule"] == "instant":
            raise InputError(f"{where('t_lag')} = {show(params['t_lag'])} has no meaning with "
                             "schedule = 'instant'; remove it")

    # ------------------------------------------------------------------ set-up
    def setup(self, sim):
        p = sim.particles
        self.gamma = sim.gamma
        phys = sim.units.name != "none"
        to_code_t = (MYR / sim.units.time) if phys else None
        dt_sn = self.params["dt_sn"]
        if dt_sn is None and phys:
            dt_sn = FB.DT_SN * to_code_t
        if self.params["schedule"] == "continuous":
            if not phys:
                raise ValueError("feedback schedule 'continuous' needs physical units")
            if not self.params["t_lag"] < dt_sn:
                raise ValueError(f"feedback t_lag must be below dt_sn; got {self.params['t_lag']}")
        self.dt_sn = dt_sn
        life = self.params["pp_lifetime"]
        self.lifetime = life if life is not None else (dt_sn if dt_sn is not None else np.inf)
        nnb = self.params["n_neighbours"]
        self.n_nb = float(nnb if nnb is not None else getattr(sim.estimator, "n_neighbours", 50))
        p.add_field("BirthTime", np.nan)
        p.add_field("FeedbackEnergy", 0.0)
        if self.params["method"] == "pp":
            p.add_field("PPEntropy", 0.0)
            p.add_field("PPOpeningWork", 0.0, shape=(2,))
        self.injected = getattr(self, "injected", 0.0)
        self._cache = None
        self._work = None               # the momentum correction's work, due after the kick
        self._reach_ids, self._reach = np.zeros(0, np.int64), np.zeros(0)
        self._level = np.zeros(0, np.int64)
        stars = np.flatnonzero(p.kind == STAR)
        # stars born before the run's start (an initial old population) have given what they
        # released by then: it is not given again at the first step
        before = stars[p.fields["BirthTime"][stars] < sim.t]
        if before.size:
            p.fields["FeedbackEnergy"][before] = np.maximum(
                p.fields["FeedbackEnergy"][before], self.due(sim, before))
        if sim.dens is None:
            sim._density()          # the first energy may go in now, at the initial densities
        self._give(sim, stars)

    def state(self):
        return {"injected": self.injected}

    def restore(self, state):
        self.injected = float(state["injected"])
        self._cache = None

    def reindex(self, sim, src):
        self._cache = None
        if self._work is not None:
            # gas particle k is the former src[k]; a parent turned wholly into a star drops out
            g, a, dt = self._work
            inv = np.full(int(src.max()) + 1, -1, dtype=np.int64)
            inv[src[:sim.n_gas]] = np.arange(sim.n_gas)
            k = inv[g]
            self._work = (k[k >= 0], a[k >= 0], dt[k >= 0])

    # ------------------------------------------------------------------ the budget
    def due(self, sim, s) -> np.ndarray:
        """Energy the stars ``s`` should have given by now [code units] (module docstring)."""
        p = sim.particles
        age = sim.t - p.fields["BirthTime"][s]
        known = np.isfinite(age)
        age = np.where(known, age, -1.0)
        if self.params["schedule"] == "instant":
            e = self.params["energy"]
            if e is None:
                if sim.units.name == "none":
                    raise ValueError("feedback schedule 'instant' with units 'none' needs an "
                                     "energy per star")
                e = self.params["eps_sn"] * self.params["n_sn"] * FB.E_SN / MSUN * \
                    sim.units.mass / sim.units.energy
                e = e * p.mass[s]
            return np.where(age >= 0.0, e, 0.0)
        u = sim.units
        erg = FB.released(p.mass[s] * u.mass / MSUN, age * u.time / MYR,
                          eps_sn=self.params["eps_sn"], dt_sn=self.dt_sn * u.time / MYR,
                          t_lag=self.params["t_lag"] * u.time / MYR, n_sn=self.params["n_sn"])
        return np.where(known, erg / u.energy, 0.0)

    # ------------------------------------------------------------------ the gas around stars
    def _estimate(self, sim, s):
        """sph.points estimate at the stars ``s`` from the gas now (memoised per time), in
        the SPH density's tree of the gas when there is one (built at these positions
        every substep), else in a tree of its own; the search starts from each star's last
        reach (the result does not depend on it)."""
        key = (sim.t, id(sim.particles.pos))          # positions change only with t
        if self._cache is None or self._cache[0] != key:
            tree = getattr(sim.dens, "tree", None) if sim.dens is not None else None
            self._cache = (key, {}, tree)
        memo = self._cache[1]
        k = s.tobytes()
        if k not in memo:
            p, ng = sim.particles, sim.n_gas
            tree = self._cache[2]
            if tree is None or tree.pos.shape[0] != ng:
                tree = sph_tree.build(np.ascontiguousarray(p.pos[:ng]), sim.box)
                self._cache = (key, memo, tree)
            ids = p.ids[s]
            radius, level = self._guess(ids)
            est = estimate_in_tree(p.pos[s], tree, p.mass[:ng], self.n_nb,
                                   radius_guess=radius, positions=p.pos[:ng],
                                   start_level=level)
            self._remember(ids, est.reach, est.level)
            memo[k] = est
        return memo[k]

    def _guess(self, ids):
        """Where the search starts: 1.1 times each star's last reach (NaN: none yet) and its
        last candidate level (0: none)."""
        if self._reach_ids.size == 0:
            return None, None
        i = np.minimum(np.searchsorted(self._reach_ids, ids), self._reach_ids.size - 1)
        hit = self._reach_ids[i] == ids
        return (np.where(hit, 1.1 * self._reach[i], np.nan),
                np.where(hit, self._level[i], 0))

    def _remember(self, ids, reach, level):
        k = np.concatenate([ids, self._reach_ids])
        v = np.concatenate([reach, self._reach])
        lv = np.concatenate([level, self._level])
        self._reach_ids, first = arrays.unique_first(k)               # the newest first
        self._reach, self._level = v[first], lv[first]

    def _live(self, sim) -> np.ndarray:
        """Stars with a live pressure particle."""
        p = sim.particles
        return np.flatnonzero((p.kind == STAR) & (p.fields["PPEntropy"] > 0.0))

    def _sound(self, sim, g):
        return sound_speed(sim.particles.entropy[g], sim.dens.rho[g], self.gamma)

    # ------------------------------------------------------------------ hooks
    def events(self, sim):
        self._correction_work(sim)
        p = sim.particles
        act = sim.active
        stars = (np.flatnonzero(p.kind == STAR) if isinstance(act, slice) else
                 act[p.kind[act] == STAR])
        self._give(sim, stars)

    def _give(self, sim, s):
        """Give the stars ``s`` their due energy; end pressure particles that are too old."""
        if s.size == 0 or sim.n_gas == 0:
            return
        p = sim.particles
        pp = self.params["method"] == "pp"
        if pp:
            age = sim.t - p.fields["BirthTime"][s]
            old = s[(age >= self.lifetime) & (p.fields["PPEntropy"][s] > 0.0)]
            if old.size:
                est = self._estimate(sim, old)
                A = p.fields["PPEntropy"][old]
                self.injected -= float(FB.pp_energy(A, est.rho, self.gamma).sum())
                p.fields["PPEntropy"][old] = 0.0
                self._retune(sim, old, est, -A)
        dE = self.due(sim, s) - p.fields["FeedbackEnergy"][s]
        give = dE > 0.0
        if pp:
            alive = sim.t - p.fields["BirthTime"][s] < self.lifetime
            p.fields["FeedbackEnergy"][s[give & ~alive]] += dE[give & ~alive]   # lost: no PP
            give &= alive
        s, dE = s[give], dE[give]
        if s.size == 0:
            return
        p.fields["FeedbackEnergy"][s] += dE
        self.injected += float(dE.sum())
        getattr(self, "_" + self.params["method"])(sim, s, dE)

    def _courant(self, sim, g, vsig):
        return sim.courant * sim.dens.h[g] / vsig

    def _sp(self, sim, s, dE):
        p = sim.particles
        ng = sim.n_gas
        est = self._estimate(sim, s)
        first = est.index[est.offsets[:-1]]              # nearest gas particle of each star
        dA = np.zeros(ng)
        np.add.at(dA, first, dE / p.mass[first])
        hot = np.flatnonzero(dA)
        p.entropy[hot] += FB.thermal_entropy(dA[hot], 1.0, sim.dens.rho[hot], self.gamma)
        c_new = self._sound(sim, hot)
        sim.limit_steps(hot, self._courant(sim, hot, 2.0 * c_new))
        # the stars' other neighbours see the hot particle's sound speed
        c_hot = np.zeros(ng)
        c_hot[hot] = c_new
        c_star = np.maximum.reduceat(c_hot[est.index], est.offsets[:-1])
        nb = est.index
        sim.limit_steps(nb, self._courant(sim, nb, self._sound(sim, nb) +
                                          np.repeat(c_star, est.counts)))

    def _kf(self, sim, s, dE):
        p = sim.particles
        ng = sim.n_gas
        est = self._estimate(sim, s)
        own = est.owners()
        dirs = hrandom.directions(sim.seed, hrandom.STREAM_FEEDBACK, p.ids[s][own],
                                  p.ids[est.index], sim.step_count, p.ndim)
        v = sim.velocities_now()[:ng]
        dv = FB.kinetic_kicks(est, dE, p.mass[:ng], v, dirs)
        np.add.at(p.vel, est.index, dv)
        kick = np.sqrt((dv ** 2).sum(axis=1))
        kmax = np.maximum.reduceat(kick, est.offsets[:-1])
        nb = est.index
        vsig = (sim.forces.vsig[nb] if sim.forces is not None else 2.0 * self._sound(sim, nb))
        sim.limit_steps(nb, self._courant(sim, nb, vsig + 3.0 * (kick + np.repeat(kmax,
                                                                                  est.counts))))

    def _pp(self, sim, s, dE):
        p = sim.particles
        est = self._estimate(sim, s)
        dA = FB.pp_entropy(dE, est.rho, self.gamma)
        p.fields["PPEntropy"][s] += dA
        self._retune(sim, s, est, dA)
        self._limit_pp(sim, wake=True)

    def _retune(self, sim, s, est, dA):
        """The pressure particles of the stars ``s`` (estimate ``est``) changed their entropy
        by ``dA`` after the forces: the gas whose step just ended takes its opening kick with
        the new force, as it would have had the change come before them (module docstring).
        The change's correction and works are booked as in ``accelerations``."""
        if sim.forces is None:
            return                          # before the first forces: they will see it
        p = sim.particles
        g, a_g, corr_g, rate_g, _ = self._push(sim, s, est, dA, p.vel[s])
        p.add_field("PPOpeningWork", 0.0, shape=(2,))[g, 0] += 0.5 * rate_g
        sim.acc[g] += a_g
        if corr_g is not None:
            self._book_opening(sim, g, corr_g, p.vel[g], sim.acc[g])

    def _limit_pp(self, sim, wake=False):
        """Steps of the live pressure particles' neighbours: Courant with the PP's sound
        speed, C_cfl h_i / (c_i + c_PP), and C_acc sqrt(h_i / |a_i|) with a_i the sum of
        the pressure particles' forces at their present entropies (a raise of A_PP, or
        many overlapping PPs, strengthen it before the neighbour's next forces). Returns
        (gas indices, steps); ``wake``: also Simulation.limit_steps them."""
        s = self._live(sim)
        if s.size == 0:
            return np.zeros(0, np.int64), np.zeros(0)
        est = self._estimate(sim, s)
        A = sim.particles.fields["PPEntropy"][s]
        c_pp = FB.pp_sound_speed(A, est, self.gamma)
        nb = est.index
        g, inv = est.neighbour_set()                     # work on the neighbours only
        dt = np.full(g.size, np.inf)
        np.minimum.at(dt, inv, self._courant(sim, nb, self._sound(sim, nb) +
                                             np.repeat(c_pp, est.counts)))
        a = FB.pp_accelerations(est, A, self.gamma)
        amag = np.sqrt(sum(np.bincount(inv, weights=a[:, c], minlength=g.size) ** 2
                           for c in range(a.shape[1])))
        with np.errstate(divide="ignore"):
            dt = np.minimum(dt, sim.acc_factor * np.sqrt(sim.dens.h[g] / amag))
        if wake:
            sim.limit_steps(g, dt)
        return g, dt

    def timestep(self, sim, idx=None):
        p = sim.particles
        out = np.full(p.n, np.inf)      # the pressure particles' neighbours, young stars
        if self.params["method"] == "pp" and sim.n_gas:
            g, dt = self._limit_pp(sim)
            out[g] = dt
        if self.params["star_dt"] is not None:
            st = np.flatnonzero(p.kind == STAR)
            age = sim.t - p.fields["BirthTime"][st]
            young = st[(age >= 0) & (age < (self.dt_sn if self.dt_sn is not None else np.inf))]
            out[young] = self.params["star_dt"]
        return out if idx is None else out[idx]

    def accelerations(self, sim):
        if self.params["method"] != "pp":
            return None
        p = sim.particles
        ng = sim.n_gas
        if ng:
            g, adt = sim.active_gas, sim.active_dt
            dt = adt if np.isscalar(adt) else adt[:g.size]      # gas first
            self._opening_work(sim, g, dt)
        s = self._live(sim)
        if s.size == 0 or ng == 0:
            return None
        est = self._estimate(sim, s)
        g, a_g, corr_g, rate_g, dt_g = self._push(sim, s, est, p.fields["PPEntropy"][s],
                                                  sim.vel_forces[s])
        # the moving PP's work, at this force over the closing half kick now and over the
        # opening one when it ends (module docstring)
        self.injected += 0.5 * float((rate_g * dt_g).sum())
        p.add_field("PPOpeningWork", 0.0, shape=(2,))[g, 0] += 0.5 * rate_g
        out = np.zeros_like(p.pos)
        out[g] = a_g
        if corr_g is not None:
            # the correction's work is taken at the velocities after the closing kick
            # (``events``): module docstring
            keep = dt_g > 0
            self._work = (g[keep], corr_g[keep], dt_g[keep])
        return out

    def _push(self, sim, s, est, A, v_star):
        """The force of pressure particles of entropies ``A`` at the stars ``s`` (moving at
        ``v_star``) on their active neighbours, with its momentum correction. Per listed gas
        particle g: the acceleration, the correction's part of it (None without one), the
        rate m a_PP . v_* at which the moving PPs work on it, and its step."""
        p = sim.particles
        ok, dt_e, w_e = self._active_neighbours(sim, est.index)
        a = np.where(ok[:, None], FB.pp_accelerations(est, A, self.gamma), 0.0)
        m = p.mass[est.index]
        own = est.owners()
        rate = m * (a * v_star[own]).sum(axis=1)
        g, inv = est.neighbour_set()
        dt_g = np.zeros(g.size)
        dt_g[inv] = dt_e
        corr_g = None
        mode = self.params["momentum_correction"]
        if mode != "none":
            gained = _summed(own, m[:, None] * a * w_e[:, None], s.size)
            corr = FB.correction_accelerations(est, -gained, p.mass[:sim.n_gas],
                                               np.where(ok, w_e, 1.0), mode, ok)
            a = a + corr
            corr_g = _summed(inv, corr, g.size)
        return g, _summed(inv, a, g.size), corr_g, _summed(inv, rate, g.size), dt_g

    def _book_opening(self, sim, g, a_c, v, a):
        """Keep the work a correction a_c on the gas g (velocity v after the closing kick,
        whole acceleration a) will do in its opening kick: alpha += m a_c . v / 2,
        beta += m a_c . a / 8 (module docstring)."""
        m = sim.particles.mass[g]
        w = sim.particles.add_field("PPOpeningWork", 0.0, shape=(2,))
        w[g, 0] += 0.5 * m * (a_c * v).sum(axis=1)
        w[g, 1] += 0.125 * m * (a_c * a).sum(axis=1)

    def _correction_work(self, sim):
        """The work of the last forces' momentum correction a_c in the closing kick, and
        what the opening kick will add (module docstring), after the closing kick."""
        if self._work is None:
            return
        g, a_c, dt = self._work
        self._work = None
        p = sim.particles
        m, v, a = p.mass[g], p.vel[g], sim.acc[g]
        closing = 0.5 * m * dt * (a_c * (v - 0.25 * dt[:, None] * a)).sum(axis=1)
        self.injected += float(closing.sum())
        self._book_opening(sim, g, a_c, v, a)

    def _opening_work(self, sim, g, dt):
        """The work of the moving PPs and the corrections in the opening kick of the steps
        ``dt`` that the gas ``g`` ends now: alpha dt + beta dt^2 (module docstring)."""
        w = sim.particles.add_field("PPOpeningWork", 0.0, shape=(2,))  # (older snapshots)
        self.injected += float((w[g, 0] * dt + w[g, 1] * dt * dt).sum())
        w[g] = 0.0

    @staticmethod
    def _active_neighbours(sim, nb):
        """For the neighbour entries nb (gas indices): active now?, the step of each active
        one (0 otherwise), and the weight of the momentum it receives (its step; 1 where all
        steps are equal, so the weights cancel)."""
        act, adt = sim.active_gas, sim.active_dt
        if isinstance(act, slice):
            lo, hi = act.indices(sim.n_gas)[:2]
            ok = (nb >= lo) & (nb < hi)
            return ok, np.where(ok, adt if np.isscalar(adt) else 1.0, 0.0), np.ones(nb.size)
        if act.size == 0:
            return np.zeros(nb.size, bool), np.zeros(nb.size), np.ones(nb.size)
        if not (act[1:] > act[:-1]).all():
            raise ValueError("the active gas must be sorted")
        i = np.minimum(np.searchsorted(act, nb), act.size - 1)
        ok = act[i] == nb
        if np.isscalar(adt):
            return ok, np.where(ok, adt, 0.0), np.ones(nb.size)
        dt_e = np.where(ok, adt[i], 0.0)
        return ok, dt_e, dt_e

    def energy(self, sim):
        if self.params["method"] != "pp" or sim.n_gas == 0:
            return 0.0
        s = self._live(sim)
        if s.size == 0:
            return 0.0
        est = self._estimate(sim, s)
        return float(FB.pp_energy(sim.particles.fields["PPEntropy"][s], est.rho,
                                  self.gamma).sum())

    def energy_change(self, sim):
        return self.injected

    def diagnostics(self, sim):
        out = {"E_feedback": self.injected}
        if self.params["method"] == "pp":
            out["pressure_particles"] = int(self._live(sim).size)
        return out

    def snapshot_groups(self, sim) -> dict:
        """The live pressure particles as a PartType5 group (derived from the stars)."""
        if self.params["method"] != "pp" or sim.n_gas == 0:
            return {}
        p = sim.particles
        s = self._live(sim)
        if s.size == 0:
            return {}
        est = self._estimate(sim, s)
        A = p.fields["PPEntropy"][s]
        return {"PartType5": {"Coordinates": p.pos[s], "Velocities": p.vel[s],
                              "Masses": np.zeros(s.size), "ParticleIDs": p.ids[s],
                              "Entropies": A, "Density": est.rho, "SmoothingLength": est.h,
                              "PPEnergy": FB.pp_energy(A, est.rho, self.gamma),
                              "InternalEnergy": specific_energy(A, est.rho, self.gamma)}}
