"""Moving particles between ranks: slab decomposition along x, migration, ghost halos.

The one module of the DEM that talks MPI. Rank r owns the slab
``r Lx/P <= x < (r+1) Lx/P``: beds and blocks are uniform in x and y, so slabs balance them,
and a slab's fluid coupling needs only the mesh cells over it plus a kernel-width halo
(an explicit exchange, see the issue notes). With one rank the same code runs against
itself, so periodicity is always by ghosts and 1 and 2 ranks execute the same arithmetic.

Ghosts are rebuilt with the neighbour list (after migration) and refreshed every step
from the same send lists; periodic images in y and z are made locally after the x halo
arrives, so that edge and corner images exist too.
"""

import numba
import numpy as np

from fesed.dem.state import FIELDS, GHOST_FIELDS


class SlabDecomposition:
    """Slabs along x over ``comm``; ``halo`` [m] is the ghost layer width."""

    def __init__(self, comm, box, periodic, halo):
        self.comm = comm
        self.size = comm.Get_size()
        self.rank = comm.Get_rank()
        self.box = np.asarray(box, float)
        self.periodic = tuple(bool(p) for p in periodic)
        self.halo = float(halo)
        lx = self.box[0]
        self.lo = self.rank * lx / self.size
        self.hi = (self.rank + 1) * lx / self.size
        if self.rank == self.size - 1:
            self.hi = lx
        if self.halo > 0 and (self.hi - self.lo) < self.halo:
            raise ValueError(f"{self.size} ranks make slabs of {self.hi - self.lo:g} m, thinner than the "
                             f"contact halo {self.halo:g} m: use fewer ranks")
        p = self.size
        self.left = (self.rank - 1) % p if (self.periodic[0] or self.rank > 0) else None
        self.right = (self.rank + 1) % p if (self.periodic[0] or self.rank < p - 1) else None
        self.left_shift = lx if self.rank == 0 else 0.0        # added to what we send left
        self.right_shift = -lx if self.rank == p - 1 else 0.0  # added to what we send right
        self._plan = None

    # -- ownership --------------------------------------------------------------------------
    def owner_of(self, x0):
        own = np.floor(np.asarray(x0) * self.size / self.box[0]).astype(np.int64)
        return np.clip(own, 0, self.size - 1)

    def keep_owned(self, positions):
        """Mask of the positions this rank owns (for the initial distribution)."""
        return self.owner_of(positions[:, 0]) == self.rank

    def wrap(self, state):
        """Fold real particles back into [0, L) along periodic axes."""
        x = state.x[: state.n_real]
        for k in range(3):
            if self.periodic[k]:
                x[:, k] = np.mod(x[:, k], self.box[k])
                x[x[:, k] >= self.box[k], k] = 0.0

    def migrate(self, state):
        """Send every real particle to the rank that owns it now (history included)."""
        self.wrap(state)
        n = state.n_real
        owner = self.owner_of(state.x[:n, 0])
        leaving = owner != self.rank
        if self.size == 1:
            state.n_ghost = 0
            return 0
        outgoing = []
        for r in range(self.size):
            idx = np.flatnonzero(owner == r) if r != self.rank else np.empty(0, np.int64)
            outgoing.append(state.rows(idx) if idx.size else None)
        incoming = self.comm.alltoall(outgoing)
        state.remove_real(np.concatenate([leaving, np.zeros(state.capacity - n, bool)]))
        for rows in incoming:
            if rows is not None:
                state.append_real(rows)
        return int(leaving.sum())

    # -- ghosts -----------------------------------------------------------------------------
    def build_ghosts(self, state):
        """Rebuild all ghosts; records the plan that :meth:`update_ghosts` replays.

        Ghosts that are copies of rows of this rank (periodic images, and the x halo when
        the rank is its own neighbour) are recorded as (source row, shift) pairs and
        refreshed by one compiled loop; the others arrive from the neighbour ranks.
        """
        state.n_ghost = 0
        n = state.n_real
        x0 = state.x[:n, 0]
        h = self.halo
        local_src, local_shift = [], []
        remote = []      # (direction, send rows, received count, first row); they precede local copies
        if h > 0:
            sends = {
                "left": (np.flatnonzero(x0 < self.lo + h) if self.left is not None else None, self.left_shift),
                "right": (np.flatnonzero(x0 >= self.hi - h) if self.right is not None else None, self.right_shift),
            }
            for direction in ("left", "right"):
                idx, shift = sends[direction]
                if self.size == 1:
                    if idx is None:
                        continue
                    rows = state.rows(idx, GHOST_FIELDS)
                    rows["x"][:, 0] += shift
                    local_src.append(idx)
                    local_shift.append(np.tile([shift, 0.0, 0.0], (idx.size, 1)))
                    state.append_ghosts(rows)
                    continue
                first_row = state.n_total
                recv = self._exchange(state, direction, idx, GHOST_FIELDS)
                if recv is not None:
                    state.append_ghosts(recv)
                count = state.n_total - first_row
                send = np.empty(0, np.int64) if idx is None else idx
                remote.append((direction, send, shift if idx is not None else 0.0, count, first_row,
                               np.empty((send.size, 9)), np.empty((count, 9))))
            for k in (1, 2):
                if not self.periodic[k]:
                    continue
                m = state.n_total
                xk = state.x[:m, k]
                for src, shift in ((np.flatnonzero(xk < h), self.box[k]),
                                   (np.flatnonzero(xk >= self.box[k] - h), -self.box[k])):
                    rows = state.rows(src, GHOST_FIELDS)
                    rows["x"][:, k] += shift
                    vec = np.zeros((src.size, 3))
                    vec[:, k] = shift
                    local_src.append(src)
                    local_shift.append(vec)
                    state.append_ghosts(rows)
        n_remote = sum(r[3] for r in remote)
        self._plan = {
            "remote": remote,
            "local_first": state.n_real + n_remote,
            "local_src": np.concatenate(local_src) if local_src else np.empty(0, np.int64),
            "local_shift": np.concatenate(local_shift) if local_shift else np.empty((0, 3)),
        }

    def update_ghosts(self, state):
        """Refresh ghost positions and velocities from their owners (every step)."""
        plan = self._plan
        if plan is None or self.halo <= 0:
            return
        for direction, idx, shift, count, first_row, sendbuf, recvbuf in plan["remote"]:
            dest = self.left if direction == "left" else self.right
            source = self.right if direction == "left" else self.left
            pack_moving(state.x, state.v, state.w, idx, shift, sendbuf)
            self._sendrecv(sendbuf, dest, recvbuf, source, 31 if direction == "left" else 32)
            unpack_moving(state.x, state.v, state.w, first_row, recvbuf)
        copy_ghosts(state.x, state.v, state.w, plan["local_first"], plan["local_src"], plan["local_shift"])

    def _exchange(self, state, direction, send_idx, fields):
        """Send rows to the ``direction`` neighbour, receive the mirror from the other side."""
        dest = self.left if direction == "left" else self.right
        source = self.right if direction == "left" else self.left
        if dest is None and source is None:
            return None
        shift = self.left_shift if direction == "left" else self.right_shift
        out = None
        if dest is not None:
            out = state.rows(send_idx, fields)
            out["x"][:, 0] += shift
        if self.size == 1:
            return out
        tag = 11 if direction == "left" else 12
        flat_out = _pack(out, fields) if out is not None else np.empty((0, _width(state, fields)))
        n_out = np.array([flat_out.shape[0]], np.int64)
        n_in = np.zeros(1, np.int64)
        self._sendrecv(n_out, dest, n_in, source, tag)
        count = int(n_in[0]) if source is not None else 0
        flat_in = np.empty((count, flat_out.shape[1]))
        self._sendrecv(flat_out, dest, flat_in, source, tag + 10)
        if source is None:
            return None
        return _unpack(flat_in, fields, state)

    def _sendrecv(self, sendbuf, dest, recvbuf, source, tag):
        from mpi4py import MPI

        self.comm.Sendrecv(sendbuf, dest=MPI.PROC_NULL if dest is None else dest, sendtag=tag,
                           recvbuf=recvbuf, source=MPI.PROC_NULL if source is None else source, recvtag=tag)


def _width(state, fields):
    return sum(int(np.prod(getattr(state, f).shape[1:], dtype=np.int64)) for f in fields)


def _pack(rows, fields):
    n = len(rows[fields[0]])
    cols = [np.asarray(rows[f], float).reshape(n, int(np.prod(np.shape(rows[f])[1:], dtype=np.int64)))
            for f in fields]
    return np.concatenate(cols, axis=1)


def _unpack(flat, fields, state):
    out, c = {}, 0
    for f in fields:
        shape = getattr(state, f).shape[1:]
        w = int(np.prod(shape, dtype=np.int64))
        out[f] = flat[:, c:c + w].reshape((flat.shape[0], *shape)).astype(FIELDS[f][1])
        c += w
    return out


@numba.njit(cache=True)
def copy_ghosts(x, v, w, first, src, shift):
    """Ghost rows ``first + g`` become row ``src[g]`` moved by ``shift[g]`` (in order)."""
    for g in range(src.shape[0]):
        r = first + g
        s = src[g]
        for k in range(3):
            x[r, k] = x[s, k] + shift[g, k]
            v[r, k] = v[s, k]
            w[r, k] = w[s, k]


@numba.njit(cache=True)
def pack_moving(x, v, w, idx, shift_x, buf):
    """Rows ``idx`` of (x + shift along x, v, w) into ``buf`` (n, 9) for sending."""
    for g in range(idx.shape[0]):
        s = idx[g]
        for k in range(3):
            buf[g, k] = x[s, k]
            buf[g, 3 + k] = v[s, k]
            buf[g, 6 + k] = w[s, k]
        buf[g, 0] += shift_x


@numba.njit(cache=True)
def unpack_moving(x, v, w, first, buf):
    for g in range(buf.shape[0]):
        r = first + g
        for k in range(3):
            x[r, k] = buf[g, k]
            v[r, k] = buf[g, 3 + k]
            w[r, k] = buf[g, 6 + k]
