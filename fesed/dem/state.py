"""Particle state as a structure of arrays, real particles first, then ghosts.

Every per-particle quantity lives in one array with a leading particle axis; rows
``[0, n_real)`` are the particles this rank owns and integrates, rows
``[n_real, n_real + n_ghost)`` are ghosts (periodic images and other ranks' halo copies).
Arrays grow by doubling. The contact history travels with its particle.
"""

import math

import numpy as np

from fesed.dem.forces import HISTORY_SLOTS

MAX_WALLS = 6

#: name -> (trailing shape, dtype, fill) of every per-particle field.
FIELDS = {
    "x": ((3,), np.float64, 0.0),          # position [m]
    "v": ((3,), np.float64, 0.0),          # velocity [m/s]
    "w": ((3,), np.float64, 0.0),          # angular velocity [1/s]
    "vh": ((3,), np.float64, 0.0),         # half-step velocity, kept while forces use a prediction
    "wh": ((3,), np.float64, 0.0),         # half-step angular velocity
    "radius": ((), np.float64, 0.0),       # [m]
    "mass": ((), np.float64, 0.0),         # [kg]
    "inertia": ((), np.float64, 0.0),      # moment of inertia [kg m^2]
    "volume": ((), np.float64, 0.0),       # [m^3]
    "pid": ((), np.int64, -1),             # global id
    "block": ((), np.int32, -1),           # rigid block index, -1 = free
    "fixed": ((), np.bool_, False),        # held still: feels forces, never moves
    "hist_id": ((HISTORY_SLOTS,), np.int64, -1),            # contact partners' ids
    "hist_xi": ((HISTORY_SLOTS, 3), np.float64, 0.0),       # tangential springs [m]
    "wall_xi": ((MAX_WALLS, 3), np.float64, 0.0),           # wall tangential springs [m]
    # the solved fluid at the particle, as the last exchange sampled it (fesed/dem/sampled_fluid.py)
    "fluid_u": ((3,), np.float64, 0.0),    # velocity [m/s]
    "fluid_eps": ((), np.float64, 1.0),    # porosity [-]
    "fluid_force": ((3,), np.float64, 0.0),   # pressure-gradient force [N]
    "fluid_v": ((3,), np.float64, 0.0),    # the particle's velocity at that exchange [m/s]
    "fluid_own": ((3,), np.float64, 0.0),  # its own disturbance velocity, taken out of fluid_u [m/s]
}
#: What a ghost carries (the rest is the owner's business).
GHOST_FIELDS = ("x", "v", "w", "radius", "mass", "pid")
#: What changes between list rebuilds and so is refreshed on ghosts every step.
MOVING_FIELDS = ("x", "v", "w")


class ParticleState:
    """Particles of one rank (see module docstring)."""

    def __init__(self, capacity=16):
        self.capacity = max(16, capacity)
        self.n_real = 0
        self.n_ghost = 0
        for name, (shape, dtype, fill) in FIELDS.items():
            setattr(self, name, np.full((self.capacity, *shape), fill, dtype=dtype))
        # work arrays of the real particles
        self.f = np.zeros((self.capacity, 3))
        self.t = np.zeros((self.capacity, 3))
        self.f_ext = np.zeros((self.capacity, 3))
        self.gamma = np.zeros(self.capacity)
        self.u_fluid = np.zeros((self.capacity, 3))
        self.x_ref = np.zeros((self.capacity, 3))

    @property
    def n_total(self):
        return self.n_real + self.n_ghost

    def reserve(self, n):
        if n <= self.capacity:
            return
        cap = max(n, 2 * self.capacity)
        for name in list(FIELDS) + ["f", "t", "f_ext", "gamma", "u_fluid", "x_ref"]:
            old = getattr(self, name)
            fill = FIELDS[name][2] if name in FIELDS else 0.0
            new = np.full((cap, *old.shape[1:]), fill, dtype=old.dtype)
            new[: self.n_total] = old[: self.n_total]
            setattr(self, name, new)
        self.capacity = cap

    # -- real particles -------------------------------------------------------------------
    def rows(self, index, fields=FIELDS):
        """Copies of the given fields for the rows ``index``."""
        return {name: getattr(self, name)[index].copy() for name in fields}

    def append_real(self, rows):
        """Append real particles (drops the ghosts, which are rebuilt after)."""
        self.n_ghost = 0
        n_new = len(next(iter(rows.values()))) if rows else 0
        if n_new == 0:
            return
        self.reserve(self.n_real + n_new)
        sl = slice(self.n_real, self.n_real + n_new)
        for name, (shape, dtype, fill) in FIELDS.items():
            arr = getattr(self, name)
            arr[sl] = rows[name] if name in rows else fill
        self.n_real += n_new

    def remove_real(self, mask):
        """Remove the real particles where ``mask`` is true (keeps order of the rest)."""
        keep = np.flatnonzero(~mask[: self.n_real])
        self.n_ghost = 0
        for name in FIELDS:
            arr = getattr(self, name)
            arr[: keep.size] = arr[keep]
        self.n_real = keep.size

    def sort_real(self, cell_size):
        """Reorder real particles along a cell grid (memory locality for the pair loop)."""
        n = self.n_real
        if n < 2:
            return
        x = self.x[:n]
        c = np.floor((x - x.min(axis=0)) / cell_size).astype(np.int64)
        nc = c.max(axis=0) + 1
        order = np.argsort((c[:, 0] * nc[1] + c[:, 1]) * nc[2] + c[:, 2], kind="stable")
        self.n_ghost = 0
        for name in FIELDS:
            arr = getattr(self, name)
            arr[:n] = arr[order]

    # -- ghosts -----------------------------------------------------------------------------
    def append_ghosts(self, rows):
        n_new = len(rows["x"])
        self.reserve(self.n_total + n_new)
        sl = slice(self.n_total, self.n_total + n_new)
        for name in GHOST_FIELDS:
            getattr(self, name)[sl] = rows[name]
        self.n_ghost += n_new


def add_spheres(state, positions, diameters, densities, ids, velocities=None, blocks=None, fixed=None):
    """Append spheres (solid: :math:`m = \\rho\\pi d^3/6`, :math:`I = m d^2/10`)."""
    n = len(positions)
    d = np.broadcast_to(np.asarray(diameters, float), (n,))
    rho = np.broadcast_to(np.asarray(densities, float), (n,))
    volume = math.pi / 6.0 * d**3
    mass = rho * volume
    rows = {
        "x": np.asarray(positions, float).reshape(n, 3),
        "v": np.zeros((n, 3)) if velocities is None else np.asarray(velocities, float).reshape(n, 3),
        "radius": 0.5 * d,
        "mass": mass,
        "inertia": 0.1 * mass * d**2,
        "volume": volume,
        "pid": np.asarray(ids, np.int64),
        "block": np.full(n, -1, np.int32) if blocks is None else np.asarray(blocks, np.int32),
        "fixed": np.zeros(n, np.bool_) if fixed is None else np.asarray(fixed, np.bool_),
    }
    state.append_real(rows)
