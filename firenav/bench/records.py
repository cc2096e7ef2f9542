"""A run's output folder: reading `episodes.jsonl` (or a shipped `.jsonl.gz`), checking a folder against the run
that writes into it (`prepare_out_dir`), taking another run's records (`reused_records`, `firenav bench
--reuse`) and rebuilding the summary files from the records (`report_only`).

In the bench package's chain: `scenarios` < `protocol` < `certify` < `ray_backend` < `runner` < `records` <
`harness`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from firenav.bench.protocol import CERTIFIED_FILE, EPISODES_FILE, FORMAT_VERSION, RUN_FILE, BenchError, Protocol
from firenav.bench.report import write_reports
from firenav.fire.scenario import EpisodeSpec


def _write_json_atomic(path: Path, obj: Any) -> None:
    from firenav.io import atomic_write_json

    atomic_write_json(path, obj)


def read_episodes(path: Path, repair: bool = False) -> list[dict[str, Any]]:
    """Records of an episodes.jsonl (or a shipped episodes.jsonl.gz); a torn last line (interrupted write) is
    dropped (and cut off if repair)."""
    path = Path(path)
    if not path.exists():
        return []
    if path.suffix == ".gz":
        import gzip

        try:
            data = gzip.decompress(path.read_bytes())
        except (OSError, EOFError) as exc:
            raise BenchError(f"{path}: not a readable gzip file ({exc})") from None
        repair = False  # a compressed record is published, never appended to
    else:
        data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if repair and end < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(end)
    out = []
    for i, line in enumerate(data[:end].splitlines()):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError as exc:
            raise BenchError(f"{path}: line {i + 1} is not valid JSON ({exc.msg}); the file is damaged") from None
    return out


def record_key(r: dict[str, Any]) -> tuple[str, float, int]:
    return str(r["agent"]), round(float(r["coverage"]), 6), int(r["episode"])


def prepare_out_dir(
    out: Path, protocol: Protocol, agents: list[str], resume: bool
) -> tuple[list[str], list[dict[str, Any]]]:
    """Check `out` against this run (BenchError if it holds another run), write run.json; returns
    (all agents of the run, records already done)."""
    out.mkdir(parents=True, exist_ok=True)
    run_path = out / RUN_FILE
    ep_path = out / EPISODES_FILE
    all_agents = list(agents)
    if run_path.exists():
        try:
            old = json.loads(run_path.read_text(encoding="utf-8"))
            old_proto = Protocol.from_json(old["protocol"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise BenchError(f"out dir {out}: {RUN_FILE} is unreadable ({exc}); use another --out") from None
        if old_proto != protocol:
            a, b = old_proto.to_json(), protocol.to_json()
            diff = ", ".join(f"{k}: {a[k]!r} there vs {b[k]!r} now" for k in a if a[k] != b.get(k))
            raise BenchError(f"out dir {out} holds another run's results ({diff}); use another --out")
        if not resume and ep_path.exists() and ep_path.stat().st_size > 0:
            raise BenchError(f"out dir {out} already holds results of this run; pass --resume to continue it")
        all_agents = list(old.get("agents", [])) + [a for a in agents if a not in old.get("agents", [])]
    elif ep_path.exists() and ep_path.stat().st_size > 0:
        raise BenchError(
            f"out dir {out} holds {EPISODES_FILE} but no {RUN_FILE}: results of an unknown run; use another --out"
        )
    done = read_episodes(ep_path, repair=True) if resume else []
    _write_json_atomic(run_path, {"format": FORMAT_VERSION, "protocol": protocol.to_json(), "agents": all_agents})
    return all_agents, done


def reused_records(
    source: str | os.PathLike[str],
    protocol: Protocol,
    agents: list[str],
    levels: list[list[tuple[int, EpisodeSpec, Any]]],
    done_keys: set[tuple[str, float, int]],
) -> list[dict[str, Any]]:
    """The records of `source` (a run folder or an episodes file) that this run would otherwise compute: its
    agents' episodes whose spec (start, target, heading, fire seed) is this run's spec of the same slot. The
    source must be a run of the same scenario and fire settings (its run.json is checked when it has one)."""
    src = Path(source)
    if src.is_dir():
        run_path = src / RUN_FILE
        files = [src / EPISODES_FILE, src / (EPISODES_FILE + ".gz")]
        ep_path = next((f for f in files if f.exists()), None)
        if ep_path is None:
            raise BenchError(f"--reuse {src}: no {EPISODES_FILE} or {EPISODES_FILE}.gz in that folder")
    else:
        if not src.exists():
            raise BenchError(f"--reuse {src}: file not found")
        ep_path, run_path = src, src.parent / RUN_FILE
    if run_path.exists():
        try:
            other = Protocol.from_json(json.loads(run_path.read_text(encoding="utf-8"))["protocol"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise BenchError(f"--reuse {run_path}: unreadable ({exc})") from None
        for name in ("scenario", "plan_sha256", "fire_sha256", "max_steps", "flareups"):
            if getattr(other, name) != getattr(protocol, name):
                raise BenchError(
                    f"--reuse {src}: another scenario or fire settings ({name}: {getattr(other, name)!r} there vs "
                    f"{getattr(protocol, name)!r} now)"
                )
    want = {(round(float(spec.coverage), 6), slot): spec for lvl in levels for slot, spec, _ in lvl}
    out = []
    for r in read_episodes(ep_path):
        key = record_key(r)
        if r.get("agent") not in agents or key in done_keys:
            continue
        spec = want.get(key[1:])
        if spec is None or [list(spec.start), list(spec.target), int(spec.heading), int(spec.seed)] != [
            list(r.get("start", ())),
            list(r.get("target", ())),
            r.get("heading"),
            r.get("seed"),
        ]:
            continue
        out.append({**r, "reused_from": str(ep_path)})
        done_keys = done_keys | {key}
    return out


def _summarize_run(out: Path, protocol: Protocol, agents: list[str], certified: Any) -> dict[str, Any]:
    from firenav.bench.metrics import summarize

    records = read_episodes(out / EPISODES_FILE)
    summary = summarize(records, agents, list(protocol.coverages))
    summary["protocol"] = protocol.to_json()
    summary["building"] = protocol.scenario
    summary["complete"] = _complete(records, agents, protocol, certified)
    if certified is not None:
        summary["certification"] = {
            "fingerprint": certified.fingerprint,
            "seconds": certified.seconds,
            "levels": certified.level_stats(),
        }
    return summary


def _complete(records: list[dict[str, Any]], agents: list[str], protocol: Protocol, certified: Any = None) -> bool:
    keys = {record_key(r) for r in records}
    if certified is None:
        slots = [range(protocol.episodes)] * len(protocol.coverages)
    else:
        slots = [[e.slot for e in lvl] for lvl in certified.levels]
    return all(
        (a, round(float(c), 6), i) in keys
        for a in agents
        for c, ss in zip(protocol.coverages, slots, strict=True)
        for i in ss
    )


def report_only(out: str | os.PathLike[str]) -> dict[str, Any]:
    """Rebuild summary.json / .md / .png from DIR/run.json, DIR/episodes.jsonl and DIR/certified.json."""
    from firenav.bench.certify import CertifiedSet, CertifyError

    out = Path(out)
    run_path = out / RUN_FILE
    if not run_path.exists():
        raise BenchError(f"{out}: no {RUN_FILE}; not a benchmark output folder")
    run = json.loads(run_path.read_text(encoding="utf-8"))
    protocol = Protocol.from_json(run["protocol"])
    certified = None
    if protocol.kind == "certified":
        try:
            certified = CertifiedSet.load(out / CERTIFIED_FILE)
        except CertifyError as exc:
            raise BenchError(str(exc)) from None
    summary = _summarize_run(out, protocol, list(run.get("agents", [])), certified)
    old = out / "summary.json"
    if old.exists():  # keep the timing of the run that made the records
        try:
            t = json.loads(old.read_text(encoding="utf-8")).get("timing")
            if t is not None:
                summary["timing"] = t
        except ValueError:
            pass
    write_reports(out, summary)
    return summary
