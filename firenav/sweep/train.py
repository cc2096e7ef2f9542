"""Training sweeps: one DQN run folder per (setting, seed), on this machine's processes or as Ray tasks.

A sweep is the product of its `--set KEY=V1,V2,...` axes (a single value fixes a field for every trial) times
its seeds. Every trial is a normal run folder made by the trainer's public entry points
(`firenav.training.dqn.train`, `resume`), so `firenav train --resume`, the shipped-model loader and the
learning-curve plot all work on it:

    OUT/sweep.json                       what the sweep is (config, seeds, axes, trials)
    OUT/<setting>/seed-<s>/              a run folder (config.json, metrics.csv, checkpoints/, state/, ...)
    OUT/<setting>/seed-<s>/trial.json    written last, atomically: the trial is complete
    OUT/summary.json / .md / .png        final evaluation success per setting: mean and spread over seeds

Trials are plain Ray tasks rather than Ray Tune trials: the grid is fixed in advance, nothing is stopped
early, every trial already writes its own run folder, metrics and checkpoints and resumes exactly from its own
snapshot, so Tune's schedulers, searchers and trial folders would add a dependency and nothing else. A trial
whose worker dies is run again by Ray and continues from its last snapshot; `--resume` skips complete trials
and continues interrupted ones.

Final success is the evaluation the trainer runs at `total_frames` (fixed evaluation seeds, the paper's
sparse reward; the `eval_success` of the last metrics.csv row that has one).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from firenav.io import atomic_path

SWEEP_FILE = "sweep.json"
TRIAL_FILE = "trial.json"
SWEEP_FORMAT = "firenav-sweep"
SWEEP_VERSION = 1
BACKENDS = ("local", "ray")
MAX_TRIALS = 10_000


class SweepError(ValueError):
    """Bad sweep input or an output folder that holds another sweep; raised before any trial runs."""


@dataclass(frozen=True)
class Trial:
    """One training run of a sweep."""

    setting: tuple[tuple[str, Any], ...]
    """The swept fields' values (KEY, VALUE) in axis order; () when nothing is swept."""
    seed: int
    """The run's seed (DQNConfig.seed)."""
    path: str
    """Its run folder, relative to the sweep's folder."""

    @property
    def label(self) -> str:
        return setting_label(self.setting)


# --- parsing --------------------------------------------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    """'0:8' (0..7), '3' or '0,2,5' -> seeds; SweepError naming the problem."""
    t = text.strip()
    try:
        if ":" in t:
            lo_s, hi_s = t.split(":", 1)
            lo, hi = int(lo_s), int(hi_s)
            seeds = list(range(lo, hi))
        else:
            lo = hi = 0
            seeds = [int(x) for x in t.split(",") if x.strip()]
    except ValueError:
        raise SweepError(f"--seeds {text!r}: expected LO:HI (HI excluded), N or a comma-separated list") from None
    if ":" in t and hi <= lo:
        raise SweepError(f"--seeds {text!r}: LO:HI needs HI > LO (HI is excluded)")
    if not seeds:
        raise SweepError(f"--seeds {text!r}: no seed")
    if any(s < 0 or s >= 1_000_000 for s in seeds):
        raise SweepError(f"--seeds {text!r}: seeds must be in 0..999999 (benchmark fire seeds start at 1,000,000)")
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"--seeds {text!r}: a seed is listed twice")
    return seeds


def _split_top_level(text: str) -> list[str]:
    """Split at commas outside brackets and quotes ('[0.1,0.3],[0.5,0.8]' -> two items)."""
    out, depth, cur, quote = [], 0, [], False
    for ch in text:
        if ch == '"':
            quote = not quote
        elif not quote and ch in "[{":
            depth += 1
        elif not quote and ch in "]}":
            depth -= 1
        if ch == "," and depth == 0 and not quote:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur))
    return out


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text  # a bare word: a string (scenario=tiny)


def parse_sets(items: list[str]) -> tuple[dict[str, Any], list[tuple[str, list[Any]]]]:
    """--set KEY=V1,V2 ... -> (fixed fields, swept axes [(KEY, values)]); values are JSON (else strings)."""
    fixed: dict[str, Any] = {}
    axes: list[tuple[str, list[Any]]] = []
    seen: set[str] = set()
    for item in items:
        if "=" not in item:
            raise SweepError(f"--set {item!r}: expected KEY=VALUE or KEY=V1,V2,...")
        key, text = item.split("=", 1)
        key = key.strip()
        if not key:
            raise SweepError(f"--set {item!r}: no field name before '='")
        if key in seen:
            raise SweepError(f"--set {key}: given twice; list all its values in one --set {key}=V1,V2")
        if key == "seed":
            raise SweepError("--set seed: give seeds with --seeds")
        seen.add(key)
        raw = [v.strip() for v in _split_top_level(text)]
        if any(v == "" for v in raw):
            raise SweepError(f'--set {item!r}: an empty value (write "" for an empty string)')
        vals = [_value(v) for v in raw]
        if len({json.dumps(v, sort_keys=True) for v in vals}) != len(vals):
            raise SweepError(f"--set {item!r}: a value is listed twice")
        if len(vals) == 1:
            fixed[key] = vals[0]
        else:
            axes.append((key, vals))
    return fixed, axes


def setting_label(setting: tuple[tuple[str, Any], ...]) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in setting) or "(base)"


def _slug(setting: tuple[tuple[str, Any], ...]) -> str:
    if not setting:
        return "base"
    parts = []
    for k, v in setting:
        s = re.sub(r"[^A-Za-z0-9.+-]+", "-", json.dumps(v).strip('"')).strip("-") or "x"
        parts.append(f"{k}-{s}")
    return "_".join(parts)[:150]


def _config_overrides(fixed: dict[str, Any], setting: tuple[tuple[str, Any], ...], seed: int) -> dict[str, Any]:
    over = dict(fixed)
    over.update(dict(setting))
    over["seed"] = int(seed)
    for k in ("coverage", "eval_coverages", "sensors"):  # JSON lists name tuple fields
        if isinstance(over.get(k), list):
            over[k] = tuple(over[k])
    return over


def make_config(config: str, overrides: dict[str, Any]) -> Any:
    """The trial's DQNConfig (SweepError naming the field if the trainer refuses it)."""
    from firenav.agents.dqn.config import preset

    try:
        return preset(config, **overrides)
    except TypeError as exc:
        m = re.search(r"unexpected keyword argument '(\w+)'", str(exc))
        raise SweepError(f"--set {m.group(1)}: not a DQNConfig field" if m else f"config: {exc}") from None
    except ValueError as exc:
        raise SweepError(f"config: {exc}") from None


def plan_trials(config: str, seeds: list[int], fixed: dict[str, Any], axes: list[tuple[str, list[Any]]]) -> list[Trial]:
    """Every (setting, seed), each config built once here so a bad field fails before any training."""
    settings = [
        tuple(zip([k for k, _ in axes], combo, strict=True)) for combo in itertools.product(*[v for _, v in axes])
    ]
    if len(settings) * len(seeds) > MAX_TRIALS:
        raise SweepError(f"{len(settings) * len(seeds)} trials: more than {MAX_TRIALS}")
    trials, slugs = [], set()
    for setting in settings:
        slug = _slug(setting)
        if slug in slugs:
            raise SweepError(
                f"two settings share the folder name {slug!r}; use values that differ in letters or digits"
            )
        slugs.add(slug)
        for s in seeds:
            make_config(config, _config_overrides(fixed, setting, s))
            trials.append(Trial(setting=setting, seed=int(s), path=f"{slug}/seed-{s}"))
    return trials


# --- one trial (runs in a worker) -----------------------------------------------------------------------------


def final_metrics(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The last metrics.csv row with an evaluation (the final one once the run reached total_frames)."""
    path = Path(run_dir) / "metrics.csv"
    last: dict[str, Any] = {}
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            if row.get("eval_success", "") != "":
                last = row
    if not last:
        raise SweepError(f"{path}: no evaluation row (did the run reach total_frames?)")
    out: dict[str, Any] = {}
    for k, v in last.items():
        try:
            out[k] = int(v) if re.fullmatch(r"-?\d+", v or "") else float(v) if v != "" else None
        except ValueError:
            out[k] = v
    return out


def run_trial(job: dict[str, Any]) -> dict[str, Any]:
    """Train (or continue) one trial's run folder and write its trial.json; returns that record."""
    from firenav.io import atomic_write_json
    from firenav.training import dqn as learner

    run_dir = Path(job["dir"])
    done = run_dir / TRIAL_FILE
    if done.exists():
        return json.loads(done.read_text(encoding="utf-8"))
    t0 = time.perf_counter()
    if (run_dir / "state").exists():  # interrupted (or its worker died): continue from the last snapshot
        learner.resume(str(run_dir), progress=False)
        how = "resumed"
    else:
        from firenav.bench.certify import training_pool_for

        cfg = make_config(job["config"], job["overrides"])  # train_episodes='certified' needs its pool
        learner.train(cfg, str(run_dir), progress=False, episode_pool=training_pool_for(cfg) or None)
        how = "trained"
    final = final_metrics(run_dir)
    rec = {
        "path": job["path"],
        "setting": job["setting"],
        "seed": job["seed"],
        "how": how,
        "eval_success": final["eval_success"],
        "best_eval_success": final.get("best_eval_success"),
        "frames": final.get("frames"),
        "final": final,
        "seconds": time.perf_counter() - t0,
        "worker": {"host": os.uname().nodename, "pid": os.getpid()},
    }
    atomic_write_json(done, rec)
    return rec


# --- the sweep ------------------------------------------------------------------------------------------------


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def prepare_out(out: Path, spec: dict[str, Any], resume: bool) -> None:
    out.mkdir(parents=True, exist_ok=True)
    path = out / SWEEP_FILE
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise SweepError(f"{path}: unreadable ({exc}); use another --out") from None
        if old != spec:
            diff = ", ".join(k for k in spec if old.get(k) != spec[k]) or "format"
            raise SweepError(f"out dir {out} holds another sweep (differs in {diff}); use another --out")
        if not resume:
            raise SweepError(f"out dir {out} already holds this sweep; pass --resume to continue it")
    elif any(out.iterdir()):
        raise SweepError(f"out dir {out} is not empty and holds no {SWEEP_FILE}; use another --out")
    from firenav.io import atomic_write_json

    atomic_write_json(path, spec)


def run_sweep(
    out: str | os.PathLike[str],
    seeds: list[int],
    sets: list[str] | None = None,
    config: str = "fast",
    backend: str = "local",
    workers: int = 1,
    address: str | None = None,
    resume: bool = False,
) -> dict[str, Any]:
    """Run (or resume) a training sweep into `out`; returns the summary (also summary.json/.md/.png)."""
    if backend not in BACKENDS:
        raise SweepError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if not isinstance(workers, int) or workers < 1:
        raise SweepError(f"workers must be an int >= 1, got {workers!r}")
    fixed, axes = parse_sets(list(sets or []))
    trials = plan_trials(config, seeds, fixed, axes)
    out = Path(out)
    spec = {
        "format": SWEEP_FORMAT,
        "version": SWEEP_VERSION,
        "config": config,
        "seeds": list(seeds),
        "fixed": fixed,
        "axes": [[k, v] for k, v in axes],
        "trials": [t.path for t in trials],
    }
    prepare_out(out, spec, resume)
    jobs = [
        {
            "dir": str(out / t.path),
            "path": t.path,
            "config": config,
            "setting": [[k, v] for k, v in t.setting],
            "seed": t.seed,
            "overrides": _config_overrides(fixed, t.setting, t.seed),
        }
        for t in trials
        if not (out / t.path / TRIAL_FILE).exists()
    ]
    threads = max(int(make_config(config, j["overrides"]).threads) for j in jobs) if jobs else 1
    if len(jobs) < len(trials):
        _log(f"sweep: {len(trials) - len(jobs)} of {len(trials)} trials already complete")
    t0 = time.perf_counter()
    pool = None
    try:
        if backend == "ray" and jobs:
            from firenav.bench.ray_backend import RayPool

            pool = RayPool(
                workers,
                None,
                (),
                address=address,
                num_cpus=float(threads),
                what=f"trains one trial into its run folder ({config} config, {threads} torch thread(s))",
            )
            results = pool.imap_unordered(run_trial, jobs)
        elif workers == 1 or len(jobs) <= 1:
            _log(f"sweep: {len(jobs)} trials, one after another in this process")
            results = (run_trial(j) for j in jobs)
        else:
            from firenav.bench.harness import worker_pool

            n = min(workers, len(jobs))
            _log(f"sweep: {len(jobs)} trials on {n} local worker processes, each trains one trial at a time")
            pool = worker_pool(n, _noop, ())
            results = pool.imap_unordered(run_trial, jobs, chunksize=1)
        for rec in results:
            _log(
                f"sweep: {rec['path']}: final eval success {rec['eval_success']:.3f} ({rec['how']} in "
                f"{rec['seconds']:.0f} s, pid {rec['worker']['pid']}@{rec['worker']['host']})"
            )
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
    summary = summarize(out, trials)
    summary["seconds"] = time.perf_counter() - t0
    write_summary(out, summary)
    return summary


def _noop() -> None:
    pass


# --- the summary ----------------------------------------------------------------------------------------------


def _stats(xs: list[float]) -> dict[str, Any]:
    n = len(xs)
    mean = sum(xs) / n if n else None
    std = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1)) if n > 1 and mean is not None else 0.0 if n else None
    return {"n": n, "mean": mean, "std": std, "min": min(xs) if xs else None, "max": max(xs) if xs else None}


def summarize(out: Path, trials: list[Trial]) -> dict[str, Any]:
    """Per setting: final eval success over its seeds (mean, sample std, min, max) from the trials' trial.json."""
    rows: dict[tuple, dict[str, Any]] = {}
    for t in trials:
        row = rows.setdefault(
            t.setting,
            {
                "setting": [[k, v] for k, v in t.setting],
                "label": t.label,
                "seeds": [],
                "success": [],
                "best": [],
                "missing": [],
            },
        )
        path = out / t.path / TRIAL_FILE
        if not path.exists():
            row["missing"].append(t.seed)
            continue
        rec = json.loads(path.read_text(encoding="utf-8"))
        row["seeds"].append(t.seed)
        row["success"].append(float(rec["eval_success"]))
        row["best"].append(float(rec["best_eval_success"]) if rec.get("best_eval_success") is not None else None)
    settings = []
    for row in rows.values():
        st = _stats(row["success"])
        settings.append(
            {**row, "final_success": st, "best_success_mean": _stats([b for b in row["best"] if b is not None])["mean"]}
        )
    return {"complete": all(not r["missing"] for r in settings), "trials": len(trials), "settings": settings}


def _fmt(x: float | None, nd: int = 3) -> str:
    return "" if x is None else f"{x:.{nd}f}"


def summary_markdown(summary: dict[str, Any]) -> str:
    lines = [
        "| setting | seeds | final success mean | std | min | max | best-checkpoint success mean |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summary["settings"]:
        f = s["final_success"]
        miss = f" ({len(s['missing'])} missing)" if s["missing"] else ""
        lines.append(
            f"| {s['label']} | {f['n']}{miss} | {_fmt(f['mean'])} | {_fmt(f['std'])} | {_fmt(f['min'])} | "
            f"{_fmt(f['max'])} | {_fmt(s['best_success_mean'])} |"
        )
    note = "" if summary["complete"] else "\n\nIncomplete: some trials have not finished (`--resume` continues).\n"
    return "\n".join(lines) + "\n" + note


def write_summary(out: Path, summary: dict[str, Any]) -> None:
    from firenav.io import atomic_write_json, atomic_write_text

    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "summary.md", summary_markdown(summary))
    _plot(out / "summary.png", summary)


def _plot(path: Path, summary: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = summary["settings"]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(sets) + 2), 3.6))
    for i, s in enumerate(sets):
        ys = s["success"]
        if ys:
            ax.scatter([i] * len(ys), ys, s=14, color="0.55", zorder=2, label="one seed" if i == 0 else None)
            f = s["final_success"]
            ax.errorbar(
                [i],
                [f["mean"]],
                yerr=[[f["std"]], [f["std"]]],
                fmt="o",
                color="C3",
                capsize=5,
                zorder=3,
                label="mean ± std over seeds" if i == 0 else None,
            )
    ax.set_xticks(range(len(sets)), [s["label"] for s in sets], rotation=20, ha="right", fontsize=8)
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("final evaluation success")
    ax.set_title("training sweep: final success per setting")
    ax.grid(axis="y", alpha=0.3)
    if any(s["success"] for s in sets):
        ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
