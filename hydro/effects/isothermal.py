"""Isothermal gas (seed ch. 4 [L1286]: the gas disk settles "isothermally at T = 1e4 K without
star formation and feedback") as an effect: at the end of each of its steps every active gas
particle's entropy is reset to the temperature's,

    A_i = (gamma - 1) u_T / rho_i^(gamma - 1),   u_T = k_B T / ((gamma - 1) mu m_H),

so P = (gamma - 1) rho u_T = rho c_iso^2 (the viscous heating of a step is removed at its end).
``mu`` defaults to neutral atomic gas of the solar abundance set (1.25). ``energy_change`` is
the thermal energy the resets have added (+) or removed (-), for the energy monitor.
Units: the simulation's code units (needs physical units: T is in K).
"""
from __future__ import annotations

import numpy as np

from ..schema import InputError, positive, show
from ..thermo import entropy_from_energy, specific_energy
from .base import Effect


def neutral_mu() -> float:
    """Mean molecular weight [m_H] of neutral atomic gas of the solar set."""
    from ..ism.abundances import composition_constants
    k = composition_constants("solar")
    return (k["mass_HHe"] + k["mass_metals"]) / (1 + k["y_He"] + k["metals"])


class Isothermal(Effect):
    name = "isothermal"
    schema = {
        "temperature": positive("quantity:temperature", 1e4, "temperature the gas is held "
                                "at [K] (seed ch. 4: 1e4 K)"),
        "mu": positive("float", None, "mean molecular weight [m_H] (default neutral atomic "
                       "gas of the solar set, 1.25)", optional=True),
    }

    @classmethod
    def check_scene(cls, params, resolved, where):
        if resolved["units"]["system"] == "none":
            raise InputError(f"{where('temperature')} = {show(params['temperature'])}: the "
                             "isothermal effect needs physical units; set [units] system = "
                             "'code'")

    def setup(self, sim):
        from ..units import temperature_to_specific_energy
        mu = self.params["mu"] or neutral_mu()
        self.u = sim.units.from_cgs(temperature_to_specific_energy(
            self.params["temperature"], mu, sim.gamma), "specific_energy")
        self.added = getattr(self, "added", 0.0)

    def sources(self, sim, dt):
        p, g = sim.particles, sim.active_gas
        rho = sim.dens.rho[g]
        u_old = specific_energy(p.entropy[g], rho, sim.gamma)
        self.added += float((p.mass[g] * (self.u - u_old)).sum())
        p.entropy[g] = entropy_from_energy(np.full(rho.shape, self.u), rho, sim.gamma)

    def energy_change(self, sim):
        return self.added

    def state(self):
        return {"added": self.added}

    def restore(self, state):
        self.added = float(state["added"])
