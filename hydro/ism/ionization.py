"""Ionization equilibrium of H and He under cosmic rays (seed ch. 2.3.1, eqs. 2.10-2.12).

For species i = H, He, He+ (seed eq. 2.10)

    alpha_coll^i(T) n_e n_i + xi_CR n_i = alpha_rec^(i+1)(T) n_e n_(i+1),

with Voronov (1997) collisional ionization, Verner & Ferland (1996) radiative plus the He+
dielectronic recombination (see ``rates``), and the total cosmic-ray ionization rate
(seed eq. 2.11)

    xi_CR = zeta_CR (1 + phi_H(E, x_e) + phi_He(E, x_e)),  E = 35 eV,

applied to H and He. Cosmic-ray ionization of He+ (54.4 eV) is left out: it would change
x_e by < 1e-3 of itself. C, Si and Fe (ionization potential < 13.6 eV) are taken singly
ionized by the FUV field, so

    x_e = n_e / n_H = x(H+) + y_He [x(He+) + 2 x(He++)] + Z (A_C + A_Si + A_Fe),

which never drops below the C+Si+Fe abundance. Dividing eq. 2.10 by n_e shows that, for a
given x_e, the balance depends on n_H and zeta_CR only through q = zeta_CR / n_H; the
right-hand side is a decreasing function of x_e, so the fixed point x_e = F(x_e) is
unique. We solve it by a bracketed regula-falsi iteration in log x_e and tabulate the
solution over (log T, log q, log x_floor), where x_floor = Z (A_C + A_Si + A_Fe), as the
seed does (Fig. 2.2); ``xe_lookup`` interpolates the log of the H/He part trilinearly
and adds the floor. Outside the table
axes q and x_floor are clamped (q < 1e-24 cm^3 s^-1 is pure collisional ionization
equilibrium to better than 1e-6 in x_e; q > 1e-10 is fully ionized).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit, prange

from .rates import E_SECONDARY, phi_h, phi_he, recombination, voronov
from .tables import LOGT_MAX, LOGT_MIN

XE_DLOGT = 0.0125
XE_NT = int(round((LOGT_MAX - LOGT_MIN) / XE_DLOGT)) + 1
LOGQ_MIN, LOGQ_MAX, XE_DLOGQ = -24.0, -10.0, 0.1
XE_NQ = int(round((LOGQ_MAX - LOGQ_MIN) / XE_DLOGQ)) + 1
LOGF_MIN, LOGF_MAX, XE_DLOGF = -7.0, -2.0, 0.25
XE_NF = int(round((LOGF_MAX - LOGF_MIN) / XE_DLOGF)) + 1
Q_MIN = 10.0 ** LOGQ_MIN
X_LOW = 1e-12   # lower bracket of x_e when the metal floor is zero


@njit(cache=True)
def _hhe_electrons(x, kh, khe, khep, ah, ahe, ahep, q, y_he, E):
    """Electrons per H from H and He, x(H+) + y_He (x(He+) + 2 x(He++)), at electron fraction x."""
    s = q * (1.0 + phi_h(x, E) + phi_he(x, E)) / x   # xi_CR / n_e
    rh = (kh + s) / ah
    r1 = (khe + s) / ahe
    r2 = khep / ahep
    f0 = 1.0 / (1.0 + r1 + r1 * r2)
    return rh / (1.0 + rh) + y_he * (r1 * f0 + 2.0 * r1 * r2 * f0)


@njit(cache=True)
def solve_hhe_point(T, q, floor, y_he, E):
    """H/He electrons per H, x_e - floor, in equilibrium at T [K], q = zeta_CR/n_H [cm^3 s^-1].

    The fixed point x_e = floor + hhe(x_e) is found by bracketed regula falsi (Anderson-
    Bjorck variant) in log x_e between max(floor, 1e-12) and 1 + 2 y_He + floor.
    """
    kh, khe, khep = voronov(T, 0), voronov(T, 1), voronov(T, 2)
    ah, ahe, ahep = recombination(T, 0), recombination(T, 1), recombination(T, 2)
    a = np.log10(max(floor, X_LOW))
    b = np.log10(1.0 + 2.0 * y_he + floor)
    ha = _hhe_electrons(10.0 ** a, kh, khe, khep, ah, ahe, ahep, q, y_he, E)
    fa = ha + floor - 10.0 ** a
    if fa <= 0.0:
        return ha
    hb = _hhe_electrons(10.0 ** b, kh, khe, khep, ah, ahe, ahep, q, y_he, E)
    fb = hb + floor - 10.0 ** b
    if fb >= 0.0:
        return hb
    for _ in range(200):
        c = b - fb * (b - a) / (fb - fa)
        hc = _hhe_electrons(10.0 ** c, kh, khe, khep, ah, ahe, ahep, q, y_he, E)
        fc = hc + floor - 10.0 ** c
        if fc == 0.0:
            return hc
        if fc * fb < 0.0:
            a, fa = b, fb
        else:
            g = 1.0 - fc / fb
            fa *= g if g > 0.0 else 0.5
        b, fb, hb = c, fc, hc
        if abs(b - a) < 1e-10:
            break
    return hb


@njit(cache=True)
def solve_xe_point(T, q, floor, y_he, E):
    """Equilibrium x_e at temperature T [K], q = zeta_CR/n_H [cm^3 s^-1] and metal floor."""
    return floor + solve_hhe_point(T, q, floor, y_he, E)


@njit(cache=True, parallel=True)
def _build_table(y_he, E):
    # layout [floor, T, q]: a run with one metallicity touches only two floor slices
    tab = np.empty((XE_NF, XE_NT, XE_NQ))
    for i in prange(XE_NT):
        T = 10.0 ** (LOGT_MIN + XE_DLOGT * i)
        for k in range(XE_NF):
            floor = 10.0 ** (LOGF_MIN + XE_DLOGF * k)
            for j in range(XE_NQ):
                q = 10.0 ** (LOGQ_MIN + XE_DLOGQ * j)
                tab[k, i, j] = np.log10(max(solve_hhe_point(T, q, floor, y_he, E), 1e-300))
    return tab


@lru_cache(maxsize=8)
def xe_table(y_he: float = 0.085, E: float = E_SECONDARY) -> np.ndarray:
    """log10 (x_e - x_floor) on the (log x_floor, log T, log q) grid, (XE_NF, XE_NT, XE_NQ).

    The H/He part of x_e is tabulated rather than x_e itself: it depends smoothly (nearly
    as a power law) on the floor, so the coarse floor axis interpolates it accurately, and
    the floor is then added exactly.
    """
    tab = _build_table(float(y_he), float(E))
    tab.setflags(write=False)
    return tab


@njit(cache=True)
def _axis(v, v0, dv, n):
    x = (v - v0) / dv
    if x <= 0.0:
        return 0, 0.0
    if x >= n - 1:
        return n - 2, 1.0
    i = int(x)
    return i, x - i


@njit(cache=True)
def xe_lookup_log(lt, lq, lf, floor, tab):
    """x_e = floor + H/He part, the part trilinear in (log floor, log T, log q) (clamped).

    Arguments are log10 T, log10 q, log10 floor and the floor itself.
    """
    i, wi = _axis(lt, LOGT_MIN, XE_DLOGT, XE_NT)
    j, wj = _axis(lq, LOGQ_MIN, XE_DLOGQ, XE_NQ)
    k, wk = _axis(lf, LOGF_MIN, XE_DLOGF, XE_NF)
    c = 0.0
    for dk in range(2):
        a = wk if dk else 1.0 - wk
        for di in range(2):
            b = a * (wi if di else 1.0 - wi)
            c += b * ((1.0 - wj) * tab[k + dk, i + di, j] + wj * tab[k + dk, i + di, j + 1])
    return floor + 10.0 ** c


@njit(cache=True)
def xe_lookup(T, q, floor, tab):
    """x_e from the table at T [K], q = zeta_CR/n_H [cm^3 s^-1] and the metal floor."""
    return xe_lookup_log(np.log10(T), np.log10(max(q, 1e-300)), np.log10(max(floor, 1e-300)),
                         floor, tab)


@njit(cache=True)
def _map_solve(T, q, floor, y_he, E):
    out = np.empty(T.size)
    for i in range(T.size):
        out[i] = solve_xe_point(T[i], q[i], floor[i], y_he, E)
    return out


@njit(cache=True)
def _map_lookup(T, q, floor, tab):
    out = np.empty(T.size)
    for i in range(T.size):
        out[i] = xe_lookup(T[i], q[i], floor[i], tab)
    return out


def _prep(T, n_H, zeta_cr, abundances, Z):
    from .abundances import composition_constants
    from .tables import check_table_range
    c = composition_constants(abundances)
    T, n, Zb = np.broadcast_arrays(*(np.asarray(v, float) for v in (T, n_H, Z)))
    check_table_range(T)
    if np.any(~np.isfinite(n)) or np.any(n <= 0):
        raise ValueError("n_H must be finite and > 0 cm^-3")
    if not np.isfinite(zeta_cr) or zeta_cr < 0:
        raise ValueError(f"zeta_cr = {zeta_cr!r} must be finite and >= 0 s^-1")
    if np.any(~np.isfinite(Zb)) or np.any(Zb < 0):
        raise ValueError("Z must be finite and >= 0")
    flat = lambda v: np.array(v, dtype=float, order="C").ravel()  # noqa: E731
    return T.shape, flat(T), flat(zeta_cr / n), flat(Zb * c["low_ip"]), c["y_He"]


def electron_fraction(T, n_H, zeta_cr=1.8e-17, abundances="solar", Z=1.0,
                      exact=False) -> np.ndarray:
    """Equilibrium x_e = n_e/n_H (seed eqs. 2.10-2.12) for T [K], n_H [cm^-3], zeta_CR [s^-1].

    ``exact=False`` interpolates the table (what the dynamics uses); ``exact=True`` solves
    the fixed point directly.
    """
    shape, T, q, floor, y_he = _prep(T, n_H, zeta_cr, abundances, Z)
    if exact:
        out = _map_solve(T, q, floor, y_he, E_SECONDARY)
    else:
        out = _map_lookup(T, q, floor, xe_table(y_he, E_SECONDARY))
    return out.reshape(shape)


__all__ = ["electron_fraction", "xe_table", "xe_lookup", "solve_xe_point", "Q_MIN"]
