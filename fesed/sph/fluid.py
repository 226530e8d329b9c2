r"""Weakly compressible SPH on the locally averaged Navier-Stokes equations (seed section 2.2;
Robinson, Luding & Ramaioli 2014, Int. J. Multiphase Flow 59).

Each fluid particle a carries a constant mass :math:`m_a` [kg], velocity :math:`u_a` [m/s] and
*superficial* density :math:`\rho_a = \varepsilon_a\rho_f` [kg/m^3]. Its smoothing length is
:math:`h_a = 1.5\,(m_a/\rho_a)^{1/3}` (seed, after eq 9), so it grows where the porosity falls.

- Continuity, seed eqs 5-6: :math:`D\rho_a/Dt = \Omega_a^{-1}\sum_b m_b\,u_{ab}\cdot\nabla_a W_{ab}(h_a)`,
  :math:`\Omega_a = 1 + \frac{h_a}{3\rho_a}\sum_b m_b\,\partial W_{ab}(h_a)/\partial h` (since
  :math:`\partial h/\partial\rho = -h/(3\rho)`).
- Mixture continuity (``continuity = "mixture"``): the intrinsic density :math:`\hat\rho = \rho/\varepsilon`
  by the divergence of the mixture's volume flux, :math:`D\hat\rho_a/Dt = -(\hat\rho_a/\varepsilon_a)
  \nabla\cdot(\varepsilon u + \textstyle\sum_j V_j v_j W)_a` (the fluid's continuity with the kernel
  porosity's own, :math:`\partial\varepsilon/\partial t = \nabla\cdot\sum_j V_j v_j W`), and
  :math:`\rho_a = \varepsilon_a\hat\rho_a`. The flux is smooth across a porosity jump where u and
  :math:`\varepsilon` are not, so the SPH sum does not leave a density error at a block's faces
  to accumulate, as eq 5 does with a porosity that comes from the particles (docs/sph_dem.md).
  With ``conserve_volume`` the rate's column mean is taken out, so the fluid's intrinsic volume
  :math:`\sum_a m_a/\hat\rho_a` stays constant, as it does in a closed or periodic column
  (:meth:`SPHFluid._hold_volume`).
- Density diffusion (delta-SPH) on :math:`\hat\rho`: Molteni & Colagrossi (2009), or
  (``diffusion_form = "antuono"``) on each pair's difference less its linear part by a
  renormalised gradient (Antuono, Colagrossi & Marrone 2012), which drives no mass flux down a
  smooth gradient.
- Momentum, seed eq 7 with the viscous term of Morris, Fox & Zhu (1997), J. Comput. Phys. 136:

  .. math:: \frac{Du_a}{Dt} = -\sum_b m_b\Big[\frac{P_a}{\Omega_a\rho_a^2}\nabla_a W_{ab}(h_a)
     + \frac{P_b}{\Omega_b\rho_b^2}\nabla_a W_{ab}(h_b)\Big]
     + \sum_b m_b\,\frac{\nu(\rho_a+\rho_b)}{\rho_a\rho_b}\,
       \frac{x_{ab}\cdot\bar\nabla_a W_{ab}}{r_{ab}^2 + 0.01\bar h^2}\,u_{ab} + \frac{f_a}{m_a} + b,

  the superficial dynamic viscosity :math:`\rho\nu`. Morris's term, not Monaghan's artificial
  viscosity: it is a consistent discretisation of the laminar viscous stress, so the settling
  drag, the channel flows and the Stokes regime of the seed's cases come out at the fluid's
  own viscosity, with no free coefficient to tune (artificial viscosity's effective
  viscosity :math:`\alpha h c/10` depends on resolution and sound speed).
- Equation of state, seed eq 9 (Tait, :math:`\gamma = 7`, :math:`B = \rho_f c^2/\gamma`):
  :math:`P_a = B[(\rho_a/(\varepsilon_a\rho_f))^\gamma - 1]`.
- Background pressure :math:`P_0` (``background_pressure``; fesed/sph/acoustics.py sets 10 times the
  pressure the fluid carries under the particles, a third of that under the mixture continuity,
  unless the case sets it): the equation of state's
  pressure is :math:`P_0` plus eq 9, but eq 7 takes the disturbance :math:`P - P_0` and applies
  :math:`P_0` in the volume form of Hu & Adams (2006),
  :math:`-\frac{P_0}{m_a}\sum_b (V_a^2 + V_b^2)\,\bar\nabla_a W_{ab}` with :math:`V = m/\rho`:
  zero on a lattice of equal volumes, which the initial state is at any porosity, and a
  restoring force where particles crowd (the tensile instability of negative pressures, which
  grew a layer-by-layer mode in a settling block). The density form
  :math:`m_b P_0 (\rho_a^{-2} + \rho_b^{-2})\nabla W` would push wherever the superficial density
  varies (a block's edges). Volumes do change as fluid crosses a porosity gradient, so
  :math:`P_0` is not free there: the pressure that balances its force on the fluid lifts a
  settling block, unless the particles feel that force too (fesed/sph/coupling.py
  ``background_on_particles``; docs/sph_dem.md).
- Transport-velocity scheme (``scheme = "transport"``; Adami, Hu & Adams 2013, J. Comput.
  Phys. 241): the P_0 sum moves the particles only, :math:`\tilde u = u + \Delta t\,a_0`,
  and the continuity sum takes :math:`\tilde u` (the density follows the particles as they
  move); the momentum takes :math:`P - P_0` alone, so a uniform P_0 cannot push a lattice apart.
  Adami's extra stress :math:`\rho u \otimes (\tilde u - u)` is left out. Measured against the
  seed's scheme: docs/sph_dem.md.
- Walls (no-slip and free-slip): layers of fixed boundary particles after Adami, Hu & Adams
  (2012), J. Comput. Phys. 231: pressure extrapolated from the fluid with the hydrostatic term,
  :math:`P_w = [\sum_f P_f W_{wf} + (b - a_w)\cdot\sum_f\rho_f x_{wf}W_{wf}]/\sum_f W_{wf}`,
  density from the inverse equation of state, and in the viscous term the velocity
  :math:`2u_{wall} - \tilde u_w` (no-slip) or the mirrored normal component (free-slip).
- Time stepping: symplectic Euler, staggered: kick the velocity with the momentum rate at the
  current state, drift, then step the density with the continuity rate at the new positions
  and velocities (:meth:`SPHFluid.advance`, :meth:`SPHFluid.pressures`).

The body acceleration b of the fluid is :math:`g - \nabla p_h/\rho_f`: the caller may carry the
hydrostatic pressure :math:`p_h` analytically (then b = 0 in a walled column and the SPH
pressure is the disturbance only), see fesed/runs/sph_dem.py.

Parallel layout (fesed/sph/slabs.py): slabs along x, like the DEM's. A rank holds the fluid
and wall particles of its slab and, as ghosts, the other ranks' particles within the
neighbour lists' cut-off of it; fluid particles migrate to the slab they are in when the
lists are rebuilt, and the ghosts' fields are refreshed after each phase (positions and
velocities after the drift; density, pressure and Omega after continuity; the walls' after
theirs). Every list is sorted by global particle id, so each sum runs in the same order
whichever rank computes it, and any number of ranks gives bitwise the same result as one.
"""

import dataclasses
import math

import numba
import numpy as np

from fesed.sph import kernel
from fesed.sph.neighbours import max_displacement, neighbour_lists, separation, sort_lists, wrap
from fesed.sph.slabs import Slabs

NO_SLIP, FREE_SLIP = 1, 2
WALL_KINDS = {"no-slip": NO_SLIP, "free-slip": FREE_SLIP}
SCHEMES = ("seed", "transport")
DIFFUSION_FORMS = ("molteni", "antuono")
CONTINUITY_FORMS = ("superficial", "mixture")


@dataclasses.dataclass(frozen=True)
class SPHConfig:
    """An SPH fluid in the box [0, L]^3 (SI units)."""

    box: tuple                    # (Lx, Ly, Lz) [m]
    periodic: tuple               # (bool, bool, bool)
    spacing: float                # initial particle spacing [m]
    density: float                # intrinsic fluid density rho_f [kg/m^3]
    viscosity: float              # dynamic viscosity mu [Pa s]
    sound_speed: float            # c [m/s]
    body: tuple = (0.0, 0.0, 0.0)  # body acceleration b of the fluid [m/s^2]
    walls: tuple = ("no-slip", "no-slip")  # (bottom, top) of a walled z; x, y walls are no-slip
    eos_exponent: float = 7.0     # gamma of seed eq 9
    h_factor: float = 1.5         # h = h_factor (m / rho)^(1/3)
    wall_layers: int = 4          # boundary layers (support 2h = 3 spacings at h = 1.5 dx)
    cfl: float = 0.25             # dt <= cfl h / (c + |u|max)
    density_diffusion: float = 0.0  # delta of delta-SPH (Molteni & Colagrossi 2009); 0: none
    diffusion_form: str = "molteni"   # "molteni": on the density difference; "antuono": less its linear part
    continuity: str = "superficial"   # "superficial": seed eq 5; "mixture": the intrinsic density by the mixture's flux
    background_pressure: float = 0.0  # P_0 added to eq 9 [Pa], applied in the volume form (above)
    scheme: str = "seed"          # "seed": P_0 in the momentum; "transport": in the transport velocity only
    conserve_volume: bool = False  # mixture continuity: the rate less its column mean (the fluid's volume held)

    @property
    def stiffness(self):
        """B = rho_f c^2 / gamma [Pa]."""
        return self.density * self.sound_speed**2 / self.eos_exponent

    @property
    def kinematic_viscosity(self):
        return self.viscosity / self.density


def lattice(config):
    """Fluid and wall particle positions of a cubic lattice over the box.

    Returns (positions (n, 3), spacing (3,), nf, wall_kind (n - nf,), wall_axis (n - nf,)):
    fluid particles first, at cell centres; along each walled axis ``wall_layers`` layers
    beyond each end. Spacing per axis is L / round(L / spacing).
    """
    box = np.asarray(config.box, float)
    counts = np.maximum(1, np.rint(box / config.spacing)).astype(int)
    dx = box / counts
    axes = []
    for k in range(3):
        lo = 0 if config.periodic[k] else -config.wall_layers
        hi = counts[k] if config.periodic[k] else counts[k] + config.wall_layers
        axes.append((np.arange(lo, hi) + 0.5) * dx[k])
    g = np.meshgrid(*axes, indexing="ij")
    pos = np.stack([a.ravel() for a in g], axis=1)
    outside = np.zeros(len(pos), bool)
    axis = -np.ones(len(pos), int)
    for k in range(3):
        if not config.periodic[k]:
            out_k = (pos[:, k] < 0) | (pos[:, k] > box[k])
            axis[out_k & ~outside] = k
            outside |= out_k
    fluid, walls = pos[~outside], pos[outside]
    wall_axis = axis[outside]
    kind = np.full(len(walls), NO_SLIP, np.int64)
    if not config.periodic[2]:
        low = walls[:, 2] < 0
        z_walls = wall_axis == 2
        kind[z_walls & low] = WALL_KINDS[config.walls[0]]
        kind[z_walls & ~low] = WALL_KINDS[config.walls[1]]
    return np.concatenate([fluid, walls]), dx, len(fluid), kind, wall_axis


def eos_density(p, eps, rho0, stiffness, exponent, background=0.0):
    """The inverse of seed eq 9: the superficial density [kg/m^3] at pressure p [Pa]."""
    return eps * rho0 * np.maximum(1.0 + (p - background) / stiffness, 1e-6) ** (1.0 / exponent)


# -- the sums (Numba; each over one range of query particles and its compressed lists) ------


@numba.njit(cache=True, fastmath=True)
def _omega_continuity(lo, start, index, nf, x, u, w, scale, m, rho, h, ih, dscale, intrinsic, vol, box, per,
                      diffusion, grad, omega, drho):
    """Variable-h correction Omega_a (seed eq 6) and a density rate of fluid particles, at the
    positions and velocities given: ``scale_a sum_b w_b (u_a - u_b) . grad_a W_ab / Omega_a``
    plus delta-SPH (``diffusion`` > 0) on the intrinsic density, times ``dscale_a``. Seed eq 5
    (D rho_a/Dt of the superficial density): ``w`` = m, ``scale`` = 1, ``dscale`` = eps; the
    mixture form (D of the intrinsic density): ``u`` the mixture's volume flux, ``w`` = m/rho,
    ``scale`` = (rho/eps)/eps, ``dscale`` = 1.

    (``fastmath``: each particle's sum runs in its list's order on any rank, so ranks still
    agree bitwise; the kernels take 1/h and x_ab (dW/dr)/r, so a pair costs one square root;
    ``ih`` = 1/h, ``intrinsic`` = rho/eps and ``vol`` = m/rho per particle, to save divisions;
    ``grad``: the intrinsic density's gradient, whose linear part the diffusion leaves out, or
    zeros for Molteni & Colagrossi's form.)"""
    for i in range(start.shape[0] - 1):
        a = lo + i
        s = 0.0
        dr = 0.0
        iha = ih[a]
        ra = intrinsic[a]
        ua0, ua1, ua2 = u[a, 0], u[a, 1], u[a, 2]
        xa0, xa1, xa2 = x[a, 0], x[a, 1], x[a, 2]
        dcoef = diffusion * h[a] * 2.0 * dscale[a]
        soft = 0.01 * h[a] * h[a]
        for n in range(start[i], start[i + 1]):
            b = index[n]
            d0 = wrap(xa0 - x[b, 0], box[0], per[0])
            d1 = wrap(xa1 - x[b, 1], box[1], per[1])
            d2 = wrap(xa2 - x[b, 2], box[2], per[2])
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            if r2 * iha * iha >= 4.0:               # outside the support 2 h_a (the lists' skin)
                continue
            r = np.sqrt(r2)
            s += m[b] * kernel.dw_dh_inv(r, iha)
            if r2 == 0.0:
                continue
            fa = kernel.grad_factor(r, iha)
            if b < nf:
                dr += scale[a] * w[b] * ((ua0 - u[b, 0]) * d0 + (ua1 - u[b, 1]) * d1 + (ua2 - u[b, 2]) * d2) * fa
            else:                                   # walls: at rest for continuity
                dr += scale[a] * w[b] * (ua0 * d0 + ua1 * d1 + ua2 * d2) * fa
            if diffusion > 0.0:                     # delta-SPH on the intrinsic density rho / eps (walls too)
                if b < nf:                          # x_b - x_a = -d: the linear part is -(g_a + g_b) . d / 2
                    lin = 0.5 * ((grad[a, 0] + grad[b, 0]) * d0 + (grad[a, 1] + grad[b, 1]) * d1
                                 + (grad[a, 2] + grad[b, 2]) * d2)
                else:
                    lin = grad[a, 0] * d0 + grad[a, 1] * d1 + grad[a, 2] * d2
                dr -= dcoef * (intrinsic[b] - ra + lin) * vol[b] * r2 * fa / (r2 + soft)
        om = min(max(1.0 + h[a] / (3.0 * rho[a]) * s, 0.5), 2.0)
        omega[a] = om
        drho[a] = dr / om


@numba.njit(cache=True, fastmath=True)
def _intrinsic_gradient(lo, start, index, x, ih, intrinsic, vol, box, per, grad):
    r"""Renormalised gradient of the intrinsic density rho/eps at fluid particles (Antuono,
    Colagrossi & Marrone 2012, Comput. Phys. Commun. 183, eq 14):
    :math:`\langle\nabla\hat\rho\rangle_a = -M_a^{-1}\sum_b V_b(\hat\rho_b - \hat\rho_a)\nabla_a W_{ab}`,
    :math:`M_a = \sum_b V_b\,x_{ab}\otimes\nabla_a W_{ab}`, exact for a linear field on any
    neighbourhood (walls included); zero where M_a is singular (too few neighbours)."""
    for i in range(start.shape[0] - 1):
        a = lo + i
        iha = ih[a]
        ra = intrinsic[a]
        m00 = m01 = m02 = m11 = m12 = m22 = 0.0
        s0 = s1 = s2 = 0.0
        for n in range(start[i], start[i + 1]):
            b = index[n]
            d0 = wrap(x[a, 0] - x[b, 0], box[0], per[0])
            d1 = wrap(x[a, 1] - x[b, 1], box[1], per[1])
            d2 = wrap(x[a, 2] - x[b, 2], box[2], per[2])
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            if r2 == 0.0 or r2 * iha * iha >= 4.0:
                continue
            f = vol[b] * kernel.grad_factor(np.sqrt(r2), iha)
            m00 += f * d0 * d0
            m01 += f * d0 * d1
            m02 += f * d0 * d2
            m11 += f * d1 * d1
            m12 += f * d1 * d2
            m22 += f * d2 * d2
            q = f * (intrinsic[b] - ra)
            s0 += q * d0
            s1 += q * d1
            s2 += q * d2
        c00 = m11 * m22 - m12 * m12
        c01 = m02 * m12 - m01 * m22
        c02 = m01 * m12 - m02 * m11
        det = m00 * c00 + m01 * c01 + m02 * c02
        scale = (m00 + m11 + m22) / 3.0
        if not abs(det) > 1e-6 * abs(scale) ** 3:
            grad[a, 0] = grad[a, 1] = grad[a, 2] = 0.0
            continue
        c11 = m00 * m22 - m02 * m02
        c12 = m01 * m02 - m00 * m12
        c22 = m00 * m11 - m01 * m01
        grad[a, 0] = -(c00 * s0 + c01 * s1 + c02 * s2) / det
        grad[a, 1] = -(c01 * s0 + c11 * s1 + c12 * s2) / det
        grad[a, 2] = -(c02 * s0 + c12 * s1 + c22 * s2) / det


@numba.njit(cache=True)
def _walls(lo, start, index, nf, x, m, rho, h, u, p, box, per, accel, kind, axis, rho0, stiff, gam,
           pbg, volume, p_out, rho_out, uw_out, omega, m_out):
    """Adami et al. (2012) wall pressure, density and viscous velocity from the fluid nearby,
    and the wall particles' Omega by the fluid's formula (with Omega = 1 at walls the pressure
    terms of eq 7 no longer cancel in a uniform state: the first layer sank at 2.3 m/s^2)."""
    for i in range(start.shape[0] - 1):
        w = lo + i
        sw = 0.0
        sp = 0.0
        sr = 0.0
        su0 = 0.0
        su1 = 0.0
        su2 = 0.0
        sh = 0.0
        for n in range(start[i], start[i + 1]):
            f = index[n]
            d0, d1, d2, r = separation(x[w], x[f], box, per)
            sh += m[f] * kernel.dw_dh(r, h[w])
            if f >= nf:
                continue
            wt = kernel.w(r, h[w])
            sw += wt
            sp += p[f] * wt
            sr += rho[f] * (accel[0] * d0 + accel[1] * d1 + accel[2] * d2) * wt
            su0 += u[f, 0] * wt
            su1 += u[f, 1] * wt
            su2 += u[f, 2] * wt
        if sw > 0.0:
            pw = (sp + sr) / sw
            ut0, ut1, ut2 = su0 / sw, su1 / sw, su2 / sw
        else:
            pw = 0.0
            ut0 = ut1 = ut2 = 0.0
        p_out[w] = pw
        if sw == 0.0:
            pw = pbg
        rho_out[w] = rho0 * max(1.0 + (pw - pbg) / stiff, 1e-6) ** (1.0 / gam)
        omega[w] = min(max(1.0 + h[w] / (3.0 * rho_out[w]) * sh, 0.5), 2.0)
        m_out[w] = rho_out[w] * volume      # a wall particle keeps its volume (Adami et al.)
        if kind[w] == 1:                            # no-slip: 2 u_wall - u~ with u_wall = 0
            uw_out[w, 0], uw_out[w, 1], uw_out[w, 2] = -ut0, -ut1, -ut2
        else:                                       # free-slip: mirror the normal component
            uw_out[w, 0], uw_out[w, 1], uw_out[w, 2] = ut0, ut1, ut2
            k = axis[w]
            uw_out[w, k] = -uw_out[w, k]


@numba.njit(cache=True, fastmath=True)
def _rates(lo, start, index, nf, x, u, uw, m, irho, h, ih, pf, vol, pbg, box, per, nu, body, extra, acc,
           transport, shift):
    """Momentum (seed eq 7 + Morris viscosity) of fluid particles (``fastmath``: as in
    :func:`_omega_continuity`; per particle ``irho`` = 1/rho, ``ih`` = 1/h,
    ``pf`` = (P - P_0)/(Omega rho^2) and ``vol`` = m/rho; ``pbg`` = P_0, applied in the volume form
    of :class:`SPHFluid`: into ``acc`` with the seed's scheme, and into ``shift`` with either scheme,
    the transport velocity's with ``transport``, what the particles' pressure force takes with
    fesed/sph/coupling.py ``background_on_particles`` otherwise)."""
    for i in range(start.shape[0] - 1):
        a = lo + i
        pa = pf[a]
        iha = ih[a]
        ira = irho[a]
        ua0, ua1, ua2 = u[a, 0], u[a, 1], u[a, 2]
        xa0, xa1, xa2 = x[a, 0], x[a, 1], x[a, 2]
        a0 = body[0] + extra[a, 0] / m[a]
        a1 = body[1] + extra[a, 1] / m[a]
        a2 = body[2] + extra[a, 2] / m[a]
        va2 = vol[a] * vol[a]
        bg = 0.5 * pbg / m[a]
        s0 = s1 = s2 = 0.0
        for n in range(start[i], start[i + 1]):
            b = index[n]
            if b == a:
                continue
            d0 = wrap(xa0 - x[b, 0], box[0], per[0])
            d1 = wrap(xa1 - x[b, 1], box[1], per[1])
            d2 = wrap(xa2 - x[b, 2], box[2], per[2])
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            ihb = ih[b]
            if r2 == 0.0 or (r2 * iha * iha >= 4.0 and r2 * ihb * ihb >= 4.0):   # outside both supports
                continue
            r = np.sqrt(r2)
            fa = kernel.grad_factor(r, iha)
            fb = kernel.grad_factor(r, ihb)
            if b < nf:
                c0, c1, c2 = u[b, 0], u[b, 1], u[b, 2]
            else:                                   # walls: the Adami viscous velocity
                c0, c1, c2 = uw[b, 0], uw[b, 1], uw[b, 2]
            fp = m[b] * (pa * fa + pf[b] * fb)
            fq = bg * (va2 + vol[b] * vol[b]) * (fa + fb)
            s0 -= fq * d0
            s1 -= fq * d1
            s2 -= fq * d2
            if not transport:
                fp += fq
            a0 -= fp * d0
            a1 -= fp * d1
            a2 -= fp * d2
            hb = 0.5 * (h[a] + h[b])
            visc = m[b] * nu * (ira + irho[b]) * (0.5 * r2 * (fa + fb)) / (r2 + 0.01 * hb * hb)
            a0 += visc * (ua0 - c0)
            a1 += visc * (ua1 - c1)
            a2 += visc * (ua2 - c2)
        acc[a, 0], acc[a, 1], acc[a, 2] = a0, a1, a2
        shift[a, 0], shift[a, 1], shift[a, 2] = s0, s1, s2


#: Verlet skin of the neighbour lists, as a fraction of the kernel support 2 h_max.
LIST_SKIN = 0.15


def step_limits(h, sound_speed, nu, cfl, umax=0.0, body=0.0, extra_rate=0.0):
    """The explicit SPH step limits [s] (name -> value) for smoothing length ``h``: sound-speed
    CFL cfl h / (c + |u|max) (Monaghan 1992), viscous h^2 / (8 nu) (Morris et al. 1997), body
    force 0.25 sqrt(h / |b|) (Monaghan 1992), drag relaxation 0.5 / rate."""
    out = {"sound_speed": cfl * h / (sound_speed + umax), "viscous": 0.125 * h * h / nu}
    if body > 0:
        out["body_force"] = 0.25 * math.sqrt(h / body)
    if extra_rate > 0:
        out["drag_relaxation"] = 0.5 / extra_rate
    return out


class SPHFluid:
    """The fluid and wall particles of one SPH run on ``comm``, with their neighbour lists.

    Rows of the per-particle arrays on a rank (fesed/sph/slabs.py): ``[0, n_own)`` owned fluid,
    ``[n_own, nf)`` ghost fluid, ``[nf, nf + w_own)`` owned walls, ``[nf + w_own, n)`` ghost walls;
    ``gid`` is the row's global id (fluid 0 .. n_fluid - 1 in lattice order, then the walls).
    :meth:`gather` gives any field over all particles in id order.
    """

    #: Per-row arrays; the first ones (to ``_m_new``) carry a step to the next.
    STATE = ("x", "u", "ut", "rho", "rhoi", "m", "h", "eps", "solid_flux", "p", "omega", "uw", "drho", "acc",
             "shift", "extra", "_m_new")
    ROWS = STATE + ("x_layout", "gid", "kind", "axis")

    def __init__(self, comm, config, hydrostatic=None):
        """``hydrostatic``: callable z -> initial pressure [Pa] (default 0: the fluid starts at
        P = 0); the porosity starts at 1 (a coupling sets it, fesed/runs/sph_dem.py)."""
        self.comm, self.config = comm, config
        self.rank, self.size = comm.Get_rank(), comm.Get_size()
        c = config
        pos, dx, nf, kind, axis = lattice(config)
        self.n_fluid, self.n_wall = nf, len(pos) - nf
        self.dx = dx
        self.volume0 = float(np.prod(dx))
        self.box = np.asarray(c.box, float)
        self.per = np.asarray(c.periodic, np.bool_)
        self.slabs = Slabs(comm, self.box, self.per)
        self.rho0, self.B, self.gam = c.density, c.stiffness, c.eos_exponent
        self.pbg = c.background_pressure
        if c.scheme not in SCHEMES:
            raise ValueError(f"SPH scheme {c.scheme!r}: one of {SCHEMES}")
        if c.diffusion_form not in DIFFUSION_FORMS:
            raise ValueError(f"SPH density diffusion form {c.diffusion_form!r}: one of {DIFFUSION_FORMS}")
        self._renormalised = c.diffusion_form == "antuono" and c.density_diffusion > 0.0
        if c.continuity not in CONTINUITY_FORMS:
            raise ValueError(f"SPH continuity {c.continuity!r}: one of {CONTINUITY_FORMS}")
        self.mixture = c.continuity == "mixture"
        if c.conserve_volume and not self.mixture:
            raise ValueError("SPH conserve_volume needs the mixture continuity")
        self.transport = c.scheme == "transport"
        self.nu = c.kinematic_viscosity
        self.body = np.asarray(c.body, float)
        self.h_wall = c.h_factor * self.volume0 ** (1.0 / 3.0)
        # the whole lattice's initial state (cheap), then this rank's slab of it
        n = len(pos)
        p0 = np.zeros(n) if hydrostatic is None else hydrostatic(pos[:, 2])
        p0 = p0 + self.pbg
        rho = eos_density(p0, np.ones(n), self.rho0, self.B, self.gam, self.pbg)
        m = rho * self.volume0                    # so m/rho = dx^3 and h = 1.5 dx at the start
        h = c.h_factor * (m / rho) ** (1.0 / 3.0)
        h[nf:] = self.h_wall
        zeros, zeros3 = np.zeros(n), np.zeros((n, 3))
        rows = {"x": pos, "u": zeros3, "ut": zeros3, "shift": zeros3, "rho": rho, "rhoi": rho, "m": m,
                "solid_flux": zeros3, "h": h, "eps": np.ones(n),
                "p": p0, "omega": np.ones(n), "uw": zeros3, "drho": zeros, "acc": zeros3, "extra": zeros3,
                "_m_new": m, "x_layout": pos, "gid": np.arange(n, dtype=np.int64),
                "kind": np.concatenate([np.zeros(nf, np.int64), kind]),
                "axis": np.concatenate([-np.ones(nf, np.int64), axis])}
        own = self.slabs.owner(pos[:, 0]) == self.rank
        fluid = own & (np.arange(n) < nf)
        walls = own & (np.arange(n) >= nf)
        self._place({k: v[fluid].copy() for k, v in rows.items()}, None,
                    {k: v[walls].copy() for k, v in rows.items()}, None)
        self.layout = 0                           # counts the rebuilds of the row layout
        self.time = 0.0
        self.steps = 0
        self.rebuilds = 0
        self._pending = 0.0                       # the density step advance() left to pressures()
        self._volume_target = None                # conserve_volume: the fluid's intrinsic volume [m^3]
        self._lists = None
        self._plans = None
        self._ones = self._zeros3 = np.empty(0)

    # -- the row layout (fesed/sph/slabs.py) --------------------------------------------------
    def _place(self, own_f, ghost_f, own_w, ghost_w):
        """Set the per-row arrays from owned and ghost rows of fluid and walls."""
        parts = [p for p in (own_f, ghost_f, own_w, ghost_w) if p is not None]
        for name in self.ROWS:
            setattr(self, name, np.ascontiguousarray(np.concatenate([p[name] for p in parts])))
        self.n_own = len(own_f["gid"])
        self.nf = self.n_own + (len(ghost_f["gid"]) if ghost_f is not None else 0)
        self.w_own = len(own_w["gid"])
        self.n = len(self.gid)

    def _owned_rows(self):
        f = {k: getattr(self, k)[: self.n_own].copy() for k in self.ROWS}
        w = {k: getattr(self, k)[self.nf: self.nf + self.w_own].copy() for k in self.ROWS}
        return f, w

    def _relayout(self, cut, own_f, own_w, migrate):
        """Rows from owned fluid ``own_f`` and walls ``own_w`` (name -> array): migrate the fluid by
        its positions (if ``migrate``), ghosts within ``cut`` of each slab by ``x_layout``, and the
        owned particles' Verlet lists at ``x_layout``, sorted by global id. Collective."""
        if migrate:
            own_f = self.slabs.migrate(own_f, own_f["x_layout"][:, 0])
        pf = self.slabs.plan(own_f["x_layout"][:, 0], cut)
        pw = self.slabs.plan(own_w["x_layout"][:, 0], cut)
        self._place(own_f, self.slabs.ghosts(pf, own_f), own_w, self.slabs.ghosts(pw, own_w))
        self._plans = (pf, pw)
        xl = self.x_layout
        self._lists = (sort_lists(neighbour_lists(xl, xl, self.box, self.per, cut, 0, self.n_own), self.gid),
                       sort_lists(neighbour_lists(xl, xl, self.box, self.per, cut, self.nf, self.nf + self.w_own),
                                  self.gid))
        self._list_cut = cut
        self.layout += 1

    def refresh(self, names, walls=False):
        """Ghost rows of the fields ``names`` (or of per-row arrays given instead of a name) from
        their owners (fluid, or walls). Collective."""
        if self._plans is None or self.size == 1:
            return
        arrays = [getattr(self, k) if isinstance(k, str) else k for k in names]
        if walls:
            self.slabs.refresh(self._plans[1], arrays, self.nf, self.nf + self.w_own)
        else:
            self.slabs.refresh(self._plans[0], arrays, 0, self.n_own)

    def gather(self, name, walls=False):
        """Field ``name`` of every fluid particle (or wall particle) in global id order, on every
        rank. Collective."""
        arr = getattr(self, name)
        if walls:
            rows = slice(self.nf, self.nf + self.w_own)
            return self.slabs.gather(self.gid[rows] - self.n_fluid, arr[rows], self.n_wall)
        return self.slabs.gather(self.gid[: self.n_own], arr[: self.n_own], self.n_fluid)

    def _max(self, value):
        from mpi4py import MPI

        return self.comm.allreduce(value, op=MPI.MAX) if self.size > 1 else value

    # -- one step in phases -----------------------------------------------------------------
    def cutoff(self):
        """The kernel support 2 h_max [m]; it must stay below half of every periodic length. Collective."""
        cut = kernel.SUPPORT * self._max(float(self.h[: self.n_own].max()) if self.n_own else self.h_wall)
        per = self.box[self.per]
        if len(per) and cut >= 0.5 * per.min():
            raise FloatingPointError(f"the SPH kernel support 2 h_max = {cut:.4g} m reached half the periodic "
                                     f"length ({0.5 * per.min():.4g} m): the fluid expanded (h grows as the "
                                     "density falls); refine the spacing or check the time step")
        return cut

    def list_cutoff(self, need):
        """Verlet-list cut-off for kernel support ``need``: the skin, capped below half a period."""
        per = self.box[self.per]
        cap = 0.5 * per.min() * (1.0 - 1e-9) if len(per) else np.inf
        return min(need * (1.0 + LIST_SKIN), cap)

    def update_lists(self, moved_other=0.0):
        """Smoothing lengths from the densities, then (when the particles have moved or the
        smoothing lengths grown by more than the skin allows) migration, ghosts and the owned
        particles' Verlet lists: every pair within 2 h_max (1 + LIST_SKIN), so a list stays valid
        while 2 h_max + 2 max|x - x_layout| is below its cut-off. ``moved_other`` [m]: how far
        the particles of a coupling (fesed/sph/coupling.py) moved since the last rebuild; it
        counts like the fluid's own displacement. Collective."""
        nf = self.nf
        self.h[:nf] = self.config.h_factor * (self.m[:nf] / self.rho[:nf]) ** (1.0 / 3.0)
        need = self.cutoff()
        if self._lists is not None:
            own = self.n_own
            moved = max_displacement(self.x[:own], self.x_layout[:own], self.box, self.per) if own else 0.0
            if need + 2.0 * (self._max(moved) + moved_other) <= self._list_cut:
                return self._list_cut
        cut = self.list_cutoff(need)
        self.x_layout[: self.n_own] = self.x[: self.n_own]
        own_f, own_w = self._owned_rows()
        self._relayout(cut, own_f, own_w, migrate=True)
        self.rebuilds += 1
        return cut

    # -- checkpoints (fesed/output/checkpoint.py) ---------------------------------------------------
    def checkpoint_state(self):
        """This rank's owned rows (fluid and walls), time, counters and the lists' cut-off (a
        restart rebuilds the same ghosts and lists from the rows' ``x_layout``)."""
        own_f, own_w = self._owned_rows()
        out = {f"fluid_{k}": v for k, v in own_f.items()}
        out.update({f"wall_{k}": v for k, v in own_w.items()})
        out.update(time=self.time, steps=self.steps, rebuilds=self.rebuilds, pending=self._pending,
                   layout=self.layout, list_cut=self._list_cut if self._lists is not None else 0.0,
                   volume_target=self._volume_target or 0.0)
        return out

    def restore_state(self, data):
        """Take back :meth:`checkpoint_state` on the same number of ranks. Collective."""
        own_f = {k: np.array(data[f"fluid_{k}"]) for k in self.ROWS}
        own_w = {k: np.array(data[f"wall_{k}"]) for k in self.ROWS}
        self.time, self.steps = float(data["time"]), int(data["steps"])
        self._pending = float(data.get("pending", 0.0))
        self._volume_target = float(data.get("volume_target", 0.0)) or None
        cut = float(data["list_cut"])
        if cut > 0:
            self._relayout(cut, own_f, own_w, migrate=False)
        else:
            self._place(own_f, None, own_w, None)
            self._lists = self._plans = None
        self.layout = int(data["layout"])
        self.rebuilds = int(data["rebuilds"])

    def pressures(self):
        """Continuity, Omega and P of the fluid (porosity ``self.eps`` set by the caller), then
        the walls. Collective.

        The density step of the last :meth:`advance` is taken here, with the rate at the new
        positions and velocities (the second half of the symplectic Euler step, below); the
        first call after construction or a restart takes none."""
        (fs, fi), (ws, wi) = self._lists
        own, nf = self.n_own, self.nf
        moving = self.ut if self.transport else self.u      # the velocity the particles move with
        intrinsic, vol, ih = self.rho / self.eps, self.m / self.rho, 1.0 / self.h
        if self._ones.shape[0] != self.n:                   # per-row constants of this layout
            self._ones, self._zeros3 = np.ones(self.n), np.zeros((self.n, 3))
        grad = np.zeros((self.n, 3)) if self._renormalised else self._zeros3
        if self._renormalised:
            _intrinsic_gradient(0, fs, fi, self.x, ih, intrinsic, vol, self.box, self.per, grad)
            self.refresh((grad,))
        delta = self.config.density_diffusion * self.config.sound_speed
        if self.mixture:      # the mixture's volume flux eps u + sum_j V_j v_j W (walls: at rest)
            u, w, scale, dscale = self.eps[:, None] * moving + self.solid_flux, vol, self.rhoi / self.eps, self._ones
        else:                 # seed eq 5
            u, w, scale, dscale = moving, self.m, self._ones, self.eps
        _omega_continuity(0, fs, fi, nf, self.x, u, w, scale, self.m, self.rho, self.h, ih, dscale, intrinsic, vol,
                          self.box, self.per, delta, grad, self.omega, self.drho)
        # after the loop: every sum above reads the old densities, owned or ghost
        if self.config.conserve_volume:
            self._hold_volume()
        if self.mixture:
            self.rhoi[:own] += self._pending * self.drho[:own]
            self.rho[:own] = self.eps[:own] * self.rhoi[:own]
        else:
            self.rho[:own] += self._pending * self.drho[:own]
        self._pending = 0.0
        self.p[:own] = self.B * ((self.rho[:own] / (self.eps[:own] * self.rho0)) ** self.gam - 1.0) + self.pbg
        rho = self.rho[:own]
        bad = not np.all(np.isfinite(rho)) or np.any(rho <= 0)
        if self._max(1 if bad else 0):
            raise FloatingPointError("SPH density became non-finite or non-positive: the time step is "
                                     "too large for the sound speed or the coupling (see fesed check)")
        self.refresh(("omega", "p", "rho"))
        wlo, whi = nf, nf + self.w_own
        _walls(wlo, ws, wi, nf, self.x, self.m, self.rho, self.h, self.u, self.p, self.box, self.per,
               self.body, self.kind, self.axis, self.rho0, self.B, self.gam,
               self.pbg, self.volume0, self.p, self.rho, self.uw, self.omega, self._m_new)
        self.m[wlo:whi] = self._m_new[wlo:whi]     # after the loop: every sum read the old masses
        self.refresh(("p", "rho", "uw", "omega", "m"), walls=True)

    def _hold_volume(self):
        r"""Take the column mean of the mixture continuity's divergence out of the density rate,
        so the fluid's intrinsic volume :math:`V_f = \sum_a m_a/\hat\rho_a` stays at its value
        at the first step.

        In a closed or periodic column :math:`\int\nabla\cdot J\,dV = \oint J\cdot n\,dA = 0`
        (walls at rest, the particles' kernels inside), but the SPH sum
        :math:`(\nabla\cdot J)_a` is not antisymmetric in a and b (:math:`W(h_a)`,
        :math:`\Omega_a`), so :math:`\sum_a V_a(\nabla\cdot J)_a`, the rate of :math:`V_f`, is
        not zero: the mean density drifts, and with it the mean pressure (a settling block's
        would lose P_0 in about 1.5 s; docs/sph_dem.md). A uniform divergence
        :math:`\bar d` is taken out, :math:`D\hat\rho_a/Dt \mathrel{+}= (\hat\rho_a/\varepsilon_a)\bar d`,
        the one that brings :math:`V_f` to its target after this step to first order in it,
        :math:`\bar d = [\sum_a V_a(\nabla\cdot J)_a + (V_f - V_f^*)/\Delta t] / \sum_a V_a`
        (:math:`V = m/(\varepsilon\hat\rho)`), so the second-order change of one step is taken
        back at the next instead of adding up. The sums are :func:`fesed.parallel.exact_sums`:
        any number of ranks gives the same correction. Collective."""
        from fesed.parallel import exact_sums

        own = self.n_own
        m, intrinsic, eps = self.m[:own], self.rhoi[:own], self.eps[:own]
        rate = -m * self.drho[:own] / (intrinsic * intrinsic)       # d(m / rho_hat)/dt = V_a (div J)_a
        volume_rate, weight, volume = exact_sums(self.comm, (rate, m / (intrinsic * eps), m / intrinsic),
                                                 self.n_fluid)
        if self._volume_target is None:
            self._volume_target = volume
        if self._pending > 0.0:
            volume_rate += (volume - self._volume_target) / self._pending
        if weight > 0.0:
            self.drho[:own] += intrinsic / eps * (volume_rate / weight)

    def rates(self):
        """Du/Dt of owned fluid particles (``self.extra``: coupling forces [N])."""
        (fs, fi), _ = self._lists
        _rates(0, fs, fi, self.nf, self.x, self.u, self.uw, self.m, 1.0 / self.rho, self.h, 1.0 / self.h,
               (self.p - self.pbg) / (self.omega * self.rho * self.rho), self.m / self.rho, self.pbg, self.box,
               self.per, self.nu, self.body, self.extra, self.acc, self.transport, self.shift)

    def advance(self, dt):
        r"""Symplectic Euler, first half, for owned fluid particles: kick
        :math:`u^{n+1} = u^n + \Delta t\,(Du/Dt)^n`, drift :math:`x^{n+1} = x^n + \Delta t\,u^{n+1}`;
        then the ghosts' new positions and velocities. The density follows in :meth:`pressures`,
        :math:`\rho^{n+1} = \rho^n + \Delta t\,(D\rho/Dt)(x^{n+1}, u^{n+1}, \rho^n)`, so velocity
        and density are staggered like momentum and position: with the density rate at the old
        velocities instead (both rates at one state, explicit Euler for the acoustic pair), the
        sound waves grow by :math:`\sqrt{1 + (\omega\Delta t)^2}` per step, and a closed
        hydrostatic column blew up after 50 ms at CFL 0.25 (measured). Collective."""
        own = self.n_own
        self.u[:own] += dt * self.acc[:own]
        if self.transport:
            self.ut[:own] = self.u[:own] + dt * self.shift[:own]
        self.x[:own] += dt * (self.ut if self.transport else self.u)[:own]
        for k in range(3):
            if self.per[k]:
                self.x[:own, k] = np.mod(self.x[:own, k], self.box[k])
        self.refresh(("x", "u", "ut") if self.transport else ("x", "u"))
        self._pending = dt
        self.time += dt
        self.steps += 1

    def step(self, dt):
        """One step of a fluid without particles: (the first time: the state's pressures),
        rates, advance, lists and pressures at the new state. Collective."""
        if self._lists is None:
            self.update_lists()
            self.pressures()
        self.rates()
        self.advance(dt)
        self.update_lists()
        self.pressures()

    # -- limits and diagnostics -------------------------------------------------------------
    def time_step_limits(self, extra_rate=0.0):
        """The explicit limits [s] (name -> value): sound-speed CFL (Monaghan 1992),
        viscous (Morris et al. 1997), body force (Monaghan 1992), drag relaxation. Collective."""
        c = self.config
        own = self.n_own
        h = -self._max(-float(self.h[:own].min()) if own else -np.inf)
        h = h if np.isfinite(h) else self.h_wall
        umax = self._max(float(np.abs(self.u[:own]).max()) if own else 0.0)
        return step_limits(h, c.sound_speed, self.nu, c.cfl, umax, float(np.linalg.norm(self.body)), extra_rate)
