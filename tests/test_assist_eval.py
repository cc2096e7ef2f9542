"""The assistant's evaluation and latency benchmark run end to end (tiny sizes)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from firenav.assist.evaluate import EvalConfig, evaluate, load_plan
from firenav.assist.person import HumanLimits

ROOT = Path(__file__).resolve().parents[1]


def test_evaluation_is_deterministic_and_complete() -> None:
    cfg = EvalConfig(plans=("office",), coverages=(0.1,), episodes=3, max_steps=150)
    a = evaluate(cfg, progress=False)
    b = evaluate(cfg, progress=False)

    def timeless(recs: list) -> list:
        return [{k: v for k, v in r.items() if k not in ("_lat", "_cpu", "decision_ms_max")} for r in recs]

    assert timeless(a["records"]) == timeless(b["records"])
    s = a["summary"]
    n = s["certified"]["office"]["certified"]
    assert n >= 1
    assert {r["condition"] for r in a["records"]} == set(cfg.conditions)
    assert s["overall"]["oracle"]["success_pct"] == 100.0  # certified: every episode is solvable, the oracle solves it
    for cond in ("assisted-observed", "assisted-full"):
        blk = s["overall"][cond]
        assert blk["episodes"] == n and blk["decision_ms_p99"] > 0 and blk["cues_per_min_mean"] > 0
    assert "goals" in s


def test_human_limits_are_checked() -> None:
    import pytest

    with pytest.raises(ValueError, match="p_miss"):
        HumanLimits(p_miss=1.5)
    with pytest.raises(ValueError, match="unknown condition"):
        EvalConfig(conditions=("nobody",))
    with pytest.raises(ValueError, match="no-such-plan"):
        load_plan("no-such-plan")


def test_latency_benchmark_runs(tmp_path: Path) -> None:
    env = dict(os.environ, NUMBA_CACHE_DIR=os.environ.get("NUMBA_CACHE_DIR", str(Path.home() / ".cache/firenav-tests")))
    out = tmp_path / "lat.json"
    res = subprocess.run(
        [
            sys.executable,
            "benchmarks/assist_latency.py",
            "--plan",
            "office",
            "--episodes",
            "2",
            "--coverage",
            "0.1",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert data["observed"]["decisions"] > 0 and data["observed"]["p99_ms"] >= data["observed"]["p50_ms"] > 0
    assert data["observed"]["cpu_p99_ms"] >= data["observed"]["cpu_p50_ms"] > 0
    assert json.loads(res.stdout)["full"]["decisions"] > 0
