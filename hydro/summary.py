"""Headline numbers of a run, chosen by what its scene contains: hydro sweep's result
columns (and the galaxy issue's ``hydro analyse``).

- A Sedov blast (ic.kind = "sedov", or a scene named sedov*, such as sedov-feedback, whose
  blast is its star's feedback energy, centred on the star): ``R_K`` [length], the
  kinetic-energy shock radius <r>_K / 0.933 of the gas (hydro.analytic.sedov.kinetic_radius:
  positions and velocities only, no density estimate), and ``R_K_rel_error`` = R_K / R_s - 1
  against the self-similar R_s = xi_0 (E t^2 / rho_0)^(1/5) at the run's time.
- A run with the star_formation effect and physical units: ``SFR_mean`` and ``SFR_peak``
  [Msun/yr], the stellar mass formed over the run's time and the highest rate of the 10 Myr
  bins of its event log (hydro.analysis.sfr; no log: no stars, 0).

Not repeated here, because they are in a point's result already: the effects' diagnostics of
the final state (cooling: ``cold`` and ``warm`` gas mass fractions below 300 K and above
5000 K and ``T_median`` [K]; star formation: ``stars`` formed and their mass ``M_star`` [mass
unit]) and the energy error (hydro.sweep's ``energy_rel_error``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import scene as S
from .analysis.sfr import run_sfr_history
from .analytic import sedov
from .units import MYR

SFR_BIN_MYR = 10.0


def is_sedov(resolved: dict) -> bool:
    return (resolved["ic"].get("kind") == "sedov" or
            str(resolved["scene"].get("name", "")).startswith("sedov"))


def time_myr(t, units) -> float:
    """A code time [code units] in Myr (NaN without physical units)."""
    return float(units.to_cgs(t, "time") / MYR) if units.name != "none" else float("nan")


def summary(sim, resolved: dict, run_dir) -> dict[str, float]:
    """The headline numbers (module docstring) of ``sim``, the final state of the scene
    ``resolved`` run in the folder ``run_dir``."""
    out = {}
    q = S.quantities(resolved)
    if is_sedov(resolved) and sim.n_gas:
        ng = sim.n_gas
        p = sim.particles
        box = np.broadcast_to(np.asarray(q["domain"]["box"], dtype=np.float64), (3,))
        # the blast of the sedov IC is at the box centre; a feedback blast at its star
        centre = p.pos[ng] if p.n > ng else 0.5 * box
        energy = (q["ic"]["energy"] if q["ic"]["kind"] == "sedov" else
                  q["effects"]["feedback"]["energy"])
        rk = sedov.kinetic_radius(p.pos[:ng], p.vel[:ng], p.mass[:ng], centre, sim.box,
                                  sim.gamma)
        rs = float(sedov.shock_radius(sim.t, energy, q["ic"]["density"], sim.gamma))
        out.update(R_K=rk, R_K_rel_error=rk / rs - 1.0)
    if "star_formation" in resolved.get("effects", {}):
        hist = run_sfr_history(Path(run_dir), time_myr(sim.t, sim.units), sim.units,
                               SFR_BIN_MYR)
        if hist is not None and hist[1].size:
            edges, sfr = hist
            out.update(SFR_mean=float((sfr * np.diff(edges)).sum() / edges[-1]),
                       SFR_peak=float(sfr.max()))
    return out
