"""Code units against CGS constants and quantity parsing (hydro.units)."""
from __future__ import annotations

import pytest

from hydro.units import CODE, GYR, K_B, M_H, NONE, parse_quantity, specific_energy_to_temperature


def test_code_units_against_cgs_constants():
    """The derived code units (kpc, Msun, km/s) against their textbook values.

    kpc / (km/s) = 0.9778 Gyr (4 digits), Msun / kpc^3 = 6.768e-32 g cm^-3 (4 digits),
    G = 4.30091e-6 kpc (km/s)^2 / Msun (6 digits; from CODATA 2018 G and the IAU 2015 solar
    mass parameter, 4.300917e-6). A 365-day year moves the first by 7e-4, Msun = 1.989e33
    the last by 3e-4.
    """
    assert CODE.time == pytest.approx(3.0856775814913673e16, rel=1e-15)   # s
    assert CODE.time / GYR == pytest.approx(0.9778, abs=5e-5)
    assert CODE.density == pytest.approx(6.768e-32, rel=1e-4)
    assert CODE.specific_energy == 1e10                                    # erg / g
    assert CODE.G == pytest.approx(4.30091e-6, rel=3e-6)
    assert NONE.G == 1.0 and NONE.time == 1.0
    # quantities with units, to the code system and back
    assert parse_quantity("1 km/s", "velocity", CODE) == pytest.approx(1.0, rel=1e-15)
    assert parse_quantity("1 Gyr", "time", CODE) == pytest.approx(1 / 0.977792, rel=1e-6)
    assert parse_quantity("1 Msun pc^-3", "density", CODE) == pytest.approx(1e9, rel=1e-12)
    assert parse_quantity("1e10 erg/g", "specific_energy", CODE) == pytest.approx(1.0, rel=1e-15)
    assert parse_quantity("2 kpc", "length", CODE) == 2.0
    assert parse_quantity("1e4 K", "temperature", CODE) == 1e4
    with pytest.raises(ValueError, match="dimension"):
        parse_quantity("3 km s", "velocity", CODE)
    # T <-> u for mu = 1: u = k_B T / ((gamma - 1) m_H) = 1.2375e12 erg/g at 1e4 K
    assert specific_energy_to_temperature(1.5 * K_B * 1e4 / M_H, 1.0) == pytest.approx(1e4, rel=1e-14)
    assert 1.5 * K_B * 1e4 / M_H == pytest.approx(1.2375e12, rel=1e-4)
