"""Command line: ``python -m fesed run CASE.toml [--set key=value ...] [--one-way] [--max-steps N] [--out DIR]``,
``python -m fesed study NAME [--quick]``, ``python -m fesed list``.

Works the same under ``mpirun -n 2``. A bad case ends every rank with one clear message
(printed once, by rank 0) and exit status 2, before anything is written.
"""

import argparse
import sys

EXIT_BAD_INPUT = 2


def _parser():
    p = argparse.ArgumentParser(prog="fesed", description="coupled fluid-particle sedimentation")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a case file")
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
    c = sub.add_parser("check", help="the stability advisor's verdict on a case (exit 2 if it refuses it)")
    c.add_argument("case", help="path to a case TOML file")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    c.add_argument("--one-way", action="store_true")
    st = sub.add_parser("study", help="accuracy-against-cost, mesh-resolution and seed-figure studies (issue 7)")
    st.add_argument("name", choices=("accuracy-cost", "mesh-resolution", "figures", "all"))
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


def main(argv=None):
    args = _parser().parse_args(argv)
    if args.command == "list":
        return _list()
    if args.command == "study":
        from fesed.parallel import world
        from fesed.study.main import run

        import pathlib

        readme = pathlib.Path("README.md")
        splice = not args.quick and readme.exists() and pathlib.Path(args.docs) == pathlib.Path("docs/study")
        run(args.name, world(), out=args.out, docs=args.docs, quick=args.quick, readme=readme if splice else None)
        return 0

    from fesed.config import CaseError
    from fesed.parallel import load_case_collective, world

    comm = world()
    if getattr(args, "max_steps", None) is not None and args.max_steps < 0:
        if comm.Get_rank() == 0:
            print(f"fesed: --max-steps = {args.max_steps} is not allowed: must be >= 0", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        case = load_case_collective(args.case, args.overrides, comm, one_way=args.one_way)
    except CaseError as err:
        if comm.Get_rank() == 0:
            print(f"fesed: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT

    from fesed.advisor import check

    if args.command == "check":
        try:
            findings = check(case, log=print if comm.Get_rank() == 0 else None)
        except CaseError as err:
            if comm.Get_rank() == 0:
                print(f"fesed: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if comm.Get_rank() == 0:
            warnings = sum(f.level == "warning" for f in findings)
            print(f"fesed check: {case.source}: safe to run, {warnings} warning(s)")
        return 0
    from fesed.run import run_case

    try:
        run_case(case, comm, out=args.out, max_steps=args.max_steps, restart=args.restart)   # the advisor may refuse it first
    except CaseError as err:
        if comm.Get_rank() == 0:
            print(f"fesed: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0
