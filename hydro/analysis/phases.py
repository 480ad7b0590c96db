"""Gas phases: mass fractions by temperature and the T-rho phase diagram (seed Figs 2.12,
2.14: a 2-D distribution with linear marginal histograms scaled to their maximum bin [L620]).

Units: T [K], n_H [cm^-3] (hydrogen nuclei), masses [Msun].
"""
from __future__ import annotations

import numpy as np

#: (name, T_lo, T_hi) [K]: the bands of galaxy-model.md 7 ([S]); each [T_lo, T_hi)
PHASES = (("cold", 0.0, 300.0), ("cool", 300.0, 5000.0), ("warm", 5000.0, 2e4),
          ("hot", 2e4, np.inf))


def phase_fractions(T, mass) -> dict[str, float]:
    """{phase: mass fraction} of gas of temperatures T [K] and masses [Msun] in the bands of
    PHASES (T < 300 K, 300-5000 K, 5000-2e4 K, >= 2e4 K); they sum to 1."""
    T, m = np.asarray(T, float), np.asarray(mass, float)
    total = m.sum()
    return {name: float(m[(T >= lo) & (T < hi)].sum() / total) if total > 0 else 0.0
            for name, lo, hi in PHASES}


def phase_diagram(n_H, T, mass, bins=(100, 100), n_range=(-4.0, 4.0), T_range=(0.5, 7.5)):
    """(H, log10 n_H edges, log10 T edges, marginal in n_H, marginal in T): H[i, j] the gas
    mass [Msun] in log n_H bin i and log T bin j; the marginals are the mass histograms
    scaled to their maximum bin (the seed's linear marginals). Gas outside the ranges is
    counted at the nearest edge bin."""
    ln = np.clip(np.log10(np.maximum(n_H, 1e-300)), n_range[0], n_range[1] - 1e-9)
    lT = np.clip(np.log10(np.maximum(T, 1e-300)), T_range[0], T_range[1] - 1e-9)
    H, en, eT = np.histogram2d(ln, lT, bins=bins, range=(n_range, T_range), weights=mass)
    hn, hT = H.sum(axis=1), H.sum(axis=0)
    return (H, en, eT, hn / hn.max() if hn.max() > 0 else hn,
            hT / hT.max() if hT.max() > 0 else hT)
