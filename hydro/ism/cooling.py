"""Radiative cooling functions Lambda*(T) = Lambda / n_H^2 [erg cm^3 s^-1] (seed ch. 2.3.2).

Three cooling models, all in the low-density limit Lambda = n_H^2 Lambda*(T) (seed eq. 2.13):

1. ``table_lambda`` — the seed's model, eq. 2.14, from the per-element tables of Fi:

       Lambda*(T) = sum_X A_X ( x_e L^e_X(T) + L^H_X(T) ),

   X in H, He, C, N, O, Ne, Si, Fe; metal abundances scaled by Z (helium not scaled);
   linear interpolation in T (see ``tables``).

2. ``dm72_lambda`` — a fit in the spirit of the Dalgarno & McCray (1972) curve for
   neutral gas at a *fixed* ionization fraction x_e (Gerritsen & Icke 1997 used
   x_e = 0.1). It contains exactly these terms (per n_H^2, abundances A_X already scaled):

   * electron impact, DM72 fits per ion (Lambda / n_e n_ion), with n_e = x_e n_H and
     C, Si, Fe singly ionized, O neutral:
       C+   7.9e-20 T^-0.5 exp(-92/T)
       Si+  1.9e-18 T^-0.5 exp(-413/T)
       Fe+  1.1e-18 T^-0.5 [exp(-554/T) + 1.3 exp(-961/T)]
       O    1.74e-24 T^0.5 [(1 - 7.6 T^-0.5) exp(-228/T) + 0.38 (1 - 7.7 T^-0.5) exp(-326/T)]
            (each bracket term clipped at 0: the fit turns negative below 58 K)
       O(1D) 9.4e-23 T^0.5 exp(-22700/T)
   * neutral-H impact excitation from the ground level, low-density limit
     (g_u/g_l) gamma_H exp(-dE/kT) dE with the Hollenbach & McKee (1989) de-excitation
     coefficients gamma_H (T2 = T/100 K):
       C+ 158 um  (92 K,  g_u/g_l = 2)   8.2e-10 T2^0.07
       Si+ 35 um  (413 K, 2)             8.0e-10 T2^-0.07
       Fe+ 26 um  (560 K, 8/10)          9.5e-10
       Fe+ 18 um  (960 K, 6/10)          5.7e-10
       O 63 um    (230 K, 3/5)           9.2e-11 T2^0.67
       O 44 um    (330 K, 1/5)           4.3e-11 T2^0.80
   * Ly-alpha excitation of neutral H by electrons (HM89): 7.3e-19 x_e exp(-118400/T).

   It has no collisional ionization, no H/He recombination and no metal CIE cooling, so
   it describes neutral gas only: above ~2e4 K, with x_e held fixed and H assumed neutral,
   the Ly-alpha term overestimates the cooling of real (ionizing) gas. Use it below
   ~3e4 K (the two-phase box never leaves that range).

Optional H2 cooling (seed ch. 6 [L2021], ``ThermalModel(h2_cooling=True)``): ``h2_lambda``,
Fi's table of H2-H collisions after Le Bourlot et al. (1999, MNRAS 305, 802) in their
low-density limit, added to any of the models below as n_H^2 x_H2 L_H2(T, n_H) with
x_H2 = n_H2/n_H = f_H2 / 2 (f_H2 the mass fraction of hydrogen in H2).

3. ``ki02_lambda`` — Koyama & Inutsuka (2002, ApJ 564, L97) with the corrections of
   Vazquez-Semadeni et al. (2007):

       Lambda*(T) = Gamma_KI [1e7 exp(-1.184e5/(T + 1000)) + 1.4e-2 T^0.5 exp(-92/T)],
       Gamma_KI = 2e-26 erg s^-1 per H (its own heating, see ``model``).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..units import K_B
from .tables import H2_DLOGN, H2_LOGN_MIN, H2_N_N, grid_weight

KI_GAMMA = 2e-26    # erg s^-1 per H, Koyama & Inutsuka (2002) heating
LYA_COEF = 7.3e-19  # erg cm^3 s^-1, HM89 Ly-alpha
LYA_T = 118400.0    # K


@njit(cache=True)
def table_lambda(T, lt, x_e, Z, tab):
    """Seed eq. 2.14 from the summed tables ``tab`` (shape (3, 160), see tables.summed_tables).

    ``lt`` = log10 T (passed to avoid recomputing it); linear interpolation in T.
    """
    i, w = grid_weight(T, lt)
    le_hhe = tab[0, i] + w * (tab[0, i + 1] - tab[0, i])
    le_met = tab[1, i] + w * (tab[1, i + 1] - tab[1, i])
    lh_met = tab[2, i] + w * (tab[2, i + 1] - tab[2, i])
    return x_e * (le_hhe + Z * le_met) + Z * lh_met


H2_ROW0 = 3   # first row of the H2 table in a model's cooling table (after summed_tables)


@njit(cache=True)
def h2_lambda(T, lt, n, tab):
    """Fi's H2-H cooling L_H2(T, n_H) [erg cm^3 s^-1 per unit n_H2/n_H] from the rows
    H2_ROW0.. of ``tab`` (tables.h2_table): linear in T between the 0.05-dex nodes and, as
    Fi does, linear in n_H between the 0.5-dex density nodes, n_H clamped to [2, 2e4]."""
    i, w = grid_weight(T, lt)
    ln = np.log10(min(max(n, 10.0 ** H2_LOGN_MIN), 10.0 ** (H2_LOGN_MIN + H2_DLOGN * 8)))
    j = min(max(int(np.floor((ln - H2_LOGN_MIN) / H2_DLOGN)), 0), H2_N_N - 2)
    n0 = 10.0 ** (H2_LOGN_MIN + H2_DLOGN * j)
    wn = (10.0 ** ln - n0) / (10.0 ** (H2_LOGN_MIN + H2_DLOGN * (j + 1)) - n0)
    r0, r1 = tab[H2_ROW0 + j], tab[H2_ROW0 + j + 1]
    a = r0[i] + w * (r0[i + 1] - r0[i])
    b = r1[i] + w * (r1[i + 1] - r1[i])
    return a + wn * (b - a)


@njit(cache=True)
def _h_impact(T, dE, gratio, gamma):
    return gratio * gamma * np.exp(-dE / T) * K_B * dE


@njit(cache=True)
def dm72_lambda(T, x_e, A_C, A_Si, A_Fe, A_O):
    """Dalgarno & McCray (1972)-type neutral-gas cooling at fixed x_e (terms: module doc)."""
    rt = np.sqrt(T)
    T2 = T / 100.0
    # electron impact on C+, Si+, Fe+, O, O(1D)
    lc = 7.9e-20 / rt * np.exp(-92.0 / T)
    lsi = 1.9e-18 / rt * np.exp(-413.0 / T)
    lfe = 1.1e-18 / rt * (np.exp(-554.0 / T) + 1.3 * np.exp(-961.0 / T))
    lo = 1.74e-24 * rt * (max(1.0 - 7.6 / rt, 0.0) * np.exp(-228.0 / T)
                          + 0.38 * max(1.0 - 7.7 / rt, 0.0) * np.exp(-326.0 / T))
    lo += 9.4e-23 * rt * np.exp(-22700.0 / T)
    elec = A_C * lc + A_Si * lsi + A_Fe * lfe + A_O * lo
    # neutral-H impact, HM89 gamma_H, low-density limit
    hc = _h_impact(T, 92.0, 2.0, 8.2e-10 * T2 ** 0.07)
    hsi = _h_impact(T, 413.0, 2.0, 8.0e-10 * T2 ** -0.07)
    hfe = _h_impact(T, 560.0, 0.8, 9.5e-10) + _h_impact(T, 960.0, 0.6, 5.7e-10)
    ho = _h_impact(T, 230.0, 0.6, 9.2e-11 * T2 ** 0.67) + _h_impact(T, 330.0, 0.2,
                                                                     4.3e-11 * T2 ** 0.80)
    hyd = A_C * hc + A_Si * hsi + A_Fe * hfe + A_O * ho
    lya = LYA_COEF * np.exp(-LYA_T / T)
    return x_e * (elec + lya) + hyd


@njit(cache=True)
def ki02_lambda(T):
    """Koyama & Inutsuka (2002) cooling function, corrected constants [erg cm^3 s^-1]."""
    return KI_GAMMA * (1e7 * np.exp(-1.184e5 / (T + 1000.0))
                       + 1.4e-2 * np.sqrt(T) * np.exp(-92.0 / T))


@njit(cache=True)
def _map_dm(T, x, a_c, a_si, a_fe, a_o):
    out = np.empty(T.size)
    for i in range(T.size):
        out[i] = dm72_lambda(T[i], x[i], a_c, a_si, a_fe, a_o)
    return out


@njit(cache=True)
def _map_ki(T):
    out = np.empty(T.size)
    for i in range(T.size):
        out[i] = ki02_lambda(T[i])
    return out


def dalgarno_mccray_lambda(T, x_e=0.1, abundances="solar", Z=1.0) -> np.ndarray:
    """Lambda*(T) of the DM72-type fit [erg cm^3 s^-1] for fixed x_e (module doc, item 2)."""
    from .abundances import composition_constants
    from .tables import check_table_range
    c = composition_constants(abundances)
    T, x = np.broadcast_arrays(np.asarray(T, float), np.asarray(x_e, float))
    check_table_range(T)
    if np.any(~np.isfinite(x)) or np.any(x < 0):
        raise ValueError("x_e must be finite and >= 0")
    out = _map_dm(np.array(T, order="C").ravel(), np.array(x, order="C").ravel(),
                  Z * c["A_C"], Z * c["A_Si"], Z * c["A_Fe"], Z * c["A_O"])
    return out.reshape(T.shape)


def koyama_inutsuka_lambda(T) -> np.ndarray:
    """Lambda*(T) of Koyama & Inutsuka (2002), corrected [erg cm^3 s^-1]."""
    from .tables import check_table_range
    T = np.asarray(T, float)
    check_table_range(T)
    return _map_ki(np.ascontiguousarray(T.ravel())).reshape(T.shape)


def h2_cooling_function(T, n_H) -> np.ndarray:
    """L_H2(T, n_H) [erg cm^3 s^-1 per unit n_H2/n_H] of the optional H2 cooling."""
    from .tables import check_table_range, h2_table, summed_tables
    T, n = np.broadcast_arrays(np.asarray(T, float), np.asarray(n_H, float))
    check_table_range(T)
    if np.any(~(n > 0)):
        raise ValueError("n_H must be > 0 cm^-3")
    tab = np.vstack([summed_tables("solar"), h2_table()])
    return _map_h2(np.ascontiguousarray(T.ravel()), np.ascontiguousarray(n.ravel()),
                   tab).reshape(T.shape)


@njit(cache=True)
def _map_h2(T, n, tab):
    out = np.empty(T.size)
    for i in range(T.size):
        out[i] = h2_lambda(T[i], np.log10(T[i]), n[i], tab)
    return out


__all__ = ["KI_GAMMA", "dalgarno_mccray_lambda", "koyama_inutsuka_lambda",
           "h2_cooling_function"]
