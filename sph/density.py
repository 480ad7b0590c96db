"""SPH density estimates at the particles.

- gather form (seed eq. 2.3): rho_i = sum_j m_j W(r_ij, h_i), the particle itself included,
  with h_i from the Springel-Hernquist constraint with floor (eq. 2.6, sph.smoothing),
  c_D (2 h_i)^D (rho_i + rho_tilde) = N_nb M_i with M_i = the mean mass m_bar
  (``mass_form="mean"``, the seed's printed form, the default) or m_i (``"own"``); the same
  for equal masses. "own" stays local where masses differ region by region (a heavy blob in
  a light background); "mean" is the one under which a fine mixture of masses settles into
  a uniform density (the star-formation case): see sph.smoothing and the README;
- the Hernquist & Katz (1989) symmetrised form used in the seed's DTFE comparison (eq. 7.2):
  rho_i = 1/2 sum_j m_j (W(r_ij, h_i) + W(r_ij, h_j)), with the same h;
- the grad-h factor (eq. 2.8) f_i = (1 + h_i / (D (rho_i + rho_tilde)) d rho_i / d h_i)^-1,
  which the Springel-Hernquist equation of motion (eq. 2.7) needs.

``density`` returns (rho, h); ``estimate`` returns everything a hydro step needs (rho, h, f,
drho/dh, the gather neighbour lists, solver diagnostics) and accepts the previous step's h as
a starting guess, so that a step costs one neighbour gather and one or two Newton iterations:
the gather lists are cut from the candidates the h solve already holds and the symmetric pairs
are derived from them (sph.neighbours.pairs_from_gather), so one tree walk serves the density,
the SPH Jacobian and the viscosity pairs (about 30 % faster than separate walks at N = 64000).

Individual time steps: ``estimate(..., h_guess=h, active=A)`` solves h, rho, drho/dh and f for
the particles in A only (the others keep h_guess and enter as neighbours), at the cost of the
tree build plus work proportional to |A|, with results bit-identical to the full call's for A;
its pairs are all pairs touching A, including the scatter pairs that only an inactive
particle's support closes (see experiments/bench_sph_active.py for the measured cost).

Input checks go through dtfe.validate, so SPH and DTFE reject bad input with the same
messages: coincident positions (found exactly, before the tree is built; the h solve's
zero-distance candidates remain as a backstop) and sets spanning fewer than D dimensions,
whose "density" in D dimensions has no meaning (a plane of particles in 3D has a surface
density; the kernel sum would return a number that depends on N_nb).
Translation: the tree and the kernel sums use only separations x_i - x_j (and positions
relative to the bounding box for the Morton keys), so translating an open set changes
nothing but round-off of those differences.
Units: positions and h in one length unit, masses in one mass unit, rho in mass / length^D.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit

from dtfe import extent, validate

from . import parallel, smoothing
from . import tree as _tree
from .kernel import SUPPORT, kernel, kernel_dh
from .neighbours import (Neighbours, Pairs, buffers, check_support, from_solve, group,
                         leaf_max, pairs_from_gather, support_radii)



@dataclass
class Estimate:
    """Result of :func:`estimate`; arrays in the caller's particle order.

    rho        gather density, eq. 2.3 (the density in the constraint eq. 2.6)
    h          smoothing lengths (kernel support 2h), solving eq. 2.6
    f          grad-h factor of eq. 2.8
    drho_dh    d rho_i / d h_i at fixed positions
    rho_sym    symmetrised density, eq. 7.2 (None unless asked for)
    neighbours gather lists (r_ij < 2 h_i, j != i) with separations (None unless asked for)
    pairs      pairs i < j with r_ij < 2 max(h_i, h_j) with separations (None unless asked for)
    residual   phi_i / (N_nb M_i), the relative constraint residual (M_i = m_i or m_bar)
    iterations constraint evaluations (Newton or bisection steps) per particle
    gathers    neighbour gathers per particle (1 unless the first search radius was short)
    converged  False where h was capped (see sph.smoothing) or the iteration cap was hit
    active     None (every particle solved) or the boolean mask of the solved particles; the
               others have h = h_guess, rho, f, drho_dh, residual NaN, iterations and
               gathers 0, converged True, empty gather rows (see :func:`estimate`)
    mass_form  the constraint's mass form, "own" (N_nb m_i) or "mean" (N_nb m_bar)
    tree       the sph.tree.Tree of the positions (for searches near other points, e.g.
               sph.points.estimate_in_tree)
    """
    rho: np.ndarray
    h: np.ndarray
    f: np.ndarray
    drho_dh: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    gathers: np.ndarray
    converged: np.ndarray
    n_neighbours: float
    rho_floor: float
    box: np.ndarray | None
    rho_sym: np.ndarray | None = None
    neighbours: Neighbours | None = None
    pairs: Pairs | None = None
    active: np.ndarray | None = None
    mass_form: str = "mean"
    tree: object = None

    @property
    def n_unconverged(self) -> int:
        return int((~self.converged).sum())

    @property
    def max_residual(self) -> float:
        """Largest relative constraint residual among the converged (active) particles."""
        ok = self.converged if self.active is None else self.converged & self.active
        r = np.abs(self.residual[ok])
        return float(r.max()) if r.size else 0.0


# ---------------------------------------------------------------------------- kernel sums
@njit(nogil=True, cache=True)
def _sums(l0, l1, tree, mass, h, H, node_H, symmetric, rho, drho):
    """Per row of leaves l0..l1: the gather rho and drho/dh at fixed h (symmetric=False), or
    the symmetrised rho of eq. 7.2."""
    pos, perm, start, end, leaves = tree.pos, tree.perm, tree.start, tree.end, tree.leaves
    ndim = pos.shape[1]
    reach = node_H[0] if symmetric else 0.0
    stack = np.empty(_tree._STACK, dtype=np.int64)
    rows, cpos, d2 = buffers(256, ndim)
    for li in range(l0, l1):
        leaf = leaves[li]
        R = leaf_max(tree, leaf, H)
        cnt, rows, cpos, d2 = group(tree, leaf, R, H, node_H, symmetric, stack, rows, cpos, d2)
        wr = _tree.group_needs_wrap(tree, leaf, max(R, reach))
        for t in range(start[leaf], end[leaf]):
            r = perm[t]
            _tree.member_distance2(tree, pos[r], cpos, cnt, wr, d2)
            s, ds = 0.0, 0.0
            for k in range(cnt):
                j = rows[k]
                rr = np.sqrt(d2[k])
                if symmetric:
                    s += 0.5 * mass[j] * (kernel(rr, h[r], ndim) + kernel(rr, h[j], ndim))
                else:
                    s += mass[j] * kernel(rr, h[r], ndim)
                    ds += mass[j] * kernel_dh(rr, h[r], ndim)
            rho[r] = s
            drho[r] = ds


def _kernel_sums(t, mass_rows, h_rows, symmetric, n_threads=None):
    n = h_rows.size
    H = SUPPORT * h_rows
    node_H = _tree.node_max(t, H) if symmetric else H
    rho, drho = np.zeros(n), np.zeros(n)
    parallel.run(_sums, t.leaves.size, t, mass_rows, h_rows, H, node_H, symmetric, rho, drho,
                 n_threads=n_threads)
    return rho, drho


def _to_input(t, a):
    out = np.empty_like(a)
    out[t.row_orig] = a
    return out


def _prepare(positions, masses, box, h=None):
    x, m, b = validate.particle_set(positions, masses, box)
    if m is None:
        raise ValueError("masses are required for a density")
    if h is None:
        return x, m, b, None
    H = support_radii(h, len(x))
    check_support(H, b)
    return x, m, b, H / SUPPORT


def kernel_density(positions, masses, h, box=None, threads=None):
    """Gather density at fixed smoothing lengths (eq. 2.3) and its derivative d rho_i / d h_i.

    No constraint is solved: this is the kernel sum for the h given (scalar or (N,)).
    Returns (rho, drho_dh).
    """
    x, m, b, h = _prepare(positions, masses, box, h)
    t = _tree.build(x, b)
    rho, drho = _kernel_sums(t, m[t.row_orig], h[t.row_orig], False, threads)
    return _to_input(t, rho), _to_input(t, drho)


def symmetrized_density(positions, masses, h, box=None, threads=None):
    """Hernquist & Katz symmetrised density (eq. 7.2) at fixed smoothing lengths."""
    x, m, b, h = _prepare(positions, masses, box, h)
    t = _tree.build(x, b)
    rho, _ = _kernel_sums(t, m[t.row_orig], h[t.row_orig], True, threads)
    return _to_input(t, rho)


# ---------------------------------------------------------------------------- with eq. 2.6
MASS_FORMS = ("own", "mean")


def check_mass_form(mass_form) -> str:
    """The constraint's mass form, "own" or "mean" (ValueError naming both otherwise)."""
    if not isinstance(mass_form, str) or mass_form not in MASS_FORMS:
        raise ValueError(f"mass_form must be one of {', '.join(repr(f) for f in MASS_FORMS)}"
                         f"; got {mass_form!r}")
    return mass_form


def constraint_mass(m, mass_form: str):
    """The mass of eq. 2.6's right-hand side per particle, before the factor N_nb: m_i for
    "own", the mean mass m_bar for "mean" (a scalar, exactly the seed's m.mean())."""
    return m if mass_form == "own" else m.mean()


def _check_parameters(n_neighbours, rho_floor, m, ndim, mass_form):
    if not (np.isfinite(n_neighbours) and n_neighbours > 0):
        raise ValueError(f"n_neighbours must be finite and positive; got {n_neighbours}")
    if not (np.isfinite(rho_floor) and rho_floor >= 0):
        raise ValueError(f"rho_floor must be finite and >= 0; got {rho_floor}")
    # the particle's own term c_D (2h)^D m_i W(0, h) = self_term m_i against N_nb m_ref
    need = smoothing.self_term(ndim) * m / constraint_mass(m, mass_form)
    bad = need >= n_neighbours
    if bad.any():
        ref = "m_i" if mass_form == "own" else "m_bar"
        raise ValueError(
            f"n_neighbours = {n_neighbours} is too small for particles "
            f"{validate.indices_text(np.flatnonzero(bad))}: their own mass alone fills the "
            f"constraint (eq. 2.6 needs n_neighbours > {smoothing.self_term(ndim):.4g} m_i / "
            f"{ref}, here up to {need.max():.4g}); raise n_neighbours"
            + (" or use mass_form='own'" if mass_form == "mean" else ""))


def estimate(positions, masses, n_neighbours: float = 50, box=None, rho_floor: float = 0.0,
             h_guess=None, symmetrized: bool = False, neighbours: bool = True,
             pairs: bool = False, tol: float = 1e-13, max_iter: int = 100, sort: bool = True,
             leaf_size: int = 12, threads: int | None = None, active=None,
             mass_form: str = "mean", reuse=None) -> Estimate:
    """SPH density with adaptive smoothing lengths (seed eqs. 2.3, 2.6, 2.8, 7.2).

    Parameters
    ----------
    positions : (N, D) array, D = 2 or 3; masses : (N,) or scalar, positive (may differ).
    n_neighbours : N_nb of eq. 2.6 (neighbours inside the support 2h for a uniform set of
        equal masses; with "own", N_nb m_i / m_local among particles of mean mass m_local).
    box : None (open set) or the periodic side lengths (scalar for a cube); positions in [0, L).
    rho_floor : the seed's rho_tilde (mass / length^D); caps h for isolated particles.
    h_guess : None or (N,) starting smoothing lengths, e.g. the previous time step's.
    symmetrized : also compute the Hernquist-Katz density (eq. 7.2) as ``rho_sym``.
    neighbours : also return the gather lists (CSR) with separations.
    pairs : also return the symmetric pairs (as sph.pairs) with separations.
    tol : relative constraint residual |phi_i| / (N_nb M_i) to stop at.
    max_iter : cap on constraint evaluations per particle.
    sort, leaf_size : tree options (sph.tree); results do not depend on them beyond round-off.
    threads : worker threads (default: numba's thread count); results do not depend on it.
    active : None (solve every particle) or the targets of an individual-time-step substep,
        an index array or an (N,) boolean mask; needs ``h_guess`` (see below).
    mass_form : "mean" (default) or "own": the mass M_i on the right of eq. 2.6,
        c_D (2 h_i)^D (rho_i + rho_tilde) = N_nb M_i, is the particle's own m_i or the mean
        mass m_bar (the seed's printed form). Identical equations for equal masses (bit for
        bit when the float mean equals m_i, otherwise within the solver tolerance). With
        "own" the floor's cap H_max = (N_nb m_i / (c_D rho_tilde))^(1/D), the residual and
        the check n_neighbours > 32/3 m_i / M_i are per particle; f_i (eq. 2.8) has the same
        form in both (M_i does not depend on positions). See sph.smoothing.
    reuse : None (build a tree) or the ``tree`` of an earlier estimate of the same particles
        in the same box (e.g. the last substep's): its topology is kept and its node boxes
        refit at these positions (sph.tree.refit, no sort). Results equal those with a new
        tree to round-off (the sums follow the tree's order); the searches slow down as the
        particles drift from the order of its build, so the caller builds anew from time
        to time (hydro.estimators.sph_estimator does after 0.5 N active updates).

    Active subset. With ``active`` = A, h_i (eq. 2.6), rho_i (eq. 2.3), d rho_i / d h_i and
    f_i (eq. 2.8) are solved for i in A only; every particle's position and mass still enter
    the sums as a neighbour. The inactive particles keep h_j = h_guess[j] (their current h)
    and get rho, f, drho_dh and residual NaN (the caller holds their last values; NaN keeps
    a stale value from passing for a new one), iterations = gathers = 0, converged True.
    The active particles' results equal those of the full call with the same positions,
    masses and h_guess bit for bit: each leaf's search radius is still set by all its
    members' h_guess, and the candidates come in the same order with the same arithmetic.
    ``neighbours``: the gather lists of the active particles (empty rows for the others).
    ``pairs``: every pair i < j with i or j in A and r_ij < 2 max(h_i, h_j), h of an
    inactive particle being its h_guess: the pairs in the active particles' gather lists
    and the scatter pairs (inactive j with 2 h_i <= r_ij < 2 h_j, found in the same tree
    walk, bounded by the tree nodes' largest inactive support), the latter after the former.
    Cost: the tree build plus work proportional to |A| (leaves without an active member are
    skipped; a leaf with few active members walks the tree per member, see
    sph.smoothing.ALONE_AT_MOST). Only active particles are checked for duplicate positions.
    ``symmetrized`` is not available with ``active``. An all-true mask is the full call (and
    its result has ``active`` None); an empty one returns the inputs with no work but the
    tree build. Units as for the full call; the gather lists' and pairs' dx, r in length.
    """
    check_mass_form(mass_form)
    x, m, b, _ = _prepare(positions, masses, box)
    validate.check_distinct(x)
    validate.check_full_dimensional(x, b)
    n, ndim = x.shape
    _check_parameters(float(n_neighbours), float(rho_floor), m, ndim, mass_form)
    act = None if active is None else _active_mask(active, n)
    if act is not None:
        if h_guess is None:
            raise ValueError("active needs h_guess: the inactive particles' current smoothing "
                             "lengths (and the active ones' starting guesses)")
        if symmetrized:
            raise ValueError("symmetrized=True is not available with active")
        H_in = support_radii(h_guess, n)
        check_support(np.where(act, 0.0, H_in), b)
        if act.all():
            act = None
    # the constraint's mass N_nb m_i ("own") or N_nb m_bar ("mean"); the caps and the start
    # are computed for a reference Mr (the heaviest particle's, or the mean one) and scaled
    # per particle by (Mr_i / Mr_ref)^(1/D), which is exactly 1 when all Mr are equal
    cvol = smoothing.volume_constant(ndim)
    if reuse is None:
        t = _tree.build(x, b, leaf_size=leaf_size, sort=sort)
    else:
        if not (np.array_equal(reuse.box, np.full(ndim, np.inf) if b is None else b)):
            raise ValueError("reuse: the tree was built for another box; build a new one")
        t = _tree.refit(reuse, x)
    if mass_form == "mean":
        Mr = float(m.mean() * n_neighbours)
        Mr_rows, scale = Mr, 1.0
    else:
        Mr = float(m.max() * n_neighbours)
        Mr_rows = m[t.row_orig] * float(n_neighbours)
        scale = (Mr_rows / Mr) ** (1.0 / ndim)

    # search radius caps: the floor's H_max, the minimum image, the open set's extent
    floor_cap = np.inf
    if rho_floor > 0:
        floor_cap = (Mr / (cvol * rho_floor)) ** (1.0 / ndim) * (1.0 + 1e-9)
    if b is not None:
        geo_cap = 0.5 * b.min()
        volume = float(np.prod(b))
    else:
        lo, hi = extent.bounds(x)
        ext = hi - lo
        geo_cap = SUPPORT * float(np.sqrt((ext ** 2).sum()))
        volume = float(np.prod(ext))    # > 0: the set spans D dimensions (checked above)
    R_cap = np.minimum(floor_cap * scale, geo_cap)
    h_start = 0.5 * (Mr / (cvol * m.sum() / volume)) ** (1.0 / ndim)
    h_start = np.minimum(h_start * scale, R_cap / SUPPORT)

    if h_guess is None:
        hg, margin = np.empty(0), 1.15
    else:
        hg = support_radii(h_guess, n)[t.row_orig] / SUPPORT
        margin = 1.05
    emit = neighbours or pairs
    act_rows = H_sc = None
    if act is not None:
        act_rows = act[t.row_orig]
        if pairs:
            H_sc = np.where(act_rows, 0.0, SUPPORT * hg)
    h, rho, drho, resid, evals, gathers, status, dup, *lists = smoothing.solve(
        t, m[t.row_orig], hg, Mr_rows, float(rho_floor), R_cap, h_start, margin, float(tol),
        int(max_iter), threads, emit=emit, active=act_rows, H_scatter=H_sc)
    if dup.any():
        rows = np.flatnonzero(dup)
        same = np.array(smoothing.coincident(t, rows), dtype=np.int64).reshape(-1, 2)
        same = np.sort(t.row_orig[same], axis=1)
        validate.raise_duplicates(np.unique(same, axis=0))

    # rows to report: all, or the active ones (the solve leaves the others unset)
    sel = slice(None) if act_rows is None else np.flatnonzero(act_rows)
    hs, rhos, drhos, st = h[sel], rho[sel], drho[sel], status[sel]
    f = 1.0 / (1.0 + hs / (ndim * (rhos + rho_floor)) * drhos)
    # a capped h no longer follows the constraint: it is a constant, so the grad-h factor is 1
    # (without this, forces at the cap are not the gradient of the thermal energy)
    f[st == smoothing.CAPPED] = 1.0
    if act_rows is None:
        def put(a, _):
            return _to_input(t, a)
    else:   # only the active rows are copied out (O(|A|) beyond the fill)
        oa = t.row_orig[sel]

        def put(a, fill):
            out = np.full(n, fill, dtype=a.dtype) if np.ndim(fill) == 0 else fill.copy()
            out[oa] = a
            return out
    res = Estimate(rho=put(rhos, np.nan), h=put(hs, np.asarray(h_guess, dtype=np.float64)),
                   f=put(f, np.nan), drho_dh=put(drhos, np.nan),
                   residual=put(resid[sel], np.nan), iterations=put(evals[sel], 0),
                   gathers=put(gathers[sel], 0), converged=put(st == smoothing.CONVERGED, True),
                   n_neighbours=float(n_neighbours), rho_floor=float(rho_floor), box=b,
                   active=act, mass_form=mass_form, tree=t)
    if symmetrized:
        res.rho_sym = _to_input(t, _kernel_sums(t, m[t.row_orig], h, True, threads)[0])
    if emit:    # the gather lists come with the h solve; the pairs follow from them
        nb = from_solve(t, lists[0], threads)
        res.neighbours = nb if neighbours else None
        if pairs and act is None:
            res.pairs = pairs_from_gather(nb, SUPPORT * res.h, threads)
        elif pairs:
            # an inactive row is empty, so its H is 0: no pair is left to its row
            res.pairs = pairs_from_gather(nb, np.where(act, SUPPORT * res.h, 0.0), threads,
                                          scatter=(t, lists[1]))
    return res


def _active_mask(active, n):
    """(N,) boolean mask from an index array or a boolean mask."""
    mask = np.zeros(n, dtype=bool)
    mask[validate.as_indices(active, n, "active")] = True
    return mask


def density(positions, masses, n_neighbours: float = 50, box=None, rho_floor: float = 0.0,
            symmetrized: bool = False, threads: int | None = None, mass_form: str = "mean"):
    """SPH density at the particles and their smoothing lengths, (rho, h).

    rho is the gather density of seed eq. 2.3 with h_i solving the Springel-Hernquist
    constraint with floor rho_floor (= the seed's rho_tilde, eq. 2.6, kernel support 2h
    holding n_neighbours neighbours, n_neighbours m_i of mass with ``mass_form="own"``, or
    n_neighbours m_bar with "mean", see :func:`estimate`); with ``symmetrized=True`` it is the
    Hernquist & Katz form of eq. 7.2 with the same h. Warns (RuntimeWarning) if some h did
    not converge.
    """
    est = estimate(positions, masses, n_neighbours=n_neighbours, box=box, rho_floor=rho_floor,
                   symmetrized=symmetrized, neighbours=False, threads=threads,
                   mass_form=mass_form)
    if est.n_unconverged:
        warnings.warn(f"{est.n_unconverged} smoothing lengths did not converge (capped at the "
                      "search limit, see sph.smoothing); set rho_floor > 0 for isolated "
                      "particles", RuntimeWarning, stacklevel=2)
    return (est.rho_sym if symmetrized else est.rho), est.h
