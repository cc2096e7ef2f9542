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


def _prune(base: Path, keep: int = 4) -> None:
    """Drop all but the `keep` most recently used cache folders."""
    import shutil

    try:
        folders = sorted((p for p in base.iterdir() if p.is_dir()), key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for old in folders[keep:]:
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
