#!/usr/bin/env python3
"""The picture of fesed's imports: which module imports which (from the source, with ``ast``).

    .venv/bin/python scripts/import_graph.py            # a Markdown list, one module per line
    .venv/bin/python scripts/import_graph.py --dot      # Graphviz dot (e.g. | dot -Tpng > imports.png)

Imports inside functions count too (a lazy import is still a dependency).
"""

import argparse
import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1] / "fesed"


def module_name(path):
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports():
    """{module: set of fesed modules it imports}."""
    graph = {}
    for path in sorted(ROOT.rglob("*.py")):
        name = module_name(path)
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fesed"):
                deps.add(node.module)
                deps.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.startswith("fesed"))
        graph[name] = deps
    known = set(graph)
    return {m: sorted(d for d in deps if d in known and d != m) for m, deps in graph.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dot", action="store_true")
    args = ap.parse_args()
    graph = imports()
    if args.dot:
        print("digraph fesed {\n  rankdir=LR; node [shape=box, fontsize=10];")
        for m, deps in graph.items():
            for d in deps:
                print(f'  "{m}" -> "{d}";')
        print("}")
        return
    for m, deps in graph.items():
        print(f"- `{m}` -> {', '.join(f'`{d}`' for d in deps) or '(none)'}")


if __name__ == "__main__":
    main()
