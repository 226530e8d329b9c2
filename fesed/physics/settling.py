r"""Analytic references: the yardsticks every simulation is checked against.

All functions are SI. Sign convention: settling velocities are returned as positive speeds
(downwards, along -z).
"""

import math

import numpy as np
from scipy import integrate, optimize

from fesed.physics.drag import drag_law


def particle_volume(diameter):
    """Sphere volume :math:`V = \\pi d^3/6` [m^3]."""
    return math.pi * diameter**3 / 6.0


def relaxation_time(diameter, particle_density, viscosity):
    """Stokes relaxation time :math:`\\tau_p = \\rho_p d^2/(18\\mu)` [s] (seed Table 3)."""
    return particle_density * diameter**2 / (18.0 * viscosity)


def reynolds_number(speed, diameter, density, viscosity):
    """Particle Reynolds number :math:`Re = \\rho |u| d/\\mu` [-]."""
    return density * abs(speed) * diameter / viscosity


def archimedes_number(diameter, particle_density, density, viscosity, g=9.81):
    """Archimedes number :math:`Ar = d^3\\rho(\\rho_p-\\rho)g/\\mu^2` [-] (seed, after eq 20)."""
    return diameter**3 * density * (particle_density - density) * g / viscosity**2


def stokes_settling_velocity(t, diameter, particle_density, density, viscosity, g=9.81):
    """Seed eqs 18-19: :math:`v(t) = (\\rho_p-\\rho)Vg/b\\,(1 - e^{-bt/m})`, :math:`b = 3\\pi\\mu d`.

    A sphere released from rest in quiescent fluid under gravity, buoyancy and Stokes drag,
    :math:`m = \\rho_p V` (no added mass, as in the seed). Returns the downward speed [m/s].
    Pass ``density=0`` for a scene without buoyancy.
    """
    volume = particle_volume(diameter)
    b = 3.0 * math.pi * viscosity * diameter
    m = particle_density * volume
    t = np.asarray(t, dtype=float)
    return (particle_density - density) * volume * g / b * -np.expm1(-b * t / m)


def stokes_terminal_velocity(diameter, particle_density, density, viscosity, g=9.81):
    """:math:`v_t = (\\rho_p - \\rho) g d^2/(18\\mu)` [m/s], the t -> inf limit of eq 18."""
    return (particle_density - density) * g * diameter**2 / (18.0 * viscosity)


def _net_weight(diameter, particle_density, density, g):
    return (particle_density - density) * particle_volume(diameter) * g


def terminal_velocity(law_name, diameter, particle_density, density, viscosity, g=9.81, eps=1.0):
    """Terminal settling speed [m/s] of a single sphere for any registered drag law.

    Solves the force balance :math:`(\\rho_p-\\rho)Vg = \\gamma(v)\\,v` of
    :mod:`fesed.physics.drag` (quiescent fluid, porosity ``eps``) by bracketed root finding.
    The drag is monotone in v for every registered law, so the root is unique; a law with a
    jump (seed eq 12 at Re = 0.5) whose balance falls in the jump raises ``ValueError``.
    Pass ``density=0`` for a scene without buoyancy.
    """
    law = drag_law(law_name)
    weight = _net_weight(diameter, particle_density, density, g)
    if weight <= 0.0:
        raise ValueError("the particle is not heavier than the fluid: it does not settle")

    def residual(v):
        re = density * eps * v * diameter / viscosity
        gamma = 3.0 * math.pi * viscosity * diameter * eps * law.normalised(re, eps)
        return gamma * v - weight

    hi = stokes_terminal_velocity(diameter, particle_density, density, viscosity, g) / eps
    while residual(hi) < 0.0:
        hi *= 2.0
    v = optimize.brentq(residual, 0.0, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)
    if abs(residual(v)) > 1e-9 * weight:
        raise ValueError(f"drag law {law_name!r} has no force balance: it jumps across the weight at v = {v:g} m/s")
    return v


def settling_velocity_history(law_name, t, diameter, particle_density, density, viscosity, g=9.81):
    """Downward speed v(t) [m/s] of a sphere released from rest, for any drag law.

    Integrates :math:`m\\,dv/dt = (\\rho_p-\\rho)Vg - \\gamma(v) v` with a tight-tolerance
    Runge-Kutta (rtol 1e-11); for Stokes drag it is eq 18.
    """
    law = drag_law(law_name)
    volume = particle_volume(diameter)
    m = particle_density * volume
    weight = _net_weight(diameter, particle_density, density, g)

    def rhs(_t, y):
        v = y[0]
        re = density * abs(v) * diameter / viscosity
        gamma = 3.0 * math.pi * viscosity * diameter * law.normalised(re, 1.0)
        return [(weight - gamma * v) / m]

    t = np.asarray(t, dtype=float)
    sol = integrate.solve_ivp(rhs, (0.0, float(t.max())), [0.0], t_eval=t, method="DOP853",
                              rtol=1e-11, atol=1e-14)
    return sol.y[0]


def block_terminal_velocity(eps, diameter, particle_density, density, viscosity, g=9.81,
                            law_name="di_felice", buoyancy="mixture"):
    """Settling speed [m/s] of a constant-porosity block filling a closed column (seed eq 20).

    In a closed column the fluid displaced by the block flows back through it,
    :math:`\\varepsilon v_f + (1-\\varepsilon) v_p = 0`, so the superficial slip
    :math:`u_t = \\varepsilon(v_p - v_f) = v_p` is the block speed; and the pressure gradient
    in the suspension is the mixture's hydrostatic one, so the net weight per particle is
    :math:`\\varepsilon(\\rho_p-\\rho)Vg`. The force balance per particle is then

    .. math:: \\varepsilon(\\rho_p-\\rho) V g = 3\\pi\\mu d\\,\\hat F(Re, \\varepsilon)\\, v_p,
              \\qquad Re = \\rho v_p d/\\mu,

    which for Di Felice drag is seed eq 20,
    :math:`0.63^2 Re^2 + 6.048 Re^{1.5} + 23.04 Re = \\tfrac43 Ar\\,\\varepsilon^{1+\\xi(Re)}`
    (the seed prints 0.392 for :math:`0.63^2 = 0.3969`, and 1.333 for 4/3). Solved with
    :math:`\\xi` taken at the solution's own Re.

    ``buoyancy="fluid"`` takes the buoyancy of the pure fluid instead, net weight
    :math:`(\\rho_p-\\rho)Vg` (the :math:`\\varepsilon^{\\xi}` form). The seed's Table 3
    terminal velocities and Reynolds numbers (e.g. 1.3e-3 m/s at eps = 0.6 in water) are
    reproduced by that form, not by its own eq 20, which gives 0.81e-3 m/s there; its
    printed 0.0102 m/s for air is 0.102 m/s.
    """
    law = drag_law(law_name)
    if buoyancy not in ("mixture", "fluid"):
        raise ValueError(f"buoyancy must be 'mixture' or 'fluid', not {buoyancy!r}")
    weight = _net_weight(diameter, particle_density, density, g)
    if weight <= 0.0:
        raise ValueError("the particles are not heavier than the fluid: the block does not settle")
    if buoyancy == "mixture":
        weight *= eps

    def residual(v):
        re = density * v * diameter / viscosity
        # gamma * |v_p - v_f| with v_p - v_f = v_p/eps and gamma = 3 pi mu d eps F_hat
        return 3.0 * math.pi * viscosity * diameter * law.normalised(re, eps) * v - weight

    hi = stokes_terminal_velocity(diameter, particle_density, density, viscosity, g)
    while residual(hi) < 0.0:
        hi *= 2.0
    return optimize.brentq(residual, 0.0, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)


def eq20_residual(re, eps, diameter, particle_density, density, viscosity, g=9.81,
                  coefficients=(0.63**2, 6.048, 23.04, 4.0 / 3.0)):
    """Seed eq 20 as written: :math:`a Re^2 + b Re^{1.5} + c Re - k\\,Ar\\,\\varepsilon^{1+\\xi}`.

    ``coefficients=(0.392, 6.048, 23.04, 1.333)`` gives the seed's printed numbers.
    """
    a, b, c, k = coefficients
    ar = archimedes_number(diameter, particle_density, density, viscosity, g)
    xi = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
    return a * re**2 + b * re**1.5 + c * re - k * ar * eps ** (1.0 + xi)
