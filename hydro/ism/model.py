"""The thermal model of the neutral ISM: one object bundling ionization, cooling and heating.

``ThermalModel`` selects one of the seed's equilibrium models (ch. 2.4.1) or one of two
analytic alternatives, and evaluates for arrays of particles (cgs throughout):

========================  ==================  ===========================  =================
model                     ionization x_e      cooling                      heating
========================  ==================  ===========================  =================
"A"                       fixed 0.1 (*)       tables, eq. 2.14             eps = 0.05 + CR
"B"                       fixed 0.1 (*)       tables, eq. 2.14             eps eq. 2.16 + CR
"C"                       solved, eq. 2.10    tables, eq. 2.14             eps = 0.05 + CR
"D" (the seed's model)    solved, eq. 2.10    tables, eq. 2.14             eps eq. 2.16 + CR
"dalgarno-mccray"         fixed x_e (0.1)     DM72-type fit (cooling.py)   eps (0.05) + CR
"koyama-inutsuka"         solved (for mu)     KI02 fit                     2e-26 erg/s per H
========================  ==================  ===========================  =================

(*) For A and B the fixed x_e is a floor under collisional ionization:
x_e = max(0.1, x_e^CIE(T)), so that above ~1.2e4 K hot gas ionizes and cools as in CIE
(Gerritsen & Icke 1997 fixed x_e only below ~1.4e4 K, seed ch. 2.3.1); below 1.2e4 K it is
exactly 0.1. The Dalgarno-McCray model keeps x_e fixed at all T (it is a neutral-gas fit).

Rates, per unit volume [erg cm^-3 s^-1]:

    Gamma  = 1e-24 eps n_H (Z f_dust) G0 [x exp(-(T/2e4)^2)]  + n_H zeta_CR E_h(35 eV, x_e)
    Lambda = n_H^2 Lambda*(T; x_e, Z)
    net    = Gamma - Lambda,    t_cool = rho u / |net|

(eqs. 2.13-2.17; the bracketed cutoff is Fi's, see ``heating``; f_dust and Z: see
``abundances``). The KI02 model uses Gamma = 2e-26 n_H and its own Lambda*, no CR terms.

Mean molecular weight (derivation). Per H nucleus the gas holds 1 H (atom or proton),
y_He He, sum_metals A_X metal nuclei and x_e free electrons, and its mass is
m_H (1 + y_He w_He/w_H + sum A_X w_X/w_H) with w the atomic weights. So

    mu = (1 + 3.97 y_He + sum_metals A_X w_X/w_H) / (1 + y_He + sum_metals A_X + x_e),

i.e. the brief's (1 + 4 y_He + metals)/(1 + y_He + x_e) with exact weights and the metal
nuclei counted. mu = 1.250 for neutral solar gas (x_e ~ 4e-4), 1.145 at x_e = 0.1, 0.602
fully ionized. The specific internal energy of the monatomic gas is

    u = (3/2) k T / (mu m_H)  [erg g^-1],   rho = n_H m_H (1 + 3.97 y_He + ...) [g cm^-3],

and because mu follows x_e(T, n_H), T(u) is found by a monotone root search.

Valid inputs: n_H > 0 [cm^-3]; T in the tables' range [10 K, 8.9e8 K]; G0 >= 0 [Habing];
Z >= 0 [units of the abundance set]. Anything else raises ValueError.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numba import njit

from ..units import EV, K_B, M_H
from .abundances import ABUNDANCE_SETS, check_set_name, composition_constants
from .cooling import KI_GAMMA, dm72_lambda, h2_lambda, ki02_lambda, table_lambda
from .heating import EPS_CONSTANT, PE_PREFACTOR, e_heat, eps_full, pe_cutoff_factor
from .ionization import LOGQ_MIN, xe_lookup_log, xe_table
from .rates import E_SECONDARY
from .tables import T_MAX, T_MIN, check_table_range, h2_table, summed_tables

MODELS = ("A", "B", "C", "D", "dalgarno-mccray", "koyama-inutsuka")
ZETA_CR_DEFAULT = 1.8e-17   # s^-1, seed eq. 2.12
XE_FIXED_DEFAULT = 0.1      # Gerritsen & Icke (1997)

# parameter vector layout shared with the numba kernels
(P_XE_MODE, P_COOL, P_HEAT, P_ZETA, P_XFIX, P_EPS, P_CUTOFF, P_CRHEAT, P_ESEC, P_YHE,
 P_METALS, P_LOWIP, P_MHHE, P_MMET, P_DUST, P_AC, P_ASI, P_AFE, P_AO, P_H2COOL) = range(20)
N_PAR = 20
XE_SOLVED, XE_FIXED_CIE, XE_FIXED = 0, 1, 2
COOL_TABLES, COOL_DM, COOL_KI = 0, 1, 2
HEAT_CONST, HEAT_FULL, HEAT_KI = 0, 1, 2


@njit(cache=True)
def particle_logs(n, Z, p):
    """Per-particle constants of the x_e lookup: (log10 zeta/n_H, log10 floor, floor)."""
    floor = Z * p[P_LOWIP]
    return (np.log10(max(p[P_ZETA] / n, 1e-300)), np.log10(max(floor, 1e-300)), floor)


@njit(cache=True)
def electron_fraction_point(lt, lq, lf, floor, p, xtab):
    """x_e of the model at log10 T = lt, for the particle constants of ``particle_logs``."""
    mode = int(p[P_XE_MODE])
    if mode == XE_FIXED:
        return p[P_XFIX]
    if mode == XE_SOLVED:
        return xe_lookup_log(lt, lq, lf, floor, xtab)
    return max(p[P_XFIX], xe_lookup_log(lt, LOGQ_MIN, lf, floor, xtab))


@njit(cache=True)
def rates_point(T, lt, n, G0, Z, lq, lf, floor, xh2, p, ctab, xtab):
    """(x_e, Gamma, Lambda) [-, erg cm^-3 s^-1, erg cm^-3 s^-1] at one particle state.

    T [K] with lt = log10 T; n = n_H [cm^-3]; G0 [Habing]; Z; (lq, lf, floor) from
    ``particle_logs``; xh2 = n_H2/n_H (used with h2_cooling); p the model's parameter
    vector; ctab, xtab its tables.
    """
    x = electron_fraction_point(lt, lq, lf, floor, p, xtab)
    cool = int(p[P_COOL])
    if cool == COOL_TABLES:
        lam = n * n * table_lambda(T, lt, x, Z, ctab)
    elif cool == COOL_DM:
        lam = n * n * dm72_lambda(T, x, Z * p[P_AC], Z * p[P_ASI], Z * p[P_AFE], Z * p[P_AO])
    else:
        lam = n * n * ki02_lambda(T)
    if xh2 > 0.0 and p[P_H2COOL] != 0.0:
        lam += n * n * xh2 * h2_lambda(T, lt, n, ctab)
    heat = int(p[P_HEAT])
    if heat == HEAT_KI:
        return x, n * KI_GAMMA, lam
    if heat == HEAT_FULL:
        eps = eps_full(G0, T, x * n)
    else:
        eps = p[P_EPS]
    if p[P_CUTOFF] != 0.0:
        eps *= pe_cutoff_factor(T)
    gam = PE_PREFACTOR * eps * n * Z * p[P_DUST] * G0
    if p[P_CRHEAT] != 0.0:
        gam += n * p[P_ZETA] * e_heat(x, p[P_ESEC]) * EV
    return x, gam, lam


@njit(cache=True)
def density_point(n, Z, p):
    """Mass density rho [g cm^-3] for n_H [cm^-3] and metallicity Z."""
    return n * M_H * (p[P_MHHE] + Z * p[P_MMET])


@njit(cache=True)
def u_point(T, n, Z, x, p):
    """Specific internal energy u = (3/2) n_tot k T / rho [erg g^-1]."""
    ntot = n * (1.0 + p[P_YHE] + Z * p[P_METALS] + x)
    return 1.5 * ntot * K_B * T / density_point(n, Z, p)


@njit(cache=True)
def _map_rates(T, n, G0, Z, xh2, p, ctab, xtab):
    N = T.size
    x = np.empty(N)
    g = np.empty(N)
    lam = np.empty(N)
    u = np.empty(N)
    rho = np.empty(N)
    for i in range(N):
        lq, lf, floor = particle_logs(n[i], Z[i], p)
        x[i], g[i], lam[i] = rates_point(T[i], np.log10(T[i]), n[i], G0[i], Z[i], lq, lf, floor,
                                         xh2[i], p, ctab, xtab)
        u[i] = u_point(T[i], n[i], Z[i], x[i], p)
        rho[i] = density_point(n[i], Z[i], p)
    return x, g, lam, u, rho


@dataclass(frozen=True)
class Rates:
    """Result of ``ThermalModel.rates``; arrays of the broadcast input shape (cgs)."""

    x_e: np.ndarray      # n_e / n_H
    Gamma: np.ndarray    # heating [erg cm^-3 s^-1]
    Lambda: np.ndarray   # cooling [erg cm^-3 s^-1]
    u: np.ndarray        # specific internal energy [erg g^-1]
    rho: np.ndarray      # mass density [g cm^-3]
    mu: np.ndarray       # mean molecular weight [m_H]

    @property
    def net(self) -> np.ndarray:
        """Gamma - Lambda [erg cm^-3 s^-1] (> 0: heating)."""
        return self.Gamma - self.Lambda

    @property
    def t_cool(self) -> np.ndarray:
        """rho u / |Gamma - Lambda| [s] (inf in exact equilibrium)."""
        with np.errstate(divide="ignore"):
            return self.rho * self.u / np.abs(self.net)


def _as_float_array(name, v, lo, lo_inclusive=True):
    a = np.asarray(v, dtype=float)
    ok = np.isfinite(a) & ((a >= lo) if lo_inclusive else (a > lo))
    if not ok.all():
        bad = float(a[~ok].flat[0])
        rel = ">=" if lo_inclusive else ">"
        raise ValueError(f"{name} = {bad!r} is invalid: it must be finite and {rel} {lo:g}")
    return a


@dataclass(frozen=True)
class ThermalModel:
    """Neutral-ISM thermal model (seed ch. 2.3-2.4). See the module docstring for the table.

    Parameters
    ----------
    model       "A", "B", "C", "D", "dalgarno-mccray" or "koyama-inutsuka".
    abundances  abundance set name (``abundances.ABUNDANCE_SETS``).
    Z           default metallicity, in units of the set (per-particle values may be given).
    G0          default FUV field [Habing] (per-particle values may be given).
    zeta_cr     primary cosmic-ray ionization rate [s^-1] (default 1.8e-17, eq. 2.12).
    x_e         fixed ionization fraction of A, B (default 0.1) and "dalgarno-mccray"
                (default 0.1); not allowed for C, D and KI02, which solve for it.
    eps         photoelectric efficiency of "dalgarno-mccray": a number (default 0.05) or
                "full" for eq. 2.16. A-D fix eps by their definition.
    pe_cutoff   multiply eps by Fi's exp(-(T/2e4)^2) (default True; see ``heating``).
    cr_heating  include cosmic-ray heating, eq. 2.17 (default True; not used by KI02).
    h2_cooling  add the H2-H cooling n_H^2 x_H2 L_H2(T, n_H) (seed ch. 6, [L2021]; default
                False as in most of the seed's runs); x_H2 = n_H2/n_H per particle is then
                an input of the rates and the step (``x_H2``, default 0).
    """

    model: str = "D"
    abundances: str = "solar"
    Z: float = 1.0
    G0: float = 1.7
    zeta_cr: float = ZETA_CR_DEFAULT
    x_e: float | None = None
    eps: float | str | None = None
    pe_cutoff: bool = True
    cr_heating: bool = True
    h2_cooling: bool = False
    params: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.model not in MODELS:
            raise ValueError(f"unknown thermal model {self.model!r}; valid names: {list(MODELS)}")
        check_set_name(self.abundances)
        _as_float_array("Z", self.Z, 0.0)
        _as_float_array("G0", self.G0, 0.0)
        _as_float_array("zeta_cr", self.zeta_cr, 0.0)
        m = self.model
        if self.x_e is not None:
            if m in ("C", "D", "koyama-inutsuka"):
                raise ValueError(f"model {m!r} solves for x_e; x_e can only be set for "
                                 "'A', 'B' and 'dalgarno-mccray'")
            _as_float_array("x_e", self.x_e, 0.0, lo_inclusive=False)
        if self.eps is not None and m != "dalgarno-mccray":
            raise ValueError(f"eps can only be chosen for 'dalgarno-mccray'; model {m!r} "
                             "fixes it (A, C: 0.05; B, D: eq. 2.16; KI02: own heating)")
        if isinstance(self.eps, str) and self.eps != "full":
            raise ValueError(f"eps = {self.eps!r}: give a number > 0 or 'full' (eq. 2.16)")
        if self.eps is not None and not isinstance(self.eps, str):
            _as_float_array("eps", self.eps, 0.0)
        c = composition_constants(self.abundances)
        p = np.zeros(N_PAR)
        xfix = XE_FIXED_DEFAULT if self.x_e is None else float(self.x_e)
        p[P_XE_MODE] = {"A": XE_FIXED_CIE, "B": XE_FIXED_CIE, "dalgarno-mccray": XE_FIXED}.get(
            m, XE_SOLVED)
        p[P_COOL] = {"dalgarno-mccray": COOL_DM, "koyama-inutsuka": COOL_KI}.get(m, COOL_TABLES)
        if m == "koyama-inutsuka":
            p[P_HEAT] = HEAT_KI
        elif m in ("B", "D") or self.eps == "full":
            p[P_HEAT] = HEAT_FULL
        else:
            p[P_HEAT] = HEAT_CONST
        p[P_EPS] = EPS_CONSTANT if self.eps is None or self.eps == "full" else float(self.eps)
        p[P_ZETA] = float(self.zeta_cr)
        p[P_XFIX] = xfix
        p[P_CUTOFF] = float(bool(self.pe_cutoff))
        p[P_CRHEAT] = float(bool(self.cr_heating))
        p[P_ESEC] = E_SECONDARY
        p[P_YHE], p[P_METALS], p[P_LOWIP] = c["y_He"], c["metals"], c["low_ip"]
        p[P_MHHE], p[P_MMET], p[P_DUST] = c["mass_HHe"], c["mass_metals"], c["dust"]
        p[P_AC], p[P_ASI], p[P_AFE], p[P_AO] = c["A_C"], c["A_Si"], c["A_Fe"], c["A_O"]
        p[P_H2COOL] = float(bool(self.h2_cooling))
        p.setflags(write=False)
        object.__setattr__(self, "params", p)

    # --- data the kernels need -----------------------------------------------------------
    @property
    def cooling_table(self) -> np.ndarray:
        """Summed per-element tables of the abundance set, shape (3, 160); with h2_cooling
        the 9 density rows of the H2 table follow (shape (12, 160), cooling.H2_ROW0)."""
        return _cooling_table(self.abundances, bool(self.h2_cooling))

    @property
    def xe_table(self) -> np.ndarray:
        """Tabulated H/He ionization (built on first use, ~2 s, then cached)."""
        return xe_table(self.params[P_YHE], E_SECONDARY)

    @property
    def x_e_fixed(self) -> float | None:
        """The fixed x_e of A, B and DM (None for models that solve for it)."""
        return None if self.params[P_XE_MODE] == XE_SOLVED else float(self.params[P_XFIX])

    def with_(self, **changes) -> "ThermalModel":
        """A copy with some parameters changed."""
        kw = {k: getattr(self, k) for k in ("model", "abundances", "Z", "G0", "zeta_cr",
                                            "x_e", "eps", "pe_cutoff", "cr_heating",
                                            "h2_cooling")}
        kw.update(changes)
        return ThermalModel(**kw)

    # --- input handling ------------------------------------------------------------------
    def broadcast(self, n_H, T=None, G0=None, Z=None, check_T=True, x_H2=None):
        """Validate and broadcast per-particle inputs to flat float64 arrays + shape:
        (shape, [n_H, G0, Z, (T,) x_H2])."""
        n = _as_float_array("n_H", n_H, 0.0, lo_inclusive=False)
        g = _as_float_array("G0", self.G0 if G0 is None else G0, 0.0)
        z = _as_float_array("Z", self.Z if Z is None else Z, 0.0)
        xh = _as_float_array("x_H2", 0.0 if x_H2 is None else x_H2, 0.0)
        if np.any(xh > 0.5):
            raise ValueError(f"x_H2 = n_H2/n_H = {float(xh.max())!r} is invalid: it must be "
                             "<= 0.5 (all hydrogen molecular); pass f_H2 / 2")
        arrs = [n, g, z]
        if T is not None:
            t = np.asarray(T, dtype=float)
            if check_T:
                if not np.all(np.isfinite(t)):
                    raise ValueError("T must be finite")
                check_table_range(t)
            arrs.append(t)
        arrs.append(xh)
        try:
            b = np.broadcast_arrays(*arrs)
        except ValueError as exc:
            raise ValueError(f"per-particle inputs have incompatible shapes: {exc}") from None
        shape = b[0].shape
        # copies: broadcast views are read-only/warn-on-write and the kernels want C arrays
        flat = [np.array(a, dtype=float, order="C").ravel() for a in b]
        return shape, flat

    # --- evaluation ----------------------------------------------------------------------
    def rates(self, n_H, T, G0=None, Z=None, x_H2=None) -> Rates:
        """x_e, Gamma, Lambda, u, rho, mu at n_H [cm^-3], T [K] (arrays broadcast); x_H2 =
        n_H2/n_H for the optional H2 cooling."""
        shape, (n, g, z, t, xh) = self.broadcast(n_H, T, G0, Z, x_H2=x_H2)
        x, gam, lam, u, rho = _map_rates(t, n, g, z, xh, self.params, self.cooling_table,
                                         self.xe_table)
        mu = 1.5 * K_B * t / (u * M_H)
        r = lambda a: a.reshape(shape)  # noqa: E731
        return Rates(r(x), r(gam), r(lam), r(u), r(rho), r(mu))

    def electron_fraction(self, n_H, T, Z=None) -> np.ndarray:
        """x_e = n_e / n_H of the model."""
        return self.rates(n_H, T, Z=Z).x_e

    def net_rate(self, n_H, T, G0=None, Z=None, x_H2=None) -> np.ndarray:
        """Gamma - Lambda [erg cm^-3 s^-1]."""
        return self.rates(n_H, T, G0, Z, x_H2).net

    def cooling_time(self, n_H, T, G0=None, Z=None, x_H2=None) -> np.ndarray:
        """t_cool = rho u / |Gamma - Lambda| [s]."""
        return self.rates(n_H, T, G0, Z, x_H2).t_cool

    def hydrogen_density(self, rho, Z=None) -> np.ndarray:
        """n_H [cm^-3] of gas with mass density rho [g cm^-3] (inverse of density_point)."""
        z = self.Z if Z is None else Z
        return np.asarray(rho, dtype=float) / (M_H * (self.params[P_MHHE] + z * self.params[P_MMET]))

    def mass_density(self, n_H, Z=None) -> np.ndarray:
        """rho [g cm^-3] of gas with hydrogen density n_H [cm^-3]."""
        z = self.Z if Z is None else Z
        return np.asarray(n_H, dtype=float) * M_H * (self.params[P_MHHE] + z * self.params[P_MMET])

    def mean_molecular_weight(self, n_H, T, Z=None) -> np.ndarray:
        """mu [m_H] following x_e(T, n_H) (module docstring)."""
        return self.rates(n_H, T, Z=Z).mu

    def specific_energy(self, n_H, T, Z=None) -> np.ndarray:
        """u(T) [erg g^-1] at density n_H."""
        return self.rates(n_H, T, Z=Z).u

    def temperature(self, n_H, u, Z=None) -> np.ndarray:
        """T(u) [K]: inverse of ``specific_energy``, clamped to [T_MIN, T_MAX]."""
        from .integrate import temperature_from_energy
        return temperature_from_energy(self, n_H, u, Z=Z)

    def step(self, n_H, dt, T=None, u=None, G0=None, Z=None, x_H2=None):
        """Implicit energy update over dt [s] (see ``integrate.implicit_step``)."""
        from .integrate import implicit_step
        return implicit_step(self, n_H, dt, T=T, u=u, G0=G0, Z=Z, x_H2=x_H2)

    def equilibrium_temperature(self, n_H, T_start=1e4, G0=None, Z=None,
                                x_H2=None) -> np.ndarray:
        """First equilibrium temperature reached from T_start (see ``integrate``)."""
        from .integrate import equilibrium_temperature
        return equilibrium_temperature(self, n_H, T_start=T_start, G0=G0, Z=Z, x_H2=x_H2)

    def describe(self) -> dict:
        """Parameters as a plain dict (for snapshots and JSON output)."""
        return {"model": self.model, "abundances": self.abundances, "Z": self.Z,
                "G0": self.G0, "zeta_cr": self.zeta_cr, "x_e": self.x_e_fixed,
                "eps": self.eps if self.model == "dalgarno-mccray" else None,
                "pe_cutoff": self.pe_cutoff, "cr_heating": self.cr_heating,
                "h2_cooling": self.h2_cooling}


@lru_cache(maxsize=None)
def _cooling_table(abundances: str, h2: bool) -> np.ndarray:
    if not h2:
        return summed_tables(abundances)
    t = np.ascontiguousarray(np.vstack([summed_tables(abundances), h2_table()]))
    t.setflags(write=False)
    return t


__all__ = ["ThermalModel", "Rates", "MODELS", "ZETA_CR_DEFAULT", "T_MIN", "T_MAX",
           "ABUNDANCE_SETS"]
