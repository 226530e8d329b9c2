r"""SPH <-> DEM exchange of SPH-DEM (seed eqs 4 and 8; Robinson et al. 2014, section 3).

- Porosity at fluid particle a, seed eq 4: :math:`\varepsilon_a = 1 - \sum_j V_j W(r_{aj}, h_a)`.
- Fluid at DEM particle j, with the fluid particles' volumes :math:`V_b = m_b/\rho_b`:
  :math:`S_j = \sum_b V_b W(r_{jb}, h_b)` (the correction of eq 8), Shepard averages
  :math:`\tilde u_j = \sum_b V_b u_b W_{jb}/S_j` and :math:`\tilde\varepsilon_j` likewise, and the
  pressure gradient by a first-order weighted least-squares fit of :math:`P_b` over the same
  neighbours (exact for a linear pressure; the plain SPH gradient is not, near walls or in
  a thin kernel sum).
- Force of the fluid on particle j: drag :math:`\gamma_j(\tilde u_j - v_j)` with the case's law
  and, with the ``pressure_gradient`` effect, :math:`-V_j\nabla P_j`; the fluid particles
  receive the opposite of the drag and SPH-pressure part by eq 8,
  :math:`f_a = (m_a/\rho_a)\sum_j (f^{fluid}_j/S_j) W(r_{aj}, h_a)`, so
  :math:`\sum_a f_a = -\sum_j f_j` to round-off (the same weights, kernel and h in both sums).

The work is split like the fluid's (fesed/sph/slabs.py): each rank evaluates its owned fluid
particles, and the DEM particles in its slab when the lists were built; the DEM state is
gathered on every rank each fluid step, and the fluid at the particles shared by
``Allgatherv``. The lists are rebuilt with the fluid's (one trigger for both: the fluid's and
the particles' displacements add), and sorted by index, so any number of ranks gives bitwise
the same sums as one.
"""

import numba
import numpy as np

from fesed.sph import kernel
from fesed.sph.neighbours import max_displacement, neighbour_lists, sort_lists, wrap


@numba.njit(cache=True, inline="always")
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
def _porosity(lo, start, index, x, h, X, vol, box, per, floor, eps):
    floored = 0
    for i in range(start.shape[0] - 1):
        a = lo + i
        s = 0.0
        for n in range(start[i], start[i + 1]):
            j = index[n]
            inside, r = _within(x[a], X[j], box, per, h[a])
            if inside:
                s += vol[j] * kernel.w(r, h[a])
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
def _sample(jlo, start, index, X, x, m, rho, h, u, eps, p, box, per, S, U, E, G):
    A = np.empty((4, 4))
    rhs = np.empty(4)
    for i in range(start.shape[0] - 1):
        j = jlo + i
        # the weighted sums and the symmetric normal matrix of the linear fit, in scalars
        s = su0 = su1 = su2 = se = 0.0
        a01 = a02 = a03 = a11 = a12 = a13 = a22 = a23 = a33 = 0.0
        q0 = q1 = q2 = q3 = 0.0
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
        else:
            U[j, :] = 0.0
            E[j] = 1.0
            G[j, :] = 0.0


@numba.njit(cache=True)
def _reaction(lo, start, index, x, m, rho, h, X, f_over_s, g_over_s, box, per, extra, rate):
    for i in range(start.shape[0] - 1):
        a = lo + i
        f0 = f1 = f2 = 0.0
        rr = 0.0
        for n in range(start[i], start[i + 1]):
            j = index[n]
            inside, r = _within(x[a], X[j], box, per, h[a])
            if not inside:
                continue
            wt = kernel.w(r, h[a])
            f0 += f_over_s[j, 0] * wt
            f1 += f_over_s[j, 1] * wt
            f2 += f_over_s[j, 2] * wt
            rr += g_over_s[j] * wt
        va = m[a] / rho[a]
        extra[a, 0], extra[a, 1], extra[a, 2] = va * f0, va * f1, va * f2
        rate[a] = rr / rho[a]


class DEMExchange:
    """The exchange between one :class:`~fesed.sph.fluid.SPHFluid` and a set of DEM spheres.

    ``drag``: the case's drag effect (``coefficient(slip, eps, d)`` -> gamma [kg/s]);
    ``volume``, ``diameter``: per DEM particle (pid order); ``pressure_force``: whether the
    particles feel -V grad P; ``mean_gradient``: the analytically carried part of grad p
    [Pa/m] (the hydrostatic pressure of fesed/runs/sph_dem.py), added to the particles' pressure
    force only (the fluid carries it in its body force).
    """

    def __init__(self, fluid, drag, volume, diameter, pressure_force, mean_gradient=(0.0, 0.0, 0.0),
                 porosity_floor=0.05):
        self.fluid = fluid
        self.drag = drag
        self.vol = np.ascontiguousarray(volume, float)
        self.diam = np.ascontiguousarray(diameter, float)
        self.n = len(self.vol)
        self.pressure_force = pressure_force
        self.mean_gradient = np.asarray(mean_gradient, float)
        self.floor = porosity_floor
        self.S = np.zeros(self.n)
        self.U = np.zeros((self.n, 3))
        self.E = np.ones(self.n)
        self.G = np.zeros((self.n, 3))
        self.gamma = np.zeros(self.n)
        self.on_particles = np.zeros((self.n, 3))    # coupling force on each particle [N]
        self.rate = np.zeros(fluid.n_own)            # drag relaxation rate of owned fluid particles [1/s]
        self.V = np.zeros((self.n, 3))
        self.X = np.zeros((self.n, 3))
        self.floored = 0
        self.rebuilds = 0
        self._layout = None

    def locate(self, X):
        """The fluid's lists (fesed/sph/fluid.py ``update_lists``, with the particles' displacement
        since the last rebuild), the lists between the fluid and the DEM particles at X (n, 3)
        when the fluid's were rebuilt, and the porosity of the fluid particles (eq 4). Collective."""
        fl = self.fluid
        self.X = np.ascontiguousarray(X, float)
        moved = 0.0
        if self._layout is not None and self.n:
            moved = max_displacement(self.X, self._X_ref, fl.box, fl.per)   # the same on every rank
        fl.update_lists(moved)
        if self._layout != fl.layout:
            self._build(self.X.copy())
            self.rebuilds += 1
        s, i = self._fluid_lists
        floored = _porosity(0, s, i, fl.x, fl.h, self.X, self.vol, fl.box, fl.per, self.floor, fl.eps)
        fl.refresh(("eps",))
        self.floored = fl.comm.allreduce(floored)

    def _build(self, X_ref):
        """Lists at the fluid's layout positions and the particles' ``X_ref``: owned fluid ->
        particles, and this slab's particles -> fluid (owned and ghost); who samples which
        particle. Collective."""
        fl = self.fluid
        xl = fl.x_layout[: fl.nf]
        cut = fl._list_cut
        self._fluid_lists = sort_lists(neighbour_lists(xl, X_ref, fl.box, fl.per, cut, 0, fl.n_own),
                                       np.arange(self.n))
        mine = np.flatnonzero(fl.slabs.owner(X_ref[:, 0]) == fl.rank) if self.n else np.empty(0, np.int64)
        self._mine = mine
        self._dem_lists = sort_lists(neighbour_lists(X_ref[mine], xl, fl.box, fl.per, cut), fl.gid[: fl.nf])
        parts = fl.comm.allgather(mine) if fl.size > 1 else [mine]
        self._order = np.concatenate(parts)
        self._counts = np.array([len(m) for m in parts])
        self._X_ref = X_ref
        self._layout = fl.layout
        self.rate = np.zeros(fl.n_own)

    #: Arrays an exchange carries to the next step (the same on every rank).
    STATE = ("X", "S", "U", "E", "G", "gamma", "on_particles", "V")

    def checkpoint_state(self):
        """The exchange's arrays and the particle positions its lists were built at."""
        out = {name: np.array(getattr(self, name)) for name in self.STATE}
        out.update(floored=self.floored, rebuilds=self.rebuilds)
        if self._layout is not None:
            out.update(X_ref=self._X_ref)
        return out

    def restore_state(self, data):
        """Take back :meth:`checkpoint_state` (after the fluid's own restore). Collective."""
        for name in self.STATE:
            setattr(self, name, np.array(data[name]))
        self.floored, self.rebuilds = int(data["floored"]), int(data["rebuilds"])
        self._layout = None
        if "X_ref" in data:
            self._build(np.ascontiguousarray(data["X_ref"], float))

    def sample(self, V):
        """Fluid at the particles (after the fluid's pressures), the drag coefficients and the
        coupling forces on the particles; returns (u, eps, pressure force or None) per particle.
        Collective."""
        fl = self.fluid
        s, i = self._dem_lists
        mine = self._mine
        k = len(mine)
        S, U, E, G = np.zeros(k), np.zeros((k, 3)), np.zeros(k), np.zeros((k, 3))
        _sample(0, s, i, np.ascontiguousarray(self.X[mine]), fl.x, fl.m, fl.rho, fl.h, fl.u, fl.eps, fl.p,
                fl.box, fl.per, S, U, E, G)
        self._share(mine, (S, U, E, G), (self.S, self.U, self.E, self.G))
        if self.n and np.any(self.S <= 0.0):
            raise RuntimeError(f"{int(np.sum(self.S <= 0))} DEM particle(s) have no SPH fluid particle "
                               "within their kernel (outside the fluid?)")
        self.V = np.ascontiguousarray(V, float)
        slip = np.linalg.norm(self.V - self.U, axis=1)
        self.gamma = self.drag.coefficient(slip, self.E, self.diam)
        self.on_particles = self.gamma[:, None] * (self.U - self.V)
        pressure = None
        if self.pressure_force:
            disturbance = -self.vol[:, None] * self.G
            self.on_particles += disturbance
            pressure = disturbance - self.vol[:, None] * self.mean_gradient
        return self.U, self.E, pressure

    def _share(self, mine, parts, targets):
        """Every rank's rows ``mine`` of ``parts`` into ``targets`` (all particles), Allgatherv."""
        fl = self.fluid
        if fl.size == 1:
            for p, t in zip(parts, targets):
                t[mine] = p
            return
        from mpi4py import MPI

        flat = np.ascontiguousarray(np.concatenate([p.reshape(len(mine), int(np.prod(p.shape[1:])))
                                                    for p in parts], axis=1))
        width = flat.shape[1]
        counts = self._counts * width
        displs = np.concatenate([[0], np.cumsum(counts)[:-1]])
        out = np.empty((self.n, width))
        fl.comm.Allgatherv(flat, [out, counts, displs, MPI.DOUBLE])
        c = 0
        for t in targets:
            w = int(np.prod(t.shape[1:]))
            t[self._order] = out[:, c:c + w].reshape((self.n, *t.shape[1:]))
            c += w

    def react(self):
        """Eq 8: the opposite of the particles' coupling forces onto owned fluid particles."""
        fl = self.fluid
        s, i = self._fluid_lists
        with np.errstate(divide="ignore", invalid="ignore"):
            f_over_s = np.where(self.S[:, None] > 0, -self.on_particles / self.S[:, None], 0.0)
            g_over_s = np.where(self.S > 0, self.gamma / self.S, 0.0)
        _reaction(0, s, i, fl.x, fl.m, fl.rho, fl.h, self.X, np.ascontiguousarray(f_over_s),
                  np.ascontiguousarray(g_over_s), fl.box, fl.per, fl.extra, self.rate)

    def balance(self):
        """(sum of the forces on owned fluid + on all particles, scale) [N], collective."""
        fl = self.fluid
        on_fluid = fl.comm.allreduce(np.sum(fl.extra[: fl.n_own], axis=0))
        total = np.sum(self.on_particles, axis=0)
        return on_fluid + total, float(np.abs(self.on_particles).sum(axis=0).max())

    def fluid_particle_force(self):
        """[N] the fluid's whole force on all particles at the last sample: the drag sum
        gamma (u - v) and the pressure force sum -V (grad P + G) (whether or not the particles
        are moved by it), as :meth:`fesed.coupling.exchange.Exchange.fluid_particle_force`."""
        drag = np.sum(self.gamma[:, None] * (self.U - self.V), axis=0)
        return drag - np.sum(self.vol[:, None] * (self.G + self.mean_gradient), axis=0)

    def max_rate(self):
        """The largest drag relaxation rate of a fluid particle [1/s]. Collective."""
        fl = self.fluid
        from mpi4py import MPI

        return fl.comm.allreduce(float(self.rate.max()) if len(self.rate) else 0.0, op=MPI.MAX)
