"""Terrain worlds: a one-floor `Building` (so planners, oracle and sensors run unchanged) plus terrain arrays.

Mapping onto building cells (`firenav.world.cells.CellKind`):

| terrain                                   | cell kind  | walking                    | fuel            |
|-------------------------------------------|------------|----------------------------|-----------------|
| open ground (grass, litter, brush, ...)   | FLOOR      | yes                        | its fuel model  |
| road or trail                             | FLOOR      | yes (`road` flag)          | light (verges)  |
| water, rock                               | WALL       | no                         | none            |
| dense vegetation                          | FURNITURE  | no; `jump` pushes through  | its fuel model  |
| fire break, ditch, fence                  | FURNITURE  | no; `jump` crosses it      | none            |
| safety zone (cleared ground)              | FLOOR, target | yes                     | none            |
| person to rescue                          | FLOOR, target | yes                     | its fuel model  |
| crew start point                          | FLOOR, start  | yes                     | its fuel model  |

The text format `firenav-terrain 1`::

    firenav-terrain 1
    name: ridge
    cell_m: 5.0
    layout
    A..==..~~..
    ...
    elevation            (H rows of W numbers, metres)   -- or a header `elevation_file: dem.npy|dem.png|dem.txt`
    12.0 12.5 ...
    fuel                 (H rows of W fuel symbols, or of W space-separated model codes / numbers)
    gggGGbb...           -- or a header `fuel_file: fuel.npy|fuel.png`

Layout symbols: `.` ground, `=` road or trail, `~` water, `R` rock, `V` dense vegetation, `X` fire break /
ditch / fence, `S` safety zone, `P` person to rescue, `A` crew start. Fuel symbols and codes are those
of `firenav.wildfire.fuels.FUEL_MODELS` (below); fuel files hold standard model numbers. A PNG
elevation is grey level x `elevation_scale_m` + `elevation_offset_m`. Fuel is forced to none on roads, water,
rock, fire breaks and safety zones; a missing fuel section means short grass everywhere else (roads: their
grass verges; dense vegetation: brush). Every error is a `firenav.world.plan_format.PlanError` naming file,
line and column.

Fuel rows either spell one symbol per cell (`-` non-burnable, `g` FM1 short grass, `G` FM3 tall grass, `b` FM6
brush, `t` FM8 timber litter, `h` FM9 hardwood litter) or, for any of the 53 standard models, list W tokens
separated by spaces: codes (`GR2`, `SH5`, `fm1`) or standard numbers (`102`); fuel files hold standard
numbers. `Terrain.fuel` stores standard numbers (`firenav.wildfire.fuels.FUEL_MODELS`).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from firenav.wildfire.fuels import (
    BRUSH,
    BURNABLE,
    FUEL_MODELS,
    FUEL_SYMBOLS,
    KNOWN,
    NON_BURNABLE,
    SHORT_GRASS,
    fuel_map_numbers,
    model_number,
)
from firenav.world.building import Building
from firenav.world.cells import CellKind
from firenav.world.plan_format import PlanError

if TYPE_CHECKING:
    from firenav.sensors.terrain_camera import TerrainGround

MAGIC = "firenav-terrain 1"
LAYOUT_SYMBOLS = {
    ".": "ground",
    "=": "road",
    "~": "water",
    "R": "rock",
    "V": "vegetation",
    "X": "break",
    "S": "safety",
    "P": "person",
    "A": "start",
}
_SYMBOL_LUT = np.array([FUEL_MODELS[n].symbol if n in FUEL_MODELS else "" for n in range(256)], dtype="<U1")
_CODE_LUT = np.array([FUEL_MODELS[n].code if n in FUEL_MODELS else "" for n in range(256)], dtype="<U4")


@dataclass(frozen=True, eq=False)
class Terrain:
    """A wildland world: the one-floor building the agents see plus per-cell terrain arrays [H, W]."""

    building: Building
    """kind [1, H, W]; targets are safety zones and people to rescue, starts are crew start points."""
    elevation: np.ndarray
    """float32 [H, W]: ground elevation, m."""
    fuel: np.ndarray
    """uint8 [H, W]: standard fuel model number (`FUEL_MODELS`; 0 and the NB models: non-burnable)."""
    road: np.ndarray
    """bool [H, W]: roads and trails."""
    safety: np.ndarray
    """bool [H, W]: safety-zone cells (targets that are cleared ground, not people)."""
    water: np.ndarray
    """bool [H, W]: water (impassable like rock; smoke and heat cross it)."""

    def __post_init__(self) -> None:
        h, w = self.building.height, self.building.width
        if self.building.num_floors != 1:
            raise ValueError(f"a terrain is one floor, got {self.building.num_floors}")
        for name, dtype in (
            ("elevation", np.float32),
            ("fuel", np.uint8),
            ("road", np.bool_),
            ("safety", np.bool_),
            ("water", np.bool_),
        ):
            arr = np.array(getattr(self, name), dtype=dtype, copy=True, order="C")
            if arr.shape != (h, w):
                raise ValueError(f"Terrain.{name} must have shape {(h, w)}, got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not np.isfinite(self.elevation).all():
            raise ValueError("Terrain.elevation must be finite everywhere")
        bad = ~KNOWN[self.fuel]
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise ValueError(
                f"Terrain.fuel holds {int(self.fuel[r, c])} at row {r}, column {c}: not a standard fuel model number "
                "(see firenav.wildfire.fuels.FUEL_MODELS)"
            )

    @property
    def name(self) -> str:
        return self.building.name

    @property
    def cell_m(self) -> float:
        return float(self.building.cell_m)

    @property
    def shape(self) -> tuple[int, int]:
        return self.building.height, self.building.width

    @property
    def burnable(self) -> np.ndarray:
        """bool [H, W]: cells that carry fuel (the denominator of wildfire coverage)."""
        return BURNABLE[self.fuel]

    def ground(self) -> TerrainGround:
        """Elevation and surface classes for the terrain camera (`firenav.sensors.terrain_camera`)."""
        from firenav.sensors import terrain_camera as TC

        kind = self.building.kind[0]
        surf = np.full(kind.shape, TC.SURF_GROUND, np.uint8)
        surf[self.road] = TC.SURF_ROAD
        surf[kind == CellKind.WALL] = TC.SURF_ROCK
        surf[self.water] = TC.SURF_WATER
        surf[(kind == CellKind.FURNITURE) & self.burnable] = TC.SURF_VEGETATION
        surf[(kind == CellKind.FURNITURE) & ~self.burnable] = TC.SURF_BREAK
        surf[self.safety] = TC.SURF_SAFETY
        return TC.TerrainGround(self.elevation, surf)

    def fingerprint(self) -> str:
        """sha256 of the terrain file text: a changed terrain is another benchmark run."""
        return hashlib.sha256(self.to_text().encode("utf-8")).hexdigest()

    def layout_grid(self) -> np.ndarray:
        """<U1 [H, W]: layout symbols."""
        kind = self.building.kind[0]
        g = np.full(kind.shape, ".", dtype="<U1")
        g[self.road] = "="
        g[kind == CellKind.WALL] = "R"
        g[self.water] = "~"
        g[(kind == CellKind.FURNITURE) & self.burnable] = "V"
        g[(kind == CellKind.FURNITURE) & ~self.burnable] = "X"
        for _, r, c in self.building.targets:
            g[r, c] = "S" if self.safety[r, c] else "P"
        for _, r, c in self.building.starts:
            g[r, c] = "A"
        return g

    def to_text(self) -> str:
        """The terrain in `firenav-terrain 1` format (`parse_terrain` reads it back unchanged)."""
        lines = [MAGIC, f"name: {self.name}", f"cell_m: {self.cell_m!r}"]
        lines.append("layout")
        lines += ["".join(row) for row in self.layout_grid()]
        lines.append("elevation")
        lines += [" ".join(f"{v:.2f}" for v in row) for row in self.elevation]
        lines.append("fuel")
        if (_SYMBOL_LUT[self.fuel] != "").all():
            lines += ["".join(row) for row in _SYMBOL_LUT[self.fuel]]
        else:  # a model without a one-character symbol: codes, space-separated
            lines += [" ".join(f"{v:<4}" for v in row).rstrip() for row in _CODE_LUT[self.fuel]]
        return "\n".join(lines) + "\n"

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write `to_text()` atomically."""
        from firenav.io import atomic_write_text

        atomic_write_text(Path(path), self.to_text())


# --- parsing ----------------------------------------------------------------------------------------------


def parse_terrain(text: str, source: str = "<string>", base_dir: Path | None = None) -> Terrain:
    """A Terrain from `firenav-terrain 1` text; PlanError naming source, line and column on bad input."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != MAGIC:
        raise PlanError(source, 1, 1, f"first line must be {MAGIC!r}")
    header: dict[str, str] = {}
    sections: dict[str, tuple[int, list[str]]] = {}
    current: str | None = None
    for i, raw in enumerate(lines[1:], start=2):
        line = raw.rstrip()
        if not line.strip() or line.lstrip().startswith("#!"):
            continue
        if line.strip() in ("layout", "elevation", "fuel"):
            current = line.strip()
            if current in sections:
                raise PlanError(source, i, 1, f"section {current!r} appears twice")
            sections[current] = (i + 1, [])
            continue
        if current is None:
            if ":" not in line:
                raise PlanError(
                    source, i, 1, "expected a 'key: value' header or a section line (layout, elevation, fuel)"
                )
            k, v = line.split(":", 1)
            header[k.strip()] = v.strip()
            continue
        sections[current][1].append(line)
    if "layout" not in sections:
        raise PlanError(source, None, None, "no 'layout' section")
    lay0, lay = sections["layout"]
    if not lay:
        raise PlanError(source, lay0, 1, "empty layout")
    w = len(lay[0])
    for j, row in enumerate(lay):
        if len(row) != w:
            raise PlanError(source, lay0 + j, min(len(row), w) + 1, f"layout row has {len(row)} cells, expected {w}")
        for col, ch in enumerate(row):
            if ch not in LAYOUT_SYMBOLS:
                raise PlanError(
                    source, lay0 + j, col + 1, f"unknown layout symbol {ch!r} (known: {''.join(LAYOUT_SYMBOLS)})"
                )
    h = len(lay)
    grid = np.array([list(r) for r in lay], dtype="<U1")
    try:
        cell_m = float(header.get("cell_m", "5.0"))
    except ValueError:
        raise PlanError(
            source, _header_line(lines, "cell_m"), 1, f"cell_m must be a number, got {header['cell_m']!r}"
        ) from None
    if not cell_m > 0:
        raise PlanError(source, _header_line(lines, "cell_m"), 1, f"cell_m must be > 0, got {cell_m}")
    base = base_dir if base_dir is not None else Path(".")
    elevation = _read_elevation(source, lines, header, sections, (h, w), base)
    fuel = _read_fuel(source, lines, header, sections, (h, w), base)
    return terrain_from_grids(
        grid,
        elevation,
        fuel,
        cell_m=cell_m,
        name=header.get("name", Path(source).stem),
        header=header,
        source=source,
        first_line=lay0,
    )


def _header_line(lines: list[str], key: str) -> int | None:
    for i, ln in enumerate(lines, start=1):
        if ln.split(":", 1)[0].strip() == key:
            return i
    return None


def _read_elevation(source, lines, header, sections, shape, base) -> np.ndarray:
    h, w = shape
    if "elevation" in sections and "elevation_file" in header:
        raise PlanError(
            source, _header_line(lines, "elevation_file"), 1, "give elevation as a section or a file, not both"
        )
    if "elevation" in sections:
        l0, rows = sections["elevation"]
        if len(rows) != h:
            raise PlanError(source, l0, 1, f"elevation has {len(rows)} rows, layout has {h}")
        out = np.empty(shape, np.float32)
        for j, row in enumerate(rows):
            vals = row.split()
            if len(vals) != w:
                raise PlanError(source, l0 + j, 1, f"elevation row has {len(vals)} values, expected {w}")
            for c, v in enumerate(vals):
                try:
                    out[j, c] = float(v)
                except ValueError:
                    col = row.find(v) + 1
                    raise PlanError(source, l0 + j, col, f"elevation {v!r} is not a number") from None
                if not np.isfinite(out[j, c]):
                    raise PlanError(source, l0 + j, row.find(v) + 1, f"elevation {v!r} is not finite")
        return out
    if "elevation_file" in header:
        ln = _header_line(lines, "elevation_file")
        path = base / header["elevation_file"]
        arr = _load_array(source, ln, path)
        if arr.ndim == 3:  # RGB(A) PNG: use the first channel
            arr = arr[..., 0]
        if path.suffix.lower() == ".png":
            try:
                scale = float(header.get("elevation_scale_m", "1.0"))
                offset = float(header.get("elevation_offset_m", "0.0"))
            except ValueError:
                raise PlanError(source, ln, 1, "elevation_scale_m and elevation_offset_m must be numbers") from None
            arr = arr.astype(np.float64) * scale + offset
        if arr.shape != shape:
            raise PlanError(source, ln, 1, f"{path.name}: elevation has shape {arr.shape}, layout is {shape}")
        arr = arr.astype(np.float32)
        if not np.isfinite(arr).all():
            r, c = np.argwhere(~np.isfinite(arr))[0]
            raise PlanError(source, ln, 1, f"{path.name}: elevation at row {r}, column {c} is not finite")
        return arr
    return np.zeros(shape, np.float32)


def _read_fuel(source, lines, header, sections, shape, base) -> np.ndarray | None:
    h, w = shape
    if "fuel" in sections and "fuel_file" in header:
        raise PlanError(source, _header_line(lines, "fuel_file"), 1, "give fuel as a section or a file, not both")
    if "fuel" in sections:
        l0, rows = sections["fuel"]
        if len(rows) != h:
            raise PlanError(source, l0, 1, f"fuel has {len(rows)} rows, layout has {h}")
        out = np.empty(shape, np.uint8)
        for j, row in enumerate(rows):
            if " " in row.strip() or (w == 1 and len(row.strip()) > 1):
                toks = row.split()  # codes or numbers
                if len(toks) != w:
                    raise PlanError(source, l0 + j, 1, f"fuel row has {len(toks)} models, expected {w}")
                col = 0
                for c, tok in enumerate(toks):
                    col = row.index(tok, col)
                    try:
                        out[j, c] = model_number(tok)
                    except ValueError as e:
                        raise PlanError(source, l0 + j, col + 1, str(e)) from None
                    col += len(tok)
                continue
            if len(row) != w:
                raise PlanError(source, l0 + j, min(len(row), w) + 1, f"fuel row has {len(row)} cells, expected {w}")
            for c, ch in enumerate(row):
                if ch not in FUEL_SYMBOLS:
                    raise PlanError(
                        source,
                        l0 + j,
                        c + 1,
                        f"unknown fuel symbol {ch!r} (known: {''.join(FUEL_SYMBOLS)}; or give the row as W "
                        "space-separated model codes such as GR2, or standard numbers)",
                    )
                out[j, c] = FUEL_SYMBOLS[ch]
        return out
    if "fuel_file" in header:
        ln = _header_line(lines, "fuel_file")
        path = base / header["fuel_file"]
        arr = _load_array(source, ln, path)
        if arr.ndim == 3:
            arr = arr[..., 0]
        if arr.shape != shape:
            raise PlanError(source, ln, 1, f"{path.name}: fuel has shape {arr.shape}, layout is {shape}")
        out = np.empty(shape, np.uint8)
        for code in np.unique(arr):
            if int(code) != code or int(code) not in FUEL_MODELS:
                r, c = np.argwhere(arr == code)[0]
                raise PlanError(
                    source,
                    ln,
                    1,
                    f"{path.name}: fuel model {code.item()!r} at row {r}, column {c} is not a standard fuel model "
                    "number (1-13 Anderson, 101-204 Scott & Burgan, 0 / 91-99 non-burnable)",
                )
            out[arr == code] = int(code)
        return out
    return None


def _load_array(source: str, line: int | None, path: Path) -> np.ndarray:
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            return np.load(path, allow_pickle=False)  # never unpickle a data file
        if suffix == ".png":
            import imageio.v3 as iio

            return np.asarray(iio.imread(path))
        if suffix in (".txt", ".csv", ".asc"):
            return np.loadtxt(path, delimiter="," if suffix == ".csv" else None, ndmin=2)
    except (OSError, ValueError) as exc:
        raise PlanError(source, line, 1, f"cannot read {path}: {exc}") from None
    raise PlanError(source, line, 1, f"{path.name}: unsupported array file (use .npy, .png, .txt or .csv)")


def terrain_from_grids(
    layout: np.ndarray,
    elevation: np.ndarray,
    fuel: np.ndarray | None,
    *,
    cell_m: float,
    name: str,
    header: dict[str, str] | None = None,
    source: str = "<grids>",
    first_line: int | None = None,
) -> Terrain:
    """A Terrain from a layout symbol grid [H, W], elevation [H, W] and fuel model numbers [H, W] (None: defaults)."""
    layout = np.asarray(layout, dtype="<U1")
    h, w = layout.shape
    kind = np.full((h, w), CellKind.FLOOR, np.uint8)
    kind[np.isin(layout, ["~", "R"])] = CellKind.WALL
    kind[np.isin(layout, ["V", "X"])] = CellKind.FURNITURE
    default_fuel = fuel is None
    if fuel is None:
        fuel = np.full((h, w), SHORT_GRASS, np.uint8)
        fuel[layout == "V"] = BRUSH
    try:
        fuel = fuel_map_numbers(fuel, (h, w), "fuel")
    except (ValueError, TypeError) as e:
        raise PlanError(source, first_line, None, str(e)) from None
    if "V" in layout:
        bad = (layout == "V") & ~BURNABLE[fuel]
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise PlanError(
                source,
                None if first_line is None else first_line + int(r),
                int(c) + 1,
                "dense vegetation 'V' needs a fuel model (the fuel grid says non-burnable)",
            )
    road = layout == "="
    if default_fuel:
        fuel[road] = SHORT_GRASS  # verges and the grass strip: light fuel that a running fire crosses
    fuel[np.isin(layout, ["~", "R", "X", "S"])] = NON_BURNABLE
    safety = layout == "S"
    targets = np.argwhere(np.isin(layout, ["S", "P"]))
    starts = np.argwhere(layout == "A")
    hdr = dict(header or {})
    hdr.pop("name", None)
    hdr.pop("cell_m", None)
    for k in ("elevation_file", "fuel_file", "elevation_scale_m", "elevation_offset_m"):
        hdr.pop(k, None)
    bld = Building(
        kind=kind[None],
        targets=np.c_[np.zeros(len(targets), int), targets],
        starts=np.c_[np.zeros(len(starts), int), starts],
        cell_m=float(cell_m),
        name=name,
        header=hdr,
    )
    if len(bld.targets) == 0:
        raise PlanError(source, first_line, None, "terrain has no safety zone 'S' or person 'P' (the target)")
    if len(bld.starts) == 0:
        raise PlanError(source, first_line, None, "terrain has no crew start 'A'")
    from firenav.world.geodesic import UNREACHABLE, distance_field

    d = distance_field(bld.kind, bld.starts)
    unreachable = [tuple(int(x) for x in t) for t in bld.targets if d[tuple(t)] >= UNREACHABLE]
    if len(unreachable) == len(bld.targets):
        _, r, c = unreachable[0]
        raise PlanError(
            source, None if first_line is None else first_line + r, c + 1, "no target is reachable from any crew start"
        )
    return Terrain(bld, elevation, fuel, road, safety, layout == "~")


def load_terrain(path: str | os.PathLike[str]) -> Terrain:
    """Read a `firenav-terrain 1` file (array files it names are relative to it)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise PlanError(str(p), None, None, f"cannot read terrain file: {exc}") from None
    except UnicodeDecodeError as exc:
        raise PlanError(str(p), None, None, f"terrain file is not UTF-8 text: {exc}") from None
    return parse_terrain(text, source=str(p), base_dir=p.parent)
