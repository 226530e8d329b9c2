"""The one-dimensional model of a rigid block's kernel-smoothed faces (fesed/sph/block_faces.py):
its kernels are the coupling's sums (fesed/sph/coupling.py) over a fine lattice, its bias falls
as h and vanishes with it, and (slow) the SPH-DEM blocks under the mixture continuity settle
at its speed."""

import math

import numpy as np
import pytest
from scipy import integrate

from fesed.physics.settling import block_terminal_velocity
from fesed.sph import block_faces, kernel
from fesed.sph.coupling import _sample

from tests.sph.test_sph_blocks import settle_block

H = 2.0e-4                      # m, the seed blocks' h (spacing 4 mm / 30, smoothing factor 1.5)
WATER = dict(diameter=1e-4, particle_density=2500.0, density=1000.0, viscosity=1e-3)


def test_plane_kernel_is_the_plane_integral_of_the_wendland_kernel():
    dz = H / block_faces.POINTS_PER_H
    k, kg = block_faces._plane_kernel(H, dz)
    zeta = (np.arange(len(k)) - len(k) // 2) * dz
    quad = np.array([2 * math.pi * integrate.quad(lambda r: kernel.w(r, H) * r, abs(z), 2 * H)[0] for z in zeta])
    assert np.allclose(k, quad * dz, rtol=1e-9, atol=1e-12 * quad.max() * dz)
    assert k.sum() == pytest.approx(1.0, rel=1e-12) and kg.sum() == pytest.approx(1.0, rel=1e-12)
    assert np.allclose(k, k[::-1]) and np.allclose(kg, kg[::-1])


def test_the_models_convolutions_are_the_couplings_sums_on_a_fine_lattice():
    """fesed's own sampling (_sample: Shepard averages and the least-squares pressure gradient)
    at a point of a fluid lattice of spacing h/6 carrying fields of z alone equals the model's
    convolutions with K and K_g: the averages within 1e-5 of their swing across the kernel, the
    gradient within 3e-4 (measured 2e-6, 1e-9 and 1.1e-4: the model's grid of h/50 is most of
    the last), against the 1e-2 the model is used for."""
    dx = H / 6
    n = int(2 * H / dx) + 2
    g = np.arange(-n, n + 1) * dx
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)

    def prof(z):                                               # a face-like step over the kernel
        return np.tanh(z / (0.4 * H))

    eps_f = 0.8 - 0.2 * prof(x[:, 2])
    p = 100.0 * prof(x[:, 2]) + 3e4 * x[:, 2]
    u = np.zeros_like(x)
    u[:, 2] = 1e-3 * (1 - eps_f) / eps_f
    m, rho, h = np.full(len(x), dx**3), np.ones(len(x)), np.full(len(x), H)
    box, per = np.full(3, 1.0), np.zeros(3, np.bool_)
    probes = np.array([[0.3 * dx, 0.1 * dx, z] for z in (-0.7 * H, -0.1 * H, 0.45 * H)])
    k_out = len(probes)
    S, U, E, G = np.zeros(k_out), np.zeros((k_out, 3)), np.zeros(k_out), np.zeros((k_out, 3))
    start = np.arange(k_out + 1, dtype=np.int64) * len(x)
    index = np.tile(np.arange(len(x), dtype=np.int64), k_out)
    _sample(0, start, index, probes, x, m, rho, h, u, eps_f, p, np.zeros((0, 3)), box, per, S, U, E, G)

    dz = H / block_faces.POINTS_PER_H
    k, kg = block_faces._plane_kernel(H, dz)
    zeta = (np.arange(len(k)) - len(k) // 2) * dz
    for j, z in enumerate(probes[:, 2]):
        ez = 0.8 - 0.2 * prof(z + zeta)
        dpdz = 100.0 / (0.4 * H) / np.cosh((z + zeta) / (0.4 * H)) ** 2 + 3e4
        assert E[j] == pytest.approx(np.dot(k, ez), abs=1e-5 * 0.4)
        assert U[j, 2] == pytest.approx(np.dot(k, 1e-3 * (1 - ez) / ez), abs=1e-5 * 1e-3)
        assert G[j, 2] == pytest.approx(np.dot(kg, dpdz), rel=3e-4)
        assert abs(G[j, 0]) < 1e-6 * abs(G[j, 2]) and abs(G[j, 1]) < 1e-6 * abs(G[j, 2])


def test_the_bias_falls_as_h_and_vanishes_with_it():
    """First order in h/H (the faces' share of the block), zero in the limit: seed eq 20."""
    for eps in (0.6, 0.9):
        bias = []
        for h in (H, H / 2, H / 4):
            v, exact = block_faces.smoothed_block_speed(eps, 4e-3, h, **WATER)
            assert exact == block_terminal_velocity(eps, **WATER)
            bias.append(v / exact - 1.0)
        assert bias[0] > bias[1] > bias[2] > 0.0
        assert bias[0] / bias[1] == pytest.approx(2.0, rel=0.05) and bias[1] / bias[2] == pytest.approx(2.0, rel=0.05)
        assert bias[2] < (0.02 if eps == 0.6 else 0.005)


def test_a_denser_block_is_biased_more():
    """The voidage function eps^-xi steepens as eps falls: the same faces cost a denser block more."""
    bias = [block_faces.smoothed_block_speed(e, 4e-3, H, **WATER) for e in (0.6, 0.7, 0.8, 0.9)]
    ratios = [v / exact - 1.0 for v, exact in bias]
    assert all(a > b > 0 for a, b in zip(ratios, ratios[1:]))


SECTION = ["numerics.method=sph-dem", "domain.size=[1e-3, 1e-3, 6e-3]",
           "particles.arrangement.center=[0.5e-3, 0.5e-3, 3e-3]", "particles.arrangement.extent=[1e-3, 1e-3, 4e-3]",
           "numerics.sph.continuity='mixture'", "numerics.t_end=0.01", "output.sample_interval=5e-4",
           "output.xdmf=false", "output.progress_interval=0"]


@pytest.mark.slow    # 10 ms of each seed block in a 1 x 1 mm section: about 10 minutes on 2 ranks
@pytest.mark.parametrize("name", ["cpb_060", "cpb_070", "cpb_080", "cpb_090"])
def test_mixture_blocks_settle_at_the_models_speed(comm, shared_tmp, name):
    """The mean over 5-10 ms within 1 % of eq 20 of the model's speed (measured: +0.6 / -0.5 /
    -0.4 / -0.3 % at eps 0.6 / 0.7 / 0.8 / 0.9; what the model leaves out: the DEM lattice's
    own sums against the continuum, the fluid's viscous stress at the faces, and the slow
    drift of long runs, docs/sph_dem.md)."""
    case, d, t, v = settle_block(comm, shared_tmp, name, SECTION)
    blk, p, f = case.particles.arrangement, case.particles, case.fluid
    model, exact = block_faces.smoothed_block_speed(blk.porosity, blk.extent[2], 1.5 * d["sph_spacing"], p.diameter,
                                                    p.density, f.density, f.viscosity)
    assert exact == pytest.approx(d["terminal_velocity_reference"], rel=1e-9)
    assert abs(v[t > 5e-3 + 1e-9].mean() - model) <= 0.01 * exact
