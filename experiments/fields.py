"""Particle sets with a known density, for the accuracy-versus-cost study (unit periodic box).

Each field is a density profile rho_true(x) (total mass 1) and two ways of sampling it with N
equal-mass particles:

- "poisson": independent random draws from rho_true;
- "glass": a glass (hydro.ic.glass) mapped through the inverse cumulative distribution of a
  separable profile, coordinate by coordinate. The map x -> F^-1(x) of a uniform set with
  density N has density N F'(x) exactly, so the glass keeps its low noise while sampling the
  anisotropic structure (this is the kind of sampling the seed's claim in ch. 7.3 is about).

Profiles (b = background fraction, sigma = width; all periodic in [0, 1)):

- uniform:   rho = 1
- sheet:     rho = b + (1 - b) G(z),          G a normalised Gaussian of width sigma at 0.5
- filament:  rho = p(x) p(y),  p = b + (1 - b) G (separable: a filament plus two sheets
             crossing it plus background)
- clumps:    Poisson only: background plus Gaussian clumps with peak/background = 1e4
"""
from __future__ import annotations

import numpy as np
from scipy.special import erf, erfinv

SIGMA = 0.03
BACKGROUND = 0.1


def _gauss(z, sigma=SIGMA):
    return np.exp(-0.5 * ((z - 0.5) / sigma) ** 2) / (np.sqrt(2 * np.pi) * sigma)


def _p1(z, b=BACKGROUND, sigma=SIGMA):
    return b + (1 - b) * _gauss(z, sigma)


def _cdf1(z, b=BACKGROUND, sigma=SIGMA):
    g0 = 0.5 * (1 + erf((0 - 0.5) / (np.sqrt(2) * sigma)))
    g1 = 0.5 * (1 + erf((1 - 0.5) / (np.sqrt(2) * sigma)))
    g = 0.5 * (1 + erf((z - 0.5) / (np.sqrt(2) * sigma)))
    return b * z + (1 - b) * (g - g0) / (g1 - g0)


def _inv_cdf1(u, b=BACKGROUND, sigma=SIGMA):
    """Inverse of _cdf1 by bisection-safeguarded Newton (vectorised)."""
    z = np.clip(0.5 + np.sqrt(2) * sigma * erfinv(np.clip(2 * u - 1, -0.999999, 0.999999)), 0, 1)
    lo, hi = np.zeros_like(u), np.ones_like(u)
    for _ in range(60):
        f = _cdf1(z, b, sigma) - u
        lo = np.where(f < 0, z, lo)
        hi = np.where(f >= 0, z, hi)
        zn = z - f / np.maximum(_p1(z, b, sigma), 1e-300)
        z = np.where((zn > lo) & (zn < hi), zn, 0.5 * (lo + hi))
    return z


# ---------------------------------------------------------------- clump field
CLUMP_CONTRAST = 1e4
N_CLUMPS = 16
CLUMP_SIGMA = 0.01


def _clump_params():
    rng = np.random.default_rng(2024)
    centres = rng.random((N_CLUMPS, 3))
    # background density rho_b = f_b (box volume 1); a clump of mass m_c and width s has peak
    # m_c / ((2 pi)^1.5 s^3); peak / rho_b = CLUMP_CONTRAST fixes f_b
    peak_per_mass = 1.0 / ((2 * np.pi) ** 1.5 * CLUMP_SIGMA**3)
    m_c_over_fb = CLUMP_CONTRAST / peak_per_mass
    fb = 1.0 / (1.0 + N_CLUMPS * m_c_over_fb)
    return centres, fb, (1 - fb) / N_CLUMPS


def _clump_density(x):
    centres, fb, mc = _clump_params()
    rho = np.full(len(x), fb)
    for c in centres:
        d = x - c
        d -= np.rint(d)
        rho += mc * np.exp(-0.5 * (d**2).sum(axis=1) / CLUMP_SIGMA**2) / \
            ((2 * np.pi) ** 1.5 * CLUMP_SIGMA**3)
    return rho


# ---------------------------------------------------------------- public API
FIELDS = ("uniform", "sheet", "filament", "clumps")


def true_density(name, x):
    """rho_true at points x (total mass 1 in the unit box)."""
    if name == "uniform":
        return np.ones(len(x))
    if name == "sheet":
        return _p1(x[:, 2])
    if name == "filament":
        return _p1(x[:, 0]) * _p1(x[:, 1])
    if name == "clumps":
        return _clump_density(x)
    raise ValueError(f"unknown field {name!r}; valid names: {FIELDS}")


def map_uniform(name, u, b=BACKGROUND):
    """Map uniform points u in the unit box onto the sheet / filament profile (inverse CDF of
    the Gaussian-plus-background profile along the sheet's normal or the filament's two
    transverse axes), wrapped into [0, 1). "uniform" returns u."""
    axes = {"uniform": [], "sheet": [2], "filament": [0, 1]}.get(name)
    if axes is None:
        raise ValueError(f"field {name!r} is not a map of uniform points; valid: uniform, "
                         "sheet, filament")
    x = u.copy()
    for a in axes:
        x[:, a] = _inv_cdf1(u[:, a], b=b)
    x = np.mod(x, 1.0)
    x[x >= 1.0] = 0.0
    return x


def sample(name, n, sampling="poisson", seed=0):
    """n positions sampling field ``name``; masses are 1/n each."""
    rng = np.random.default_rng(seed)
    if sampling == "glass":
        from hydro.ic import glass
        u = glass(n, 1.0, seed=seed)
    elif sampling == "poisson":
        u = rng.random((n, 3))
    else:
        raise ValueError(f"unknown sampling {sampling!r}; valid: poisson, glass")
    if name in ("uniform", "sheet", "filament"):
        return map_uniform(name, u)
    if name == "clumps":
        if sampling == "glass":
            raise ValueError("the clump field is sampled by Poisson draws only")
        centres, fb, mc = _clump_params()
        nb = rng.binomial(n, fb)
        which = rng.integers(0, N_CLUMPS, n - nb)
        x = np.vstack([rng.random((nb, 3)),
                       centres[which] + CLUMP_SIGMA * rng.standard_normal((n - nb, 3))])
        return np.mod(x, 1.0)
    raise ValueError(f"unknown field {name!r}; valid names: {FIELDS}")
