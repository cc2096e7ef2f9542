"""Metrics of a run: `metrics.csv` with a fixed header (one row per log point) and, when `tensorboard` imports,
the same scalars as TensorBoard events under `tb/`. On resume the CSV is cut back to the rows of the snapshot, so
an interrupted run's rows after its last snapshot are not duplicated."""

from __future__ import annotations

import csv
import math
import os
from typing import Any


class MetricsLogger:
    """Append rows of `columns` to DIR/metrics.csv; x-axis of TensorBoard is the `frames` column."""

    def __init__(self, run_dir: str, columns: tuple[str, ...], resume_rows: int | None = None) -> None:
        self.path = os.path.join(run_dir, "metrics.csv")
        self.columns = tuple(columns)
        if resume_rows is None:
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
        try:  # optional: TensorBoard events beside the CSV
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(os.path.join(run_dir, "tb"))
        except ImportError:
            self.tb = None

    def write(self, row: dict[str, Any]) -> None:
        bad = sorted(set(row) - set(self.columns))
        if bad:
            raise ValueError(f"unknown metric(s) {bad}; known: {', '.join(self.columns)}")
        with open(self.path, "a", newline="", encoding="utf-8") as f:
            csv.writer(f).writerow([_fmt(row.get(c)) for c in self.columns])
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


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
