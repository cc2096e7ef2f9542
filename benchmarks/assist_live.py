"""The live `firenav assist --plan none` per line: parse and validate (base64, zlib), decode the frames (the
segmenter on a thermal frame), and the decision (map update + planning), as the stream command runs them, on a
stream written by `firenav assist record`. Prints one JSON object: bytes per line, ms per stage (p50 / p99, wall
and CPU time of this thread, the first line apart), and whether the guidance equals the recording's (`--guidance`).

    python benchmarks/assist_live.py out/live/office0.jsonl --guidance out/live/office0_recorded.jsonl \
        --grid 1,13,31 --target 0,1,1 --policy dstar-lite --assist watch_first=true
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _pct(xs: list[float], q: float) -> float:
    import numpy as np

    return round(float(np.percentile(xs, q)), 3) if xs else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stream", help="observation lines with frames (firenav assist record --out)")
    ap.add_argument("--guidance", default=None, help="the recording's guidance (firenav assist record --guidance)")
    ap.add_argument("--grid", required=True)
    ap.add_argument("--cell-m", type=float, default=1.0)
    ap.add_argument("--target", required=True)
    ap.add_argument("--entry", default=None)
    ap.add_argument("--policy", default="forecast-replan")
    ap.add_argument("--knowledge", default="observed")
    ap.add_argument("--assist", default="")
    a = ap.parse_args()

    import torch

    torch.set_num_threads(1)  # one core, as the segmenter's figures (docs/PERCEPTION.md): CPU time is this thread's
    from firenav.assist.cli import _assist_config, _no_plan, _StreamChecks
    from firenav.assist.schema import ErrorReport, parse_observation_line

    acfg = _assist_config(a.assist)
    factory, shape, camera = _no_plan(a.grid, a.cell_m, a.entry, a.target, 90.0, 64, a.policy, a.knowledge, acfg)
    checks = _StreamChecks(shape, None, camera=camera)
    assistant = None
    stages: dict[str, dict[str, list[float]]] = {k: {"wall": [], "cpu": []} for k in ("parse", "decode", "decide")}
    sizes: list[int] = []
    out: list[str] = []
    load_before = os.getloadavg()

    def timed(name: str, fn, *args):
        t0, c0 = time.perf_counter(), time.thread_time()
        r = fn(*args)
        stages[name]["wall"].append(1e3 * (time.perf_counter() - t0))
        stages[name]["cpu"].append(1e3 * (time.thread_time() - c0))
        return r

    with open(a.stream, encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            sizes.append(len(line))
            obs = timed("parse", parse_observation_line, line, n)
            if not isinstance(obs, ErrorReport):
                obs = checks.check(obs, n)
            if isinstance(obs, ErrorReport):
                out.append(obs.model_dump_json())
                continue
            if assistant is None:
                assistant = factory(obs)
            d, lab, h = timed("decode", assistant.decode_frames, obs.frames)
            g = timed("decide", assistant.update, obs, d, lab, h)
            out.append(g.model_dump_json())
    res = {
        "stream": a.stream,
        "lines": len(sizes),
        "bytes_per_line_mean": round(sum(sizes) / max(len(sizes), 1)),
        "errors": sum('"error"' in x for x in out),
        # the first line loads the segmenter and compiles kernels: reported apart, left out of the percentiles
        "first_line_ms_wall": round(sum(v["wall"][0] for v in stages.values() if v["wall"]), 1),
        "ms": {
            k: {f"{w}_{q}": _pct(v[w][1:], int(q[1:])) for w in ("wall", "cpu") for q in ("p50", "p99")}
            for k, v in stages.items()
        },
        "load_before_after": [round(load_before[0], 2), round(os.getloadavg()[0], 2)],
    }
    if a.guidance:
        with open(a.guidance, encoding="utf-8") as fh:
            rec = [x.rstrip("\n") for x in fh]
        res["guidance_equals_recording"] = rec == out
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
