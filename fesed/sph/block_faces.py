r"""How fast a rigid constant-porosity block settles by SPH-DEM when the kernel smooths its
faces: a one-dimensional model of the coupling (fesed/sph/coupling.py) with the mixture
continuity (fesed/sph/fluid.py), at steady state.

The block (porosity :math:`\varepsilon_b`, height H, spanning a closed column periodic in x and
y) and its fluid depend on z alone, so every kernel sum over a plane of particles becomes a
convolution with the plane integral of the 3-D kernel,
:math:`K(\zeta) = 2\pi\int_{|\zeta|}^{2h} W(r, h)\, r\,dr`. With :math:`n V = (1-\varepsilon_b)`
inside the block and 0 outside, the downward block speed v and upward fluid speed w:

- eq 4 at the fluid: :math:`\varepsilon_f = 1 - K * (nV)`;
- the mixture continuity, no net volume flux: :math:`w = (1 - \varepsilon_f)\,v/\varepsilon_f`;
- at the particles, Shepard averages: :math:`\tilde\varepsilon = K * \varepsilon_f`,
  :math:`\tilde w = K * w`; drag :math:`F = \gamma(\tilde\varepsilon)(v + \tilde w)`,
  :math:`\gamma = 3\pi\mu d\,\tilde\varepsilon\,\hat F(Re, \tilde\varepsilon)`,
  :math:`Re = \rho_f\tilde\varepsilon(v + \tilde w)d/\mu`;
- the pressure gradient the particles read is the weighted least-squares fit over the fluid,
  in 1-D the convolution of the gradient with :math:`K_g(s)\propto\int_{|s|}^{2h}K(\zeta)\zeta\,d\zeta`;
- the fluid carries the whole pressure gradient and takes back the particles' drag and
  pressure force by eq 8, so the pressure's excess over the fluid's hydrostatics,
  :math:`Q = -\partial_z P - \rho_f g`, solves :math:`Q = K * [nF] + K * [nV\,(K_g * Q)]`;
- the rigid block: :math:`\int n\,[F + V (K_g * Q)]\,dz = \int n\,V(\rho_p - \rho_f) g\,dz`.

Without smoothing this is seed eq 20 (:math:`F = \varepsilon_b(\rho_p - \rho_f)Vg`). The ratio
of the two speeds is the smoothing's own bias, which a finer step or another scheme does not
remove at that h/H: +6.0 / +4.3 / +2.7 / +1.3 % at eps 0.6 / 0.7 / 0.8 / 0.9 for the seed blocks at 2h/H = 0.1,
falling as h (docs/sph_dem.md compares it with the runs).
"""

import math

import numpy as np
from scipy import optimize

from fesed.physics import drag
from fesed.physics.settling import block_terminal_velocity, particle_volume

#: Grid points per smoothing length of the model's z grid (the ratio is within 3e-5 of its limit).
POINTS_PER_H = 50


def _plane_kernel(h, dz):
    """K on a grid of spacing dz over [-2h, 2h], and the gradient fit's K_g, both summing to 1."""
    zeta = np.arange(-round(2 * h / dz), round(2 * h / dz) + 1) * dz
    a = np.clip(np.abs(zeta) / h, 0.0, 2.0)
    # 2 pi int_{|zeta|}^{2h} W r dr for the Wendland C2 kernel (fesed/sph/kernel.py), in closed form:
    # with q = r/h, W r dr = (21 / 16 pi h) (1 - q/2)^4 (2q + 1) q dq
    k = 2.0 * math.pi * 21.0 / (16.0 * math.pi * h) * (_wendland_moment(2.0) - _wendland_moment(a))
    k = k / k.sum()
    # K_g(s) ~ int_{|s|}^{2h} K(zeta) zeta dzeta: the cumulative sum from the outside in, each
    # point's own term halved (the trapezoidal rule: second order in dz)
    half = k * np.abs(zeta)
    tail = np.cumsum(half[::-1])[::-1] - 0.5 * half
    kg = np.where(zeta >= 0, tail, tail[::-1])
    return k, kg / kg.sum()


def _wendland_moment(q):
    """int_0^q (1 - s/2)^4 (2s + 1) s ds."""
    return q**2 / 2 - 5 * q**4 / 8 + q**5 / 2 - 5 * q**6 / 32 + q**7 / 56


def smoothed_block_speed(eps, height, h, diameter, particle_density, density, viscosity, g=9.81,
                         law_name="di_felice"):
    """(v [m/s] of the model above, v of seed eq 20 [m/s]) for a rigid block of porosity ``eps``
    and ``height`` [m] with the SPH kernel's smoothing length ``h`` [m]."""
    law = drag.drag_law(law_name)
    exact = block_terminal_velocity(eps, diameter, particle_density, density, viscosity, g, law_name)
    dz = h / POINTS_PER_H
    k, kg = _plane_kernel(h, dz)
    margin = 3.0 * h
    z = np.arange(-margin, height + margin + dz / 2, dz)
    nv = np.where((z >= 0.0) & (z <= height), 1.0 - eps, 0.0)       # n V: the solid fraction
    inside = nv > 0

    def conv(f, kern):
        return np.convolve(f, kern, mode="same")

    eps_f = 1.0 - conv(nv, k)
    eps_p = conv(eps_f, k)[inside]
    w_over_v = conv((1.0 - eps_f) / eps_f, k)[inside]
    vol = particle_volume(diameter)
    # The pressure the particles read is linear in their drag, read = R[n F] with
    # R = K_g (1 - K nV K_g)^-1 K, so the block's sum of n V read is <a, n F> with the adjoint
    # a = K (1 - K_g nV K)^-1 K_g nV (the kernels are symmetric): solved once, by passes that
    # contract by nV <= 1 - eps each.
    x = source = conv(nv, kg)
    for _ in range(500):
        new = source + conv(nv * conv(x, k), kg)
        done = np.max(np.abs(new - x)) <= 1e-14 * np.max(np.abs(new))
        x = new
        if done:
            break
    share = 1.0 + conv(x, k)[inside]            # each particle's drag, with the pressure it makes
    weight = (nv[inside] * (particle_density - density) * g).sum()

    def force(v):
        slip = v * (1.0 + w_over_v)
        f = drag.drag_coefficients(law, slip, eps_p, diameter, density, viscosity) * slip   # [N] per particle
        return (nv[inside] / vol * f * share).sum() - weight

    hi = 2.0 * exact
    while force(hi) < 0.0:
        hi *= 2.0
    v = optimize.brentq(force, 0.0, hi, rtol=1e-12)
    return v, exact
