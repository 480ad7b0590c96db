"""The Sedov-Taylor point explosion in a uniform medium (spherical, strong shock).

R_s(t) = xi_0 (E t^2 / rho_0)^(1/5). With u = Rdot f(xi), rho = rho_0 g(xi), p = rho_0 Rdot^2 h(xi)
and xi = r / R_s, the Euler equations become (Rdot = 2 R / (5 t)):

    (f - xi) g' + g f' + 2 f g / xi = 0                   (mass)
    (f - xi) f' + h' / g = 3 f / 2                        (momentum)
    (f - xi) (h'/h - gamma g'/g) = 3                      (entropy)

with the strong-shock values f(1) = 2/(gamma+1), g(1) = (gamma+1)/(gamma-1), h(1) = 2/(gamma+1).
Energy conservation fixes xi_0: E = (16 pi / 25) xi_0^5 E I, I = int_0^1 xi^2 (g f^2/2 + h/(gamma-1)).
We integrate inward from the shock to small xi with an adaptive ODE solver; for gamma = 5/3 this
gives xi_0 = 1.15167 (Kim & Ostriker 2015; ism-data.md section 10), which the tests check.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import quad, solve_ivp


def _rhs(xi, y, gamma):
    f, g, h = y
    a = f - xi
    M = np.array([[g, a, 0.0], [a, 0.0, 1.0 / g], [0.0, -gamma * a / g, a / h]])
    b = np.array([-2.0 * f * g / xi, 1.5 * f, 3.0])
    return np.linalg.solve(M, b)


@lru_cache(maxsize=8)
def _profile(gamma: float):
    y1 = [2.0 / (gamma + 1.0), (gamma + 1.0) / (gamma - 1.0), 2.0 / (gamma + 1.0)]
    sol = solve_ivp(_rhs, (1.0, 1e-4), y1, args=(gamma,), rtol=1e-11, atol=1e-14,
                    dense_output=True, method="DOP853")

    def integrand(xi):
        f, g, h = sol.sol(xi)
        return xi**2 * (0.5 * g * f * f + h / (gamma - 1.0))

    I, _ = quad(integrand, 1e-4, 1.0, limit=200, epsabs=1e-13, epsrel=1e-12)
    xi0 = (25.0 / (16.0 * np.pi * I)) ** 0.2
    return sol, xi0


def shock_constant(gamma: float = 5.0 / 3.0) -> float:
    """xi_0 in R_s = xi_0 (E t^2 / rho_0)^(1/5)."""
    return _profile(float(gamma))[1]


def shock_radius(t, E=1.0, rho0=1.0, gamma=5.0 / 3.0):
    return shock_constant(gamma) * (E * np.asarray(t) ** 2 / rho0) ** 0.2


def kinetic_radius_ratio(gamma: float = 5.0 / 3.0) -> float:
    """<r>_K / R_s, the kinetic-energy-weighted mean radius of the self-similar solution,

        <r>_K = int rho u^2 r^3 dr / int rho u^2 r^2 dr   ->   int g f^2 xi^3 / int g f^2 xi^2,

    (0.933 for gamma = 5/3: the kinetic energy sits in the shell behind the shock). A particle
    code measures <r>_K = sum m v^2 r / sum m v^2 from positions and velocities alone, with no
    density estimate and no threshold, so R_K = <r>_K / ratio is a shock radius free of the
    kernel smoothing that biases radii read off a binned density profile.
    """
    sol, _ = _profile(float(gamma))

    def moment(k):
        return quad(lambda xi: (lambda f, g, h: g * f * f * xi ** k)(*sol.sol(xi)),
                    1e-4, 1.0, limit=200, epsabs=1e-14, epsrel=1e-12)[0]

    return moment(3) / moment(2)


def kinetic_radius(pos, vel, mass, centre, box=None, gamma: float = 5.0 / 3.0) -> float:
    """Shock radius R_K = <r>_K / kinetic_radius_ratio(gamma) of a particle set, with
    <r>_K = sum m v^2 r / sum m v^2 about ``centre`` (minimum image if ``box`` is periodic)."""
    d = np.asarray(pos, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    if box is not None:
        b = np.broadcast_to(np.asarray(box, dtype=np.float64), d.shape[1:])
        d -= b * np.round(d / b)
    r = np.sqrt((d * d).sum(axis=1))
    w = np.asarray(mass) * (np.asarray(vel) ** 2).sum(axis=1)
    return float((w * r).sum() / w.sum() / kinetic_radius_ratio(gamma))


def profile(r, t, E=1.0, rho0=1.0, gamma=5.0 / 3.0):
    """(rho, u, p) of the self-similar solution at radii r and time t (0 outside the shock)."""
    sol, xi0 = _profile(float(gamma))
    R = xi0 * (E * t * t / rho0) ** 0.2
    Rdot = 0.4 * R / t
    xi = np.asarray(r, dtype=np.float64) / R
    rho = np.full_like(xi, rho0)
    u = np.zeros_like(xi)
    p = np.zeros_like(xi)
    inside = (xi <= 1.0) & (xi >= 1e-4)
    f, g, h = sol.sol(xi[inside])
    rho[inside], u[inside], p[inside] = rho0 * g, Rdot * f, rho0 * Rdot**2 * h
    core = xi < 1e-4
    rho[core] = 0.0
    p[core] = rho0 * Rdot**2 * sol.sol(1e-4)[2]
    return rho, u, p
