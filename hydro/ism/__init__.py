"""Thermal physics of the neutral ISM (seed ch. 2.3-2.4, Pelupessy 2005), in cgs.

One module for both the equilibrium curves and the dynamics:

- ``abundances``  abundance sets (solar, 2.5-solar, 0.2-solar, 0.1-solar, FeSi-depl, C-depl)
- ``tables``      Fi's per-element cooling tables (data/) and their interpolation
- ``rates``       atomic rates: Voronov collisional ionization, Verner-Ferland recombination,
                  He+ dielectronic recombination, secondary CR ionizations
- ``ionization``  H/He ionization equilibrium x_e(T, zeta/n_H) and its lookup table
- ``cooling``     Lambda*(T): per-element tables (eq. 2.14), Dalgarno-McCray-type fit, KI02
- ``heating``     photoelectric (eqs. 2.15-2.16) and cosmic-ray (eq. 2.17) heating
- ``model``       ``ThermalModel``: models A-D, "dalgarno-mccray", "koyama-inutsuka"
- ``integrate``   unconditionally stable implicit energy update, equilibrium temperatures
- ``equilibrium`` thermal-equilibrium curves and the unstable pressure range
- ``cli``         the ``hydro equilibrium`` subcommand

Typical use::

    from hydro.ism import ThermalModel, implicit_step
    m = ThermalModel("D", G0=1.7)
    r = m.rates(n_H, T)             # r.x_e, r.Gamma, r.Lambda, r.net, r.t_cool
    T1 = implicit_step(m, n_H, dt, T=T)
"""
from .abundances import ABUNDANCE_SETS, ELEMENTS, abundances
from .equilibrium import EquilibriumCurve, equilibrium_curve
from .integrate import (cooling_timestep, equilibrium_roots, equilibrium_temperature,
                        implicit_step, temperature_from_energy)
from .model import MODELS, Rates, ThermalModel
from .tables import T_MAX, T_MIN

__all__ = ["ThermalModel", "Rates", "MODELS", "ABUNDANCE_SETS", "ELEMENTS", "abundances",
           "implicit_step", "temperature_from_energy", "equilibrium_temperature",
           "equilibrium_roots", "cooling_timestep", "equilibrium_curve", "EquilibriumCurve",
           "T_MIN", "T_MAX"]
