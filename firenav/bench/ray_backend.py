"""Ray as a drop-in for the harness's local process pool: benchmark episodes, certification slots and training
trials as Ray tasks.

`RayPool` has the two methods of `multiprocessing.Pool` that `run_bench` and `certify` use
(`imap_unordered`, `terminate` / `join`) and the same initializer contract: every Ray worker process runs
`initializer(*initargs)` once before its first task of a pool (the harness's `_init_worker` builds the
process's `EpisodeRunner`), then `func(task)` per task. Results come back as they finish, so the driver writes
`episodes.jsonl` exactly as with the local pool; each task result is handed back once, so nothing is written
twice, and a task whose worker process (or node) dies is run again by Ray (`max_retries`), so nothing is lost.
Application errors are not retried (the same task fails the same way) and stop the run with their message.

Where it runs (`address`):
- None or "local": a private Ray instance on this machine with `workers` CPUs, its servers on 127.0.0.1;
- "auto": the cluster named by $RAY_ADDRESS;
- "HOST:PORT": the head of a running cluster (`ray start --head` prints it); "ray://HOST:PORT": Ray Client.
An address that does not answer within `CONNECT_TIMEOUT_S` is a `RayBackendError` (one line), not a hang:
Ray's own client would retry for minutes.

Every worker checks, before its first task, that it runs the driver's firenav (a hash of the package's source,
numpy and numba versions): a node with other code would give other episodes, so it fails loudly instead.
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
import socket
import sys
import uuid
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from firenav.bench.protocol import BenchError

CONNECT_TIMEOUT_S = 5.0
"""Seconds to wait for a cluster address to accept a TCP connection."""
DEFAULT_MAX_RETRIES = 3
"""Times a task is run again after its worker process or node died."""
LOCAL_OBJECT_STORE_BYTES = 256 * 2**20
"""Object store of a private local instance (results are small JSON-like records; the default takes 30 % of RAM)."""
THREAD_VARS = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
"""One thread per worker, as the local pool does, so workers share cores fairly."""
#: set before Ray is imported: Linux Ray otherwise advertises (and binds) the machine's network address even for a
#: single-machine instance; with cluster mode off it uses the loopback address (Ray's own switch for this)
_LOOPBACK_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


class RayBackendError(BenchError):
    """The Ray backend cannot run: Ray missing, no cluster at the address, workers with other code."""


def log(msg: str) -> None:
    print(f"ray: {msg}", file=sys.stderr, flush=True)


# --- addresses and connecting -------------------------------------------------------------------------------


def parse_address(address: str | None) -> tuple[str, str | None, int | None]:
    """(kind, host, port): kind 'local' (start a private instance), 'gcs' (HOST:PORT) or 'client' (ray://)."""
    if address is None or address.strip() in ("", "local"):
        return "local", None, None
    a = address.strip()
    if a == "auto":
        env = os.environ.get("RAY_ADDRESS", "").strip()
        if not env or env == "auto":
            raise RayBackendError(
                "--address auto: $RAY_ADDRESS is not set; give the head's HOST:PORT (printed by `ray start --head`)"
            )
        a = env
    kind = "gcs"
    rest = a
    if a.startswith("ray://"):
        kind, rest = "client", a[len("ray://") :]
    host, sep, port_s = rest.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port_s.isdigit() or not 0 < int(port_s) < 65536:
        raise RayBackendError(f"--address {address!r}: expected HOST:PORT, ray://HOST:PORT, 'local' or 'auto'")
    return kind, host, int(port_s)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def probe(host: str, port: int, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """RayBackendError unless HOST:PORT accepts a TCP connection within `timeout` seconds."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        if isinstance(exc, socket.timeout):
            why = f"no answer within {timeout:g} s"
        raise RayBackendError(
            f"no Ray cluster reachable at {host}:{port} ({why}); start one with `ray start "
            f"--head` or use --address local"
        ) from None


def import_ray(loopback: bool) -> Any:
    """Import Ray (RayBackendError naming the extra if it is missing)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if loopback and "ray" not in sys.modules:
        os.environ.setdefault(_LOOPBACK_SWITCH, "0")
    try:
        import ray
    except ImportError:
        raise RayBackendError("the Ray backend needs Ray: pip install 'firenav[ray]'") from None
    # Ray reads the switch once, at import: a later session in this process sets it the way that session needs
    # (off for a loopback-only one, back to Linux's default for a real cluster)
    from ray._private import ray_constants

    ray_constants.ENABLE_RAY_CLUSTER = not loopback
    return ray


_SESSION: dict[str, Any] = {}
"""The process's Ray connection: address given, CPUs asked for (local), whether we started the instance."""


def connect(address: str | None = None, workers: int = 1, quiet: bool = False) -> Any:
    """Connect to (or start) Ray once per process; later calls with the same address reuse the connection.
    Returns the ray module."""
    kind, host, port = parse_address(address)
    key = (kind, host, port, workers if kind == "local" else None)
    loopback = kind == "local" or _is_loopback(host or "")
    ray = import_ray(loopback)
    if ray.is_initialized() and _SESSION.get("key") == key:
        return ray
    if kind != "local":
        assert host is not None and port is not None
        probe(host, port)  # before leaving a working connection for one that is not there
    if ray.is_initialized():
        ray.shutdown()
        _SESSION.clear()
    runtime_env = {"env_vars": dict(THREAD_VARS)}
    for var in ("NUMBA_CACHE_DIR", "FIRENAV_CERTIFIED_CACHE", "FIRENAV_PREFER_512"):
        if var in os.environ and kind == "local":  # a private instance shares this machine's caches
            runtime_env["env_vars"][var] = os.environ[var]
    try:
        if kind == "local":
            ray.init(
                address="local",
                num_cpus=int(workers),
                include_dashboard=False,
                object_store_memory=LOCAL_OBJECT_STORE_BYTES,
                runtime_env=runtime_env,
                logging_level="warning",
                configure_logging=True,
            )
        else:
            target = f"ray://{host}:{port}" if kind == "client" else f"{host}:{port}"
            ray.init(address=target, runtime_env=runtime_env, logging_level="warning", configure_logging=True)
    except RayBackendError:
        raise
    except Exception as exc:  # Ray's own errors (ConnectionError, RuntimeError, version mismatch) as one line
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RayBackendError(f"cannot connect to Ray at {address or 'local'}: {first}") from None
    _SESSION.update(key=key, started=kind == "local")
    if not quiet:
        res = ray.cluster_resources()
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        gcs = ray.get_runtime_context().gcs_address
        where = f"started a private Ray instance at {gcs}" if kind == "local" else f"connected to {address} ({gcs})"
        log(f"{where}: {len(nodes)} node(s), {int(res.get('CPU', 0))} CPUs")
    return ray


def shutdown() -> None:
    """Disconnect from Ray (and stop the private instance, if this process started one)."""
    if "ray" in sys.modules:
        import ray

        if ray.is_initialized():
            ray.shutdown()
    _SESSION.clear()


# --- the same code everywhere -------------------------------------------------------------------------------


_CODE_FP: str | None = None


def code_fingerprint() -> str:
    """sha256 of firenav's Python sources and data files, with the numpy and numba versions."""
    global _CODE_FP
    if _CODE_FP is None:
        import numba
        import numpy

        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha256(f"numpy {numpy.__version__} numba {numba.__version__}\n".encode())
        for p in sorted(root.rglob("*")):
            if p.is_file() and p.suffix in (".py", ".plan", ".json") and "__pycache__" not in p.parts:
                h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
        _CODE_FP = h.hexdigest()
    return _CODE_FP


# --- what runs in a worker ----------------------------------------------------------------------------------


_INITIALIZED: dict[Any, str] = {}
"""initializer -> key of the pool it last ran for, in this worker process."""


def _run_in_worker(
    pool_key: str,
    code_fp: str,
    initializer: Callable[..., None] | None,
    initargs: tuple,
    func: Callable[[Any], Any],
    task: Any,
) -> tuple[Any, tuple[str, int]]:
    """One task in a Ray worker: check the code, run the pool's initializer once, then func(task)."""
    if code_fingerprint() != code_fp:
        raise RayBackendError(
            f"worker pid {os.getpid()} on {socket.gethostname()} runs another firenav than the "
            f"driver (code {code_fingerprint()[:12]} vs {code_fp[:12]}); install the same version "
            "on every node"
        )
    if initializer is not None and _INITIALIZED.get(initializer) != pool_key:
        initializer(*initargs)
        _INITIALIZED[initializer] = pool_key
    return func(task), (socket.gethostname(), os.getpid())


class RayPool:
    """A `multiprocessing.Pool`-like view of a Ray cluster: imap_unordered(func, tasks), terminate(), join()."""

    def __init__(
        self,
        workers: int,
        initializer: Callable[..., None] | None = None,
        initargs: tuple = (),
        address: str | None = None,
        max_retries: int = DEFAULT_MAX_RETRIES,
        what: str = "one task",
        quiet: bool = False,
        num_cpus: float = 1.0,
    ) -> None:
        if not isinstance(max_retries, int) or max_retries < 0:
            raise RayBackendError(f"max_retries must be an int >= 0, got {max_retries!r}")
        self.ray = connect(address, workers, quiet=quiet)
        self.local = parse_address(address)[0] == "local"
        cpus = int(self.ray.cluster_resources().get("CPU", 0))
        # a cluster runs as many tasks at once as it has CPUs; --workers > 1 caps that
        slots = int(cpus // max(num_cpus, 1e-9))
        self.concurrency = max(1, min(slots, workers) if (self.local or workers > 1) else slots)
        self.num_cpus = num_cpus
        self.max_retries = max_retries
        self.what = what
        self.quiet = quiet
        self.key = uuid.uuid4().hex
        self.initializer = initializer
        self.initargs_ref = self.ray.put(tuple(initargs))
        self.remote = self.ray.remote(_run_in_worker).options(
            num_cpus=num_cpus, max_retries=max_retries, retry_exceptions=False
        )
        self.pending: dict[Any, int] = {}
        self.per_worker: Counter[tuple[str, int]] = Counter()
        self.done = 0

    def imap_unordered(self, func: Callable[[Any], Any], tasks: Iterable[Any], chunksize: int = 1) -> Iterator[Any]:
        """func(task) for every task, yielded as they finish (any order)."""
        ray = self.ray
        from ray.exceptions import RayTaskError

        tasks = list(tasks)
        # twice the concurrency in flight, so a worker finds its next task waiting (arguments already shipped)
        window = 2 * self.concurrency
        if not self.quiet:
            log(
                f"{len(tasks)} tasks, each {self.what}; up to {self.concurrency} at once, {self.num_cpus:g} CPU "
                f"each; a task whose worker dies is retried (up to {self.max_retries} times)"
            )
        fp = code_fingerprint()
        it = iter(enumerate(tasks))

        def submit() -> None:
            for i, t in it:
                ref = self.remote.remote(self.key, fp, self.initializer, self.initargs_ref, func, t)
                self.pending[ref] = i
                if len(self.pending) >= window:
                    return

        submit()
        while self.pending:
            ready, _ = ray.wait(list(self.pending), num_returns=1)
            for ref in ready:
                i = self.pending.pop(ref)
                try:
                    result, who = ray.get(ref)
                except RayTaskError as exc:
                    cause = exc.cause if getattr(exc, "cause", None) is not None else exc
                    if isinstance(cause, BenchError):
                        raise type(cause)(str(cause)) from None
                    raise
                except ray.exceptions.RayError as exc:  # worker or node lost more often than max_retries
                    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                    raise RayBackendError(f"task {i} failed after {self.max_retries} retries: {first}") from None
                self.per_worker[who] += 1
                self.done += 1
                yield result
            submit()

    def report(self) -> str:
        hosts = {h for h, _ in self.per_worker}
        top = ", ".join(f"pid {p}@{h}: {n}" for (h, p), n in self.per_worker.most_common(8))
        more = "" if len(self.per_worker) <= 8 else f", ... ({len(self.per_worker) - 8} more)"
        return f"{self.done} tasks ran on {len(self.per_worker)} worker process(es) on {len(hosts)} node(s)" + (
            f" ({top}{more})" if top else ""
        )

    def terminate(self) -> None:
        """Cancel what is still queued or running (the connection stays for later pools of this process)."""
        refs = list(self.pending)
        for ref in refs:
            try:
                self.ray.cancel(ref, force=False)
            except Exception:  # already finished or its worker gone: nothing to cancel
                pass
        if refs:  # collect the cancelled results, so Ray does not report them later as unhandled errors
            ready, _ = self.ray.wait(refs, num_returns=len(refs), timeout=10.0)
            for ref in ready:
                try:
                    self.ray.get(ref)
                except Exception:  # cancelled (or interrupted mid-kernel): expected
                    pass
        self.pending.clear()
        if not self.quiet and self.done:
            log(self.report())

    def join(self) -> None:
        pass


def ray_pool(
    workers: int,
    initializer: Callable[..., None] | None,
    initargs: tuple,
    address: str | None = None,
    what: str = "one task",
    quiet: bool = False,
) -> RayPool:
    """The Ray counterpart of `harness.worker_pool`."""
    return RayPool(workers, initializer, initargs, address=address, what=what, quiet=quiet)
