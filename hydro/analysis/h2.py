"""Molecular hydrogen diagnostics of seed ch. 6 (Figs 6.3-6.6, 6.10) from the gas's f_H2
(the h2 effect's H2Fraction: the mass fraction of the hydrogen in H2).

With X_H the hydrogen mass fraction, a gas particle of mass m holds m X_H f_H2 of H2 and
m X_H (1 - x_e)(1 - f_H2) of HI (hydro.analysis.galaxy). The fractions below are ratios of
sums, so they are mass-weighted:

    global     f_H2 = sum m_H2 / sum m_H,  m_H = m X_H
    f_H2(R)    the same in cylindrical annuli (Fig. 6.4), f_H2(|z|) in height bins (Fig. 6.5)
    f_H2(N_H)  per map pixel Sigma_H2 / Sigma_H against the face-on hydrogen column N_H
               (Fig. 6.10): the median and the 10-90 % range in log N_H bins
    by phase   f_H2 of the gas in each temperature band of hydro.analysis.phases, and the
               share of all H2 each band holds

Units: kpc, Msun, cm^-2.
"""
from __future__ import annotations

import numpy as np


def global_fraction(m_H, m_H2) -> float:
    """sum m_H2 / sum m_H (0 without hydrogen)."""
    tot = float(np.sum(m_H))
    return float(np.sum(m_H2)) / tot if tot > 0 else 0.0


def binned_fraction(x, m_H, m_H2, edges):
    """(f_H2, M_H) per bin of x (NaN where a bin holds no hydrogen)."""
    k = np.digitize(x, edges) - 1
    ok = (k >= 0) & (k < len(edges) - 1)
    M = np.bincount(k[ok], m_H[ok], len(edges) - 1)
    M2 = np.bincount(k[ok], m_H2[ok], len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(M > 0, M2 / M, np.nan), M


def column_relation(N_H, N_H2_as_H, edges):
    """f_H2 = N_H2_as_H / N_H of the map pixels with N_H > 0, binned in log10 N_H on
    ``edges`` [log cm^-2]: (median, 10 %, 90 %, pixel count) per bin (NaN: empty)."""
    N_H, N2 = np.ravel(N_H), np.ravel(N_H2_as_H)
    ok = N_H > 0
    lN, f = np.log10(N_H[ok]), N2[ok] / N_H[ok]
    k = np.digitize(lN, edges) - 1
    nb = len(edges) - 1
    med, lo, hi = (np.full(nb, np.nan) for _ in range(3))
    cnt = np.zeros(nb, dtype=int)
    for b in range(nb):                       # a loop over bins, not particles
        s = f[k == b]
        cnt[b] = s.size
        if s.size:
            lo[b], med[b], hi[b] = np.percentile(s, [10, 50, 90])
    return med, lo, hi, cnt


def column_threshold(edges, median, level=0.01) -> float | None:
    """The lowest log N_H bin centre from which the median f_H2 stays >= ``level`` (the
    seed's "clear column threshold" at low Z, Fig. 6.10); None if it never does."""
    c = 0.5 * (np.asarray(edges[1:]) + np.asarray(edges[:-1]))
    above = np.asarray(median) >= level
    good = np.isfinite(median)
    for i in range(len(c)):
        rest = good[i:]
        if rest.any() and above[i:][rest].all() and above[i]:
            return float(c[i])
    return None


def by_phase(T, m_H, m_H2) -> dict:
    """{phase: {"f_H2": M_H2/M_H of the band (None if empty), "share": its part of all H2}}
    over the temperature bands of hydro.analysis.phases.PHASES."""
    from .phases import PHASES
    T = np.asarray(T, float)
    tot2 = float(np.sum(m_H2))
    out = {}
    for name, lo, hi in PHASES:
        s = (T >= lo) & (T < hi)
        M, M2 = float(m_H[s].sum()), float(m_H2[s].sum())
        out[name] = {"f_H2": M2 / M if M > 0 else None,
                     "share": M2 / tot2 if tot2 > 0 else 0.0}
    return out
