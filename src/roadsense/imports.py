"""The package's own import graph, read from the source (ast, nothing imported): what a stage's code is (the
DAG's code deps, dag.py) and the layering check (tests/test_layers.py). Imports inside functions count."""

from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path

from . import repo_root

SRC = "src"
NOT_RESULTS = {"roadsense.run_record", "roadsense.tracking", "roadsense.headline"}   # record a run; never change what a stage computes


@lru_cache(maxsize=1)
def modules() -> dict[str, Path]:
    """roadsense module name -> its file."""
    root = repo_root() / SRC
    out = {}
    for p in sorted((root / "roadsense").rglob("*.py")):
        parts = p.relative_to(root).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


def imported(name: str) -> set[str]:
    """The roadsense modules `name` imports, at the top or inside a function."""
    known, path = modules(), modules()[name]
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")
                base = ".".join(up[: len(up) - node.level + 1] + ([node.module] if node.module else []))
            out |= {f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names}
    return {m for m in out if m in known and m != name}


@lru_cache(maxsize=None)
def graph() -> dict[str, frozenset[str]]:
    return {m: frozenset(imported(m)) for m in modules()}


def closure(name: str) -> set[str]:
    """`name` and every roadsense module it reaches, not through NOT_RESULTS."""
    g, seen, todo = graph(), set(), [name]
    while todo:
        m = todo.pop()
        if m in seen or m in NOT_RESULTS:
            continue
        seen.add(m)
        todo += g[m]
    return seen


def code_deps(name: str) -> list[str]:
    """What a stage module's results depend on, relative to the repo root: the folder of each domain or rendering
    package it reaches (roads, suspension, control, vision, plots, report), and the files of the top-level
    modules and stage modules it reaches (one stage's edit reruns that stage, not every stage)."""
    out = set()
    for m in closure(name):
        parts = m.split(".")
        if len(parts) >= 3 and parts[1] != "stages":
            out.add(f"{SRC}/roadsense/{parts[1]}")
        else:
            out.add(modules()[m].relative_to(repo_root()).as_posix())
    return sorted(out)
