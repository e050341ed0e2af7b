"""World and palette files: the JSON world, point CSVs, the JSON palette (atomic saves, validated loads).

JSON world (``"format": "smartshapes.world"``)::

    {"format": "smartshapes.world", "version": 1,
     "extent": [xmin, xmax, ymin, ymax],
     "types": ["house", "tree", "rock"],                 # low to high: the synthesis order
     "elements": [{"type": "tree", "x": 1.0, "y": 2.0,    # required
                   "angle": 0.3, "radius": 0.5, "mark": 12.0, "id": 7}, ...],   # optional
     "graphs": [{"type": "river", "points": [[x, y], ...], "closed": false}],
     "maps": [{"name": "elevation", "extent": [xmin, xmax, ymin, ymax],
               "values": [[...row north...], ..., [...row south...]]}   # or "file": "dem.asc"
     ]}

``types`` may be omitted (the order of first appearance is used); an element whose type is not
listed is an error. A map's ``file`` is relative to the JSON file and read with
:func:`smartshapes.core.io.load_heightmap`.

Point CSV: columns ``x,y[,type][,mark]`` (a header line names them; extra columns are ignored);
``#`` lines are comments, and a ``# window: xmin,xmax,ymin,ymax`` comment gives the extent (the
format of ``shared/data/points``); without it the extent is the points' bounding box. Rows
without a type get the type ``point``. Line-segment CSVs ``x1,y1,x2,y2`` (``copper_lines.csv``)
load as graphs with :func:`load_segments_csv`.

Palette (``"format": "smartshapes.palette"``): a list of colors (see :class:`Color.to_dict`).

Importing this module registers both JSON formats in ``smartshapes.core.io.JSON_DESCRIBERS``, so
``smartshapes info world.json`` summarises them.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.core import io as core_io
from smartshapes.core.heightmap import Heightmap
from smartshapes.core.validate import COORD, guarded
from smartshapes.errors import BadFile, BadInput, SmartShapesError
from smartshapes.worldbrush.color import Palette
from smartshapes.worldbrush.world import DEFAULT_TYPE, Graph, World, as_extent

__all__ = [
    "WORLD_FORMAT",
    "PALETTE_FORMAT",
    "load_world",
    "save_world",
    "world_to_dict",
    "world_from_dict",
    "read_points_csv",
    "load_segments_csv",
    "load_palette",
    "save_palette",
    "load_or_new_palette",
]

WORLD_FORMAT = "smartshapes.world"
PALETTE_FORMAT = "smartshapes.palette"
WORLD_SUFFIXES = (".json", ".csv")

PathLike = str | os.PathLike[str]


# =============================================================================================
# JSON world
# =============================================================================================


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def world_to_dict(world: World) -> dict:
    """The JSON-able form of a world (maps inline, rows north first)."""
    elements = []
    types = world.types
    xy, kind, ids = world.xy, world.kind, world.ids
    assert ids is not None  # by construction: World.__post_init__ fills in the ids
    has = {k: np.isfinite(getattr(world, k)) for k in ("angle", "radius", "mark")}
    for i in range(len(world)):
        e: dict[str, Any] = {"type": types[kind[i]], "x": float(xy[i, 0]), "y": float(xy[i, 1])}
        for k in ("angle", "radius", "mark"):
            if has[k][i]:
                e[k] = float(getattr(world, k)[i])
        e["id"] = int(ids[i])
        elements.append(e)
    maps = []
    for name, hm in world.maps.items():
        maps.append({"name": name, "extent": list(hm.extent), "values": [[_num(v) for v in row] for row in hm.z]})
    return {
        "format": WORLD_FORMAT,
        "version": 1,
        "extent": list(world.extent),
        "types": list(types),
        "elements": elements,
        "graphs": [{"type": g.type, "points": g.points.tolist(), "closed": g.closed} for g in world.graphs],
        "maps": maps,
    }


def _map_from(d: dict, where: str, base: Path | None) -> tuple[str, Heightmap]:
    if not isinstance(d, dict) or "name" not in d:
        raise BadInput(f"{where}: a map needs a 'name' and either 'values' or 'file'")
    name = str(d["name"])
    if "file" in d:
        p = Path(d["file"])
        if base is not None and not p.is_absolute():
            p = base / p
        hm = core_io.load_heightmap(p)
        return name, hm
    if "values" not in d or "extent" not in d:
        raise BadInput(f"{where}: map {name!r} needs 'values' (rows north first) and 'extent', or 'file'")
    try:
        z = np.array([[np.nan if v is None else float(v) for v in row] for row in d["values"]], dtype=np.float64)
    except (TypeError, ValueError):
        raise BadInput(f"{where}: map {name!r} values must be a list of rows of numbers") from None
    if z.ndim != 2:
        raise BadInput(f"{where}: map {name!r} values must be a rectangular list of rows")
    x0, x1, y0, y1 = as_extent(d["extent"], f"{where}: map {name!r} extent")
    rows, cols = z.shape
    return name, Heightmap(z, ((x1 - x0) / cols, (y1 - y0) / rows), (x0, y0), source=f"{where}: map {name}")


def world_from_dict(obj: Any, *, where: str = "world", base: Path | None = None) -> World:
    """A world from its JSON form (BadInput naming the element or field at fault)."""
    if not isinstance(obj, dict):
        raise BadInput(f"{where}: a world JSON file holds an object with extent, types, elements")
    fmt = obj.get("format", WORLD_FORMAT)
    if fmt != WORLD_FORMAT:
        raise BadInput(f"{where}: format is {fmt!r}, not {WORLD_FORMAT!r}")
    if "extent" not in obj:
        raise BadInput(f"{where}: missing 'extent' [xmin, xmax, ymin, ymax]")
    extent = as_extent(obj["extent"], f"{where}: extent")
    elements = obj.get("elements", [])
    if not isinstance(elements, list):
        raise BadInput(f"{where}: 'elements' must be a list of {{type, x, y}} objects")
    declared = obj.get("types")
    types: list[str] = [str(t) for t in declared] if declared is not None else []
    n = len(elements)
    xy = np.empty((n, 2))
    kind = np.empty(n, dtype=np.int32)
    cols = {k: np.full(n, np.nan) for k in ("angle", "radius", "mark")}
    ids = np.empty(n, dtype=np.int64)
    have_ids = True
    index = {t: i for i, t in enumerate(types)}
    for i, e in enumerate(elements):
        if not isinstance(e, dict):
            raise BadInput(f"{where}: element {i} is not an object with type, x, y")
        t = str(e.get("type", DEFAULT_TYPE))
        if t not in index:
            if declared is not None:
                raise BadInput(f"{where}: element {i} has type {t!r}, which is not in 'types' ({', '.join(types)}); add it there")
            index[t] = len(types)
            types.append(t)
        kind[i] = index[t]
        try:
            xy[i, 0] = float(e["x"])
            xy[i, 1] = float(e["y"])
            for k in cols:
                if e.get(k) is not None:
                    cols[k][i] = float(e[k])
        except KeyError as k:
            raise BadInput(f"{where}: element {i} has no {k.args[0]!r} coordinate") from None
        except (TypeError, ValueError, OverflowError):
            raise BadInput(f"{where}: element {i} has a non-numeric x, y, angle, radius or mark") from None
        if not (math.isfinite(xy[i, 0]) and math.isfinite(xy[i, 1])):
            raise BadInput(f"{where}: element {i} has a non-finite position ({xy[i].tolist()})")
        if "id" in e and have_ids:
            try:
                ids[i] = int(e["id"])
            except (TypeError, ValueError, OverflowError):
                raise BadInput(f"{where}: element {i} has an id that is not an integer of at most 18 digits") from None
        else:
            have_ids = False
    graphs = []
    for gi, gd in enumerate(obj.get("graphs", []) or []):
        if not isinstance(gd, dict) or "points" not in gd:
            raise BadInput(f"{where}: graph {gi} needs 'type' and 'points' [[x, y], ...]")
        try:
            graphs.append(Graph(str(gd.get("type", "graph")), np.asarray(gd["points"], dtype=np.float64), bool(gd.get("closed", False))))
        except (TypeError, ValueError):
            raise BadInput(f"{where}: graph {gi} points must be a list of [x, y] numbers") from None
        except BadInput as exc:
            raise BadInput(f"{where}: graph {gi}: {exc}") from None
    maps = dict(_map_from(m, f"{where}: map {mi}", base) for mi, m in enumerate(obj.get("maps", []) or []))
    try:
        return World(extent, types, xy, kind, cols["angle"], cols["radius"], cols["mark"], ids if have_ids else None, graphs, maps)
    except BadInput as exc:
        raise BadInput(f"{where}: {exc}") from None


# =============================================================================================
# CSV
# =============================================================================================


def _csv_lines(p: Path) -> list[str]:
    try:
        return p.read_text(encoding="utf-8-sig").splitlines()
    except UnicodeDecodeError as e:
        raise BadFile(p, f"is not UTF-8 text (byte {e.start})", "save it as a UTF-8 CSV") from None


def _window(lines: list[str], p: Path) -> tuple[float, float, float, float] | None:
    for ln, line in enumerate(lines, 1):
        s = line.strip()
        if s.startswith("#") and s[1:].strip().lower().startswith("window:"):
            tok = s[1:].strip()[len("window:") :].strip().split()
            if not tok:
                raise BadFile(p, f"line {ln}: '# window:' has no values", "write '# window: xmin,xmax,ymin,ymax'")
            try:
                return as_extent(tok[0].split(","), f"line {ln} window")
            except BadInput:  # its message quotes the values: not repeated
                raise BadFile(
                    p, f"line {ln}: '# window:' must be four finite numbers with xmin < xmax and ymin < ymax", "write '# window: xmin,xmax,ymin,ymax'"
                ) from None
    return None


def _csv_rows(p: Path, lines: list[str]) -> tuple[list[str], list[tuple[int, list[str]]]]:
    body = [(ln, line) for ln, line in enumerate(lines, 1) if line.strip() and not line.lstrip().startswith("#")]
    if not body:
        raise BadFile(p, "has no header line and no rows", "a point CSV starts with a header such as 'x,y,type'")
    try:
        header = [h.strip().lower() for h in next(csv.reader([body[0][1]]))]
        rows = [(ln, r) for (ln, r) in zip((b[0] for b in body[1:]), csv.reader(b[1] for b in body[1:]))]
    except csv.Error:  # NUL bytes, a field over csv.field_size_limit(), ...
        raise BadFile(p, "is not a CSV file the csv module can read (NUL bytes or a huge field)", "save it as a plain-text CSV") from None
    return header, rows


def read_points_csv(path: PathLike) -> World:
    """A world from a point CSV (``x,y[,type][,mark]``, ``# window:`` extent); see the module docstring."""
    p = core_io.check_input_file(path, formats=(".csv",), what="point CSV")
    lines = _csv_lines(p)
    window = _window(lines, p)
    header, rows = _csv_rows(p, lines)
    if "x" not in header or "y" not in header:
        raise BadFile(p, "the header line has no 'x' and 'y' columns", "a point CSV starts with a header such as 'x,y,type'")
    ix, iy = header.index("x"), header.index("y")
    it = header.index("type") if "type" in header else None
    im = header.index("mark") if "mark" in header else None
    n = len(rows)
    xy = np.empty((n, 2))
    mark = np.full(n, np.nan)
    tnames: list[str] = []
    types: list[str] = []
    for k, (ln, r) in enumerate(rows):
        if len(r) < len(header):
            raise BadFile(p, f"line {ln} has {len(r)} values, the header has {len(header)} columns", "fix or remove that row")
        try:
            xy[k] = (float(r[ix]), float(r[iy]))
            if im is not None and r[im].strip() not in ("", "NA", "nan"):
                mark[k] = float(r[im])
        except ValueError:
            raise BadFile(p, f"line {ln}: x, y (and mark) must be numbers", "fix that row") from None
        if not (np.isfinite(xy[k]).all() and np.abs(xy[k]).max() <= COORD) or np.isinf(mark[k]):
            raise BadFile(p, f"line {ln}: x, y and mark must be finite (|x|, |y| <= {COORD:g})", "fix that row")
        t = r[it].strip() if it is not None and r[it].strip() else DEFAULT_TYPE
        if t not in types:
            types.append(t)
        tnames.append(t)
    if n == 0:
        if window is None:
            raise BadFile(
                p, "has no rows and no '# window:' line, so the world has no extent", "add points or a '# window: xmin,xmax,ymin,ymax' line"
            )
        return World(window, [DEFAULT_TYPE])
    if window is None:
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        pad = np.where(hi > lo, 0.0, 1.0)
        window = (float(lo[0] - pad[0]), float(hi[0] + pad[0]), float(lo[1] - pad[1]), float(hi[1] + pad[1]))
    kind = np.array([types.index(t) for t in tnames], dtype=np.int32)
    return World(window, types, xy, kind, mark=mark)


def load_segments_csv(path: PathLike, *, graph_type: str = "line") -> list[Graph]:
    """Line segments ``x1,y1,x2,y2`` (one per row, ``#`` comments) as two-vertex graphs of ``graph_type``."""
    p = core_io.check_input_file(path, formats=(".csv",), what="segment CSV")
    lines = _csv_lines(p)
    header, rows = _csv_rows(p, lines)
    need = ["x1", "y1", "x2", "y2"]
    if not all(c in header for c in need):
        raise BadFile(p, "the header line lacks x1,y1,x2,y2", "a segment CSV has columns x1,y1,x2,y2")
    idx = [header.index(c) for c in need]
    out = []
    for ln, r in rows:
        try:
            v = [float(r[i]) for i in idx]
        except (ValueError, IndexError):
            raise BadFile(p, f"line {ln}: expected four numbers x1,y1,x2,y2", "fix that row") from None
        if not all(math.isfinite(x) and abs(x) <= COORD for x in v):
            raise BadFile(p, f"line {ln}: x1,y1,x2,y2 must be finite (at most {COORD:g} in magnitude)", "fix that row")
        out.append(Graph(graph_type, np.array([[v[0], v[1]], [v[2], v[3]]])))
    return out


# =============================================================================================
# Load / save
# =============================================================================================


def load_world(path: PathLike) -> World:
    """A world from a JSON world or a point CSV (by extension); errors name the file and the fix."""
    p = core_io.check_input_file(path, formats=WORLD_SUFFIXES, what="world")
    if p.suffix.lower() == ".csv":
        return read_points_csv(p)
    obj = core_io.load_json(p, format=WORLD_FORMAT)  # bounded parse + schema (smartshapes.core.schemas.WORLD)
    try:
        return guarded(p, "world JSON", lambda: world_from_dict(obj, where=str(p), base=p.parent), doc=obj)
    except SmartShapesError as e:
        if isinstance(e, BadFile):
            raise
        raise BadFile(p, str(e).removeprefix(f"{p}: "), "fix the world JSON (see smartshapes.worldbrush.io)") from None


def save_world(world: World, path: PathLike) -> Path:
    """Write ``world`` as a JSON world, atomically (the previous file survives any failure)."""
    p = Path(path)
    if p.suffix.lower() != ".json":
        raise BadInput(f"{p}: worlds are saved as JSON worlds; give a .json output name")
    return core_io.write_json_atomic(p, world_to_dict(world), indent=None)


def load_palette(path: PathLike) -> Palette:
    p = core_io.check_input_file(path, formats=(".json",), what="palette")
    obj = core_io.load_json(p, format=PALETTE_FORMAT)  # bounded parse + schema (smartshapes.core.schemas.PALETTE)
    try:
        return guarded(p, "palette", lambda: Palette.from_dict(obj, where=str(p)), doc=obj)
    except SmartShapesError as e:
        raise BadFile(p, str(e).removeprefix(f"{p}: "), "give a palette written by the pipette") from None


def load_or_new_palette(path: PathLike) -> Palette:
    """The palette at ``path``, or an empty one if the file does not exist yet."""
    return load_palette(path) if Path(path).exists() else Palette()


def save_palette(palette: Palette, path: PathLike) -> Path:
    p = Path(path)
    if p.suffix.lower() != ".json":
        raise BadInput(f"{p}: palettes are saved as JSON; give a .json name")
    return core_io.write_json_atomic(p, palette.to_dict(), indent=None)


# =============================================================================================
# `smartshapes info` describers
# =============================================================================================


def _describe_world(obj: dict, path: Path) -> dict:
    w = world_from_dict(obj, where=str(path), base=path.parent)
    return {
        "kind": "world",
        "format": WORLD_FORMAT,
        "extent": list(w.extent),
        "elements": len(w),
        "types": w.counts(),
        "graphs": {t: sum(1 for g in w.graphs if g.type == t) for t in w.graph_types()},
        "maps": {k: list(m.shape) for k, m in w.maps.items()},
    }


def _describe_palette(obj: dict, path: Path) -> dict:
    pal = Palette.from_dict(obj, where=str(path))
    return {
        "kind": "palette",
        "format": PALETTE_FORMAT,
        "colors": {c.name: {"types": c.types, "intensity": c.intensity, "active": c.active, "calibrated": c.model is not None} for c in pal},
    }


core_io.JSON_DESCRIBERS[WORLD_FORMAT] = _describe_world
core_io.JSON_DESCRIBERS[PALETTE_FORMAT] = _describe_palette
