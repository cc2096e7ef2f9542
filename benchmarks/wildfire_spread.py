"""The spread kernel's fire from a point ignition on uniform fuel against Behave's head, flank and back rates.

Prints JSON (and writes it with --out): per fuel model (FM1, GR2, SH5, TL3), wind (1, 3 m/s, blowing east) and
slope (flat, 30 % rising east: the wind straight upslope) the rates fitted to the kernel's ignition times along
the head, flank (90 degrees) and back (180 degrees) rays from the ignition point and `fuels.spread_rates` (Behave's,
checked against pyrothermel by tests/test_wildfire_behave.py); the whole burnt area's arrival times against the
ellipse's, with the wind on and off the grid's axes; and short grass with the env's patchy fuel (sigma 0.3).

    .venv/bin/python benchmarks/wildfire_spread.py [--out results/wildfire/spread.json]
"""

from __future__ import annotations

import argparse
import json

from firenav.wildfire.calibration import heterogeneous_rows, point_fire_table, shape_errors


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="also write the JSON here")
    a = ap.parse_args()
    rows = point_fire_table()
    shape = [shape_errors(f, w, d) for f in ("FM1", "GR2") for w in (1.0, 3.0) for d in (270.0, 247.5, 225.0)]
    het = [r for seed in range(5) for r in heterogeneous_rows(seed)]
    out = {
        "cell_m": 5.0,
        "moisture": "0.06 dead, live 0.60 / 0.90",
        "point_fire": rows,
        "max_abs_error_point_fire": max(abs(r[f"{k}_error"]) for r in rows for k in ("head", "flank", "back")),
        "shape": shape,
        "heterogeneous": het,
    }
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        from firenav.io import atomic_write_text

        atomic_write_text(a.out, text + "\n")


if __name__ == "__main__":
    main()
