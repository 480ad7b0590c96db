"""Heating of the neutral ISM: photoelectric and cosmic-ray heating (seed ch. 2.3.3).

Photoelectric heating by small grains and PAHs, seed eq. 2.15 (Bakes & Tielens 1994 as
fitted by Wolfire et al. 1995):

    Gamma_pe = 1e-24 eps n_H (Z/Zsun) G0   [erg cm^-3 s^-1],  G0 in Habing units
                                           (1.6e-3 erg cm^-2 s^-1)

with either a constant efficiency eps = 0.05 (Gerritsen & Icke 1997; models A, C) or the
grain-charging efficiency of seed eq. 2.16,

    eps = 4.9e-2 / (1 + (xi/1925)^0.73) + 3.7e-2 (T/1e4)^0.7 / (1 + xi/5000),
    xi  = G0 T^0.5 / n_e   [K^0.5 cm^3],

(models B, D). Check values (ism-data.md 8): eps(G0=1.7, T=100 K, n_e=0.01) = 0.0267,
eps(1.7, 8000 K, 0.02) = 0.0257.

High-temperature cutoff (a choice; the seed's eq. 2.16 does not have it): the seed's code
Fi multiplies eps by exp(-(T/2e4)^2). Without it photoelectric heating would go on in
1e5-1e7 K gas, where grains are sputtered and strongly charged, and at n_H < ~1e-2 cm^-3
no equilibrium would exist below the table ceiling for the constant-eps models. We apply
the cutoff to both efficiencies by default (``ThermalModel(pe_cutoff=True)``); it lowers
the heating by 22 % at 1e4 K and by 15 % at 8000 K and leaves the cold branch unchanged.
``pe_cutoff=False`` gives eq. 2.16 literally.

Cosmic-ray heating, seed eq. 2.17: Gamma_CR = n_H zeta_CR E_h(E, x_e) with E_h the heat
deposited per primary ionization, in the form of Fi (ism-data.md 3c; x clamped to
[5e-5, 1], E = 35 eV):

    f1 = 0.9971 (1 - (1 - x^0.2663)^1.3163),  f2 = 2E - 13.6,
    f3 = -0.265 (-2.37 + lg x)(4.69 + lg x)(15.62 + 7.21 lg x + lg^2 x),
    E_h = E [ f1 + 1 / (f2/f3 + 1/(1 - f1)) ]   [eV].
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..units import EV
from .rates import E_SECONDARY

PE_PREFACTOR = 1e-24     # erg s^-1 per H per Habing G0 per unit eps (seed eq. 2.15)
EPS_CONSTANT = 0.05      # Gerritsen & Icke (1997) constant efficiency
PE_CUTOFF_T = 2e4        # K, Fi's high-T cutoff exp(-(T/T_c)^2)
EV_ERG = EV


@njit(cache=True)
def eps_full(G0, T, n_e):
    """Photoelectric efficiency of seed eq. 2.16 (no cutoff)."""
    if G0 <= 0.0:
        xi = 0.0
    else:
        xi = G0 * np.sqrt(T) / max(n_e, 1e-300)
    return 4.9e-2 / (1.0 + (xi / 1925.0) ** 0.73) + 3.7e-2 * (T / 1e4) ** 0.7 / (1.0 + xi / 5000.0)


@njit(cache=True)
def pe_cutoff_factor(T):
    """Fi's high-temperature cutoff exp(-(T/2e4)^2) of the photoelectric efficiency."""
    return np.exp(-(T / PE_CUTOFF_T) ** 2)


@njit(cache=True)
def e_heat(x, E):
    """Heat per primary cosmic-ray ionization E_h(E, x_e) [eV] (seed eq. 2.17, Fi form)."""
    x = min(max(x, 5e-5), 1.0)
    lx = np.log10(x)
    f1 = 0.9971 * (1.0 - (1.0 - x ** 0.2663) ** 1.3163)
    f2 = 2.0 * E - 13.6
    f3 = -0.265 * (-2.37 + lx) * (4.69 + lx) * (15.62 + 7.21 * lx + lx * lx)
    if f1 >= 1.0:
        return E
    return E * (f1 + 1.0 / (f2 / f3 + 1.0 / (1.0 - f1)))


@njit(cache=True)
def _map_eps(G0, T, ne, cutoff):
    out = np.empty(T.size)
    for i in range(T.size):
        out[i] = eps_full(G0[i], T[i], ne[i])
        if cutoff:
            out[i] *= pe_cutoff_factor(T[i])
    return out


@njit(cache=True)
def _map_eh(x, E):
    out = np.empty(x.size)
    for i in range(x.size):
        out[i] = e_heat(x[i], E)
    return out


def photoelectric_efficiency(G0, T, n_e, cutoff: bool = False) -> np.ndarray:
    """eps_UV of seed eq. 2.16 for G0 [Habing], T [K], n_e [cm^-3]; times Fi's cutoff if asked."""
    G0, T, n_e = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (G0, T, n_e)))
    for name, v in (("G0", G0), ("n_e", n_e)):
        if np.any(~np.isfinite(v)) or np.any(v < 0):
            raise ValueError(f"{name} must be finite and >= 0")
    if np.any(~np.isfinite(T)) or np.any(T <= 0):
        raise ValueError("T must be finite and > 0 K")
    shape = T.shape
    flat = [np.array(v, order="C").ravel() for v in (G0, T, n_e)]
    return _map_eps(*flat, bool(cutoff)).reshape(shape)


def cr_heat_per_ionization(x_e, E: float = E_SECONDARY) -> np.ndarray:
    """E_h(E, x_e): heat deposited per primary cosmic-ray ionization [eV]."""
    x = np.asarray(x_e, dtype=float)
    if np.any(~np.isfinite(x)) or np.any(x < 0):
        raise ValueError("x_e must be finite and >= 0")
    return _map_eh(np.ascontiguousarray(x.ravel()), float(E)).reshape(x.shape)


__all__ = ["PE_PREFACTOR", "EPS_CONSTANT", "PE_CUTOFF_T", "photoelectric_efficiency",
           "cr_heat_per_ionization"]
