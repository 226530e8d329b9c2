"""The Python API for ``mpirun`` scripts: :func:`load_case` and :func:`run`.

    import fesed
    case = fesed.load_case("cases/sps_water.toml", **{"numerics.cell_size": 1e-3})
    result = fesed.run(case)                 # on MPI.COMM_WORLD; the same result on every rank
    print(result.terminal_velocity, result.error)

Overrides are the command line's ``--set`` keys, given as keyword arguments: a dotted key
through ``**{...}``, or with ``__`` for each dot (``numerics__cell_size=1e-3``); values are
Python values (numbers, strings, booleans, lists, dicts; ``False`` removes an effect).
"""

import dataclasses
import pathlib


def load_case(path, comm=None, one_way=False, **overrides):
    """The frozen, validated case at ``path`` with ``overrides`` applied; every rank of
    ``comm`` (default: the world) raises the same :class:`fesed.config.CaseError` on bad input."""
    from fesed.config import CaseError
    from fesed.parallel import all_verdicts, world

    comm = comm or world()
    keys = {tuple(key.replace("__", ".").split(".")): value for key, value in overrides.items()}

    def load():
        from fesed.config import load_case as load_file

        for parts in keys:
            if not all(parts):
                raise CaseError("override", ".".join(parts), "", "the key is a dotted path such as numerics.dt",
                                reason="malformed override")
        return load_file(path, keys, one_way=one_way)

    return all_verdicts(load, comm)


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What :func:`run` returns (the same on every rank)."""

    #: the case that ran
    case: object
    #: summary.json as a dict
    summary: dict
    #: the results folder and the files in it (name -> path)
    folder: pathlib.Path
    outputs: dict
    #: timeseries.csv as columns (header -> array)
    series: dict
    #: wall time of the run [s]
    wall_time: float

    @property
    def diagnostics(self):
        return self.summary["diagnostics"]

    @property
    def terminal_velocity(self):
        """The settling velocity on the plateau [m/s] (downward positive), or None."""
        return self.diagnostics.get("terminal_velocity")

    @property
    def reference_velocity(self):
        """The analytic terminal velocity it is measured against [m/s], or None."""
        return self.diagnostics.get("terminal_velocity_reference")

    @property
    def error(self):
        """|v - v_ref| / v_ref of the terminal velocity, or None."""
        return self.diagnostics.get("terminal_velocity_error")


def run(case, comm=None, out=None, max_steps=None, restart=False, log=print):
    """Run ``case`` on ``comm`` (default: the world); returns a :class:`RunResult`.
    ``out``: results folder (default ``results/<case name>``); ``max_steps``: stop after that
    many steps; ``restart``: resume from the folder's last checkpoint; ``log``: rank 0's lines."""
    from fesed.parallel import world
    from fesed.runs.case import run_case

    comm = comm or world()
    summary = run_case(case, comm, out=out, max_steps=max_steps, log=log, restart=restart)
    folder = pathlib.Path(summary["folder"])
    text, names = None, None
    if comm.Get_rank() == 0:                       # only rank 0 writes the results folder
        text = (folder / "timeseries.csv").read_text()
        names = sorted(f.name for f in folder.iterdir() if f.is_file())
    text, names = comm.bcast((text, names), root=0)
    from fesed.output.results import series_columns

    series = series_columns(text)
    outputs = {name: folder / name for name in names}
    return RunResult(case=case, summary=summary, folder=folder, outputs=outputs, series=series,
                     wall_time=summary["wall_time"])

