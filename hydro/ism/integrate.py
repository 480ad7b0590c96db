"""Implicit integration of the thermal energy at fixed density, and equilibrium temperatures.

Per particle, du/dt = (Gamma - Lambda)(u) / rho at fixed n_H (seed ch. 2.4). Over a step
dt we take the backward-Euler update

    u1 = u0 + dt (Gamma - Lambda)(T1) / rho,        u1 = u(T1; n_H),

and solve it for T1 in log T by a bracketed root search. With f(T) = u(T) - u0 - dt net(T)/rho:
if net(T0) > 0 then f(T0) < 0, while at the first equilibrium T_eq above T0 (net = 0)
f(T_eq) = u(T_eq) - u0 > 0, so a root lies in (T0, T_eq); likewise below T0 when cooling.
We march from T0 over the 0.05-dex nodes of the cooling tables in the direction net points
to until f changes sign (this happens at the latest one node past T_eq, and f keeps its
sign between T_eq and that node), then refine by regula falsi (Anderson-Bjorck variant). So for
any dt >= 0 the result is finite and lies between T0 and the local equilibrium: no
negative, NaN or overshooting temperatures. dt -> infinity lands on T_eq; dt -> 0 gives
T0 + dt net/(rho du/dT) (first order in dt). Kernels are numba, parallel over particles.

Floor and ceiling. Temperatures live in the tables' range [T_MIN, T_MAX] = [10 K, 8.9e8 K].
The integrator clamps a starting T (or the T belonging to u) into that range; if the
implicit solution would leave it (cooling below 10 K or heating above 8.9e8 K within dt)
it returns the boundary temperature: the energy that would have been radiated below the
floor is dropped, and no gas is heated past the ceiling. Direct rate calls
(``ThermalModel.rates``) instead raise ValueError for T outside the range.
"""
from __future__ import annotations

import types

import numpy as np
from numba import njit, prange

from .model import (ThermalModel, density_point, electron_fraction_point, particle_logs,
                    rates_point, u_point)
from .tables import DLOGT, LOGT_MAX, LOGT_MIN, N_T, T_MAX, T_MIN

MODE_STEP, MODE_NET, MODE_U = 0, 1, 2
MAX_ROOTS = 16
LOGT_TOL = 1e-11    # dex: bracket width at which a root search stops
U_RTOL = 1e-10      # relative residual (in units of u0) at which MODE_STEP / MODE_U stop

# Per-particle constants travel as a tuple s = (n_H, G0, Z, log10 zeta/n_H, log10 floor,
# floor, x_H2); see model.particle_logs.


@njit(cache=True)
def _particle(n, G0, Z, xh2, p):
    lq, lf, floor = particle_logs(n, Z, p)
    return (n, G0, Z, lq, lf, floor, xh2)


@njit(cache=True)
def _x_e(lt, s, p, xtab):
    return electron_fraction_point(lt, s[3], s[4], s[5], p, xtab)


@njit(cache=True)
def _eval(mode, lt, s, u0, c, p, ctab, xtab):
    """Residual at log10 T = lt: backward Euler (MODE_STEP), net rate, or ln(u(T)/u0)."""
    T = 10.0 ** lt
    if mode == MODE_U:
        # nearly linear in log T (u ~ T / mu), so the bracketed search over the whole
        # table converges in a few iterations
        return np.log(u_point(T, s[0], s[2], _x_e(lt, s, p, xtab), p) / u0)
    x, g, lam = rates_point(T, lt, s[0], s[1], s[2], s[3], s[4], s[5], s[6], p, ctab, xtab)
    if mode == MODE_NET:
        return g - lam
    return u_point(T, s[0], s[2], x, p) - u0 - c * (g - lam)


@njit(cache=True)
def _illinois(mode, a, b, fa, fb, ftol, s, u0, c, p, ctab, xtab):
    """Root of _eval in log T between a and b (fa, fb of opposite sign).

    Regula falsi with the Anderson-Bjorck correction of the retained end point (bracketed,
    superlinear). Stops when the bracket is narrower than LOGT_TOL or |residual| <= ftol.
    """
    for _ in range(200):
        m = b - fb * (b - a) / (fb - fa)
        fm = _eval(mode, m, s, u0, c, p, ctab, xtab)
        if abs(fm) <= ftol:
            return m
        if fm * fb < 0.0:
            a, fa = b, fb
        else:
            g = 1.0 - fm / fb
            fa *= g if g > 0.0 else 0.5
        b, fb = m, fm
        if abs(b - a) < LOGT_TOL:
            break
    return b


@njit(cache=True)
def _march(mode, lt0, f0, direction, s, u0, c, p, ctab, xtab, a, fa):
    """Walk table nodes beyond lt0 in ``direction`` until the residual changes sign.

    (a, fa) is the last point already evaluated (lt0 itself, or a trial point inside the
    first cell). Returns (status, a, b, fa, fb): status 2 = bracket [a, b]; 1 = exact root
    at a; 0 = no sign change up to the table boundary, which is returned in a.
    """
    x = (lt0 - LOGT_MIN) / DLOGT
    if direction > 0:
        k = int(np.floor(x)) + 1
    else:
        k = int(np.ceil(x)) - 1
    while 0 <= k < N_T:
        lt = LOGT_MIN + DLOGT * k
        f = _eval(mode, lt, s, u0, c, p, ctab, xtab)
        if f == 0.0:
            return 1, lt, lt, 0.0, 0.0
        if (f > 0.0) != (f0 > 0.0):
            return 2, a, lt, fa, f
        a, fa = lt, f
        k += direction
    return 0, a, a, fa, fa


@njit(cache=True)
def _clamp_T(T):
    return min(max(T, T_MIN), T_MAX)


@njit(cache=True)
def _T_from_u_one(u0, s, p, ctab, xtab):
    a, b = LOGT_MIN, LOGT_MAX
    fa = _eval(MODE_U, a, s, u0, 0.0, p, ctab, xtab)
    if fa >= 0.0:
        return T_MIN
    fb = _eval(MODE_U, b, s, u0, 0.0, p, ctab, xtab)
    if fb <= 0.0:
        return T_MAX
    return 10.0 ** _illinois(MODE_U, a, b, fa, fb, U_RTOL, s, u0, 0.0, p, ctab, xtab)


@njit(cache=True)
def _step_one(T0, u0, dt, s, p, ctab, xtab):
    """Backward-Euler step of one particle from (T0, u0(T0)); returns T1."""
    lt0 = np.log10(T0)
    x, g, lam = rates_point(T0, lt0, s[0], s[1], s[2], s[3], s[4], s[5], s[6], p, ctab,
                            xtab)
    net = g - lam
    if dt <= 0.0 or net == 0.0:
        return T0
    c = dt / density_point(s[0], s[2], p)
    f0 = u_point(T0, s[0], s[2], x, p) - u0 - c * net
    if f0 == 0.0:
        return T0
    direction = 1 if f0 < 0.0 else -1
    ftol = U_RTOL * u0
    a, fa = lt0, f0
    # Trial point at twice the explicit-Euler change (du/dlogT ~ u ln 10), used only if it
    # falls inside the first table cell, so the node-by-node march below skips nothing.
    # For dt << t_cool it usually brackets the root tightly.
    trial = lt0 - 2.0 * f0 / (u0 * np.log(10.0))
    node = LOGT_MIN + DLOGT * (np.floor((lt0 - LOGT_MIN) / DLOGT) + (1 if direction > 0 else 0))
    if direction < 0 and node >= lt0:
        node -= DLOGT
    if (LOGT_MIN <= node <= LOGT_MAX and (trial - lt0) * direction > 0.0
            and (node - trial) * direction > 0.0):
        ft = _eval(MODE_STEP, trial, s, u0, c, p, ctab, xtab)
        if abs(ft) <= ftol:
            return 10.0 ** trial
        if (ft > 0.0) != (f0 > 0.0):
            return 10.0 ** _illinois(MODE_STEP, lt0, trial, f0, ft, ftol, s, u0, c, p, ctab,
                                     xtab)
        a, fa = trial, ft
    status, a, b, fa, fb = _march(MODE_STEP, lt0, f0, direction, s, u0, c, p, ctab, xtab,
                                  a, fa)
    if status < 2:
        return 10.0 ** a
    return 10.0 ** _illinois(MODE_STEP, a, b, fa, fb, ftol, s, u0, c, p, ctab, xtab)


def _step_T_py(n, T, dt, G0, Z, xh, p, ctab, xtab):
    out = np.empty(n.size)
    for i in prange(n.size):
        s = _particle(n[i], G0[i], Z[i], xh[i], p)
        T0 = _clamp_T(T[i])
        u0 = u_point(T0, n[i], Z[i], _x_e(np.log10(T0), s, p, xtab), p)
        out[i] = _step_one(T0, u0, dt[i], s, p, ctab, xtab)
    return out


def _step_u_py(n, u, dt, G0, Z, xh, p, ctab, xtab):
    T1 = np.empty(n.size)
    u1 = np.empty(n.size)
    for i in prange(n.size):
        s = _particle(n[i], G0[i], Z[i], xh[i], p)
        T0 = _T_from_u_one(u[i], s, p, ctab, xtab)
        u0 = u[i]
        if T0 == T_MIN or T0 == T_MAX:   # u outside the tables' range: clamp it
            u0 = u_point(T0, n[i], Z[i], _x_e(np.log10(T0), s, p, xtab), p)
        T1[i] = _step_one(T0, u0, dt[i], s, p, ctab, xtab)
        if T1[i] == T0:
            u1[i] = u0
        else:
            u1[i] = u_point(T1[i], n[i], Z[i], _x_e(np.log10(T1[i]), s, p, xtab), p)
    return T1, u1


def _T_from_u_py(n, u, G0, Z, xh, p, ctab, xtab):
    out = np.empty(n.size)
    for i in prange(n.size):
        out[i] = _T_from_u_one(u[i], _particle(n[i], G0[i], Z[i], xh[i], p), p, ctab, xtab)
    return out


@njit(cache=True)
def _equilibrium_one(T_start, s, p, ctab, xtab):
    T0 = _clamp_T(T_start)
    lt0 = np.log10(T0)
    f0 = _eval(MODE_NET, lt0, s, 0.0, 0.0, p, ctab, xtab)
    if f0 == 0.0:
        return T0
    direction = 1 if f0 > 0.0 else -1
    status, a, b, fa, fb = _march(MODE_NET, lt0, f0, direction, s, 0.0, 0.0, p, ctab, xtab,
                                  lt0, f0)
    if status < 2:
        return 10.0 ** a
    return 10.0 ** _illinois(MODE_NET, a, b, fa, fb, 0.0, s, 0.0, 0.0, p, ctab, xtab)


def _equilibrium_py(n, T_start, G0, Z, xh, p, ctab, xtab):
    out = np.empty(n.size)
    for i in prange(n.size):
        out[i] = _equilibrium_one(T_start[i], _particle(n[i], G0[i], Z[i], xh[i], p), p, ctab,
                                  xtab)
    return out


def _all_roots_py(n, G0, Z, xh, p, ctab, xtab):
    """All T with net = 0 on the table range; roots[i, :count[i]] ascending, and the
    sign of d(net)/dT there (-1: thermally stable at fixed density)."""
    roots = np.full((n.size, MAX_ROOTS), np.nan)
    slope = np.zeros((n.size, MAX_ROOTS))
    count = np.zeros(n.size, dtype=np.int64)
    for i in prange(n.size):
        s = _particle(n[i], G0[i], Z[i], xh[i], p)
        a = LOGT_MIN
        fa = _eval(MODE_NET, a, s, 0.0, 0.0, p, ctab, xtab)
        for k in range(1, N_T):
            b = LOGT_MIN + DLOGT * k
            fb = _eval(MODE_NET, b, s, 0.0, 0.0, p, ctab, xtab)
            if (fa > 0.0) != (fb > 0.0) and count[i] < MAX_ROOTS:
                if fa == 0.0:
                    r = a
                else:
                    r = _illinois(MODE_NET, a, b, fa, fb, 0.0, s, 0.0, 0.0, p, ctab, xtab)
                roots[i, count[i]] = 10.0 ** r
                slope[i, count[i]] = 1.0 if fb > fa else -1.0
                count[i] += 1
            a, fa = b, fb
    return roots, slope, count


# Each per-particle kernel exists twice, compiled from the same source: parallel (prange
# over particles) and serial; small arrays (equilibrium curves, single particles) use the
# serial one, which avoids the thread-pool start-up cost per call.
PARALLEL_MIN = 2000


def _dual(py_func):
    # a renamed copy for the serial variant, so the two get separate numba cache files
    serial = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__ + "_serial")
    serial.__qualname__ = py_func.__qualname__ + "_serial"
    return (njit(cache=True)(serial), njit(cache=True, parallel=True)(py_func))


_KERNELS = {name: _dual(f) for name, f in (
    ("step_T", _step_T_py), ("step_u", _step_u_py), ("T_from_u", _T_from_u_py),
    ("equilibrium", _equilibrium_py), ("all_roots", _all_roots_py))}


def _kernel(name, size):
    return _KERNELS[name][1 if size >= PARALLEL_MIN else 0]


def _flat_dt(dt, size, shape):
    d = np.asarray(dt, dtype=float)
    if not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ValueError("dt must be finite and >= 0 s")
    try:
        return np.array(np.broadcast_to(d, shape), dtype=float, order="C").ravel()
    except ValueError:
        raise ValueError(f"dt of shape {d.shape} does not broadcast to {shape}") from None


def implicit_step(model: ThermalModel, n_H, dt, T=None, u=None, G0=None, Z=None, x_H2=None):
    """Advance the thermal state by dt [s] at fixed n_H [cm^-3] (backward Euler, module doc).

    Give either ``T`` [K] (returns T1 [K]) or ``u`` [erg g^-1] (returns (T1, u1)); x_H2 =
    n_H2/n_H (held over the step) for a model with h2_cooling.
    Starting values outside [T_MIN, T_MAX] are clamped; never raises for out-of-range T.
    """
    if (T is None) == (u is None):
        raise ValueError("give exactly one of T [K] or u [erg/g]")
    if T is not None:
        t = np.asarray(T, dtype=float)
        if not np.all(np.isfinite(t)):
            raise ValueError("T must be finite")
        shape, (n, g, z, t, xh) = model.broadcast(n_H, np.maximum(t, 0.0), G0, Z,
                                                  check_T=False, x_H2=x_H2)
        d = _flat_dt(dt, n.size, shape)
        return _kernel("step_T", n.size)(n, t, d, g, z, xh, model.params, model.cooling_table,
                       model.xe_table).reshape(shape)
    uu = np.asarray(u, dtype=float)
    if not np.all(np.isfinite(uu)):
        raise ValueError("u must be finite")
    shape, (n, g, z, uu, xh) = model.broadcast(n_H, uu, G0, Z, check_T=False, x_H2=x_H2)
    d = _flat_dt(dt, n.size, shape)
    T1, u1 = _kernel("step_u", n.size)(n, uu, d, g, z, xh, model.params, model.cooling_table,
                                       model.xe_table)
    return T1.reshape(shape), u1.reshape(shape)


def temperature_from_energy(model: ThermalModel, n_H, u, G0=None, Z=None) -> np.ndarray:
    """T [K] with u(T; n_H) = u [erg g^-1] (mu follows x_e); clamped to [T_MIN, T_MAX]."""
    uu = np.asarray(u, dtype=float)
    if not np.all(np.isfinite(uu)):
        raise ValueError("u must be finite")
    shape, (n, g, z, uu, xh) = model.broadcast(n_H, uu, G0, Z, check_T=False)
    return _kernel("T_from_u", n.size)(n, uu, g, z, xh, model.params, model.cooling_table,
                     model.xe_table).reshape(shape)


def equilibrium_temperature(model: ThermalModel, n_H, T_start=1e4, G0=None,
                            Z=None, x_H2=None) -> np.ndarray:
    """The first temperature with Gamma = Lambda reached from T_start at fixed n_H.

    Marches from T_start in the direction the net rate points to (the equilibrium the gas
    relaxes to, i.e. the end point of ``implicit_step`` for dt -> infinity). Returns
    T_MIN / T_MAX if the gas would cool/heat out of the tables' range.
    """
    ts = np.asarray(T_start, dtype=float)
    if not np.all(np.isfinite(ts)) or np.any(ts <= 0):
        raise ValueError("T_start must be finite and > 0 K")
    shape, (n, g, z, ts, xh) = model.broadcast(n_H, ts, G0, Z, check_T=False, x_H2=x_H2)
    return _kernel("equilibrium", n.size)(n, ts, g, z, xh, model.params, model.cooling_table,
                        model.xe_table).reshape(shape)


def equilibrium_roots(model: ThermalModel, n_H, G0=None, Z=None, x_H2=None):
    """All equilibrium temperatures at each n_H over the tables' range.

    Returns (roots, stable): arrays of shape (..., MAX_ROOTS), NaN-padded, T ascending;
    ``stable`` is True where d(Gamma - Lambda)/dT < 0 (stable at fixed density).
    """
    shape, (n, g, z, xh) = model.broadcast(n_H, None, G0, Z, x_H2=x_H2)
    roots, slope, _ = _kernel("all_roots", n.size)(n, g, z, xh, model.params,
                                                   model.cooling_table, model.xe_table)
    return (roots.reshape(shape + (MAX_ROOTS,)),
            (slope < 0).reshape(shape + (MAX_ROOTS,)))


def cooling_timestep(model: ThermalModel, n_H, T, fraction=0.1, G0=None, Z=None, x_H2=None):
    """Timestep limiter: ``fraction`` * t_cool [s], t_cool = rho u / |Gamma - Lambda|.

    The implicit step is stable for any dt; limiting dt to a fraction of t_cool keeps its
    first-order error (~ dt / t_cool) small where the thermal history matters. T is
    clamped into the tables' range here.
    """
    if not (np.isfinite(fraction) and fraction > 0):
        raise ValueError(f"fraction = {fraction!r} must be > 0")
    t = np.clip(np.asarray(T, dtype=float), T_MIN, T_MAX)
    return fraction * model.rates(n_H, t, G0, Z, x_H2).t_cool


__all__ = ["implicit_step", "temperature_from_energy", "equilibrium_temperature",
           "equilibrium_roots", "cooling_timestep"]
