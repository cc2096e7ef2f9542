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


def test_person_models_noise_and_paired_summary() -> None:
    cfg = EvalConfig(
        plans=("office",),
        coverages=(0.1,),
        episodes=2,
        max_steps=150,
        person="unfamiliar",
        position_noise_m=2.0,
        conditions=("unaided", "assisted-observed"),
    )
    res = evaluate(cfg, progress=False)
    s = res["summary"]
    p = s["paired"]["assisted-observed"]
    assert p["pairs"] == s["overall"]["unaided"]["episodes"] == p["wins"] + p["losses"] + p["ties"]
    assert 0.0 <= p["sign_test_p"] <= 1.0
    g = s["goals"]
    assert g["person"] == "unfamiliar" and g["assisted-observed"]["goal_gain_points"] == 30.0
    assert all("veers" in r and "reanchors" in r for r in res["records"])
    assert "harm_pct" in s["overall"]["unaided"]
    import pytest

    with pytest.raises(ValueError, match="position_noise_m"):
        EvalConfig(position_noise_m=-1.0)


def test_sign_test_reference_values() -> None:
    from firenav.assist.evaluate import sign_test

    assert sign_test(0, 0) == 1.0
    assert abs(sign_test(0, 5) - 0.0625) < 1e-12  # 2 / 2**5
    assert abs(sign_test(8, 2) - 0.109375) < 1e-9  # two-sided binomial, n = 10
