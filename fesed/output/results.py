"""Results folders: ``summary.json``, a CSV time series, and rank-0 progress lines.

Only rank 0 writes. The CSV is flushed row by row, so a killed run leaves a valid file up to
its last completed row. Everything here is plain files a script can read.
"""

import csv
import json
import math
import pathlib
import platform
import re
import sys
import time
import warnings


def versions():
    """Versions of fesed and the numerical stack it ran with, read without importing what the
    run did not load (dolfinx and gmsh take about 1.5 s to import, most of a short run's start)."""
    out = {"python": platform.python_version()}
    for mod in ("fesed", "numpy", "scipy", "numba", "mpi4py", "petsc4py", "dolfinx", "gmsh"):
        found = _version(mod)
        if found is not None:
            out[mod] = found
    return out


#: Distributions whose name is not the module's (Debian's dolfinx is fenics-dolfinx).
_DISTRIBUTION = {"dolfinx": "fenics-dolfinx"}


def _version(mod):
    """``mod.__version__`` where it is loaded; else the installed distribution's version, or for
    gmsh (no distribution on Debian 12; on Debian 13 it names a ".dev1" its module does not) the
    ``GMSH_API_VERSION`` line of its one-file module. None where it is not installed."""
    import importlib.metadata
    import importlib.util

    m = sys.modules.get(mod)
    if m is not None:
        return getattr(m, "__version__", "unknown")
    spec = importlib.util.find_spec(mod)
    if spec is None:
        return None
    if mod == "gmsh":
        line = spec.origin and spec.origin.endswith(".py") and re.search(
            r'^GMSH_API_VERSION = "([^"]+)"', pathlib.Path(spec.origin).read_text(), re.M)
        if line:
            return line.group(1)
    else:
        try:
            return importlib.metadata.version(_DISTRIBUTION.get(mod, mod))
        except importlib.metadata.PackageNotFoundError:
            pass
    try:
        return getattr(__import__(mod), "__version__", "unknown")
    except ImportError:
        return None


class ResultsFolder:
    """A run's output folder; a no-op on ranks other than 0."""

    def __init__(self, directory, rank=0):
        self.path = pathlib.Path(directory)
        self.rank = rank
        if rank == 0:
            self.path.mkdir(parents=True, exist_ok=True)

    def write_json(self, name, data):
        if self.rank != 0:
            return
        tmp = self.path / (name + ".tmp")
        tmp.write_text(json.dumps(_jsonable(data), indent=2, sort_keys=False) + "\n")
        tmp.replace(self.path / name)

    def timeseries(self, name, columns, keep_rows=None):
        return TimeSeries(self.path / name, columns, active=self.rank == 0, keep_rows=keep_rows)


#: The particles at the end of a run (``particles.arrangement = { type = "file" }`` reads it back).
FINAL_PARTICLES = "particles_final.csv"
PARTICLE_COLUMNS = ("id", "x [m]", "y [m]", "z [m]", "vx [m/s]", "vy [m/s]", "vz [m/s]", "diameter [m]")


def write_particles(folder, sim):
    """Every particle's id, position, velocity and diameter into ``FINAL_PARTICLES`` (collective:
    rank 0 writes, and every rank returns once the file is complete)."""
    g = sim.gather(("pid", "x", "v", "radius"))
    if folder.rank == 0:
        tmp = folder.path / (FINAL_PARTICLES + ".tmp")
        import numpy as np

        table = np.column_stack((g["x"], g["v"], 2.0 * np.asarray(g["radius"]))).tolist()
        with open(tmp, "w", newline="") as f:        # what csv.writer writes (CRLF), twice as fast
            f.write(",".join(PARTICLE_COLUMNS) + "\r\n")
            f.writelines(f"{i},{','.join(map(repr, row))}\r\n" for i, row in zip(np.asarray(g["pid"], dtype=np.int64).tolist(), table))
        tmp.replace(folder.path / FINAL_PARTICLES)
    sim.comm.Barrier()


def read_particles(path):
    """(positions (n, 3) [m], velocities (n, 3) [m/s], diameters (n,) [m]) of a particles file:
    a CSV whose header names x, y, z (units in brackets allowed) and, optionally, vx, vy, vz and
    diameter. Raises ValueError naming what is missing. The arrays are the caller's own. A file
    whose bytes were parsed before is not parsed again (validation, the advisor and the set-up
    each read it; the bytes, not the modification time, say whether it is the same file)."""
    import hashlib

    import numpy as np

    with open(path, "rb") as f:
        raw = f.read()
    if not raw.strip():
        raise ValueError("the file is empty")
    key = hashlib.sha1(raw).digest()            # 0.2 s for 10^6 rows; the parse takes 20 times that
    if key not in _TABLES:
        if len(_TABLES) >= 4:
            _TABLES.pop(next(iter(_TABLES)))
        _TABLES[key] = _particle_table(path, raw[: raw.find(b"\n") + 1 or len(raw)].decode())
    names, data = _TABLES[key]
    col = {n: data[:, i] for i, n in enumerate(names)}
    pos = np.stack([col["x"], col["y"], col["z"]], axis=1)
    vel = np.stack([col.get(k, np.zeros(len(pos))) for k in ("vx", "vy", "vz")], axis=1)
    diam = col.get("diameter")
    return pos, vel, None if diam is None else diam.copy()


#: Parsed particles files by the digest of their bytes (the last few).
_TABLES = {}


def _particle_table(path, first_line):
    """(column names, read-only (n, columns) table) of a particles file whose header is
    ``first_line``, parsed by numpy's C reader (10^6 rows in about 3 s, 2.6 times faster than
    Python's csv; its floats round-trip repr's)."""
    import numpy as np

    header = next(csv.reader([first_line]), [])
    names = [c.split("[")[0].strip() for c in header]
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise ValueError(f"its header has no column {', '.join(missing)} (found: {', '.join(names)})")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)     # "input contained no data": checked below
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float, comments=None)
        except ValueError as err:
            why = str(err).split(";")[0]                   # numpy's hint about usecols is not for this file
            raise ValueError(f"a row is not {len(names)} numbers, one per header column ({why})") from None
    if data.size == 0:
        data = np.zeros((0, len(names)))
    if data.shape[1] != len(names):
        raise ValueError(f"its rows have {data.shape[1]} numbers, its header {len(names)} columns")
    data.flags.writeable = False
    return names, data


class TimeSeries:
    """A CSV file with a header of ``columns`` (units in brackets), flushed every row.

    ``keep_rows`` (a restart): keep the first ``keep_rows`` data rows of the existing file,
    drop the rest (rows a killed run wrote after its last checkpoint) and append from there;
    :attr:`kept` holds the kept rows as floats.
    """

    def __init__(self, path, columns, active=True, keep_rows=None):
        self.path = path
        self.columns = list(columns)
        self.active = active
        self.kept = []
        if not active:
            return
        if keep_rows is not None:
            with open(path, newline="") as old:
                rows = list(csv.reader(old))
            if not rows or rows[0] != self.columns or len(rows) - 1 < keep_rows:
                raise RuntimeError(f"{path}: not the time series of the checkpointed run "
                                   f"(header or fewer than {keep_rows} rows)")
            self.kept = [[float(v) for v in row] for row in rows[1: keep_rows + 1]]
        self._file = open(path, "w", newline="")
        self._writer = csv.writer(self._file)
        self._writer.writerow(self.columns)
        for row in self.kept:
            self._writer.writerow([f"{v:.12g}" for v in row])
        self._file.flush()

    def append(self, *row):
        if self.active:
            self._writer.writerow([f"{v:.12g}" if isinstance(v, float) else v for v in row])
            self._file.flush()

    def close(self):
        if self.active and not self._file.closed:
            self._file.close()


def series_columns(text):
    """A time-series CSV's text as columns: header -> float array (one entry per data row)."""
    import io

    import numpy as np

    rows = list(csv.reader(io.StringIO(text)))
    data = np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return {name: data[:, k] for k, name in enumerate(rows[0])}


class Progress:
    """Rank-0 progress lines at most every ``interval`` seconds of wall time."""

    def __init__(self, t_end, interval, rank=0, stream=None):
        self.t_end = t_end
        self.interval = interval
        self.rank = rank
        self.stream = stream or sys.stdout
        self.start = time.perf_counter()
        self.last = self.start

    def update(self, t, step, extra=""):
        now = time.perf_counter()
        if self.rank != 0 or self.interval <= 0 or now - self.last < self.interval:
            return
        self.last = now
        frac = min(t / self.t_end, 1.0) if self.t_end > 0 else 1.0
        wall = now - self.start
        eta = wall * (1.0 - frac) / frac if frac > 0 else math.inf
        print(f"[fesed] t = {t:.4e} s ({100 * frac:5.1f} %), step {step}, wall {wall:.1f} s, "
              f"ETA {eta:.1f} s {extra}".rstrip(), file=self.stream, flush=True)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if hasattr(x, "item") and callable(x.item):
        return x.item()
    return x
