"""Radiative cooling and heating of the ISM (seed ch. 2.3-2.4) as a hydro effect.

The one thermal model of hydro.ism (the same functions the equilibrium curves use) applied
to every gas particle over each step, operator split at fixed density: the entropy term
-(gamma-1)/rho^gamma (Gamma - Lambda) of seed eq. 2.9 is integrated with the unconditionally
stable implicit update of hydro.ism.integrate (temperature between its start value and the
local equilibrium for any dt). Heating (photoelectric in the FUV field G0: the scene's
constant, or per gas particle the stars' field ``G0`` of the uv_field effect; cosmic rays)
and the ionization balance are part of the model, so "cooling" here means the net rate
Gamma - Lambda. The model names are those of hydro.ism: "A", "B", "C", "D",
"dalgarno-mccray", "koyama-inutsuka", or "none" (no thermal physics: the effect does nothing).
``h2_cooling = true`` adds the H2-H cooling of seed ch. 6 for the h2 effect's H2Fraction f_m
(x_H2 = f_m/2, held over the step like G0).

Units: the simulation's code units are converted to cgs at this boundary (hydro.units);
the model needs physical units (units = "code"), and gamma = 5/3 (the model's u = 3/2 kT/mu).
"""
from __future__ import annotations

import numpy as np

from ..ism.abundances import ABUNDANCE_SETS
from ..ism.model import MODELS, ZETA_CR_DEFAULT
from ..schema import InputError, Key, choice, non_negative, positive, show
from ..thermo import entropy_from_energy, specific_energy
from .base import Effect


class Cooling(Effect):
    name = "cooling"
    schema = {
        "model": choice(MODELS + ("none",), "D", "thermal model of hydro.ism ('none': off)"),
        "G0": non_negative("float", 1.7, "FUV field [Habing] (with the uv_field effect the "
                           "stars' field per particle replaces it)"),
        "zeta_cr": non_negative("float", ZETA_CR_DEFAULT, "cosmic-ray ionization rate [s^-1]"),
        "Z": non_negative("float", 1.0, "metallicity [units of the abundance set]"),
        "abundances": choice(tuple(ABUNDANCE_SETS), "solar", "abundance set"),
        "x_e": Key("float", None, "fixed electron fraction (models A, B, dalgarno-mccray)",
                   lo=0.0, lo_open=True, hi=1.2, optional=True),
        "eps": Key("float", None, "photoelectric efficiency of dalgarno-mccray ('full': "
                   "eq. 2.16)", lo=0.0, hi=1.0, choices=("full",), optional=True),
        "pe_cutoff": Key("bool", True, "Fi's exp(-(T/2e4)^2) cutoff of the photoelectric "
                         "heating"),
        "cr_heating": Key("bool", True, "cosmic-ray heating (eq. 2.17)"),
        "h2_cooling": Key("bool", False, "H2-H cooling (Le Bourlot et al. 1999, seed ch. 6) "
                          "of the h2 effect's H2Fraction"),
        "timestep_fraction": positive("float", None, "limit dt to this fraction of the "
                                      "shortest cooling time", optional=True),
    }

    @classmethod
    def check_scene(cls, params, resolved, where):
        if params["model"] == "none":
            return
        if resolved["units"]["system"] == "none":
            raise InputError(f"{where('model')} = {show(params['model'])}: the cooling effect "
                             "needs physical units; set [units] system = 'code' (kpc, Msun, km/s)")
        gamma = resolved["hydro"]["gamma"]
        if abs(gamma - 5.0 / 3.0) > 1e-12:
            raise InputError(f"{where('model')} = {show(params['model'])}: the ISM thermal "
                             f"model assumes gamma = 5/3, the scene has hydro.gamma = "
                             f"{show(gamma)}; remove hydro.gamma or the cooling effect")
        if params["h2_cooling"] and "h2" not in resolved["effects"]:
            raise InputError(f"{where('h2_cooling')} = true: the H2 cooling needs the h2 "
                             "effect's H2 fraction; add [effects.h2] or set h2_cooling = false")
        from ..ism import ThermalModel
        try:
            ThermalModel(**{k: v for k, v in params.items() if k != "timestep_fraction"})
        except ValueError as e:
            raise InputError(f"{where('model')} = {show(params['model'])}: {e}") from None

    def setup(self, sim):
        from ..ism import ThermalModel
        if self.params["model"] == "none":
            self.model = None
            return
        if sim.units.name == "none":
            raise ValueError("the cooling effect needs physical units: set [units] system = "
                             "\"code\" (kpc, Msun, km/s) in the scene")
        if abs(sim.gamma - 5.0 / 3.0) > 1e-12:
            raise ValueError(f"the ISM thermal model assumes gamma = 5/3; the scene has "
                             f"gamma = {sim.gamma}")
        p = {k: v for k, v in self.params.items() if k != "timestep_fraction"}
        self.model = ThermalModel(**p)
        self.radiated = 0.0          # code energy units removed (+) / added (-) so far
        sim.particles.add_field("Temperature")
        sim.particles.add_field("ElectronFraction")
        self._update_fields(sim)

    def _state(self, sim, sel=slice(None)):
        """(n_H [cm^-3], u [erg/g]) of the gas particles ``sel`` (indices into the gas)."""
        u = sim.units
        p = sim.particles
        rho = sim.dens.rho[sel]
        n_H = self.model.hydrogen_density(u.to_cgs(rho, "density"))
        u_cgs = u.to_cgs(specific_energy(p.entropy[:sim.n_gas][sel], rho, sim.gamma),
                         "specific_energy")
        return n_H, u_cgs

    def _x_H2(self, sim, sel=slice(None)):
        """n_H2/n_H = H2Fraction/2 of the gas ``sel`` with h2_cooling, else None."""
        if not self.params["h2_cooling"]:
            return None
        f = sim.particles.fields.get("H2Fraction")
        if f is None:
            raise ValueError("cooling h2_cooling = true needs the h2 effect (field H2Fraction)")
        return 0.5 * f[:sim.n_gas][sel]

    @staticmethod
    def _G0(sim, sel=slice(None)):
        """Per-particle G0 of the gas particles ``sel`` where the uv_field effect provides
        it, else None (the model's constant G0)."""
        f = sim.particles.fields.get("G0")
        return None if f is None else f[:sim.n_gas][sel]

    def _update_fields(self, sim):
        if sim.dens is None:
            # the density only: forces wait for every effect's setup (Simulation.__init__)
            sim._density()
        n_H, u_cgs = self._state(sim)
        from ..ism import temperature_from_energy
        T = temperature_from_energy(self.model, n_H, u_cgs, G0=self._G0(sim))
        ng = sim.n_gas
        sim.particles.fields["Temperature"][:ng] = T
        sim.particles.fields["ElectronFraction"][:ng] = self.model.electron_fraction(n_H, T)

    def sources(self, sim, dt):
        """Cool the active gas (all gas for global steps) over its step dt (scalar, or one
        step per active gas particle for block steps)."""
        if self.model is None:
            return
        from ..ism import implicit_step
        p = sim.particles
        g = sim.active_gas
        n_H, u0 = self._state(sim, g)
        dt_s = sim.units.to_cgs(dt, "time")
        T1, u1 = implicit_step(self.model, n_H, dt_s, u=u0, G0=self._G0(sim, g),
                               x_H2=self._x_H2(sim, g))
        u1_code = sim.units.from_cgs(u1, "specific_energy")
        u0_code = sim.units.from_cgs(u0, "specific_energy")
        self.radiated += float((p.mass[g] * (u0_code - u1_code)).sum())
        p.entropy[g] = entropy_from_energy(u1_code, sim.dens.rho[g], sim.gamma)
        p.fields["Temperature"][g] = T1
        p.fields["ElectronFraction"][g] = self.model.electron_fraction(n_H, T1)

    def timestep(self, sim, idx=None):
        f = self.params["timestep_fraction"]
        if f is None or self.model is None:
            return np.inf
        ng = sim.n_gas
        if idx is None:
            g, rows, dt = slice(None, ng), slice(None, ng), np.full(sim.particles.n, np.inf)
        else:
            rows = np.flatnonzero(idx < ng)
            g, dt = idx[rows], np.full(len(idx), np.inf)
        n_H, _ = self._state(sim, g)
        t_cool = self.model.cooling_time(n_H, sim.particles.fields["Temperature"][:ng][g],
                                         G0=self._G0(sim, g), x_H2=self._x_H2(sim, g))
        dt[rows] = sim.units.from_cgs(f * t_cool, "time")
        return dt

    def diagnostics(self, sim):
        if self.model is None:
            return {}
        ng = sim.n_gas
        if ng == 0:                   # all gas has become stars
            return {}
        T = sim.particles.fields["Temperature"][:ng]
        m = sim.particles.mass[:ng]
        M = m.sum()
        return {"cold": float(m[T < 300].sum() / M), "warm": float(m[T > 5000].sum() / M),
                "T_median": float(np.median(T))}

    def state(self):
        return {"radiated": getattr(self, "radiated", 0.0)}

    def restore(self, state):
        self.radiated = float(state["radiated"])

    def energy_change(self, sim):
        # energy the gas has lost to radiation (negative of what was injected)
        return -getattr(self, "radiated", 0.0)

    def implements(self, hook):
        if hook in ("sources", "timestep", "diagnostics", "energy_change") and \
                self.params.get("model") == "none":
            return False
        if hook == "timestep" and self.params.get("timestep_fraction") is None:
            return False
        return super().implements(hook)
