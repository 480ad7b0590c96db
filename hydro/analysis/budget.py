"""Energy and momentum budget of a run from its snapshots (hydro.analysis.galaxy.Galaxy).

Per snapshot, in erg (momenta in Msun km/s, angular momentum in Msun kpc km/s):

    E_kin   = sum_all 1/2 m |v|^2               (the snapshot's frame)
    E_th    = sum_gas m u
    W_self  = 1/2 sum_all m phi                 (the Potential field of self-gravity)
    W_halo  = sum_all m Phi_halo(|x - x_halo|)  (the static halo rebuilt from the run's state)
    radiated, injected, sf_removed: the cooling, feedback and star-formation effects'
            running totals (/State Effects): energy radiated (+) by cooling, injected by
            feedback, and the thermal energy of the gas turned into stars
    E_pp    = the energy held by live pressure particles (PP feedback: PartType5 PPEnergy)
    E       = E_kin + E_th + W_self + W_halo + E_pp
    drift   = (E - E_0) - (injected - radiated - sf_removed) + (the same at the first
              snapshot): zero for exact conservation (the runs' own bookkeeping,
              Simulation.energy)

p = sum m v, L_z = sum m (x v_y - y v_x) about the centre.
"""
from __future__ import annotations

import numpy as np

from ..units import KM, KPC, MSUN
from .galaxy import Galaxy, halo_effect

_ERG = MSUN * KM ** 2          # erg per Msun (km/s)^2


def snapshot_budget(gal: Galaxy) -> dict:
    """The module docstring's quantities of one snapshot (W_self, W_halo: NaN / 0 where the
    run has no self-gravity / halo)."""
    comps = [c for c in (gal.gas, gal.stars, gal.dark) if c is not None]
    m = np.concatenate([c.mass for c in comps])
    v = np.vstack([c.vel for c in comps]) + gal.vcentre
    x = np.vstack([c.pos for c in comps])
    out = {"time": gal.time, "E_kin": 0.5 * float((m * (v * v).sum(axis=1)).sum()) * _ERG}
    out["E_th"] = float((gal.gas.mass * gal.gas.extra["u"]).sum()) * _ERG if gal.gas else 0.0
    phis = [c.extra.get("phi") for c in comps]
    out["W_self"] = (0.5 * float(sum((c.mass * p).sum() for c, p in zip(comps, phis))) * _ERG
                     if all(p is not None for p in phis) and "gravity" in gal.effects
                     else float("nan"))
    halo = halo_effect(gal)
    if halo is not None:
        r = np.sqrt((x * x).sum(axis=1)) * KPC / gal.units.length          # code lengths
        out["W_halo"] = (float((m * halo.potential.potential(r)).sum()) * MSUN
                         * gal.units.velocity ** 2)
    else:
        out["W_halo"] = 0.0
    eff = gal.state.get("Effects", {}) or {}
    E_unit = gal.units.energy
    out["radiated"] = float(eff.get("cooling", {}).get("radiated", 0.0)) * E_unit
    out["injected"] = float(eff.get("feedback", {}).get("injected", 0.0)) * E_unit
    out["sf_removed"] = float(eff.get("star_formation", {}).get("removed", 0.0)) * E_unit
    out["E_pp"] = gal.pp_energy
    out["E"] = (out["E_kin"] + out["E_th"] + np.nan_to_num(out["W_self"]) + out["W_halo"]
                + out["E_pp"])
    p = (m[:, None] * v).sum(axis=0)
    out["p"] = p.tolist()
    out["p_abs"] = float(np.sqrt((p * p).sum()))
    out["p_scale"] = float((m * np.sqrt((v * v).sum(axis=1))).sum())
    out["L_z"] = float((m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])).sum())
    return out


def budget_series(rows: list[dict]) -> dict:
    """{quantity: array over the snapshots} of :func:`snapshot_budget` rows, with the drift
    (module docstring), the relative drift |drift| / max(|E_kin|, |E_th|, |W_self|, |W_halo|,
    E_pp, injected, radiated) and p_rel = |p| / sum m |v| added."""
    keys = [k for k in rows[0] if k != "p"]
    s = {k: np.array([r[k] for r in rows], float) for k in keys}
    change = s["injected"] - s["radiated"] - s["sf_removed"]
    s["drift"] = (s["E"] - s["E"][0]) - (change - change[0])
    scale = np.nanmax(np.abs(np.vstack([s["E_kin"], s["E_th"], np.nan_to_num(s["W_self"]),
                                        s["W_halo"], s["E_pp"], s["injected"],
                                        s["radiated"]])), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        s["drift_rel"] = np.abs(s["drift"]) / scale
        s["p_rel"] = s["p_abs"] / s["p_scale"]
    return s
