"""Ray backend: the same sweep on the local pool and on Ray gives the same episodes.jsonl (timings aside),
--resume works on Ray, a worker killed mid-sweep loses no episode and duplicates none, no reachable cluster is
one clear line with exit code 2; training sweeps give normal run folders, the same on Ray as locally.

Everything runs on a throw-away Ray head on 127.0.0.1 (2 CPUs) that the module starts with `ray start --head`
and stops again by a marker in its processes' environment (never `ray stop`, which would stop every Ray on
the machine)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import pytest

pytest.importorskip("ray")

from typer.testing import CliRunner  # noqa: E402

from firenav.bench import harness as H  # noqa: E402
from firenav.bench import ray_backend as RB  # noqa: E402
from firenav.bench.certify import certify  # noqa: E402
from firenav.cli import app  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TIMING = ("agent_ms", "wall_ms", "decision_ms")
AGENTS = ["bfs", "astar-replan", "oracle"]


MARKER = "FIRENAV_RAY_TEST_HEAD"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _environ(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return b""


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


class RayHead:
    """`ray start --head` on 127.0.0.1 with `cpus` CPUs; `address` to connect, `worker_pids()` to kill one."""

    def __init__(self, cpus: int = 2) -> None:
        self.token = uuid.uuid4().hex
        self.port = free_port()
        self.address = f"127.0.0.1:{self.port}"
        # short: Ray's unix socket paths live under it and must stay below 108 characters
        self.temp_dir = tempfile.mkdtemp(prefix="frt", dir="/tmp")
        env = dict(os.environ)
        # a worker that starts slowly on a loaded machine (Python, Ray, firenav, the kernel cache) is not given up
        # after Ray's default 60 s; the killed-worker test waits for one replacement
        # Ray >= 2.61 requires token authentication on every cluster (docs.ray.io, "Ray token authentication"):
        # the head, its workers and this test's driver share one throw-away token through RAY_AUTH_TOKEN
        self.auth_token = uuid.uuid4().hex + uuid.uuid4().hex
        env.update(
            {
                MARKER: self.token,
                "RAY_AUTH_MODE": "token",
                "RAY_AUTH_TOKEN": self.auth_token,
                "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
                "RAY_USAGE_STATS_ENABLED": "0",
                "RAY_worker_register_timeout_seconds": "300",
                "PYTHONPATH": os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep),
            }
        )
        ray_cli = Path(sys.executable).with_name("ray")
        cmd = (
            [str(ray_cli)]
            if ray_cli.exists()
            else [sys.executable, "-c", "from ray.scripts.scripts import main; main()"]
        )
        cmd += [
            "start",
            "--head",
            "--node-ip-address=127.0.0.1",
            f"--port={self.port}",
            f"--num-cpus={cpus}",
            "--include-dashboard=false",
            "--disable-usage-stats",
            f"--temp-dir={self.temp_dir}",
            f"--object-store-memory={200 * 2**20}",
        ]
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
        if res.returncode != 0:
            self.stop()
            raise RuntimeError(f"ray start failed ({res.returncode}): {res.stderr[-2000:]}")

    def pids(self) -> list[int]:
        """Every process of this head (raylet, GCS, workers, ...), by the marker in its environment."""
        needle = f"{MARKER}={self.token}".encode()
        out = []
        for d in os.listdir("/proc"):
            if d.isdigit() and int(d) != os.getpid() and needle in _environ(int(d)):
                out.append(int(d))
        return out

    def worker_pids(self, busy_with: str = "_run_in_worker") -> list[int]:
        """Worker processes of this head running a task of `busy_with` (Ray titles them ray::NAME)."""
        return [p for p in self.pids() if _cmdline(p).startswith(f"ray::{busy_with}")]

    def stop(self) -> None:
        pids = self.pids()
        for p in pids:
            try:
                os.kill(p, signal.SIGTERM)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline and any(_alive(p) for p in pids):
            time.sleep(0.2)
        for p in pids:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
        shutil.rmtree(self.temp_dir, ignore_errors=True)


# --- fixtures -----------------------------------------------------------------------------------------------


def tiny_protocol(**kw) -> H.Protocol:
    base = dict(scenario="tiny", coverages=(0.2, 0.5), episodes=4, seed=0, max_steps=80)
    base.update(kw)
    return H.Protocol(**base)


def comparable(path: Path) -> list[str]:
    """The records of an episodes.jsonl without their timing fields, as sorted canonical JSON lines."""
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        for k in TIMING:
            r.pop(k, None)  # decision_ms is newer than some stored runs
        out.append(json.dumps(r, sort_keys=True))
    return sorted(out)


@pytest.fixture(scope="module")
def head():
    h = RayHead(cpus=2)
    saved = {k: os.environ.get(k) for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN")}
    os.environ.update(RAY_AUTH_MODE="token", RAY_AUTH_TOKEN=h.auth_token)  # the driver connects with the token
    try:
        yield h
    finally:
        RB.shutdown()
        h.stop()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> list[str]:
    """The tiny sweep on the local path (in-process), the records every Ray run must reproduce."""
    out = tmp_path_factory.mktemp("local")
    H.run_bench(tiny_protocol(), AGENTS, out, progress=False)
    return comparable(out / H.EPISODES_FILE)


# --- benchmark sweeps ---------------------------------------------------------------------------------------


def test_ray_gives_the_local_pools_episodes(head, reference, tmp_path: Path, capsys) -> None:
    out = tmp_path / "ray"
    s = H.run_bench(tiny_protocol(), AGENTS, out, progress=False, backend="ray", address=head.address)
    assert comparable(out / H.EPISODES_FILE) == reference
    assert s["complete"] and s["_written"] == len(reference) == 2 * 4 * len(AGENTS)
    err = capsys.readouterr().err
    # it says where it connected, what a task is, and where the tasks ran
    assert f"connected to {head.address}" in err and "1 node(s), 2 CPUs" in err
    assert "8 tasks, each one episode slot" in err and "8 tasks ran on" in err


def test_resume_on_ray(head, reference, tmp_path: Path) -> None:
    out = tmp_path / "ray"
    first = H.run_bench(tiny_protocol(), AGENTS, out, progress=False, backend="ray", address=head.address, stop_after=5)
    assert not first["complete"] and 5 <= first["_written"] < len(reference)
    with pytest.raises(H.BenchError, match="--resume"):
        H.run_bench(tiny_protocol(), AGENTS, out, progress=False, backend="ray", address=head.address)
    second = H.run_bench(tiny_protocol(), AGENTS, out, progress=False, backend="ray", address=head.address, resume=True)
    assert second["complete"] and first["_written"] + second["_written"] == len(reference)
    assert comparable(out / H.EPISODES_FILE) == reference


def test_a_worker_killed_mid_sweep_loses_and_duplicates_nothing(head, reference, tmp_path: Path) -> None:
    killed: list[int] = []

    def kill_one() -> None:
        # polls from beside the driver (a callback on the driver's thread would stop it handing out tasks, and
        # on a fast machine the tasks in flight would all finish before any worker could be caught busy)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            busy = head.worker_pids()
            if busy:
                try:
                    os.kill(busy[0], signal.SIGKILL)
                except ProcessLookupError:
                    continue  # it finished and left in between
                killed.append(busy[0])
                return
            time.sleep(0.002)

    killer = threading.Thread(target=kill_one, daemon=True)
    killer.start()
    out = tmp_path / "ray"
    s = H.run_bench(tiny_protocol(), AGENTS, out, progress=False, backend="ray", address=head.address)
    killer.join(timeout=1)
    assert killed, "no busy Ray worker was found to kill"
    assert not Path(f"/proc/{killed[0]}").exists() or not _alive(killed[0])
    lines = (out / H.EPISODES_FILE).read_text(encoding="utf-8").splitlines()
    keys = [H.record_key(json.loads(x)) for x in lines]
    assert len(keys) == len(set(keys)) == len(reference)  # nothing duplicated, nothing lost
    assert comparable(out / H.EPISODES_FILE) == reference and s["complete"]


def test_certification_on_ray_equals_local(head) -> None:
    proto, b = H.resolve(tiny_protocol(coverages=(0.3, 0.6), episodes=3))
    local = certify(proto, b).to_json()
    ray = certify(proto, b, backend="ray", address=head.address).to_json()
    local.pop("seconds")
    ray.pop("seconds")
    assert ray == local


def test_workers_with_other_code_are_refused(head, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(RB, "_CODE_FP", "0" * 64)  # the driver now claims other code than the workers run
    with pytest.raises(RB.RayBackendError, match="runs another firenav than the driver"):
        H.run_bench(
            tiny_protocol(episodes=1, coverages=(0.2,)),
            ["bfs"],
            tmp_path / "o",
            progress=False,
            backend="ray",
            address=head.address,
        )


@pytest.mark.parametrize(
    "address, match",
    [
        ("127.0.0.1:{closed}", r"^error: no Ray cluster reachable at 127\.0\.0\.1:\d+ \(Connection refused\)"),
        ("nonsense", r"^error: --address 'nonsense': expected HOST:PORT"),
    ],
)
def test_no_reachable_cluster_is_one_clear_line(tmp_path: Path, address: str, match: str) -> None:
    address = address.format(closed=free_port())
    res = CliRunner().invoke(
        app,
        [
            "bench",
            "--scenario",
            "tiny",
            "--agents",
            "bfs",
            "--coverage",
            "0.2",
            "--episodes",
            "1",
            "--backend",
            "ray",
            "--address",
            address,
            "--out",
            str(tmp_path / "o"),
            "--no-progress",
        ],
    )
    assert res.exit_code == 2
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in res.output, res.output
    import re

    assert re.match(match, err), err


def test_unknown_backend_is_refused(tmp_path: Path) -> None:
    with pytest.raises(H.BenchError, match="backend must be one of local, ray"):
        H.run_bench(tiny_protocol(), ["bfs"], tmp_path / "o", progress=False, backend="spark")


# --- training sweeps ----------------------------------------------------------------------------------------

#: a DQN small enough to train in seconds on the tiny plan (as tests/test_dqn_train.py)
TINY_TRAIN = [
    "scenario=tiny",
    "coverage=[0.1,0.1]",
    "max_steps=60",
    "num_envs=4",
    "total_frames=400",
    "learning_starts=200",
    "train_every=8",
    "batch_size=16",
    "buffer_frames=1000",
    "eps_frames=200",
    "target_update_frames=160",
    "eval_every=1000000000",
    "eval_episodes=4",
    "eval_coverages=[0.1]",
    "save_every=1000000000",
    "log_every=200",
    "hidden=32",
    'sensors=["local_map","pointgoal","waypoint"]',
    'demo_expert=""',
    "demo_frames=0",
    "pretrain_updates=0",
]
TRAIN_TIMING = ("wall_s", "fps")


def run_folder_content(run_dir: Path) -> dict:
    """What a training run produced, timings aside: metrics rows, final weights, config."""
    import csv

    from safetensors.numpy import load_file

    with open(run_dir / "metrics.csv", newline="") as fh:
        rows = [{k: v for k, v in r.items() if k not in TRAIN_TIMING} for r in csv.DictReader(fh)]
    weights = load_file(str(run_dir / "checkpoints" / "last.safetensors"))
    return {
        "metrics": rows,
        "config": json.loads((run_dir / "config.json").read_text()),
        "weights": {k: v.tobytes() for k, v in weights.items()},
    }


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory) -> Path:
    from firenav.sweep.train import run_sweep

    out = tmp_path_factory.mktemp("sweep") / "local"
    run_sweep(out, [0, 1], TINY_TRAIN + ["lr=0.0005,0.001"], backend="local")
    return out


def test_training_sweep_on_ray_makes_the_local_run_folders(head, local_sweep: Path, tmp_path: Path, capsys) -> None:
    from firenav.sweep.train import run_sweep

    out = tmp_path / "ray"
    s = run_sweep(out, [0, 1], TINY_TRAIN + ["lr=0.0005,0.001"], backend="ray", address=head.address)
    assert s["complete"] and s["trials"] == 4 and len(s["settings"]) == 2
    trials = json.loads((out / "sweep.json").read_text())["trials"]
    assert trials == ["lr-0.0005/seed-0", "lr-0.0005/seed-1", "lr-0.001/seed-0", "lr-0.001/seed-1"]
    for t in trials:
        assert run_folder_content(out / t) == run_folder_content(local_sweep / t), t
    assert (out / "summary.md").read_text() == (local_sweep / "summary.md").read_text()
    assert (out / "summary.png").stat().st_size > 0
    assert "4 tasks, each trains one trial" in capsys.readouterr().err
    # every trial is a normal run folder: its model loads as an agent
    from firenav.agents.base import make_agent

    agent = make_agent(f"dqn:{out / trials[0] / 'checkpoints' / 'last.safetensors'}")
    assert agent.required_sensors() == ("local_map", "pointgoal", "waypoint")


def test_training_sweep_resume_on_ray_continues_interrupted_trials(head, local_sweep: Path, tmp_path: Path) -> None:
    from firenav.sweep.train import make_config, parse_sets, plan_trials, run_sweep

    out = tmp_path / "ray"
    sets = TINY_TRAIN + ["lr=0.0005,0.001"]
    with pytest.raises(Exception, match="--resume"):
        run_sweep(local_sweep, [0, 1], sets, backend="ray", address=head.address)
    # an interrupted sweep: the sweep folder, one trial half-trained (its snapshot at 200 of 400 frames)
    run_sweep(out, [0], sets, backend="local")  # writes sweep.json for seed 0 only: another sweep
    with pytest.raises(Exception, match="holds another sweep"):
        run_sweep(out, [0, 1], sets, backend="ray", address=head.address, resume=True)
    out = tmp_path / "ray2"
    fixed, axes = parse_sets(sets)
    trial = plan_trials("fast", [0, 1], fixed, axes)[1]
    from firenav.sweep import train as S

    S.prepare_out(
        out,
        {
            "format": S.SWEEP_FORMAT,
            "version": S.SWEEP_VERSION,
            "config": "fast",
            "seeds": [0, 1],
            "fixed": fixed,
            "axes": [[k, v] for k, v in axes],
            "trials": [t.path for t in plan_trials("fast", [0, 1], fixed, axes)],
        },
        resume=False,
    )
    cfg = make_config("fast", S._config_overrides(fixed, trial.setting, trial.seed))
    # half-trained by a process with one numba thread, as sweep workers are: the trainer's snapshot holds
    # per-thread scratch arrays, so a snapshot taken under another thread count does not resume
    code = (
        "import sys; from firenav.agents.dqn.config import DQNConfig; from firenav.training.dqn import "
        "Trainer; cfg = DQNConfig.from_dict(__import__('json').loads(sys.argv[1])); "
        "Trainer(cfg, sys.argv[2], progress=False).run(stop_at=200)"
    )
    env = {**os.environ, **RB.THREAD_VARS, "PYTHONPATH": str(REPO)}
    subprocess.run([sys.executable, "-c", code, cfg.to_json(), str(out / trial.path)], env=env, check=True, timeout=300)
    assert (out / trial.path / "state").exists() and not (out / trial.path / "trial.json").exists()
    s = run_sweep(out, [0, 1], sets, backend="ray", address=head.address, resume=True)
    assert s["complete"]
    rec = json.loads((out / trial.path / "trial.json").read_text())
    assert rec["how"] == "resumed"
    for t in json.loads((out / "sweep.json").read_text())["trials"]:
        assert run_folder_content(out / t) == run_folder_content(local_sweep / t), t


@pytest.mark.parametrize(
    "args, match",
    [
        (["--set", "no_such_field=1,2"], r"^error: --set no_such_field: not a DQNConfig field$"),
        (["--seeds", "5:5"], r"^error: --seeds '5:5': LO:HI needs HI > LO"),
        (["--backend", "ray", "--address", "127.0.0.1:{closed}"], r"^error: no Ray cluster reachable at 127\.0\.0\.1"),
    ],
)
def test_sweep_bad_input_is_one_clear_line(tmp_path: Path, args: list[str], match: str) -> None:
    import re

    args = [a.format(closed=free_port()) for a in args]
    sets = [x for s in TINY_TRAIN for x in ("--set", s)]
    res = CliRunner().invoke(app, ["sweep", "train", "--out", str(tmp_path / "s"), "--seeds", "0:1", *sets, *args])
    assert res.exit_code == 2, res.output
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in res.output and re.match(match, err), err
