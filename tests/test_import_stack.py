"""The sub-packages form a one-way stack: no module imports a package above its own.

Every `import` / `from ... import` of every module under firenav/ counts, those inside functions too (lazy
imports are still dependencies); only imports under `if TYPE_CHECKING:` are left out (they never run).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "firenav"

#: bottom to top; a module may import its own layer and the layers below it
LAYERS: list[tuple[str, ...]] = [
    ("_cache", "_jit", "io", "dataset"),  # helpers with no firenav imports; the Minari demonstration format
    ("world",),
    ("fire",),
    ("sensors", "perceive"),  # perceive: the segmenter network, the `detections` sensor and the mapper
    ("env",),
    ("wildfire",),  # a second environment built on env's core
    ("planners",),
    ("agents",),
    ("bench",),
    ("training",),  # the training core and its learners: certified evaluation needs bench's certification
    ("sweep",),  # training sweeps (local or on Ray) run the trainer and use the harness's errors
    ("demos",),  # recorded human demonstrations: play through the harness's episodes, datasets for training
    ("assist",),  # the navigation assistant runs agents and the harness's episodes
    ("dashboard",),  # the incident commander's dashboard shows the assistant
    ("commands", "cli", "__init__"),  # command-line code and the package's public front door sit on top
]
#: modules that are command-line code wherever they live (they sit on top of everything)
COMMAND_MODULES = {
    "firenav.bench.cli",
    "firenav.assist.cli",
    "firenav.dashboard.cli",
    "firenav.demos.cli",
    "firenav.sweep.cli",
    "firenav.perceive.cli",
}
#: modules that sit in another layer than their package's: perceive's frame generation, training and evaluation
#: drive envs, agents and the harness's certified episodes, so they sit with `demos` (above bench and sweep)
PLACED_MODULES: dict[str, str] = {
    "firenav.perceive.frames": "demos",
    "firenav.perceive.train": "demos",
    "firenav.perceive.evaluate": "demos",
}

#: Edges that still point upwards (importer module -> imported package): none are left, and none may come back.
ALLOWED_UPWARD: set[tuple[str, str]] = set()


def _layer_of_name(name: str) -> int:
    for i, names in enumerate(LAYERS):
        if name in names:
            return i
    raise AssertionError(f"firenav.{name} is in no layer of tests/test_import_stack.py: add it to LAYERS")


def _module_layer(module: str) -> int:
    if module in COMMAND_MODULES:
        return len(LAYERS) - 1
    if module in PLACED_MODULES:
        return _layer_of_name(PLACED_MODULES[module])
    parts = module.split(".")
    return _layer_of_name(parts[1] if len(parts) > 1 else "__init__")


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, module: str, is_pkg: bool) -> list[tuple[str, int]]:
    """(imported firenav module, line) for every import outside `if TYPE_CHECKING:` blocks."""
    out: list[tuple[str, int]] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.extend((a.name, node.lineno) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_pkg else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((target, node.lineno))
            # `from firenav import x` may name a sub-package
            out.extend(
                (f"{target}.{a.name}", node.lineno)
                for a in node.names
                if target == "firenav" and ((ROOT / a.name).is_dir() or (ROOT / f"{a.name}.py").exists())
            )
        elif isinstance(node, ast.Call) and getattr(node.func, "id", None) == "__import__" and node.args:
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                out.append((arg.value, node.lineno))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return [(m, ln) for m, ln in out if m == "firenav" or m.startswith("firenav.")]


@functools.cache
def _parse(path: Path, mtime_ns: int) -> ast.AST:
    """A module's syntax tree, parsed once per test session (keyed by the file's mtime, so an edit is seen)."""
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _tree(path: Path) -> ast.AST:
    return _parse(path, path.stat().st_mtime_ns)


@functools.cache
def _imports_of_key(module: str, path: Path, mtime_ns: int) -> tuple[tuple[str, int], ...]:
    return tuple(_imports(_parse(path, mtime_ns), module, path.name == "__init__.py"))


def _imports_of(module: str, path: Path) -> list[tuple[str, int]]:
    """`_imports` of a module file, computed once per test session."""
    return list(_imports_of_key(module, path, path.stat().st_mtime_ns))


def _modules() -> list[tuple[str, Path]]:
    mods = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__" and len(parts) > 1 and parts != ["firenav", "__init__"]:
            parts = parts[:-1]
        mods.append((".".join(parts) if parts != ["firenav", "__init__"] else "firenav", path))
    return mods


def _edges() -> list[tuple[str, str, str, int]]:
    """(importer, imported package, file:line, imported layer) for every upward import."""
    bad = []
    for module, path in _modules():
        mine = _module_layer(module) if module != "firenav" else len(LAYERS) - 1
        for target, line in _imports_of(module, path):
            if target == "firenav":
                continue
            theirs = _module_layer(target)
            if theirs > mine:
                bad.append((module, target.split(".")[1], f"{path.relative_to(ROOT.parent)}:{line}", theirs))
    return bad


def test_every_module_is_in_a_layer():
    for module, _ in _modules():
        _module_layer(module)


def test_no_module_imports_a_layer_above_its_own():
    edges = _edges()
    new = [f"{where}: {mod} imports firenav.{pkg}" for mod, pkg, where, _ in edges if (mod, pkg) not in ALLOWED_UPWARD]
    order = " < ".join("/".join(x) for x in LAYERS)
    assert not new, f"imports against the layer order {order}:\n" + "\n".join(new)
    stale = ALLOWED_UPWARD - {(mod, pkg) for mod, pkg, _, _ in edges}
    assert not stale, f"allowed upward imports that no longer occur (remove them from ALLOWED_UPWARD): {sorted(stale)}"


def test_the_checker_sees_lazy_imports_and_skips_type_checking_blocks():
    src = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from firenav.bench import harness\n"
        "def f():\n    from firenav.agents.base import make_agent\n    import firenav.env.core\n"
        "from . import kernels\n"
    )
    found = [m for m, _ in _imports(ast.parse(src), "firenav.fire.scenario", False)]
    assert found == ["firenav.agents.base", "firenav.env.core", "firenav.fire"]


@pytest.mark.parametrize("module", ["firenav.world.motion", "firenav.env.kernels", "firenav.sensors.raycast"])
def test_heading_vectors_are_defined_once(module):
    import importlib

    from firenav.world import motion

    m = importlib.import_module(module)
    assert m.__dict__.get("DR", m.__dict__.get("_DR")) is motion.DR


def _module_graph() -> dict[str, set[str]]:
    """importer -> imported firenav modules; `from pkg import sub` counts as an import of the module `pkg.sub`
    (not of `pkg`'s __init__) when `sub` is a module, so a package's own modules can be checked for cycles."""
    modules = dict(_modules())
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        tree = _tree(path)
        imports = _imports_of(module, path)
        for target, _ in imports:
            subs = {t for t, _ in imports if t.startswith(target + ".")}
            if target in modules and target.startswith("firenav.") and modules[target].name == "__init__.py":
                # a package named only to reach its submodules (`from . import kernels`) is not an import of it
                names = _from_names(tree, module, path.name == "__init__.py", target)
                if names and all(f"{target}.{n}" in modules for n in names):
                    graph[module].update(f"{target}.{n}" for n in names)
                    continue
            t = target
            while t not in modules and "." in t:
                t = t.rsplit(".", 1)[0]
            if t != module and t in modules and t not in subs:
                graph[module].add(t)
    return graph


def _from_names(tree: ast.AST, module: str, is_pkg: bool, target: str) -> list[str]:
    """The names of every `from <target> import a, b` in `tree` (outside TYPE_CHECKING blocks)."""
    names: list[str] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom):
            found = [t for t, _ in _imports(ast.Module(body=[node], type_ignores=[]), module, is_pkg)]
            if found and found[0] == target:
                names.extend(a.name for a in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return names


def test_no_import_cycles_between_modules():
    """Inside a sub-package too, modules import one way: no module reaches itself through imports (a registry
    that loads its built-ins lives apart from the base its built-ins import)."""
    import networkx as nx

    g = nx.DiGraph([(a, b) for a, bs in _module_graph().items() for b in bs])
    cycles = [sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1]
    assert not cycles, "import cycles between modules: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_cycle_checker_sees_a_cycle(tmp_path, monkeypatch):
    pkg = tmp_path / "firenav" / "demo_pkg"
    pkg.mkdir(parents=True)
    (tmp_path / "firenav" / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from firenav.demo_pkg import b\n")
    (pkg / "b.py").write_text("def f():\n    from firenav.demo_pkg.a import x\n")
    (pkg / "c.py").write_text("from . import a\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path / "firenav", raising=False)
    graph = _module_graph()
    assert graph["firenav.demo_pkg.a"] == {"firenav.demo_pkg.b"}
    assert graph["firenav.demo_pkg.b"] == {"firenav.demo_pkg.a"}
    assert graph["firenav.demo_pkg.c"] == {"firenav.demo_pkg.a"}


def test_architecture_picture_is_current():
    """docs/ARCHITECTURE.md's package diagram is the one scripts/import_graph.py draws from today's imports."""
    import importlib.util

    path = ROOT.parent / "scripts" / "import_graph.py"
    spec = importlib.util.spec_from_file_location("import_graph", path)
    graph = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(graph)
    shown = graph.current_doc_diagram((ROOT.parent / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8"))
    assert shown is not None, "docs/ARCHITECTURE.md has no import-graph block"
    assert shown == graph.diagram(), "docs/ARCHITECTURE.md is stale: run python scripts/import_graph.py --write"


def test_commands_sit_at_the_top_of_their_package():
    """A package's cli.py imports nothing above its own package (issue 28): a command that calls a higher layer
    lives in firenav/commands/ instead (as `firenav train` does, which certifies episodes with bench)."""
    bad = []
    for module, path in _modules():
        if module not in COMMAND_MODULES:
            continue
        pkg = module.split(".")[1]
        own = {_layer_of_name(pkg)} | {_layer_of_name(v) for k, v in PLACED_MODULES.items() if k.split(".")[1] == pkg}
        for target, line in _imports_of(module, path):
            if target == "firenav" or target.split(".")[1] == pkg:
                continue
            if _module_layer(target) > max(own):
                bad.append(f"{path.relative_to(ROOT.parent)}:{line}: {module} imports {target}")
    assert not bad, "command modules below what they call (move them to firenav/commands/):\n" + "\n".join(bad)
