"""The FUV field of the star particles at the gas (seed ch. 2.3.3, [L442]; galaxy-model.md 3.2)
as an effect: hydro.stars.fuv_field with each star's luminosity from its age.

    L_j = m_j f_nat(a_j) L_FUV(a_j; Z) / Msun        [erg/s]      (a_j = t - BirthTime_j)
    G0_i = G0_background + sum_j L_j K(r_ij) / (4 pi) / 1.6e-3      [Habing]

with L_FUV per Msun formed from the nearest-Z Salpeter table (hydro.stars.ssp) and the
natal-cloud ramp f_nat (25 % at birth to 100 % at 4 Myr; ``natal = false`` switches it
off). No dust extinction (the seed's choice); ``absorption_length`` is Fi's optional uniform
exp(-r / lambda). The field is computed, with the Barnes-Hut walk of the stars' tree (or the
direct sum), for the gas particles whose step has just ended (all gas for global steps), so
each particle starts its next step with the field of the stars at that time: the one-step lag
is at most the particle's own step, short against the Myr on which the stars age. It is kept
in the gas field ``G0``, which the cooling effect uses in place of its constant G0.

The stars' tree (hydro.stars.StarTree, the luminosities as masses) is kept between calls
with the rules of the gravity effect's tree: built anew where all gas is active (each global
step and each synchronisation point of block steps) and on the call after that (a resumed run
builds there too, so it continues bit for bit), where the stars changed (star formation) and
once the calls since the build have computed the field for more than ``rebuild_fraction`` of
the gas; otherwise refreshed at the stars' drifted positions and present luminosities (about
1/6 of a build; in the full dwarf a build of the 1e5 stars' tree takes 28 ms, and one at
every substep was about 40 % of this effect's time).

Stars need a BirthTime (set by star_formation; initial conditions give their old stars
ages). Units: code units (kpc, Msun, km/s) are converted to kpc, Msun and Myr.
"""
from __future__ import annotations

import numpy as np

from ..blocks import TreeSchedule
from ..particles import STAR
from ..schema import InputError, Key, choice, non_negative, positive, show
from ..units import KPC, MSUN, MYR
from .base import Effect


class UVField(Effect):
    name = "uv_field"
    schema = {
        "Z": positive("float", 0.02, "metallicity of the stellar tables (nearest of 0.0001 ... "
                      "0.1; the seed's dwarfs Z = 0.004)"),
        "softening": positive("quantity:length", 0.05, "distance beyond which a star's field "
                              "is exactly 1/r^2 [length]"),
        "theta": Key("float", 0.5, "Barnes-Hut opening angle of the stars' tree", lo=0.0,
                     lo_open=True, hi=2.0),
        "method": choice(("tree", "direct"), "tree", "tree, or the direct sum (reference)"),
        "natal": Key("bool", True, "natal-cloud ramp: 25 % of the FUV at birth, 100 % at 4 Myr"),
        "absorption_length": positive("quantity:length", None, "uniform absorption length "
                                      "(Fi's optdepth; none in the seed)", optional=True),
        "G0_background": non_negative("float", 0.0, "uniform field added to the stars' "
                                      "[Habing]"),
        "rebuild_fraction": Key("float", 0.5, "block steps: the stars' tree is rebuilt at "
                                "every synchronisation point and the call after it, when stars "
                                "form, and once the calls since its build have computed the "
                                "field for more than this fraction of the gas (with repeats); "
                                "otherwise refreshed at the stars' drifted positions and ages",
                                lo=0.0, lo_open=True, hi=1.0),
    }

    @classmethod
    def check_scene(cls, params, resolved, where):
        if resolved["units"]["system"] == "none":
            raise InputError(f"{where('Z')} = {show(params['Z'])}: the FUV field needs "
                             "physical units; set [units] system = 'code' (kpc, Msun, km/s)")

    def setup(self, sim):
        from .. import stars
        if sim.units.name == "none":
            raise ValueError("the uv_field effect needs physical units (code: kpc, Msun, km/s)")
        self.ssp = stars.ssp(self.params["Z"])
        sim.particles.add_field("BirthTime", np.nan)
        sim.particles.add_field("G0", self.params["G0_background"])
        self._tree = None              # hydro.stars.StarTree, kept between calls
        self._tree_ids = None          # the ids of the stars it holds
        self._schedule = TreeSchedule(self.params["rebuild_fraction"])
        self._compute(sim, np.arange(sim.n_gas))

    def reindex(self, sim, src):
        self._tree = None              # the particles changed: the next call builds

    def luminosities(self, sim):
        """(star indices, L_FUV [erg/s]) of the star particles at time sim.t."""
        from .. import stars
        p = sim.particles
        s = np.flatnonzero(p.kind == STAR)
        born = p.fields["BirthTime"][s]
        if not np.isfinite(born).all():
            k = s[~np.isfinite(born)]
            raise ValueError(f"star particles {p.ids[k][:8].tolist()} have no BirthTime: the "
                             "uv_field effect needs every star's age (set BirthTime in the "
                             "initial condition)")
        age = np.maximum((sim.t - born) * sim.units.time / MYR, 0.0)
        L = p.mass[s] * sim.units.mass / MSUN * self.ssp.fuv(age)
        if self.params["natal"]:
            L = L * stars.natal_fraction(age)
        return s, L

    def _compute(self, sim, g):
        from .. import stars
        p = sim.particles
        G0 = p.fields["G0"]
        if g.size == 0:
            return
        s, L = self.luminosities(sim)
        if s.size == 0:
            G0[g] = self.params["G0_background"]
            return
        to_kpc = sim.units.length / KPC
        lam = None if self.params["absorption_length"] is None else \
            self.params["absorption_length"] * to_kpc
        eps = self.params["softening"] * to_kpc
        if self.params["method"] == "direct":
            field = stars.fuv_field(p.pos[g] * to_kpc, p.pos[s] * to_kpc, L, eps,
                                    method="direct", absorption_length=lam)
        else:
            field = self._star_tree(sim, s, L, eps, g.size).field(
                p.pos[g] * to_kpc, theta=self.params["theta"], absorption_length=lam)
        G0[g] = self.params["G0_background"] + field

    def _star_tree(self, sim, s, L, eps, n_targets):
        """The stars' tree for this call (module docstring: when it is built anew)."""
        from .. import stars
        p = sim.particles
        to_kpc = sim.units.length / KPC
        ids = p.ids[s]
        same = (self._tree is not None and self._tree_ids.size == ids.size
                and np.array_equal(self._tree_ids, ids))
        if self._schedule.build(n_targets, sim.n_gas, same):
            self._tree = stars.StarTree(p.pos[s] * to_kpc, L, eps)
            self._tree_ids = ids.copy()
        else:
            self._tree.refresh(p.pos[s] * to_kpc, L)
        return self._tree

    @property
    def builds(self):
        return self._schedule.builds

    @property
    def refreshes(self):
        return self._schedule.refreshes

    def events(self, sim):
        g = sim.active_gas
        self._compute(sim, np.arange(g.start or 0, g.stop) if isinstance(g, slice) else g)

    def diagnostics(self, sim):
        ng = sim.n_gas
        if ng == 0:
            return {}
        return {"G0_median": float(np.median(sim.particles.fields["G0"][:ng]))}
