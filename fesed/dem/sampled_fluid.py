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
    """The DEM's view of a solved fluid: per particle the fluid velocity [m/s], porosity [-] and
    pressure-gradient force [N] as a coupling last sampled them, and the particle's velocity
    then. They live in the particle state's ``fluid_*`` fields (fesed/dem/state.py), so they
    travel with a particle between ranks and into checkpoints, and a rank holds only its own.
    ``implicit``: the counter-flow correction above."""

    def __init__(self, pressure_force, implicit=False):
        self.pressure = bool(pressure_force)
        self.implicit = bool(implicit)

    def update(self, state, u, eps, force=None, v=None):
        """The fluid at this rank's real particles (rows 0..n_real of ``state``) after a solve,
        and (``implicit``) their velocity ``v`` [m/s] at the time the fluid was solved for."""
        n = state.n_real
        state.fluid_u[:n], state.fluid_eps[:n] = u, eps
        if self.pressure and force is not None:
            state.fluid_force[:n] = force
        if v is not None:
            state.fluid_v[:n] = v

    def assign(self, state, u, eps, force=None):
        """:meth:`update` from arrays indexed by global particle id (a coupling that holds every
        particle)."""
        ids = state.pid[: state.n_real]
        self.update(state, np.asarray(u)[ids], np.asarray(eps)[ids],
                    None if force is None else np.asarray(force)[ids])

    def restore_state(self, state, data):
        """Take back the by-id arrays of a checkpoint written before the fields moved into the
        particle state (a newer checkpoint carries them in the DEM's part)."""
        if data and "u" in data:
            ids = state.pid[: state.n_real]
            self.update(state, data["u"][ids], data["eps"][ids],
                        data["force"][ids] if "force" in data else None, data["v"][ids] if "v" in data else None)

    def sample(self, state):
        n = state.n_real
        return state.fluid_u[:n], state.fluid_eps[:n], state.fluid_force[:n] if self.pressure else None

    def correct_drag(self, state, gamma, u_fluid):
        r"""Under ``implicit``: replace the drag coefficients ``gamma`` [kg/s] and fluid
        velocities ``u_fluid`` [m/s] of the real particles (in place) by the counter-flow
        corrected :math:`\gamma'` and :math:`\bar u` of the module docstring."""
        if not self.implicit:
            return
        n = state.n_real
        eps = np.clip(state.fluid_eps[:n], 1e-12, 1.0)
        k = ((1.0 - eps) / eps)[:, None]
        s = 1.0 if self.pressure else 0.0
        g = gamma[:n, None]
        u, v = u_fluid[:n], state.fluid_v[:n]
        pull = g * ((1.0 + s * k) * (u + k * v) - s * k * (u - v))        # gamma' ubar
        total = g * (1.0 + s * k) * (1.0 + k)
        u_fluid[:n] = pull / total
        gamma[:n] = total[:, 0]
