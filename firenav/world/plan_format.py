"""The `firenav-plan 1` text format: parse and load floor plans into `Building` objects.

Layout of a plan file::

    firenav-plan 1
    name: tiny-house
    cell_m: 1.0
    floor 0
    #######
    #A..^.#
    #.F.D.T
    #######
    floor 1
    ...

Header lines are `key: value` (kept in order in `Building.header`; `name` and `cell_m` are special). Each
floor starts with a `floor N` line, N = 0, 1, 2, ... in order; every floor has the same height and width.
Syntax errors are detected here, semantic ones (stairs pairing, markers, reachability) by
`firenav.world.validate.validate_building`, which this module calls with the text's line numbers.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np

from firenav.world.building import Building, _fmt_float
from firenav.world.cells import START_SYMBOL, SYMBOL_TO_KIND, TARGET_SYMBOL
from firenav.world.plan_errors import _FLOOR_RE, PlanError  # noqa: F401  (PlanError: re-exported)
from firenav.world.validate import validate_building

MAGIC = "firenav-plan 1"
LEGEND = "# . D F ^ v E T A W"

_LEGEND_SET = frozenset(SYMBOL_TO_KIND)
_MAGIC_RE = re.compile(r"^firenav-plan\s+(\S+)\s*$")

# symbol -> kind code, for vectorised grid decoding (index by ord(ch) for ASCII)
_LUT = np.full(128, 255, dtype=np.uint8)
for _sym, _kind in SYMBOL_TO_KIND.items():
    _LUT[ord(_sym)] = int(_kind)


def _is_grid_like(line: str) -> bool:
    return bool(line) and all(ch in SYMBOL_TO_KIND for ch in line)


def parse_plan(text: str, source: str = "<string>") -> Building:
    """Parse plan `text` into a validated `Building`; raise `PlanError` naming `source`, line and column."""
    src = str(source)
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in text.split("\n")]
    while lines and lines[-1].strip() == "":
        lines.pop()
    if not lines:
        raise PlanError(src, 1, None, f"empty plan: expected first line {MAGIC!r}")

    # --- magic -----------------------------------------------------------------------------------
    m = _MAGIC_RE.match(lines[0].strip())
    if m is None:
        raise PlanError(src, 1, None, f"bad first line {lines[0][:40]!r}: expected {MAGIC!r}")
    if m.group(1) != "1":
        raise PlanError(src, 1, None, f"unsupported plan version {m.group(1)!r}: expected {MAGIC!r}")

    # --- header ----------------------------------------------------------------------------------
    header: dict[str, str] = {}
    i = 1
    n = len(lines)
    while i < n:
        raw = lines[i]
        s = raw.strip()
        if s == "":
            i += 1
            continue
        if _FLOOR_RE.match(s):
            break
        if ":" not in raw:
            if _is_grid_like(s):
                raise PlanError(src, i + 1, None, "grid row before any floor line: expected 'floor 0'")
            raise PlanError(src, i + 1, None, f"bad header line {s[:40]!r}: expected 'key: value' or 'floor 0'")
        key, value = raw.split(":", 1)
        key, value = key.strip(), value.strip()
        if not key:
            raise PlanError(src, i + 1, 1, "bad header line: empty key before ':'")
        if key in header:
            raise PlanError(src, i + 1, 1, f"duplicate header key {key!r}")
        if key == "cell_m":
            after = raw.split(":", 1)[1]
            col = raw.index(":") + 2 + (len(after) - len(after.lstrip()))
            try:
                cell_m = float(value)
            except ValueError:
                raise PlanError(src, i + 1, col, f"bad cell_m {value!r}: expected a positive number") from None
            if not math.isfinite(cell_m) or cell_m <= 0:
                raise PlanError(src, i + 1, col, f"bad cell_m {value!r}: expected a positive number")
            value = _fmt_float(cell_m)
        header[key] = value
        i += 1
    if i >= n:
        raise PlanError(src, n, None, "missing floor line: expected 'floor 0' before the first grid")

    # --- floors ----------------------------------------------------------------------------------
    floors: list[list[str]] = []
    floor_lines: list[int] = []  # 1-based line of each `floor N`
    row_lines: list[list[int]] = []  # 1-based line of each grid row
    while i < n:
        s = lines[i].strip()
        fm = _FLOOR_RE.match(s)
        if fm is None:  # only reachable after a floor's trailing blank lines
            raise PlanError(src, i + 1, None, "blank line inside a floor grid")
        num = fm.group(1)
        expected = len(floors)
        if num is None or not num.isdigit():
            raise PlanError(src, i + 1, None, f"bad floor line {s!r}: expected 'floor {expected}'")
        if int(num) != expected:
            raise PlanError(
                src, i + 1, None, f"floor numbers out of order: expected 'floor {expected}', got 'floor {num}'"
            )
        floor_lines.append(i + 1)
        i += 1
        rows: list[str] = []
        rl: list[int] = []
        while i < n and not _FLOOR_RE.match(lines[i].strip()):
            if lines[i].strip() == "":
                j = i
                while j < n and lines[j].strip() == "":
                    j += 1
                if j < n and not _FLOOR_RE.match(lines[j].strip()):
                    raise PlanError(src, i + 1, None, f"blank line inside the grid of floor {expected}")
                i = j
                break
            rows.append(lines[i])
            rl.append(i + 1)
            i += 1
        if not rows:
            raise PlanError(src, floor_lines[-1], None, f"empty floor {expected}: no grid rows after 'floor {num}'")
        floors.append(rows)
        row_lines.append(rl)

    # --- grids: symbols, shape -------------------------------------------------------------------
    h0, w0 = len(floors[0]), len(floors[0][0])
    for f, rows in enumerate(floors):
        width = len(rows[0])
        for r, row in enumerate(rows):
            if not _LEGEND_SET.issuperset(row):
                c = next(c for c, ch in enumerate(row) if ch not in _LEGEND_SET)
                raise PlanError(src, row_lines[f][r], c + 1, f"unknown symbol {row[c]!r} (legend: {LEGEND})")
            if len(row) != width:
                raise PlanError(
                    src,
                    row_lines[f][r],
                    min(len(row), width) + 1,
                    f"ragged row: floor {f} row {r} has width {len(row)}, but the floor's first row has {width}",
                )
        if len(rows) != h0 or width != w0:
            raise PlanError(
                src,
                floor_lines[f],
                None,
                f"floor {f} is {len(rows)}x{width} (height x width) but floor 0 is {h0}x{w0}: "
                "all floors must have the same size",
            )

    chars = np.array([[list(row) for row in rows] for rows in floors], dtype="<U1")
    codes = chars.view(np.uint32).reshape(chars.shape)
    kind = _LUT[codes]
    targets = np.argwhere(chars == TARGET_SYMBOL).astype(np.int32)
    starts = np.argwhere(chars == START_SYMBOL).astype(np.int32)

    name = header.get("name") or (Path(src).stem if src.endswith(".plan") else "building")
    header["name"] = name
    cell_m = float(header.get("cell_m", "1.0"))
    header.setdefault("cell_m", _fmt_float(cell_m))
    building = Building(kind=kind, targets=targets, starts=starts, cell_m=cell_m, name=name, header=header)

    validate_building(building, source=src, row_lines=row_lines, floor_lines=floor_lines)
    return building


def load_plan(path: str | os.PathLike[str]) -> Building:
    """Read and parse the plan file at `path`; a missing or unreadable file raises `PlanError`."""
    p = os.fspath(path)
    try:
        with open(p, encoding="utf-8", newline="") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise PlanError(p, None, None, "no such plan file") from None
    except IsADirectoryError:
        raise PlanError(p, None, None, "is a directory, not a plan file") from None
    except UnicodeDecodeError as exc:
        raise PlanError(p, None, None, f"not a UTF-8 text file ({exc.reason})") from None
    except OSError as exc:
        raise PlanError(p, None, None, f"cannot read plan file: {exc.strerror or exc}") from None
    return parse_plan(text, source=p)
