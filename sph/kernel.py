"""The M4 cubic spline kernel of Monaghan & Lattanzio (1985), seed eq. 2.3's W(r, h).

With q = r / h and support 2h,

    W(r, h) = sigma_D / h^D * w(q),
    w(q) = 1 - 3/2 q^2 + 3/4 q^3        0 <= q < 1
         = 1/4 (2 - q)^3                1 <= q < 2
         = 0                            q >= 2

sigma_3 = 1 / pi, sigma_2 = 10 / (7 pi), so that the integral of W over space is 1. (The seed
prints the last term of the first branch as 3/4 q; the spline is C2 only with 3/4 q^3, which is
what Monaghan & Lattanzio and the seed's code use.)

Derivatives, with w'(q) = -3 q + 9/4 q^2 (q < 1), -3/4 (2 - q)^2 (1 <= q < 2):

    dW/dr = sigma_D / h^(D+1) * w'(q)
    dW/dh = -sigma_D / h^(D+1) * (D w(q) + q w'(q))      (enters f_i, seed eq. 2.8)

Units: r and h in any length unit, W in length^-D, dW/dr and dW/dh in length^-(D+1).

The scalar functions are numba-compiled for use inside other numba loops; ``W``, ``dW_dr`` and
``dW_dh`` are the vectorised (broadcasting) versions.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, vectorize

SUPPORT = 2.0  # kernel support in units of h: W(r, h) = 0 for r >= 2h

_SIGMA2 = 10.0 / (7.0 * math.pi)
_SIGMA3 = 1.0 / math.pi


@njit(cache=True, inline="always")
def sigma(ndim):
    """Normalisation sigma_D of the M4 kernel (D = 2 or 3)."""
    return _SIGMA3 if ndim == 3 else _SIGMA2


@njit(cache=True, inline="always")
def shape(q):
    """Dimensionless kernel shape w(q), q = r / h."""
    if q < 1.0:
        return 1.0 - 1.5 * q * q + 0.75 * q * q * q
    if q < 2.0:
        t = 2.0 - q
        return 0.25 * t * t * t
    return 0.0


@njit(cache=True, inline="always")
def shape_derivative(q):
    """dw/dq of the kernel shape."""
    if q < 1.0:
        return q * (-3.0 + 2.25 * q)
    if q < 2.0:
        t = 2.0 - q
        return -0.75 * t * t
    return 0.0


@njit(cache=True, inline="always")
def kernel(r, h, ndim):
    """W(r, h) in length^-D."""
    hd = h * h * h if ndim == 3 else h * h
    return sigma(ndim) / hd * shape(r / h)


@njit(cache=True, inline="always")
def kernel_dr(r, h, ndim):
    """dW/dr (r, h) in length^-(D+1); negative inside the support."""
    hd = h * h * h if ndim == 3 else h * h
    return sigma(ndim) / (hd * h) * shape_derivative(r / h)


@njit(cache=True, inline="always")
def kernel_dh(r, h, ndim):
    """dW/dh (r, h) = -(D W + r dW/dr) / h in length^-(D+1)."""
    q = r / h
    hd = h * h * h if ndim == 3 else h * h
    return -sigma(ndim) / (hd * h) * (ndim * shape(q) + q * shape_derivative(q))


@vectorize(["float64(float64, float64, int64)"], cache=True)
def _W(r, h, ndim):
    return kernel(r, h, ndim)


@vectorize(["float64(float64, float64, int64)"], cache=True)
def _dW_dr(r, h, ndim):
    return kernel_dr(r, h, ndim)


@vectorize(["float64(float64, float64, int64)"], cache=True)
def _dW_dh(r, h, ndim):
    return kernel_dh(r, h, ndim)


def _check_ndim(ndim):
    if ndim not in (2, 3):
        raise ValueError(f"the M4 kernel is implemented for ndim = 2 or 3; got {ndim}")
    return np.int64(ndim)


def W(r, h, ndim: int = 3):
    """M4 kernel W(r, h) (seed eq. 2.3) for arrays r, h that broadcast; units length^-D."""
    return _W(np.asarray(r, dtype=np.float64), np.asarray(h, dtype=np.float64), _check_ndim(ndim))


def dW_dr(r, h, ndim: int = 3):
    """Radial derivative dW/dr of the M4 kernel; units length^-(D+1)."""
    return _dW_dr(np.asarray(r, dtype=np.float64), np.asarray(h, dtype=np.float64),
                  _check_ndim(ndim))


def dW_dh(r, h, ndim: int = 3):
    """Derivative dW/dh of the M4 kernel at fixed r (for f_i, seed eq. 2.8); length^-(D+1)."""
    return _dW_dh(np.asarray(r, dtype=np.float64), np.asarray(h, dtype=np.float64),
                  _check_ndim(ndim))
