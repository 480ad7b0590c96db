"""The sub-grid molecular hydrogen of seed ch. 6 as an effect: hydro.ism.h2.step for the gas
whose step ends, with the inputs the seed holds constant over the step [L1961]:

- n_H from the SPH density (the cooling model's hydrogen mass fraction), T and x_e from the
  cooling effect's Temperature and ElectronFraction (so the cooling effect must be on; it
  updates them first when it is listed first), G0 from the uv_field effect's G0 field (else
  the cooling model's constant G0);
- sigma_vel, the 3-D macroscopic dispersion of eq. 6.13: the SPH estimate of eq. 6.31,

      sigma_j^2 = sum_i (m_i/rho_j) |v_i - <v>_j|^2 W(r_ij, h_j),
      <v>_j = sum_i (m_i/rho_j) v_i W(r_ij, h_j)   (i = j included),

  from the substep's pairs (``dispersion = "sph"``), or a fixed value (``"fixed"``).

f_m is the gas field ``H2Fraction`` (in snapshots, carried between steps and restarts);
``diagnostics`` gives the global mass-weighted f_H2. Units: code units (kpc, Msun, km/s)
are converted to cgs at this boundary. The seed's Kolmogorov rescaling (eq. 6.32, "very
little influence" [L1959]) is not applied.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sph.kernel import kernel

from ..schema import InputError, Key, choice, non_negative, positive, show
from .base import Effect


def sph_dispersion(n, act, pairs_i, pairs_j, dx, h, mass, rho, vel):
    """sigma_j of eq. 6.31 [velocity units] for the particles ``act`` (indices into the n
    gas particles), from the unordered pairs (pairs_i, pairs_j, separations dx): every pair
    within 2 h_j of an active j must be present (the SPH estimator's pairs are). The kernel
    is sph.kernel's M4 in ``dx.shape[1]`` dimensions; the self term W(0, h_j) is included.
    Only the pairs with an active side contribute, so a substep with few active particles
    costs one pass over the pair list, not a sum over all gas (measured in a dwarf-h2 run:
    60 ms per substep before, 13 % of the run's wall time)."""
    act = np.asarray(act, dtype=np.int64)
    is_act = np.zeros(n, dtype=np.bool_)
    is_act[act] = True
    return _dispersion(act, is_act, np.asarray(pairs_i, np.int64), np.asarray(pairs_j, np.int64),
                       np.ascontiguousarray(dx, dtype=np.float64), np.asarray(h, np.float64),
                       np.asarray(mass, np.float64), np.asarray(rho, np.float64),
                       np.ascontiguousarray(vel, dtype=np.float64))


@njit(cache=True)
def _dispersion(act, is_act, pi, pj, dx, h, mass, rho, vel):
    n, D = vel.shape
    s0 = np.zeros(n)
    s1 = np.zeros((n, D))
    s2 = np.zeros(n)
    w_self = np.empty(act.size)
    for k in range(act.size):                         # the self term
        j = act[k]
        w_self[k] = mass[j] * kernel(0.0, h[j], D) / rho[j]
        s0[j] += w_self[k]
        for c in range(D):
            s1[j, c] += w_self[k] * vel[j, c]
    # each pair's weights at its two ends, W(r, h_a) and W(r, h_b); 0 at an inactive end
    wa = np.zeros(pi.size)
    wb = np.zeros(pi.size)
    for p in range(pi.size):
        a, b = pi[p], pj[p]
        if not (is_act[a] or is_act[b]):
            continue
        r2 = 0.0
        for c in range(D):
            r2 += dx[p, c] * dx[p, c]
        r = np.sqrt(r2)
        if is_act[a]:
            wa[p] = mass[b] * kernel(r, h[a], D) / rho[a]
            s0[a] += wa[p]
            for c in range(D):
                s1[a, c] += wa[p] * vel[b, c]
        if is_act[b]:
            wb[p] = mass[a] * kernel(r, h[b], D) / rho[b]
            s0[b] += wb[p]
            for c in range(D):
                s1[b, c] += wb[p] * vel[a, c]
    for j in act:
        for c in range(D):
            s1[j, c] /= s0[j]                          # the mean <v>_j
    # second pass about the mean (no cancellation for a nearly uniform flow)
    for k in range(act.size):
        j = act[k]
        for c in range(D):
            s2[j] += w_self[k] * (vel[j, c] - s1[j, c]) ** 2
    for p in range(pi.size):
        a, b = pi[p], pj[p]
        if wa[p] != 0.0:
            for c in range(D):
                s2[a] += wa[p] * (vel[b, c] - s1[a, c]) ** 2
        if wb[p] != 0.0:
            for c in range(D):
                s2[b] += wb[p] * (vel[a, c] - s1[b, c]) ** 2
    out = np.empty(act.size)
    for k in range(act.size):
        out[k] = np.sqrt(s2[act[k]] / s0[act[k]])
    return out


class H2(Effect):
    name = "h2"
    schema = {
        "cloud": choice(("uniform", "logotropic"), "uniform",
                        "cloud density profile: uniform (eq. 6.8) or logotropic (eq. 6.9)"),
        "mu": positive("float", 3.5, "H2 formation-rate factor of eq. 6.1 (3.5 canonical, up "
                       "to ~18)"),
        "xi_fuv": positive("float", 3.0, "FUV to visual dust cross-section ratio (2-4)"),
        "n_o": positive("float", 1500.0, "density-size normalisation of eq. 6.10 [cm^-3]"),
        "p_trans": positive("float", 1000.0, "pressure below which eq. 6.30 holds [K cm^-3]"),
        "phi": choice(("seed", "fi"), "seed", "self-shielding coefficient of eq. 6.5: the "
                      "seed's 6.6e-6 or Fi's 3.39e-6"),
        "Z": positive("float", None, "metallicity [Zsun] (default: the cooling effect's Z)",
                      optional=True),
        "dispersion": choice(("sph", "fixed"), "sph", "sigma_vel: the SPH estimate of eq. "
                             "6.31 or sigma_fixed"),
        "sigma_fixed": non_negative("float", 0.0, "fixed sigma_vel [km/s] (dispersion = "
                                    "fixed)"),
        "f_initial": Key("float", 0.0, "H2 fraction at the start", lo=0.0, hi=1.0),
    }

    @classmethod
    def check_scene(cls, params, resolved, where):
        cool = resolved["effects"].get("cooling")
        if cool is None or cool.get("model", "none") == "none":
            raise InputError(f"{where('cloud')} = {show(params['cloud'])}: the h2 effect "
                             "needs the gas temperature and ionisation of the cooling effect; "
                             "add [effects.cooling] with a model (e.g. model = 'D')")
        if params["dispersion"] == "sph" and resolved["hydro"]["estimator"] != "sph":
            raise InputError(f"{where('dispersion')} = 'sph': eq. 6.31 needs SPH smoothing "
                             "lengths; use dispersion = 'fixed' with sigma_fixed for "
                             f"hydro.estimator = {show(resolved['hydro']['estimator'])}")

    def setup(self, sim):
        from ..ism import h2
        cool = next((e for e in sim.effects if e.name == "cooling"), None)
        if cool is None or getattr(cool, "model", None) is None:
            raise ValueError("the h2 effect needs the cooling effect with a model")
        self.cooling = cool
        p = self.params
        self.h2p = h2.H2Params(mu=p["mu"], xi_fuv=p["xi_fuv"], cloud=p["cloud"], n_o=p["n_o"],
                               p_trans=p["p_trans"],
                               phi_coeff=h2.PHI_SEED if p["phi"] == "seed" else h2.PHI_FI)
        self.Z = p["Z"] if p["Z"] is not None else float(cool.model.Z)
        sim.particles.add_field("H2Fraction", max(p["f_initial"], self.h2p.floor))

    def inputs(self, sim, g):
        """(n_H [cm^-3], T [K], G0 [Habing], sigma_vel [km/s], x_e) of the gas ``g``."""
        u = sim.units
        f = sim.particles.fields
        rho = sim.dens.rho
        n_H = self.cooling.model.hydrogen_density(u.to_cgs(rho[g], "density"))
        G0 = f["G0"][g] if "G0" in f else np.full(n_H.shape, float(self.cooling.model.G0))
        if self.params["dispersion"] == "fixed":
            sig = np.full(n_H.shape, self.params["sigma_fixed"])
        else:
            ng = sim.n_gas
            pr = sim.dens.pairs
            p = sim.particles
            v = sim.velocities_now()[:ng]
            sig = sph_dispersion(ng, g, pr.i, pr.j, pr.dx, sim.dens.h, p.mass[:ng], rho, v)
            sig = sig * u.velocity / 1e5                  # code velocity -> km/s
        return n_H, f["Temperature"][g], G0, sig, f["ElectronFraction"][g]

    def sources(self, sim, dt):
        from ..ism import h2
        g = sim.active_gas
        g = np.arange(g.start or 0, g.stop) if isinstance(g, slice) else g
        if g.size == 0:
            return
        n_H, T, G0, sig, x_e = self.inputs(sim, g)
        dt_s = sim.units.to_cgs(np.broadcast_to(dt, g.shape), "time")
        fm = sim.particles.fields["H2Fraction"]
        fm[g] = h2.step(fm[g], dt_s, n_H, T, G0, self.Z, sig, x_e, params=self.h2p)

    def diagnostics(self, sim):
        ng = sim.n_gas
        if ng == 0:
            return {}
        m = sim.particles.mass[:ng]
        return {"f_H2": float((m * sim.particles.fields["H2Fraction"][:ng]).sum() / m.sum())}
