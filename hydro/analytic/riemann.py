"""Exact solution of the Riemann problem of gas dynamics (ideal gas, planar).

Toro (2009), Riemann Solvers and Numerical Methods for Fluid Dynamics, ch. 4: the star-region
pressure p* solves f_L(p*) + f_R(p*) + (u_R - u_L) = 0 with the shock/rarefaction functions

    f_K(p) = (p - p_K) sqrt(A_K / (p + B_K))                       p > p_K (shock)
           = 2 c_K/(gamma-1) ((p/p_K)^((gamma-1)/(2 gamma)) - 1)    p <= p_K (rarefaction)
    A_K = 2 / ((gamma+1) rho_K),  B_K = (gamma-1)/(gamma+1) p_K,

solved by Newton iteration; the solution is then sampled in the self-similar variable x/t.
"""
from __future__ import annotations

import numpy as np


def _f(p, rho, pk, ck, gamma):
    if p > pk:
        A = 2.0 / ((gamma + 1.0) * rho)
        B = (gamma - 1.0) / (gamma + 1.0) * pk
        s = np.sqrt(A / (p + B))
        return (p - pk) * s, s * (1.0 - 0.5 * (p - pk) / (B + p))
    r = p / pk
    return (2.0 * ck / (gamma - 1.0) * (r ** ((gamma - 1.0) / (2.0 * gamma)) - 1.0),
            1.0 / (rho * ck) * r ** (-(gamma + 1.0) / (2.0 * gamma)))


def star_state(left, right, gamma):
    """(p*, u*) of the Riemann problem; left/right = (rho, u, p)."""
    rl, ul, pl = left
    rr, ur, pr = right
    cl, cr = np.sqrt(gamma * pl / rl), np.sqrt(gamma * pr / rr)
    if 2.0 * (cl + cr) / (gamma - 1.0) <= ur - ul:
        raise ValueError("the initial states generate a vacuum; no star region exists")
    p = max(1e-12, 0.5 * (pl + pr) - 0.125 * (ur - ul) * (rl + rr) * (cl + cr))
    for _ in range(100):
        fl, dl = _f(p, rl, pl, cl, gamma)
        fr, dr = _f(p, rr, pr, cr, gamma)
        dp = (fl + fr + ur - ul) / (dl + dr)
        pn = max(1e-14, p - dp)
        if abs(pn - p) <= 1e-14 * (pn + p):
            p = pn
            break
        p = pn
    fl, _ = _f(p, rl, pl, cl, gamma)
    fr, _ = _f(p, rr, pr, cr, gamma)
    return p, 0.5 * (ul + ur) + 0.5 * (fr - fl)


def sample(left, right, gamma, xi):
    """Density, velocity and pressure at self-similar positions xi = (x - x0) / t."""
    rl, ul, pl = left
    rr, ur, pr = right
    ps, us = star_state(left, right, gamma)
    xi = np.asarray(xi, dtype=np.float64)
    rho, u, p = np.empty_like(xi), np.empty_like(xi), np.empty_like(xi)
    g1 = (gamma - 1.0) / (gamma + 1.0)
    for side, (rk, uk, pk), sgn in (("L", left, -1.0), ("R", right, 1.0)):
        ck = np.sqrt(gamma * pk / rk)
        on = (xi < us) if side == "L" else (xi >= us)
        x = xi[on]
        if ps > pk:   # shock
            rs = rk * (ps / pk + g1) / (g1 * ps / pk + 1.0)
            S = uk + sgn * ck * np.sqrt((gamma + 1.0) / (2 * gamma) * ps / pk
                                        + (gamma - 1.0) / (2 * gamma))
            ahead = (x < S) if side == "L" else (x > S)
            r_ = np.where(ahead, rk, rs)
            u_ = np.where(ahead, uk, us)
            p_ = np.where(ahead, pk, ps)
        else:         # rarefaction
            rs = rk * (ps / pk) ** (1.0 / gamma)
            cs = ck * (ps / pk) ** ((gamma - 1.0) / (2 * gamma))
            head, tail = uk + sgn * ck, us + sgn * cs
            if side == "L":
                ahead, inside = x < head, (x >= head) & (x < tail)
            else:
                ahead, inside = x > head, (x <= head) & (x > tail)
            fan_u = 2.0 / (gamma + 1.0) * (-sgn * ck + 0.5 * (gamma - 1.0) * uk + x)
            fan_c = sgn * (2.0 / (gamma + 1.0) * (ck - sgn * 0.5 * (gamma - 1.0) * (uk - x)))
            fan_c = np.abs(fan_c)
            fan_r = rk * (fan_c / ck) ** (2.0 / (gamma - 1.0))
            fan_p = pk * (fan_c / ck) ** (2.0 * gamma / (gamma - 1.0))
            r_ = np.where(ahead, rk, np.where(inside, fan_r, rs))
            u_ = np.where(ahead, uk, np.where(inside, fan_u, us))
            p_ = np.where(ahead, pk, np.where(inside, fan_p, ps))
        rho[on], u[on], p[on] = r_, u_, p_
    return rho, u, p
