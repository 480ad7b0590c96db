"""Per-element cooling tables of the seed's code (Fi) and their interpolation (seed eq. 2.14).

Files ``data/X.cool`` (electron impact, L^e_X) and ``data/X.Hcool`` (neutral-H impact, L^H_X)
for X in H, He, C, N, O, Ne, Si, Fe: rows ``log10(T/K)  log10(L / erg cm^3 s^-1)`` on the
grid log T = 1.00, 1.05, ..., 8.95 (160 nodes), L per unit abundance of X (number relative
to H) with X's ionization stages in collisional ionization equilibrium. Shorter files cover
the start of the grid; beyond their last row the rate is zero. ``data/H2.Hcool``: the H2-H
cooling of the optional H2 cooling (``h2_table``). See ``data/README.md``.

Like Fi, values are interpolated *linearly in T* between grid nodes. Because that
interpolation is linear in the tabulated values, an abundance-weighted sum of tables is
interpolated exactly by summing first; the model therefore keeps only three summed tables
(see ``summed_tables``). Beyond a short table's last row the value falls linearly to zero
over one grid cell, which keeps the cooling function continuous in T.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit

from .abundances import ABUNDANCE_SETS, ELEMENTS, check_set_name

DATA_DIR = Path(__file__).resolve().parent / "data"

LOGT_MIN = 1.0            # first grid node, log10 K
DLOGT = 0.05              # grid spacing, dex
N_T = 160                 # nodes: log T = 1.00 .. 8.95
LOGT_MAX = LOGT_MIN + DLOGT * (N_T - 1)
T_GRID = 10.0 ** (LOGT_MIN + DLOGT * np.arange(N_T))
T_MIN = float(T_GRID[0])   # 10 K: table floor
T_MAX = float(T_GRID[-1])  # 8.91e8 K: table ceiling


def _read_table(path: Path) -> np.ndarray:
    """Linear L on the full grid (zeros beyond the file's rows); checks the grid."""
    with open(path) as fh:
        nrow = int(fh.readline().split()[0])
        rows = np.loadtxt(fh, ndmin=2, max_rows=nrow) if nrow else np.zeros((0, 2))
    if rows.shape[0] != nrow or nrow > N_T:
        raise ValueError(f"{path}: expected {nrow} rows (<= {N_T}), found {rows.shape[0]}")
    if nrow and np.abs(rows[:, 0] - np.log10(T_GRID[:nrow])).max() > 1e-4:
        raise ValueError(f"{path}: temperature column is not the grid 1.00 + 0.05 i")
    out = np.zeros(N_T)
    out[:nrow] = 10.0 ** rows[:, 1]
    out[out < 1e-45] = 0.0  # log L = -50 / -80 are the files' zeros
    return out


@lru_cache(maxsize=None)
def element_tables() -> tuple[np.ndarray, np.ndarray]:
    """(L_e, L_H): arrays of shape (8, 160) [erg cm^3 s^-1] in ``ELEMENTS`` order."""
    le = np.array([_read_table(DATA_DIR / f"{x}.cool") for x in ELEMENTS])
    lh = np.array([_read_table(DATA_DIR / f"{x}.Hcool") for x in ELEMENTS])
    le.setflags(write=False)
    lh.setflags(write=False)
    return le, lh


@lru_cache(maxsize=None)
def summed_tables(name: str = "solar") -> np.ndarray:
    """Abundance-weighted tables of set ``name`` for Z = 1, shape (3, 160):

    row 0  sum over H, He of A_X L^e_X       (multiplied by x_e)
    row 1  sum over metals of A_X L^e_X      (multiplied by x_e Z)
    row 2  sum over metals of A_X L^H_X      (multiplied by Z; H and He have no H term)

    so that Lambda*(T) = x_e (row0 + Z row1) + Z row2 (seed eq. 2.14).
    """
    a = np.array(ABUNDANCE_SETS[check_set_name(name)])
    le, lh = element_tables()
    out = np.empty((3, N_T))
    out[0] = a[:2] @ le[:2]
    out[1] = a[2:] @ le[2:]
    out[2] = a[2:] @ lh[2:] + a[:2] @ lh[:2]
    out.setflags(write=False)
    return out


H2_LOGN_MIN = 0.30103     # H2 table: first density node, log10 cm^-3 (n_H = 2)
H2_DLOGN = 0.5            # density spacing, dex
H2_N_N = 9                # density nodes: n_H = 2 .. 2e4 cm^-3
H2_N_T = 61               # temperature nodes: log T = 1.00 .. 4.00 (the grid's first 61)


@lru_cache(maxsize=None)
def h2_table() -> np.ndarray:
    """Fi's H2-H cooling L_H2(T, n_H) [erg cm^3 s^-1, per unit n_H2/n_H] (data/H2.Hcool,
    Le Bourlot et al. 1999), shape (9, 160): one row per density node
    n_j = 10^(0.30103 + 0.5 j) on the full T grid; above 1e4 K, the table's end, the value
    at 1e4 K (Fi clamps T there too; H2 is dissociated in such gas anyway)."""
    with open(DATA_DIR / "H2.Hcool") as fh:
        nt, nn = (int(v) for v in fh.readline().split()[:2])
        rows = np.loadtxt(fh, max_rows=nt * nn)
    if (nt, nn) != (H2_N_T, H2_N_N) or rows.shape != (nt * nn, 3):
        raise ValueError(f"H2.Hcool: expected a {H2_N_T} x {H2_N_N} table, got {nt} x {nn}")
    logt = rows[:, 0].reshape(nn, nt)
    logn = rows[:, 1].reshape(nn, nt)
    if np.abs(logt - np.log10(T_GRID[:nt])[None, :]).max() > 1e-4 or \
            np.abs(logn[:, 0] - (H2_LOGN_MIN + H2_DLOGN * np.arange(nn))).max() > 1e-4:
        raise ValueError("H2.Hcool: the T or n columns are not the expected grid")
    out = np.empty((nn, N_T))
    out[:, :nt] = 10.0 ** rows[:, 2].reshape(nn, nt)
    out[:, nt:] = out[:, nt - 1:nt]
    out.setflags(write=False)
    return out


@njit(cache=True)
def grid_weight(T, lt):
    """(i, w): cell index and linear-in-T weight of temperature T (lt = log10 T), clamped."""
    i = int(np.floor((lt - LOGT_MIN) / DLOGT))
    if i < 0:
        return 0, 0.0
    if i >= N_T - 1:
        return N_T - 2, 1.0
    t0 = T_GRID[i]
    return i, (T - t0) / (T_GRID[i + 1] - t0)


@njit(cache=True)
def interp_T(T, table):
    """Value of a grid table at temperature T, linear in T between nodes (clamped)."""
    i, w = grid_weight(T, np.log10(T))
    return table[i] + w * (table[i + 1] - table[i])


@njit(cache=True)
def _interp_array(T, table):
    out = np.empty(T.size)
    for i in range(T.size):
        out[i] = interp_T(T[i], table)
    return out


def element_cooling(T, element: str, kind: str = "e") -> np.ndarray:
    """Tabulated L^e_X(T) (``kind="e"``) or L^H_X(T) (``kind="H"``) [erg cm^3 s^-1].

    Per unit abundance of ``element``; for Fig. 2.3's per-element contributions multiply
    by A_X (and by x_e for the electron term).
    """
    if element not in ELEMENTS:
        raise ValueError(f"unknown element {element!r}; valid names: {list(ELEMENTS)}")
    if kind not in ("e", "H"):
        raise ValueError(f"kind must be 'e' (electron impact) or 'H' (H impact), got {kind!r}")
    T = np.asarray(T, dtype=float)
    check_table_range(T)
    le, lh = element_tables()
    tab = (le if kind == "e" else lh)[ELEMENTS.index(element)]
    return _interp_array(np.ascontiguousarray(T.ravel()), tab).reshape(T.shape)


def check_table_range(T) -> None:
    """Raise ValueError unless every T lies in the tables' range [T_MIN, T_MAX]."""
    T = np.asarray(T, dtype=float)
    bad = ~((T >= T_MIN * (1 - 1e-12)) & (T <= T_MAX * (1 + 1e-12)))
    if bad.any():
        raise ValueError(f"temperature {T[bad].flat[0]!r} K is outside the cooling tables' "
                         f"range [{T_MIN:g}, {T_MAX:.4g}] K")


__all__ = ["T_MIN", "T_MAX", "T_GRID", "LOGT_MIN", "DLOGT", "N_T", "element_tables", "h2_table",
           "summed_tables", "element_cooling", "interp_T", "check_table_range", "DATA_DIR"]
