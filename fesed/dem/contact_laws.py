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

_jit = numba.njit(cache=True, error_model="numpy")


@dataclasses.dataclass(frozen=True)
class ContactParameters:
    """Material parameters of the linear contact model (SI)."""

    stiffness: float                 # k_n [N/m]
    restitution: float               # e [-], in (0, 1]
    friction: float                  # Coulomb mu [-]
    tangential_stiffness_ratio: float = 2.0 / 7.0   # k_t / k_n
    tangential_damping_ratio: float = 0.5           # c_t / c_n
    wall_friction: float | None = None              # default: friction
    rolling_friction: float = 0.0                   # mu_r: rolling torque mu_r R* |F_n| [-]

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
        """Packed for kernels: kn, 2*zeta*sqrt(kn) (c_n = that * sqrt(m*)), kt/kn, ct/cn, mu,
        mu_wall, mu_r."""
        mu_wall = self.friction if self.wall_friction is None else self.wall_friction
        return np.array([self.stiffness, 2.0 * self.damping_ratio * math.sqrt(self.stiffness),
                         self.tangential_stiffness_ratio, self.tangential_damping_ratio,
                         self.friction, mu_wall, self.rolling_friction])


def from_effect(params, case):
    """The ``contacts`` effect's implementation: its contact parameters."""
    return ContactParameters(params.stiffness, params.restitution, params.friction,
                             params.tangential_stiffness_ratio, params.tangential_damping_ratio,
                             params.wall_friction, params.rolling_friction)


@_jit
def linear_spring_dashpot(delta, delta_dot, sqrt_reduced_mass, kn, cn_coeff):
    """Normal force magnitude [N] (positive = repulsive): :math:`k_n\\delta + c_n\\dot\\delta`.

    ``cn_coeff`` is :math:`2\\zeta\\sqrt{k_n}`, so :math:`c_n` = cn_coeff * sqrt(m*).
    """
    return kn * delta + cn_coeff * sqrt_reduced_mass * delta_dot


@_jit
def cundall_strack(x0, x1, x2, v0, v1, v2, n0, n1, n2, fn, sqrt_reduced_mass, kt, ct, mu, dt):
    """Tangential spring with Coulomb limit: returns (F_t, new spring), six scalars.

    ``x`` is the tangential spring displacement [m] of the first body relative to the
    second, ``v`` their tangential relative velocity at the contact point, ``n`` the unit
    normal. The spring is projected onto the current tangent plane (as LAMMPS'
    ``gran/hooke/history``), then stretched by ``v dt``.
    :math:`F_t = -k_t\\xi - c_t v_t` with :math:`c_t` = ct * sqrt(m*); where
    :math:`|F_t| > \\mu|F_n|` it slides: :math:`F_t` is scaled to the limit and the spring
    reset to the length that carries it. Returns the force on the first body.
    """
    xn = x0 * n0 + x1 * n1 + x2 * n2
    x0 = x0 + v0 * dt - xn * n0
    x1 = x1 + v1 * dt - xn * n1
    x2 = x2 + v2 * dt - xn * n2
    c = ct * sqrt_reduced_mass
    f0 = -kt * x0 - c * v0
    f1 = -kt * x1 - c * v1
    f2 = -kt * x2 - c * v2
    ff = f0 * f0 + f1 * f1 + f2 * f2
    limit = mu * abs(fn)
    if ff > limit * limit:
        s = limit / math.sqrt(ff)
        f0 *= s
        f1 *= s
        f2 *= s
        x0 = -(f0 + c * v0) / kt
        x1 = -(f1 + c * v1) / kt
        x2 = -(f2 + c * v2) / kt
    return f0, f1, f2, x0, x1, x2


@_jit
def constant_rolling_torque(w0, w1, w2, fn, r_eff, mu_r, i_eff, dt):
    """Rolling resistance on the first body: :math:`M = -\\mu_r R^* |F_n|\\,\\hat\\omega_{rel}`.

    The constant directional torque model (Ai et al. 2011, Powder Technol. 206, 269, model
    A), with :math:`\\omega_{rel} = \\omega_i - \\omega_j` and :math:`R^* = R_iR_j/(R_i+R_j)`.
    The torque is capped at :math:`I^*|\\omega_{rel}|/\\Delta t`, so it can stop the relative
    rolling within a step but never reverse it (no chatter at rest). A rolling sphere on a
    plane then decelerates at :math:`(5/7)\\mu_r g`.
    """
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if wn == 0.0:
        return 0.0, 0.0, 0.0
    m = min(mu_r * r_eff * abs(fn), i_eff * wn / dt)
    return -m * w0 / wn, -m * w1 / wn, -m * w2 / wn
