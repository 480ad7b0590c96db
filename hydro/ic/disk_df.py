"""Stationary planar disks: orbits drawn from a distribution function of the integrals.

A disk whose stars are spread uniformly over the angles of their orbits is stationary in a
fixed axisymmetric potential whatever the distribution of the integrals (Jeans' theorem), so
it has nothing to phase-mix. A moment-based disk (Gaussian velocities with the right first
and second moments) does not have that property: its excess radial energy stays as a coherent
ring pattern, for ever in a harmonic core (all orbits share kappa), where it cannot phase-mix.

The integrals here are those of the Shu (1969, ApJ 158, 505) / Dehnen (1999, AJ 118, 1201)
warm disk, in guiding-centre form:

    L_z = R_L v_c(R_L),   E = E_c(L_z) + E_R,

with the guiding radius R_L drawn from a tabulated density p(R_L) (the target surface
density to begin with, then corrected until the disk's actual Sigma(R) matches the target:
``DiskDF.correct``) and the radial energy E_R above the circular orbit exponential
with mean sigma^2(R_L), the parameter of the radial dispersion (Shu's f ~ exp(-E_R/sigma^2),
truncated at the energy whose apocentre is the potential table's end, so every orbit is bound;
the density of states 1/Omega_R(E, L) is left out, which makes the DF a slightly different
function of the integrals and changes nothing about stationarity). <E_R>(R_L) starts as the
target sigma_R^2 and is corrected like p until the stars' <v_R^2>(R) matches the target
(in the epicycle limit <v_R^2> = <E_R>: ``sample_disk``).

Each star is then put on its orbit at a phase uniform in time: with the turning points
R_p < R_L < R_a of Phi_eff(R) = Phi(R) + L^2/(2 R^2) = E and R(theta) = R_m - a cos(theta)
(R_m, a the mid-point and half-width of [R_p, R_a]), the time spent in d(theta) is

    dt = (dR/dtheta) / |v_R| = a sin(theta) / sqrt(2 (E - Phi_eff(R(theta)))) d(theta),

finite at the turning points; theta is drawn from this weight (``N_THETA`` mid-point nodes,
linear inside a node), the sign of v_R = +-sqrt(2 (E - Phi_eff)) at random, v_phi = L / R,
phi uniform. In the epicycle limit (a << R_L) theta is uniform, R = R_L - X cos(theta),
v_R = kappa X sin(theta): the usual epicycle.

The potential is planar, Phi(R) = int_0^R dPhi/dR dR' from a table of dPhi/dR
(``PlanarPotential``); for a thick disk the caller passes the radial pull averaged over the
stars' vertical distribution. Code units of the caller (kpc, km/s) throughout; no time loop.
"""
from __future__ import annotations

import numpy as np

N_THETA = 64                    # nodes of the radial phase per orbit
_BISECT = 45                    # bisection steps for the turning points (2^-45 of the bracket)


class PlanarPotential:
    """Phi(R) = int_0^R g(R') dR' from g = dPhi/dR > 0 tabulated at R[0] = 0 < ... < R[-1]
    (cumulative trapezoid on the nodes, linear between them); beyond R[-1] a Kepler tail
    g = g(R[-1]) (R[-1]/R)^2. ``vc2`` = R g, ``omega2`` = g / R (constant below R[1])."""

    def __init__(self, R, g):
        R = np.asarray(R, dtype=np.float64)
        g = np.asarray(g, dtype=np.float64)
        if R[0] != 0.0 or np.any(np.diff(R) <= 0) or np.any(g[1:] <= 0):
            raise ValueError("PlanarPotential needs R from 0 increasing and dPhi/dR > 0")
        self.R, self.g = R, g
        self.phi_tab = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(R))])
        self.r_end = R[-1]
        self._gm = g[-1] * R[-1] ** 2          # G M of the Kepler tail

    def phi(self, R):
        R = np.asarray(R, dtype=np.float64)
        inner = np.interp(R, self.R, self.phi_tab)
        outer = self.phi_tab[-1] + self._gm * (1.0 / self.r_end - 1.0 / np.maximum(R, 1e-300))
        return np.where(R <= self.r_end, inner, outer)

    def dphi(self, R):
        R = np.asarray(R, dtype=np.float64)
        return np.where(R <= self.r_end, np.interp(R, self.R, self.g),
                        self._gm / np.maximum(R, 1e-300) ** 2)

    def omega2(self, R):
        R = np.maximum(np.asarray(R, dtype=np.float64), self.R[1])
        return self.dphi(R) / R

    def vc2(self, R):
        return np.asarray(R, dtype=np.float64) * self.dphi(R)


def turning_points(pot: PlanarPotential, L, E, R_L):
    """Pericentre and apocentre of orbits (L, E) about guiding radii R_L: the roots of
    Phi_eff(R) = E on (0, R_L] and [R_L, inf), by vectorised bisection."""
    def excess(R):                            # E - Phi_eff(R): > 0 inside the orbit
        return E - pot.phi(R) - 0.5 * (L / R) ** 2
    lo, hi = np.full_like(R_L, 1e-12) * R_L, R_L.copy()     # pericentre: excess(lo) < 0
    for _ in range(_BISECT):
        mid = 0.5 * (lo + hi)
        inside = excess(mid) > 0
        hi = np.where(inside, mid, hi)
        lo = np.where(inside, lo, mid)
    r_p = hi
    lo, hi = R_L.copy(), 2.0 * R_L
    for _ in range(64):                       # expand until the apocentre is bracketed
        out = excess(hi) > 0
        if not out.any():
            break
        hi = np.where(out, 2.0 * hi, hi)
    else:
        raise ValueError(f"{int(out.sum())} orbit(s) unbound in the planar potential (E above "
                         "Phi_eff at 2^64 R_L); cap their radial energy (sample_disk does)")
    for _ in range(_BISECT):
        mid = 0.5 * (lo + hi)
        inside = excess(mid) > 0
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    return r_p, lo


def place_on_orbits(pot: PlanarPotential, R_L, E_R, u_phase, sign, chunk=50000):
    """Radius and planar velocities of stars on the orbits (R_L, E_R) at the time phases
    u_phase in [0, 1) (module docstring): (R, v_R, v_phi). ``sign`` (+-1) the sign of v_R."""
    R_L = np.asarray(R_L, dtype=np.float64)
    out = [np.empty_like(R_L) for _ in range(3)]
    th = (np.arange(N_THETA) + 0.5) * (np.pi / N_THETA)
    for s in range(0, len(R_L), chunk):
        sl = slice(s, s + chunk)
        rl = R_L[sl]
        L = rl * np.sqrt(pot.vc2(rl))
        E = pot.phi(rl) + 0.5 * pot.vc2(rl) + E_R[sl]
        r_p, r_a = turning_points(pot, L, E, rl)
        rm, a = 0.5 * (r_a + r_p), 0.5 * (r_a - r_p)
        Rk = rm[:, None] - a[:, None] * np.cos(th)[None, :]
        ex = E[:, None] - pot.phi(Rk) - 0.5 * (L[:, None] / Rk) ** 2
        w = a[:, None] * np.sin(th)[None, :] / np.sqrt(np.maximum(ex, 1e-300))
        cold = a < 1e-9 * rl                  # circular to round-off: uniform in theta
        w[cold] = 1.0
        c = np.cumsum(w, axis=1)
        c = np.concatenate([np.zeros((len(rl), 1)), c / c[:, -1:]], axis=1)
        u = u_phase[sl]
        k = np.clip((c < u[:, None]).sum(axis=1) - 1, 0, N_THETA - 1)
        rows = np.arange(len(rl))
        frac = (u - c[rows, k]) / np.maximum(c[rows, k + 1] - c[rows, k], 1e-300)
        theta = (k + frac) * (np.pi / N_THETA)
        R = rm - a * np.cos(theta)
        ex = np.maximum(E - pot.phi(R) - 0.5 * (L / R) ** 2, 0.0)
        out[0][sl], out[1][sl], out[2][sl] = R, sign[sl] * np.sqrt(2.0 * ex), L / R
    return tuple(out)


def _ring_ratio(values, smooth):
    """Running mean over 2 smooth + 1 rings (edge values repeated): the corrections are
    measured from a finite sample, and their Poisson noise must not be fitted."""
    if not smooth:
        return values
    pad = np.pad(values, smooth, mode="edge")
    return np.convolve(pad, np.ones(2 * smooth + 1) / (2 * smooth + 1), mode="valid")


class DiskDF:
    """The guiding-centre DF on nodes over [0, R_max] (linear between nodes): the guiding
    radius density p(R_L), drawn by inverse CDF from fixed uniforms (a corrected p moves the
    same orbits), and the mean radial energy s2(R_L) = <E_R> [(km/s)^2]."""

    def __init__(self, R_nodes, p_nodes, s2_nodes):
        self.R = np.asarray(R_nodes, dtype=np.float64)
        self.p = np.asarray(p_nodes, dtype=np.float64)
        self.s2 = np.asarray(s2_nodes, dtype=np.float64)

    def draw(self, u):
        seg = 0.5 * (self.p[1:] + self.p[:-1]) * np.diff(self.R)
        cdf = np.concatenate([[0.0], np.cumsum(seg)])
        return np.interp(u * cdf[-1], cdf, self.R)

    def sigma2(self, R_L):
        return np.interp(R_L, self.R, self.s2)

    def correct(self, R, vR, target_sigma, target_s2, edges, smooth=2, apply=True):
        """p *= Sigma_target / Sigma and s2 *= sigma_R,target^2 / <v_R^2>, both measured from
        stars at radii R with radial velocities vR in the rings ``edges`` (each ratio a
        running mean over 2 smooth + 1 rings; beyond the last ring the last ring's ratio).
        Returns the rms |ratio - 1| of Sigma and of sigma_R^2, measured before the
        correction (``apply`` False: only measured)."""
        area = np.pi * np.diff(edges ** 2)
        n = np.histogram(R, edges)[0].astype(np.float64)
        v2 = np.histogram(R, edges, weights=vR ** 2)[0]
        Rc = 0.5 * (edges[1:] + edges[:-1])
        tgt = target_sigma(Rc)
        tgt = tgt / np.sum(tgt * area)
        sig = n / area / len(R)
        r_sig = np.where(n > 0, tgt / np.maximum(sig, 1e-300), 1.0)
        r_s2 = np.where(n > 0, target_s2(Rc) * n / np.maximum(v2, 1e-300), 1.0)
        r_sig, r_s2 = _ring_ratio(r_sig, smooth), _ring_ratio(r_s2, smooth)
        if apply:
            self.p = self.p * np.interp(self.R, Rc, r_sig)
            self.s2 = self.s2 * np.interp(self.R, Rc, r_s2)
        return (float(np.sqrt(np.mean((r_sig - 1.0) ** 2))),
                float(np.sqrt(np.mean((r_s2 - 1.0) ** 2))))


def sample_disk(pot: PlanarPotential, target_sigma, target_s2, R_max, n, rng, n_iter=8,
                n_fit=60000, edges=None):
    """A stationary planar disk of n stars in ``pot`` whose surface density follows
    ``target_sigma(R)`` on [0, R_max] (shape only) and whose radial velocity dispersion
    follows sigma_R^2 = ``target_s2(R)`` [(km/s)^2]. The DF (``DiskDF``) starts from
    p = 2 pi R Sigma_target and <E_R> = target_s2 at the guiding radius and gets ``n_iter``
    corrections, each measured on the same ``n_fit`` auxiliary orbits (their own random
    numbers); the n stars are drawn from the final DF. Returns (R, v_R, v_phi, info);
    info["residual"]: the rms relative mismatch of (Sigma, sigma_R^2) of the fit orbits per
    correction, the last entry after the final correction."""
    nodes = np.linspace(0.0, R_max, 257)
    df = DiskDF(nodes, 2.0 * np.pi * nodes * target_sigma(nodes), target_s2(nodes))
    if edges is None:
        edges = R_max * np.linspace(0.0, 1.0, 41) ** 1.5

    def orbits(m, gen):
        u_R, u_E, u_ph = gen.random(m), gen.random(m), gen.random(m)
        sign = np.where(gen.random(m) < 0.5, -1.0, 1.0)
        return u_R, u_E, u_ph, sign

    r_cap = pot.r_end

    def draw(u_R, u_E, u_ph, sign):
        # E_R / <E_R> ~ Exp(1), truncated where the apocentre would pass the potential
        # table's end: a hot centre's exponential tail holds unbound orbits (seen: 6 of 2e4
        # disk stars placed at 1e57-1e59 kpc). Where e_max > 38 the truncation is below
        # round-off, and e is -log1p(-u_E) to the last bit.
        R_L = np.maximum(df.draw(u_R), 1e-6 * R_max)
        s2, vc2 = df.sigma2(R_L), pot.vc2(R_L)
        e_max = (pot.phi(r_cap) + 0.5 * R_L ** 2 * vc2 / r_cap ** 2 - pot.phi(R_L)
                 - 0.5 * vc2) / s2
        e = -np.log1p(u_E * np.expm1(-e_max))
        return R_L, place_on_orbits(pot, R_L, e * s2, u_ph, sign)

    fit = orbits(n_fit, np.random.default_rng(rng.integers(2 ** 63)))
    res = []
    for it in range(n_iter + 1):
        _, (R, vR, _) = draw(*fit)
        res.append(df.correct(R, vR, target_sigma, target_s2, edges, apply=it < n_iter))
    R_L, (R, vR, vphi) = draw(*orbits(n, rng))
    return R, vR, vphi, {"residual": res, "R_L": R_L, "df": df}
