"""DTFE versus SPH densities of one particle set: the seed's Figs. 7.1 and 7.2 (ch. 7.3).

Input: the gas particles of an HDF5 snapshot (``--snapshot PATH``, GADGET layout, e.g. the
two-phase ISM box at 15 Myr; its periodic box and code units, kpc, are used as they are), or by
default a generated multiphase-like "web" field with a known density (see below).

Densities at the particles:

- rho_SPH: the Hernquist & Katz (1989) symmetrised kernel sum of seed eq. 7.2,
  rho_i = 1/2 sum_j m_j (W(r_ij, h_i) + W(r_ij, h_j)), M4 spline (support 2h), with h_i
  from the Springel-Hernquist constraint (4 pi/3) (2 h_i)^3 rho_i = m_bar N_nb (seed eq. 2.6,
  no floor here; seed ch. 7.2.1 uses N_nb ~ 40; ``--n-nb``) via sph.estimate(symmetrized=True);
- rho_DTFE = 4 m_i / W_i (seed eq. 7.4), W_i the contiguous Voronoi volume (eq. 7.3) of the
  periodic Delaunay tessellation (dtfe.Tessellation(box=...).density).

Units: those of the input. For the web field and the ISM scenes (code units) lengths are kpc,
masses Msun and densities Msun kpc^-3 (1 Msun kpc^-3 = 6.77e-32 g cm^-3); the figures and the
JSON use rho/<rho>, <rho> = total mass / box volume, which is unit-free.

Fig. 7.1 (fig7_1.png): particles in a slice of width L/120 (the seed's 0.005 of 0.6 kpc);
SPH and DTFE density maps in the zero-thickness mid-plane of that slice (log colour, same
limits: SPH scatter interpolant sum_j m_j W(x - x_j, h_j), DTFE linear interpolation in the
Delaunay cells, eq. 7.5); rho_DTFE/rho_SPH versus rho_SPH/<rho> for every particle.

Fig. 7.2 (fig7_2.png): the same scatter with the four sectors, the particles in a slice of
width L/15 (0.04 of 0.6 kpc), and the particles of each sector in that slice. Sectors, as the
seed's list defines them (x = rho_SPH/<rho>):

    1  x < 1                         low density
    2  1 <= x < 10, DTFE < SPH       medium density, DTFE below SPH
    3  1 <= x < 10, DTFE >= SPH      medium density, DTFE above SPH
    4  x >= 10                       high density (the seed: "DTFE >~ SPH" there; we do not
                                     cut on the ratio and report the fraction with DTFE > SPH)

Note on the seed: its list (ch. 7.3) puts DTFE < SPH in sector 2 and DTFE > SPH in sector 3,
but its discussion then says "sector 2, in which the DTFE estimates are larger than those of
SPH, ... the inner parts of the filaments and walls" and "the higher values for the SPH ...
in sector 3 ... the outer realms". The two texts contradict each other. We keep the list's
definitions and state the physical claim by the criterion itself: where DTFE > SPH (here
sector 3) should be the interiors of filaments and sheets, where DTFE < SPH (here sector 2)
their peripheries. For the web field the script tests that claim with the true density: the
sign of the Laplacian of rho_true (negative inside a ridge, positive on its flanks; a kernel
sum is rho + O(h^2) Laplacian(rho), so SPH is low where it is negative and high where it is
positive), and the true-density errors of both estimators per sector.

JSON (sectors.json): per sector count, fraction, median rho_DTFE/rho_SPH, median
rho_SPH/<rho>, fraction with DTFE > SPH; for the web field also the medians of rho/rho_true,
p90 |log10(rho/rho_true)| of both, ``fraction_laplacian_true_negative`` (the share of the
sector's particles inside a ridge, Laplacian(rho_true) < 0) and the dominant components.

The web field (unit torus scaled to L = 0.6 kpc, mean n_H = 0.3 cm^-3 with the solar H/He/metal
mass per hydrogen nucleus of hydro.ism (1.36 m_H), i.e. <rho> = 1.008e7 Msun kpc^-3, the same
mean density and box as the two-phase-box scenes; masses in Msun, lengths in kpc):

- background: uniform, 32768 particles (41 % of the mass, rho = 0.41 <rho>);
- 3 Gaussian sheets of 8192 particles each (sigma 0.008-0.012 L; normals x, y and the lattice
  diagonal (1,0,1)); peak 2.9-4.1 <rho>, contrast ~7-10 over the background;
- 4 Gaussian filaments of 4096 particles each (sigma 0.005-0.006 L; along z, x, y and the
  diagonal (1,1,0)); peak 160-330 <rho>, contrast 400-800;
- 12 Gaussian clumps of 512 particles each (sigma 0.0045-0.009 L; half of them within 0.01 L
  of the slice plane z = L/2, some on filaments); peak/background 1.2e3-1e4.

Every structure is periodic (directions are lattice vectors). Sampling (``--sampling``):
"glass" (default) maps a glass per component (hydro.ic.glass, cached in $HYDRO_CACHE_DIR;
copies of one glass are decorrelated by a cube symmetry and a shift) through the Gaussian
inverse CDF along the structure's normal directions, which keeps the glass's low noise but
squeezes the spacing across sheets and filaments (anisotropic, as in experiments/fields.py);
"poisson" draws the same profile at random. N = 79872 (the seed's box had 64000).

Run (outputs under experiments/output/density_comparison/ by default):

    python experiments/density_comparison.py                      # web field, glass sampling
    python experiments/density_comparison.py --sampling poisson
    hydro run two-phase-box-small --set run.t_end="15 Myr" --out runs/tpb-small
    python experiments/density_comparison.py --snapshot runs/tpb-small/snapshot_0015.hdf5

(a snapshot's outputs go to experiments/output/density_comparison/<snapshot file name>/ unless
``--out`` is given). Runtime: ~25 s for the web field (N = 79872) on 2 cores, a few seconds for
an 8000-particle snapshot.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from scipy.special import ndtri  # noqa: E402

import dtfe  # noqa: E402
import sph  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "output", "density_comparison")
SECTOR_COLOURS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green", 4: "tab:red"}
SECTOR_TEXT = {1: r"1: $\rho_{SPH}<\langle\rho\rangle$",
               2: r"2: $1\leq\rho_{SPH}/\langle\rho\rangle<10$, DTFE < SPH",
               3: r"3: $1\leq\rho_{SPH}/\langle\rho\rangle<10$, DTFE $\geq$ SPH",
               4: r"4: $\rho_{SPH}/\langle\rho\rangle\geq 10$"}


# =============================================================================== web field
@dataclass
class Structure:
    """A Gaussian structure in the unit torus: a sheet (1 Gaussian direction), filament (2)
    or clump (3). ``dirs`` are orthonormal vectors (lattice directions), ``periods`` the
    period of the coordinate along each in the torus, ``centre`` a point on the structure."""
    kind: str
    n: int
    centre: np.ndarray
    sigma: float
    dirs: np.ndarray        # (k, 3)
    periods: np.ndarray     # (k,)
    glass: tuple            # (n, seed) of the glass that samples it

    def offsets(self, x):
        """Wrapped coordinates q_k of points x (Q, 3) along the Gaussian directions."""
        q = (x - self.centre) @ self.dirs.T
        return q - np.rint(q / self.periods) * self.periods

    def density(self, x, mass):
        """rho_s = M prod_k P_k G(q_k; sigma) (the invariant directions have measure
        1 / prod_k P_k in the unit torus) and its Laplacian rho_s sum_k (q_k^2/s^2 - 1)/s^2."""
        q = self.offsets(x)
        s = self.sigma
        g = np.exp(-0.5 * (q / s) ** 2) / (np.sqrt(2 * np.pi) * s) * self.periods
        rho = mass * g.prod(axis=1)
        lap = rho * ((q / s) ** 2 - 1).sum(axis=1) / s**2
        return rho, lap

    def map_uniform(self, u):
        """Map a uniform set u (in the unit torus) onto this structure: each Gaussian
        coordinate q in [-P/2, P/2) goes to sigma * Phi^-1(q/P + 1/2), the others stay."""
        x = u.copy()
        q = self.offsets(u)
        p = np.clip(q / self.periods + 0.5, 1e-12, 1 - 1e-12)
        x += (self.sigma * ndtri(p) - q) @ self.dirs
        return np.mod(x, 1.0)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def web_structures():
    """The fixed set of structures of the web field (unit torus; see module docstring)."""
    S = []
    # sheets: normal, point, sigma; the lattice diagonal (1,0,1) has coordinate period 1/sqrt2
    for normal, point, sigma in (((1, 0, 0), (0.28, 0, 0), 0.010),
                                 ((0, 1, 0), (0, 0.72, 0), 0.012),
                                 ((1, 0, 1), (0.80, 0, 0.5), 0.008)):
        nvec = np.asarray(normal, float)
        S.append(Structure("sheet", 8192, np.asarray(point, float), sigma, _unit(nvec)[None],
                           np.array([1.0 / np.linalg.norm(nvec)]), (8192, 11)))
    # filaments: two perpendicular unit vectors, point, sigma
    for e1, e2, point, sigma in ((( 1, 0, 0), (0, 1, 0), (0.62, 0.38, 0), 0.006),    # along z
                                 ((0, 1, 0), (0, 0, 1), (0, 0.45, 0.503), 0.005),    # along x
                                 ((1, 0, 0), (0, 0, 1), (0.28, 0, 0.49), 0.006),     # along y
                                 ((1, -1, 0), (0, 0, 1), (0.1, 0.0, 0.51), 0.005)):  # (1,1,0)
        a, b = np.asarray(e1, float), np.asarray(e2, float)
        S.append(Structure("filament", 4096, np.asarray(point, float), sigma,
                           np.stack([_unit(a), _unit(b)]),
                           np.array([1.0 / np.linalg.norm(a), 1.0 / np.linalg.norm(b)]),
                           (4096, 1)))
    # clumps: 6 near the slice plane z = 0.5 (two of them on filaments), 6 anywhere
    rng = np.random.default_rng(7)
    centres = np.vstack([
        [[0.50, 0.12, 0.502], [0.48, 0.52, 0.497], [0.62, 0.38, 0.505],
         [0.28, 0.85, 0.492], [0.15, 0.30, 0.508], [0.85, 0.65, 0.500]],
        rng.random((6, 3))])
    sigmas = np.exp(rng.uniform(np.log(0.0045), np.log(0.009), 12))
    seeds = (0, 1, 2, 3, 4, 7) * 2
    for c, s, sd in zip(centres, sigmas, seeds):
        S.append(Structure("clump", 512, c, float(s), np.eye(3), np.ones(3), (512, sd)))
    return S


N_BACKGROUND = 32768
BACKGROUND_GLASS = (32768, 11)
L_WEB = 0.6                       # kpc, the seed's box
N_H_MEAN = 0.3                    # cm^-3 of hydrogen


def _cube_symmetry(u, rng):
    """A random symmetry of the periodic unit cube (axis permutation, reflections, shift)."""
    x = u[:, rng.permutation(3)]
    flip = rng.random(3) < 0.5
    x[:, flip] = 1.0 - x[:, flip]
    return np.mod(x + rng.random(3), 1.0)


def web_field(sampling="glass", seed=0):
    """Positions (unit torus), component index (-1 background, k structure) and structures."""
    structures = web_structures()
    rng = np.random.default_rng(seed)

    def uniform(n, glass_key):
        if sampling == "poisson":
            return rng.random((n, 3))
        from hydro.ic import glass
        return _cube_symmetry(glass(glass_key[0], 1.0, seed=glass_key[1]), rng)

    parts = [uniform(N_BACKGROUND, BACKGROUND_GLASS)]
    comp = [np.full(N_BACKGROUND, -1)]
    for k, s in enumerate(structures):
        parts.append(s.map_uniform(uniform(s.n, s.glass)))
        comp.append(np.full(s.n, k))
    x = np.vstack(parts)
    x[x >= 1.0] = 0.0
    return x, np.concatenate(comp), structures


def web_truth(x, structures, n_total):
    """True density (mass 1 in the unit torus), its Laplacian, the dominant component and
    the distance from that component's centre (plane, line or point) in units of its sigma
    (NaN where the background dominates)."""
    rho = np.full(len(x), N_BACKGROUND / n_total)
    lap = np.zeros(len(x))
    best, dom = rho.copy(), np.full(len(x), -1)
    offset = np.full(len(x), np.nan)
    for k, s in enumerate(structures):
        r, l = s.density(x, s.n / n_total)
        rho += r
        lap += l
        take = r > best
        best[take], dom[take] = r[take], k
        offset[take] = np.sqrt((s.offsets(x[take]) ** 2).sum(axis=1)) / s.sigma
    return rho, lap, dom, offset


# =============================================================================== input
def load_input(args):
    """Particles (pos, mass, box (3,), meta, truth or None) from a snapshot or the web field."""
    if args.snapshot:
        from hydro.particles import GAS
        from hydro.snapshot import Snapshot
        snap = Snapshot(args.snapshot)
        if snap.box is None:
            raise SystemExit(f"{args.snapshot}: not a periodic snapshot; this comparison needs "
                             "the periodic box (Header/BoxSize, Periodic = 1)")
        p = snap.particles()
        gas = p.kind == GAS
        box = np.asarray(snap.box, float)
        pos = np.mod(p.pos[gas], box)
        pos[pos >= box] = 0.0
        meta = {"source": os.path.abspath(args.snapshot), "time": snap.time,
                "units": snap.units, "length_unit": "code length (kpc for the ISM scenes)"}
        return pos, p.mass[gas], box, meta, None
    x, comp, structures = web_field(args.sampling, args.seed)
    n = len(x)
    rho_true, lap, dom, offset = web_truth(x, structures, n)
    from hydro.ism import ThermalModel
    from hydro.units import KPC, MSUN
    # mass per hydrogen nucleus of the default (solar) composition, as the ISM scenes use
    rho_mean = float(ThermalModel("D").mass_density(N_H_MEAN)) / MSUN * KPC**3  # Msun/kpc^3
    L = L_WEB
    m_tot = rho_mean * L**3
    meta = {"source": f"web field, {args.sampling} sampling, seed {args.seed}",
            "box_kpc": L, "mean_nH_cm-3": N_H_MEAN, "particle_mass_Msun": m_tot / n,
            "components": {"background": N_BACKGROUND,
                           **{k: int(sum(s.n for s in structures if s.kind == k))
                              for k in ("sheet", "filament", "clump")}},
            "length_unit": "kpc", "mass_unit": "Msun"}
    truth = {"rho": rho_true * m_tot / L**3, "laplacian_sign": np.sign(lap), "dominant": dom,
             "offset_sigma": offset,
             "kinds": ["background"] + [s.kind for s in structures],
             "slice_fn": lambda X: web_truth(X / L, structures, n)[0] * m_tot / L**3}
    return x * L, np.full(n, m_tot / n), np.full(3, L), meta, truth


# =============================================================================== analysis
def sectors(x, ratio):
    """Sector 1-4 of each particle (module docstring), x = rho_SPH/<rho>, ratio = DTFE/SPH."""
    s = np.where(x < 1, 1, np.where(x >= 10, 4, np.where(ratio < 1, 2, 3)))
    return s


def in_slab(pos, box, axis, at, width):
    d = pos[:, axis] - at
    d -= np.rint(d / box[axis]) * box[axis]
    return np.abs(d) < 0.5 * width


def sector_table(sec, x, ratio, truth, rho_sph, rho_dtfe):
    out = {}
    n = len(sec)
    for k in (1, 2, 3, 4):
        sel = sec == k
        row = {"count": int(sel.sum()), "fraction": float(sel.mean())}
        if sel.any():
            row["median_ratio_dtfe_over_sph"] = float(np.median(ratio[sel]))
            row["median_rho_sph_over_mean"] = float(np.median(x[sel]))
            row["fraction_dtfe_above_sph"] = float((ratio[sel] > 1).mean())
            if truth is not None:
                t = truth["rho"][sel]
                row["median_dtfe_over_true"] = float(np.median(rho_dtfe[sel] / t))
                row["median_sph_over_true"] = float(np.median(rho_sph[sel] / t))
                row["p90_abs_log10_dtfe_true"] = float(np.percentile(np.abs(np.log10(rho_dtfe[sel] / t)), 90))
                row["p90_abs_log10_sph_true"] = float(np.percentile(np.abs(np.log10(rho_sph[sel] / t)), 90))
                row["fraction_laplacian_true_negative"] = float(
                    (truth["laplacian_sign"][sel] < 0).mean())
                kinds = np.array(truth["kinds"])[truth["dominant"][sel] + 1]
                row["dominant_component_fractions"] = {
                    kk: float((kinds == kk).mean())
                    for kk in ("background", "sheet", "filament", "clump")}
                # how deep inside its structure a particle sits: |offset| / sigma
                row["median_offset_over_sigma"] = {
                    kk: (float(np.median(truth["offset_sigma"][sel][kinds == kk]))
                         if (kinds == kk).any() else None)
                    for kk in ("sheet", "filament", "clump")}
        out[str(k)] = row
    n2, n3 = out["2"]["count"], out["3"]["count"]
    summary = {"n3_over_n2": (n3 / n2) if n2 else None,
               "n3_over_n2_plus_n3": (n3 / (n2 + n3)) if n2 + n3 else None,
               "n_particles": n}
    return out, summary


# =============================================================================== figures
def _scatter_hist(ax, x, ratio):
    xb = np.logspace(np.log10(max(x.min(), 1e-3)), np.log10(x.max()), 120)
    yb = np.logspace(np.log10(max(ratio.min(), 1e-2)), np.log10(ratio.max()), 100)
    hh = ax.hist2d(x, ratio, bins=[xb, yb], norm=LogNorm(), cmap="Greys", rasterized=True)
    # running median in log bins
    e = np.logspace(np.log10(x.min()), np.log10(x.max()), 25)
    idx = np.digitize(x, e)
    med = [(np.sqrt(e[i - 1] * e[i]), np.median(ratio[idx == i])) for i in range(1, len(e))
           if (idx == i).sum() >= 20]
    if med:
        mx, my = np.array(med).T
        ax.plot(mx, my, "-", color="tab:purple", lw=1.5, label="running median")
    ax.axhline(1, color="k", lw=0.6, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\rho_{\rm SPH}/\langle\rho\rangle$")
    ax.set_ylabel(r"$\rho_{\rm DTFE}/\rho_{\rm SPH}$")
    return hh


def _sector_lines(ax, ylim):
    ax.axvline(1, color="k", lw=1)
    ax.axvline(10, color="k", lw=1)
    ax.plot([1, 10], [1, 1], color="k", lw=1)
    lo, hi = ylim
    x0, x1 = ax.get_xlim()
    # labels at the geometric centres of the sectors' visible parts
    for k, (xx, yy) in {1: (np.sqrt(x0), 1.0), 2: (3.2, np.sqrt(lo)), 3: (3.2, np.sqrt(hi)),
                        4: (np.sqrt(10 * x1), 1.0)}.items():
        ax.text(xx, yy, str(k), fontsize=15, weight="bold", color=SECTOR_COLOURS[k],
                ha="center", va="center",
                bbox=dict(boxstyle="circle", fc="white", ec=SECTOR_COLOURS[k]))


def _slab_axes(ax, box, axes2, unit):
    ax.set_xlim(0, box[axes2[0]])
    ax.set_ylim(0, box[axes2[1]])
    ax.set_aspect("equal")
    names = "xyz"
    ax.set_xlabel(f"{names[axes2[0]]} [{unit}]")
    ax.set_ylabel(f"{names[axes2[1]]} [{unit}]")


def figure_7_1(path, pos, box, axis, at, width, maps, extent, x, ratio, unit, lims):
    others = [a for a in range(3) if a != axis]
    fig, axs = plt.subplots(2, 2, figsize=(11.5, 10.5))
    sel = in_slab(pos, box, axis, at, width)
    ax = axs[0, 0]
    ax.plot(pos[sel, others[0]], pos[sel, others[1]], ",", color="k", alpha=0.9,
            rasterized=True)
    ax.plot([], [], ".", color="k", label=f"{sel.sum()} particles")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    _slab_axes(ax, box, others, unit)
    ax.set_title(f"particles, slice |{'xyz'[axis]} - {at:.3g}| < {width / 2:.3g} {unit}"
                 f" (width L/{box[axis] / width:.0f})", fontsize=10)
    ax = axs[0, 1]
    _scatter_hist(ax, x, ratio)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"all {len(x)} particles", fontsize=10)
    norm = LogNorm(*lims)
    for ax, key, title in ((axs[1, 0], "sph", "SPH"), (axs[1, 1], "dtfe", "DTFE")):
        im = ax.imshow(maps[key].T, origin="lower", extent=extent, norm=norm, cmap="magma",
                       interpolation="nearest")
        _slab_axes(ax, box, others, unit)
        ax.set_title(f"{title} density, plane {'xyz'[axis]} = {at:.3g} {unit} (zero thickness)",
                     fontsize=10)
        fig.colorbar(im, ax=ax, shrink=0.85, label=r"$\rho/\langle\rho\rangle$")
    fig.suptitle("Seed Fig. 7.1: DTFE versus SPH density", fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def figure_7_2(path, pos, box, axis, at, width, x, ratio, sec, unit, table):
    others = [a for a in range(3) if a != axis]
    fig, axs = plt.subplots(3, 2, figsize=(11, 15.5))
    ax = axs[0, 0]
    rng = np.random.default_rng(0)
    order = rng.permutation(len(x))
    ax.scatter(x[order], ratio[order], s=0.3, c=[SECTOR_COLOURS[k] for k in sec[order]],
               lw=0, rasterized=True)
    ax.set_xscale("log")
    ax.set_yscale("log")
    # always show all four sectors (a nearly uniform snapshot has x within a few per cent of 1)
    ylim = (min(max(ratio.min(), 1e-2) / 1.2, 0.5), max(ratio.max() * 1.2, 2.0))
    ax.set_ylim(*ylim)
    ax.set_xlim(min(x.min() / 1.2, 0.3), max(x.max() * 1.2, 30.0))
    _sector_lines(ax, ylim)
    for k in (1, 2, 3, 4):
        ax.plot([], [], "o", color=SECTOR_COLOURS[k],
                label=f"{SECTOR_TEXT[k]} ({100 * table[str(k)]['fraction']:.1f} %)")
    ax.legend(loc="lower right", fontsize=7, framealpha=0.85)
    ax.set_xlabel(r"$\rho_{\rm SPH}/\langle\rho\rangle$")
    ax.set_ylabel(r"$\rho_{\rm DTFE}/\rho_{\rm SPH}$")
    ax.set_title("sectors", fontsize=10)
    sel = in_slab(pos, box, axis, at, width)
    ax = axs[0, 1]
    ax.plot(pos[sel, others[0]], pos[sel, others[1]], ".", ms=0.6, color="k", rasterized=True)
    _slab_axes(ax, box, others, unit)
    ax.set_title(f"all particles, slice width {width:.3g} {unit} (L/{box[axis] / width:.0f}): "
                 f"{sel.sum()}", fontsize=10)
    for k, ax in zip((1, 2, 3, 4), axs[1:].ravel()):
        s = sel & (sec == k)
        ax.plot(pos[s, others[0]], pos[s, others[1]], ".", ms=0.8, color=SECTOR_COLOURS[k],
                rasterized=True)
        _slab_axes(ax, box, others, unit)
        ax.set_title(f"sector {SECTOR_TEXT[k]}: {s.sum()} in slice", fontsize=9)
    fig.suptitle("Seed Fig. 7.2: the four sectors and where their particles are", fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.985))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure_truth(path, maps, extent, box, axis, at, unit, lims, truth, rho_sph, rho_dtfe, rmean):
    others = [a for a in range(3) if a != axis]
    fig, axs = plt.subplots(1, 3, figsize=(17, 5.2))
    ax = axs[0]
    im = ax.imshow(maps["true"].T, origin="lower", extent=extent, norm=LogNorm(*lims),
                   cmap="magma", interpolation="nearest")
    _slab_axes(ax, box, others, unit)
    ax.set_title(f"true density, plane {'xyz'[axis]} = {at:.3g} {unit}", fontsize=10)
    fig.colorbar(im, ax=ax, shrink=0.85, label=r"$\rho/\langle\rho\rangle$")
    t = truth["rho"] / rmean
    for ax, est, name in ((axs[1], rho_sph, "SPH"), (axs[2], rho_dtfe, "DTFE")):
        r = est / truth["rho"]
        xb = np.logspace(np.log10(t.min()), np.log10(t.max()), 120)
        yb = np.logspace(-1.5, 1.5, 100)
        ax.hist2d(t, np.clip(r, 10**-1.49, 10**1.49), bins=[xb, yb], norm=LogNorm(),
                  cmap="Greys", rasterized=True)
        e = np.logspace(np.log10(t.min()), np.log10(t.max()), 25)
        idx = np.digitize(t, e)
        med = np.array([(np.sqrt(e[i - 1] * e[i]), np.median(r[idx == i]))
                        for i in range(1, len(e)) if (idx == i).sum() >= 20])
        ax.plot(med[:, 0], med[:, 1], "-", color="tab:purple", lw=1.5, label="running median")
        ax.axhline(1, color="k", lw=0.6, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(r"$\rho_{\rm true}/\langle\rho\rangle$")
        ax.set_ylabel(rf"$\rho_{{\rm {name}}}/\rho_{{\rm true}}$")
        p90 = np.percentile(np.abs(np.log10(r)), 90)
        ax.set_title(f"{name} at the particles: p90 |log10 error| = {p90:.3f}", fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# =============================================================================== main
def main(argv=None):
    ap = argparse.ArgumentParser(
        description="DTFE vs SPH density of one particle set: seed Figs. 7.1 and 7.2 "
                    "(sectors of rho_DTFE/rho_SPH vs rho_SPH/<rho>). Without --snapshot, a "
                    "generated multiphase 'web' field with a known density is used.",
        epilog="Sectors follow the list in seed ch. 7.3 (2: DTFE < SPH, 3: DTFE >= SPH, both "
               "at 1 <= rho_SPH/<rho> < 10); see the module docstring on the seed's "
               "inconsistent discussion of sectors 2 and 3.")
    ap.add_argument("--snapshot", metavar="PATH",
                    help="HDF5 snapshot (GADGET layout, periodic); gas particles are used, in "
                         "the snapshot's code units")
    ap.add_argument("--sampling", choices=("glass", "poisson"), default="glass",
                    help="sampling of the generated web field (default: glass)")
    ap.add_argument("--seed", type=int, default=0, help="random seed of the web field (0)")
    ap.add_argument("--n-nb", type=float, default=40,
                    help="SPH neighbour number N_nb (seed ch. 7.2.1: ~40; default 40)")
    ap.add_argument("--backend", choices=dtfe.BACKENDS, default="qhull",
                    help="DTFE tessellation backend (default qhull)")
    ap.add_argument("--slice-axis", type=int, default=2, choices=(0, 1, 2),
                    help="axis normal to the slices (default 2 = z)")
    ap.add_argument("--slice-at", type=float, default=None,
                    help="slice position along that axis in length units (default: mid-box)")
    ap.add_argument("--resolution", type=int, default=400,
                    help="pixels per side of the density maps (default 400)")
    ap.add_argument("--threads", type=int, default=None, help="SPH threads (default: numba's)")
    ap.add_argument("--out", default=None,
                    help="output directory (default experiments/output/density_comparison/"
                         "<web-glass|web-poisson|snapshot name>)")
    a = ap.parse_args(argv)

    tag = (os.path.splitext(os.path.basename(a.snapshot))[0] if a.snapshot
           else f"web-{a.sampling}")
    out = a.out or os.path.join(OUT, tag)
    os.makedirs(out, exist_ok=True)
    t_all = time.perf_counter()
    print(f"[density_comparison] input: {a.snapshot or 'web field (' + a.sampling + ')'}",
          flush=True)
    pos, m, box, meta, truth = load_input(a)
    n = len(pos)
    unit = "kpc" if (a.snapshot is None or meta.get("units", {}).get("UnitSystem", "") in
                     ("kpc-Msun-km/s", "code")) else "length unit"
    rmean = m.sum() / np.prod(box)
    print(f"  N = {n}, box = {box.tolist()} {unit}, <rho> = {rmean:.4g}", flush=True)

    t0 = time.perf_counter()
    est = sph.estimate(pos, m, n_neighbours=a.n_nb, box=box, symmetrized=True,
                       neighbours=False, threads=a.threads)
    rho_sph, h = est.rho_sym, est.h
    t_sph = time.perf_counter() - t0
    print(f"  SPH (Hernquist-Katz, eq. 7.2, N_nb = {a.n_nb:g}): {t_sph:.2f} s, "
          f"{est.n_unconverged} unconverged h", flush=True)
    t0 = time.perf_counter()
    tess = dtfe.Tessellation(pos, box=box, backend=a.backend)
    rho_dtfe = tess.density(m)
    t_dtfe = time.perf_counter() - t0
    print(f"  DTFE (eq. 7.4, periodic, {a.backend}): {t_dtfe:.2f} s, stats "
          f"{ {k: v for k, v in tess.stats.items() if not isinstance(v, list)} }", flush=True)

    x = rho_sph / rmean
    ratio = rho_dtfe / rho_sph
    sec = sectors(x, ratio)
    table, summary = sector_table(sec, x, ratio, truth, rho_sph, rho_dtfe)

    axis = a.slice_axis
    at = 0.5 * box[axis] if a.slice_at is None else a.slice_at
    res = (a.resolution, a.resolution)
    t0 = time.perf_counter()
    img_d, extent = tess.slice(rho_dtfe, axis=axis, at=at, resolution=res)
    interp = sph.Interpolator(pos, m, rho_sph, h, box=box, threads=a.threads)
    img_s, _ = interp.slice(rho_sph, axis=axis, at=at, resolution=res)
    maps = {"dtfe": img_d / rmean, "sph": img_s / rmean}
    if truth is not None:
        others = [k for k in range(3) if k != axis]
        u = extent[0] + (np.arange(res[0]) + 0.5) * (extent[1] - extent[0]) / res[0]
        v = extent[2] + (np.arange(res[1]) + 0.5) * (extent[3] - extent[2]) / res[1]
        U, V = np.meshgrid(u, v, indexing="ij")
        X = np.empty((U.size, 3))
        X[:, others[0]], X[:, others[1]], X[:, axis] = U.ravel(), V.ravel(), at
        maps["true"] = truth["slice_fn"](X).reshape(res) / rmean
    t_maps = time.perf_counter() - t0
    print(f"  slice maps ({res[0]}x{res[1]}): {t_maps:.2f} s", flush=True)

    allv = np.concatenate([maps["sph"].ravel(), maps["dtfe"].ravel()])
    allv = allv[np.isfinite(allv) & (allv > 0)]
    lims = (float(np.percentile(allv, 0.5)), float(allv.max()))
    L = box[axis]
    f1 = os.path.join(out, "fig7_1.png")
    figure_7_1(f1, pos, box, axis, at, L / 120, maps, extent, x, ratio, unit, lims)
    f2 = os.path.join(out, "fig7_2.png")
    figure_7_2(f2, pos, box, axis, at, L / 15, x, ratio, sec, unit, table)
    figs = [f1, f2]
    if truth is not None:
        f3 = os.path.join(out, "truth.png")
        figure_truth(f3, maps, extent, box, axis, at, unit, lims, truth, rho_sph, rho_dtfe,
                     rmean)
        figs.append(f3)

    result = {
        "input": meta, "n": n, "box": box.tolist(), "mean_density": rmean,
        "sph": {"form": "Hernquist-Katz symmetrised, seed eq. 7.2", "n_neighbours": a.n_nb,
                "time_s": t_sph, "unconverged": est.n_unconverged},
        "dtfe": {"backend": a.backend, "time_s": t_dtfe,
                 "stats": {k: v for k, v in tess.stats.items() if not isinstance(v, list)}},
        "sector_definitions": {
            "1": "rho_SPH/<rho> < 1", "2": "1 <= rho_SPH/<rho> < 10 and rho_DTFE < rho_SPH",
            "3": "1 <= rho_SPH/<rho> < 10 and rho_DTFE >= rho_SPH", "4": "rho_SPH/<rho> >= 10",
            "note": "the seed's list definitions; its discussion swaps the roles of 2 and 3"},
        "sectors": table, "summary": summary,
        "global": {"median_ratio": float(np.median(ratio)),
                   "fraction_ratio_above_5_or_below_0.2": float(((ratio > 5) | (ratio < 0.2)).mean()),
                   "ratio_percentiles_1_10_50_90_99": np.percentile(ratio, [1, 10, 50, 90, 99]).tolist()},
        "slices": {"axis": axis, "at": at, "particle_slice_width": L / 120,
                   "sector_slice_width": L / 15, "map_resolution": a.resolution,
                   "colour_limits_rho_over_mean": lims},
        "figures": figs,
    }
    if truth is not None:
        e = {}
        for name, r in (("sph", rho_sph), ("dtfe", rho_dtfe)):
            d = np.abs(np.log10(r / truth["rho"]))
            e[name] = {"median_abs_log10": float(np.median(d)),
                       "p90_abs_log10": float(np.percentile(d, 90))}
        result["error_vs_true_at_particles"] = e
    jpath = os.path.join(out, "sectors.json")
    with open(jpath, "w") as fh:
        json.dump(result, fh, indent=1)

    print("\n  sector  count  fraction  med DTFE/SPH  med rho_SPH/<rho>"
          + ("  med DTFE/true  med SPH/true  frac lap<0" if truth is not None else ""))
    for k in ("1", "2", "3", "4"):
        r = table[k]
        line = (f"  {k:>6s} {r['count']:6d}  {r['fraction']:8.3f}  "
                f"{r.get('median_ratio_dtfe_over_sph', float('nan')):12.3f}  "
                f"{r.get('median_rho_sph_over_mean', float('nan')):17.3f}")
        if truth is not None and r["count"]:
            line += (f"  {r['median_dtfe_over_true']:13.3f}  {r['median_sph_over_true']:12.3f}"
                     f"  {r['fraction_laplacian_true_negative']:10.3f}")
        print(line)
    print(f"  n3/n2 = {summary['n3_over_n2']:.3f}, n3/(n2+n3) = {summary['n3_over_n2_plus_n3']:.3f}")
    if truth is not None:
        for k, v in result["error_vs_true_at_particles"].items():
            print(f"  {k} vs true: median |log10| {v['median_abs_log10']:.3f}, "
                  f"p90 {v['p90_abs_log10']:.3f}")
    print(f"  wrote {jpath}")
    for f in figs:
        print(f"  wrote {f}")
    print(f"[density_comparison] done in {time.perf_counter() - t_all:.1f} s", flush=True)


if __name__ == "__main__":
    main()
