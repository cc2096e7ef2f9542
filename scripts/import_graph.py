"""Draw the package stack from the code's own imports: a Mermaid diagram of firenav's sub-packages, bottom to
top, with an arrow A --> B where package A imports package B (imports inside functions included,
`TYPE_CHECKING` blocks left out, as `tests/test_import_stack.py` reads them). Arrows implied by a longer chain
are left out (the graph's transitive reduction), so the picture stays readable; every import is still one of
the drawn paths.

    python scripts/import_graph.py            # print the diagram
    python scripts/import_graph.py --write    # replace the diagram in docs/ARCHITECTURE.md

`tests/test_import_stack.py::test_architecture_picture_is_current` fails when docs/ARCHITECTURE.md's diagram
differs from what this script draws.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import test_import_stack as stack  # noqa: E402  (the layers and the import walker live with their test)

BEGIN = "<!-- import-graph: begin (scripts/import_graph.py --write) -->"
END = "<!-- import-graph: end -->"
DOC = ROOT / "docs" / "ARCHITECTURE.md"


def package_of(module: str) -> str:
    """The box a module is drawn in: its sub-package; command-line code (cli.py, commands/, every package's
    cli.py) and the package's front door are drawn as `commands`, the top layer."""
    parts = module.split(".")
    if len(parts) == 1 or module in stack.COMMAND_MODULES or parts[1] in ("cli", "__init__", "commands"):
        return "commands"
    placed = getattr(stack, "PLACED_MODULES", {})
    if module in placed:  # a module the stack test places in another layer than its package's
        return f"{parts[1]}@{placed[module]}"
    return parts[1]


def package_edges() -> set[tuple[str, str]]:
    """(importer package, imported package) for every import between two different sub-packages."""
    edges = set()
    for module, path in stack._modules():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        mine = package_of(module)
        for target, _ in stack._imports(tree, module, path.name == "__init__.py"):
            if target == "firenav":
                continue
            theirs = package_of(target)
            if theirs != mine:
                edges.add((mine, theirs))
    return edges


def _node(name: str) -> str:
    return (name.strip("_") or name).replace("@", "_at_")


def diagram() -> str:
    """The Mermaid source: one row of boxes per layer (bottom first), the imports as arrows."""
    layers = [[n for n in names if n not in ("cli", "__init__")] for names in stack.LAYERS]
    for box in sorted({package_of(m) for m in getattr(stack, "PLACED_MODULES", {})}):
        layers[stack._layer_of_name(box.split("@")[1])].append(box)
    lines = ["```mermaid", "flowchart BT"]
    for i, names in enumerate(layers):
        lines.append(f'  subgraph L{i}["layer {i}"]')
        lines.extend(f'    {_node(n)}["{n}"]' for n in names)
        lines.append("  end")
    import networkx as nx

    g = nx.DiGraph(sorted(package_edges()))
    lines.extend(f"  {_node(a)} --> {_node(b)}" for a, b in sorted(nx.transitive_reduction(g).edges()))
    lines.append("```")
    return "\n".join(lines)


def current_doc_diagram(text: str) -> str | None:
    if BEGIN not in text or END not in text:
        return None
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="replace the diagram in docs/ARCHITECTURE.md")
    args = ap.parse_args()
    d = diagram()
    if not args.write:
        print(d)
        return
    text = DOC.read_text(encoding="utf-8")
    if BEGIN not in text:
        raise SystemExit(f"{DOC}: no line {BEGIN!r} to write the diagram after")
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1] if END in rest else rest
    DOC.write_text(f"{head}{BEGIN}\n{d}\n{END}{tail}", encoding="utf-8")


if __name__ == "__main__":
    main()
