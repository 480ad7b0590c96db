"""The M4 cubic spline kernel (sph.kernel): normalisation, moments, derivatives."""
import numpy as np
import pytest
from scipy.integrate import quad

from sph.kernel import W, dW_dh, dW_dr

H = 0.37  # an arbitrary smoothing length: the contract holds for any h

# Analytic second moments  int r^2 W d^D x  = c_D h^2, from the piecewise polynomial w(q):
#   3D: 4 pi sigma_3 h^2 int_0^2 q^4 w dq = 4 h^2 (89/1120 + 163/1120) = 9/10 h^2
#   2D: 2 pi sigma_2 h^2 int_0^2 q^3 w dq = (20/7) h^2 (3/28 + 4/35)  = 31/49 h^2
SECOND_MOMENT = {3: 9.0 / 10.0, 2: 31.0 / 49.0}


def _radial(f, ndim):
    # int f(r) dS_D(r) dr over the support, split at the kernel's break point r = h
    area = (lambda r: 4 * np.pi * r * r) if ndim == 3 else (lambda r: 2 * np.pi * r)
    return sum(quad(lambda r: f(r) * area(r), a, b, epsabs=0, epsrel=1e-13)[0]
               for a, b in ((0, H), (H, 2 * H)))


@pytest.mark.parametrize("ndim", [2, 3])
def test_normalisation_and_second_moment_radial(ndim):
    # adaptive quadrature of a piecewise polynomial: exact to ~1e-13
    assert abs(_radial(lambda r: float(W(r, H, ndim)), ndim) - 1.0) < 1e-10
    m2 = _radial(lambda r: r * r * float(W(r, H, ndim)), ndim)
    assert abs(m2 / (SECOND_MOMENT[ndim] * H * H) - 1.0) < 1e-10


@pytest.mark.parametrize("ndim", [2, 3])
def test_moments_on_offset_cartesian_grid(ndim):
    # Midpoint rule over a grid not centred on the kernel, so symmetry cannot hide errors.
    # W is C2 with jumps of the 3rd derivative at r = 0, h, 2h: the midpoint-rule error of such
    # a compactly supported function is O(dx^4) ~ (4h/n)^4 / h^4 ~ 1e-7 for n = 160 (3D),
    # 1e-8 for n = 400 (2D); the bounds 1e-6 leave a decade.
    n = 160 if ndim == 3 else 400
    c = np.array([0.123, -0.217, 0.071])[:ndim] * H / n * 7   # sub-cell offset of the centre
    dx = 4.2 * H / n
    ax = -2.1 * H + (np.arange(n) + 0.5) * dx
    X = np.stack(np.meshgrid(*[ax] * ndim, indexing="ij"), -1).reshape(-1, ndim) - c
    r = np.sqrt((X ** 2).sum(1))
    w = W(r, H, ndim) * dx ** ndim
    assert abs(w.sum() - 1.0) < 1e-6
    assert np.abs((X * w[:, None]).sum(0)).max() < 1e-6 * H          # first moment zero
    assert abs((r * r * w).sum() / (SECOND_MOMENT[ndim] * H * H) - 1.0) < 1e-6


@pytest.mark.parametrize("ndim", [2, 3])
def test_derivatives_match_finite_differences(ndim):
    # central differences with step d: truncation d^2/6 |W'''| ~ 1e-10 |W'| and round-off
    # eps |W| / d ~ 1e-11 |W'|; points near the break points r = h, 2h (where W''' jumps)
    # are excluded. Bound: 1e-7 of the largest |dW/dr|.
    r = np.linspace(0.0, 2.2 * H, 997)
    r = r[(np.abs(r - H) > 1e-3 * H) & (np.abs(r - 2 * H) > 1e-3 * H)]
    d = 1e-5 * H
    fd_r = (W(r + d, H, ndim) - W(np.abs(r - d), H, ndim)) / (2 * d)
    fd_h = (W(r, H + d, ndim) - W(r, H - d, ndim)) / (2 * d)
    scale = np.abs(dW_dr(r, H, ndim)).max()
    assert np.abs(dW_dr(r, H, ndim) - fd_r).max() < 1e-7 * scale
    assert np.abs(dW_dh(r, H, ndim) - fd_h).max() < 1e-7 * scale


def test_shape_values_and_support():
    # W(0, h) = sigma_D / h^D; zero at and beyond 2h; continuous at q = 1 (w = 1/4)
    assert W(0.0, H, 3) == pytest.approx(1 / (np.pi * H ** 3), rel=1e-15)
    assert W(0.0, H, 2) == pytest.approx(10 / (7 * np.pi * H ** 2), rel=1e-15)
    assert W(2 * H, H, 3) == 0.0 and W(5 * H, H, 2) == 0.0
    eps = 1e-12
    assert W(H * (1 - eps), H, 3) == pytest.approx(W(H * (1 + eps), H, 3), rel=1e-9)
    with pytest.raises(ValueError, match="ndim"):
        W(0.1, H, 1)
