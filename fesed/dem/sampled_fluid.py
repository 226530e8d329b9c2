r"""The fluid a DEM sees between two fluid steps (the DEM's ``fluid`` hook), and the implicit
counter-flow correction of a dense two-way bed.

Between two fluid solves the DEM holds the fluid velocity :math:`u^n` and the pressure force of
the last solve. In a dense bed that lags the counter-flow: a particle that moves by
:math:`\delta v` displaces fluid, which flows back at :math:`\delta u = -k\,\delta v`,
:math:`k = (1-\varepsilon)/\varepsilon` (the volume flux :math:`\varepsilon u + (1-\varepsilon) v`
of a column is fixed), and the pressure gradient that drives it hands the fluid's share of the
drag, :math:`k\gamma(u - v)` (model A), back to the particle one fluid step late. Under
``numerics.counterflow = "implicit"`` both responses are linearised about the state of the last
solve (a partial elimination, Spalding 1980, with the one-dimensional continuity closure):

.. math:: F = \gamma(u - v) + F_p^n + s\,k\gamma[(u - v) - (u^n - v^n)],\qquad
          u = u^n - k(v - v^n),

with :math:`s = 1` when the particles feel the pressure gradient, which is again a drag
:math:`\gamma'(\bar u - v) + F_p^n` with :math:`\gamma' = \gamma(1+sk)(1+k)` and
:math:`\gamma'\bar u = \gamma[(1+sk)(u^n + kv^n) - sk(u^n - v^n)]`; the exact drag update
integrates it. At :math:`v = v^n` it is the lagged force, so every steady state is the
lagged scheme's; in the one-variable block of :func:`fesed.advisor.block_coupling_multiplier` a
velocity error decays by :math:`e^{-a(1+k)^2}` per fluid step instead of being multiplied by
:math:`\lambda`. The share of the pressure force that accelerates the counter-flow stays lagged
(that model leaves it out): a dense block at small steps still overshoots (docs/stability.md).
"""

import numpy as np


class SampledFluid:
    """Per particle id: fluid velocity [m/s], porosity [-] and the pressure-gradient force
    [N], as a coupling last sampled them, and the particles' velocity then; the DEM's drag
    and pressure force read them. ``implicit``: the counter-flow correction above."""

    def __init__(self, n, pressure_force, implicit=False):
        self.u = np.zeros((n, 3))
        self.eps = np.ones(n)
        self.force = np.zeros((n, 3)) if pressure_force else None
        self.implicit = bool(implicit)
        self.v = np.zeros((n, 3))

    def update(self, u, eps, force=None, v=None):
        """The fluid at the particles after a solve, and (``implicit``) their velocity ``v`` [m/s]
        at the time the fluid was solved for."""
        self.u[:], self.eps[:] = u, eps
        if self.force is not None:
            self.force[:] = force
        if v is not None:
            self.v[:] = v

    def checkpoint_state(self):
        out = {"u": self.u.copy(), "eps": self.eps.copy(), "v": self.v.copy()}
        if self.force is not None:
            out["force"] = self.force.copy()
        return out

    def restore_state(self, data):
        self.update(data["u"], data["eps"], data.get("force"), data.get("v"))

    def sample(self, state):
        ids = state.pid[: state.n_real]
        return self.u[ids], self.eps[ids], None if self.force is None else self.force[ids]

    def correct_drag(self, state, gamma, u_fluid):
        r"""Under ``implicit``: replace the drag coefficients ``gamma`` [kg/s] and fluid
        velocities ``u_fluid`` [m/s] of the real particles (in place) by the counter-flow
        corrected :math:`\gamma'` and :math:`\bar u` of the module docstring."""
        if not self.implicit:
            return
        n = state.n_real
        ids = state.pid[:n]
        eps = np.clip(self.eps[ids], 1e-12, 1.0)
        k = ((1.0 - eps) / eps)[:, None]
        s = 1.0 if self.force is not None else 0.0
        g = gamma[:n, None]
        u, v = u_fluid[:n], self.v[ids]
        pull = g * ((1.0 + s * k) * (u + k * v) - s * k * (u - v))        # gamma' ubar
        total = g * (1.0 + s * k) * (1.0 + k)
        u_fluid[:n] = pull / total
        gamma[:n] = total[:, 0]
