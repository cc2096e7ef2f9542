"""firenav's surface fire (`firenav.wildfire.fuels.spread_rates`) against the Behave engine (pyrothermel 0.1.4).

Every shipped fuel model (Anderson's 13, Scott & Burgan's 40), Scott & Burgan's moisture scenarios D1L1 / D2L2 /
D3L3 / D4L4, midflame winds 0-10 mi/h straight upslope, slopes 0-60 %: head, flank and back (90 / 180 degrees
from the head, from the ignition point). Prints JSON (and writes it with --out): per scenario and per model family
the largest relative error (absolute where Behave's rate is below 1e-4 m/s), the wind-limited cases, and the
sample rows of the docs. Needs the behave extra: pip install -e ".[behave]".

    .venv/bin/python benchmarks/wildfire_behave.py [--out results/wildfire/behave.json]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_wildfire_behave import SLOPES_PCT, WINDS_MPH, Behave  # noqa: E402  (the tests' Behave driver)

from firenav.wildfire.fuels import BURNABLE_MODELS, FUEL_MODELS, MOISTURE_SCENARIOS, MPH_TO_M_S, spread_rates  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="also write the JSON here")
    a = ap.parse_args()
    bh = Behave()
    w, s = np.meshgrid(WINDS_MPH, SLOPES_PCT, indexing="ij")
    by_scenario, by_family = {}, {}
    samples = []
    cases = 0
    for sc, m in MOISTURE_SCENARIOS.items():
        for n in BURNABLE_MODELS:
            code = FUEL_MODELS[n].code
            fam = re.sub(r"\d+$", "", code)
            ours = spread_rates(n, m, w * MPH_TO_M_S, s)
            ref = np.array([[bh.rates(n, m, x, y) for y in SLOPES_PCT] for x in WINDS_MPH])
            cases += w.size
            for j, key in enumerate(("head", "flank", "back")):
                got, want = np.asarray(ours[key]), ref[..., j]
                small = want < 1e-4
                rel = float(np.max(np.abs(got / np.where(small, 1, want) - 1)[~small], initial=0.0))
                ab = float(np.max(np.abs(got - want)[small], initial=0.0))
                for d, k in ((by_scenario.setdefault(sc, {}), key), (by_family.setdefault(fam, {}), key)):
                    d[f"{k}_max_rel"] = max(d.get(f"{k}_max_rel", 0.0), rel)
                    d[f"{k}_max_abs_small"] = max(d.get(f"{k}_max_abs_small", 0.0), ab)
            by_scenario[sc]["wind_limited"] = by_scenario[sc].get("wind_limited", 0) + int(np.sum(ours.wind_limited))
            by_family[fam]["models"] = sorted({*by_family[fam].get("models", []), code})
            if sc == "D2L2" and code in ("FM1", "GR2", "SH5", "TL3", "FM4", "GS2", "TU1", "SB4"):
                i, k = int(np.where(WINDS_MPH == 5.0)[0][0]), 0
                samples.append(
                    {"model": code, "moisture": sc, "wind_mph": 5.0, "slope_pct": 0.0}
                    | {f"{key}_m_s": float(np.asarray(ours[key])[i, k]) for key in ("head", "flank", "back")}
                    | {f"behave_{key}_m_s": float(ref[i, k, j]) for j, key in enumerate(("head", "flank", "back"))}
                )
    out = {
        "engine": "pyrothermel 0.1.4 (Behave)",
        "models": len(BURNABLE_MODELS),
        "scenarios": list(MOISTURE_SCENARIOS),
        "winds_mph": WINDS_MPH.tolist(),
        "slopes_pct": SLOPES_PCT.tolist(),
        "cases": cases,
        "by_scenario": by_scenario,
        "by_family": by_family,
        "samples": samples,
    }
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        from firenav.io import atomic_write_text

        atomic_write_text(a.out, text + "\n")


if __name__ == "__main__":
    main()
