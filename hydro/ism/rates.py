"""Atomic rate coefficients for the H/He ionization balance (seed ch. 2.3.1, eqs. 2.10-2.11).

All rates in cgs: rate coefficients in cm^3 s^-1, temperatures in K, energies in eV where
stated. Scalar ``@njit`` kernels (used by the ionization solver) plus array wrappers.

Collisional ionization: Voronov (1997, ADNDT 65, 1), eq. 1,

    k(T) = A (1 + P sqrt(U)) / (X + U) U^K exp(-U),   U = dE / kT,

set to 0 for U > 80 as in Fi. Radiative recombination: Verner & Ferland (1996, ApJS 103,
467),

    alpha(T) = a / [ sqrt(T/T0) (1 + sqrt(T/T0))^(1-b) (1 + sqrt(T/T1))^(1+b) ].

Choice of coefficient sets (documented, after the seed's code Fi): for H+ -> H the set Fi
labels "case b" (a = 7.782e-11, b = 0.7070, T0 = 2.781, T1 = 1.656e5; 2.68e-13 at 1e4 K,
close to the case-B value: in the neutral ISM Lyman-continuum photons from recombinations
to the ground state are re-absorbed on the spot); for He+ -> He Fi's set (9.356e-10, 0.7892,
4.266e-2, 4.677e6); for He++ -> He+ (1.891e-10, 0.7524, 9.370, 2.774e6). Fi itself has no
dielectronic term; following the project brief the He+ -> He rate adds dielectronic
recombination, Aldrovandi & Pequignot (1973) in the form of Cen (1992),

    alpha_d = 1.9e-3 T^-1.5 exp(-4.7e5/T) (1 + 0.3 exp(-9.4e4/T)),

which only matters above ~5e4 K. (A later revision, 1.23e-3 / 4.72e5, is not used.)

Secondary ionizations per primary cosmic-ray ionization (seed eq. 2.11), in the form of
Fi (ism-data.md 3b) for a secondary electron of energy E [eV] (seed: E = 35 eV):

    phi_H  = (E/13.6 - 1) 0.39  (1 - x^0.41)^1.76 (E/1000)^(2.3 x)
    phi_He = (E/24.6 - 1) 0.055 (1 - x^0.46)^1.67 (E/1000)^(2.3 x),  0 for x >= 1,

with x = x_e the electron fraction.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..units import EV, K_B

K_PER_EV = EV / K_B           # 11604.5 K per eV
E_SECONDARY = 35.0            # eV, typical secondary-electron energy (seed ch. 2.3.1)

#: Voronov (1997) Table 1 rows: dE [eV], P, A [cm^3 s^-1], X, K
VORONOV = np.array([
    [13.6, 0.0, 2.91e-8, 0.232, 0.39],   # H   -> H+
    [24.6, 0.0, 1.75e-8, 0.180, 0.35],   # He  -> He+
    [54.4, 1.0, 2.05e-9, 0.265, 0.25],   # He+ -> He++
])
#: Verner & Ferland (1996) rows: a [cm^3 s^-1], b, T0 [K], T1 [K]
VERNER_FERLAND = np.array([
    [7.782e-11, 0.7070, 2.781, 1.656e5],     # H+   -> H   ("case b" per Fi)
    [9.356e-10, 0.7892, 4.266e-2, 4.677e6],  # He+  -> He  (Fi)
    [1.891e-10, 0.7524, 9.370, 2.774e6],     # He++ -> He+
])
IONIZING = {"H": 0, "He": 1, "He+": 2}        # species being ionized
RECOMBINING = {"H+": 0, "He+": 1, "He++": 2}  # species recombining


@njit(cache=True)
def voronov(T, i):
    """Collisional ionization rate of species row ``i`` of VORONOV [cm^3 s^-1]."""
    dE, P, A, X, K = VORONOV[i, 0], VORONOV[i, 1], VORONOV[i, 2], VORONOV[i, 3], VORONOV[i, 4]
    U = dE * K_PER_EV / T
    if U > 80.0:
        return 0.0
    return A * (1.0 + P * np.sqrt(U)) / (X + U) * U ** K * np.exp(-U)


@njit(cache=True)
def verner_ferland(T, i):
    """Radiative recombination rate of row ``i`` of VERNER_FERLAND [cm^3 s^-1]."""
    a, b, T0, T1 = (VERNER_FERLAND[i, 0], VERNER_FERLAND[i, 1],
                    VERNER_FERLAND[i, 2], VERNER_FERLAND[i, 3])
    s0 = np.sqrt(T / T0)
    return a / (s0 * (1.0 + s0) ** (1.0 - b) * (1.0 + np.sqrt(T / T1)) ** (1.0 + b))


@njit(cache=True)
def dielectronic_hep(T):
    """He+ -> He dielectronic recombination (Aldrovandi & Pequignot 1973) [cm^3 s^-1]."""
    return 1.9e-3 * T ** -1.5 * np.exp(-4.7e5 / T) * (1.0 + 0.3 * np.exp(-9.4e4 / T))


@njit(cache=True)
def recombination(T, i):
    """Total recombination rate of row ``i`` (radiative + dielectronic for He+)."""
    r = verner_ferland(T, i)
    if i == 1:
        r += dielectronic_hep(T)
    return r


@njit(cache=True)
def phi_h(x, E):
    """Secondary H ionizations per primary (Fi form of the seed's eq. 2.11)."""
    if x >= 1.0:
        return 0.0
    return (E / 13.6 - 1.0) * 0.39 * (1.0 - x ** 0.41) ** 1.76 * (E / 1000.0) ** (2.3 * x)


@njit(cache=True)
def phi_he(x, E):
    """Secondary He ionizations per primary (Fi form of the seed's eq. 2.11)."""
    if x >= 1.0:
        return 0.0
    return (E / 24.6 - 1.0) * 0.055 * (1.0 - x ** 0.46) ** 1.67 * (E / 1000.0) ** (2.3 * x)


@njit(cache=True)
def _map_species(T, i, what):
    out = np.empty(T.size)
    for j in range(T.size):
        if what == 0:
            out[j] = voronov(T[j], i)
        elif what == 1:
            out[j] = recombination(T[j], i)
        else:
            out[j] = verner_ferland(T[j], i)
    return out


@njit(cache=True)
def _map_phi(x, E):
    fh = np.empty(x.size)
    fhe = np.empty(x.size)
    for j in range(x.size):
        fh[j] = phi_h(x[j], E)
        fhe[j] = phi_he(x[j], E)
    return fh, fhe


def _positive(T, name="T"):
    T = np.asarray(T, dtype=float)
    if not np.all(np.isfinite(T)) or np.any(T <= 0):
        raise ValueError(f"{name} must be finite and > 0 K")
    return T


def collisional_ionization_rate(T, species: str = "H") -> np.ndarray:
    """Voronov (1997) collisional ionization rate of ``species`` (H, He, He+) [cm^3 s^-1]."""
    if species not in IONIZING:
        raise ValueError(f"unknown species {species!r}; valid names: {list(IONIZING)}")
    T = _positive(T)
    return _map_species(np.ascontiguousarray(T.ravel()), IONIZING[species], 0).reshape(T.shape)


def recombination_rate(T, species: str = "H+", dielectronic: bool = True) -> np.ndarray:
    """Recombination rate of ``species`` (H+, He+, He++) [cm^3 s^-1].

    Verner & Ferland (1996) radiative fits (sets documented in the module docstring), plus
    for He+ the dielectronic term unless ``dielectronic=False``.
    """
    if species not in RECOMBINING:
        raise ValueError(f"unknown species {species!r}; valid names: {list(RECOMBINING)}")
    T = _positive(T)
    what = 1 if dielectronic else 2
    return _map_species(np.ascontiguousarray(T.ravel()), RECOMBINING[species],
                        what).reshape(T.shape)


def secondary_ionizations(x_e, E: float = E_SECONDARY) -> tuple[np.ndarray, np.ndarray]:
    """(phi_H, phi_He): secondary ionizations per primary for electron fraction x_e."""
    x = np.asarray(x_e, dtype=float)
    if np.any(~np.isfinite(x)) or np.any(x < 0):
        raise ValueError("x_e must be finite and >= 0")
    fh, fhe = _map_phi(np.ascontiguousarray(x.ravel()), float(E))
    return fh.reshape(x.shape), fhe.reshape(x.shape)


__all__ = ["VORONOV", "VERNER_FERLAND", "E_SECONDARY", "collisional_ionization_rate",
           "recombination_rate", "secondary_ionizations"]
