"""The Wendland C2 kernel: normalisation and gradient moments, by quadrature and on a lattice,
and its h-derivative against finite differences."""

import math

import numpy as np
from scipy.integrate import quad

from fesed.sph import kernel


def test_normalisation_and_first_moment_by_quadrature():
    for h in (1e-4, 3.75e-4, 2e-3):
        norm = quad(lambda r: 4 * math.pi * r * r * kernel.w(r, h), 0, 2 * h, epsabs=0, epsrel=1e-13)[0]
        # int x_i dW/dx_j dV = delta_ij (4 pi / 3) int r^3 W'(r) dr = -delta_ij
        moment = quad(lambda r: 4 * math.pi / 3 * r**3 * kernel.dw_dr(r, h), 0, 2 * h, epsabs=0, epsrel=1e-13)[0]
        assert abs(norm - 1.0) < 1e-10
        assert abs(moment + 1.0) < 1e-10


def test_lattice_sums_reach_the_continuum():
    """On a cubic lattice of spacing h/8 the discrete sums sum V W = 1, sum V grad W = 0 and
    sum V (x_b - x_a) grad W = identity hold to 1e-6 (the issue's tolerance)."""
    h = 1.0
    dx = h / 8
    n = np.arange(-17, 18) * dx
    g = np.stack(np.meshgrid(n, n, n, indexing="ij"), -1).reshape(-1, 3) + np.array([0.013, -0.021, 0.007]) * dx
    r = np.linalg.norm(g, axis=1)
    V = dx**3
    w = np.array([kernel.w(x, h) for x in r])
    dw = np.array([kernel.dw_dr(x, h) for x in r])
    grad = -(g / r[:, None]) * dw[:, None]      # grad_a W(x_a - x_b) with x_a = 0, x_b = g
    assert abs(V * w.sum() - 1.0) < 1e-6
    assert np.abs(V * grad.sum(axis=0)).max() < 1e-6
    m = V * np.einsum("bi,bj->ij", g, grad)
    assert np.abs(m - np.eye(3)).max() < 1e-6


def test_h_derivative_matches_finite_differences():
    h = 3.75e-4
    for q in (0.0, 0.3, 1.0, 1.7, 1.99):
        r = q * h
        e = 1e-6 * h
        fd = (kernel.w(r, h + e) - kernel.w(r, h - e)) / (2 * e)
        assert abs(kernel.dw_dh(r, h) - fd) <= 1e-6 * abs(kernel.w(0.0, h) / h)
        fdr = (kernel.w(r + e, h) - kernel.w(max(r - e, 0), h)) / (r + e - max(r - e, 0))
        if q > 0:
            assert abs(kernel.dw_dr(r, h) - fdr) <= 1e-6 * abs(kernel.w(0.0, h) / h)
    assert kernel.w(2 * h, h) == 0.0 and kernel.dw_dr(2.5 * h, h) == 0.0
