r"""SPH <-> DEM exchange of SPH-DEM (seed eqs 4 and 8; Robinson et al. 2014, section 3).

- Porosity at fluid particle a, seed eq 4: :math:`\varepsilon_a = 1 - \sum_j V_j W(r_{aj}, h_a)`.
- Fluid at DEM particle j, with the fluid particles' volumes :math:`V_b = m_b/\rho_b`:
  :math:`S_j = \sum_b V_b W(r_{jb}, h_b)` (the correction of eq 8), Shepard averages
  :math:`\tilde u_j = \sum_b V_b u_b W_{jb}/S_j` and :math:`\tilde\varepsilon_j` likewise, and the
  pressure gradient by a first-order weighted least-squares fit of :math:`P_b` over the same
  neighbours (exact for a linear pressure; the plain SPH gradient is not, near walls or in
  a thin kernel sum).
- With ``background_on_particles`` the gradient is the one the fluid feels: the fit less the
  Shepard average of :math:`\rho_b a_{0,b}`, the force per volume of the background pressure's
  volume form on the fluid (fesed/sph/fluid.py, from the last rates). That force is zero on
  equal volumes and sums to zero over the column, but where fluid that crossed a block's face
  holds other volumes than its neighbours it is not, and the fluid's pressure balances it: in
  the mixture's balance the particles would take a share (1 - eps) of that pressure as
  buoyancy, which slowed a block by as much as the force predicts (docs/sph_dem.md).
- Force of the fluid on particle j: drag :math:`\gamma_j(\tilde u_j - v_j)` with the case's law
  and, with the ``pressure_gradient`` effect, :math:`-V_j\nabla P_j`; the fluid particles
  receive the opposite of the drag and SPH-pressure part by eq 8,
  :math:`f_a = (m_a/\rho_a)\sum_j (f^{fluid}_j/S_j) W(r_{aj}, h_a)`, so
  :math:`\sum_a f_a = -\sum_j f_j` to round-off (the same weights, kernel and h in both sums).

The work is split like the fluid's (fesed/sph/slabs.py): each rank evaluates its owned fluid
particles, and samples the DEM particles that were in its slab when the lists were built. No
rank holds every DEM particle: each DEM rank routes its own particles (fesed/coupling/routing.py)
to the fluid ranks whose slab they reach, so a rank holds its *roster* (the particles within
the lists' cut-off of its slab when they were built) and the fluid at a particle comes back to
the particle's owner. Per fluid step: one ``Alltoall`` of counts and three ``Alltoallv``
(particles out; the sampled fluid and the coupling force per kernel sum back to the owner; that
force out again to every roster that holds the particle, for eq 8). The lists are rebuilt with
the fluid's (one trigger for both: the fluid's and the particles' displacements add), and
sorted by particle id, so any number of ranks gives bitwise the same sums as one.
"""

import numba
import numpy as np

from fesed.coupling.routing import Router
from fesed.parallel import all_agree
from fesed.physics.settling import particle_volume
from fesed.sph import kernel
from fesed.sph.fluid import LIST_SKIN
from fesed.sph.neighbours import max_displacement, neighbour_lists, sort_lists, wrap


@numba.njit(cache=True)
def _within(xa, xb, box, per, h):
    """(inside the support 2h, distance): the square root only for pairs inside (the lists hold
    pairs out to the Verlet skin, a third of them beyond 2h; W is 0 there, so skipping them
    leaves every sum as it was)."""
    d0 = wrap(xa[0] - xb[0], box[0], per[0])
    d1 = wrap(xa[1] - xb[1], box[1], per[1])
    d2 = wrap(xa[2] - xb[2], box[2], per[2])
    r2 = d0 * d0 + d1 * d1 + d2 * d2
    if r2 >= 4.0 * h * h:
        return False, 0.0
    return True, np.sqrt(r2)


@numba.njit(cache=True)
def _porosity(lo, start, index, x, h, X, V, vol, box, per, floor, eps, flux, weight):
    """Eq 4 at fluid particles, and the solids' volume flux sum_j V_j v_j W there (the mixture
    continuity of fesed/sph/fluid.py); ``weight[n]`` = W(r_aj, h_a) of each list entry (0 beyond
    the support), which eq 8 (:func:`_reaction`) reuses at the same positions."""
    floored = 0
    for i in range(start.shape[0] - 1):
        a = lo + i
        s = f0 = f1 = f2 = 0.0
        for n in range(start[i], start[i + 1]):
            j = index[n]
            inside, r = _within(x[a], X[j], box, per, h[a])
            weight[n] = 0.0
            if inside:
                weight[n] = kernel.w(r, h[a])
                wt = vol[j] * weight[n]
                s += wt
                f0 += wt * V[j, 0]
                f1 += wt * V[j, 1]
                f2 += wt * V[j, 2]
        flux[a, 0], flux[a, 1], flux[a, 2] = f0, f1, f2
        e = 1.0 - s
        if e < floor:
            e = floor
            floored += 1
        eps[a] = e
    return floored


@numba.njit(cache=True)
def _solve4(A, b):
    """Gaussian elimination with partial pivoting, in place (solution in b); False if singular."""
    n = 4
    for k in range(n):
        piv = k
        for r in range(k + 1, n):
            if abs(A[r, k]) > abs(A[piv, k]):
                piv = r
        if abs(A[piv, k]) < 1e-12 * (abs(A[0, 0]) + 1e-300):
            return False
        if piv != k:
            for c in range(n):
                A[k, c], A[piv, c] = A[piv, c], A[k, c]
            b[k], b[piv] = b[piv], b[k]
        for r in range(k + 1, n):
            f = A[r, k] / A[k, k]
            for c in range(k, n):
                A[r, c] -= f * A[k, c]
            b[r] -= f * b[k]
    for k in range(n - 1, -1, -1):
        t = b[k]
        for c in range(k + 1, n):
            t -= A[k, c] * b[c]
        b[k] = t / A[k, k]
    return True


@numba.njit(cache=True)
def _sample(jlo, start, index, X, x, m, rho, h, u, eps, p, q, box, per, S, U, E, G):
    """Shepard averages of u and eps at DEM particles, their kernel sum S and the pressure
    gradient G (the least-squares fit of P, less the Shepard average of ``q`` [Pa/m], the
    background pressure's force per volume on the fluid, where :class:`DEMExchange` passes it)."""
    A = np.empty((4, 4))
    with_q = q.shape[0] > 0
    rhs = np.empty(4)
    for i in range(start.shape[0] - 1):
        j = jlo + i
        # the weighted sums and the symmetric normal matrix of the linear fit, in scalars
        s = su0 = su1 = su2 = se = 0.0
        a01 = a02 = a03 = a11 = a12 = a13 = a22 = a23 = a33 = 0.0
        q0 = q1 = q2 = q3 = 0.0
        g0 = g1 = g2 = 0.0
        for n in range(start[i], start[i + 1]):
            b = index[n]
            d0 = wrap(x[b, 0] - X[j, 0], box[0], per[0])
            d1 = wrap(x[b, 1] - X[j, 1], box[1], per[1])
            d2 = wrap(x[b, 2] - X[j, 2], box[2], per[2])
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            if r2 >= 4.0 * h[b] * h[b]:             # W = 0: outside b's support (the lists' skin)
                continue
            wt = m[b] / rho[b] * kernel.w(np.sqrt(r2), h[b])
            if wt == 0.0:
                continue
            s += wt
            su0 += wt * u[b, 0]
            su1 += wt * u[b, 1]
            su2 += wt * u[b, 2]
            se += wt * eps[b]
            if with_q:
                g0 += wt * q[b, 0]
                g1 += wt * q[b, 1]
                g2 += wt * q[b, 2]
            w1, w2, w3 = wt * d0, wt * d1, wt * d2
            pb = p[b]
            q0 += wt * pb
            q1 += w1 * pb
            q2 += w2 * pb
            q3 += w3 * pb
            a01 += wt * d0
            a02 += wt * d1
            a03 += wt * d2
            a11 += w1 * d0
            a12 += w1 * d1
            a13 += w1 * d2
            a22 += w2 * d1
            a23 += w2 * d2
            a33 += w3 * d2
        S[j] = s
        if s > 0.0:
            U[j, 0], U[j, 1], U[j, 2] = su0 / s, su1 / s, su2 / s
            E[j] = se / s
            # scale the fit to unit lengths so the normal matrix is well conditioned
            scale = np.sqrt(max(a11 + a22 + a33, 1e-300) / s)
            A[0, 0] = s
            A[0, 1] = A[1, 0] = a01 / scale
            A[0, 2] = A[2, 0] = a02 / scale
            A[0, 3] = A[3, 0] = a03 / scale
            A[1, 1] = a11 / scale / scale
            A[1, 2] = A[2, 1] = a12 / scale / scale
            A[1, 3] = A[3, 1] = a13 / scale / scale
            A[2, 2] = a22 / scale / scale
            A[2, 3] = A[3, 2] = a23 / scale / scale
            A[3, 3] = a33 / scale / scale
            rhs[0], rhs[1], rhs[2], rhs[3] = q0, q1 / scale, q2 / scale, q3 / scale
            if _solve4(A, rhs):
                G[j, 0], G[j, 1], G[j, 2] = rhs[1] / scale, rhs[2] / scale, rhs[3] / scale
            else:
                G[j, :] = 0.0
            if with_q:
                G[j, 0] -= g0 / s
                G[j, 1] -= g1 / s
                G[j, 2] -= g2 / s
        else:
            U[j, :] = 0.0
            E[j] = 1.0
            G[j, :] = 0.0


@numba.njit(cache=True)
def _reaction(lo, start, index, weight, m, rho, f_over_s, g_over_s, extra, rate):
    """Eq 8 at fluid particles with the kernel weights :func:`_porosity` stored for the same
    lists and positions (the particles and the fluid do not move in between)."""
    for i in range(start.shape[0] - 1):
        a = lo + i
        f0 = f1 = f2 = 0.0
        rr = 0.0
        for n in range(start[i], start[i + 1]):
            wt = weight[n]
            if wt == 0.0:
                continue
            j = index[n]
            f0 += f_over_s[j, 0] * wt
            f1 += f_over_s[j, 1] * wt
            f2 += f_over_s[j, 2] * wt
            rr += g_over_s[j] * wt
        va = m[a] / rho[a]
        extra[a, 0], extra[a, 1], extra[a, 2] = va * f0, va * f1, va * f2
        rate[a] = rr / rho[a]


class DEMExchange:
    """The exchange between one :class:`~fesed.sph.fluid.SPHFluid` and the DEM spheres of every rank.

    ``drag``: the case's drag effect (``coefficient(slip, eps, d)`` -> gamma [kg/s]);
    ``pressure_force``: whether the particles feel -V grad P; ``mean_gradient``: the
    analytically carried part of grad p [Pa/m] (the hydrostatic pressure of
    fesed/runs/sph_dem.py), added to the particles' pressure force only (the fluid carries it
    in its body force). Arrays of the roster (this rank's particles, sorted by id): ``pid``,
    ``X``, ``V``, ``diam``, ``vol``; of the particles sampled here (``pid[mine]``): ``S``,
    ``U``, ``E``, ``G``, ``gamma``, ``on_particles`` [N].
    """

    #: per particle out to the fluid ranks: id, position, velocity, diameter
    _OUT = 8

    def __init__(self, fluid, drag, pressure_force, mean_gradient=(0.0, 0.0, 0.0), porosity_floor=0.05,
                 background_on_particles=False):
        if background_on_particles and fluid.transport:
            raise ValueError("background_on_particles: under the transport scheme P_0 moves the fluid "
                             "particles and exerts no force on the fluid")
        self.fluid = fluid
        self.background = bool(background_on_particles) and pressure_force
        self.drag = drag
        self.pressure_force = pressure_force
        self.mean_gradient = np.asarray(mean_gradient, float)
        self.floor = porosity_floor
        self.pid = np.zeros(0, np.int64)
        self.X = self.V = self._X_ref = np.zeros((0, 3))
        self.diam = self.vol = np.zeros(0)
        self.mine = np.zeros(0, np.int64)
        self._reset_samples(0)
        self.rate = np.zeros(fluid.n_own)            # drag relaxation rate of owned fluid particles [1/s]
        self.floored = 0
        self.rebuilds = 0
        self.bytes_sent = 0                          # to other ranks, over the run
        self._layout = None
        self._route = self._step_router = None
        self._weights = np.zeros(0)                  # W of the fluid lists' entries at the last locate
        self._zero_q = np.zeros((0, 3))

    def _reset_samples(self, k):
        self.S, self.E, self.gamma = np.zeros(k), np.ones(k), np.zeros(k)
        self.U, self.G, self.on_particles = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3))
        self._fs, self._gs = np.zeros((len(self.pid), 3)), np.zeros(len(self.pid))

    def _router(self, reach):
        """A router to this rank's slab (every y and z) with ``reach`` [m] along x. Collective."""
        fl = self.fluid
        lo, hi = fl.slabs.bounds[fl.rank]
        box = np.asarray(fl.box, float)
        return Router(fl.comm, (lo, 0.0, 0.0), (hi, box[1], box[2]), (reach, box[1], box[2]), box, fl.per)

    def locate(self, pid, x, v, diameter):
        """This rank's DEM particles (ids, positions (n, 3), velocities, diameters) to the fluid
        ranks they reach; the fluid's lists (fesed/sph/fluid.py ``update_lists``, with the
        particles' displacement since the last rebuild); the lists between the fluid and the
        roster when the fluid's were rebuilt; the porosity of the fluid particles (eq 4).
        :meth:`sample` answers for the same particles in the same order. Collective."""
        fl = self.fluid
        own = np.empty((len(pid), self._OUT))
        own[:, 0], own[:, 1:4], own[:, 4:7], own[:, 7] = pid, x, v, diameter
        moved = np.inf                                       # no roster yet, or one that moved out of reach
        if self._step_router is not None and self._match(self._forward(self._step_router, own)):
            moved = max_displacement(self.X, self._X_ref, fl.box, fl.per) if len(self.pid) else 0.0
        moved = fl._max(moved)                               # the same on every rank
        fl.update_lists(moved)
        if self._layout != fl.layout:
            self._rebuild(own)
        s, i = self._fluid_lists
        if self._weights.shape[0] != i.shape[0]:
            self._weights = np.empty(i.shape[0])
        floored = _porosity(0, s, i, fl.x, fl.h, self.X, self.V, self.vol, fl.box, fl.per, self.floor, fl.eps,
                            fl.solid_flux, self._weights)
        fl.refresh(("eps", "solid_flux"))
        self.floored = fl.comm.allreduce(floored)

    def _forward(self, router, own):
        before = router.bytes_sent
        router.route(own[:, 1:4])
        self._route = router
        self.records = router.forward(own)
        self.bytes_sent += router.bytes_sent - before
        return self.records

    def _match(self, records):
        """Positions and velocities of the roster from this step's records; False (the lists
        must be rebuilt) when one of its particles did not come (it moved out of reach)."""
        ids = records[:, 0].astype(np.int64)
        at = np.searchsorted(self.pid, ids)
        hit = (at < len(self.pid)) & (self.pid[np.minimum(at, max(len(self.pid) - 1, 0))] == ids) \
            if len(self.pid) else np.zeros(len(ids), bool)
        self._slot = np.where(hit, at, -1)
        found = np.zeros(len(self.pid), bool)
        found[at[hit]] = True
        self.X[at[hit]] = records[hit, 1:4]
        self.V[at[hit]] = records[hit, 4:7]
        self._mine_slot = np.full(len(ids), -1, np.int64)
        where = np.full(len(self.pid), -1, np.int64)
        where[self.mine] = np.arange(len(self.mine))
        self._mine_slot[hit] = where[at[hit]]
        return bool(np.all(found))

    def _rebuild(self, own):
        """The roster (the particles within the lists' cut-off of this slab), its lists at the
        fluid's layout positions and the particles' current ones, who samples which particle.
        Collective."""
        fl = self.fluid
        cut = fl._list_cut
        records = self._forward(self._router(cut), own)
        order = np.argsort(records[:, 0], kind="stable")
        self._set_roster(records[order, 0].astype(np.int64), records[order, 1:4], records[order, 4:7],
                         records[order, 7])
        self._match(records)
        self._step_router = self._router(cut * (1.0 + LIST_SKIN))
        self.rebuilds += 1

    def _set_roster(self, pid, X, V, diam):
        fl = self.fluid
        self.pid, self.X, self.V = pid, np.ascontiguousarray(X, float), np.ascontiguousarray(V, float)
        self.diam = np.ascontiguousarray(diam, float)
        sizes, inverse = np.unique(self.diam, return_inverse=True)
        self.vol = np.array([particle_volume(float(d)) for d in sizes])[inverse] if len(sizes) else np.zeros(0)
        self._X_ref = self.X.copy()
        xl = fl.x_layout[: fl.nf]
        cut = fl._list_cut
        self._fluid_lists = sort_lists(neighbour_lists(xl, self.X, fl.box, fl.per, cut, 0, fl.n_own), self.pid)
        self.mine = np.flatnonzero(fl.slabs.owner(self.X[:, 0]) == fl.rank) if len(pid) else np.zeros(0, np.int64)
        self._dem_lists = sort_lists(neighbour_lists(self.X[self.mine], xl, fl.box, fl.per, cut), fl.gid[: fl.nf])
        self._layout = fl.layout
        self._reset_samples(len(self.mine))
        self.rate = np.zeros(fl.n_own)

    #: Arrays an exchange carries to the next step (this rank's roster and samples).
    STATE = ("pid", "X", "V", "diam", "S", "U", "E", "G", "gamma", "on_particles")

    def checkpoint_state(self):
        """The roster, the positions its lists were built at and the last samples."""
        out = {name: np.array(getattr(self, name)) for name in self.STATE}
        out.update(X_ref=self._X_ref, fs=self._fs, gs=self._gs, floored=self.floored, rebuilds=self.rebuilds,
                   built=self._layout is not None, bytes_sent=self.bytes_sent)
        return out

    def restore_state(self, data):
        """Take back :meth:`checkpoint_state` (after the fluid's own restore, same ranks). Collective."""
        if "pid" not in data:
            raise ValueError("this SPH-DEM checkpoint holds the exchange of every particle on every rank "
                             "(written before the exchange was routed); it cannot be resumed: rerun the case")
        self.floored, self.rebuilds = int(data["floored"]), int(data["rebuilds"])
        self.bytes_sent = int(data["bytes_sent"])
        self._layout = self._step_router = None
        if bool(data["built"]):
            X = np.array(data["X"])
            self._set_roster(np.array(data["pid"], np.int64), np.array(data["X_ref"]), np.array(data["V"]),
                             np.array(data["diam"]))
            self.X = X
            self._step_router = self._router(self.fluid._list_cut * (1.0 + LIST_SKIN))
        for name in ("S", "U", "E", "G", "gamma", "on_particles"):
            setattr(self, name, np.array(data[name]))
        self._fs, self._gs = np.array(data["fs"]), np.array(data["gs"])

    def sample(self):
        """Fluid at the particles sampled here (after the fluid's pressures), their drag
        coefficients and coupling forces; returns (u, eps, pressure force or None) for the
        particles of the last :meth:`locate`, in its order. Collective."""
        fl = self.fluid
        s, i = self._dem_lists
        mine = self.mine
        k = len(mine)
        S, U, E, G = np.zeros(k), np.zeros((k, 3)), np.zeros(k), np.zeros((k, 3))
        q = self._zero_q
        if self.background:             # P_0's force per volume m a_0 / V = rho a_0 (the last rates)
            fl.refresh(("shift",))
            q = fl.rho[: fl.nf, None] * fl.shift[: fl.nf]
        _sample(0, s, i, np.ascontiguousarray(self.X[mine]), fl.x, fl.m, fl.rho, fl.h, fl.u, fl.eps, fl.p, q,
                fl.box, fl.per, S, U, E, G)
        lost = fl.comm.allreduce(int(np.sum(S <= 0.0)))
        if lost:
            raise RuntimeError(f"{lost} DEM particle(s) have no SPH fluid particle within their kernel "
                               "(outside the fluid?)")
        self.S, self.U, self.E, self.G = S, U, E, G
        V = self.V[mine]
        slip = np.linalg.norm(V - U, axis=1)
        self.gamma = self.drag.coefficient(slip, E, self.diam[mine])
        self.on_particles = self.gamma[:, None] * (U - V)
        pressure = np.zeros((k, 3))
        if self.pressure_force:
            disturbance = -self.vol[mine, None] * G
            self.on_particles = self.on_particles + disturbance
            pressure = disturbance - self.vol[mine, None] * self.mean_gradient
        # to the owners: u, eps, pressure force, -f/S, gamma/S (eq 8) and a count
        reply = np.zeros((len(self.records), 12))
        sel = self._mine_slot >= 0
        m = self._mine_slot[sel]
        reply[sel, 0:3], reply[sel, 3], reply[sel, 4:7] = U[m], E[m], pressure[m]
        reply[sel, 7:10] = -self.on_particles[m] / S[m, None]
        reply[sel, 10] = self.gamma[m] / S[m]
        reply[sel, 11] = 1.0
        before = self._route.bytes_sent
        back = self._route.backward(reply)
        if not all_agree(np.all(back[:, 11] == 1.0), fl.comm):
            raise RuntimeError("SPH-DEM exchange: a DEM particle was sampled by no fluid rank, or by two")
        # and -f/S, gamma/S out again to every roster that holds the particle
        forces = self._route.forward(back[:, 7:11])
        hit = self._slot >= 0
        self._fs[self._slot[hit]] = forces[hit, 0:3]
        self._gs[self._slot[hit]] = forces[hit, 3]
        self.bytes_sent += self._route.bytes_sent - before
        return back[:, 0:3], back[:, 3], back[:, 4:7] if self.pressure_force else None

    def react(self):
        """Eq 8: the opposite of the particles' coupling forces onto owned fluid particles."""
        fl = self.fluid
        s, i = self._fluid_lists
        _reaction(0, s, i, self._weights, fl.m, fl.rho, self._fs, self._gs, fl.extra, self.rate)

    def balance(self):
        """(sum of the forces on owned fluid + on all particles, scale) [N], collective."""
        fl = self.fluid
        from mpi4py import MPI

        on_fluid = fl.comm.allreduce(np.sum(fl.extra[: fl.n_own], axis=0))
        total = fl.comm.allreduce(np.sum(self.on_particles, axis=0))
        scale = fl.comm.allreduce(np.abs(self.on_particles).sum(axis=0), op=MPI.SUM)
        return on_fluid + total, float(np.max(scale))

    def fluid_particle_force(self):
        """[N] the fluid's whole force on all particles at the last sample: the drag sum
        gamma (u - v) and the pressure force sum -V (grad P + G) (whether or not the particles
        are moved by it), as :meth:`fesed.coupling.exchange.Exchange.fluid_particle_force`.
        Collective."""
        mine = self.mine
        drag = np.sum(self.gamma[:, None] * (self.U - self.V[mine]), axis=0)
        return self.fluid.comm.allreduce(drag - np.sum(self.vol[mine, None] * (self.G + self.mean_gradient), axis=0))

    def gathered(self, name):
        """The sampled array ``name`` (S, U, E, G, gamma, on_particles) of every particle in id
        order, on every rank (tests and diagnostics; O(N) per rank). Collective."""
        fl = self.fluid
        return fl.slabs.gather(self.pid[self.mine], getattr(self, name), fl.comm.allreduce(len(self.mine)))

    def max_rate(self):
        """The largest drag relaxation rate of a fluid particle [1/s]. Collective."""
        fl = self.fluid
        from mpi4py import MPI

        return fl.comm.allreduce(float(self.rate.max()) if len(self.rate) else 0.0, op=MPI.MAX)
