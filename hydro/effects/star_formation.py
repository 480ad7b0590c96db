"""Star formation (seed ch. 2.5.1) as an effect: hydro.stars.formation applied to the gas
particles whose step has just ended.

Each such particle is tested against the Jeans criterion M_J < M_ref (eqs. 2.20-2.21, the
adiabatic sound speed s^2 = gamma A rho^(gamma-1)); M_ref = N_nb m_init (eq. 2.24, N_nb the
SPH neighbour number, m_init the particle's initial mass) unless ``m_ref`` is set. Then

- scheme "delay" (Gerritsen & Icke, Fi's default): a particle forms a star once it has been
  unstable for tau_sf = f_sf / sqrt(4 pi G rho) (its clock ``SFClock`` is reset while it is
  stable and after it forms a star) and at least ``min_interval`` after its last star; the
  star takes eps_sf of the particle's mass.
- scheme "stochastic": a star of the fixed mass m_new = eps_sf m_init forms with probability
  p = 1 - exp(-(dt / tau_sf) eps_sf m_gas / m_new) in the particle's step dt (Fi's ``nieuw``;
  for m_gas = m_init the seed's 1 - exp(-dt / tau_sf) [L546]), so that the mean rate is
  eq. 2.23's eps_sf m_gas / tau_sf for any gas mass; the draw is keyed by
  (run seed, particle id, step) (hydro.random).

A remainder below ``remove_fraction`` m_init is converted whole (Fi's removgas), and gas
denser than ``rho_max`` (if set) at once (Fi's forced conversion above rhomax). The new star
gets the gas particle's position and velocity (Simulation.convert_gas: mass and momentum are
conserved to round-off); the thermal energy m_star u of the converted gas leaves the energy
budget (``energy_change``); the gas left behind keeps its specific energy (the densities
that involved the lost mass are estimated again, and A rises to match:
Simulation.convert_gas).
Per-particle fields SFClock (time the particle became unstable), LastStarTime and
InitialMass travel through snapshots, so a resumed run forms the same stars.

Units: the simulation's (G from its unit system).
"""
from __future__ import annotations

import numpy as np

from ..particles import STAR
from ..units import MSUN, MYR, YR
from ..schema import InputError, Key, choice, positive
from ..stars import formation as F
from .base import Effect


class StarFormation(Effect):
    name = "star_formation"
    creates_particles = True
    schema = {
        "scheme": choice(("delay", "stochastic"), "delay",
                         "Gerritsen & Icke fixed delay, or stochastic fixed-mass stars"),
        "f_sf": positive("float", 10.0, "tau_sf = f_sf / sqrt(4 pi G rho) (eq. 2.22; seed: "
                         "~10 [L544], ch. 5: 2.5)"),
        "eps_sf": Key("float", 0.25, "fraction of a gas particle's mass that becomes a star "
                      "[L1270]", lo=0.0, lo_open=True, hi=1.0),
        "m_ref": positive("quantity:mass", None, "reference mass of eq. 2.21 (default N_nb "
                          "m_init, eq. 2.24)", optional=True),
        "remove_fraction": Key("float", 0.25, "a remainder below this fraction of the initial "
                               "gas mass is converted whole (Fi: removgas)", lo=0.0, hi=1.0),
        "min_interval": Key("quantity:time", 0.0, "delay scheme: shortest time between two "
                            "stars of one gas particle (Fi: 3 Myr)", lo=0.0),
        "rho_max": positive("quantity:density", None, "gas denser than this becomes a star "
                            "whole at once (Fi's rhomax: 1e11 Msun/kpc^3 ~ 3e3 H cm^-3)",
                            optional=True),
    }

    @classmethod
    def check_scene(cls, params, resolved, where):
        if params["m_ref"] is None and resolved["hydro"]["estimator"] != "sph":
            raise InputError(f"{where('m_ref')} is needed with the "
                             f"{resolved['hydro']['estimator']} estimator (the default "
                             "N_nb m_gas needs SPH's neighbour number)")

    def setup(self, sim):
        p = sim.particles
        self.G = sim.units.G
        p.add_field("InitialMass", 0.0)
        new = p.fields["InitialMass"] == 0.0
        p.fields["InitialMass"][new] = p.mass[new]
        p.add_field("SFClock", sim.t)
        p.add_field("LastStarTime", -np.inf)
        p.add_field("BirthTime", np.nan)          # stars: when they formed (NaN: not known)
        self._rows = []
        self._diag_last = None
        if self.params["m_ref"] is None:
            nnb = getattr(sim.estimator, "n_neighbours", None)
            if nnb is None:
                raise ValueError("star_formation needs m_ref with a non-SPH estimator")
            self._nnb = float(nnb)
        self.formed_mass = getattr(self, "formed_mass", 0.0)
        self.formed = getattr(self, "formed", 0)
        self.removed = getattr(self, "removed", 0.0)

    def m_ref(self, m_init):
        m = self.params["m_ref"]
        return self._nnb * m_init if m is None else np.full_like(m_init, m)

    def events(self, sim):
        p = sim.particles
        g = sim.active_gas
        g = np.arange(g.start or 0, g.stop) if isinstance(g, slice) else g
        if g.size == 0:
            return
        rho = sim.dens.rho[g]
        f = p.fields
        clock, last = f["SFClock"][g], f["LastStarTime"][g]
        dt = sim.active_dt if np.isscalar(sim.active_dt) else sim.active_dt[:g.size]
        formed, ms = F.decide(self.params["scheme"], sim.t, dt, rho,
                              sim.gamma * p.entropy[g] * rho ** (sim.gamma - 1.0), p.mass[g],
                              f["InitialMass"][g], self.m_ref(f["InitialMass"][g]), clock,
                              last, self.G, self.params["f_sf"], self.params["eps_sf"],
                              self.params["remove_fraction"], self.params["min_interval"],
                              p.ids[g], sim.seed, sim.step_count, self.params["rho_max"])
        f["SFClock"][g], f["LastStarTime"][g] = clock, last
        if not formed.any():
            return
        k = g[formed]
        ms = ms[formed]
        t_myr = sim.t * sim.units.time / MYR if sim.units.name != "none" else np.nan
        row = {"time": np.full(k.size, sim.t), "time_myr": np.full(k.size, t_myr),
               "x": p.pos[k, 0].copy(), "y": p.pos[k, 1].copy(),
               "z": p.pos[k, 2].copy() if p.ndim == 3 else np.zeros(k.size),
               "gas_id": p.ids[k].copy(), "star_mass": ms,
               "gas_mass": p.mass[k] - ms, "density": sim.dens.rho[k].copy()}
        for name, col in (("Temperature", "temperature"), ("ElectronFraction",
                                                          "electron_fraction"), ("G0", "G0")):
            row[col] = f[name][k].copy() if name in f else np.full(k.size, np.nan)
        new, removed = sim.convert_gas(k, ms, kind=STAR)
        sim.particles.fields["BirthTime"][new] = sim.t
        row["star_id"] = sim.particles.ids[new].copy()
        self._rows.append(row)
        self.formed_mass += float(ms.sum())
        self.formed += int(k.size)
        self.removed += removed

    def take_events(self):
        """The events since the last call, as columns (hydro.eventlog): time [code units],
        time_myr (NaN without physical units), x, y, z (where the star formed) [length], gas_id,
        star_id, star_mass, gas_mass (left),
        density [code units], temperature [K], electron_fraction, G0 [Habing] (NaN where no
        effect provides them)."""
        rows, self._rows = self._rows, []
        if not rows:
            return None
        return {k: np.concatenate([r[k] for r in rows]) for k in
                ("time", "time_myr", "x", "y", "z", "gas_id", "star_id", "star_mass",
                 "gas_mass", "density",
                 "temperature", "electron_fraction", "G0")}

    def diagnostics(self, sim):
        """Stars formed so far and the star-formation rate since the last progress line
        [mass / time; Msun/yr in code units]."""
        out = {"stars": self.formed, "M_star": self.formed_mass}
        if self._diag_last is not None and sim.t > self._diag_last[0]:
            rate = (self.formed_mass - self._diag_last[1]) / (sim.t - self._diag_last[0])
            if sim.units.name != "none":
                rate = rate * sim.units.mass / sim.units.time * YR / MSUN
            out["SFR"] = rate
        self._diag_last = (sim.t, self.formed_mass)
        return out

    def energy_change(self, sim):
        # thermal energy of the gas that became stars (it leaves the gas' budget)
        return -self.removed

    def state(self):
        return {"formed_mass": self.formed_mass, "formed": self.formed, "removed": self.removed}

    def restore(self, state):
        self.formed_mass = float(state["formed_mass"])
        self.formed = int(state["formed"])
        self.removed = float(state["removed"])
