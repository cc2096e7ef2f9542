"""Atomic file writes, the one home of temp-file-then-rename: a reader never sees a half-written checkpoint,
result, picture or dataset, and an interrupted write leaves the old file in place.

- `atomic_write_bytes` / `atomic_write_text` / `atomic_write_json`: the whole content at once;
- `atomic_open(path, "w" | "wb")`: a file handle (for writers that stream, e.g. `fig.savefig(fh)`, csv);
- `atomic_path(path)`: a temporary path beside `path` with the same suffix, for APIs that insist on a file
  name (`np.savez`, `safetensors.save_file`, video encoders), renamed over `path` when the block succeeds;
- `atomic_dir(path)`: a temporary folder that replaces the folder `path` when the block succeeds (snapshots
  of several files); `read_atomic_dir(path)` finds it again even if a swap was interrupted.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

__all__ = [
    "JSONDepthError",
    "MAX_JSON_DEPTH",
    "atomic_dir",
    "atomic_open",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_json_depth",
    "loads_bounded",
    "read_atomic_dir",
]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, fsync: bool = True) -> Iterator[Path]:
    """A temporary path in `path`'s folder ending in the same suffix; on success it is fsynced and renamed over
    `path`, on any error removed. Parent folders are created."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    # mkstemp makes the file private (0600); give the result the permissions a plain open() would, again after
    # the writer ran, since some (safetensors' save_file) replace the file with a private one of their own
    mode = 0o666 & ~_umask()
    os.chmod(tmp, mode)
    try:
        yield Path(tmp)
        os.chmod(tmp, mode)
        if fsync:
            _fsync(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """`open(path, mode)` on a temporary file that replaces `path` when the block succeeds. Text modes default
    to UTF-8 with '\\n' line ends."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open mode must be 'w' or 'wb', got {mode!r}")
    if mode == "w":
        kwargs.setdefault("encoding", "utf-8")
        kwargs.setdefault("newline", "\n")
    with atomic_path(path, fsync=False) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write `data` to a temporary file beside `path`, fsync it, then rename it over `path`."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """`atomic_write_bytes` of `text` in UTF-8 (line ends as given)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike[str], obj: Any, **dumps_kwargs: Any) -> Path:
    """`obj` as indented JSON plus a final newline (keyword arguments go to `json.dumps`)."""
    dumps_kwargs.setdefault("indent", 2)
    return atomic_write_text(path, json.dumps(obj, **dumps_kwargs) + "\n")


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A fresh folder `PATH.tmp` to fill; when the block succeeds it replaces the folder `path` in two renames
    (old -> `PATH.old`, new -> `PATH`), then the old one is removed. On an error the new folder is removed and
    `path` is untouched. A crash between the two renames leaves `PATH.old` complete: `read_atomic_dir` uses it."""
    final = Path(path)
    tmp, old = final.with_name(final.name + ".tmp"), final.with_name(final.name + ".old")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def read_atomic_dir(path: str | os.PathLike[str]) -> Path | None:
    """The folder an `atomic_dir(path)` wrote: `path`, or `PATH.old` when a swap was cut between its renames;
    None when neither exists."""
    final = Path(path)
    old = final.with_name(final.name + ".old")
    if final.is_dir():
        return final
    return old if old.is_dir() else None


# --- untrusted JSON ----------------------------------------------------------------------------------------------

#: deepest nesting accepted from a stream or a socket: the messages themselves nest 4 levels at most, and Python's
#: json module recurses once per level (a 6 KB line of `[[[...` raised RecursionError and ended a whole stream)
MAX_JSON_DEPTH = 32

_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


class JSONDepthError(ValueError):
    """JSON nested deeper than allowed (or with brackets that never close)."""


def check_json_depth(text: str, max_depth: int = MAX_JSON_DEPTH) -> None:
    """JSONDepthError if `text` nests arrays/objects deeper than `max_depth`, without parsing it.

    Strings are dropped first (brackets inside them do not count), then everything but brackets; each pass
    removes the innermost empty pairs, so the passes needed are the nesting depth (at most `max_depth` + 1 passes,
    each a C-speed regex or replace over the remaining brackets)."""
    s = _NOT_BRACKET.sub("", _JSON_STRING.sub("", text))
    for passes in range(max_depth):
        if not s:
            return
        t = s.replace("[]", "").replace("{}", "")
        if t == s:
            # unbalanced, so not JSON: the parser gets at most `passes` levels deep in the pairs already removed
            # plus one per bracket still open; shallow enough, json.loads reports the error with its column
            if passes + s.count("[") + s.count("{") <= max_depth:
                return
            raise JSONDepthError(f"nested deeper than {max_depth} levels, with brackets that never close")
        s = t
    if s:
        raise JSONDepthError(f"nested deeper than {max_depth} levels")


def loads_bounded(text: str, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """json.loads for untrusted input: JSONDepthError (a ValueError) past `max_depth` levels of nesting, and
    json.JSONDecodeError for text that is not JSON, never RecursionError."""
    check_json_depth(text, max_depth)
    return json.loads(text)
