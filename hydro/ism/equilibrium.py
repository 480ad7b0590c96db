"""Thermal-equilibrium curves of the neutral ISM (seed ch. 2.4, Figs. 2.6-2.10).

For each density n_H the equilibrium temperature solves Gamma(T) = Lambda(T) at fixed n_H
(``integrate.equilibrium_roots``, the same rate kernels as the dynamics). The curve gives

    n [cm^-3] (= n_H), T [K], P/k = n_H T [K cm^-3], x_e, Lambda [erg cm^-3 s^-1]
    (= Gamma on the curve), and Lambda / n_H [erg s^-1 per H].

Pressure convention: P/k is n_H T (hydrogen nuclei only), as in the derived KI02 check
values (ism-data.md 9: P_min/k = 1.60e3 at n = 8.7, P_max/k = 5.01e3 at n = 0.99). The
total gas pressure is n_tot T = (1 + y_He + x_e) n_H T, i.e. 1.09-1.26 times larger;
``P_tot_over_k`` is provided for reference.

Where dP/dn < 0 the gas is thermally unstable to isobaric perturbations (Field 1965). The
unstable range is the stretch between the local maximum P_max (at lower n) and the next
local minimum P_min (at higher n) of P(n); a two-phase medium can exist for
P_min < P < P_max. The extrema are located on the grid and refined by a bounded scalar
search in log n. If the curve has several declining stretches the widest (in log P) is
reported. If at some n several stable equilibria exist (an S-shaped curve, e.g. the
Dalgarno-McCray fit at x_e = 0.1), ``T`` follows the branch it is on with increasing n
(the warm branch to its end, then the cold one) and ``multivalued`` is set. Where the gas
would cool below the tables' floor (weak heating at high n) the curve sits at 10 K, the
integrator's end state, and ``clamped`` marks those points.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from .integrate import equilibrium_roots
from .model import P_YHE, ThermalModel
from .tables import T_MAX, T_MIN


@dataclass
class EquilibriumCurve:
    """Thermal-equilibrium curve of one model (all arrays over n, cgs)."""

    n: np.ndarray
    T: np.ndarray
    P_over_k: np.ndarray
    P_tot_over_k: np.ndarray
    x_e: np.ndarray
    Lambda: np.ndarray
    Lambda_per_H: np.ndarray
    clamped: np.ndarray | None = None   # True where T sits at a table boundary (10 K)
    multivalued: bool = False
    P_min_over_k: float | None = None
    n_at_P_min: float | None = None
    P_max_over_k: float | None = None
    n_at_P_max: float | None = None

    @property
    def has_unstable_range(self) -> bool:
        """True if the curve has a stretch with dP/dn < 0."""
        return self.P_min_over_k is not None

    def to_dict(self) -> dict:
        """JSON-ready dict (arrays as lists; unstable-range keys only if present)."""
        d = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()}
        if not self.has_unstable_range:
            for k in ("P_min_over_k", "n_at_P_min", "P_max_over_k", "n_at_P_max"):
                d.pop(k)
        return d


def _stable_roots(model, n, G0, Z):
    """Stable equilibria (NaN-padded) per n; a table boundary the gas runs into counts as
    one (T_MIN if still cooling at 10 K, T_MAX if still heating at the ceiling), which is
    where the integrator leaves such gas."""
    roots, stable = equilibrium_roots(model, n, G0=G0, Z=Z)
    roots = np.where(stable & np.isfinite(roots), roots, np.nan)
    n_flat = np.ravel(n)
    lo = model.rates(n_flat, np.full(n_flat.size, T_MIN), G0=G0, Z=Z).net < 0
    hi = model.rates(n_flat, np.full(n_flat.size, T_MAX), G0=G0, Z=Z).net > 0
    extra = np.full((n_flat.size, 2), np.nan)
    extra[lo, 0] = T_MIN
    extra[hi, 1] = T_MAX
    return np.concatenate([extra[:, :1], roots.reshape(n_flat.size, -1), extra[:, 1:]], axis=1)


def _nearest(roots, T_ref):
    """Per row, the root closest in log T to T_ref (NaN entries ignored)."""
    d = np.abs(np.log(roots) - np.log(np.asarray(T_ref))[..., None])
    k = np.nanargmin(d, axis=-1)
    return np.take_along_axis(roots, k[..., None], axis=-1)[..., 0]


def _branch_T(model, n, G0, Z):
    """Stable equilibrium T along increasing n, continuing the current branch.

    At the lowest density the coldest stable root is taken; then at each n the stable
    root nearest (in log T) to the previous one, so the warm branch is followed to its
    end before the curve drops to the cold branch.
    """
    roots = _stable_roots(model, n, G0, Z)
    T = np.empty(n.size)
    T[0] = np.nanmin(roots[0])
    for i in range(1, n.size):          # loop over curve points, not particles
        T[i] = _nearest(roots[i:i + 1], T[i - 1])[0]
    multi = bool((np.isfinite(roots).sum(axis=-1) > 1).any())
    return T, multi


def _refine(model, lo, hi, sign, T_ref, G0, Z):
    """Extremum of sign * log P(log n) on [lo, hi] (log10 n), on the branch through T_ref."""
    def f(lg):
        n = np.array([10.0 ** lg])
        T = _nearest(_stable_roots(model, n, G0, Z), T_ref)[0]
        return -sign * np.log10(n[0] * T)
    res = minimize_scalar(f, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-5})
    return 10.0 ** res.x, 10.0 ** (-sign * res.fun)


def unstable_range(model: ThermalModel, n, T, G0=None, Z=None):
    """(P_min, n_at_P_min, P_max, n_at_P_max) of the widest stretch with dP/dn < 0, or None.

    ``n``, ``T``: the curve (increasing n) as returned by ``equilibrium_curve``.
    """
    P = n * T
    lp = np.log10(P)
    ln = np.log10(n)
    dec = np.diff(lp) < 0
    if not dec.any():
        return None
    # stretches of consecutive declining intervals
    edges = np.flatnonzero(np.diff(np.r_[0, dec.astype(int), 0]))
    starts, stops = edges[::2], edges[1::2]          # interval indices [start, stop)
    widths = lp[starts] - lp[stops]
    k = int(np.argmax(widths))
    i_max, i_min = starts[k], stops[k]               # node indices of the local max / min
    n_max, p_max = _refine(model, ln[max(i_max - 1, 0)], ln[min(i_max + 1, ln.size - 1)],
                           +1, T[i_max], G0, Z)
    n_min, p_min = _refine(model, ln[max(i_min - 1, 0)], ln[min(i_min + 1, ln.size - 1)],
                           -1, T[i_min], G0, Z)
    # the grid extremum is never worse than the refined one
    if p_max < P[i_max]:
        n_max, p_max = n[i_max], P[i_max]
    if p_min > P[i_min]:
        n_min, p_min = n[i_min], P[i_min]
    return float(p_min), float(n_min), float(p_max), float(n_max)


def equilibrium_curve(model: ThermalModel, n=None, n_min=1e-3, n_max=1e3, num=241,
                      G0=None, Z=None) -> EquilibriumCurve:
    """Thermal-equilibrium curve of ``model`` over n_H [cm^-3] (default 1e-3..1e3, log grid).

    ``G0`` and ``Z`` override the model's defaults (scalars). See the module docstring for
    the quantities and the pressure convention.
    """
    if n is None:
        if not (0 < n_min < n_max) or num < 3:
            raise ValueError(f"need 0 < n_min < n_max and num >= 3, got {n_min}, {n_max}, {num}")
        n = np.logspace(np.log10(n_min), np.log10(n_max), int(num))
    n = np.asarray(n, dtype=float)
    if n.ndim != 1 or n.size < 3 or np.any(np.diff(n) <= 0):
        raise ValueError("n must be an increasing 1-D array of >= 3 densities")
    T, multi = _branch_T(model, n, G0, Z)
    r = model.rates(n, T, G0=G0, Z=Z)
    P = n * T
    y_he = model.params[P_YHE]
    curve = EquilibriumCurve(n=n, T=T, P_over_k=P, P_tot_over_k=(1.0 + y_he + r.x_e) * P,
                             x_e=r.x_e, Lambda=r.Lambda, Lambda_per_H=r.Lambda / n,
                             clamped=(T <= T_MIN) | (T >= T_MAX), multivalued=multi)
    ur = unstable_range(model, n, T, G0, Z)
    if ur is not None:
        (curve.P_min_over_k, curve.n_at_P_min, curve.P_max_over_k, curve.n_at_P_max) = ur
    return curve


__all__ = ["EquilibriumCurve", "equilibrium_curve", "unstable_range"]
