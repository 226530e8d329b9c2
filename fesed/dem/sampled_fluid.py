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

with :math:`s = 1` when the particles feel the pressure gradient. With fluid inertia the
pressure gradient also accelerates the counter-flow, :math:`\varepsilon\nabla p \ni
-\rho_f\varepsilon\,\partial_t u = \rho_f\varepsilon k\,\partial_t v`, which hands the particle an
added-mass-like :math:`-V\rho_f k\,\partial_t v`, with the BDF derivative of the velocities at the
last solves :math:`(c_0 v^n + c_1 v^{n-1} + c_2 v^{n-2})/\Delta t`, one fluid step late as well;
it is replaced by the one of the step being taken, :math:`(c_0 v + c_1 v^n + c_2 v^{n-1})/\Delta t`:
a drag :math:`-\gamma_m (v - v^n)`, :math:`\gamma_m = s V\rho_f k c_0/\Delta t`, and a force
:math:`F_m = -s V\rho_f k [c_1 (v^n - v^{n-1}) + c_2 (v^{n-1} - v^{n-2})]/\Delta t`. The sum is again
a drag :math:`\gamma'(\bar u - v) + F_p^n` with :math:`\gamma' = \gamma(1+sk)(1+k) + \gamma_m` and
:math:`\gamma'\bar u = \gamma[(1+sk)(u^n + kv^n) - sk(u^n - v^n)] + \gamma_m v^n + F_m`; the exact
drag update integrates it. At :math:`v = v^n` it is the lagged force, so every steady state is the
lagged scheme's (the inertia share vanishes on a steady state); in the one-variable block of
:func:`fesed.advisor.block_coupling_multiplier` a velocity error decays by :math:`e^{-a(1+k)^2}`
per fluid step instead of being multiplied by :math:`\lambda` (that model leaves inertia out).
"""

import numpy as np


class SampledFluid:
    """Per particle id: fluid velocity [m/s], porosity [-] and the pressure-gradient force
    [N], as a coupling last sampled them, and the particles' velocity then; the DEM's drag
    and pressure force read them. ``implicit``: the counter-flow correction above."""

    def __init__(self, n, pressure_force, implicit=False, inertia=None):
        """``inertia``: (rho_f / Delta t [kg/(m^3 s)], {order: (c_0, c_1, c_2)}, order) of a fluid
        with inertia: its density over the fluid step, its BDF coefficients and order (its first
        step is BDF1); None without."""
        self.u = np.zeros((n, 3))
        self.eps = np.ones(n)
        self.force = np.zeros((n, 3)) if pressure_force else None
        self.implicit = bool(implicit)
        self.inertia = inertia if pressure_force else None
        self.v = np.zeros((n, 3))                        # v^n, v^{n-1}, v^{n-2}: at the last solves
        self.v1, self.v2 = np.zeros((n, 3)), np.zeros((n, 3))
        self._started = False
        self.solves = 0                                  # fluid solves behind the current sample

    def update(self, u, eps, force=None, v=None):
        """The fluid at the particles after a solve, and (``implicit``) their velocity ``v`` [m/s]
        at the time the fluid was solved for."""
        self.u[:], self.eps[:] = u, eps
        if self.force is not None:
            self.force[:] = force
        if v is not None:
            if not self._started:                       # the initial sample, before any solve
                self.v1[:], self.v2[:] = v, v
                self._started = True
            else:
                self.v2[:], self.v1[:] = self.v1, self.v
                self.solves += 1
            self.v[:] = v

    def checkpoint_state(self):
        out = {"u": self.u.copy(), "eps": self.eps.copy(), "v": self.v.copy(), "v1": self.v1.copy(),
               "v2": self.v2.copy(), "solves": np.array(self.solves)}
        if self.force is not None:
            out["force"] = self.force.copy()
        return out

    def restore_state(self, data):
        self.update(data["u"], data["eps"], data.get("force"))
        if "v" in data:
            self.v[:], self.v1[:], self.v2[:] = data["v"], data.get("v1", data["v"]), data.get("v2", data["v"])
            self._started, self.solves = True, int(data.get("solves", 2))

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
        pull = g * ((1.0 + s * k) * (u + k * v) - s * k * (u - v))        # gamma' ubar, drag shares
        total = g * (1.0 + s * k) * (1.0 + k)
        if self.inertia is not None:
            rate, bdf, order = self.inertia
            lag = (0.0, 0.0, 0.0) if self.solves == 0 else bdf[1 if self.solves == 1 else order]
            new = bdf[1 if self.solves == 0 else order]             # the step being taken
            scale = (rate * 4.0 / 3.0 * np.pi * state.radius[:n] ** 3)[:, None] * k
            v1, v2 = self.v1[ids], self.v2[ids]
            total = total + scale * new[0]
            pull = pull + scale * (lag[0] * v + lag[1] * v1 + lag[2] * v2 - new[1] * v - new[2] * v1)
        u_fluid[:n] = pull / total
        gamma[:n] = total[:, 0]
