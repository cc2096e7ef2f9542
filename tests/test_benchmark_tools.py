"""The benchmark tools that published figures are re-derived with: benchmarks/paired.py on plain and gzipped
episode records."""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _records() -> list[dict]:
    # A wins 6 episodes alone, B 1, both win 2, neither 1: the exact two-sided sign test on 6 vs 1 is 16/128
    out = []
    wins = [(1, 0)] * 6 + [(0, 1)] + [(1, 1)] * 2 + [(0, 0)]
    for i, (a, b) in enumerate(wins):
        out.append({"agent": "A", "coverage": 0.3, "episode": i, "success": bool(a)})
        out.append({"agent": "B", "coverage": 0.3, "episode": i, "success": bool(b)})
    return out


@pytest.mark.parametrize("compressed", [False, True])
def test_paired_reads_plain_and_gzipped_records(tmp_path, compressed):
    lines = "".join(json.dumps(r) + "\n" for r in _records())
    path = tmp_path / ("episodes.jsonl.gz" if compressed else "episodes.jsonl")
    if compressed:
        with gzip.open(path, "wt", encoding="utf-8") as fh:
            fh.write(lines)
    else:
        path.write_text(lines, encoding="utf-8")
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "paired.py"), str(path), "A", "B"],
        capture_output=True,
        text=True,
        check=True,
    )
    res = json.loads(out.stdout)["overall"]
    assert res["episodes"] == 10 and res["A wins"] == 8 and res["B wins"] == 3
    assert res["only A"] == 6 and res["only B"] == 1
    assert res["sign_test_p"] == round(2 * (1 + 7) / 2**7, 3)
