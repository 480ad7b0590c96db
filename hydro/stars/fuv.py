"""The FUV field G0 at the gas particles from the star particles (seed [L423, L442]).

    G0_i = (1 / F_H) sum_j L_j K(r_ij, H_j) / (4 pi) [ exp(-r_ij / lambda) ],

F_H = 1.6e-3 erg cm^-2 s^-1 (Habing 1968 [L423, L1262]), L_j the FUV luminosity of star j
[erg s^-1] (e.g. m_j natal_fraction(a_j) ssp(Z).fuv(a_j)), r_ij = |x_i - x_j| and K the
softened 1/r^2 below. Positions are in kpc, so K [kpc^-2] is divided by hydro.units.KPC^2
[cm^2 kpc^-2]. The thesis computes the field "analogous to the way the gravitational forces
are calculated" [L442], without extinction (apart from the natal ramp, which belongs in L_j);
the optional uniform absorption exp(-r / lambda) is Fi's ``optdepth`` (off by default, and
off in the thesis).

Softening. With H_j = ``softening`` of star j (a support length: K is exactly 1/r^2 for
r >= H_j),

    K(r, H) = 1 / r^2          r >= H
            = p(r, H)^2        r <  H

where p is the cubic-spline (Hernquist & Katz) softened potential factor of
hydro.gravity.softening (p = -1/r for r >= H, C1, |p| decreasing): the softened 1/r^2 is the
square of the softened 1/r that gravity uses, so K is C1 at r = H, decreasing in r and
finite at r = 0, K(0, H) = 7.84 / H^2 (a Plummer-like 1/(r^2 + (H/2.8)^2) at the centre).
For a star of gravitational softening eps (gravity's pair support eps_i + eps_j; gas with
eps = h) pass H = 2 eps to mimic Fi, which softens with eps_gas + eps_star from its own
table (central value 3 / H^2: a different kernel, not reproduced here).

Methods.

- ``"direct"``: every gas particle sums over all stars in input order (numba, O(N_gas N_star)),
  the reference.
- ``"tree"``: the stars' oct-tree of hydro.gravity.tree (``Tree`` built with the luminosities
  as masses: each node carries its luminosity L_n, its luminosity-weighted centre x_n, its
  cell and the largest softening in it). Gas particles are external targets (not in the
  tree); each walks the tree on its own ("particle walk"), opening a node when
      - the box guard (Fi, as the gravity walk): x_i lies in the node's cell enlarged by
        0.1 l per side, |x_i - centre|_a < 0.6 l on every axis;
      - Barnes-Hut: l / d > theta, l the cell side, d = |x_i - x_n|;
      - the softening guard: the distance from x_i to the cell is below the node's largest
        softening, so every accepted node stands for stars at r >= H_j (exact 1/r^2);
  an accepted node adds L_n / d^2 [exp(-d / lambda)] (the monopole; the dipole vanishes
  about the luminosity-weighted centre, so the error is second order in l / d); an opened
  leaf adds its stars with K; nodes of zero luminosity are skipped.

Determinism: each gas particle is computed by the same serial code (targets walked in
Morton order for locality, split into chunks on sph.parallel's pool, each writing its own
slots), so results are bit-identical for any thread count (``n_threads``).
"""
from __future__ import annotations

import numbers

import numpy as np
from numba import njit, vectorize

from dtfe.validate import indices_text
from sph import parallel
from sph.tree import morton_keys

from hydro.gravity.softening import spline_potential
from hydro.gravity.tree import Tree
from hydro.units import KPC

HABING = 1.6e-3                                   # erg cm^-2 s^-1 [L423]
_TO_G0 = 1.0 / (4.0 * np.pi * KPC * KPC * HABING)  # (erg s^-1 kpc^-2) -> Habing units

# node record: luminosity-weighted centre, luminosity, cell centre, 0.6 side, side^2, eps_max
_R_COM, _R_L, _R_CEN, _R_HL, _R_L2, _R_EPS = 0, 3, 4, 7, 8, 9
_HALF_OVER_HL = 0.5 / 0.6 * (1.0 + 1e-12)        # cell half side from 0.6 l, rounded up


@njit(cache=True, inline="always", error_model="numpy")
def soft_inverse_square(r, H):
    """K(r, H): 1/r^2 for r >= H, the squared spline-softened 1/r below [length^-2]."""
    if r >= H:
        return 1.0 / (r * r)
    p = spline_potential(r, H)
    return p * p


@vectorize(["float64(float64, float64)"], cache=True)
def _inverse_square_factor(r, H):
    return soft_inverse_square(r, H)


def inverse_square_factor(r, H):
    """K(r, H) for arrays that broadcast [length^-2]: the softened 1/r^2 of the module
    docstring (exactly 1/r^2 for r >= H)."""
    return _inverse_square_factor(np.asarray(r, dtype=np.float64),
                                  np.asarray(H, dtype=np.float64))


@njit(cache=True, inline="always", error_model="numpy")
def _star_term(xi, yi, zi, xj, yj, zj, L, eps, inv_lam):
    """One star's L K(r, eps) [exp(-r / lambda)] at (xi, yi, zi)."""
    dx = xi - xj
    dy = yi - yj
    dz = zi - zj
    r = np.sqrt(dx * dx + dy * dy + dz * dz)
    c = L * soft_inverse_square(r, eps)
    if inv_lam > 0.0:
        c *= np.exp(-r * inv_lam)
    return c


@njit(cache=True, nogil=True, error_model="numpy")
def _direct_range(i0, i1, gx, gy, gz, sx, sy, sz, lum, eps, inv_lam, out):
    for i in range(i0, i1):
        xi, yi, zi = gx[i], gy[i], gz[i]
        s = 0.0
        for j in range(sx.size):
            s += _star_term(xi, yi, zi, sx[j], sy[j], sz[j], lum[j], eps[j], inv_lam)
        out[i] = s
    return 0


@njit(cache=True, nogil=True, error_model="numpy")
def _tree_range(k0, k1, order, gx, gy, gz, x, y, z, lum, eps, nxt, leaf, start, end, rec,
                theta2, inv_lam, out, counts):
    nn = nxt.size
    for k in range(k0, k1):
        i = order[k]
        xi, yi, zi = gx[i], gy[i], gz[i]
        s = 0.0
        n_node = 0
        n_part = 0
        node = 0
        while node < nn:
            Ln = rec[node, _R_L]
            if Ln == 0.0:
                node = nxt[node]
                continue
            hl = rec[node, _R_HL]
            ox = abs(xi - rec[node, 4])
            oy = abs(yi - rec[node, 5])
            oz = abs(zi - rec[node, 6])
            dx = xi - rec[node, 0]
            dy = yi - rec[node, 1]
            dz = zi - rec[node, 2]
            r2 = dx * dx + dy * dy + dz * dz
            if ox < hl and oy < hl and oz < hl:
                opened = True                       # box guard
            else:
                opened = rec[node, _R_L2] > theta2 * r2
            if not opened:
                # softening guard on the distance to the cell: accepted stars are at r >= H_j
                hs = hl * _HALF_OVER_HL
                b = max(ox - hs, 0.0)
                b2 = b * b
                b = max(oy - hs, 0.0)
                b2 += b * b
                b = max(oz - hs, 0.0)
                b2 += b * b
                se = rec[node, _R_EPS]
                opened = b2 < se * se
            if not opened:
                c = Ln / r2
                if inv_lam > 0.0:
                    c *= np.exp(-np.sqrt(r2) * inv_lam)
                s += c
                n_node += 1
                node = nxt[node]
            elif leaf[node]:
                for j in range(start[node], end[node]):
                    s += _star_term(xi, yi, zi, x[j], y[j], z[j], lum[j], eps[j], inv_lam)
                n_part += end[node] - start[node]
                node = nxt[node]
            else:
                node += 1
        out[i] = s
        counts[i, 0] = n_node
        counts[i, 1] = n_part
    return 0


# --- input checks ---------------------------------------------------------------------------
def _positions(pos, name: str, what: str) -> np.ndarray:
    try:
        x = np.ascontiguousarray(pos, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (N, 3) array of numbers [kpc]") from None
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3) [kpc]; got {x.shape}")
    if np.isfinite(x.sum()):      # fast path: a NaN or inf makes the sum non-finite
        return x
    bad = ~np.isfinite(x).all(axis=1)
    if bad.any():
        raise ValueError(f"{name} of {what} {indices_text(np.flatnonzero(bad))} are NaN or "
                         "infinite; remove those particles or fix their coordinates")
    return x


def _per_star(values, n: int, name: str, unit: str, positive: bool) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers [{unit}]; got {values!r}") from None
    if v.ndim == 0:
        x = float(v)
        if not (np.isfinite(x) and (x > 0.0 if positive else x >= 0.0)):
            need = "> 0" if positive else ">= 0"
            raise ValueError(f"{name} must be finite and {need} [{unit}]; got {values!r}")
        v = np.full(n, x)
    if v.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), one per star of "
                         f"star_pos; got {v.shape}")
    bad = ~np.isfinite(v)
    if bad.any():
        raise ValueError(f"{name} of stars {indices_text(np.flatnonzero(bad))} are NaN or "
                         f"infinite; give every star a finite {name} [{unit}]")
    bad = (v <= 0.0) if positive else (v < 0.0)
    if bad.any():
        need = "> 0" if positive else ">= 0"
        raise ValueError(f"{name} of stars {indices_text(np.flatnonzero(bad))} are not "
                         f"{need} (min {v.min():g}); give every star a {name} {need} [{unit}]")
    return np.ascontiguousarray(v)


def _positive(value, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number [{unit}]; got {value!r}")
    v = float(value)
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0 [{unit}]; got {value!r}")
    return v


# --- the field ------------------------------------------------------------------------------
def _absorption(absorption_length) -> float:
    if absorption_length is None:
        return 0.0
    try:
        return 1.0 / _positive(absorption_length, "absorption_length", "kpc")
    except ValueError as err:
        raise ValueError(f"{err}; pass None for no absorption") from None


class StarTree:
    """The stars' oct-tree for the "tree" method, kept between calls: hydro.gravity.Tree with
    the luminosities as masses (each node's luminosity, luminosity-weighted centre, cell and
    largest softening). ``refresh`` moves it to new positions and luminosities (the stars
    drift and age between substeps) with the same topology, for about 1/6 of a build; the
    refreshed cells are the bounding cubes of their stars and the Barnes-Hut length is
    max(the built side, that cube's side), as in the gravity walk (hydro.gravity.tree), so
    the field stays as accurate as a new tree's (tests/test_stars.py)."""

    def __init__(self, star_pos, star_lum, softening, leaf_size: int = 8):
        stars = _positions(star_pos, "star_pos", "stars")
        m = stars.shape[0]
        if isinstance(leaf_size, bool) or not isinstance(leaf_size, numbers.Integral) \
                or leaf_size < 1:
            raise ValueError(f"leaf_size must be an integer >= 1; got {leaf_size!r}")
        lum = _per_star(star_lum, m, "star_lum", "erg/s", positive=False)
        eps = _per_star(softening, m, "softening", "kpc", positive=True)
        self.n = m
        self.tree = Tree(stars, lum, eps, leaf_size=int(leaf_size)) if m else None
        self._records()

    def refresh(self, star_pos, star_lum, softening=None):
        """The same stars at new positions [kpc] with new luminosities [erg/s] (and
        softenings [kpc], if given). Returns self."""
        stars = _positions(star_pos, "star_pos", "stars")
        if stars.shape[0] != self.n:
            raise ValueError(f"refresh needs the tree's {self.n} stars; got {stars.shape[0]} "
                             "(build a new StarTree when stars are added or removed)")
        if self.n:
            lum = _per_star(star_lum, self.n, "star_lum", "erg/s", positive=False)
            eps = (None if softening is None else
                   _per_star(softening, self.n, "softening", "kpc", positive=True))
            self.tree.refresh(stars, eps, mass=lum)
            self._records()
        return self

    def _records(self):
        t = self.tree
        self.lum_max = float(t.m.max()) if t is not None else 0.0
        if t is None:
            return
        rec = np.empty((t.n_nodes, 10))
        rec[:, _R_COM:_R_COM + 3] = t.com.T
        rec[:, _R_L] = t.mass
        rec[:, _R_CEN:_R_CEN + 3] = t.centre.T
        rec[:, _R_HL] = 0.6 * t.side
        rec[:, _R_L2] = t.size * t.size
        rec[:, _R_EPS] = t.eps_max
        self._rec = rec

    def field(self, gas_pos, theta: float = 0.5, absorption_length: float | None = None,
              n_threads: int | None = None, return_interactions: bool = False):
        """G0 [Habing] at the gas positions [kpc] (fuv_field's "tree" method)."""
        gas = _positions(gas_pos, "gas_pos", "gas particles")
        theta = _positive(theta, "theta", "dimensionless, e.g. 0.5")
        inv_lam = _absorption(absorption_length)
        n = gas.shape[0]
        out = np.zeros(n)
        counts = np.zeros((n, 2), np.int64)
        if n > 0 and self.lum_max > 0.0:
            t = self.tree
            gx, gy, gz = (np.ascontiguousarray(gas[:, a]) for a in range(3))
            # walk the gas in Morton order of its own bounding cube (locality only: every
            # target's sum is independent of the order)
            lo = gas.min(axis=0)
            side = float((gas.max(axis=0) - lo).max())
            side = side * (1.0 + 1e-9) if side > 0 else 1.0
            order = np.argsort(morton_keys(gas, lo, np.full(3, side)), kind="stable")
            parallel.run(_tree_range, n, order, gx, gy, gz, t.x, t.y, t.z, t.m, t.eps,
                         t.next, t.leaf, t.start, t.end, self._rec, theta * theta, inv_lam,
                         out, counts, n_threads=n_threads)
        out *= _TO_G0
        if return_interactions:
            return out, counts
        return out


def fuv_field(gas_pos, star_pos, star_lum, softening, theta: float = 0.5,
              method: str = "tree", absorption_length: float | None = None,
              leaf_size: int = 8, n_threads: int | None = None,
              return_interactions: bool = False):
    """G0 [Habing, 1.6e-3 erg cm^-2 s^-1] at each gas particle from the star particles.

    gas_pos (N, 3) and star_pos (M, 3) [kpc]; star_lum (M,) FUV luminosities >= 0 [erg s^-1]
    (the natal ramp included, e.g. m natal_fraction(a) ssp(Z).fuv(a)); softening scalar or
    (M,) > 0 [kpc], the radius beyond which a star's 1/r^2 is exact (module docstring);
    theta: Barnes-Hut opening angle (tree); method "tree" (a new StarTree) or "direct";
    absorption_length lambda [kpc] or None (no absorption): each contribution times
    exp(-r / lambda), with r the distance to the node's centre for accepted nodes.
    Returns G0 (N,), and with ``return_interactions`` (method "tree") also (N, 2) counts of
    accepted nodes and of star terms per gas particle. No stars: G0 = 0.
    """
    if method not in ("tree", "direct"):
        raise ValueError(f"method must be 'tree' or 'direct'; got {method!r}")
    if method == "tree":
        _positions(gas_pos, "gas_pos", "gas particles")     # gas errors before star errors
        return StarTree(star_pos, star_lum, softening, leaf_size).field(
            gas_pos, theta, absorption_length, n_threads, return_interactions)
    gas = _positions(gas_pos, "gas_pos", "gas particles")
    stars = _positions(star_pos, "star_pos", "stars")
    m = stars.shape[0]
    lum = _per_star(star_lum, m, "star_lum", "erg/s", positive=False)
    eps = _per_star(softening, m, "softening", "kpc", positive=True)
    _positive(theta, "theta", "dimensionless, e.g. 0.5")
    inv_lam = _absorption(absorption_length)
    if isinstance(leaf_size, bool) or not isinstance(leaf_size, numbers.Integral) or leaf_size < 1:
        raise ValueError(f"leaf_size must be an integer >= 1; got {leaf_size!r}")
    n = gas.shape[0]
    out = np.zeros(n)
    if n > 0 and m > 0 and lum.max() > 0.0:
        gx, gy, gz = (np.ascontiguousarray(gas[:, a]) for a in range(3))
        parallel.run(_direct_range, n, gx, gy, gz,
                     *(np.ascontiguousarray(stars[:, a]) for a in range(3)), lum, eps,
                     inv_lam, out, n_threads=n_threads)
    out *= _TO_G0
    if return_interactions:
        return out, np.zeros((n, 2), np.int64)
    return out
