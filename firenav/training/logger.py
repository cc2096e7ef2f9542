"""Metrics of a run: `metrics.csv` with a fixed header (one row per log point), the same scalars as TensorBoard
events under `tb/`, and `learning_curve.png` drawn from the CSV. On resume the CSV is cut back to the rows of
the snapshot (by row count, or by the `frames` column), so an interrupted run's rows after its last snapshot are
not duplicated."""

from __future__ import annotations

import csv
import math
import os
from typing import Any

from firenav.io import atomic_open, atomic_path

EPISODE_METRICS = ("train_return", "train_success", "train_length", "eval_success", "eval_return", "eval_length")
"""The episode columns every learner's metrics.csv has, in this order (means over recent training episodes and over
the last evaluation's episodes; the eval_* are empty on rows without an evaluation)."""


class MetricsLogger:
    """Append rows of `columns` to DIR/metrics.csv; x-axis of TensorBoard is the `frames` column.

    resume_rows: keep the header and this many rows (the header must be this learner's).
    resume_frames: keep the header and the rows whose `frames` (first column) is at most this (a missing CSV is
    left missing; the header is kept as written, so a run from before a column was added resumes as it did).
    float_format: how floats are written; None writes them as Python prints them (a learner that rounds its
    values itself)."""

    def __init__(
        self,
        run_dir: str,
        columns: tuple[str, ...],
        resume_rows: int | None = None,
        *,
        resume_frames: int | None = None,
        float_format: str | None = ".6g",
    ) -> None:
        self.path = os.path.join(run_dir, "metrics.csv")
        self.columns = tuple(columns)
        self.float_format = float_format
        if resume_frames is not None:
            self.rows = self._cut_to_frames(int(resume_frames))
        elif resume_rows is None:
            with open(self.path, "w", newline="", encoding="utf-8") as f:
                csv.writer(f).writerow(self.columns)
            self.rows = 0
        else:
            with open(self.path, newline="", encoding="utf-8") as f:
                lines = list(csv.reader(f))
            if not lines or tuple(lines[0]) != self.columns:
                raise ValueError(f"{self.path}: header differs from this learner's metric names")
            kept = lines[: 1 + int(resume_rows)]
            with open(self.path, "w", newline="", encoding="utf-8") as f:
                csv.writer(f).writerows(kept)
            self.rows = len(kept) - 1
        self.tb = None
        try:  # TensorBoard events beside the CSV (tensorboard is a firenav dependency; skipped if it is absent)
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(os.path.join(run_dir, "tb"))
        except ImportError:
            self.tb = None

    def _cut_to_frames(self, frames: int) -> int:
        if not os.path.exists(self.path):
            return 0
        with open(self.path, newline="") as f:
            rows = list(csv.reader(f))
        keep = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) <= frames]
        with atomic_open(self.path, "w", newline="") as f:
            csv.writer(f).writerows(keep)
        return len(keep) - 1

    def write(self, row: dict[str, Any]) -> None:
        bad = sorted(set(row) - set(self.columns))
        if bad:
            raise ValueError(f"unknown metric(s) {bad}; known: {', '.join(self.columns)}")
        with open(self.path, "a", newline="", encoding="utf-8") as f:
            csv.writer(f).writerow([_fmt(row.get(c), self.float_format) for c in self.columns])
        self.rows += 1
        if self.tb is not None:
            step = int(row.get("frames") or 0)
            for k, v in row.items():
                if isinstance(v, (int, float)) and k != "frames" and math.isfinite(float(v)):
                    self.tb.add_scalar(k, float(v), step)
            self.tb.flush()

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def _fmt(v: Any, float_format: str | None = ".6g") -> str:
    if v is None:
        return ""
    if isinstance(v, float) and float_format is not None:
        return format(v, float_format)
    return str(v)


def plot_learning_curve(run_dir: str, title: str) -> None:
    """DIR/learning_curve.png from DIR/metrics.csv (train and eval success, train and eval return), written
    atomically; nothing when the CSV has no rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(os.path.join(run_dir, "metrics.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))

    def series(key: str) -> tuple[list[float], list[float]]:
        pts = [(float(r["frames"]), float(r[key])) for r in rows if r.get(key) not in ("", None)]
        return [p[0] for p in pts], [p[1] for p in pts]

    for key, lab in (("train_success", "train (shaped, epsilon)"), ("eval_success", "eval (fixed seeds)")):
        x, y = series(key)
        ax[0].plot(x, y, label=lab, marker="o" if key.startswith("eval") else None)
    ax[0].set_xlabel("frames")
    ax[0].set_ylabel("success rate")
    ax[0].set_ylim(0, 1)
    ax[0].legend()
    for key in ("train_return", "eval_return"):
        x, y = series(key)
        ax[1].plot(x, y, label=key, marker="o" if key.startswith("eval") else None)
    ax[1].set_xlabel("frames")
    ax[1].set_ylabel("episode return")
    ax[1].legend()
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(os.path.join(run_dir, "learning_curve.png")) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
