r"""Contact laws: small Numba functions plugged into the one pair loop of :mod:`fesed.dem.forces`.

Linear spring-dashpot in the normal direction and a Cundall & Strack (1979) tangential
spring with Coulomb friction and contact history, as LAMMPS' ``gran/hooke/history``.

For a pair with reduced mass :math:`m^* = m_i m_j/(m_i+m_j)` (a wall: :math:`m^* = m_i`),
overlap :math:`\delta` and approach speed :math:`\dot\delta`,

.. math:: F_n = k_n\delta + c_n\dot\delta, \qquad c_n = 2\zeta\sqrt{k_n m^*},
          \qquad \zeta = \frac{-\ln e}{\sqrt{\pi^2 + \ln^2 e}},

which gives exactly the coefficient of restitution :math:`e` and the contact time
:math:`t_c = \pi/(\omega_0\sqrt{1-\zeta^2})`, :math:`\omega_0 = \sqrt{k_n/m^*}`, for a
binary collision (the dashpot is not cut off at the end of the contact, as in LAMMPS'
default). Tangential: :math:`F_t = -k_t\xi - c_t v_t`, limited to :math:`\mu |F_n|`.
"""

import dataclasses
import math

import numba
import numpy as np

_jit = numba.njit(cache=True, inline="always")


@dataclasses.dataclass(frozen=True)
class ContactParameters:
    """Material parameters of the linear contact model (SI)."""

    stiffness: float                 # k_n [N/m]
    restitution: float               # e [-], in (0, 1]
    friction: float                  # Coulomb mu [-]
    tangential_stiffness_ratio: float = 2.0 / 7.0   # k_t / k_n
    tangential_damping_ratio: float = 0.5           # c_t / c_n
    wall_friction: float | None = None              # default: friction

    @property
    def damping_ratio(self):
        """:math:`\\zeta` from the restitution coefficient."""
        if self.restitution >= 1.0:
            return 0.0
        ln_e = math.log(self.restitution)
        return -ln_e / math.sqrt(math.pi**2 + ln_e**2)

    def contact_time(self, reduced_mass):
        """Binary-collision duration :math:`t_c` [s] for reduced mass ``reduced_mass``."""
        omega0 = math.sqrt(self.stiffness / reduced_mass)
        return math.pi / (omega0 * math.sqrt(1.0 - self.damping_ratio**2))

    def as_array(self):
        """Packed for kernels: kn, 2*zeta*sqrt(kn) (c_n = that * sqrt(m*)), kt/kn, ct/cn, mu, mu_wall."""
        mu_wall = self.friction if self.wall_friction is None else self.wall_friction
        return np.array([self.stiffness, 2.0 * self.damping_ratio * math.sqrt(self.stiffness),
                         self.tangential_stiffness_ratio, self.tangential_damping_ratio,
                         self.friction, mu_wall])


def from_effect(params, case):
    """The ``contacts`` effect's implementation: its contact parameters."""
    return ContactParameters(params.stiffness, params.restitution, params.friction,
                             params.tangential_stiffness_ratio, params.tangential_damping_ratio,
                             params.wall_friction)


@_jit
def linear_spring_dashpot(delta, delta_dot, reduced_mass, kn, cn_coeff):
    """Normal force magnitude [N] (positive = repulsive): :math:`k_n\\delta + c_n\\dot\\delta`."""
    return kn * delta + cn_coeff * math.sqrt(reduced_mass) * delta_dot


@_jit
def cundall_strack(xi, vt, n, fn, reduced_mass, kt, ct, mu, dt, ft_out):
    """Tangential spring with Coulomb limit; updates the history ``xi`` in place.

    ``xi`` (3,) is the tangential spring displacement [m] of the first body relative to the
    second, ``vt`` (3,) their tangential relative velocity at the contact point, ``n`` the
    unit normal. The spring is first rotated into the current tangent plane (keeping its
    length), then stretched by ``vt dt``. :math:`F_t = -k_t\\xi - c_t v_t`; where
    :math:`|F_t| > \\mu|F_n|` it slides: :math:`F_t` is scaled to the limit and the spring
    reset to the length that carries it. Writes the force on the first body to ``ft_out``.
    """
    xn = xi[0] * n[0] + xi[1] * n[1] + xi[2] * n[2]
    old = xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]
    for k in range(3):
        xi[k] -= xn * n[k]
    new = xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]
    if new > 0.0:
        s = math.sqrt(old / new)
        for k in range(3):
            xi[k] *= s
    for k in range(3):
        xi[k] += vt[k] * dt
    c = ct * math.sqrt(reduced_mass)
    f2 = 0.0
    for k in range(3):
        ft_out[k] = -kt * xi[k] - c * vt[k]
        f2 += ft_out[k] * ft_out[k]
    limit = mu * abs(fn)
    if f2 > limit * limit:
        s = limit / math.sqrt(f2)
        for k in range(3):
            ft_out[k] *= s
            xi[k] = -(ft_out[k] + c * vt[k]) / kt
