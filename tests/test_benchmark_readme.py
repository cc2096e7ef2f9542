"""benchmarks/README.md has one table line per script in benchmarks/ (issue 28): what it measures, what it backs,
its command."""

from __future__ import annotations

from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def test_every_benchmark_script_has_its_line() -> None:
    text = (BENCH / "README.md").read_text(encoding="utf-8")
    rows = {line.split("`")[1]: line for line in text.splitlines() if line.startswith("| `")}
    scripts = sorted(
        str(p.relative_to(BENCH)) for p in BENCH.rglob("*") if p.suffix in (".py", ".sh") and p.name != "__init__.py"
    )
    assert scripts, "no scripts found"
    missing = [s for s in scripts if s not in rows]
    assert not missing, f"benchmarks/README.md lacks a line for {missing}"
    for s in scripts:
        cells = [c.strip() for c in rows[s].strip("|").split("|")]
        assert len(cells) >= 3 and all(cells), f"{s}: a line needs what it measures, what it backs and its command"
        assert "`" in cells[-1] or s.startswith("guard/"), f"{s}: no command in its line"
    stale = [s for s in rows if s.endswith((".py", ".sh")) and s not in scripts]
    assert not stale, f"benchmarks/README.md lists scripts that do not exist: {stale}"
