"""A small LDraw reader: ``.ldr`` / ``.mpd`` models as typed part instances with their geometry.

LDraw (https://www.ldraw.org/article/218.html, MPD: article 47) is a line format:

=====  =====================================================================================
type   meaning
=====  =====================================================================================
0      comment or meta command; the first line of a file is its description; in an MPD file
       ``0 FILE <name>`` starts a sub-file and ``0 NOFILE`` ends it
1      ``1 colour x y z a b c d e f g h i file``: an instance of ``file`` placed by the affine
       map ``p -> M p + (x, y, z)`` with ``M = [[a, b, c], [d, e, f], [g, h, i]]``
2, 5   (optional) edge lines: ignored, they carry no surface
3      ``3 colour x1 y1 z1 x2 y2 z2 x3 y3 z3``: a triangle
4      ``4 colour x1 ... z4``: a quad, split here into triangles (1, 2, 3) and (1, 3, 4)
=====  =====================================================================================

What is a *part*: the README of the shared bundle counts, and so do we, a type-1 reference to a
file of ``parts/`` (not ``parts/s/``, which holds sub-parts) or to an MPD sub-file whose header
says ``!LDRAW_ORG ... Part``. Other model files (MPD sub-files, files in ``models/``) are
sub-models: they are expanded, so a wheel sub-model used twice gives its parts twice. Each part
instance becomes one element whose **type is its LDraw category**: the first word of the part
file's description (``0 Brick  2 x  4`` -> ``Brick``), unless the file says otherwise with a
``0 !CATEGORY`` line (``0 Minifig Forestman Cap`` with ``0 !CATEGORY Minifig Headwear`` ->
``Minifig Headwear``: a hat is not a torso), as the LDraw file format defines categories.

Names are case-insensitive and use ``\\`` as separator. A reference is resolved, in this order,
in (1) the MPD sub-files of the model, (2) ``parts/``, (3) ``p/``, (4) ``models/`` of the library.

Where the library is: :func:`find_library` takes an explicit folder first (``--library``), then
the ``LDRAWDIR`` environment variable, then the nearest folder above the model holding both
``parts/`` and ``p/``. (The issue lists ``LDRAWDIR`` before ``--library``; we let the explicit
option win, as command-line tools usually do, so a user can override a global setting.)

Coordinates: LDraw's -y is up and its unit is the LDU (0.4 mm). :data:`LDRAW_TO_WORLD` turns
LDraw coordinates into our z-up frame, ``(x, y, z) -> (x, z, -y)`` (a proper rotation), and
keeps LDU as the unit.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smartshapes.errors import BadFile, BadInput, MissingFile
from smartshapes.parts.connectors import KINDS, POINT_KINDS, Connectors, antistud_cells, classify_primitive, point_connector, segment_connector

__all__ = [
    "LDRAW_TO_WORLD",
    "LDrawLibrary",
    "LDrawFile",
    "PartInstance",
    "PartMesh",
    "SubmodelInstance",
    "LDrawModel",
    "DEFAULT_MAX_PARTS",
    "cache_dir",
    "find_library",
    "read_ldraw",
    "ldraw_colors",
]

#: rotation taking LDraw coordinates (-y up) to ours (+z up): (x, y, z) -> (x, z, -y)
LDRAW_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

_LIBRARY_FOLDERS = ("parts", "p", "models")
_MAX_DEPTH = 64


def _key(name: str) -> str:
    """Case-insensitive, slash-normalised LDraw file key."""
    return name.strip().replace("\\", "/").lower()


class LDrawLibrary:
    """An LDraw library root (holding ``parts/`` and ``p/``) with a case-insensitive file index.

    Parameters
    ----------
    root : path
        The folder holding ``parts/`` and ``p/`` (and optionally ``models/``, ``LDConfig.ldr``).
    """

    def __init__(self, root: str | os.PathLike[str]):
        self.root = Path(root)
        if not (self.root / "parts").is_dir() or not (self.root / "p").is_dir():
            raise MissingFile(
                self.root,
                "is not an LDraw library: it needs the folders parts/ and p/",
                "point LDRAWDIR or --library at the folder that holds parts/ and p/",
            )
        self._index: dict[str, dict[str, Path]] = {}
        for folder in _LIBRARY_FOLDERS:
            base = self.root / folder
            idx: dict[str, Path] = {}
            if base.is_dir():
                for dirpath, _, files in os.walk(base):
                    for f in files:
                        p = Path(dirpath) / f
                        idx[p.relative_to(base).as_posix().lower()] = p
            self._index[folder] = idx
        self._files: dict[Path, "LDrawFile"] = {}
        self._meshes: dict[tuple[Path, str], "PartMesh"] = {}
        self._colors: dict[int, tuple[int, int, int]] | None = None
        # the cache of flattened parts is invalidated when a library folder changes
        self.stamp = "|".join(_stamp(self.root / sub) for sub in ("parts", "parts/s", "p", "p/48", "p/8"))

    def cached_part(self, path: Path) -> "LDrawFile | None":
        """A part file from the on-disk cache (description and flattened mesh, no parsing), or None."""
        hit = self._meshes.get((path, ""))
        f = self._files.get(path)
        if hit is not None and f is not None:
            return f
        got = _cache_load(self, path)
        if got is None:
            return None
        meta, pm = got
        f = LDrawFile(
            name=str(meta.get("name", path.name)),
            path=path,
            description=str(meta.get("description", "")),
            header_kind=str(meta.get("header_kind", "")),
            category=str(meta.get("category", "")),
            cached=pm,
        )
        self._files[path] = f
        self._meshes[(path, "")] = pm
        return f

    def resolve(self, name: str) -> tuple[Path, str] | None:
        """``(path, folder)`` of a library file referenced as ``name``, or None."""
        k = _key(name)
        for folder in _LIBRARY_FOLDERS:
            p = self._index[folder].get(k)
            if p is not None:
                return p, folder
        return None

    def file(self, path: Path) -> "LDrawFile":
        """The parsed library file at ``path`` (parsed once, cached)."""
        f = self._files.get(path)
        if f is None:
            f = _parse_text(_read_lines(path), path, path.name)
            self._files[path] = f
        return f

    @property
    def colors(self) -> dict[int, tuple[int, int, int]]:
        """LDraw colour code -> RGB (from ``LDConfig.ldr``; a small default table without it)."""
        if self._colors is None:
            self._colors = ldraw_colors(self.root / "LDConfig.ldr")
        return self._colors

    def __repr__(self) -> str:
        return f"LDrawLibrary({str(self.root)!r}, {sum(len(v) for v in self._index.values())} files)"


_LIBRARIES: dict[Path, LDrawLibrary] = {}


def _library(root: Path) -> LDrawLibrary:
    root = root.resolve()
    lib = _LIBRARIES.get(root)
    if lib is None:
        lib = LDrawLibrary(root)
        _LIBRARIES[root] = lib
    return lib


# --- on-disk cache of flattened part files -------------------------------------------------------
_CACHE_VERSION = "3"


def cache_dir() -> Path | None:
    """Where flattened part files are cached: ``$SMARTSHAPES_CACHE/ldraw`` (``off``/``0``: no cache),
    else ``$XDG_CACHE_HOME/smartshapes/ldraw``, else ``~/.cache/smartshapes/ldraw``."""
    env = os.environ.get("SMARTSHAPES_CACHE")
    if env is not None:
        if env.strip().lower() in ("", "0", "off", "no", "none", "false"):
            return None
        return Path(env) / "ldraw"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "smartshapes" / "ldraw"


def _stamp(p: Path) -> str:
    try:
        st = p.stat()
    except OSError:
        return "-"
    return f"{st.st_size}:{st.st_mtime_ns}"


def _cache_key(lib: "LDrawLibrary", path: Path) -> str:
    import hashlib

    return hashlib.sha1(f"{_CACHE_VERSION}|{path.resolve()}|{_stamp(path)}|{lib.stamp}".encode()).hexdigest()


def _cache_load(lib: "LDrawLibrary", path: Path) -> tuple[dict, "PartMesh"] | None:
    import json

    d = cache_dir()
    if d is None:
        return None
    f = d / (_cache_key(lib, path) + ".npz")
    if not f.is_file():
        return None
    try:
        with np.load(f, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            con = Connectors(z["ck"].astype(np.int64), z["cp"], z["ca"], z["cl"], np.zeros(len(z["ck"]), np.int64))
            pm = PartMesh(
                z["v"], z["f"].astype(np.int64), z["fc"].astype(np.int64), int(meta["triangles"]), int(meta["quads"]), con, np.zeros((0, 3, 3))
            )
        return meta, pm
    except Exception:  # a damaged or foreign file: ignore it (it is only a cache)
        return None


def _cache_save(lib: "LDrawLibrary", path: Path, f: "LDrawFile", pm: "PartMesh") -> None:
    import io
    import json

    d = cache_dir()
    if d is None:
        return
    try:
        from smartshapes.core.io import write_bytes_atomic

        d.mkdir(parents=True, exist_ok=True)
        meta = {
            "name": f.name,
            "description": f.description,
            "category": f.category,
            "header_kind": f.header_kind,
            "triangles": pm.triangles,
            "quads": pm.quads,
        }
        buf = io.BytesIO()
        c = pm.connectors
        np.savez(
            buf,
            v=pm.vertices,
            f=pm.faces.astype(np.int32),
            fc=pm.face_codes.astype(np.int32),
            ck=c.kinds.astype(np.int8),
            cp=c.pos,
            ca=c.axis,
            cl=c.length,
            meta=np.array(json.dumps(meta)),
        )
        write_bytes_atomic(d / (_cache_key(lib, path) + ".npz"), buf.getvalue())
    except Exception:  # a read-only or full disk: go on without the cache
        pass


def find_library(model: str | os.PathLike[str], library: str | os.PathLike[str] | None = None) -> LDrawLibrary:
    """The LDraw library a model uses: ``library``, else ``$LDRAWDIR``, else the nearest folder above.

    Raises
    ------
    MissingFile
        When none is found; the message says where we looked.
    """
    if library is not None:
        return _library(Path(library))
    env = os.environ.get("LDRAWDIR")
    if env:
        return _library(Path(env))
    start = Path(model).resolve().parent
    for folder in (start, *start.parents):
        if (folder / "parts").is_dir() and (folder / "p").is_dir():
            return _library(folder)
    raise MissingFile(
        Path(model),
        "no LDraw library found: LDRAWDIR is not set and no folder above the model holds parts/ and p/",
        "set LDRAWDIR or pass --library FOLDER (the folder holding parts/ and p/)",
    )


# --- parsing -------------------------------------------------------------------------------------
@dataclass
class _Ref:
    line: int
    color: int
    matrix: np.ndarray  # (3, 4) LDraw-space affine
    name: str


@dataclass
class LDrawFile:
    """One parsed LDraw file (or MPD sub-file), geometry in its own LDraw coordinates."""

    name: str
    path: Path
    description: str = ""
    header_kind: str = ""  # the word after !LDRAW_ORG (Part, Subpart, Primitive, Model, Shortcut ...)
    category: str = ""  # the value of a "0 !CATEGORY" meta line, if any
    cached: "PartMesh | None" = None  # a part read from the on-disk cache: its flattened mesh (no refs, no triangles)
    refs: list[_Ref] = field(default_factory=list)
    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))  # (t, 3, 3)
    tri_colors: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    n_quads: int = 0
    first_line: int = 1

    @property
    def part_type(self) -> str:
        """The part's LDraw category: its ``0 !CATEGORY`` line if it has one (``Minifig Headwear``,
        ``Minifig Accessory``), else the first word of the description (``Brick``, ``Plate``, ...;
        ``~`` and ``_`` prefixes dropped), as the LDraw file format defines a part's category."""
        if self.category:
            return self.category
        words = self.description.split()
        if not words:
            return "Part"
        return words[0].lstrip("~_=|") or "Part"


def _read_lines(path: Path) -> list[str]:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BadFile(path, f"cannot be read ({exc.strerror or exc})") from None
    if b"\x00" in data[:4096]:
        raise BadFile(path, "is binary, not an LDraw text file", "pass an .ldr or .mpd model")
    return data.decode("latin-1").splitlines()


def _floats(tokens: list[str], path: Path, line_no: int, what: str) -> np.ndarray:
    try:
        a = np.array([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        raise BadFile(
            path, f"line {line_no}: {what} has a non-numeric value", "fix or remove the line"
        ) from None  # the line is not repeated (issue 17)
    if not np.all(np.isfinite(a)):
        raise BadFile(path, f"line {line_no}: {what} has an infinite or NaN value", "fix or remove the line")
    return a


def _parse_text(lines: list[str], path: Path, name: str, first_line: int = 1) -> LDrawFile:
    f = LDrawFile(name=name, path=path, first_line=first_line)
    seen_desc = False
    tri_rows: list[list[str]] = []
    tri_lines: list[int] = []
    quad_rows: list[list[str]] = []
    quad_lines: list[int] = []
    for offset, raw in enumerate(lines):
        n = first_line + offset
        line = raw.strip()
        if not line:
            continue
        kind = line[0]
        if kind == "0":
            body = line[1:].strip()
            if not seen_desc:
                seen_desc = True
                if not body.startswith(("!", "FILE ", "Name:", "Author:", "BFC")):
                    f.description = body
            if body.startswith("!LDRAW_ORG"):
                parts = body.split()
                f.header_kind = parts[1] if len(parts) > 1 else ""
            elif body.startswith("!CATEGORY"):
                f.category = " ".join(body.split()[1:])
            continue
        if kind not in "12345" or (len(line) > 1 and not line[1].isspace()):
            raise BadFile(path, f"line {n}: unknown line type", "LDraw lines start with 0-5")  # the line is not repeated (issue 17)
        if kind in "25":
            continue
        tokens = line.split()
        if kind == "1":
            if len(tokens) < 15:
                raise BadFile(path, f"line {n}: a type-1 (part reference) line needs 15 fields, got {len(tokens)}", "fix or remove the line")
            vals = _floats(tokens[1:14], path, n, "the part reference")
            # the file name is everything after the 14th token (names may contain spaces)
            ref_name = re.split(r"\s+", line, maxsplit=14)[14].strip()
            M = np.empty((3, 4))
            M[:, 3] = vals[1:4]
            M[:, :3] = vals[4:13].reshape(3, 3)
            f.refs.append(_Ref(n, int(vals[0]), M, ref_name))
        elif kind == "3":
            if len(tokens) < 11:
                raise BadFile(path, f"line {n}: a type-3 line needs 11 fields, got {len(tokens)}", "fix or remove the line")
            tri_rows.append(tokens[1:11])
            tri_lines.append(n)
        else:
            if len(tokens) < 14:
                raise BadFile(path, f"line {n}: a type-4 line needs 14 fields, got {len(tokens)}", "fix or remove the line")
            quad_rows.append(tokens[1:14])
            quad_lines.append(n)
    tris, cols = [], []
    if tri_rows:
        T = _bulk(tri_rows, tri_lines, path, "triangle")
        tris.append(T[:, 1:].reshape(-1, 3, 3))
        cols.append(T[:, 0].astype(np.int64))
    if quad_rows:
        Q = _bulk(quad_rows, quad_lines, path, "quad")
        P = Q[:, 1:].reshape(-1, 4, 3)
        tris.append(np.stack([P[:, [0, 1, 2]], P[:, [0, 2, 3]]], axis=1).reshape(-1, 3, 3))
        cols.append(np.repeat(Q[:, 0].astype(np.int64), 2))
        f.n_quads = len(Q)
    if tris:
        f.triangles = np.concatenate(tris)
        f.tri_colors = np.concatenate(cols)
    return f


def _bulk(rows: list[list[str]], line_numbers: list[int], path: Path, what: str) -> np.ndarray:
    """Rows of numeric tokens as one float array; the first bad row is reported by its line."""
    try:
        A = np.array(rows, dtype=np.float64)
    except ValueError:
        for r, n in zip(rows, line_numbers):
            _floats(r, path, n, f"the {what}")
        raise BadFile(path, f"a {what} line has a non-numeric value", "fix or remove the line") from None
    bad = ~np.isfinite(A).all(axis=1)
    if bad.any():
        raise BadFile(path, f"line {line_numbers[int(np.argmax(bad))]}: the {what} has an infinite or NaN value", "fix or remove the line")
    return A


def _split_mpd(lines: list[str], path: Path) -> dict[str, LDrawFile]:
    """Sub-files of an MPD (``0 FILE`` ... ``0 NOFILE``); a plain LDR is one sub-file."""
    starts = [i for i, raw in enumerate(lines) if re.match(r"^\s*0\s+FILE\s+\S", raw)]
    if not starts:
        return {_key(path.name): _parse_text(lines, path, path.name)}
    if any(raw.strip() for raw in lines[: starts[0]] if not raw.strip().startswith("0")):
        raise BadFile(
            path,
            f"line {next(i + 1 for i, r in enumerate(lines[: starts[0]]) if r.strip() and not r.strip().startswith('0'))}: content before the first '0 FILE' line",
            "start each sub-model with '0 FILE <name>'",
        )
    out: dict[str, LDrawFile] = {}
    for j, s in enumerate(starts):
        end = starts[j + 1] if j + 1 < len(starts) else len(lines)
        body = lines[s + 1 : end]
        for i, raw in enumerate(body):
            if re.match(r"^\s*0\s+NOFILE\b", raw):
                body = body[:i]
                break
        name = re.split(r"\s+", lines[s].strip(), maxsplit=2)[2].strip()
        k = _key(name)
        if k in out:
            raise BadFile(path, f"line {s + 1}: the sub-file {name!r} is defined twice", "rename one of the '0 FILE' entries")
        out[k] = _parse_text(body, path, name, first_line=s + 2)
    return out


# --- model expansion -------------------------------------------------------------------------------
#: most part instances a model may expand to (an MPD whose sub-models each use the next twice
#: doubles at every level); ``read_ldraw(max_parts=...)`` and ``--max-parts`` change it
DEFAULT_MAX_PARTS = 200_000


@dataclass
class PartMesh:
    """One part file flattened once (its own LDraw frame): what every instance of it shares.

    ``vertices`` (n, 3) merged (rounded to 1e-6 LDU), ``faces`` (m, 3), ``face_codes`` (m,) the
    LDraw colour code of each face (16 = the instance's colour), ``triangles``/``quads`` the
    README counts (type-3 lines, and type-4 lines each counted once), ``connectors`` its studs,
    anti-studs, pins, holes... (:mod:`.connectors`), ``tris`` (t, 3, 3) the raw triangles.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_codes: np.ndarray
    triangles: int
    quads: int
    connectors: "Connectors"
    tris: np.ndarray


@dataclass
class PartInstance:
    """One part placed in a model (world frame, z up, LDU).

    ``vertices`` (n, 3) and ``faces`` (m, 3) are the flattened triangles of the part file (quads
    split), transformed by the instance's placement; ``color`` is RGB. ``group`` is the id of
    the innermost sub-model instance holding the part (``"s0"``: the main model).
    """

    file: str
    description: str
    type: str
    color_code: int
    color: tuple[int, int, int]
    matrix: np.ndarray  # (4, 4) world placement of the part's own frame
    vertices: np.ndarray
    faces: np.ndarray
    path: str  # the chain of sub-models, e.g. "full_assembly.ldr > chassis.ldr"
    line: int
    group: str = "s0"
    mesh: PartMesh | None = None


@dataclass
class SubmodelInstance:
    """One use of a sub-model (an MPD ``0 FILE`` section or a file of ``models/``) in the model.

    ``id`` is ``"s<k>"`` in expansion order (``"s0"`` is the main model), ``parent`` the id of the
    instance that references it, ``matrix`` (4, 4) the world placement of its frame (z up),
    ``color_code`` the colour it passes down, ``line`` the referencing line in the parent.
    """

    id: str
    file: str
    description: str
    parent: str | None
    matrix: np.ndarray
    color_code: int
    line: int
    depth: int


@dataclass
class LDrawModel:
    """A flattened LDraw model: its part instances in world coordinates, and its sub-model tree."""

    path: Path
    library: LDrawLibrary
    name: str
    parts: list[PartInstance]
    triangles: int = 0
    quads: int = 0
    submodels: list[SubmodelInstance] = field(default_factory=list)


def _merge_vertices(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique rows of ``P`` (n, 3) rounded to 1e-6, and the inverse index (a fast 1-D unique)."""
    Q = np.ascontiguousarray(np.round(P, 6) + 0.0)  # + 0.0: no negative zeros
    key = Q.view(np.dtype((np.void, Q.dtype.itemsize * 3))).ravel()
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    return Q[first], inv.reshape(-1)


def _inherit(code: int, parent: int) -> int:
    return parent if code in (16, 24) else code


def _world(W: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = LDRAW_TO_WORLD @ W[:3, :3]
    out[:3, 3] = LDRAW_TO_WORLD @ W[:3, 3]
    return out


class _Expander:
    def __init__(self, model_path: Path, library: LDrawLibrary, mpd: dict[str, LDrawFile]):
        self.model_path = model_path
        self.library = library
        self.mpd = mpd
        self._geometry: dict[int, tuple[np.ndarray, np.ndarray, int]] = {}
        self._connectors: dict[int, Connectors] = {}
        self._count: dict[int, int] = {}

    def lookup(self, name: str, where: LDrawFile, line: int) -> tuple[LDrawFile, bool]:
        """``(file, is_part)`` for a reference; missing files raise naming the model and the part."""
        k = _key(name)
        sub = self.mpd.get(k)
        if sub is not None:
            return sub, sub.header_kind.lower().endswith("part") or sub.header_kind.lower() == "shortcut"
        hit = self.library.resolve(name)
        if hit is None:
            raise BadFile(
                self.model_path,
                f"line {line} (in {where.name!r}{'' if where.path == self.model_path else f', file {where.path}'}): part {name!r} is not in the MPD file nor in the library {self.library.root} (looked in parts/, p/, models/)",
                "add the part file to the library, or set LDRAWDIR / --library to a complete library",
            )
        p, folder = hit
        is_part = folder == "parts" and not k.startswith("s/")
        if is_part:
            cached = self.library.cached_part(p)
            if cached is not None:
                return cached, True
        f = self.library.file(p)
        return f, is_part

    def geometry(self, f: LDrawFile, depth: int = 0) -> tuple[np.ndarray, np.ndarray, int]:
        """Flattened ``(triangles (t, 3, 3), colour codes (t,), quads)`` of a part/primitive file."""
        cached = self._geometry.get(id(f))
        if cached is not None:
            return cached
        if f.cached is not None:  # a part from the disk cache (another part references it: an alias)
            pm = f.cached
            out = (pm.vertices[pm.faces], pm.face_codes, pm.quads)
            self._geometry[id(f)] = out
            return out
        if depth > _MAX_DEPTH:
            raise BadFile(self.model_path, f"{f.name!r} references itself (more than {_MAX_DEPTH} nested files)", "remove the circular reference")
        tris = [f.triangles]
        cols = [f.tri_colors]
        quads = f.n_quads
        for r in f.refs:
            sub, _ = self.lookup(r.name, f, r.line)
            T, C, q = self.geometry(sub, depth + 1)
            if len(T):
                tris.append(T @ r.matrix[:, :3].T + r.matrix[:, 3])
                cols.append(np.where((C == 16) | (C == 24), r.color if r.color not in (16, 24) else C, C))
            quads += q
        out = (np.concatenate(tris) if len(tris) > 1 else f.triangles, np.concatenate(cols) if len(cols) > 1 else f.tri_colors, quads)
        self._geometry[id(f)] = out
        return out

    def connectors(self, f: LDrawFile, depth: int = 0) -> Connectors:
        """Studs, pins, holes... drawn by the connector primitives ``f`` references (its own frame)."""
        cached = self._connectors.get(id(f))
        if cached is not None:
            return cached
        if f.cached is not None:  # its studs and holes (anti-studs are found on the referencing part's own triangles)
            c = f.cached.connectors
            c = c.select(c.kinds != KINDS.index("antistud"))
            self._connectors[id(f)] = c
            return c
        if depth > _MAX_DEPTH:
            raise BadFile(self.model_path, f"{f.name!r} references itself (more than {_MAX_DEPTH} nested files)", "remove the circular reference")
        items = []
        for r in f.refs:
            sub, _ = self.lookup(r.name, f, r.line)
            kind = classify_primitive(r.name, sub.description)
            M = np.eye(4)
            M[:3, :4] = r.matrix
            if kind is None:
                inner = self.connectors(sub, depth + 1)
                if len(inner):
                    items.append(inner.transformed(M))
            elif kind in POINT_KINDS:
                items.append(point_connector(kind, M))
            else:
                T, _, _ = self.geometry(sub)
                ys = T[:, :, 1] if len(T) else np.zeros((1, 1))
                items.append(segment_connector(kind, M, float(ys.min()), float(ys.max())))
        out = Connectors.concat(items)
        self._connectors[id(f)] = out
        return out

    def part_mesh(self, f: LDrawFile) -> PartMesh:
        """The part file flattened and merged once (cached in the library for every model)."""
        key = (f.path, f.name) if f.path == self.model_path else (f.path, "")
        pm = self.library._meshes.get(key) if f.path != self.model_path else None
        if pm is not None:
            return pm
        T, C, q = self.geometry(f)
        if len(T):
            V, inv = _merge_vertices(T.reshape(-1, 3))
            F = inv.reshape(-1, 3)
            good = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
            F, codes = F[good], C[good]
        else:
            V, F, codes = np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
        con = Connectors.concat([self.connectors(f), antistud_cells(T)])
        pm = PartMesh(V, F.astype(np.int64), codes, int(len(T)) - 2 * q, q, con, T)
        if f.path != self.model_path:
            self.library._meshes[key] = pm
            _cache_save(self.library, f.path, f, pm)
        return pm

    def count(self, f: LDrawFile, stack: tuple[int, ...] = ()) -> int:
        """Part instances ``f`` expands to (memoised: no expansion; a cycle is an error)."""
        c = self._count.get(id(f))
        if c is not None:
            return c
        if id(f) in stack:
            raise BadFile(
                self.model_path, f"sub-model {f.name!r} references itself (directly or through other sub-models)", "remove the circular reference"
            )
        if len(stack) > _MAX_DEPTH:
            raise BadFile(self.model_path, f"sub-models are nested more than {_MAX_DEPTH} levels deep (at {f.name!r})", "flatten the model")
        total = 0
        for r in f.refs:
            sub, is_part = self.lookup(r.name, f, r.line)
            total += 1 if is_part else self.count(sub, stack + (id(f),))
        self._count[id(f)] = total
        return total

    def nodes(self, f: LDrawFile) -> int:
        """Sub-model instances ``f`` expands to (memoised; call after :meth:`count`, which refuses cycles).

        A chain of sub-models that reference the next twice and end in bare geometry has no part
        references at all, yet expands 2^levels times: it is bounded by the same limit.
        """
        memo = self.__dict__.setdefault("_nodes", {})
        c = memo.get(id(f))
        if c is None:
            c = 0
            for r in f.refs:
                sub, is_part = self.lookup(r.name, f, r.line)
                if not is_part:
                    c += 1 + self.nodes(sub)
            memo[id(f)] = c
        return c

    def expand(self, f: LDrawFile, M: np.ndarray, color: int, chain: str, out: list, depth: int, counts: list, groups: list, group: str) -> None:
        for r in f.refs:
            sub, is_part = self.lookup(r.name, f, r.line)
            A = np.eye(4)
            A[:3, :4] = r.matrix
            W = M @ A
            code = _inherit(r.color, color)
            if is_part:
                pm = self.part_mesh(sub)
                if len(pm.faces) == 0:
                    raise BadFile(
                        self.model_path,
                        f"line {r.line} (in {f.name!r}): part {r.name!r} ({sub.description or 'no description'}) has no geometry (no triangles or quads)",
                        "use a part file that has surfaces",
                    )
                world = _world(W)
                V = pm.vertices @ world[:3, :3].T + world[:3, 3]
                out.append(
                    PartInstance(
                        file=sub.name if sub.path != self.model_path else r.name,
                        description=sub.description,
                        type=sub.part_type,
                        color_code=code,
                        color=self.library.colors.get(code, _FALLBACK),
                        matrix=world,
                        vertices=V,
                        faces=pm.faces,
                        path=chain,
                        line=r.line,
                        group=group,
                        mesh=pm,
                    )
                )
                counts[0] += pm.triangles
                counts[1] += pm.quads
            else:
                gid = f"s{len(groups)}"
                groups.append(SubmodelInstance(gid, sub.name, sub.description, group, _world(W), code, r.line, depth + 1))
                self.expand(sub, W, code, f"{chain} > {sub.name}", out, depth + 1, counts, groups, gid)


def read_ldraw(path: str | os.PathLike[str], *, library: str | os.PathLike[str] | None = None, max_parts: int = DEFAULT_MAX_PARTS) -> LDrawModel:
    """Read an ``.ldr`` / ``.mpd`` model into its part instances (world frame, z up, LDU).

    Parameters
    ----------
    path : path
        The model. For an MPD the first sub-file is the main model.
    library : path, optional
        LDraw library root; see :func:`find_library` for the search order without it.
    max_parts : int
        Most part instances the model may expand to (default :data:`DEFAULT_MAX_PARTS`). The
        count is made on the sub-model tree before anything is expanded, so a file whose
        sub-models reference each other many times fails at once instead of filling memory.

    Raises
    ------
    MissingFile, BadFile
        A missing model or library; a malformed line (with its number); a reference to a part
        that is nowhere (naming the part and the sub-model that uses it); a part with no
        surfaces; a model with no parts; a model expanding to more than ``max_parts`` parts;
        circular or too deeply nested sub-models.
    """
    p = Path(path)
    if not isinstance(max_parts, (int, np.integer)) or max_parts < 1:
        raise BadInput(f"max_parts must be a positive integer, got {max_parts!r}")
    if not p.exists():
        raise MissingFile(p, "does not exist")
    if p.is_dir():
        raise BadInput(f"{p} is a folder; pass an .ldr or .mpd model file")
    if p.suffix.lower() not in (".ldr", ".mpd", ".dat"):
        raise BadFile(p, f"is not an LDraw model ({p.suffix or 'no extension'})", "pass an .ldr or .mpd file")
    lib = find_library(p, library)
    lines = _read_lines(p)
    mpd = _split_mpd(lines, p)
    main = next(iter(mpd.values()))
    ex = _Expander(p, lib, mpd)
    n = ex.count(main)
    if n > max_parts:
        raise BadFile(
            p,
            f"expands to {n:,} part instances through its sub-models, more than the limit of {int(max_parts):,}",
            "raise the limit (--max-parts / max_parts=) if the model really is that large",
        )
    m = ex.nodes(main)
    if m > max_parts:
        raise BadFile(
            p,
            f"expands to {m:,} sub-model instances, more than the limit of {int(max_parts):,}",
            "raise the limit (--max-parts / max_parts=) if the model really is that large",
        )
    parts: list[PartInstance] = []
    counts = [0, 0]
    groups = [SubmodelInstance("s0", main.name, main.description, None, _world(np.eye(4)), 16, 0, 0)]
    ex.expand(main, np.eye(4), 16, main.name, parts, 0, counts, groups, "s0")
    if not parts:
        raise BadFile(p, "has no part references (no type-1 line reaches a file of parts/)", "an assembly needs parts")
    return LDrawModel(path=p, library=lib, name=main.description or p.stem, parts=parts, triangles=counts[0], quads=counts[1], submodels=groups)


# --- colours ---------------------------------------------------------------------------------------
_FALLBACK = (160, 160, 160)
_DEFAULT_COLORS = {
    0: (27, 42, 52),
    1: (30, 90, 168),
    2: (0, 133, 43),
    4: (180, 0, 0),
    7: (138, 146, 141),
    14: (250, 200, 10),
    15: (244, 244, 244),
    71: (160, 165, 169),
    72: (108, 110, 104),
}


def ldraw_colors(path: str | os.PathLike[str]) -> dict[int, tuple[int, int, int]]:
    """Colour code -> RGB from an ``LDConfig.ldr`` (``0 !COLOUR name CODE n VALUE #RRGGBB ...``)."""
    p = Path(path)
    out = dict(_DEFAULT_COLORS)
    if not p.is_file():
        return out
    for raw in _read_lines(p):
        m = re.search(r"!COLOUR\s+\S+\s+CODE\s+(\d+)\s+VALUE\s+#([0-9A-Fa-f]{6})", raw)
        if m:
            h = m.group(2)
            out[int(m.group(1))] = (int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16))
    return out
