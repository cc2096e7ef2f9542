"""Wildfire spread rate against the model's own analytic rate (flat calm, flat with wind, a calm incline).

Prints JSON (and writes it with --out): per case the measured front speed of the kernel on uniform fuel, the
model's planar-front rate, and their relative error; for both spread models, with uniform fuel and once with
the default per-cell heterogeneity (sigma 0.3) to show how much patchy fuel speeds a front up.

    .venv/bin/python benchmarks/wildfire_spread.py [--wind 3] [--slope 15] [--out results/wildfire/spread.json]
"""

from __future__ import annotations

import argparse
import json

from firenav.wildfire.calibration import spread_table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wind", type=float, default=3.0, help="midflame wind speed, m/s (from the west)")
    ap.add_argument("--slope", type=float, default=15.0, help="incline, degrees")
    ap.add_argument("--size", type=int, default=60, help="terrain size in cells (5 m)")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    a = ap.parse_args()
    out = {"wind_m_s": a.wind, "slope_deg": a.slope, "size_cells": a.size, "cell_m": 5.0, "rows": []}
    for model in ("rothermel", "alexandridis"):
        out["rows"] += spread_table(a.wind, a.slope, spread_model=model, size=a.size)
    out["rows"] += [
        dict(r, heterogeneity=0.3) for r in spread_table(a.wind, a.slope, heterogeneity_seed=1, size=a.size)
    ]
    uniform = [r for r in out["rows"] if "heterogeneity" not in r]
    out["max_abs_error_uniform"] = max(abs(r["error"]) for r in uniform)
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        from firenav.io import atomic_write_text

        atomic_write_text(a.out, text + "\n")


if __name__ == "__main__":
    main()
