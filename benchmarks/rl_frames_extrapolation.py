"""How many RL frames would a success goal need, if success grows linearly in log frames? (prints JSON)

Each point is a checkpoint's held-out success against the RL frames it was trained for (counting the frames of
any run it was `--init` from). A point is FRAMES=AGENT (its success read from a `firenav bench` episodes file,
all its episodes) or FRAMES=VALUE (a success measured elsewhere, e.g. a figure in docs/RL_AGENTS.md). The fit is
ordinary least squares of success on log10(frames); the goal's frames are where the fitted line reaches it, with
the same for the slope plus and minus one standard error, and hours at the given end-to-end frames/s.

    python benchmarks/rl_frames_extrapolation.py --episodes runs/bench_r5/episodes.jsonl \\
        --start ppo:out/models/rl_residual_start.safetensors --gain 0.05 --fps 1787 \\
        --point 2621440=0.8625 --point 4288512=rl-residual --point 5337088=ppo:runs/X/checkpoints/frames_1.safetensors

Why log frames: learning curves of RL in navigation are usually reported, and roughly straight, on a log axis of
frames (e.g. Wijmans et al. 2020, DD-PPO); a line in linear frames would promise more from more compute.
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import sys


def success_of(path: str, agent: str) -> tuple[float, int]:
    """(success rate, episodes) of one agent's records in a bench episodes file."""
    opener = gzip.open if path.endswith(".gz") else open
    won = n = 0
    with opener(path, "rt", encoding="utf-8") as fh:
        for line in fh:
            if line.strip():
                r = json.loads(line)
                if r["agent"] == agent:
                    n += 1
                    won += bool(r["success"])
    if n == 0:
        raise SystemExit(f"error: {path} has no records of agent {agent!r}")
    return won / n, n


def fit_log(points: list[tuple[float, float]]) -> dict[str, float]:
    """success = a + b log10(frames): a, b, the slope's standard error and the residual standard deviation."""
    xs = [math.log10(f) for f, _ in points]
    ys = [s for _, s in points]
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    if n < 2 or sxx == 0:
        raise SystemExit("error: the fit needs points at two or more different frame counts")
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx
    a = my - b * mx
    res = [y - (a + b * x) for x, y in zip(xs, ys, strict=True)]
    sd = math.sqrt(sum(r * r for r in res) / (n - 2)) if n > 2 else float("nan")
    return {"a": a, "b": b, "b_se": sd / math.sqrt(sxx) if n > 2 else float("nan"), "residual_sd": sd}


def frames_for(a: float, b: float, goal: float) -> float | None:
    """Frames where a + b log10(frames) reaches goal; None when the line never does (b <= 0)."""
    if b <= 0:
        return None
    e = (goal - a) / b
    return 10.0**e if e < 300 else float("inf")


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", required=True, help="a firenav bench episodes.jsonl[.gz]")
    ap.add_argument("--start", required=True, help="agent name of the untrained start (its success + gain is the goal)")
    ap.add_argument("--point", action="append", default=[], help="FRAMES=AGENT or FRAMES=SUCCESS (repeatable)")
    ap.add_argument("--gain", type=float, default=0.05, help="goal: the start's success plus this")
    ap.add_argument("--goal", type=float, default=None, help="an absolute success goal instead of --gain")
    ap.add_argument("--fps", type=float, required=True, help="end-to-end training frames/s, for hours")
    args = ap.parse_args(argv)
    start, n_start = success_of(args.episodes, args.start)
    goal = args.goal if args.goal is not None else start + args.gain
    points, shown = [], []
    for item in args.point:
        f, sep, what = item.partition("=")
        if not sep:
            raise SystemExit(f"error: --point expects FRAMES=AGENT or FRAMES=SUCCESS, got {item!r}")
        try:
            frames = float(f)
        except ValueError:
            raise SystemExit(f"error: --point {item!r}: FRAMES must be a number") from None
        if frames <= 0:
            raise SystemExit(f"error: --point {item!r}: FRAMES must be > 0 (log frames)")
        try:
            s, n = float(what), None
        except ValueError:
            s, n = success_of(args.episodes, what)
        points.append((frames, s))
        shown.append({"rl_frames": int(frames), "source": what, "success": s, "episodes": n})
    fit = fit_log(points)
    out: dict = {
        "start": {"agent": args.start, "success": start, "episodes": n_start},
        "goal": goal,
        "points": shown,
        "fit": fit,
        "points_per_decade": fit["b"],
    }
    for name, b in (
        ("fit", fit["b"]),
        ("slope_plus_se", fit["b"] + fit["b_se"]),
        ("slope_minus_se", fit["b"] - fit["b_se"]),
    ):
        if math.isnan(b):
            continue
        # the line through the points' mean at this slope
        mx = sum(math.log10(f) for f, _ in points) / len(points)
        my = sum(s for _, s in points) / len(points)
        fr = frames_for(my - b * mx, b, goal)
        out[f"frames_for_goal_{name}"] = fr
        out[f"hours_for_goal_{name}"] = None if fr is None else fr / args.fps / 3600.0
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
