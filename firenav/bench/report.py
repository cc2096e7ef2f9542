"""Benchmark reports: summary.json, a Markdown table summary.md and success_vs_coverage.png."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def _atomic_write(path: Path, data: bytes) -> None:
    from firenav.io import atomic_write_bytes

    atomic_write_bytes(path, data)


def _pct(x: float | None, digits: int = 0) -> str:
    return "-" if x is None else f"{100 * x:.{digits}f}"


def _num(x: float | None, fmt: str = ".2f") -> str:
    return "-" if x is None else format(x, fmt)


def _cov(c: float) -> str:
    return f"{c:g}"


TIER_NOTES = {
    "plan": "floor plan only; fire known when touched",
    "initial": "the fire at step 0 (one-shot planners)",
    "observed": "what the agent's own camera has shown so far",
    "full": "the whole current fire every step",
    "future": "the whole future fire (the oracle)",
}


def markdown_table(summary: dict[str, Any]) -> str:
    """The Markdown report of a summary (see `metrics.summarize`), agents grouped by knowledge tier."""
    from firenav.bench.metrics import agents_by_tier

    covs = summary["coverages"]
    rows = {(r["agent"], r["coverage"]): r for r in summary["rows"]}
    overall = summary["overall"]
    proto = summary.get("protocol", {})
    groups = agents_by_tier(summary)
    ordered = [a for _, names in groups for a in names]
    tier_of = summary.get("tiers", {})
    certified = proto.get("kind", "raw") == "certified"
    lines = [f"# firenav benchmark: {summary.get('building', proto.get('scenario', '?'))}", ""]
    if proto:
        kind = (
            (
                "certified (every episode is one the oracle solves; "
                f"up to {proto.get('max_draws')} fire draws per target)"
            )
            if certified
            else "raw (one fire seed per slot, solvable or not)"
        )
        lines.append(
            f"Protocol: {kind}; {proto.get('episodes')} episodes per coverage level, seed {proto.get('seed')}, "
            f"max {proto.get('max_steps')} steps, flare-ups "
            f"{'env default' if proto.get('flareups') is None else proto.get('flareups')}; "
            f"{'complete' if summary.get('complete') else 'INCOMPLETE (partial run)'}."
        )
        lines.append("")
    head = "| tier | agent | " + " | ".join(_cov(c) for c in covs) + " | all |"
    sep = "|---|---|" + "---:|" * (len(covs) + 1)

    def table(title: str, cell, total) -> None:
        lines.extend([f"## {title}", "", head, sep])
        for a in ordered:
            vals = [cell(rows[(a, c)]) if (a, c) in rows else "-" for c in covs]
            lines.append(f"| {tier_of.get(a, '?')} | {a} | " + " | ".join(vals) + f" | {total(overall[a])} |")
        lines.append("")

    def succ(r: dict[str, Any]) -> str:
        lo, hi = r["success_ci95"]
        return f"{_pct(r['success_rate'])} [{_pct(lo)}, {_pct(hi)}]"

    table("Success rate, % [95 % Wilson interval], by fire coverage, agents grouped by knowledge tier", succ, succ)
    present = [t for t, _ in groups]
    lines.append(
        "Tiers: " + "; ".join(f"**{t}**: {TIER_NOTES.get(t, '?')}" for t in present) + ". Compare agents "
        "within a tier, or say which tier each side has."
    )
    lines.append("")
    cert = summary.get("certification")
    if cert:
        lines.extend(
            [
                "## Certification",
                "",
                "| coverage | episodes | draws | rejected % | targets replaced | unfilled "
                "| developed coverage, certified | developed coverage, all draws | mean optimal length |",
                "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
            ]
        )
        for st in cert["levels"]:
            lines.append(
                f"| {_cov(st['coverage'])} | {st['episodes']} | {st['draws']} | {_pct(st['rejection_rate'], 1)} | "
                f"{st['targets_replaced']} | {st['unfilled']} "
                f"| {_num(st['mean_coverage_developed_certified'], '.3f')} "
                f"| {_num(st['mean_coverage_developed_all_draws'], '.3f')} | {_num(st['mean_optimal_length'], '.1f')} |"
            )
        lines.append("")
        lines.append("Developed coverage: mean burning fraction of the floor area over agent steps 150-200.")
        lines.append("")
    else:
        # the oracle's verdict is shared by all agents: show it once, from any agent's rows
        lines.extend(
            [
                "Solvable episodes (oracle: some action sequence reaches the target), %:",
                "",
                "| | " + " | ".join(_cov(c) for c in covs) + " | all |",
                "|---|" + "---:|" * (len(covs) + 1),
            ]
        )
        ref = ordered[0] if ordered else None
        if ref is not None:
            vals = [_pct(rows[(ref, c)]["solvable_rate"]) if (ref, c) in rows else "-" for c in covs]
            lines.append("| solvable | " + " | ".join(vals) + f" | {_pct(overall[ref]['solvable_rate'])} |")
        lines.append("")
        table(
            "Success among solvable episodes, %",
            lambda r: _pct(r["success_rate_solvable"]),
            lambda r: _pct(r["success_rate_solvable"]),
        )
    table("SPL (success weighted by oracle length / steps taken)", lambda r: _num(r["spl"]), lambda r: _num(r["spl"]))
    lines.extend(
        [
            "## Details",
            "",
            "| agent | tier | coverage | n | success % | burnt % | incapacitated % | timeout % | solvable % "
            "| success / solvable % | SPL | mean steps | mean heat dose (FED) | mean min fire distance (m) |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
    )
    for a in ordered:
        for c in covs:
            r = rows.get((a, c))
            if r is None:
                continue
            lines.append(
                f"| {a} | {tier_of.get(a, '?')} | {_cov(c)} | {r['episodes']} | {_pct(r['success_rate'], 1)} | "
                f"{_pct(r['burnt_rate'], 1)} | "
                f"{_pct(r['incapacitated_rate'], 1)} | {_pct(r['timeout_rate'], 1)} | {_pct(r['solvable_rate'], 1)} | "
                f"{_pct(r['success_rate_solvable'], 1)} | {_num(r['spl'], '.3f')} | {_num(r['mean_steps'], '.1f')} | "
                f"{_num(r['mean_heat_dose'], '.3f')} | {_num(r['mean_min_fire_distance_m'], '.2f')} |"
            )
    lines.append("")
    return "\n".join(lines)


def plot_success(summary: dict[str, Any], path: Path) -> None:
    """Success rate vs coverage with Wilson 95 % intervals, one panel per knowledge tier (the `future` tier, the
    oracle, is drawn dashed in every panel as the reference)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    from firenav.bench.metrics import agents_by_tier

    groups = agents_by_tier(summary)
    ref = [a for t, names in groups if t == "future" for a in names]
    panels = [(t, names) for t, names in groups if t != "future"] or [("future", ref)]
    n = len(panels)
    cols = min(n, 3)
    nrows = (n + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(4.6 * cols, 3.8 * nrows), dpi=110, squeeze=False, sharey=True)
    markers = "osD^v<>pXh*"

    def draw(ax, a: str, i: int, dashed: bool) -> None:
        rs = sorted((r for r in summary["rows"] if r["agent"] == a), key=lambda r: r["coverage"])
        if not rs:
            return
        x = [100 * r["coverage"] for r in rs]
        y = [100 * r["success_rate"] for r in rs]
        lo = [max(0.0, 100 * (r["success_rate"] - r["success_ci95"][0])) for r in rs]
        hi = [max(0.0, 100 * (r["success_ci95"][1] - r["success_rate"])) for r in rs]
        ax.errorbar(
            x,
            y,
            yerr=[lo, hi],
            marker=markers[i % len(markers)],
            ms=4,
            capsize=2,
            lw=1.2,
            label=a,
            ls="--" if dashed else "-",
            color="0.35" if dashed else None,
        )

    for k, (tier, names) in enumerate(panels):
        ax = axes[k // cols][k % cols]
        for i, a in enumerate(names):
            draw(ax, a, i, dashed=tier == "future")
        if tier != "future":
            for a in ref:
                draw(ax, a, 0, dashed=True)
        ax.set_title(f"tier: {tier}", fontsize=10)
        ax.set_xlabel("fire coverage of the floor area (%)")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        if k % cols == 0:
            ax.set_ylabel("success rate (%)")
    for k in range(n, nrows * cols):
        axes[k // cols][k % cols].axis("off")
    kind = summary.get("protocol", {}).get("kind", "raw")
    fig.suptitle(
        f"Success vs fire coverage: {summary.get('building', '')}, {kind} episodes (95 % Wilson intervals)", fontsize=11
    )
    fig.tight_layout()
    from firenav.io import atomic_path

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)


def write_reports(out: str | os.PathLike[str], summary: dict[str, Any]) -> None:
    """Write summary.json, summary.md and success_vs_coverage.png into `out` (atomically)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clean = {k: v for k, v in summary.items() if not k.startswith("_")}
    _atomic_write(out / "summary.json", (json.dumps(clean, indent=2) + "\n").encode("utf-8"))
    _atomic_write(out / "summary.md", markdown_table(clean).encode("utf-8"))
    if clean["rows"]:
        plot_success(clean, out / "success_vs_coverage.png")
