"""Layers one way: domain code (roads, suspension, control, vision) imports no stage glue, report, plots or
tracking code; no import circle among the package's modules, counting imports inside functions, so that no
import is moved into a function to dodge one."""

import networkx as nx

from roadsense import imports
DOMAIN = ("roadsense.roads", "roadsense.suspension", "roadsense.control", "roadsense.vision", "roadsense.response",
          "roadsense.fusion")
ABOVE_DOMAIN = ("roadsense.stages", "roadsense.report", "roadsense.plots", "roadsense.tracking", "roadsense.headline", "roadsense.dag",
                "roadsense.cli", "roadsense.dvc_state", "roadsense.testing")


def graph() -> nx.DiGraph:
    g = nx.DiGraph()
    for name, targets in imports.graph().items():
        g.add_node(name)
        g.add_edges_from((name, t) for t in targets)
    return g


def test_no_import_circle_even_through_imports_inside_functions():
    g = graph()
    g.remove_nodes_from([n for n in list(g) if n == "roadsense"])   # the package root: repo_root only
    cycles = list(nx.simple_cycles(g))
    assert not cycles, cycles[:5]


def test_domain_code_imports_no_stage_report_plot_or_tracking_code():
    g = graph()
    bad = [(a, b) for a, b in g.edges if a.startswith(DOMAIN) and b.startswith(ABOVE_DOMAIN)]
    assert not bad, bad


def test_control_sits_above_suspension_and_roads_and_vision_beside_them():
    g = graph()
    pkg = lambda m: ".".join(m.split(".")[:2])  # noqa: E731
    edges = {(pkg(a), pkg(b)) for a, b in g.edges if pkg(a) != pkg(b) and pkg(a) in DOMAIN and pkg(b) in DOMAIN}
    assert edges <= {("roadsense.control", "roadsense.suspension"), ("roadsense.control", "roadsense.roads"),
                     ("roadsense.suspension", "roadsense.roads"), ("roadsense.control", "roadsense.vision"),
                     ("roadsense.response", "roadsense.suspension"), ("roadsense.response", "roadsense.roads"),
                     ("roadsense.fusion", "roadsense.control"), ("roadsense.fusion", "roadsense.response"),
                     ("roadsense.fusion", "roadsense.suspension"), ("roadsense.fusion", "roadsense.roads")}, edges


def test_each_stage_depends_on_every_module_python_loads_for_it():
    """The code deps are derived from the source; check them against what Python itself loads when it imports a
    stage's module (an import the ast reading missed would show here), the
    recording modules aside (imports.NOT_RESULTS: they record, never compute)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from roadsense import dag, imports
    from roadsense.testing import REPO as root

    recorders = tuple(f"{m.split('.')[-1]}.py" for m in imports.NOT_RESULTS)

    for module in sorted({s.func.split(":")[0] for s in dag.STAGES.values()}):
        code = ("import json, sys, " + module + "; print(json.dumps(sorted(m.__file__ for n, m in sys.modules.items() "
                "if n.startswith('roadsense') and getattr(m, '__file__', None))))")
        loaded = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                           cwd=root).stdout)
        stage = next(s for s in dag.STAGES.values() if s.func.startswith(module + ":"))
        deps = set(stage.code_files())
        missing = [f for f in (str(Path(p).resolve().relative_to(root)) for p in loaded)
                   if f not in deps and not f.endswith((*recorders, "roadsense/__init__.py", "stages/__init__.py"))]
        assert not missing, (module, missing)


def test_models_are_saved_one_way():
    """torch.save names its zip's root folder after the file it writes, and atomic writes use random temp names, so
    a model saved by path differs byte for byte run to run (DVC sees a change): vision.torch_utils.save is the one
    way to save, through a file object."""
    from pathlib import Path

    src = Path(imports.__file__).parent
    direct = [str(p.relative_to(src)) for p in src.rglob("*.py")
              if "torch.save(" in p.read_text() and p.name != "torch_utils.py"]
    assert direct == []
