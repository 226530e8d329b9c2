"""Checkpoints of a run, and resuming from the last one (``fesed run CASE --restart``).

A checkpoint is one ``.npz`` per rank (each rank's own particles, fluid dofs, SPH particles)
plus ``checkpoint/latest.json``, written by rank 0 after every rank's file is complete (a
barrier in between). ``latest.json`` is the commit mark: a run killed while writing leaves
the previous checkpoint valid, and files of an unfinished one are ignored. Older files are
removed after the new mark is written.

A restart must use the same case (compared as parsed, output settings aside) and the same
number of ranks (each rank reloads its own arrays, so the continuation executes the same
arithmetic as the uninterrupted run: results agree to round-off, tested to 1e-12), on the same
numerical stack (:data:`STACK`: dolfinx 0.5.2 and 0.9.0 number dofs, ghost and partition
differently, and gmsh 4.8 and 4.13 mesh the same box differently). Components
give their state as a dict of arrays (``checkpoint_state``) and take it back
(``restore_state``); what they compute from it again (neighbour lists, ghosts, matrices) is
rebuilt, at the same step of the uninterrupted run, which rebuilds there too.
"""

import dataclasses
import hashlib
import json
import pathlib
import shutil

import numpy as np

from fesed.config import CaseError

LATEST = "latest.json"
#: The packages whose versions a checkpoint must be resumed with.
STACK = ("dolfinx", "gmsh", "numba", "numpy")


def stack_versions():
    from fesed.output.results import versions

    found = versions()
    return {name: found.get(name, "none") for name in STACK}


def case_fingerprint(case):
    """A hash of what determines the solution: the case without its output settings."""
    data = dataclasses.asdict(case)
    data.pop("output", None)
    return hashlib.sha1(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def interval_steps(case, dt):
    """Steps between checkpoints: ``output.checkpoint_interval`` [s] (default t_end / 10;
    0 = none) over the step ``dt`` [s]; 0 when checkpoints are off."""
    every = case.output.checkpoint_interval
    if every is None:
        every = case.numerics.t_end / 10.0
    if every <= 0:
        return 0
    return max(1, int(round(every / dt)))


class Checkpoints:
    """The ``checkpoint/`` folder of a run on ``comm``."""

    def __init__(self, folder, comm, case, fresh=True):
        """``fresh``: a new run in this folder; the checkpoints of an earlier run there are
        removed first (its output is being overwritten, so they no longer match it)."""
        self.dir = pathlib.Path(folder) / "checkpoint"
        self.comm, self.rank, self.size = comm, comm.Get_rank(), comm.Get_size()
        self.fingerprint = case_fingerprint(case)
        self.stack = stack_versions()
        self.written = 0
        if fresh and self.rank == 0 and self.dir.exists():
            shutil.rmtree(self.dir)
        comm.Barrier()

    def _rank_file(self, step, rank):
        return self.dir / f"step{step:09d}_rank{rank}.npz"

    def save(self, step, time, parts, meta=None):
        """Write ``parts`` (name -> dict of arrays/scalars) of this rank at ``step``, ``time`` [s];
        ``meta``: JSON data of rank 0 (e.g. rows written). Collective."""
        if self.rank == 0:
            self.dir.mkdir(parents=True, exist_ok=True)
        self.comm.Barrier()
        flat = {f"{name}/{key}": np.asarray(value) for name, part in parts.items() for key, value in part.items()}
        path = self._rank_file(step, self.rank)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, **flat)
        tmp.replace(path)
        self.comm.Barrier()
        if self.rank == 0:
            mark = {"step": step, "time": time, "ranks": self.size, "case": self.fingerprint, "stack": self.stack,
                    **(meta or {})}
            tmp = self.dir / (LATEST + ".tmp")
            tmp.write_text(json.dumps(mark, indent=1) + "\n")
            tmp.replace(self.dir / LATEST)
            for old in self.dir.glob("step*_rank*.npz"):
                if not old.name.startswith(f"step{step:09d}_"):
                    old.unlink()
        self.comm.Barrier()
        self.written += 1

    def load(self):
        """(meta, parts) of the last checkpoint, this rank's arrays; CaseError (on every rank)
        when there is none or it belongs to another case or rank count. Collective."""
        meta = self.verify()
        with np.load(self._rank_file(meta["step"], self.rank)) as data:
            parts = {}
            for key in data.files:
                name, field = key.split("/", 1)
                parts.setdefault(name, {})[field] = data[key]
        return meta, parts

    def resume(self, log=print):
        """:meth:`load`, and rank 0 says where the run resumes. Collective."""
        meta, parts = self.load()
        if self.rank == 0:
            log(f"restart: from the checkpoint at step {meta['step']} (t = {meta['time']:.6e} s)")
        return meta, parts

    def verify(self):
        """The last checkpoint's mark, after checking it is this case's on this rank count
        (CaseError on every rank otherwise). Collective."""
        mark_path = self.dir / LATEST
        problem, meta = None, None
        if self.rank == 0:
            if not mark_path.exists():
                problem = f"--restart: no checkpoint in {self.dir} (the run wrote none, or it is another folder)"
            else:
                meta = json.loads(mark_path.read_text())
                if meta["ranks"] != self.size:
                    problem = (f"--restart: the checkpoint in {self.dir} was written on {meta['ranks']} rank(s); "
                               f"restart on the same number (this run has {self.size})")
                elif meta["case"] != self.fingerprint:
                    problem = (f"--restart: the checkpoint in {self.dir} belongs to a different case "
                               "(the case file or --set overrides changed); remove it or use the original case")
                elif meta.get("stack") != self.stack:
                    def said(stack):
                        return ", ".join(f"{k} {v}" for k, v in (stack or {}).items()) or "an older fesed"
                    problem = (f"--restart: the checkpoint in {self.dir} was written with {said(meta.get('stack'))}; "
                               f"this run has {said(self.stack)}: a checkpoint resumes only on the stack that wrote "
                               "it (dof numbering, partition and meshes differ); start the run afresh")
        problem, meta = self.comm.bcast((problem, meta), root=0)
        if problem:
            raise CaseError.from_message(problem)
        return meta
