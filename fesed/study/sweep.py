"""Study points and the resumable sweep that runs them.

A :class:`StudyPoint` is one run: a case file, the ``--set`` overrides that make its setting,
and the knob the point varies (for tables and plots). :func:`run_sweep` runs the points of a
study in this MPI job, one after another, and appends each finished point's record as one
JSON line to ``<out>/points.jsonl`` (rank 0 writes, flushed per point): a killed sweep loses
only the point in flight, and a restarted one skips every point whose key is already there,
unless its case file has changed since (each record holds a digest of the file; a record
written before digests were kept is taken as it is).

Cost is measured around the run itself: wall time between barriers (every rank has finished),
core-seconds = wall x ranks, and the peak resident memory of each rank over the point
(fesed/study/memory.py), summed over ranks. JIT compilation (Numba, FFCx) is paid once per
process by an untimed warm-up run of each method before the first timed point.
"""

import dataclasses
import hashlib
import json
import pathlib
import time

from fesed.study.memory import PeakMemory

#: Settings every study run shares: no XDMF (the study reads only numbers), progress lines
#: every 60 s of wall time for long points, and the seed's coupling, in which a particle reads
#: the kernel-averaged fluid as solved (the main job takes its own disturbance out instead:
#: numerics.self_disturbance, docs/dem_cfd.md).
COMMON = ("output.xdmf=false", "output.progress_interval=60", "numerics.self_disturbance='none'")


@dataclasses.dataclass(frozen=True)
class StudyPoint:
    """One run of a study: ``cases/<scene>.toml`` with ``overrides``; ``knob = value`` names
    what the point varies (``cell_size``, ``kernel_width``, ``time_step_ratio``, ...)."""

    scene: str
    method: str
    knob: str
    value: float
    overrides: tuple = ()
    one_way: bool = False
    case_dir: str = "cases"

    @property
    def case_path(self):
        return pathlib.Path(self.case_dir) / f"{self.scene}.toml"

    @property
    def case_digest(self):
        """A digest of the case file's bytes: a point reruns when its scene's file changes."""
        return hashlib.sha1(self.case_path.read_bytes()).hexdigest()[:12]

    @property
    def key(self):
        """A stable name for the run: the same case, overrides and coupling give the same key."""
        text = json.dumps([str(self.case_path), sorted(self.overrides), self.method, self.one_way])
        return hashlib.sha1(text.encode()).hexdigest()[:12]

    def all_overrides(self):
        return (f"numerics.method={self.method}",) + COMMON + tuple(self.overrides)


class Journal:
    """``points.jsonl``: one record per finished point, read on rank 0 and shared."""

    def __init__(self, path, comm):
        self.path = pathlib.Path(path)
        self.comm = comm
        records = {}
        if comm.Get_rank() == 0 and self.path.exists():
            for line in self.path.read_text().splitlines():
                line = line.strip()
                if not line:
                    continue
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:      # a line cut by a kill: that point reruns
                    continue
                records[rec["key"]] = rec
        self.records = comm.bcast(records, root=0)

    def __contains__(self, key):
        return key in self.records

    def __getitem__(self, key):
        return self.records[key]

    def append(self, record):
        self.records[record["key"]] = record
        if self.comm.Get_rank() == 0:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            cut = self.path.exists() and self.path.stat().st_size > 0 and not self.path.read_bytes().endswith(b"\n")
            with open(self.path, "a") as f:
                f.write(("\n" if cut else "") + json.dumps(record) + "\n")   # end a line cut by a kill first
                f.flush()


def _silent(*args, **kwargs):
    pass


def scene_error(diagnostics):
    """The run's relative error against its scene's reference: a packed bed's worst level
    against its drag law, a suspension's hindered velocity against its law's mean field, else
    the terminal velocity's."""
    d = diagnostics
    if d.get("packed_bed"):
        return d["packed_bed"]["error_max"]
    if d.get("hindered_settling"):
        return d["hindered_settling"]["error_mean_field"]
    return d.get("terminal_velocity_error")


def run_point(point, comm, out, log=print, max_steps=None):
    """Run one point; returns its record (the same on every rank)."""
    from mpi4py import MPI

    from fesed.parallel import load_case_collective
    from fesed.runs.case import run_case

    case = load_case_collective(point.case_path, point.all_overrides(), comm, one_way=point.one_way)
    comm.Barrier()
    start = time.perf_counter()
    with PeakMemory() as mem:
        summary = run_case(case, comm, out=out, max_steps=max_steps, log=log)
    comm.Barrier()
    wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    ranks = comm.Get_size()
    d = summary["diagnostics"]
    record = {
        "key": point.key, "scene": point.scene, "method": point.method, "knob": point.knob,
        "value": point.value, "overrides": list(point.overrides), "one_way": point.one_way,
        "coupling": "one-way" if point.one_way else "two-way",
        "ranks": ranks, "wall_s": wall, "core_s": wall * ranks,
        "peak_mb_total": comm.allreduce(mem.mb, op=MPI.SUM), "peak_mb_rank": comm.allreduce(mem.mb, op=MPI.MAX),
        "peak_scoped": bool(comm.allreduce(int(mem.scoped), op=MPI.MIN)), "memory_trimmed": True,
        "error": scene_error(d), "terminal_velocity": d.get("terminal_velocity"),
        "reference": d.get("terminal_velocity_reference"), "on_plateau": d.get("on_plateau"),
        "plateau_spread": d.get("plateau_spread"), "reynolds": (d.get("reference") or {}).get("reynolds"),
        "drag_law": case.effect("drag").law if case.has("drag") else None,
        "cell_size": case.numerics.cell_size, "kernel_radius": d.get("kernel_radius"),
        "sph_spacing": d.get("sph_spacing"),
        "smoothing_factor": case.numerics.sph.smoothing_factor if point.method == "sph-dem" else None, "sound_speed": d.get("sound_speed"),
        "sph_particles": d.get("sph_fluid_particles"),
        "dt_fluid": d.get("dt_fluid"), "dt_dem": d.get("dt_dem"), "dem_substeps": d.get("dem_substeps"),
        "fluid_dofs": d.get("fluid_dofs"), "particles": d.get("particles"),
        "fluid_steps": summary["counters"]["fluid_solves"], "dem_steps": summary["counters"]["dem_steps"],
        "run_dir": str(out), "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    return comm.bcast(record, root=0)          # one record, the same on every rank


def run_sweep(name, points, comm, out_dir, log=print, warm_up=True):
    """Run every point of ``points`` not yet in ``<out_dir>/points.jsonl``; returns the records
    of all points, in order. Rank 0 prints one progress line per point."""
    rank = comm.Get_rank()
    say = log if rank == 0 else _silent
    out_dir = pathlib.Path(out_dir)
    journal = Journal(out_dir / "points.jsonl", comm)
    digest = {p.key: p.case_digest for p in points}
    stale = {k for k, d in digest.items() if k in journal and journal[k].get("case_digest", d) != d}
    todo = [p for p in points if p.key not in journal or p.key in stale]
    say(f"[study {name}] {len(points)} point(s): {len(points) - len(todo)} already done "
        f"({out_dir / 'points.jsonl'}), {len(todo)} to run on {comm.Get_size()} rank(s)"
        + (f", {len(stale)} of them again since their case file changed" if stale else ""))
    if warm_up and todo:
        warmed = set()
        for p in todo:
            if (p.method, p.one_way) in warmed:
                continue
            warmed.add((p.method, p.one_way))
            say(f"[study {name}] warm-up (untimed, 2 steps) of {p.method}{' one-way' if p.one_way else ''}: {p.scene}")
            run_point(p, comm, out_dir / "warm-up", log=_silent, max_steps=2)
    started = time.perf_counter()
    for i, p in enumerate(todo):
        say(f"[study {name}] {i + 1}/{len(todo)}: {p.scene} {p.method}"
            f"{' one-way' if p.one_way else ''} {p.knob} = {p.value:g} ...")
        rec = {**run_point(p, comm, out_dir / "runs" / p.key, log=_indent(say)), "case_digest": digest[p.key]}
        journal.append(rec)
        elapsed = time.perf_counter() - started
        eta = elapsed / (i + 1) * (len(todo) - i - 1)
        err = "-" if rec["error"] is None else f"{100 * rec['error']:.3g} %"
        say(f"[study {name}] {i + 1}/{len(todo)} done: error {err}, wall {rec['wall_s']:.1f} s, "
            f"peak {rec['peak_mb_total']:.0f} MB; sweep {elapsed:.0f} s, ETA {eta:.0f} s")
    return [journal[p.key] for p in points]


def _indent(say):
    def inner(*args, **kwargs):
        say("    " + " ".join(str(a) for a in args))
    return inner
