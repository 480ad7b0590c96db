"""Equation of state in the entropy formulation (seed eqs. 2.4-2.5, 3.5).

    P = A rho^gamma,   u = A rho^(gamma-1) / (gamma - 1),   c = sqrt(gamma P / rho)

Units: those of the simulation (hydro.units); u is a specific energy.
"""
from __future__ import annotations

import numpy as np


def pressure(A, rho, gamma):
    return A * rho**gamma


def specific_energy(A, rho, gamma):
    """u = A rho^(gamma-1) / (gamma - 1)  (seed eq. 2.5)."""
    return A * rho ** (gamma - 1.0) / (gamma - 1.0)


def entropy_from_energy(u, rho, gamma):
    """A = (gamma - 1) u / rho^(gamma-1)."""
    return (gamma - 1.0) * u / rho ** (gamma - 1.0)


def entropy_from_pressure(P, rho, gamma):
    return P / rho**gamma


def sound_speed(A, rho, gamma):
    return np.sqrt(gamma * A * rho ** (gamma - 1.0))
