r"""One DEM time step as a short sequence of named calls, on any number of ranks.

    half kick -> drift -> predict velocities -> (rebuild: migrate, ghosts, neighbour list
    | refresh ghosts) -> forces (body, contacts, walls, fluid) -> drag coefficients
    -> rigid blocks -> restore half-step velocities -> half kick

Velocity-dependent forces (contact damping, friction, drag) are evaluated with the
velocity predicted at the end of the step, :math:`v_{n+1/2} + (\Delta t/2) F_n/m`, instead
of the half-step velocity of plain velocity Verlet: that makes the dashpot second-order
accurate, so the restitution coefficient is met to 0.1 % at :math:`\Delta t = t_c/50`
(plain Verlet misses e = 0.5 by 1.5 %).

Only what the scene asked for is built: without contacts there is no neighbour list and no
ghost halo; without drag no drag law is evaluated.
"""

import dataclasses
import math

import numpy as np

from fesed.dem import integrator
from fesed.dem.contact_laws import ContactParameters
from fesed.dem.decomposition import SlabDecomposition
from fesed.dem.forces import load_history, make_contact_forces, near_walls, store_history
from fesed.dem.neighbours import verlet_list
from fesed.dem.state import FIELDS, ParticleState, add_spheres


@dataclasses.dataclass(frozen=True)
class DEMConfig:
    """Geometry and numerics of a DEM run (SI)."""

    box: tuple                       # (Lx, Ly, Lz) [m]
    periodic: tuple                  # (bool, bool, bool)
    dt: float                        # time step [s]
    contact: ContactParameters | None = None
    walls: tuple = ()                # ((axis, position, inward sign), ...) planes with contacts
    skin: float = 0.0                # Verlet skin [m]; default 0.2 d_max when contacts are on


def walls_of_box(box, periodic):
    """The planes bounding every non-periodic axis: (axis, position, inward sign)."""
    out = []
    for k in range(3):
        if not periodic[k]:
            out += [(k, 0.0, 1.0), (k, float(box[k]), -1.0)]
    return tuple(out)


class DEMSimulation:
    """Spheres, their contacts and their external forces on ``comm``."""

    def __init__(self, comm, config, body_forces=(), drag=None, fluid=None):
        self.comm = comm
        self.config = config
        self.body_forces = tuple(body_forces)
        self.drag = drag
        self.fluid = fluid
        self.state = ParticleState()
        self.time = 0.0
        self.counters = {"steps": 0, "rebuilds": 0, "migrated": 0}
        self.contacts = config.contact is not None
        if self.contacts:
            self._contact_forces = make_contact_forces()
            self._params = config.contact.as_array()
        self._walls = np.array(config.walls, float).reshape(-1, 3) if self.contacts else np.zeros((0, 3))
        self._nbr = None
        self._mpi = _mpi()
        self._any_fixed = False
        self._flag = np.zeros(1, np.int32)
        self.nblocks = 0
        self._ready = False
        self._force_rebuild = False

    # -- set-up ---------------------------------------------------------------------------
    def add_particles(self, positions, diameters, densities, velocities=None, blocks=None, ids=None, fixed=None):
        """Add spheres given globally (the same on every rank); each rank keeps its own.
        ``fixed`` (bool per particle): held still where they are (a packed bed, a frozen
        pour); they feel every force, so the fluid's drag on them is the bed's resistance."""
        positions = np.asarray(positions, float).reshape(-1, 3)
        n = positions.shape[0]
        ids = np.arange(n) if ids is None else np.asarray(ids)
        d = np.broadcast_to(np.asarray(diameters, float), (n,))
        if blocks is not None:
            self.nblocks = max(self.nblocks, int(np.max(blocks)) + 1)
        self._dmax = float(d.max()) if n else 0.0
        skin = self.config.skin or 0.2 * self._dmax
        self._skin = skin
        self.decomp = SlabDecomposition(self.comm, self.config.box, self.config.periodic,
                                        (self._dmax + skin) if self.contacts else 0.0)
        mine = self.decomp.keep_owned(np.mod(positions, np.asarray(self.config.box)))

        def pick(a, shape=()):
            return None if a is None else np.broadcast_to(np.asarray(a), (n, *shape))[mine]

        add_spheres(self.state, positions[mine], d[mine], pick(np.asarray(densities, float)), ids[mine],
                    pick(velocities, (3,)), pick(blocks), pick(fixed))
        if fixed is not None and np.any(fixed):
            self.state.v[: self.state.n_real][self.state.fixed[: self.state.n_real]] = 0.0
        self._any_fixed = self.comm.allreduce(bool(np.any(self.state.fixed[: self.state.n_real])),
                                              op=self._mpi.LOR)
        self._ready = False

    def _rebuild(self):
        s = self.state
        if self.contacts and self._nbr is not None:
            start, lst, pair_xi, active = self._nbr
            if store_history(s.pid, s.n_real, start, lst, pair_xi, active, s.hist_id, s.hist_xi) < 0:
                raise RuntimeError("a particle has more simultaneous contacts than history slots")
        self.counters["migrated"] += self.decomp.migrate(s)
        self._check_lost()
        if self.contacts:
            s.sort_real(2.0 * self._dmax + self._skin)
            self.decomp.build_ghosts(s)
            start, lst, npairs = verlet_list(s.x, s.radius, s.n_real, s.n_total, self._skin,
                                             None if self._nbr is None else self._nbr[1])
            pair_xi = np.zeros((max(npairs, 1), 3))
            active = np.zeros(max(npairs, 1), np.uint8)
            load_history(s.pid, s.n_real, start, lst, s.hist_id, s.hist_xi, pair_xi, active)
            self._nbr = (start, lst, pair_xi, active)
            self._near_walls = np.empty(s.n_real, np.uint8)    # near_walls writes every entry
            near_walls(s.x, s.radius, s.n_real, self._walls, self._skin, s.wall_xi, self._near_walls)
        s.x_ref[: s.n_real] = s.x[: s.n_real]
        n = s.n_real
        s.f_ext[:n] = 0.0
        for force in self.body_forces:
            s.f_ext[:n] += force.force(s.mass[:n], s.volume[:n])
        self.counters["rebuilds"] += 1
        self._motion = (s.mass, s.inertia)
        if self._any_fixed:       # what the integrator moves by: fixed particles as infinitely heavy
            self._motion = (np.where(s.fixed, np.inf, s.mass), np.where(s.fixed, np.inf, s.inertia))

    def _check_lost(self):
        """Raise :class:`ParticleLost` on every rank when a particle is outside a side that is
        not periodic (checked at each neighbour rebuild: the time is when it was found)."""
        s = self.state
        x = s.x[: s.n_real]
        outside = np.zeros(len(x), bool)
        for k in range(3):
            if not self.config.periodic[k]:
                outside |= (x[:, k] < 0.0) | (x[:, k] > self.config.box[k])
        first = None
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            first = (int(s.pid[i]), tuple(float(c) for c in x[i]))
        found = self.comm.allgather((int(np.count_nonzero(outside)), first))
        lost = sum(n for n, _ in found)
        if not lost:
            return
        from fesed.errors import ParticleLost

        pid, pos = min(f for _, f in found if f is not None)
        sides = [f"{'xyz'[k]} {'< 0' if pos[k] < 0.0 else f'> {self.config.box[k]:g}'} m" for k in range(3)
                 if not self.config.periodic[k] and not 0.0 <= pos[k] <= self.config.box[k]]
        remedy = ("the walls did not hold it: lower numerics.dt_dem or raise effects.contacts.steps_per_collision"
                  if self.contacts else
                  "this scene has no walls for particles: add the contacts effect, make that side periodic "
                  "(domain.periodic) or end the run sooner (numerics.t_end)")
        raise ParticleLost(f"{lost} particle(s) left the box by t = {self.time:.6g} s: particle {pid} at "
                           f"({pos[0]:.4g}, {pos[1]:.4g}, {pos[2]:.4g}) m, {', '.join(sides)}; {remedy}")

    def _forces(self, reset=True):
        """Forces at the predicted state; ``reset=False`` where the step's advance already set
        f = f_ext, t = 0 (and no rebuild reordered the particles since)."""
        s = self.state
        n = s.n_real
        if reset:
            integrator.reset_forces(s.f, s.t, s.f_ext, n)
        if self.contacts:
            start, lst, pair_xi, active = self._nbr
            self._contact_forces(s.x, s.v, s.w, s.radius, s.mass, s.inertia, n, start, lst, pair_xi, active,
                                 self._walls, self._near_walls, s.wall_xi, self._params, self.config.dt, s.f, s.t)
        eps = None
        if self.fluid is not None:
            u, eps, extra = self.fluid.sample(s)
            s.u_fluid[:n] = u
            if extra is not None:
                s.f[:n] += extra
        if self.drag is not None:
            slip = np.linalg.norm(s.v[:n] - s.u_fluid[:n], axis=1)
            s.gamma[:n] = self.drag.coefficient(slip, 1.0 if eps is None else eps, 2.0 * s.radius[:n])
            if self.fluid is not None and hasattr(self.fluid, "correct_drag"):
                self.fluid.correct_drag(s, s.gamma, s.u_fluid)
        if self.nblocks:
            sums = np.zeros((self.nblocks, 8))
            integrator.block_average(s.f, s.gamma, s.u_fluid, s.mass, s.block, n, self.nblocks, sums)
            sums = self.comm.allreduce(sums)
            integrator.spread_block(s.f, s.gamma, s.u_fluid, s.mass, s.block, n, sums)

    def setup(self):
        self._rebuild()
        self._forces()
        self._ready = True

    # -- stepping -------------------------------------------------------------------------
    def step(self, nsteps=1):
        if not self._ready:
            self.setup()
        s = self.state
        dt = self.config.dt
        limit = (0.5 * self._skin) ** 2 if self.contacts else math.inf
        for k in range(nsteps):
            # the previous step's closing half kick is fused into this step's advance
            mass, inertia = self._motion
            moved = integrator.advance_to_prediction(s.x, s.v, s.w, s.vh, s.wh, s.f, s.t, s.f_ext, mass,
                                                     inertia, s.gamma, s.u_fluid, dt, s.n_real, s.x_ref,
                                                     k > 0)
            rebuild = self._force_rebuild or self._any_rank(moved > limit)
            rebuild = rebuild or (not self.contacts and self._every_so_often())
            if rebuild:
                self._force_rebuild = False
                self._rebuild()
                if self.contacts:
                    self.decomp.update_ghosts(s)
            elif self.contacts:
                self.decomp.update_ghosts(s)
            self._forces(reset=rebuild)
            self.time += dt
            self.counters["steps"] += 1
        if nsteps > 0:
            mass, inertia = self._motion
            integrator.finish_step(s.v, s.w, s.vh, s.wh, s.f, s.t, mass, inertia, s.gamma, s.u_fluid,
                                   dt, s.n_real)

    # -- checkpoints (fesed/output/checkpoint.py) ---------------------------------------------------
    #: Work arrays a step carries over to the next (forces at the end of the step, drag).
    CARRIED = ("f", "t", "f_ext", "gamma", "u_fluid", "x_ref")

    def checkpoint_state(self):
        """This rank's real particles (contact springs in their per-particle slots), the
        forces carried into the next step, time and counters. The next step rebuilds the
        neighbour list, as a restarted run must, so both execute the same arithmetic."""
        s, n = self.state, self.state.n_real
        if self.contacts and self._nbr is not None:
            start, lst, pair_xi, active = self._nbr
            if store_history(s.pid, n, start, lst, pair_xi, active, s.hist_id, s.hist_xi) < 0:
                raise RuntimeError("a particle has more simultaneous contacts than history slots")
        out = {name: getattr(s, name)[:n].copy() for name in list(FIELDS) + list(self.CARRIED)}
        out.update(time=self.time, nblocks=self.nblocks,
                   **{f"counter_{k}": v for k, v in self.counters.items()})
        self._force_rebuild = True
        return out

    def restore_state(self, data):
        """Take back :meth:`checkpoint_state` (same rank count); the next step rebuilds."""
        s = self.state
        n = len(data["pid"])
        s.n_real, s.n_ghost = 0, 0
        s.reserve(n)
        for name in list(FIELDS) + list(self.CARRIED):
            getattr(s, name)[:n] = data[name] if name in data else FIELDS[name][2]
        s.n_real = n
        self._any_fixed = self.comm.allreduce(bool(np.any(s.fixed[:n])), op=self._mpi.LOR)
        self.time = float(data["time"])
        self.nblocks = int(data["nblocks"])
        for k in self.counters:
            self.counters[k] = int(data[f"counter_{k}"])
        self._nbr = None
        self._ready = True
        self._force_rebuild = True

    def _any_rank(self, flag):
        if self.comm.Get_size() == 1:
            return bool(flag)
        self._flag[0] = 1 if flag else 0
        self.comm.Allreduce(self._mpi.IN_PLACE, self._flag, op=self._mpi.LOR)
        return bool(self._flag[0])

    def _every_so_often(self):
        # without contacts nothing needs a list; ownership is refreshed every 100 steps
        return self.counters["steps"] % 100 == 99

    # -- diagnostics (collective) ---------------------------------------------------------
    def kinetic_energy(self):
        s, n = self.state, self.state.n_real
        e = 0.5 * np.sum(s.mass[:n] * np.sum(s.v[:n] ** 2, axis=1))
        e += 0.5 * np.sum(s.inertia[:n] * np.sum(s.w[:n] ** 2, axis=1))
        return self.comm.allreduce(float(e))

    def momentum(self):
        s, n = self.state, self.state.n_real
        return self.comm.allreduce(np.sum(s.mass[:n, None] * s.v[:n], axis=0))

    def count(self):
        return self.comm.allreduce(self.state.n_real)

    def gather(self, fields=("pid", "x", "v", "w", "radius")):
        """Every real particle's fields on every rank, sorted by global id."""
        s, n = self.state, self.state.n_real
        mine = {f: getattr(s, f)[:n].copy() for f in fields + (("pid",) if "pid" not in fields else ())}
        parts = self.comm.allgather(mine)
        out = {f: np.concatenate([p[f] for p in parts]) for f in mine}
        order = np.argsort(out["pid"], kind="stable")
        return {f: a[order] for f, a in out.items()}


def _mpi():
    from mpi4py import MPI

    return MPI
