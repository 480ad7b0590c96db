"""Stellar populations and the FUV field of the stars (seed ch. 2.3.3, 2.5.2; galaxy-model.md 3).

A library that knows nothing of the time loop (like hydro.ism and hydro.gravity):

- ``ssp``   Fi's Salpeter single-burst tables (data/): ``ssp(Z)`` gives the nearest-Z table
            with L_FUV, N_Lyc, magnitudes, remaining mass and SN rate per Msun formed
            against age [Myr]; ``natal_fraction`` the natal-cloud ramp (25 % -> 100 % in 4 Myr)
- ``fuv``   ``fuv_field``: G0 [Habing] at gas particles from star particles, by direct
            summation or a Barnes-Hut walk of hydro.gravity's oct-tree; ``StarTree`` that
            tree kept between calls and refreshed as the stars move and age
- ``formation``  the Jeans criterion, tau_sf and the delay / stochastic schemes (eqs. 2.20-2.24)
- ``feedback``   the supernova energy a star has released by a given age (eq. 3.16), and how
                 it reaches the gas: SP entropy (eq. 3.6), KF kicks (eq. 3.9), the pressure
                 particle's force and energy (eqs. 3.10, 3.17), momentum corrections

Typical use (kpc, Myr, Msun, erg/s)::

    from hydro import stars
    pop = stars.ssp(0.004)
    L = m_star * stars.natal_fraction(age) * pop.fuv(age)          # erg/s per star
    G0 = stars.fuv_field(gas_pos, star_pos, L, softening=0.05)   # Habing units
"""
from .fuv import HABING, StarTree, fuv_field, inverse_square_factor
from .ssp import BANDS, METALLICITIES, SSP, natal_fraction, ssp

__all__ = ["ssp", "natal_fraction", "fuv_field", "StarTree", "SSP", "METALLICITIES", "BANDS",
           "HABING", "inverse_square_factor"]
