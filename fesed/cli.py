"""Command line: ``python -m fesed run CASE.toml [--set key=value ...] [--one-way] [--max-steps N] [--out DIR]``,
``python -m fesed check CASE.toml``, ``python -m fesed study NAME [--quick]``, ``python -m fesed list``,
``python -m fesed plot RUN_DIR [--out PNG]``.

Works the same under ``mpirun -n 2``. Every error ends as one ``fesed:`` message, with no
traceback (``--verbose`` shows it, and the JIT compilers' log lines):

- a bad case: printed once by rank 0, exit status 2, before anything is written;
- a run stopped by a :class:`fesed.errors.RunError` (a particle left the box, a solve
  diverged): raised on every rank alike, printed once, exit status 3;
- anything else, on any rank: that rank prints its message and ends every rank with
  ``MPI_Abort`` (exit status 4), so none is left waiting in a collective. Rank 0 speaks
  first; another rank waits a moment, so that a failure of all ranks prints rank 0's message.
"""

import argparse
import logging
import sys
import time

from fesed.errors import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_RUN_FAILED


def _parser():
    p = argparse.ArgumentParser(prog="fesed", description="coupled fluid-particle sedimentation")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--verbose", action="store_true",
                        help="show tracebacks and the JIT compilers' log lines")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a case file", parents=[common])
    r.add_argument("case", help="path to a case TOML file")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key, e.g. --set effects.drag.law=di_felice (repeatable)")
    r.add_argument("--one-way", action="store_true",
                   help="the same scene with the fluid at rest and not solved (drops two_way, pressure_gradient, "
                        "fluid_inertia; buoyancy replaces the pressure-gradient force)")
    r.add_argument("--max-steps", type=int, default=None,
                   help="stop after N steps (DEM steps one-way, fluid steps two-way)")
    r.add_argument("--out", default=None, help="results folder (default results/<case name>)")
    r.add_argument("--restart", action="store_true",
                   help="resume from the last checkpoint in the results folder (same case, same number of ranks)")
    sub.add_parser("list", help="list the registered effects and drag laws")
    pl = sub.add_parser("plot", help="the figure of a run: its time series against the reference it was measured by",
                        parents=[common])
    pl.add_argument("folder", help="a results folder of `fesed run` (timeseries.csv, summary.json)")
    pl.add_argument("--out", default=None, help="the PNG to write (default FOLDER/run.png)")
    c = sub.add_parser("check", help="the stability advisor's verdict on a case (exit 2 if it refuses it)",
                       parents=[common])
    c.add_argument("case", help="path to a case TOML file")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    c.add_argument("--one-way", action="store_true")
    st = sub.add_parser("study", help="accuracy-against-cost, mesh-resolution, seed-figure and bed studies",
                        parents=[common])
    st.add_argument("name", choices=("accuracy-cost", "mesh-resolution", "figures", "beds", "all"))
    st.add_argument("--quick", action="store_true", help="the two-point versions the test suite runs")
    st.add_argument("--out", default="results/study",
                    help="runs and points.jsonl (a sweep resumes from it; default results/study)")
    st.add_argument("--docs", default="docs/study", help="tables and figures (default docs/study)")
    return p


def _list():
    from fesed.effects import effect_names, effect_spec
    from fesed.physics.drag import DRAG_LAWS

    print("effects:")
    for name in effect_names():
        print(f"  {name:16s} {effect_spec(name).summary}")
    print("drag laws:")
    for law in DRAG_LAWS.values():
        print(f"  {law.name:20s} {law.title}; valid {law.validity}")
    return 0


def configure_logging(verbose):
    """Warnings only, unless ``verbose``: the level goes on the handler too, since the C
    compiler's driver (distutils, under the form and kernel JIT) sets the root logger to INFO
    itself and would print its build lines."""
    level = logging.INFO if verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s:%(name)s:%(message)s")
    for handler in logging.root.handlers:
        handler.setLevel(level)


def main(argv=None):
    args = _parser().parse_args(argv)
    verbose = getattr(args, "verbose", False)
    configure_logging(verbose)
    if args.command == "list":
        return _list()
    from fesed.parallel import world

    comm = world()
    try:
        return _command(args, comm)
    except Exception as err:                       # noqa: BLE001 -- every error ends as one message
        return _fail(err, comm, verbose)


def _fail(err, comm, verbose):
    """One ``fesed:`` message for ``err``; ends every rank (module docstring)."""
    from fesed.config import CaseError
    from fesed.errors import RunError

    rank, size = comm.Get_rank(), comm.Get_size()
    if verbose:
        import traceback

        traceback.print_exc()
    if isinstance(err, (CaseError, RunError)):     # raised on every rank alike
        if rank == 0:
            print(f"fesed: {err}", file=sys.stderr, flush=True)
        return EXIT_BAD_INPUT if isinstance(err, CaseError) else EXIT_RUN_FAILED
    if size == 1:
        print(f"fesed: {type(err).__name__}: {err} (--verbose shows where)", file=sys.stderr, flush=True)
        return EXIT_INTERNAL
    time.sleep(min(2.0, 0.5 * rank))
    print(f"fesed: rank {rank} of {size}: {type(err).__name__}: {err}; every rank is stopped "
          f"(--verbose shows where)", file=sys.stderr, flush=True)
    time.sleep(0.5)            # mpirun forwards the line before the abort ends its processes
    comm.Abort(EXIT_INTERNAL)
    return EXIT_INTERNAL


def _plot(args, comm):
    """Rank 0 draws the figure (fesed/output/plots.py); a folder without results is exit 2."""
    from fesed.output.plots import plot_run

    rc = 0
    if comm.Get_rank() == 0:
        try:
            print(f"fesed plot: wrote {plot_run(args.folder, args.out)}")
        except ValueError as err:
            print(f"fesed: {err}", file=sys.stderr, flush=True)
            rc = EXIT_BAD_INPUT
    return comm.bcast(rc, root=0)


def _command(args, comm):
    if args.command == "plot":
        return _plot(args, comm)
    if args.command == "study":
        from fesed.study.main import run

        run(args.name, comm, out=args.out, docs=args.docs, quick=args.quick)
        return 0

    from fesed.parallel import load_case_collective

    if getattr(args, "max_steps", None) is not None and args.max_steps < 0:
        if comm.Get_rank() == 0:
            print(f"fesed: --max-steps = {args.max_steps} is not allowed: must be >= 0", file=sys.stderr)
        return EXIT_BAD_INPUT
    case = load_case_collective(args.case, args.overrides, comm, one_way=args.one_way)

    if args.command == "check":
        from fesed.advisor import check

        findings = check(case, log=print if comm.Get_rank() == 0 else None)
        if comm.Get_rank() == 0:
            warnings = sum(f.level == "warning" for f in findings)
            print(f"fesed check: {case.source}: safe to run, {warnings} warning(s)")
        return 0
    from fesed.runs.case import run_case

    run_case(case, comm, out=args.out, max_steps=args.max_steps, restart=args.restart)   # the advisor may refuse it first
    return 0
