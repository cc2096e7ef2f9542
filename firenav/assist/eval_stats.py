"""The assistant evaluation's statistics: per condition success (95 % Wilson interval), outcomes, harm, time,
heat dose, cue rates and decision latency; each assisted condition paired with unaided on the same episodes
(wins, losses, the exact sign test, the same for harm); and issue 25's goals per person model.

Split out of `evaluate.py` (issue 28: files under ~500 lines); `firenav.assist.evaluate` re-exports every name.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: episode outcomes: the env's, plus 'exited' (turned back and reached an exit: safe, target not reached)
OUTCOMES = ("success", "burnt", "incapacitated", "timeout", "exited")
#: outcomes that hurt the person
HARM = ("burnt", "incapacitated")
#: issue 25's goals per person model: (points over unaided with observed knowledge, with full knowledge)
HELP_GOALS = {"unfamiliar": (30.0, 40.0), "disoriented": (15.0, 25.0)}


def _pct(x: float) -> float:
    return round(100.0 * x, 1)


def summarize(records: list[dict[str, Any]], conditions: tuple[str, ...], person: str = "expert") -> dict[str, Any]:
    """Per condition (all buildings, and per building): success with a 95 % Wilson interval, time, heat dose,
    alarm-before-exit share, cues per minute, decision latency."""
    from firenav.bench.metrics import wilson_interval

    def block(rs: list[dict[str, Any]]) -> dict[str, Any]:
        n = len(rs)
        k = sum(r["success"] for r in rs)
        lo, hi = wilson_interval(k, n) if n else (0.0, 1.0)
        succ = [r for r in rs if r["success"]]
        alive = [r for r in rs if r["alarm_before_exit"] is not None]
        out: dict[str, Any] = {
            "episodes": n,
            "success_pct": _pct(k / n) if n else None,
            "success_ci95_pct": [_pct(lo), _pct(hi)],
            "outcomes": {o: sum(r["outcome"] == o for r in rs) for o in OUTCOMES},
            "harm_pct": _pct(sum(r["outcome"] in HARM for r in rs) / n) if n else None,
            "time_s_mean_success": round(float(np.mean([r["time_s"] for r in succ])), 1) if succ else None,
            "heat_dose_mean": round(float(np.mean([r["heat_dose"] for r in rs])), 4) if rs else None,
            "heat_dose_mean_success": round(float(np.mean([r["heat_dose"] for r in succ])), 4) if succ else None,
            "alarm_before_exit_pct": _pct(sum(r["alarm_before_exit"] for r in alive) / len(alive)) if alive else None,
        }
        lat = [x for r in rs for x in r.get("_lat", [])]
        if lat:
            out.update(
                {
                    "cues_per_min_mean": round(float(np.mean([r["cues_per_min"] for r in rs])), 2),
                    "utterances_per_min_mean": round(float(np.mean([r["utterances_per_min"] for r in rs])), 2),
                    "off_route_corrections_mean": round(float(np.mean([r["off_route_corrections"] for r in rs])), 2),
                    "decisions": len(lat),
                    "decision_ms_p50": round(float(np.percentile(lat, 50)), 3),
                    "decision_ms_p99": round(float(np.percentile(lat, 99)), 3),
                    "decision_cpu_ms_p99": round(
                        float(np.percentile([x for r in rs for x in r.get("_cpu", [])], 99)), 3
                    ),
                }
            )
        return out

    buildings = sorted({r["building"] for r in records})
    summary: dict[str, Any] = {"overall": {}, "by_building": {b: {} for b in buildings}}
    for c in conditions:
        rs = [r for r in records if r["condition"] == c]
        summary["overall"][c] = block(rs)
        for b in buildings:
            summary["by_building"][b][c] = block([r for r in rs if r["building"] == b])
    summary["paired"] = paired(records, conditions)
    summary["goals"] = goals(summary, person)
    return summary


def sign_test(wins: int, losses: int) -> float:
    """Two-sided exact sign test on the discordant pairs (ties dropped)."""
    n = wins + losses
    if n == 0:
        return 1.0
    return min(1.0, 2.0 * sum(math.comb(n, i) for i in range(min(wins, losses) + 1)) / 2.0**n)


def paired(records: list[dict[str, Any]], conditions: tuple[str, ...]) -> dict[str, Any]:
    """Each assisted condition against unaided on the same episodes: wins (assisted succeeds, unaided does not),
    losses, ties, the sign test, and the same for harm (burnt or incapacitated: fewer is a win)."""
    key = lambda r: (r["building"], r["coverage"], r["seed"], r.get("episode"))  # noqa: E731
    base = {key(r): r for r in records if r["condition"] == "unaided"}
    out: dict[str, Any] = {}
    for c in conditions:
        if not c.startswith("assisted"):
            continue
        w = lo = t = hw = hl = 0
        for r in records:
            if r["condition"] != c or key(r) not in base:
                continue
            u = base[key(r)]
            w += int(r["success"] and not u["success"])
            lo += int(u["success"] and not r["success"])
            t += int(r["success"] == u["success"])
            ra, ua = r["outcome"] in HARM, u["outcome"] in HARM
            hw += int(ua and not ra)
            hl += int(ra and not ua)
        out[c] = {
            "pairs": w + lo + t,
            "wins": w,
            "losses": lo,
            "ties": t,
            "sign_test_p": round(sign_test(w, lo), 4),
            "harm_avoided": hw,
            "harm_caused": hl,
            "harm_sign_test_p": round(sign_test(hw, hl), 4),
        }
    return out


def goals(summary: dict[str, Any], person: str) -> dict[str, Any]:
    """Issue 25's goals for this person model, measured: do no harm (assisted >= unaided, paired), help
    (points over unaided for disoriented and unfamiliar), harm at most half of unaided's."""
    o, pr = summary["overall"], summary.get("paired", {})
    res: dict[str, Any] = {"person": person}
    if "unaided" not in o or o["unaided"]["success_pct"] is None:
        return res
    u = o["unaided"]
    for c, idx in (("assisted-observed", 0), ("assisted-full", 1)):
        if c not in o or o[c]["success_pct"] is None:
            continue
        gain = round(o[c]["success_pct"] - u["success_pct"], 1)
        p = pr.get(c, {})
        significant = p.get("sign_test_p", 1.0) < 0.05
        g: dict[str, Any] = {
            "gain_points": gain,
            # no harm: not below unaided, and no significant paired loss (sign test at 5 %)
            "no_harm_met": bool(gain >= 0.0 and not (p.get("losses", 0) > p.get("wins", 0) and significant)),
        }
        if person in HELP_GOALS:
            g["goal_gain_points"] = HELP_GOALS[person][idx]
            g["gain_met"] = bool(gain >= HELP_GOALS[person][idx])
            g["harm_pct"], g["unaided_harm_pct"] = o[c]["harm_pct"], u["harm_pct"]
            g["harm_half_met"] = bool(o[c]["harm_pct"] <= 0.5 * u["harm_pct"])
        res[c] = g
    return res


__all__ = ["HARM", "HELP_GOALS", "OUTCOMES", "goals", "paired", "sign_test", "summarize"]
