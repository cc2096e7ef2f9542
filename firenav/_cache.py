"""A numba cache folder keyed by the package's source, so an edited kernel never runs stale callees.

Numba invalidates a cached function when its own file changes, not when a function it calls from another
file does. Keying the whole cache on a hash of every source file of the package closes that hole.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def source_hash() -> str:
    """Hash of every package source file that uses numba (the only ones whose edits matter here)."""
    h = hashlib.sha1()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        data = path.read_bytes()
        if b"numba" in data:
            h.update(str(path.relative_to(root)).encode())
            h.update(data)
    return h.hexdigest()[:16]


def _prune(base: Path, keep: int = 4, min_age_s: float = 86400.0) -> None:
    """Drop all but the `keep` most recently used cache folders, never one used in the last `min_age_s`: another
    process (a checkout of other sources, a worker) may be loading from it or writing to it right now (numba's
    cache writer crashed with FileNotFoundError when its folder was pruned under it)."""
    import shutil
    import time

    try:
        folders = sorted((p for p in base.iterdir() if p.is_dir()), key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    now = time.time()
    for old in folders[keep:]:
        try:
            if now - old.stat().st_mtime < min_age_s:
                continue
        except OSError:
            continue
        shutil.rmtree(old, ignore_errors=True)


def configure_numba_cache() -> None:
    """Point numba's cache at ~/.cache/firenav/numba/<source hash> unless NUMBA_CACHE_DIR is set."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "firenav" / "numba"
    folder = base / source_hash()
    try:
        fresh = not folder.exists()
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)
        if fresh:
            _prune(base)
    except OSError:  # read-only home: numba falls back to __pycache__
        return
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    try:
        import sys

        if "numba" in sys.modules:  # numba already imported: its config has been read
            import numba.core.config as cfg

            cfg.CACHE_DIR = str(folder)
    except ImportError:
        pass


def configure_numba_vector_width() -> None:
    """On CPUs with AVX-512, let numba's LLVM vectorise with 512-bit registers.

    LLVM's default tuning for AVX-512 cores prefers 256-bit vectors; the fire kernel's dense passes
    (float32, branch-free) measured about 10 % faster with 512-bit ones. Vector width never changes a result
    here: the kernels are compiled without fast-math, so no floating-point reduction is reordered. Skipped
    when NUMBA_CPU_FEATURES is already set, or with FIRENAV_PREFER_512=0.
    """
    if os.environ.get("NUMBA_CPU_FEATURES") or os.environ.get("FIRENAV_PREFER_512", "1") == "0":
        return
    try:
        import llvmlite.binding as ll

        features = ll.get_host_cpu_features()
        if not features.get("avx512f"):
            return
        flat = features.flatten() + ",-prefer-256-bit"
    except Exception:  # an llvmlite without host feature queries: keep numba's defaults
        return
    os.environ["NUMBA_CPU_FEATURES"] = flat
    import sys

    if "numba" in sys.modules:  # config already read; it applies if nothing has been compiled yet
        import numba.core.config as cfg

        cfg.CPU_FEATURES = flat


def configure_omp_wait_policy() -> None:
    """Idle OpenMP workers sleep instead of spinning (OMP_WAIT_POLICY=PASSIVE), unless the user chose.

    Numba's OpenMP threading layer leaves its workers spinning after every parallel kernel; on a machine with few
    cores they then starve whatever runs next on the calling thread. Measured on the 2-core machine under load 14
    (docs/PERFORMANCE.md): a PPO network forward between vector-env steps took 615 ms spinning, 26.5 ms passive
    (12.9 ms alone), and the env step itself 19.7 ms -> 15.6 ms. Must run before numba or torch load libgomp."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
