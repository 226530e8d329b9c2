"""The fluid a DEM sees between two fluid steps (the DEM's ``fluid`` hook)."""

import numpy as np


class SampledFluid:
    """Per particle id: fluid velocity [m/s], porosity [-] and the pressure-gradient force
    [N], as a coupling last sampled them; the DEM's drag and pressure force read them."""

    def __init__(self, n, pressure_force):
        self.u = np.zeros((n, 3))
        self.eps = np.ones(n)
        self.force = np.zeros((n, 3)) if pressure_force else None

    def update(self, u, eps, force=None):
        self.u[:], self.eps[:] = u, eps
        if self.force is not None:
            self.force[:] = force

    def checkpoint_state(self):
        out = {"u": self.u.copy(), "eps": self.eps.copy()}
        if self.force is not None:
            out["force"] = self.force.copy()
        return out

    def restore_state(self, data):
        self.update(data["u"], data["eps"], data.get("force"))

    def sample(self, state):
        ids = state.pid[: state.n_real]
        return self.u[ids], self.eps[ids], None if self.force is None else self.force[ids]
