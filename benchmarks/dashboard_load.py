"""Load test of the dashboard's WebSocket hub (loopback only, bounded): N clients watching a live incident.

Starts `firenav serve --live K --rate R` as a subprocess on 127.0.0.1 (a free port), connects N WebSocket
clients from this process, and for `--seconds` records every frame each client receives: its sequence number
(gaps are updates a client never got: superseded in its latest-state slot) and its latency (receive time
minus the frame's `made_at`, one clock: same machine). Server memory (RSS, psutil) is sampled from the moment
all clients are connected to the end.

    .venv/bin/python benchmarks/dashboard_load.py                       # 50 clients, 10 updates/s, 60 s
    .venv/bin/python benchmarks/dashboard_load.py --clients 5 --seconds 5   # a smoke run

Prints JSON and writes it to --out (default results/dashboard/load.json). Goals (issue 15): dropped updates
under 1 %, p99 latency under 100 ms, no memory growth beyond noise.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_HEAD = re.compile(r'"type":"frame","source":"live","seq":(\d+),.*?"made_at":([0-9.e+]+)')


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def client(url: str, stop_at: list[float], out: dict) -> None:
    from websockets.asyncio.client import connect

    seqs: list[int] = []
    lat: list[float] = []
    async with connect(url, max_size=2**22, close_timeout=1) as ws:
        out["connected"] = time.time()
        while True:
            now = time.time()
            if stop_at and now >= stop_at[0]:
                break
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except TimeoutError:
                continue
            got = time.time()
            m = _HEAD.search(msg[:400]) if isinstance(msg, str) else None
            if m and stop_at and got >= stop_at[1]:  # measure only inside the window
                seqs.append(int(m.group(1)))
                lat.append(got - float(m.group(2)))
                out["bytes"] = len(msg)
    out["seqs"], out["lat"] = seqs, lat


def rss(pid: int) -> int:
    import psutil

    p = psutil.Process(pid)
    return int(p.memory_info().rss + sum(c.memory_info().rss for c in p.children(recursive=True)))


async def run(args: argparse.Namespace) -> dict:
    port = free_port()
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    env.setdefault("NUMBA_CACHE_DIR", str(Path.home() / ".cache" / "firenav-dashboard"))
    cmd = [
        sys.executable,
        "-m",
        "firenav.cli",
        "serve",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--plan",
        args.plan,
        "--live",
        str(args.firefighters),
        "--rate",
        str(args.rate),
        "--coverage",
        str(args.coverage),
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        t0 = time.time()
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                    break
            except OSError:
                if proc.poll() is not None or time.time() - t0 > 120:
                    raise RuntimeError("server did not start: " + proc.stderr.read().decode()[-2000:]) from None
                await asyncio.sleep(0.2)
        url = f"ws://127.0.0.1:{port}/ws"
        stop: list[float] = []
        outs = [dict() for _ in range(args.clients)]
        tasks = [asyncio.create_task(client(url, stop, o)) for o in outs]
        while sum("connected" in o for o in outs) < args.clients:
            if any(t.done() for t in tasks):
                for t in tasks:
                    if t.done() and t.exception():
                        raise t.exception()
            await asyncio.sleep(0.05)
        await asyncio.sleep(args.warmup)
        start = time.time()
        stop.extend([start + args.seconds, start])
        mem = [(0.0, rss(proc.pid))]
        while time.time() < start + args.seconds:
            await asyncio.sleep(min(5.0, max(start + args.seconds - time.time(), 0.01)))
            mem.append((round(time.time() - start, 1), rss(proc.pid)))
        await asyncio.gather(*tasks)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    lat = np.concatenate([np.asarray(o["lat"]) for o in outs]) * 1e3
    if not all(o.get("seqs") for o in outs):
        raise RuntimeError("a client received nothing in the window")
    # the updates every client was connected for: from the latest first to the earliest last sequence number
    first = max(min(o["seqs"]) for o in outs)
    last = min(max(o["seqs"]) for o in outs)
    produced = last - first + 1
    expected = produced * args.clients  # every client should see every one of them
    received = sum(sum(first <= q <= last for q in set(o["seqs"])) for o in outs)
    dropped = expected - received
    mem_mb = [(t, round(b / 2**20, 1)) for t, b in mem]
    return {
        "command": "python benchmarks/dashboard_load.py " + " ".join(sys.argv[1:]),
        "machine": f"{platform.node()} ({os.cpu_count()} CPUs, shared with other work: timings are noisy)",
        "config": {
            "clients": args.clients,
            "rate_hz": args.rate,
            "seconds": args.seconds,
            "plan": args.plan,
            "firefighters": args.firefighters,
            "coverage": args.coverage,
            "host": "127.0.0.1",
        },
        "updates_made": produced,
        "updates_per_s": round(produced / args.seconds, 2),
        "updates_expected_at_rate": int(args.rate * args.seconds),
        "frames_received": received,
        "frames_expected": expected,
        "dropped_pct": round(100.0 * dropped / max(expected, 1), 3),
        "latency_ms": {
            "p50": round(float(np.percentile(lat, 50)), 2),
            "p90": round(float(np.percentile(lat, 90)), 2),
            "p99": round(float(np.percentile(lat, 99)), 2),
            "max": round(float(lat.max()), 2),
        },
        "frame_bytes": int(np.median([o["bytes"] for o in outs])),
        "server_rss_mb": {"start": mem_mb[0][1], "end": mem_mb[-1][1], "samples": mem_mb},
        "goals": {"dropped_pct_under": 1.0, "p99_ms_under": 100.0},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--rate", type=float, default=10.0, help="live updates per second")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument("--plan", default="paper")
    ap.add_argument("--firefighters", type=int, default=4)
    ap.add_argument("--coverage", type=float, default=0.2)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "dashboard" / "load.json")
    args = ap.parse_args()
    if not (1 <= args.clients <= 200 and 0 < args.rate <= 50 and 0 < args.seconds <= 300):
        ap.error("bounded: --clients 1..200, --rate (0, 50], --seconds (0, 300]")
    res = asyncio.run(run(args))
    res["goals"]["met"] = bool(res["dropped_pct"] < 1.0 and res["latency_ms"]["p99"] < 100.0)
    text = json.dumps(res, indent=1)
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(f".{args.out.name}.tmp{os.getpid()}")
    tmp.write_text(text + "\n")
    os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
