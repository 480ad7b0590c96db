"""Disk galaxies in a static halo (seed ch. 2.6, 3.5, 4, 5; reference sheet galaxy-model.md 5).

Three components (seed [L594, L1011, L1282]): a static dark halo (any hydro.gravity spherical
potential, the scene's [effects.halo]), a stellar disk and a gas disk, built by ``build``.
Code units throughout (kpc, Msun, km/s; time unit kpc/(km/s) = 0.978 Gyr,
G = 4.30091e-6 kpc (km/s)^2/Msun).

Stellar disk (eqs. 2.25, 3.14, 4.2, 5.6, 6.34)

    rho_*(R, z) = Sigma_0 / (2 h_z) exp(-R/R_d) sech^2(z/h_z),   R < R_max,

with Sigma_0 = M_* / (2 pi R_d^2 f(R_max/R_d)), f(x) = 1 - (1 + x) e^-x, so the disk holds
exactly the stated mass M_* (the seed's Sigma_0 and M_* disagree for every dwarf: sheet 5.2;
we keep the masses). Sampling is exact: R from the inverted mass profile
M(<R)/M(<R_max) = f(R/R_d)/f(R_max/R_d), R/R_d = -1 - W_-1(-(1 - u f_max)/e) (Lambert W), and
z = h_z atanh(2u - 1) (the sech^2 profile's inverse CDF), phi uniform.

Velocities (``star_velocities``):

- "df" (default): a distribution function of the integrals, the seed's approach [L600] with
  a simpler DF than Kuijken & Dubinski's (1995): the planar motion from the guiding-centre
  Shu/Dehnen DF of hydro.ic.disk_df in the potential whose radial pull is the total -a_R
  averaged over the stars' sech^2(z/h_z) layer (``Rotation.omega2_mean``), its guiding-radius
  density and mean radial energy corrected until the disk's Sigma(R) is the exponential above
  and its sigma_R(R) the target below; each star at a phase uniform in time on its orbit, so
  nothing is left to phase-mix. The radii of the stars come from the DF (the exponential
  drawn first sets the field; the corrected DF reproduces it to ~1-2 %). Vertical: the Jeans
  sigma_z below at each star's (R, z).
- "moments": a moment-based equilibrium (Hernquist 1993, ApJS 86, 389, sections 2.2-2.3),
  Gaussian velocities with the moments below. In the dwarfs' harmonic cores, where every
  orbit has the same kappa, its mismatch with a true equilibrium cannot phase-mix and stays
  as a 10-20 % ring pattern (README); kept for comparison.

The moments (targets of the DF, or the Gaussians' moments):

- vertical: sigma_z^2(R, z) = (1/rho_*) int_z^inf rho_* g_z dz' (vertical Jeans equation at
  fixed R), g_z the total vertical pull (halo + both disks, from the field grid below). For an
  isolated self-gravitating sheet this is Hernquist's sigma_z^2 = pi G Sigma_*(R) h_z (the
  issue's formula); in the seed's thick dwarf disks (h_z/R_d = 0.4) the sheet formula
  overestimates the pull near the centre (measured: sigma_z fell by 30 % and the central
  surface density by 20 % in 100 Myr of a star-only run) and ignores the halo, whose density
  exceeds the disk's mid-plane density beyond R ~ 1.5 kpc; the grid field has neither fault.
- radial: sigma_R^2 = sigma_R0^2 exp(-R/R_d) (sigma_R^2 proportional to Sigma_*), normalised to
  Toomre's Q = sigma_R kappa / (3.36 G Sigma_*) = ``toomre_q`` at R = ``q_radius``.
- ("moments" only) azimuthal: sigma_phi^2 = sigma_R^2 kappa^2 / (4 Omega^2) (epicyclic
  approximation), mean rotation from the asymmetric drift (Jeans equation with
  rho sigma_R^2 ~ exp(-2R/R_d)): <v_phi>^2 = v_c^2 + sigma_R^2 (1 - kappa^2/(4 Omega^2) - 2 R/R_d),
  0 where negative. (The DF gives v_phi = L_z / R, the asymmetric drift included.)

v_c, Omega and kappa are those of the TOTAL potential: Omega^2(R) = -a_R/R in the mid-plane,
the halo's analytic G M(R)/R^3 plus the disks' from a hydro.gravity.Tree walk (softened as in
the run) at test points of negligible mass on an (R, z) grid (16 azimuths, averaged),
smoothed in R (``Rotation``); kappa^2 = 4 Omega^2 + R dOmega^2/dR in the mid-plane, and each
particle's v_c^2 = -R a_R at its own height (a thick disk pulls less at |z| ~ h_z).

Gas disk (eqs. 2.26, 3.15, 4.1, 6.33; ch. 5 eq. 5.5 with its Fermi taper)

    Sigma_g(R) = Sigma_g0 / (1 + R/R_g)                            R < R_t  (hard truncation)
    Sigma_g(R) = Sigma_g0 / (1 + R/R_g) / (1 + exp((R - R_t)/dR_t))         (dR_t > 0, eq. 5.5)

with Sigma_g0 set so that the disk holds the stated gas mass (the seed's ch. 2 and ch. 6
profiles do not: sheet 5.2). R from the tabulated inverse CDF (8193 nodes, error < 1e-6 in
the CDF), z = h_g(R) atanh(2u - 1) with the initial thickness rising quadratically with R,
h_g = h_0 + (h_1 - h_0)(R/R_1)^2 (seed ch. 4 [L1286]: 100 pc at the centre to 1 kpc at
6 kpc). Circular orbits in the total potential with the pressure-gradient correction
(isothermal P = rho (c_iso^2 + sigma_g^2)):

    v_phi^2 = v_c^2 + (R/rho) dP/dR = v_c^2 + (c_iso^2 + sigma_g^2) dln rho/dln R,

dln rho/dln R of rho_g = Sigma_g/(2 h_g) sech^2(z/h_g) analytic (0 where v_phi^2 < 0), plus an
optional isotropic Gaussian dispersion sigma_g (ch. 5 needs >= 10 km/s [L1601]). The gas starts
at T_init (specific energy with mu of neutral atomic solar gas; the scene sets the final u
from the cooling model's ionisation balance).

Vertical settling (ch. 4 [L1286]): for ``settle_time`` > 0 the galaxy is run with SPH, block
steps, self-gravity (hydro.effects.gravity), the static halo and the gas held isothermal at
``settle_temperature`` (hydro.effects.isothermal), stars live, no star formation or feedback;
the result is cached under hydro.ic.cache_dir() in a file keyed by a hash of every parameter
(so a second build is a file read). settle_time = 0 returns the unsettled disk.

Initial stellar ages (field BirthTime = -age; sheet 5.2): "uniform" over [0, age_max] (ch. 3;
the sheet's resolution for all dwarfs), or "exponential": SFR ~ exp(-t/tau) over age_max
(ch. 2 [L600], tau = 5.2 Gyr over 12 Gyr: present SFR 0.212 Msun/yr for 1e10 Msun, the seed's
0.2).
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import time

import numpy as np

from ..particles import GAS, STAR, Particles
from ..units import CODE, GYR, MYR
from .basic import cache_dir

_GYR = GYR / CODE.time            # 1 Gyr in code time units
_MYR = MYR / CODE.time

GALAXY_VERSION = 4      # 2: the settled galaxy's net momentum and centre-of-mass offset removed
                        # 3: the stellar disk drawn from a distribution function (disk_df)
                        # 4: its radial energies truncated to bound orbits (disk_df)
TOOMRE_STELLAR = 3.36            # Q = sigma_R kappa / (3.36 G Sigma) for a stellar disk

#: SPH settings of the settling run (the scene's [hydro] values where it has them)
SETTLE_HYDRO = {"n_neighbours": 50.0, "alpha": 0.5, "beta": 1.0, "eta": 0.1, "courant": 0.3,
                "acc_factor": 0.25}

#: parameters of ``build`` with their defaults (code units); None = required or derived
DEFAULTS = {
    "n_gas": 20000, "n_star": 20000, "seed": 0,
    # stellar disk
    "star_mass": 1.5e8, "star_scale_length": 0.5, "star_scale_height": 0.2,
    "star_r_max": None,               # default 5 R_d (ch. 2: the stellar disk is cut at 5 R_d)
    "toomre_q": 1.5, "q_radius": None,  # default 2.4 R_d
    "star_velocities": "df",          # "df" (hydro.ic.disk_df) or "moments" (Hernquist 1993)
    "star_ages": "uniform", "star_age_max": 12.0 * _GYR, "star_sfr_timescale": 5.2 * _GYR,
    # gas disk
    "gas_mass": 2e8, "gas_scale_length": 0.75, "gas_r_trunc": 6.0, "gas_taper_width": 0.0,
    "gas_height_centre": 0.1, "gas_height_outer": 1.0, "gas_height_radius": 6.0,
    "gas_dispersion": 0.0, "gas_temperature": 1e4,
    # settling
    "settle_time": 0.0, "settle_temperature": 1e4, "settle_dt_max": None,
}


# ------------------------------------------------------------------ profiles and sampling
def exp_mass_fraction(x):
    """M(<R)/M_total of an untruncated exponential disk, f(x) = 1 - (1 + x) e^-x, x = R/R_d."""
    x = np.asarray(x, dtype=np.float64)
    return -np.expm1(-x) - x * np.exp(-x)


def star_sigma0(mass, R_d, R_max):
    """Central surface density Sigma_0 [Msun/kpc^2] of an exponential disk of mass ``mass``
    truncated at R_max: M = 2 pi Sigma_0 R_d^2 f(R_max/R_d)."""
    return mass / (2.0 * np.pi * R_d ** 2 * exp_mass_fraction(R_max / R_d))


def sample_exponential_radii(u, R_d, R_max):
    """Radii of an exponential disk truncated at R_max for uniform deviates u in [0, 1):
    the exact inverse of M(<R)/M(<R_max) via the Lambert W function's -1 branch."""
    from scipy.special import lambertw
    f = np.asarray(u, dtype=np.float64) * exp_mass_fraction(R_max / R_d)
    x = -1.0 - lambertw(-(1.0 - f) / np.e, k=-1).real
    return np.clip(np.where(f > 0.0, x, 0.0) * R_d, 0.0, R_max)


def sample_sech2(u, h):
    """Heights z of rho ~ sech^2(z/h) for uniform deviates u in (0, 1): z = h atanh(2u - 1)."""
    return h * np.arctanh(2.0 * np.asarray(u, dtype=np.float64) - 1.0)


def gas_shape(R, R_g, R_t, dR_t):
    """Sigma_g(R) / Sigma_g0: 1/(1 + R/R_g), truncated at R_t (dR_t = 0) or with the Fermi
    taper 1/(1 + exp((R - R_t)/dR_t)) (eq. 5.5)."""
    R = np.asarray(R, dtype=np.float64)
    s = 1.0 / (1.0 + R / R_g)
    if dR_t > 0.0:
        return s * 0.5 * (1.0 - np.tanh(0.5 * (R - R_t) / dR_t))   # = 1/(1 + e^((R-R_t)/dR_t))
    return np.where(R <= R_t, s, 0.0)


def gas_extent(R_t, dR_t):
    """Outermost radius of the sampled gas disk: R_t, or R_t + 20 dR_t with the taper (the
    profile has fallen by e^-20 there)."""
    return R_t + 20.0 * dR_t if dR_t > 0.0 else R_t


def gas_table(R_g, R_t, dR_t, n=8193):
    """(R, cumulative mass fraction) of the gas disk on n nodes out to gas_extent (Simpson
    quadrature of 2 pi R Sigma per interval, exact for the hard truncation to < 1e-10)."""
    R = np.linspace(0.0, gas_extent(R_t, dR_t), n)
    mid = 0.5 * (R[1:] + R[:-1])
    f = lambda r: 2.0 * np.pi * r * gas_shape(r, R_g, R_t, dR_t)      # noqa: E731
    if dR_t == 0.0:     # the truncation is the last node: one-sided values there
        f = lambda r: 2.0 * np.pi * r / (1.0 + r / R_g)                 # noqa: E731
    dm = (R[1:] - R[:-1]) / 6.0 * (f(R[:-1]) + 4.0 * f(mid) + f(R[1:]))
    c = np.concatenate([[0.0], np.cumsum(dm)])
    return R, c


def gas_sigma0(mass, R_g, R_t, dR_t):
    """Sigma_g0 [Msun/kpc^2] that puts ``mass`` in the gas disk (the total of gas_table)."""
    _, c = gas_table(R_g, R_t, dR_t)
    return mass / c[-1]


def gas_height(R, h0, h1, R1):
    """Initial gas thickness h_g(R) = h0 + (h1 - h0) (R/R1)^2 (seed ch. 4 [L1286])."""
    return h0 + (h1 - h0) * (np.asarray(R, dtype=np.float64) / R1) ** 2


def star_ages(n, kind, age_max, timescale, rng):
    """Ages [time units] of n initial stars: "uniform" over [0, age_max], or "exponential":
    formation times t in [0, age_max] with SFR ~ exp(-t/timescale), age = age_max - t."""
    u = rng.random(n)
    if kind == "uniform":
        return age_max * u
    if kind == "exponential":
        t = -timescale * np.log1p(-u * -np.expm1(-age_max / timescale))
        return age_max - t
    raise ValueError(f"star_ages must be 'uniform' or 'exponential'; got {kind!r}")


# ------------------------------------------------------------------ the total potential
class Rotation:
    """The total (halo + particles) gravitational field on a grid in (R, |z|), azimuthally
    averaged: the halo's analytic acceleration plus the particles' from a hydro.gravity.Tree
    walk at test points of negligible mass (``n_phi`` azimuths at ``n_r`` x ``n_z`` grid
    nodes; R_k = R_max (k/n_r)^1.5, z_j = z_max (j/(n_z - 1))^2), the particles' a_R/R and
    a_z smoothed along R (mid-plane row: a smoothing spline, scipy make_smoothing_spline with
    GCV; the other rows: a 7-node quadratic Savitzky-Golay filter).

    - ``omega2(R)``, ``kappa2(R)``: mid-plane Omega^2 = -a_R/R and kappa^2 = 4 Omega^2 +
      R dOmega^2/dR (the halo's part analytic).
    - ``vc2(R, z)``: -R a_R(R, z) (bilinear in the grid): the circular speed at the height of
      a particle (in a thick disk the mid-plane value overestimates the radial pull).
    - ``jeans_z(R, z, h)``: sigma_z^2 = (1/rho) int_z^z_max rho(z') g_z(R, z') dz' for
      rho ~ sech^2(z/h) (the vertical Jeans equation at fixed R; trapezoid rule on the z grid).
    R and z outside the grid are clipped to it.
    """

    def __init__(self, pos, mass, eps, halo, G, r_max, z_max, n_r=64, n_z=64, n_phi=16,
                 theta=0.5):
        from scipy.interpolate import make_smoothing_spline
        from scipy.signal import savgol_filter
        from .. import gravity
        self.R = r_max * (np.arange(1, n_r + 1) / n_r) ** 1.5
        self.z = z_max * (np.arange(n_z) / (n_z - 1)) ** 2
        ph = (np.arange(n_phi) + 0.5) * (2.0 * np.pi / n_phi)
        RR, ZZ, PP = np.meshgrid(self.R, self.z, ph, indexing="ij")
        test = np.column_stack([(RR * np.cos(PP)).ravel(), (RR * np.sin(PP)).ravel(),
                                ZZ.ravel()])
        n = len(pos)
        allpos = np.vstack([pos, test])
        allm = np.concatenate([mass, np.full(len(test), 1e-12 * mass.min())])
        alle = np.concatenate([eps, np.full(len(test), eps.min())])
        acc, _ = gravity.Tree(allpos, allm, alle).accelerations(
            theta=theta, G=G, targets=np.arange(n, n + len(test)))
        cp, sp = np.cos(PP.ravel()), np.sin(PP.ravel())
        shape = (n_r, n_z, n_phi)
        om2 = (-(acc[:, 0] * cp + acc[:, 1] * sp) / RR.ravel()).reshape(shape).mean(axis=2)
        gz = (-acc[:, 2]).reshape(shape).mean(axis=2)
        # mid-plane row (Omega, kappa): smoothing spline; the grid: Savitzky-Golay along R
        self._om2_0 = make_smoothing_spline(self.R, om2[:, 0])
        self._d0 = self._om2_0.derivative()
        om2 = savgol_filter(om2, 7, 2, axis=0)
        om2[:, 0] = self._om2_0(self.R)
        gz = savgol_filter(gz, 7, 2, axis=0)
        gz[:, 0] = 0.0
        r = np.hypot(self.R[:, None], self.z[None, :])
        gh = G * halo.enclosed_mass(r) / r ** 3           # halo: a = -G M(r) x / r^3
        self.omega2_grid = om2 + gh                       # total -a_R / R
        self.gz_grid = gz + gh * self.z[None, :]          # total -a_z (> 0 above the plane)
        self.halo, self.G = halo, G

    def _clipR(self, R):
        return np.clip(np.asarray(R, dtype=np.float64), self.R[0], self.R[-1])

    def omega2(self, R):
        """Mid-plane Omega^2 = -a_R / R [(km/s/kpc)^2] of halo + particles."""
        R = self._clipR(R)
        return self.G * self.halo.enclosed_mass(R) / R ** 3 + self._om2_0(R)

    def kappa2(self, R):
        """Mid-plane kappa^2 = 4 Omega^2 + R dOmega^2/dR."""
        R = self._clipR(R)
        M, rho = self.halo.enclosed_mass(R), self.halo.density(R)
        d_halo = 4.0 * np.pi * self.G * rho / R - 3.0 * self.G * M / R ** 4
        return 4.0 * self.omega2(R) + R * (d_halo + self._d0(R))

    def omega2_mean(self, R, h):
        """<-a_R/R> over a sech^2(z/h) population at each R [(km/s/kpc)^2]: the radial pull
        a star of a thick disk feels on average over its vertical oscillation (trapezoid
        rule on the z grid, linear in R, the innermost node's value below it)."""
        dz = np.diff(self.z)
        c = 0.5 * (np.concatenate([[0.0], dz]) + np.concatenate([dz, [0.0]]))  # trapezoid
        tw = c * np.cosh(self.z / h) ** -2
        mean = (self.omega2_grid * tw[None, :]).sum(axis=1) / tw.sum()
        return np.interp(R, self.R, mean)

    def _bilinear(self, grid, R, z):
        from scipy.interpolate import RegularGridInterpolator
        f = RegularGridInterpolator((self.R, self.z), grid)
        return f(np.column_stack([self._clipR(R), np.clip(np.abs(z), 0.0, self.z[-1])]))

    def vc2(self, R, z=0.0):
        """v_c^2 = -R a_R at (R, z) [(km/s)^2]."""
        R = np.asarray(R, dtype=np.float64)
        z = np.broadcast_to(np.asarray(z, dtype=np.float64), R.shape)
        return R * R * self._bilinear(self.omega2_grid, R, z)

    def jeans_z(self, R, z, h):
        """sigma_z^2(R, z) [(km/s)^2] of a population with rho ~ sech^2(z/h) at each R."""
        w = np.cosh(self.z / h) ** -2
        f = w[None, :] * self.gz_grid
        seg = 0.5 * (f[:, 1:] + f[:, :-1]) * np.diff(self.z)[None, :]
        I = np.concatenate([np.cumsum(seg[:, ::-1], axis=1)[:, ::-1],
                            np.zeros((len(self.R), 1))], axis=1)
        zc = np.clip(np.abs(z), 0.0, self.z[-1])
        return self._bilinear(I, R, zc) * np.cosh(zc / h) ** 2


# ------------------------------------------------------------------ building
def resolved_params(params: dict) -> dict:
    """``params`` with every default filled in (and the derived defaults: star_r_max = 5 R_d,
    q_radius = 2.4 R_d, settle_dt_max = 1 Myr); unknown names raise ValueError."""
    unknown = sorted(set(params) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown galaxy parameter(s) {unknown}; valid: {sorted(DEFAULTS)}")
    p = {**DEFAULTS, **params}
    if p["star_r_max"] is None:
        p["star_r_max"] = 5.0 * p["star_scale_length"]
    if p["q_radius"] is None:
        p["q_radius"] = 2.4 * p["star_scale_length"]
    if p["settle_dt_max"] is None:
        p["settle_dt_max"] = _MYR
    for k in ("star_mass", "star_scale_length", "star_scale_height", "star_r_max", "toomre_q",
              "q_radius", "gas_mass", "gas_scale_length", "gas_r_trunc", "gas_height_centre",
              "gas_height_outer", "gas_height_radius", "gas_temperature", "star_age_max",
              "star_sfr_timescale", "settle_temperature", "settle_dt_max"):
        if not (np.isfinite(p[k]) and p[k] > 0):
            raise ValueError(f"galaxy parameter {k} must be finite and positive; got {p[k]!r}")
    for k in ("gas_taper_width", "gas_dispersion", "settle_time"):
        if not (np.isfinite(p[k]) and p[k] >= 0):
            raise ValueError(f"galaxy parameter {k} must be finite and >= 0; got {p[k]!r}")
    if p["star_velocities"] not in ("df", "moments"):
        raise ValueError(f"galaxy parameter star_velocities must be 'df' or 'moments'; "
                         f"got {p['star_velocities']!r}")
    if int(p["n_gas"]) < 0 or int(p["n_star"]) < 1:
        raise ValueError(f"a galaxy needs n_star >= 1 and n_gas >= 0 (0: a star-only disk); "
                         f"got n_star = {p['n_star']}, n_gas = {p['n_gas']}")
    return p


def _eps(kind, gravity, h_guess):
    """Softenings of the particles for the rotation curve: the run's star softening, the gas's
    fixed softening or (softening_gas = 'h') the star softening as a stand-in."""
    es = gravity.get("softening_star") or h_guess
    eg = gravity.get("softening_gas", "h")
    eg = es if eg == "h" or eg is None else eg
    return np.where(kind == STAR, es, eg)


def _df_stars(rot, halo, G, m_total, p, sR_Q, rng):
    """Radii and planar velocities (R, v_R, v_phi) of the stellar disk drawn from the
    guiding-centre DF of hydro.ic.disk_df in the planar potential whose pull is the total
    -a_R averaged over the stars' sech^2(z/h_z) layer (``Rotation.omega2_mean``), extended
    beyond the field grid by the halo's analytic pull plus the particles' monopole G M/R^2;
    targets: the exponential Sigma_* and sigma_R^2(R) = sR_Q^2 exp(-(R - q_radius)/R_d).
    Returns (R, v_R, v_phi, the rms relative mismatch of (Sigma, sigma_R^2) after the fit)."""
    from .disk_df import PlanarPotential, sample_disk
    Rd, Rmax, hz = p["star_scale_length"], p["star_r_max"], p["star_scale_height"]
    r_grid = rot.R[-1]
    Rn = np.linspace(0.0, max(4.0 * Rmax, 2.0 * r_grid), 8193)
    inner = Rn <= r_grid
    g = np.empty_like(Rn)
    g[inner] = Rn[inner] * rot.omega2_mean(Rn[inner], hz)
    Ro = Rn[~inner]
    g[~inner] = G * (halo.enclosed_mass(Ro) + m_total) / Ro ** 2
    pot = PlanarPotential(Rn, g)
    R, vR, vphi, info = sample_disk(
        pot, lambda x: np.where(x <= Rmax, np.exp(-x / Rd), 0.0),
        lambda x: sR_Q ** 2 * np.exp(-(x - p["q_radius"]) / Rd), Rmax, int(p["n_star"]), rng)
    return R, vR, vphi, info["residual"][-1]


def unsettled(params: dict, halo, gravity: dict | None = None, G=None):
    """The galaxy before settling: (Particles, info). ``halo`` a hydro.gravity potential;
    ``gravity`` the gravity effect's parameters (softenings for the rotation curve)."""
    from ..effects.isothermal import neutral_mu
    from ..thermo import entropy_from_energy
    from ..units import temperature_to_specific_energy
    p = resolved_params(params)
    G = CODE.G if G is None else G
    gravity = gravity or {}
    rng = np.random.default_rng(np.random.SeedSequence([int(p["seed"]), 0x6a1a]))
    ng, ns = int(p["n_gas"]), int(p["n_star"])
    Rd, hz, Rmax = p["star_scale_length"], p["star_scale_height"], p["star_r_max"]
    Rg, Rt, dRt = p["gas_scale_length"], p["gas_r_trunc"], p["gas_taper_width"]
    h0, h1, R1 = p["gas_height_centre"], p["gas_height_outer"], p["gas_height_radius"]
    S0 = star_sigma0(p["star_mass"], Rd, Rmax)
    Sg0 = gas_sigma0(p["gas_mass"], Rg, Rt, dRt) if ng else 0.0   # n_gas = 0: no gas
    # positions
    Rs = sample_exponential_radii(rng.random(ns), Rd, Rmax)
    zs = sample_sech2(rng.uniform(1e-12, 1.0, ns), hz)
    phs = rng.uniform(0.0, 2.0 * np.pi, ns)
    Rtab, ctab = gas_table(Rg, Rt, dRt)
    Rgas = np.interp(rng.random(ng) * ctab[-1], ctab, Rtab)
    hg = gas_height(Rgas, h0, h1, R1)
    zg = sample_sech2(rng.uniform(1e-12, 1.0, ng), hg)
    phg = rng.uniform(0.0, 2.0 * np.pi, ng)
    R = np.concatenate([Rgas, Rs])
    ph = np.concatenate([phg, phs])
    z = np.concatenate([zg, zs])
    pos = np.column_stack([R * np.cos(ph), R * np.sin(ph), z])
    kind = np.concatenate([np.full(ng, GAS, np.int8), np.full(ns, STAR, np.int8)])
    mass = np.concatenate([np.full(ng, p["gas_mass"] / max(ng, 1)),
                           np.full(ns, p["star_mass"] / ns)])
    # rotation of the total potential
    eps = _eps(kind, gravity, 0.1 * hz)
    z_top = min(np.abs(z).max(), 10.0 * max(hz, h1)) * 1.001
    rot = Rotation(pos, mass, eps, halo, G, 1.001 * R.max(), z_top)
    # stars: radial sigma^2 ~ Sigma_*, Q = toomre_q at q_radius
    RQ = p["q_radius"]
    sR_Q = TOOMRE_STELLAR * G * S0 * np.exp(-RQ / Rd) * p["toomre_q"] / np.sqrt(rot.kappa2(RQ))
    if p["star_velocities"] == "df":
        Rs, vR, vph, df_residual = _df_stars(rot, halo, G, mass.sum(), p, sR_Q, rng)
        pos[ng:, 0], pos[ng:, 1] = Rs * np.cos(phs), Rs * np.sin(phs)
        R[ng:] = Rs
    else:
        df_residual = None
        sR2 = sR_Q ** 2 * np.exp(-(Rs - RQ) / Rd)
        om2, ka2 = rot.omega2(Rs), rot.kappa2(Rs)
        ratio = np.clip(ka2 / (4.0 * om2), 0.0, 1.0)
        sph2 = sR2 * ratio
        vphi2 = rot.vc2(Rs, zs) + sR2 * (1.0 - ratio - 2.0 * Rs / Rd)
        vphi_mean = np.sqrt(np.maximum(vphi2, 0.0))
        vR = rng.normal(size=ns) * np.sqrt(sR2)
        vph = vphi_mean + rng.normal(size=ns) * np.sqrt(sph2)
    vz = rng.normal(size=ns) * np.sqrt(rot.jeans_z(Rs, zs, hz))
    # gas: circular orbits with the pressure-gradient correction
    u_code = CODE.from_cgs(temperature_to_specific_energy(p["gas_temperature"], neutral_mu()),
                           "specific_energy")
    c2 = (2.0 / 3.0) * u_code + p["gas_dispersion"] ** 2
    dlnS = -Rgas / (Rg + Rgas)
    if dRt > 0.0:
        dlnS = dlnS - Rgas / dRt * (1.0 - gas_shape(Rgas, Rg, Rt, dRt) * (1.0 + Rgas / Rg))
    dh = 2.0 * (h1 - h0) * Rgas / R1 ** 2                 # dh_g/dR
    x = zg / hg
    dlnrho = dlnS - Rgas * dh / hg * (1.0 - 2.0 * x * np.tanh(x))
    vphig = np.sqrt(np.maximum(rot.vc2(Rgas, zg) + c2 * dlnrho, 0.0))
    vg = rng.normal(size=(ng, 3)) * p["gas_dispersion"]
    vR_all = np.concatenate([vg[:, 0], vR])
    vph_all = np.concatenate([vphig + vg[:, 1], vph])
    vz_all = np.concatenate([vg[:, 2], vz])
    c, s = np.cos(ph), np.sin(ph)
    vel = np.column_stack([vR_all * c - vph_all * s, vR_all * s + vph_all * c, vz_all])
    for sel in (slice(0, ng), slice(ng, None)):   # each component at rest (positions stay
        if pos[sel].size:                           # centred on the halo: the sampled centre
            vel[sel] -= vel[sel].mean(axis=0)       # of mass is off by ~R/sqrt(N) only)
    ages = star_ages(ns, p["star_ages"], p["star_age_max"], p["star_sfr_timescale"], rng)
    birth = np.concatenate([np.full(ng, np.nan), -ages])
    rho_gas = Sg0 * gas_shape(Rgas, Rg, Rt, dRt) / (2.0 * hg) / np.cosh(x) ** 2
    A = np.ones(ng + ns)
    A[:ng] = entropy_from_energy(u_code, rho_gas, 5.0 / 3.0)
    parts = Particles(pos, vel, mass, A, kind, None, {"BirthTime": birth})
    info = {"sigma0_star": S0, "sigma0_gas": Sg0, "sigma_R_at_q_radius": float(sR_Q),
            "df_residual": df_residual,
            "u_gas": np.full(ng, u_code), "rho_gas": rho_gas, "rotation": rot,
            "params": p}
    return parts, info


def cache_key(params: dict, halo_params: dict, gravity: dict, hydro: dict) -> str:
    """Hash of every parameter that shapes the settled galaxy (with GALAXY_VERSION)."""
    def rounded(v):                # 12 digits: "12 Gyr" and 12 * GYR / CODE.time agree
        if isinstance(v, float):
            return float(f"{v:.12g}")
        if isinstance(v, dict):
            return {k: rounded(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [rounded(x) for x in v]
        return v
    blob = json.dumps(rounded({"v": GALAXY_VERSION, "galaxy": resolved_params(params),
                               "halo": halo_params, "gravity": gravity, "hydro": hydro}),
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def build(params: dict, halo_params: dict, gravity: dict | None = None,
          hydro: dict | None = None, cache: bool = True, verbose: bool = False,
          n_threads=None):
    """A galaxy in the static halo ``halo_params`` (the Halo effect's keys, code units):
    (Particles, info). Gas first, then stars (BirthTime = -age).

    ``params``: the keys of DEFAULTS (code units). ``gravity``: the gravity effect's keys
    (softenings, theta, ...) used for the rotation curve and the settling; ``hydro``: SPH
    settings of the settling (n_neighbours, alpha, beta, eta, courant, acc_factor).
    With settle_time > 0 the settled set is cached (module docstring) and info["cached"] says
    whether it came from the cache; info["settle_wall"] is the settling's wall time [s].
    """
    from ..effects.gravity import Gravity, Halo
    p = resolved_params(params)
    gravity = {**Gravity.defaults, **(gravity or {})}
    hydro = {k: (hydro or {}).get(k, v) for k, v in SETTLE_HYDRO.items()}
    halo_params = {**Halo.defaults, **halo_params}
    halo = Halo.make_potential(halo_params, CODE.G)
    if p["settle_time"] == 0.0 or p["n_gas"] == 0:
        parts, info = unsettled(p, halo, gravity)
        info["cached"] = False
        return parts, info
    key = cache_key(p, halo_params, gravity, hydro)
    path = cache_dir() / f"galaxy_{key}.npz"
    if cache and path.exists():
        d = np.load(path)
        fields = {"BirthTime": d["birth"]}
        parts = Particles(d["pos"], d["vel"], d["mass"], d["entropy"], d["kind"], d["ids"],
                          fields)
        return parts, {"cached": True, "path": str(path), "rho_gas": d["rho_gas"],
                       "u_gas": d["u_gas"], "settle_wall": float(d["settle_wall"]),
                       "settle_steps": int(d["settle_steps"]), "params": p}
    parts, info = unsettled(p, halo, gravity)
    if verbose:
        print(f"galaxy settling: {p['settle_time'] / _MYR:.0f} Myr at "
              f"{p['settle_temperature']:.3g} K, {p['n_gas']} gas + {p['n_star']} stars "
              f"(once: cached in {path})", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    sim = settle(parts, p, halo_params, gravity, hydro, verbose=verbose)
    wall = time.perf_counter() - t0
    out = sim.particles
    ng = sim.n_gas
    from ..thermo import specific_energy
    rho = sim.dens.rho.copy()
    u = specific_energy(out.entropy[:ng], rho, sim.gamma)
    # the run's state at its end, the birth times kept; time reset to 0. The static halo's
    # pull on the settling, not quite symmetric set gives it a net momentum (measured: 0.8 %
    # of sum m |v| for dwarf-small): taken out, and the centre of mass put back on the halo
    vel = sim.velocities_now()
    m = out.mass[:, None]
    vel -= (m * vel).sum(axis=0) / m.sum()
    centre = np.asarray(halo_params.get("centre", np.zeros(3)), dtype=np.float64)
    pos = out.pos - ((m * out.pos).sum(axis=0) / m.sum() - centre)
    parts = Particles(pos, vel, out.mass, out.entropy, out.kind, out.ids,
                      {"BirthTime": out.fields["BirthTime"] - sim.t})
    info.update(cached=False, path=str(path), rho_gas=rho, u_gas=u, settle_wall=wall,
                settle_steps=sim.step_count, settle_t=sim.t)
    if cache:
        tmp = path.with_suffix(".tmp.npz")
        with open(tmp, "wb") as fh:
            np.savez(fh, pos=parts.pos, vel=parts.vel, mass=parts.mass, entropy=parts.entropy,
                     kind=parts.kind, ids=parts.ids, birth=parts.fields["BirthTime"],
                     rho_gas=rho, u_gas=u, settle_wall=wall, settle_steps=sim.step_count)
        os.replace(tmp, path)
    return parts, info


def settle(parts: Particles, p: dict, halo_params: dict, gravity: dict, hydro: dict,
           verbose=False):
    """Run ``parts`` for p["settle_time"] with SPH, block steps (top step settle_dt_max),
    self-gravity, the static halo and the gas held at settle_temperature; no star formation
    or feedback (seed ch. 4 [L1286]). Returns the Simulation at its end (velocities at the
    synchronisation point: Simulation.velocities_now)."""
    from ..effects import Gravity, Halo, Isothermal
    from ..forces import Viscosity
    from ..simulation import Simulation
    gkeys = {k: v for k, v in gravity.items() if k in Gravity.defaults}
    hk = {**SETTLE_HYDRO, **hydro}
    eff = [Gravity(**gkeys), Halo(**halo_params),
           Isothermal(temperature=p["settle_temperature"])]
    dt_max = p["settle_dt_max"]
    n_top = max(1, int(np.ceil(p["settle_time"] / dt_max - 1e-9)))
    sim = Simulation(parts, "sph", box=None, viscosity=Viscosity(hk["alpha"], hk["beta"],
                                                                   hk["eta"]),
                     effects=eff, units=CODE, courant=hk["courant"],
                     acc_factor=hk["acc_factor"], timestepping="block", dt_max=dt_max,
                     estimator_params={"n_neighbours": hk["n_neighbours"]})
    every = max(1, n_top // 10)

    def report(s):
        if verbose and s.synchronised and round(s.t / dt_max) % every == 0:
            print(f"galaxy settling: t = {s.t / _MYR:.1f} Myr of "
                  f"{n_top * dt_max / _MYR:.1f}, {s.step_count} steps", file=sys.stderr,
                  flush=True)
    sim.run(n_top * dt_max, callback=report)
    return sim
