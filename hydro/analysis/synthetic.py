"""Synthetic disk galaxies with known answers, written as snapshots (hydro.snapshot) for
testing hydro.analysis and ``hydro analyse`` and for measuring their cost.

:func:`disk_galaxy` draws an exponential gas disk and an exponential stellar disk

    Sigma(R) = M / (2 pi R_d^2) exp(-R / R_d)       (R ~ Gamma(2, R_d))
    rho(R, z) = Sigma(R) / (2 h_z) sech^2(z / h_z)   (z = h_z artanh(U), U uniform in (-1, 1))

on circular orbits of a rotation curve v_c(R) = v0 R / sqrt(R^2 + r_c^2) (r_c = 0: flat),
plus isotropic Gaussian random velocities of dispersion sigma, every particle accelerated by
-v_c^2 / R in the plane (the Acceleration field: stars' v_c_acc = v_c). The gas has the
analytic density, h = (3 N_nb m / (32 pi rho))^(1/3) (N_nb = 50 within the support 2h), one
temperature T and electron fraction x_e (and, with h2_radius > 0, H2Fraction = h2_fraction
inside h2_radius); stars have ages uniform in [0, age_max] (BirthTime = t - age). Units: the code system (kpc, Msun, km/s).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import eventlog
from ..particles import GAS, STAR, Particles
from ..snapshot import write_snapshot
from ..units import CODE, K_B, KM, M_H, MYR
from .sfr import EVENT_LOG


@dataclass
class DiskModel:
    """Parameters of :func:`disk_galaxy` (kpc, Msun, km/s, K, Myr)."""
    n_gas: int = 2000
    n_star: int = 2000
    M_gas: float = 1e8
    M_star: float = 1e8
    R_d: float = 1.0
    R_d_star: float = 1.0
    h_z: float = 0.1
    v0: float = 50.0
    r_c: float = 0.0
    sigma_gas: float = 5.0
    sigma_star: float = 10.0
    T: float = 100.0
    x_e: float = 0.01
    age_max: float = 100.0
    mu: float = 1.3                  # for u = k T / ((gamma - 1) mu m_H)
    seed: int = 0
    halo: dict | None = None         # a static halo's parameters (effects.halo, code units)
    h2_radius: float = 0.0           # > 0: H2Fraction = h2_fraction inside it, 0 outside
    h2_fraction: float = 0.5

    def v_c(self, R):
        """The rotation curve [km/s] at R [kpc]."""
        R = np.asarray(R, float)
        return self.v0 * R / np.sqrt(R ** 2 + self.r_c ** 2) if self.r_c > 0 else (
            np.full_like(R, self.v0))

    def sigma_surface(self, R, gas=True):
        """Sigma(R) [Msun kpc^-2] of the gas (or the stars)."""
        M, Rd = (self.M_gas, self.R_d) if gas else (self.M_star, self.R_d_star)
        return M / (2 * np.pi * Rd ** 2) * np.exp(-np.asarray(R, float) / Rd)

    def annulus_mass(self, R_in, R_out, gas=True):
        """Expected mass [Msun] between R_in and R_out (the Gamma(2) CDF)."""
        M, Rd = (self.M_gas, self.R_d) if gas else (self.M_star, self.R_d_star)
        cdf = lambda r: 1.0 - (1.0 + r / Rd) * np.exp(-r / Rd)     # noqa: E731
        return M * (cdf(np.asarray(R_out, float)) - cdf(np.asarray(R_in, float)))


def _disk(rng, n, M, Rd, hz, m: DiskModel, sigma):
    R = rng.gamma(2.0, Rd, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    z = hz * np.arctanh(rng.uniform(-1 + 1e-12, 1 - 1e-12, n))
    pos = np.column_stack([R * np.cos(phi), R * np.sin(phi), z])
    vc = m.v_c(R)
    vel = np.column_stack([-vc * np.sin(phi), vc * np.cos(phi), np.zeros(n)])
    vel += rng.normal(0.0, sigma, (n, 3)) if sigma > 0 else 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(R > 0, vc ** 2 / R ** 2, 0.0)
    acc = -a[:, None] * np.column_stack([pos[:, 0], pos[:, 1], np.zeros(n)])
    rho = M / (2 * np.pi * Rd ** 2) * np.exp(-R / Rd) / (2 * hz) / np.cosh(z / hz) ** 2
    return pos, vel, acc, rho


def disk_galaxy(model: DiskModel | None = None, t: float = 100.0):
    """(Particles, gas_fields, state) of the module docstring's galaxy at time t [Myr]."""
    m = model or DiskModel()
    rng = np.random.default_rng(m.seed)
    gp, gv, ga, rho = _disk(rng, m.n_gas, m.M_gas, m.R_d, m.h_z, m, m.sigma_gas)
    sp, sv, sa, _ = _disk(rng, m.n_star, m.M_star, m.R_d_star, m.h_z, m, m.sigma_star)
    mg, ms = m.M_gas / max(m.n_gas, 1), m.M_star / max(m.n_star, 1)
    t_code = t * MYR / CODE.time
    age = rng.uniform(0.0, m.age_max, m.n_star) * MYR / CODE.time
    n = m.n_gas + m.n_star
    p = Particles(np.vstack([gp, sp]), np.vstack([gv, sv]),
                  np.concatenate([np.full(m.n_gas, mg), np.full(m.n_star, ms)]),
                  np.ones(n), np.concatenate([np.full(m.n_gas, GAS, np.int8),
                                              np.full(m.n_star, STAR, np.int8)]),
                  np.arange(n),
                  {"BirthTime": np.concatenate([np.full(m.n_gas, np.nan), t_code - age]),
                   "Temperature": np.full(n, float(m.T)),
                   "ElectronFraction": np.full(n, float(m.x_e))})
    rho_code = rho                                      # Msun kpc^-3 (code density)
    u = K_B * m.T / ((2.0 / 3.0) * m.mu * M_H) / KM ** 2
    gas_fields = {"Density": rho_code,
                  "SmoothingLength": (3 * 50 * mg / (32 * np.pi * rho_code)) ** (1 / 3),
                  "InternalEnergy": np.full(m.n_gas, u)}
    if m.h2_radius > 0:
        Rg = np.hypot(gp[:, 0], gp[:, 1])
        p.fields["H2Fraction"] = np.concatenate(
            [np.where(Rg < m.h2_radius, m.h2_fraction, 0.0), np.zeros(m.n_star)])
    fields = {"Acceleration": np.vstack([ga, sa])}
    state = {"Simulation": {"effects": [
        {"name": "cooling", "model": "D", "Z": 0.2, "abundances": "solar"},
        {"name": "star_formation"}, {"name": "uv_field", "Z": 0.004}]
        + ([{"name": "halo", **m.halo}] if m.halo else [])},
        "Effects": {"cooling": {"radiated": 0.0}}}
    return p, gas_fields, fields, state


def write_run(run_dir, model: DiskModel | None = None, times=(50.0, 100.0),
              cooling_fields=True, stars=True):
    """A run folder of snapshots of the galaxy at ``times`` [Myr] (the same particles; the
    stars born by each time only) and its star-formation event log (the stars born after
    t = 0). ``cooling_fields`` False drops Temperature and ElectronFraction, ``stars`` False
    the stars. Returns the folder."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    m = model or DiskModel()
    if not stars:
        m = DiskModel(**{**m.__dict__, "n_star": 0})
    p, gas_fields, fields, state = disk_galaxy(m, times[-1])
    if not cooling_fields:
        for k in ("Temperature", "ElectronFraction"):
            p.fields.pop(k)
        state["Simulation"]["effects"] = [e for e in state["Simulation"]["effects"]
                                          if e["name"] == "halo"]
    birth = p.fields["BirthTime"] * CODE.time / MYR
    for i, t in enumerate(times):
        keep = ~(birth > t)                                   # gas (NaN) and stars born
        q = Particles(p.pos[keep], p.vel[keep], p.mass[keep], p.entropy[keep], p.kind[keep],
                      p.ids[keep], {k: v[keep] for k, v in p.fields.items()})
        write_snapshot(run_dir / f"snapshot_{i:04d}.hdf5", q, t * MYR / CODE.time, None, CODE,
                       gas_fields, {"scene": {"name": "synthetic-disk"}}, state,
                       fields={k: v[keep] for k, v in fields.items()})
    s = (p.kind == STAR) & (birth >= 0)
    if s.any():
        o = np.argsort(birth[s])
        eventlog.append(run_dir / EVENT_LOG, {
            "time": birth[s][o] * MYR / CODE.time, "time_myr": birth[s][o],
            "gas_id": np.zeros(int(s.sum()), np.int64), "star_id": p.ids[s][o],
            "star_mass": p.mass[s][o]})
    return run_dir
