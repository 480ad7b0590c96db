"""The time loop: kick-drift-kick leapfrog with a global adaptive step.

One step of length dt (Springel 2005, section 3; seed ch. 2.2):

    v += a dt/2,  A += (dA/dt) dt/2                    (kick, rates from the previous forces)
    x += v dt, wrapped into the periodic box           (drift)
    rho, Jacobian <- estimator(x)                      (density at the new positions)
    effects' sources over dt (e.g. cooling of A)       (operator split, fixed positions)
    a, dA/dt <- equation of motion + viscosity + effects' accelerations, at the
               predicted velocity v + a_old dt/2 and entropy A + (dA/dt)_old dt/2
               (the state at the step's end, as GADGET predicts it)
    v += a dt/2,  A += (dA/dt) dt/2                    (kick)
    effects' events

Particles of other kinds than gas (stars, dark matter) are collisionless: the estimator sees
the gas only (kept first in the arrays, so gas quantities are the views [:n_gas]), and they
are kicked by the effects' accelerations (gravity, static potentials) and drifted.

The step is dt = min(C_cfl min_i h_i / v_sig,i ; C_acc min_i sqrt(h_i / |a_i|) ; effect limits),
with h_i the estimator's resolution length (SPH smoothing length, W_i^(1/D) for DTFE) and
v_sig the signal velocity (hydro.forces). Without viscosity and cooling the scheme is
second order and time reversible for a fixed dt, so in smooth adiabatic flow the energy error
is bounded and O(dt^2). The pressure must be taken at the predicted entropy: with the entropy
of the step's start (half a kick behind) the shock-heated gas pushes with the pressure of half
a step earlier, a first-order error; measured on the Evrard collapse (N = 4000, t = 3) it
made the largest |dE/E| 6.6e-3 with global and 1.4e-2 with block steps, against 5.3e-4 and
3.3e-3 with the prediction (Sedov, N = 4096: 1.1e-3 -> 2.2e-4).

Tessellation flips. A DTFE density jumps when the Delaunay connectivity changes (five
particles cospherical), with no motion to pay for it, so in the entropy formulation the thermal
energy m u(A, rho) would jump too. With ``flip_correction`` (default on for estimators whose
density is not smooth) every step compares the new density with the smooth prediction
ln rho_pred = ln rho_old + dt <(d rho/dt)/rho>, d rho_j/dt = sum_i (d rho_j/d x_i) . v_i at
the drift velocity, and rescales A by (rho_pred/rho_new)^(gamma-1): u then stays continuous across
the jump and total energy is conserved to the integrator's order; the price is that entropy is
no longer exactly conserved at flips. The smooth rate is the mean of the rates before and
after the step (trapezoid rule). Measured on the DTFE Sedov blast (N = 8000, t = 0.02): total
energy error +55 % without the correction, +0.11 % with it at C_cfl = 0.3, +0.003 % at 0.15. For a smooth estimator the rescaling would only be an
O(dt^2) change of A and is off.

A step that produces NaN/inf, or a step below ``dt_min``, stops the run with an error that
names the particles and the quantity that went wrong.
"""
from __future__ import annotations

import time

import numpy as np

from dtfe import arrays

from .effects.base import Effect
from .blocks import BlockTimeline
from .estimators import DensityResult, PairSet, get_estimator
from .forces import Forces, Viscosity, hydro_forces
from .jacobian import Jacobian
from .particles import GAS, KIND_RANK, PART_TYPE, STAR, Particles
from .thermo import entropy_from_energy, entropy_from_pressure, specific_energy
from .units import NONE, UnitSystem


class SimulationError(RuntimeError):
    """A run cannot continue; the message says what went wrong and where."""


class Simulation:
    """A particle hydrodynamics run.

    Parameters
    ----------
    particles : hydro.particles.Particles
    estimator : "sph" | "dtfe" or an Estimator instance; ``estimator_params`` go to it.
    box : periodic box side lengths (scalar or (D,)) or None for an open domain.
    gamma : adiabatic index (5/3 unless the scene says otherwise).
    viscosity : hydro.forces.Viscosity or None (no artificial viscosity).
    effects : list of hydro.effects Effect instances; only these are ever called.
    units : hydro.units.UnitSystem (default: dimensionless NONE).
    courant, acc_factor : step-size factors C_cfl and C_acc.
    dt_min, dt_max : the shortest step allowed (a run stops below it) and the longest.
    timestepping : "global" (one adaptive step for all) or "block" (individual power-of-two
        steps below dt_max, max_level levels deep, with the Saitoh-Makino limiter factor
        ``limiter`` or None; hydro.blocks).
    seed : seed of the run's random generator (effects draw from ``sim.rng``).
    u_initial : None, or (N,) specific internal energies the run starts with: the
        entropies are then set from them with the estimator's density at t = 0,
        A = (gamma - 1) u / rho^(gamma - 1), so the thermal energy is exactly sum m u.
    p_initial : None, or (N,) pressures the run starts with, set the same way (A = P / rho^gamma
        with the estimator's density): a layered state in pressure equilibrium starts in it
        whatever the estimator's density at the layers (the Kelvin-Helmholtz test).
    """

    def __init__(self, particles: Particles, estimator="sph", box=None, gamma=5.0 / 3.0,
                 viscosity: Viscosity | None = Viscosity(), effects=(), units: UnitSystem = NONE,
                 courant=0.3, acc_factor=0.25, dt_min=0.0, dt_max=np.inf, seed=0,
                 estimator_params=None, flip_correction=None, u_initial=None,
                 p_initial=None, timestepping="global", max_level=30, limiter=4.0):
        if not isinstance(particles, Particles):
            raise ValueError("particles must be a hydro.particles.Particles instance")
        particles = particles.gas_first()
        self.particles = particles
        self.estimator = get_estimator(estimator, **(estimator_params or {}))
        self.box = None if box is None else np.broadcast_to(
            np.asarray(box, dtype=np.float64), (particles.ndim,)).copy()
        if self.box is not None:
            if not (np.isfinite(self.box).all() and (self.box > 0).all()):
                raise ValueError(f"box side lengths must be finite and positive; got "
                                 f"{self.box.tolist()}")
            out = ((particles.pos < 0) | (particles.pos >= self.box)).any(axis=1)
            if out.any():
                raise ValueError(f"{out.sum()} particles lie outside the periodic box [0, L) "
                                 f"(first: {np.flatnonzero(out)[:8].tolist()}); wrap them with "
                                 "np.mod(pos, box)")
        if not gamma > 1.0:
            raise ValueError(f"gamma must be > 1; got {gamma}")
        self.gamma = float(gamma)
        self.viscosity = viscosity
        for e in effects:
            if not isinstance(e, Effect):
                raise ValueError(f"effects must be hydro.effects.Effect instances; got {e!r}")
        self.effects = list(effects)
        self.units = units
        self.flip_correction = (not self.estimator.smooth) if flip_correction is None \
            else bool(flip_correction)
        self.courant, self.acc_factor = float(courant), float(acc_factor)
        self.dt_min, self.dt_max = float(dt_min), float(dt_max)
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        if timestepping not in ("global", "block"):
            raise ValueError(f"timestepping must be 'global' or 'block'; got {timestepping!r}")
        if timestepping == "block" and viscosity is not None and viscosity.balsara:
            raise ValueError("the Balsara shear switch needs every particle's full set of "
                             "viscosity pairs, which block substeps do not build; use "
                             "timestepping='global' or Viscosity(balsara=False)")
        self.blocks = (BlockTimeline(particles.n, dt_max, max_level, limiter)
                       if timestepping == "block" else None)
        self._needs_levels = self.blocks is not None
        # block steps: d ln rho / dt and time of each gas particle's last density
        self._rho_rate = np.zeros(particles.n_gas)
        self._t_rho = np.zeros(particles.n_gas)
        # steps capped by effects until the particles' next forces (limit_steps)
        self._dt_cap = np.full(particles.n, np.inf)
        self.active, self.active_dt, self.active_gas = slice(None), 0.0, slice(None)
        self.t = 0.0
        self.step_count = 0
        self.dens = None
        self.forces = None
        self.acc = None
        # wall time per phase; "density" = "neighbours" (tree or tessellation, h solve) +
        # "jacobian" (density Jacobian and viscosity pairs)
        self.timing = {"density": 0.0, "neighbours": 0.0, "jacobian": 0.0, "forces": 0.0,
                       "effects": 0.0, "integrate": 0.0}
        self._hooks = {h: [e for e in self.effects if e.implements(h)] for h in Effect.HOOKS}
        # wall time of each effect's accelerations, sources, events and timestep hooks [s]
        # (their sum is part of timing["effects"] and of the time steps' cost)
        self.effect_timing = {}
        if u_initial is not None and p_initial is not None:
            raise ValueError("give u_initial or p_initial, not both")
        for name, given, to_entropy in (("u_initial", u_initial, entropy_from_energy),
                                        ("p_initial", p_initial, entropy_from_pressure)):
            if given is None:
                continue
            ng = particles.n_gas
            q = np.broadcast_to(np.asarray(given, dtype=np.float64), (ng,))
            if not (np.isfinite(q) & (q > 0)).all():
                raise ValueError(f"{name} must be finite and positive for every gas particle")
            self._density()
            particles.entropy[:ng] = to_entropy(q, self.dens.rho, self.gamma)
        for e in self._hooks["setup"]:
            e.setup(self)
        if self.dens is not None and self.forces is None:
            self._forces()            # the density of u/p_initial serves the first step too

    # ------------------------------------------------------------------ physics
    @property
    def gas(self) -> np.ndarray:
        return self.particles.kind == GAS

    @property
    def n_gas(self) -> int:
        """Gas particles come first (Particles.gas_first): gas quantities are [:n_gas]."""
        return self.particles.n_gas

    def _density(self):
        p = self.particles
        t0 = time.perf_counter()
        ng = self.n_gas
        if ng == 0:
            D = p.ndim
            self.dens = DensityResult(rho=np.zeros(0), jacobian=Jacobian(
                np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros((0, D))),
                pairs=PairSet(*(np.zeros(0, np.int64),) * 2, *(np.zeros((0, D)),) * 2),
                h=np.zeros(0))
            return
        g = self.active_gas
        if self.estimator.supports_active and not isinstance(g, slice) and g.size < ng:
            self.dens = self.estimator.compute(p.pos[:ng], p.mass[:ng], self.box, active=g)
            # inactive neighbours: their last density, predicted along their last rate
            # rho(t) = rho exp((d ln rho/dt) (t - t_rho)) (GADGET's prediction)
            lag = self.t - self._t_rho
            lag[g] = 0.0
            self.dens.rho = self.dens.rho * np.exp(self._rho_rate * lag)
        else:
            self.dens = self.estimator.compute(p.pos[:ng], p.mass[:ng], self.box)
        self.timing["neighbours"] += self.dens.info.get("time_neighbours", 0.0)
        self.timing["jacobian"] += self.dens.info.get("time_jacobian", 0.0)
        bad = ~(np.isfinite(self.dens.rho) & (self.dens.rho > 0))
        if bad.any():
            raise SimulationError(f"estimator {self.estimator.name!r} returned non-positive or "
                                  f"non-finite densities for particles {p.ids[bad][:8].tolist()} "
                                  f"at t = {self.t:.6g}")
        self.timing["density"] += time.perf_counter() - t0

    def _forces(self, vel_pred=None, entropy_pred=None):
        p = self.particles
        t0 = time.perf_counter()
        v = p.vel if vel_pred is None else vel_pred
        self.vel_forces = v           # the velocities of this force evaluation (for effects)
        ng = self.n_gas
        A = p.entropy[:ng] if entropy_pred is None else entropy_pred
        self.forces = hydro_forces(self.dens, v[:ng], p.mass[:ng], A, self.gamma,
                                   self.viscosity)
        if ng == p.n:
            acc = self.forces.acc
        else:
            acc = np.zeros_like(p.pos)
            acc[:ng] = self.forces.acc
        self.timing["forces"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        for e in self._hooks["accelerations"]:
            extra = self._timed(e, e.accelerations)
            if extra is not None:
                acc = acc + extra
        self.timing["effects"] += time.perf_counter() - t0
        self.acc = acc

    def _timed(self, e, hook, *args):
        """Call an effect's hook, adding its wall time to effect_timing[e.name]."""
        t0 = time.perf_counter()
        out = hook(self, *args)
        self.effect_timing[e.name] = self.effect_timing.get(e.name, 0.0) + \
            time.perf_counter() - t0
        return out

    def compute(self):
        """Density and forces at the current state (done automatically before the first step)."""
        self._density()
        self._forces()

    # ------------------------------------------------------------------ stepping
    def particle_timesteps(self, idx=None) -> np.ndarray:
        """(N,) the step each particle's own limits allow: Courant C_cfl h_i / v_sig,i and
        C_acc sqrt(h_i / |a_i|) for gas, the effects' limits (scalars or per particle) for
        all, and dt_max; with ``idx`` (indices) those of the particles idx only, equal to
        the full call's [idx] (block substeps: O(|idx|) work)."""
        if self.forces is None:
            self.compute()
        p = self.particles
        ng = self.dens.h.size
        if idx is None:
            dt, rows, g = np.full(p.n, self.dt_max), slice(None, ng), slice(None, ng)
        else:
            idx = np.asarray(idx, dtype=np.int64)
            dt = np.full(idx.size, self.dt_max)
            rows = np.flatnonzero(idx < ng)
            g = idx[rows]
        h = self.dens.h[g]
        amag = np.sqrt((self.acc[g] ** 2).sum(axis=1))
        with np.errstate(divide="ignore"):
            dt[rows] = np.minimum(dt[rows], np.minimum(self.courant * h / self.forces.vsig[g],
                                                       self.acc_factor * np.sqrt(h / amag)))
        for e in self._hooks["timestep"]:
            dt = np.minimum(dt, self._timed(e, e.timestep, idx))
        return np.minimum(dt, self._dt_cap if idx is None else self._dt_cap[idx])

    def limit_steps(self, idx, dt):
        """Particles ``idx`` must not step longer than ``dt`` (scalar or per particle) from
        now until their next forces: an effect changed their state outside the forces (a
        supernova heated or kicked them), so the signal velocity and acceleration of their
        last forces no longer bound their step. Global steps: the next step is at most
        min dt. Block steps: the particles are also woken (BlockTimeline.wake), mid-step
        ones as the limiter wakes them. Call from ``events`` or ``setup``."""
        idx = np.asarray(idx, dtype=np.int64)
        dt = np.broadcast_to(np.asarray(dt, dtype=np.float64), idx.shape)
        np.minimum.at(self._dt_cap, idx, dt)
        if self.blocks is not None and not self._needs_levels and idx.size:
            self.blocks.wake(idx, dt)

    def timestep(self) -> float:
        """The global step allowed by Courant, acceleration and effect limits."""
        return float(np.min(self.particle_timesteps(), initial=self.dt_max))

    def _check_dt(self, dt):
        if not (dt > 0 and np.isfinite(dt)) or dt < self.dt_min:
            raise SimulationError(f"time step {dt:.3e} at t = {self.t:.6g} (step "
                                  f"{self.step_count}) is below dt_min = {self.dt_min:.3e} or "
                                  f"not positive/finite: {self._dt_culprit()}")

    def step(self, dt=None) -> float:
        """Advance one KDK step; returns the drift length.

        Global steps: every particle takes ``dt`` (default: the adaptive global step).
        Block steps (``timestepping="block"``, hydro.blocks): particles whose new step begins
        get their opening kick, all particles drift to the next step end, and those whose
        step ends there (the active set) get new forces, their closing kick and new levels;
        ``dt`` must be None.
        """
        if self.forces is None:
            self.compute()
        p = self.particles
        ng = self.n_gas
        blocks = self.blocks
        t0 = time.perf_counter()
        a_old = self.acc
        if blocks is None:
            dt = self.timestep() if dt is None else dt
            self._check_dt(dt)
            p.vel += 0.5 * dt * a_old
            p.entropy[:ng] += 0.5 * dt * self.forces.dAdt
        else:
            if dt is not None:
                raise ValueError("block time steps choose their own substeps: call step()")
            if self._needs_levels:
                self._new_levels(np.arange(p.n))
            o = blocks.to_open()
            half = 0.5 * blocks.dt_open[o]
            p.vel[o] += half[:, None] * a_old[o]
            og = o[o < ng]
            p.entropy[og] += half[:og.size] * self.forces.dAdt[og]
            dt = blocks.advance()
        if self.flip_correction and self.dens.jacobian is not None:
            old = self.dens
            ln_rho_pred = np.log(old.rho) + 0.5 * dt * old.jacobian.dot(p.vel[:ng]) / old.rho
        else:
            ln_rho_pred = None
        p.pos += dt * p.vel
        if self.box is not None:
            np.mod(p.pos, self.box, out=p.pos)
            p.pos[p.pos >= self.box] = 0.0       # np.mod(-tiny, L) rounds to L
        if blocks is None:
            self.t += dt
            self.active, self.active_dt = slice(None), dt
            self.active_gas = slice(0, ng)
        else:
            self.t = blocks.t
            idx, dt_step, dt_open = blocks.ending()
            self.active, self.active_dt = idx, dt_step
            self.active_gas = idx[idx < ng]
        self.timing["integrate"] += time.perf_counter() - t0
        self._density()
        if ln_rho_pred is not None:
            # keep u continuous where the density jumped at a tessellation flip (docstring)
            ln_rho_pred += 0.5 * dt * self.dens.jacobian.dot(p.vel[:ng]) / self.dens.rho
            p.entropy[:ng] *= np.exp((self.gamma - 1.0) * (ln_rho_pred - np.log(self.dens.rho)))
        t0 = time.perf_counter()
        if blocks is not None and self.active_gas.size:
            # a woken gas particle gives back the entropy of the opening kick it did not use
            # before the sources act (cooling must not see heat the particle never had:
            # taken back after a strong cooling step it could drive A negative)
            g, gs = self.active_gas, slice(0, self.active_gas.size)
            p.entropy[g] += 0.5 * (dt_step[gs] - dt_open[gs]) * self.forces.dAdt[g]
        for e in self._hooks["sources"]:
            self._timed(e, e.sources, self.active_dt if blocks is None else
                        dt_step[:self.active_gas.size])
        self.timing["effects"] += time.perf_counter() - t0
        if blocks is None:
            self._forces(vel_pred=p.vel + 0.5 * dt * a_old,
                         entropy_pred=p.entropy[:ng] + 0.5 * dt * self.forces.dAdt)
            self._dt_cap[:] = np.inf
            t0 = time.perf_counter()
            p.vel += 0.5 * dt * self.acc
            p.entropy[:ng] += 0.5 * dt * self.forces.dAdt
        else:
            # velocities at this time: v_i = v_stored + a_i (elapsed_i - dt_open_i / 2)
            lag = blocks.elapsed() - 0.5 * blocks.dt_open
            forces_old = self.forces
            lag_A = lag[:ng].copy()
            lag_A[self.active_gas] = 0.5 * dt_step[:self.active_gas.size]   # A given back above
            self._forces(vel_pred=p.vel + lag[:, None] * a_old,
                         entropy_pred=p.entropy[:ng] + lag_A * forces_old.dAdt)
            self._dt_cap[idx] = np.inf
            t0 = time.perf_counter()
            # only the active set takes the new forces; the others keep theirs
            acc = a_old.copy()
            acc[idx] = self.acc[idx]
            g = self.active_gas
            dAdt = forces_old.dAdt.copy()
            dAdt[g] = self.forces.dAdt[g]
            vsig = forces_old.vsig.copy()
            vsig[g] = self.forces.vsig[g]
            self.forces = Forces(acc=acc[:ng], dAdt=dAdt, vsig=vsig,
                                 pressure=self.forces.pressure, sound=self.forces.sound)
            if self.dens.jacobian is not None and ng:
                # d ln rho / dt of the active gas (complete Jacobian rows), for predicting
                # its density while it is inactive
                v = p.vel[:ng] + lag[:ng, None] * a_old[:ng]
                rate = self.dens.jacobian.dot(v) / self.dens.rho
                self._rho_rate[g] = rate[g]
                self._t_rho[g] = self.t
            self.acc = acc
            # closing kick; a woken particle also gives back the part of its opening kick
            # that it did not use (hydro.blocks)
            p.vel[idx] += (0.5 * dt_step)[:, None] * acc[idx] + \
                (0.5 * (dt_step - dt_open))[:, None] * a_old[idx]
            gs = slice(0, g.size)
            p.entropy[g] += 0.5 * dt_step[gs] * dAdt[g]
            self._new_levels(idx)
        self.step_count += 1
        self.timing["integrate"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        for e in self._hooks["events"]:
            self._timed(e, e.events)
        self.timing["effects"] += time.perf_counter() - t0
        self._check_state()
        return dt

    def _new_levels(self, idx):
        """Levels for the particles ``idx`` that have just ended their steps."""
        dt = self.particle_timesteps(idx)
        bad = dt < max(self.dt_min, self.blocks.tick)
        if bad.any() or not np.isfinite(dt).all():
            k = int(idx[np.argmin(dt)])
            raise SimulationError(f"time step {dt.min():.3e} of particle id {self.particles.ids[k]}"
                                  f" at t = {self.t:.6g} is below dt_min = {self.dt_min:.3e} or "
                                  f"the deepest level dt_max / 2^{self.blocks.max_level}: "
                                  f"{self._dt_culprit()}")
        pr = self.dens.pairs
        self.blocks.assign(idx, dt, None if pr is None else (pr.i, pr.j))
        self._needs_levels = False

    def convert_gas(self, parent, star_mass, kind=STAR):
        """New collisionless particles of ``kind`` from the gas particles ``parent`` (gas
        indices, distinct): each takes ``star_mass`` of its parent's mass with its position,
        velocity and acceleration, and a new id (max id + 1, ...: unique across restarts). A parent
        whose star_mass is its whole mass is removed. Mass and momentum are conserved to
        round-off; the thermal energy sum m_star u_parent leaves the gas, and is returned. The
        gas left behind keeps its specific energy u: the densities that involved the lost
        mass (the parents' and their neighbours') are estimated again at the same positions
        (``Estimator.densities_at``) and A is raised to match.

        With block steps the new particle takes its parent's level and step (which has just
        begun: call this from ``events``). Every per-particle array is reordered (gas first,
        the new particles after the existing ones of their kind), as are the estimator's
        and the effects' per-particle states (``reindex`` hooks). Returns (indices of the
        new particles, thermal energy removed)."""
        p = self.particles
        ng, n = self.n_gas, p.n
        parent = np.asarray(parent, dtype=np.int64)
        star_mass = np.broadcast_to(np.asarray(star_mass, dtype=np.float64), parent.shape)
        if parent.size == 0:
            return np.zeros(0, np.int64), 0.0
        if parent.min() < 0 or parent.max() >= ng or not arrays.all_distinct(parent):
            raise ValueError("convert_gas needs distinct gas particle indices")
        if not ((star_mass > 0) & (star_mass <= p.mass[parent] * (1 + 1e-12))).all():
            raise ValueError("convert_gas: star masses must be in (0, parent mass]")
        whole = star_mass >= p.mass[parent] * (1 - 1e-12)
        u = specific_energy(p.entropy[parent], self.dens.rho[parent], self.gamma)
        removed = float((star_mass * u).sum())
        # gas whose density estimate involves a parent's mass (its pairs: parents are active)
        is_parent = np.zeros(ng, dtype=bool)
        is_parent[parent] = True
        touched = is_parent.copy()
        if self.dens.pairs is not None:
            pi, pj = self.dens.pairs.i, self.dens.pairs.j
            touched[pi[is_parent[pj]]] = True
            touched[pj[is_parent[pi]]] = True
        keep = np.ones(ng, dtype=bool)
        keep[parent[whole]] = False
        gas_src = np.flatnonzero(keep)
        rank = KIND_RANK[p.kind[ng:]]
        cut = ng + int(np.searchsorted(rank, PART_TYPE[kind], side="right"))
        src = np.concatenate([gas_src, np.arange(ng, cut), parent, np.arange(cut, n)])
        new = np.arange(gas_src.size + cut - ng, gas_src.size + cut - ng + parent.size)
        mass = p.mass.copy()
        mass[parent] -= np.where(whole, 0.0, star_mass)
        mass = mass[src]
        mass[new] = star_mass
        kinds = p.kind[src]
        kinds[new] = kind
        ids = p.ids[src]
        ids[new] = p.ids.max() + 1 + np.arange(parent.size)
        self.particles = Particles(p.pos[src], p.vel[src], mass, p.entropy[src], kinds, ids,
                                   {k: v[src] for k, v in p.fields.items()})
        # the new particle keeps its parent's whole acceleration for its opening half kick:
        # that half of the hydrodynamic force has already been given to the parent's
        # neighbours (momentum is then conserved to round-off); its next forces are its own
        self.acc = self.acc[src]
        self._dt_cap = self._dt_cap[src]
        f = self.forces
        self.forces = Forces(acc=f.acc[gas_src], dAdt=f.dAdt[gas_src], vsig=f.vsig[gas_src],
                             pressure=f.pressure[gas_src], sound=f.sound[gas_src])
        d = self.dens
        self.dens = DensityResult(rho=d.rho[gas_src], jacobian=None, pairs=None,
                                  h=d.h[gas_src], info=d.info,
                                  f=None if d.f is None else d.f[gas_src])
        self.estimator.reindex(gas_src)
        self._rho_rate, self._t_rho = self._rho_rate[gas_src], self._t_rho[gas_src]
        # the gas left behind keeps its temperature: the densities that involved the lost
        # mass are solved again (Estimator.densities_at, positions unchanged) and A rises
        # so that u = A rho^(gamma-1) / (gamma-1) stays
        aff = np.flatnonzero(touched[gas_src])
        if aff.size:
            pg = self.particles
            ngn = gas_src.size
            rho, h, fg = self.estimator.densities_at(pg.pos[:ngn], pg.mass[:ngn], self.box,
                                                     aff, self.dens, p.mass[gas_src])
            A = pg.entropy[:ngn]
            A[aff] *= (self.dens.rho[aff] / rho) ** (self.gamma - 1.0)
            self.dens.rho[aff], self.dens.h[aff] = rho, h
            if fg is not None and self.dens.f is not None:
                self.dens.f[aff] = fg
            self._t_rho[aff] = self.t
            # the re-solve built a tree of the new gas at these positions (SPH): keep it
            self.dens.tree = self.estimator.last_tree
        b = self.blocks
        if b is not None:
            b.level, b.ti_begin, b.ti_end = b.level[src], b.ti_begin[src], b.ti_end[src]
            b.dt_open = b.dt_open[src]
        # the active set in the new order (consumed parents drop out, new particles join)
        if isinstance(self.active, slice):
            self.active_gas = slice(0, gas_src.size)
        else:
            inv = np.full(n, -1, dtype=np.int64)
            old = np.concatenate([gas_src, np.arange(ng, n)])
            inv[old] = np.concatenate([np.arange(new[0]), np.arange(new[-1] + 1, src.size)])
            act = inv[self.active]
            act = np.sort(np.concatenate([act[act >= 0], new]))
            self.active = act
            self.active_gas = act[act < gas_src.size]
        for e in self._hooks["reindex"]:
            e.reindex(self, src)
        return new, removed

    def velocities_now(self) -> np.ndarray:
        """Velocities at the current time: the stored ones for global steps (all kicks
        closed after a step); with block steps a particle in mid-step has had only the
        opening half kick, and v = v_stored + a (elapsed - dt_open / 2) (as in ``step``)."""
        p = self.particles
        if self.blocks is None or self.acc is None or self._needs_levels:
            return p.vel.copy()
        lag = self.blocks.elapsed() - 0.5 * self.blocks.dt_open
        return p.vel + lag[:, None] * self.acc

    @property
    def synchronised(self) -> bool:
        """True where every particle has just ended a step (always for global steps)."""
        return self.blocks is None or self.blocks.synchronised()

    def run(self, t_end, callback=None, max_steps=None):
        """Step until t_end (global steps: the last step is shortened to land on it; block
        steps: t_end must be a multiple of dt_max, where all particles end their steps).

        ``callback(sim)`` is called after every step; return True from it to stop early.
        """
        if self.blocks is not None:
            k = t_end / self.blocks.dt_max
            if abs(k - round(k)) > 1e-9 * max(k, 1.0):
                raise ValueError(f"block time steps end together only at multiples of dt_max = "
                                 f"{self.blocks.dt_max:g}; run to one (t_end = {t_end:g})")
        while self.t < t_end * (1 - 1e-12):
            if self.blocks is None:
                self.step(min(self.timestep(), t_end - self.t))
            else:
                self.step()
            if callback is not None and callback(self):
                break
            if max_steps is not None and self.step_count >= max_steps:
                break
        return self

    # ------------------------------------------------------------------ diagnostics
    def _dt_culprit(self) -> str:
        if self.forces is None:
            return "no forces yet"
        h = self.dens.h
        if h.size == 0:
            return "no gas particles, so only the effects' limits and dt_max set the step"
        k = int(np.argmin(h / self.forces.vsig))
        return (f"smallest Courant step at particle id {self.particles.ids[k]} (h = {h[k]:.3e}, "
                f"v_sig = {self.forces.vsig[k]:.3e})")

    def _check_state(self):
        p = self.particles
        gas = p.entropy[:self.n_gas]
        if (np.isfinite(p.pos.sum() + p.vel.sum() + gas.sum())
                and (gas.size == 0 or gas.min() > 0)):
            return    # fast path: a NaN or inf makes a sum non-finite
        for name, arr in (("position", p.pos), ("velocity", p.vel)):
            bad = ~np.isfinite(arr).all(axis=1)
            if bad.any():
                raise SimulationError(f"{name} became NaN/inf at step {self.step_count}, "
                                      f"t = {self.t:.6g}, for particle ids {p.ids[bad][:8].tolist()}")
        bad = ~(np.isfinite(p.entropy) & (p.entropy > 0)) & (p.kind == GAS)
        if bad.any():
            raise SimulationError(f"entropy became non-positive or NaN at step {self.step_count}"
                                  f", t = {self.t:.6g}, for particle ids {p.ids[bad][:8].tolist()}")

    def thermal_energy(self) -> float:
        if self.dens is None:
            self.compute()
        p = self.particles
        ng = self.n_gas
        return float((p.mass[:ng] * specific_energy(p.entropy[:ng], self.dens.rho,
                                                    self.gamma)).sum())

    def kinetic_energy(self) -> float:
        p = self.particles
        return float(0.5 * (p.mass * (p.vel**2).sum(axis=1)).sum())

    def energy(self) -> dict:
        """Kinetic, thermal, effect-stored and total energy, and what effects injected."""
        if self.forces is None:
            self.compute()            # the effects' energies (potentials) need their forces
        e = {"kinetic": self.kinetic_energy(), "thermal": self.thermal_energy()}
        e["effects"] = sum(x.energy(self) for x in self._hooks["energy"])
        e["injected"] = sum(x.energy_change(self) for x in self._hooks["energy_change"])
        e["total"] = e["kinetic"] + e["thermal"] + e["effects"]
        return e

    def momentum(self) -> np.ndarray:
        p = self.particles
        return (p.mass[:, None] * p.vel).sum(axis=0)

    def describe(self) -> dict:
        return {"estimator": self.estimator.describe(), "gamma": self.gamma,
                "viscosity": None if self.viscosity is None else vars(self.viscosity),
                "effects": [e.describe() for e in self.effects], "units": self.units.name,
                "box": None if self.box is None else self.box.tolist(),
                "courant": self.courant, "acc_factor": self.acc_factor, "seed": self.seed}
