"""The implicit counter-flow drag (fesed/dem/sampled_fluid.py) against its defining
linearisation, and the one-variable block model it was written for."""

import math

import numpy as np
import pytest

from fesed.dem.sampled_fluid import SampledFluid
from fesed.dem.state import ParticleState, add_spheres


def particles(n):
    state = ParticleState()
    add_spheres(state, np.zeros((n, 3)), 1e-4, 2500.0, np.arange(n))
    return state


def corrected(n, pressure, u, v_ref, eps, gamma):
    fluid = SampledFluid(pressure, implicit=True)
    state = particles(n)
    fluid.update(state, u, eps, np.zeros((n, 3)) if pressure else None, v_ref)
    g, ubar = gamma.copy(), u.copy()
    fluid.correct_drag(state, g, ubar)
    return g, ubar


@pytest.mark.parametrize("pressure", [True, False])
def test_corrected_drag_is_the_lagged_force_at_the_solved_velocity_with_the_counterflows_slope(pressure):
    """gamma' (ubar - v) is, for every v, gamma (u(v) - v) + s k gamma [(u(v) - v) - (u - v_n)] with
    u(v) = u - k (v - v_n): equal to the lagged gamma (u - v_n) at v = v_n, slope -gamma (1+sk)(1+k)."""
    rng = np.random.default_rng(3)
    n = 50
    u, v_ref, v = (rng.normal(size=(n, 3)) * 1e-3 for _ in range(3))
    eps = rng.uniform(0.4, 1.0, n)
    gamma = rng.uniform(1e-7, 1e-5, n)
    g, ubar = corrected(n, pressure, u, v_ref, eps, gamma)
    k, s = ((1 - eps) / eps)[:, None], 1.0 if pressure else 0.0
    uv = u - k * (v - v_ref)
    want = gamma[:, None] * (uv - v) + s * k * gamma[:, None] * ((uv - v) - (u - v_ref))
    assert np.allclose(g[:, None] * (ubar - v), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    assert np.allclose(g[:, None] * (ubar - v_ref), gamma[:, None] * (u - v_ref), rtol=1e-12,
                       atol=1e-12 * np.abs(want).max())


def test_lagged_sampling_is_untouched():
    fluid = SampledFluid(True)
    g, u = np.ones(3), np.ones((3, 3))
    fluid.correct_drag(particles(3), g, u)
    assert np.array_equal(g, np.ones(3)) and np.array_equal(u, np.ones((3, 3)))


@pytest.mark.parametrize("eps, a", [(0.5, 0.65), (0.5, 6.5), (0.6, 3.0), (0.9, 0.3)])
def test_block_model_error_decays_by_exp_minus_a_one_plus_k_squared(eps, a):
    """The one-variable block of fesed.advisor.block_coupling_multiplier: the fluid flows back at
    u = -k v and its pressure hands k gamma (u - v) to the particles; each fluid step the DEM
    integrates the corrected drag exactly from the state of the last solve. A velocity error
    decays by exp(-a (1+k)^2) per step towards the block's equilibrium W / (gamma (1+k)^2), the
    lagged scheme's (whose multiplier there is e^-a (1 + k(2+k)) - k(2+k), down to -3)."""
    k, gamma, m, weight = (1 - eps) / eps, 1.0, 1.0, -1.0
    v_inf = weight / (gamma * (1 + k) ** 2)           # m dv/dt = gamma (1+k)(u - v) + W, u = -k v
    v = 0.0
    errors = [v - v_inf]
    for _ in range(3):
        u = -k * v
        force = k * gamma * (u - v) + weight          # the pressure share and the weight, held
        g, ubar = corrected(1, True, np.array([[0, 0, u]]), np.array([[0, 0, v]]), np.array([eps]), np.array([gamma]))
        target = ubar[0, 2] + force / g[0]
        v = target + (v - target) * math.exp(-g[0] * (a * m / gamma) / m)
        errors.append(v - v_inf)
    lam = math.exp(-a * (1 + k) ** 2)
    assert errors[1] / errors[0] == pytest.approx(lam, rel=1e-4)      # rel: round-off of v at e^-26
    if lam > 1e-3:
        assert np.allclose(np.array(errors[2:]) / np.array(errors[1:-1]), lam, rtol=1e-6)
