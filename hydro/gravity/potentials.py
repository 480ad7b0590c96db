"""Static spherical potentials for the dark haloes of the thesis galaxies (reference sheet 1.3).

Every potential has ``density(r)``, ``enclosed_mass(r)``, ``potential(r)``,
``circular_velocity(r)`` (vectorised over radii r >= 0) and ``acceleration(pos)`` for positions
(..., 3) relative to the halo centre, with

    M(r) = 4 pi int_0^r s^2 rho(s) ds,     v_c = sqrt(G M(r) / r),     a = -G M(r) x / r^3,
    Phi(r) = -G M(r) / r - 4 pi G int_r^inf s rho(s) ds         (Phi -> 0 at infinity).

Code units (kpc, Msun, km/s; rho in Msun/kpc^3, Phi in (km/s)^2, a in (km/s)^2/kpc) with
G = hydro.units.G_CODE by default; pass G = 1 for dimensionless use.

- ``NFW(rho_s, r_s)``: rho = rho_s / (x (1 + x)^2), x = r / r_s (seed eq. 2.27, ch. 2 disk with
  rho_s = 4e7 Msun/kpc^3, r_s = 6 kpc); M = 4 pi rho_s r_s^3 (ln(1 + x) - x / (1 + x)),
  Phi = -4 pi G rho_s r_s^3 ln(1 + x) / r. Untruncated (the thesis gives no truncation), so
  M(r) grows like ln r.
- ``CoredGaussian(rho0, r_core, r_cut)``: rho = rho0 exp(-r^2/r_cut^2) / (1 + r^2/r_core^2), the
  dwarf haloes of chs. 3-6 (eqs. 4.3, 5.4, 6.35; eq. 3.13 as printed lacks the factor r_core^2,
  and chs. 4-6 call the cutoff r_c and the core gamma: here always r_core and r_cut). M(r) and
  Phi(r) are tabulated (``Tabulated``); the total mass has the closed form
  M_tot = 4 pi rho0 r_core^2 [(sqrt(pi)/2) r_cut - (pi/2) r_core erfcx(r_core / r_cut)].
- ``Tabulated(density, r_min, r_max)``: any spherical density, by quadrature on a log grid.
- ``Plummer(M, a)``: rho = 3 M / (4 pi a^3) (1 + r^2/a^2)^(-5/2), M(r) = M r^3 / (r^2 + a^2)^(3/2),
  Phi = -G M / sqrt(r^2 + a^2).
- ``Hernquist(M, a)``: rho = M a / (2 pi r (r + a)^3), M(r) = M r^2 / (r + a)^2, Phi = -G M/(r + a).
"""
from __future__ import annotations

import numpy as np
from scipy.special import erfcx

from hydro.units import G_CODE

from . import _validate

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)


def _radii(r) -> np.ndarray:
    r = np.asarray(r, dtype=np.float64)
    if not np.all(np.isfinite(r)) or np.any(r < 0.0):
        raise ValueError("radii must be finite and >= 0; pass distances from the halo centre")
    return r


class SphericalPotential:
    """Common interface; subclasses give density, enclosed_mass and potential of radius."""

    G: float = G_CODE

    def density(self, r):
        raise NotImplementedError

    def enclosed_mass(self, r):
        raise NotImplementedError

    def potential(self, r):
        raise NotImplementedError

    def circular_velocity(self, r):
        """v_c = sqrt(G M(r) / r) (0 at r = 0)."""
        r = _radii(r)
        M = self.enclosed_mass(r)
        with np.errstate(divide="ignore", invalid="ignore"):
            v2 = np.where(r > 0.0, self.G * M / np.where(r > 0.0, r, 1.0), 0.0)
        return np.sqrt(v2)

    def acceleration(self, pos):
        """a = -G M(r) x / r^3 for positions x of shape (..., 3) (0 at the centre)."""
        x = np.asarray(pos, dtype=np.float64)
        if x.shape[-1:] != (3,):
            raise ValueError(f"positions must have shape (..., 3); got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("positions are NaN or infinite; fix the coordinates")
        r = np.sqrt((x * x).sum(axis=-1))
        M = self.enclosed_mass(r)
        safe = np.where(r > 0.0, r, 1.0)
        g = np.where(r > 0.0, -self.G * M / safe ** 3, 0.0)
        return g[..., None] * x


class NFW(SphericalPotential):
    """Navarro-Frenk-White halo, seed eq. 2.27 (closed forms in the module docstring)."""

    def __init__(self, rho_s: float, r_s: float, G: float = G_CODE):
        self.rho_s = _validate.positive(rho_s, "rho_s")
        self.r_s = _validate.positive(r_s, "r_s")
        self.G = _validate.positive(G, "G")

    def density(self, r):
        x = _radii(r) / self.r_s
        with np.errstate(divide="ignore"):
            return self.rho_s / (x * (1.0 + x) ** 2)

    def enclosed_mass(self, r):
        x = _radii(r) / self.r_s
        # ln(1+x) - x/(1+x) cancels for small x: series x^2/2 - 2x^3/3 + 3x^4/4 - 4x^5/5
        series = x * x * (0.5 + x * (-2.0 / 3.0 + x * (0.75 - 0.8 * x)))
        exact = np.log1p(x) - x / (1.0 + x)
        f = np.where(x < 1e-3, series, exact)
        return 4.0 * np.pi * self.rho_s * self.r_s ** 3 * f

    def potential(self, r):
        x = _radii(r) / self.r_s
        safe = np.where(x > 0.0, x, 1.0)
        f = np.where(x > 0.0, np.log1p(x) / safe, 1.0)
        return -4.0 * np.pi * self.G * self.rho_s * self.r_s ** 2 * f


class Plummer(SphericalPotential):
    """Plummer sphere of mass M and scale length a."""

    def __init__(self, M: float, a: float, G: float = G_CODE):
        self.M = _validate.positive(M, "M")
        self.a = _validate.positive(a, "a")
        self.G = _validate.positive(G, "G")

    def density(self, r):
        r = _radii(r)
        return 3.0 * self.M / (4.0 * np.pi * self.a ** 3) * (1.0 + (r / self.a) ** 2) ** -2.5

    def enclosed_mass(self, r):
        r = _radii(r)
        return self.M * r ** 3 / (r * r + self.a ** 2) ** 1.5

    def potential(self, r):
        r = _radii(r)
        return -self.G * self.M / np.sqrt(r * r + self.a ** 2)

    def sample(self, n: int, seed=0, r_max: float | None = None) -> np.ndarray:
        """n positions (n, 3) drawn from the density: r = a (X^(-2/3) - 1)^(-1/2) for X uniform
        in [0, M(r_max)/M) (r_max None: untruncated), isotropic directions. ``seed``: a seed
        or a numpy Generator (then its draws continue from there)."""
        rng = np.random.default_rng(seed)
        top = 1.0 if r_max is None else float(self.enclosed_mass(r_max) / self.M)
        X = top * rng.random(n)                  # [0, top): r finite
        with np.errstate(divide="ignore"):
            r = self.a / np.sqrt(X ** (-2.0 / 3.0) - 1.0)
        mu = rng.uniform(-1.0, 1.0, n)
        ph = rng.uniform(0.0, 2.0 * np.pi, n)
        s = np.sqrt(1.0 - mu * mu)
        return r[:, None] * np.column_stack([s * np.cos(ph), s * np.sin(ph), mu])


class Hernquist(SphericalPotential):
    """Hernquist (1990) sphere of mass M and scale length a."""

    def __init__(self, M: float, a: float, G: float = G_CODE):
        self.M = _validate.positive(M, "M")
        self.a = _validate.positive(a, "a")
        self.G = _validate.positive(G, "G")

    def density(self, r):
        r = _radii(r)
        with np.errstate(divide="ignore"):
            return self.M * self.a / (2.0 * np.pi * r * (r + self.a) ** 3)

    def enclosed_mass(self, r):
        r = _radii(r)
        return self.M * r * r / (r + self.a) ** 2

    def potential(self, r):
        r = _radii(r)
        return -self.G * self.M / (r + self.a)


class Tabulated(SphericalPotential):
    """M(r) and Phi(r) of a spherical density by quadrature, as Fi's fixed halo table.

    ``density`` is a vectorised function of radius. On a log grid r_0 = r_min ... r_max of
    ``n`` points (>= 2000), M(r_k) is the cumulative 8-point Gauss-Legendre quadrature of
    4 pi s^2 rho over each grid interval (and over [0, r_min]), and
    I(r_k) = 4 pi int_{r_k}^{r_max} s rho ds likewise from the outside in, so that
    Phi(r_k) = -G M(r_k) / r_k - G (I(r_k) + I_tail). Between nodes M and Phi are cubic Hermite
    interpolants in ln r with the exact node derivatives dM/dln r = 4 pi r^3 rho and
    dPhi/dln r = G M / r (Fi interpolates M the same way and Phi linearly).

    Beyond r_max the density is continued as a power law rho ~ r^-k, k = -dln rho/dln r at
    r_max (negligible for the Gaussian cutoff at r_max = 10 r_cut): that adds
    4 pi rho(r_max) r_max^3 / (k - 3) to the total mass and 4 pi rho r_max^2 / (k - 2) to I;
    outside r_max, M = M_tot and Phi = -G M_tot / r. Inside r_min, M = M(r_0) (r/r_0)^q with the
    local slope q = dln M/dln r at r_0 (q = 3 for a core, 2 for a 1/r cusp) and Phi follows
    from dPhi/dr = G M / r^2.
    """

    def __init__(self, density, r_min: float, r_max: float, n: int = 4000,
                 G: float = G_CODE):
        r_min = _validate.positive(r_min, "r_min")
        r_max = _validate.positive(r_max, "r_max")
        if not r_max > r_min:
            raise ValueError(f"r_max must exceed r_min; got r_min = {r_min}, r_max = {r_max}")
        if int(n) < 2000:
            raise ValueError(f"the table needs n >= 2000 points; got {n}")
        self.G = _validate.positive(G, "G")
        self._rho = density
        r = np.geomspace(r_min, r_max, int(n))
        rho = np.asarray(density(r), dtype=np.float64)
        if rho.shape != r.shape or not np.all(np.isfinite(rho)) or np.any(rho < 0.0):
            raise ValueError("density(r) must return finite values >= 0 of the shape of r")

        def gl(a, b, f):
            mid, half = 0.5 * (a + b), 0.5 * (b - a)
            s = mid[:, None] + half[:, None] * _GL_NODES[None, :]
            return half * (f(s) * _GL_WEIGHTS[None, :]).sum(axis=1)

        shell = lambda s: 4.0 * np.pi * s * s * density(s)   # noqa: E731
        outer = lambda s: 4.0 * np.pi * s * density(s)       # noqa: E731
        M0 = gl(np.array([0.0]), r[:1], shell)[0]
        M = M0 + np.concatenate([[0.0], np.cumsum(gl(r[:-1], r[1:], shell))])
        dI = gl(r[:-1], r[1:], outer)
        I = np.concatenate([np.cumsum(dI[::-1])[::-1], [0.0]])
        k = -np.log(rho[-1] / rho[-2]) / np.log(r[-1] / r[-2]) if rho[-1] > 0.0 else np.inf
        if rho[-1] > 0.0 and not k > 3.0:
            raise ValueError(f"the density falls off as r^-{k:.3g} at r_max = {r_max}, so the "
                             "mass diverges; truncate the density or use a closed form (NFW)")
        tail_M = 4.0 * np.pi * rho[-1] * r_max ** 3 / (k - 3.0) if np.isfinite(k) else 0.0
        tail_I = 4.0 * np.pi * rho[-1] * r_max ** 2 / (k - 2.0) if np.isfinite(k) else 0.0
        self.r, self.rho_table, self.M = r, rho, M
        self.total_mass = M[-1] + tail_M
        self.Phi = -self.G * M / r - self.G * (I + tail_I)
        self._lnr = np.log(r)
        self._dM = 4.0 * np.pi * r ** 3 * rho          # dM / dln r
        self._dPhi = self.G * M / r                      # dPhi / dln r
        self._q = self._dM[0] / M[0] if M[0] > 0.0 else 3.0

    def density(self, r):
        return np.asarray(self._rho(_radii(r)), dtype=np.float64)

    def _hermite(self, r, y, dy):
        t_ln = np.log(np.clip(r, self.r[0], self.r[-1]))
        k = np.clip(np.searchsorted(self._lnr, t_ln) - 1, 0, self.r.size - 2)
        h = self._lnr[k + 1] - self._lnr[k]
        t = (t_ln - self._lnr[k]) / h
        t2, t3 = t * t, t * t * t
        return ((2 * t3 - 3 * t2 + 1) * y[k] + (t3 - 2 * t2 + t) * h * dy[k]
                + (-2 * t3 + 3 * t2) * y[k + 1] + (t3 - t2) * h * dy[k + 1])

    def enclosed_mass(self, r):
        r = _radii(r)
        r0, M0, q = self.r[0], self.M[0], self._q
        inner = M0 * (r / r0) ** q
        return np.where(r < r0, inner, np.where(r > self.r[-1], self.total_mass,
                                                self._hermite(r, self.M, self._dM)))

    def potential(self, r):
        r = _radii(r)
        r0, M0, q = self.r[0], self.M[0], self._q
        # Phi(r) = Phi(r0) - G M0 / r0^q int_r^r0 s^(q-2) ds
        rr = np.minimum(r, r0)
        if abs(q - 1.0) > 1e-12:
            integral = (r0 ** (q - 1.0) - rr ** (q - 1.0)) / (q - 1.0)
        else:
            integral = np.log(r0 / np.where(rr > 0, rr, r0))
        inner = self.Phi[0] - self.G * M0 / r0 ** q * integral
        safe = np.where(r > 0.0, r, 1.0)
        outside = -self.G * self.total_mass / safe
        return np.where(r < r0, inner, np.where(r > self.r[-1], outside,
                                                self._hermite(r, self.Phi, self._dPhi)))


class CoredGaussian(Tabulated):
    """rho = rho0 exp(-r^2/r_cut^2) / (1 + r^2/r_core^2) (seed eqs. 3.13 corrected, 4.3, 5.4,
    6.35), tabulated on n log-spaced radii from 1e-4 min(r_core, r_cut) to 10 r_cut.
    ``total_mass`` is the closed form of the module docstring (the table is checked against it
    in the tests); the central acceleration is a -> -(4 pi / 3) G rho0 r."""

    def __init__(self, rho0: float, r_core: float, r_cut: float, n: int = 4000,
                 G: float = G_CODE):
        self.rho0 = _validate.positive(rho0, "rho0")
        self.r_core = _validate.positive(r_core, "r_core")
        self.r_cut = _validate.positive(r_cut, "r_cut")
        rho0, rc, rt = self.rho0, self.r_core, self.r_cut

        def density(r):
            r = np.asarray(r, dtype=np.float64)
            return rho0 * np.exp(-(r / rt) ** 2) / (1.0 + (r / rc) ** 2)

        super().__init__(density, 1e-4 * min(rc, rt), 10.0 * rt, n=n, G=G)
        self.table_mass = self.total_mass
        self.total_mass = (4.0 * np.pi * rho0 * rc * rc
                           * (0.5 * np.sqrt(np.pi) * rt - 0.5 * np.pi * rc * erfcx(rc / rt)))
