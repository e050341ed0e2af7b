"""Validated loading and atomic saving of the files people already have (meshes, heightmaps, JSON).

Every loader here checks its input at the boundary and raises a :mod:`smartshapes.errors`
exception whose message starts with the file name, says what is wrong and how to fix it; a
corrupt, empty, truncated or wrong-type file never surfaces as a traceback from inside numpy,
trimesh, Pillow or tifffile. Every writer is atomic: it writes a temporary file in the target's
folder, flushes it to disk and renames it over the target, so a crash or an exception midway
leaves the previous file untouched.

Formats
-------
meshes
    ``.obj .ply .stl .glb .gltf .off`` through trimesh (:func:`load_mesh`, :func:`load_mesh_parts`,
    :func:`save_mesh`, :func:`save_mesh_parts`).
heightmaps
    ``.npy .png .tif .tiff .asc`` (:func:`load_heightmap`, :func:`save_heightmap`), returned as
    :class:`smartshapes.core.heightmap.Heightmap` (row 0 north, origin at the south-west corner,
    NaN = nodata).
mesh sequences
    see :mod:`smartshapes.core.sequence`.
anything
    :func:`describe` sniffs a path and returns a JSON-able summary (``smartshapes info FILE``).
"""

from __future__ import annotations

import contextlib
import difflib
import errno
import io as _pyio
import json
import math
import os
import re
import struct
import warnings
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.errors import BadFile, BadInput, MissingFile, SmartShapesError, UnsupportedFormat

__all__ = [
    "MESH_FORMATS",
    "HEIGHTMAP_FORMATS",
    "atomic_write",
    "write_bytes_atomic",
    "write_text_atomic",
    "write_json_atomic",
    "save_npz_atomic",
    "check_input_file",
    "load_json",
    "loads_json",
    "load_npz",
    "check_mesh_arrays",
    "load_mesh",
    "load_mesh_parts",
    "save_mesh",
    "save_mesh_parts",
    "load_heightmap",
    "MAX_HEIGHTMAP_CELLS",
    "save_heightmap",
    "describe",
    "format_description",
]

MESH_FORMATS: tuple[str, ...] = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")
HEIGHTMAP_FORMATS: tuple[str, ...] = (".npy", ".png", ".tif", ".tiff", ".asc")
_MESH_SAVE_FORMATS: tuple[str, ...] = (".obj", ".ply", ".stl", ".glb", ".off")
_PNG_META_KEY = "smartshapes"  # PNG tEXt key holding the metric range of a saved heightmap

PathLike = str | os.PathLike[str]

_WRITE_ERRNOS = {e for e in (getattr(errno, n, None) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EIO", "EACCES", "EPERM")) if e is not None}


# ==========================================================================================
# Atomic writes
# ==========================================================================================


def _check_output_path(path: PathLike) -> Path:
    p = Path(path)
    if p.is_dir():
        raise BadFile(p, "is a folder, expected a file name to write", "give a file path, e.g. out/result.json")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise MissingFile(p, f"cannot be written: folder {str(parent)!r} does not exist", "create the folder first")
    return p


@contextlib.contextmanager
def atomic_write(path: PathLike, mode: str = "wb", *, encoding: str = "utf-8", newline: str | None = None) -> Iterator[IO[Any]]:
    """Open ``path`` for writing so that it is replaced all at once, or not at all.

    The data go to a hidden temporary file in the same folder (same filesystem, so the final
    :func:`os.replace` is atomic); on a clean exit the file is flushed, ``fsync``-ed and renamed
    over ``path``. If the ``with`` body raises, the temporary file is removed and an existing
    ``path`` is left exactly as it was.

    Parameters
    ----------
    path : str or os.PathLike
        Target file. Its folder must exist.
    mode : {"wb", "w", "wt"}
        Binary or text.
    encoding, newline
        For text mode, as in :func:`open`.

    Yields
    ------
    file object
        Write to it; do not close it yourself.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> with atomic_write(os.path.join(d, "a.txt"), "w") as f:
    ...     _ = f.write("hello")
    >>> open(os.path.join(d, "a.txt")).read()
    'hello'
    """
    if mode not in ("wb", "w", "wt"):
        raise BadInput(f"atomic_write mode must be 'wb', 'w' or 'wt', got {mode!r} (appending cannot be atomic)")
    from smartshapes.core.folders import is_temp_folder, remove_stale, temp_name

    target = _check_output_path(path)
    if not is_temp_folder(target.parent if str(target.parent) else "."):  # a fresh save folder has no stale files
        with contextlib.suppress(OSError):
            remove_stale(target)  # temporaries of earlier crashed saves of this file
    tmp = target.with_name(temp_name(target.name))
    try:
        # 0o666 lets the process umask decide the permissions, as for a plain open()
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    except PermissionError as e:
        raise BadFile(target, f"cannot be written: permission denied in {str(target.parent)!r}", "choose a writable folder") from e
    except OSError as e:
        raise BadFile(target, f"cannot be written: {e.strerror or e}") from e
    if "b" in mode:
        fh: Any = os.fdopen(fd, "wb")
    else:
        fh = os.fdopen(fd, "w", encoding=encoding, newline=newline)
    try:
        try:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        finally:
            fh.close()
        with contextlib.suppress(OSError):
            if target.exists():
                os.chmod(tmp, target.stat().st_mode & 0o7777)  # keep the permissions of the file we replace
        os.replace(tmp, target)
    except OSError as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if e.errno in _WRITE_ERRNOS:  # disk full, quota, read-only, I/O error: the old file is intact
            raise BadFile(
                target,
                f"cannot be written: {e.strerror or type(e).__name__}",
                "free some space or choose another folder; the previous file, if any, is unchanged",
            ) from None
        raise
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    if hasattr(os, "O_DIRECTORY"):  # make the rename itself durable (POSIX)
        with contextlib.suppress(OSError):
            dfd = os.open(target.parent if str(target.parent) else ".", os.O_RDONLY | os.O_DIRECTORY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)


def write_bytes_atomic(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`); return the path."""
    with atomic_write(path, "wb") as f:
        f.write(data)
    return Path(path)


def write_text_atomic(path: PathLike, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`); return the path."""
    with atomic_write(path, "w", encoding=encoding, newline="") as f:
        f.write(text)
    return Path(path)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    if isinstance(o, (set, frozenset)):
        return sorted(o, key=repr)
    raise TypeError(f"object of type {type(o).__name__} is not JSON serialisable")


def _json_clean(o: Any) -> Any:
    """Replace non-finite floats by None (JSON has no NaN), converting numpy values on the way."""
    if isinstance(o, np.ndarray):
        o = o.tolist()
    elif isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, Mapping):
        return {k: _json_clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_json_clean(v) for v in o]
    return o


def write_json_atomic(path: PathLike, obj: Any, *, indent: int | None = 2, sort_keys: bool = False) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically.

    numpy scalars and arrays become numbers and (nested) lists, paths become strings; NaN and
    infinities (not valid JSON) become ``null``. The object is fully serialised before the file
    is touched, so a non-serialisable value raises :class:`~smartshapes.errors.BadInput` and
    leaves any existing file unchanged.
    """
    try:
        try:
            text = json.dumps(obj, indent=indent, sort_keys=sort_keys, default=_json_default, allow_nan=False)
        except ValueError:  # a NaN/inf somewhere: clean and retry
            text = json.dumps(_json_clean(obj), indent=indent, sort_keys=sort_keys, default=_json_default, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise BadInput(f"cannot write {os.fspath(path)}: {e}") from e
    return write_text_atomic(path, text + "\n")


def save_npz_atomic(path: PathLike, /, **arrays: Any) -> Path:
    """Save named arrays to a compressed ``.npz`` atomically.

    Object arrays are refused (the loaders read with ``allow_pickle=False``). Unlike
    :func:`numpy.savez`, no ``.npz`` suffix is appended to ``path``.
    """
    clean = {}
    for k, v in arrays.items():
        a = np.asarray(v)
        if a.dtype.hasobject:
            raise BadInput(f"cannot write {os.fspath(path)}: array {k!r} holds Python objects; store numbers or strings")
        clean[k] = a
    with atomic_write(path, "wb") as f:
        np.savez_compressed(f, **clean)  # type: ignore[arg-type]  # the stubs read a name as allow_pickle
    return Path(path)


# ==========================================================================================
# Input checks shared by all loaders
# ==========================================================================================


def _suggest(p: Path) -> str | None:
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        return f"folder {str(parent)!r} does not exist either"
    try:
        names = [e.name for e in os.scandir(parent)]
    except OSError:
        return None
    close = difflib.get_close_matches(p.name, names, n=3, cutoff=0.6)
    if close:
        return "did you mean " + " or ".join(repr(c) for c in close) + "?"
    return "check the path"


_QUOTING = re.compile(r"['\"\\`]|b'|\bgot\b|:\s*\S+$")


def _lib_message(e: BaseException) -> str:
    """A library exception as ``Type: message`` when the message cannot be quoting the file.

    Parsers put the offending token in their messages (``could not convert string to float:
    'hunter2'``, ``not a TIFF file b'admi'``); a message with quotes, backslashes, "got" or a
    trailing ``: token`` is reduced to the exception's type, so no error ever repeats file
    contents. Short structural messages ("Faces reference vertices outside the range") are kept.
    """
    msg = " ".join(str(e).split())
    if not msg or len(msg) > 160 or _QUOTING.search(msg):
        return type(e).__name__
    return f"{type(e).__name__}: {msg}"


def check_input_file(path: PathLike, *, formats: tuple[str, ...] | None = None, what: str = "file") -> Path:
    """Check that ``path`` is an existing, non-empty, readable file with a supported extension.

    Parameters
    ----------
    path : str or os.PathLike
    formats : tuple of str, optional
        Accepted lower-case extensions (``(".obj", ".ply")``); ``None`` accepts any.
    what : str
        What the file should hold, for messages ("mesh", "heightmap").

    Returns
    -------
    pathlib.Path

    Raises
    ------
    MissingFile
        The path does not exist or is a folder.
    UnsupportedFormat
        The extension is not in ``formats``.
    BadFile
        The file is empty or unreadable.
    """
    p = Path(path)
    if not p.exists():
        raise MissingFile(p, "does not exist", _suggest(p))
    if p.is_dir():
        raise MissingFile(p, f"is a folder, expected a {what} file", "give the path of a file inside it")
    ext = p.suffix.lower()
    if formats is not None and ext not in formats:
        hint = "supported: " + ", ".join(formats)
        if ext in MESH_FORMATS and what != "mesh":
            hint += "; this looks like a mesh: use load_mesh"
        elif ext in HEIGHTMAP_FORMATS and what != "heightmap":
            hint += "; this looks like a heightmap: use load_heightmap"
        raise UnsupportedFormat(p, f"extension {ext or '(none)'!r} is not a {what} format we read", hint)
    try:
        size = p.stat().st_size
        with open(p, "rb"):
            pass
    except PermissionError as e:
        raise BadFile(p, "cannot be read: permission denied", "check the file permissions") from e
    except OSError as e:
        raise BadFile(p, f"cannot be read: {e.strerror or e}") from e
    if size == 0:
        raise BadFile(p, "is empty (0 bytes)", f"the {what} was not written completely; export it again")
    return p


def load_json(
    path: PathLike,
    *,
    format: str | None = None,
    schema: Any = None,
    limits: Any = None,
    what: str | None = None,
    fix: str | None = None,
) -> Any:
    """Read a JSON file through the one input contract of :mod:`smartshapes.core.validate`.

    The text is parsed within size, depth and item limits (no ``RecursionError``, no memory
    bomb, no NaN/Infinity/1e400), then validated against the schema of ``format`` (see
    :mod:`smartshapes.core.schemas`), or of the ``"format"`` the document declares when that is a
    known one, or against ``schema``. Every error is a :class:`BadFile` naming the file, the
    position (line and column, or JSON path) and what was expected -- never the file's contents.

    Parameters
    ----------
    path : str or os.PathLike
    format : str, optional
        A registered format name (``"smartshapes.world"``): its schema and limits apply even if
        the file does not declare it.
    schema : smartshapes.core.validate.Schema, optional
        An explicit schema instead.
    limits : smartshapes.core.validate.Limits, optional
        Parse limits (default: the format's, else :data:`~smartshapes.core.validate.DEFAULT_LIMITS`).
    what, fix : str, optional
        Names the document and the fix in messages.
    """
    from smartshapes.core.validate import DEFAULT_LIMITS

    cap = (limits or DEFAULT_LIMITS).max_bytes
    return loads_json(_read_bytes(path, what="JSON", max_bytes=cap), where=path, format=format, schema=schema, limits=limits, what=what, fix=fix)


def loads_json(
    data: bytes | str,
    *,
    where: PathLike,
    format: str | None = None,
    schema: Any = None,
    limits: Any = None,
    what: str | None = None,
    fix: str | None = None,
) -> Any:
    """:func:`load_json` for a document already in memory (``where`` names it in errors)."""
    from smartshapes.core import validate as v

    spec = v.schema_for(format) if format is not None else None
    if format is not None and spec is None:
        raise BadInput(f"unknown JSON format {format!r}")
    lim = limits or (spec.limits if spec is not None else v.DEFAULT_LIMITS)
    doc = v.parse_json(data, os.fspath(where), limits=lim, what=what or (spec.what if spec is not None else "JSON"))
    declared = doc.get("format") if isinstance(doc, dict) else None
    if format is not None and isinstance(declared, str) and declared != format:
        name = format.replace("smartshapes.", "smartshapes ").replace(".", " ")
        raise BadFile(where, f'is not a {name} file (expected "format": "{format}")', fix or (spec.fix if spec else None))
    if spec is None and schema is None and isinstance(doc, dict) and isinstance(doc.get("format"), str):
        spec = v.schema_for(doc["format"])  # a document declaring a known format follows its schema
    if schema is not None:
        v.check(doc, schema, where=os.fspath(where), what=what, fix=fix)
    elif spec is not None:
        v.check(doc, spec.schema, where=os.fspath(where), what=what or spec.what, fix=fix or spec.fix)
    return doc


def _read_bytes(path: PathLike, *, what: str, formats: tuple[str, ...] | None = None, max_bytes: int | None = None) -> bytes:
    """The bytes of an input file, checked as :func:`check_input_file` does (and under ``max_bytes``)."""
    p = check_input_file(path, formats=formats, what=what)
    if max_bytes is not None and p.stat().st_size > max_bytes:
        raise BadFile(p, f"is {p.stat().st_size} bytes, more than the {max_bytes} a {what} file may have")
    try:
        return p.read_bytes()
    except OSError as e:
        raise BadFile(p, f"cannot be read: {e.strerror or type(e).__name__}") from None


def load_npz(path: PathLike, *, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Read every array of an ``.npz`` into a dict, refusing pickles; ``required`` keys must be present."""
    p = check_input_file(path, formats=(".npz",), what="NPZ")
    try:
        with np.load(p, allow_pickle=False) as z:
            missing = [k for k in required if k not in z.files]
            if missing:
                raise BadFile(p, f"has no array named {', '.join(map(repr, missing))} (it holds {', '.join(z.files) or 'nothing'})")
            return {k: z[k] for k in z.files}
    except SmartShapesError:
        raise
    except Exception as e:  # zipfile.BadZipFile, ValueError (pickles), EOFError, zlib/lzma errors ...
        raise _npz_error(p, e) from e


def _npz_error(p: PathLike, e: BaseException) -> BadFile:
    if isinstance(e, ValueError) and "allow_pickle" in str(e):
        return BadFile(p, "holds Python objects (pickled arrays), which we do not load for safety", "store plain numeric arrays")
    if isinstance(e, zipfile.BadZipFile):
        return BadFile(p, "is not a valid NPZ (zip) archive", "the file is truncated or corrupt; write it again")
    # the exception's own text is left out: numpy and zipfile quote header bytes of the file
    return BadFile(p, f"cannot be read as NPZ ({_lib_message(e)})", "the file is truncated or corrupt; write it again")


# ==========================================================================================
# Meshes
# ==========================================================================================


def check_mesh_arrays(vertices: Any, faces: Any, *, path: PathLike | None = None, what: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Validate a triangle mesh given as arrays and return them as ``(V, 3) float64, (F, 3) int64``.

    Checks shapes, dtypes (vertices real numbers, faces integers), NaN/inf coordinates, that the
    mesh has faces, and that every face index is in ``[0, V)``.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
    faces : (F, 3) array_like of int
    path : str or os.PathLike, optional
        File the arrays came from: errors are then :class:`BadFile` naming it, else :class:`BadInput`.
    what : str
        Name of the thing in messages (e.g. ``"frame 12"``).
    """

    def fail(problem: str, fix: str | None = None) -> SmartShapesError:
        if path is not None:
            return BadFile(path, f"{what}: {problem}" if what != "mesh" else problem, fix)
        return BadInput(f"{what}: {problem}" + (f" ({fix})" if fix else ""))

    V = np.asarray(vertices)
    F = np.asarray(faces)
    if V.dtype.kind not in "fiu":
        raise fail(f"vertices have dtype {V.dtype}, expected floating-point coordinates")
    if V.ndim != 2 or V.shape[1] != 3:
        raise fail(f"vertices have shape {V.shape}, expected (V, 3)")
    if F.dtype.kind not in "iu":
        raise fail(f"faces have dtype {F.dtype}, expected integer vertex indices")
    if F.ndim != 2 or (F.size and F.shape[1] != 3):
        raise fail(f"faces have shape {F.shape}, expected (F, 3) triangles")
    if len(F) == 0:
        raise fail(f"has no faces ({len(V)} vertices)", "a mesh needs triangles; is this a point cloud or a truncated file?")
    V = V.astype(np.float64, copy=False)
    finite = np.isfinite(V).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise fail(f"{bad.size} vertices have NaN or infinite coordinates (first: vertex {int(bad[0])})", "repair or re-export the mesh")
    far = np.abs(V).max(axis=1) > _MAX_COORD if len(V) else np.zeros(0, bool)
    if far.any():
        bad = np.flatnonzero(far)
        raise fail(
            f"{bad.size} vertices are farther than {_MAX_COORD:g} from the origin (first: vertex {int(bad[0])})",
            "the file is corrupt, or its units are absurd; re-export the mesh",
        )
    lo, hi = int(F.min()), int(F.max())
    if lo < 0 or hi >= len(V):
        worst = lo if lo < 0 else hi
        row = int(np.flatnonzero((F == worst).any(axis=1))[0])
        raise fail(
            f"face {row} refers to vertex {worst} but there are only {len(V)} vertices (valid: 0..{len(V) - 1})",
            "the file is truncated or corrupt",
        )
    return V, F.astype(np.int64, copy=False)


def _sniff_mesh_bytes(p: Path, ext: str) -> None:
    """Cheap structural checks trimesh does not make (truncated STL, GLB, OFF, OBJ)."""
    size = p.stat().st_size
    with open(p, "rb") as f:
        head = f.read(84)
        if ext == ".stl":
            ascii_like = head[:5].lower() == b"solid"
            if len(head) == 84:
                (n,) = struct.unpack("<I", head[80:84])
                if 84 + 50 * n == size:
                    return  # a consistent binary STL (even if its header starts with "solid")
                if not ascii_like:
                    raise BadFile(
                        p,
                        f"binary STL header says {n} triangles ({84 + 50 * n} bytes) but the file has {size} bytes",
                        "the file is truncated or corrupt; export it again",
                    )
            if ascii_like:
                f.seek(max(0, size - 1024))
                if b"endsolid" not in f.read().lower():
                    raise BadFile(p, "ASCII STL does not end with 'endsolid': the file is truncated", "export it again")
            elif len(head) < 84:
                raise BadFile(p, f"is too short to be an STL file ({size} bytes)", "export it again")
        elif ext == ".glb":
            if len(head) < 12 or head[:4] != b"glTF":
                raise BadFile(p, "is not a binary glTF file (no 'glTF' magic header)", "export it again as .glb")
            declared = struct.unpack("<I", head[8:12])[0]
            if declared > size:
                raise BadFile(p, f"GLB header says {declared} bytes but the file has {size}: it is truncated", "export it again")
        elif ext == ".off":
            f.seek(0)
            lines = [ln.strip() for ln in f.read().splitlines()]
            lines = [ln for ln in lines if ln and not ln.startswith(b"#")]
            first = lines[0].split() if lines else []
            if not first or not first[0].upper().endswith(b"OFF"):
                raise BadFile(p, "does not start with an 'OFF' header", "export it again as OFF")
            counts = first[1:] or (lines[1].split() if len(lines) > 1 else [])
            body = len(lines) - (1 if first[1:] else 2)
            try:
                nv, nf = int(counts[0]), int(counts[1])
            except (IndexError, ValueError):
                raise BadFile(p, "OFF header has no vertex and face counts", "export it again") from None
            if body < nv + nf:
                raise BadFile(
                    p,
                    f"header says {nv} vertices and {nf} faces but only {max(body, 0)} data lines follow: the file is truncated",
                    "export it again",
                )
        elif ext == ".obj":
            f.seek(max(0, size - 256))
            tail = f.read()
            if not tail.endswith((b"\n", b"\r")):
                last = tail.splitlines()[-1].strip() if tail.strip() else b""
                if _obj_line_cut(last):
                    raise BadFile(
                        p,
                        "ends in the middle of a line: the file looks truncated",
                        "export it again; if it is complete, end it with a newline",
                    )
            f.seek(0)
            data = f.read()
            bad = _OBJ_ZERO_INDEX.search(data)
            if bad is not None:
                line = data.count(b"\n", 0, bad.start()) + 1
                raise BadFile(
                    p,
                    f"line {line}: a face refers to vertex 0, but OBJ indices start at 1 (negative ones count from the end)",
                    "the exporter is broken; export it again",
                )


#: a face (``f``) or line (``l``) element with an index of 0 (vertex, texture or normal): OBJ has none
_OBJ_ZERO_INDEX = re.compile(rb"(?m)^[ \t]*[fl][ \t](?:[^\n#]*?[ \t/])?[+-]?0+(?=[ \t/\r\n#]|$)")


def _obj_line_cut(line: bytes) -> bool:
    """True when an OBJ line without a final newline is visibly incomplete (too few numbers)."""
    tok = line.split()
    if not tok or tok[0] not in (b"v", b"vt", b"vn", b"f"):
        return False
    need = {b"v": 3, b"vn": 3, b"vt": 1, b"f": 3}[tok[0]]
    vals = tok[1:]
    if len(vals) < need:
        return True
    try:
        if tok[0] == b"f":
            [int(v.split(b"/")[0]) for v in vals]
        else:
            [float(v) for v in vals]
    except ValueError:
        return True
    return False


def _load_scene(p: Path, ext: str, *, process: bool, split: bool) -> Any:
    import trimesh

    kwargs: dict[str, Any] = {"process": process}
    if ext == ".obj":
        # maintain_order keeps the file's vertex order and does not split vertices at UV seams
        kwargs.update(maintain_order=True, skip_materials=True)
        if split:
            kwargs.update(split_objects=True, split_groups=True, group_material=False)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return trimesh.load_scene(str(p), **kwargs)
    except Exception as e:
        name = ext.lstrip(".").upper()
        fix = f"the file is truncated, corrupt or not really {name}; export it again"
        if "unexpected length" in str(e):  # trimesh's PLY check of element counts vs data size
            problem = f"is truncated: its data are shorter than the element counts of its {name} header"
        elif isinstance(e, IndexError):
            problem = f"cannot be read as {name}: an index is out of range"
        elif isinstance(e, FileNotFoundError):
            ref = getattr(e, "filename", None) or (e.args[0] if e.args and isinstance(e.args[0], str) else "")
            missing = os.path.basename(str(ref))[:200] or "?"  # the name of the referenced file, not the file's contents
            problem = f"cannot be read as {name}: it refers to a missing file ({missing})"
            fix = "put the files it refers to (buffers, textures) next to it, or export a single .glb"
        else:
            problem = f"cannot be read as {name} ({_lib_message(e)})"
        raise BadFile(p, problem, fix) from e


def _scene_parts(scene: Any, p: Path, fmt: str) -> dict[str, Any]:
    """Node name -> Trimesh in world coordinates (instance transforms applied)."""
    import trimesh

    parts: dict[str, Any] = {}
    other = 0
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry.get(geom_name)
        if not isinstance(geom, trimesh.Trimesh):
            other += 1
            continue
        faces = np.asarray(geom.faces)
        if faces.size == 0:
            continue
        m = trimesh.Trimesh(np.array(geom.vertices, dtype=np.float64), faces.astype(np.int64), process=False, validate=False)
        if not np.allclose(transform, np.eye(4)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m.apply_transform(transform)
        parts[str(node)] = m
    if not parts:
        if other or len(scene.geometry):
            kinds = sorted({type(g).__name__ for g in scene.geometry.values()})
            counts = [len(getattr(g, "vertices", ())) for g in scene.geometry.values()]
            raise BadFile(
                p,
                f"has no triangle faces (its {fmt} data hold {', '.join(kinds)} with {sum(counts)} vertices)",
                "a mesh needs faces; is this a point cloud, or a truncated file?",
            )
        raise BadFile(p, f"holds no {fmt} mesh data", f"the file is truncated or not really {fmt}; export it again")
    return parts


def _validated(m: Any, p: Path, what: str = "mesh") -> Any:
    check_mesh_arrays(m.vertices, m.faces, path=p, what=what)
    return m


def _merge_exact(m: Any) -> Any:
    """Weld bit-identical vertex positions (STL stores every triangle corner separately)."""
    import trimesh

    V = np.asarray(m.vertices)
    uniq, inverse = np.unique(V, axis=0, return_inverse=True)
    F = inverse.reshape(-1)[np.asarray(m.faces)]
    return trimesh.Trimesh(uniq, F, process=False, validate=False)


def load_mesh(path: PathLike, *, process: bool = False) -> Any:
    """Load a triangle mesh from OBJ, PLY, STL, GLB/glTF or OFF and validate it.

    Multi-geometry files (glTF scenes, OBJ files with several objects or materials) are
    concatenated with every node's transform applied; use :func:`load_mesh_parts` to keep
    them apart. OBJ files keep their vertex order (vertices are not split at UV seams); STL
    triangle corners with bit-identical positions are welded so the mesh is connected.

    Parameters
    ----------
    path : str or os.PathLike
    process : bool
        Let trimesh merge duplicate vertices and drop degenerate faces (changes the arrays).

    Returns
    -------
    trimesh.Trimesh
        ``vertices`` (V, 3) float64 in file units, ``faces`` (F, 3) int64.

    Raises
    ------
    MissingFile, UnsupportedFormat, BadFile
        Missing path or folder; extension not in :data:`MESH_FORMATS`; empty, truncated or
        corrupt file, no faces, NaN/inf vertices, face index out of range.
    """
    import trimesh

    p = check_input_file(path, formats=MESH_FORMATS, what="mesh")
    ext = p.suffix.lower()
    _sniff_mesh_bytes(p, ext)
    parts = _scene_parts(_load_scene(p, ext, process=process, split=False), p, ext[1:].upper())
    if len(parts) == 1:
        m = next(iter(parts.values()))
    else:
        ms = list(parts.values())
        offsets = np.cumsum([0] + [len(x.vertices) for x in ms[:-1]])
        V = np.concatenate([np.asarray(x.vertices) for x in ms])
        F = np.concatenate([np.asarray(x.faces) + o for x, o in zip(ms, offsets)])
        m = trimesh.Trimesh(V, F, process=False, validate=False)
    if ext == ".stl" and not process:
        m = _merge_exact(m)
    _validated(m, p)
    m.metadata["file_path"] = str(p)
    return m


def load_mesh_parts(path: PathLike, *, process: bool = False) -> dict[str, Any]:
    """Load a mesh file as named parts: glTF nodes, or OBJ objects (``o``) and groups (``g``).

    Each part is in world coordinates (node transforms applied) and holds only the vertices its
    faces use. OBJ names follow trimesh: ``"<object>_<group>"`` when a group sits inside an
    object. Single-mesh formats (PLY, STL, OFF) give one part named after the file stem.

    Returns
    -------
    dict of str -> trimesh.Trimesh
        In file order where the format keeps one (glTF node order is trimesh's).
    """
    import trimesh

    p = check_input_file(path, formats=MESH_FORMATS, what="mesh")
    ext = p.suffix.lower()
    _sniff_mesh_bytes(p, ext)
    parts = _scene_parts(_load_scene(p, ext, process=process, split=True), p, ext[1:].upper())
    if ext in (".ply", ".stl", ".off") and len(parts) == 1:
        parts = {p.stem: next(iter(parts.values()))}
    out: dict[str, Any] = {}
    for k, (name, m) in enumerate(parts.items()):
        if ext == ".stl" and not process:
            m = _merge_exact(m)
        _validated(m, p, what=f"part {k + 1} of {len(parts)}")  # indices in range before they index anything
        F = np.asarray(m.faces)
        used = np.unique(F)
        if len(used) != len(m.vertices):  # keep only this part's vertices, in file order
            remap = np.full(len(m.vertices), -1, dtype=np.int64)
            remap[used] = np.arange(len(used))
            m = trimesh.Trimesh(np.asarray(m.vertices)[used], remap[F], process=False, validate=False)
        m.metadata["name"] = name
        out[name] = m
    return out


def _mesh_arrays(mesh: Any, what: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    if isinstance(mesh, tuple) and len(mesh) == 2:
        V, F = mesh
    elif hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        V, F = mesh.vertices, mesh.faces
    else:
        raise BadInput(f"{what}: expected a trimesh.Trimesh or a (vertices, faces) pair, got {type(mesh).__name__}")
    return check_mesh_arrays(V, F, what=what)


def _compact_float(a: np.ndarray) -> np.ndarray:
    """float32 when that loses nothing, else float64."""
    a32 = a.astype(np.float32)
    return a32 if np.array_equal(a32.astype(np.float64), a, equal_nan=True) else a.astype(np.float64)


def _ply_bytes(V: np.ndarray, F: np.ndarray) -> bytes:
    Vc = _compact_float(V)
    ptype = "float" if Vc.dtype == np.float32 else "double"
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment written by smartshapes\n"
        f"element vertex {len(V)}\nproperty {ptype} x\nproperty {ptype} y\nproperty {ptype} z\n"
        f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    faces = np.empty(len(F), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"] = 3
    faces["i"] = F
    return header + Vc.astype(Vc.dtype.newbyteorder("<")).tobytes() + faces.tobytes()


def _obj_text(parts: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> str:
    buf = _pyio.StringIO()
    buf.write("# written by smartshapes\n")
    offset = 1
    named = len(parts) > 1 or next(iter(parts)) != ""
    for name, (V, F) in parts.items():
        if named:
            buf.write(f"o {name}\n")
        np.savetxt(buf, V, fmt="v %.17g %.17g %.17g")
        np.savetxt(buf, F + offset, fmt="f %d %d %d")
        offset += len(V)
    return buf.getvalue()


def save_mesh(mesh: Any, path: PathLike) -> Path:
    """Save a mesh atomically; the format comes from the extension (.obj .ply .stl .glb .off).

    OBJ coordinates are written with 17 significant digits and PLY as binary (float32 when that
    is lossless, else float64), so both round-trip exactly through :func:`load_mesh`; STL and
    GLB store float32 by definition. Only the geometry is written (no colours, normals or
    textures).

    Parameters
    ----------
    mesh : trimesh.Trimesh or (vertices (V, 3), faces (F, 3))
    path : str or os.PathLike
    """
    import trimesh

    p = Path(path)
    ext = p.suffix.lower()
    if ext not in _MESH_SAVE_FORMATS:
        raise UnsupportedFormat(p, f"cannot write meshes as {ext or '(no extension)'!r}", "use one of " + ", ".join(_MESH_SAVE_FORMATS))
    V, F = _mesh_arrays(mesh, what=f"mesh to save as {p}")
    if ext == ".ply":
        return write_bytes_atomic(p, _ply_bytes(V, F))
    if ext == ".obj":
        return write_text_atomic(p, _obj_text({"": (V, F)}))
    tm = trimesh.Trimesh(V, F, process=False, validate=False)
    file_type = ext.lstrip(".")
    data = tm.export(file_type=file_type, **({"digits": 17} if ext == ".off" else {}))  # type: ignore[arg-type]  # trimesh's stubs miss its exporters' keywords
    return write_bytes_atomic(p, data if isinstance(data, bytes) else data.encode("utf-8"))  # type: ignore[union-attr]  # not a dict for a mesh export


def save_mesh_parts(parts: Mapping[str, Any], path: PathLike) -> Path:
    """Save named parts so :func:`load_mesh_parts` gives them back: OBJ objects or GLB nodes."""
    import trimesh

    p = Path(path)
    ext = p.suffix.lower()
    if ext not in (".obj", ".glb"):
        raise UnsupportedFormat(p, f"cannot write named parts as {ext or '(no extension)'!r}", "use .obj or .glb")
    if not parts:
        raise BadInput(f"{p}: no parts to write")
    arrays = {}
    for name, m in parts.items():
        if not re.fullmatch(r"[^\s/\\]+", str(name)):
            raise BadInput(f"part name {name!r} cannot be stored: use a name without spaces or slashes")
        arrays[str(name)] = _mesh_arrays(m, what=f"part {name!r}")
    if ext == ".obj":
        return write_text_atomic(p, _obj_text(arrays))
    scene = trimesh.Scene()
    for name, (V, F) in arrays.items():
        scene.add_geometry(trimesh.Trimesh(V, F, process=False, validate=False), node_name=name, geom_name=name)
    return write_bytes_atomic(p, scene.export(file_type="glb"))


# ==========================================================================================
# Heightmaps
# ==========================================================================================


def _finish_heightmap(
    z: np.ndarray,
    p: Path,
    *,
    cell_size: Any,
    origin: Any,
    meta: dict,
) -> Heightmap:
    """Common validation: 2D, at least 2x2, no inf, not all NaN; build the Heightmap."""
    if z.ndim != 2:
        raise BadFile(p, f"holds a {z.ndim}D array of shape {z.shape}, expected a 2D grid (rows, cols)", "save one 2D elevation grid")
    if min(z.shape) < 2:
        raise BadFile(p, f"grid of shape {z.shape} is too small: a heightmap needs at least 2x2 cells")
    if np.isinf(z).any():
        n = int(np.isinf(z).sum())
        r, c = np.argwhere(np.isinf(z))[0]
        raise BadFile(p, f"has {n} infinite values (first at row {r}, column {c})", "mark missing cells as NaN or with a nodata value")
    if not np.isfinite(z).any():
        raise BadFile(p, f"every cell of the {z.shape[0]}x{z.shape[1]} grid is nodata", "check the nodata value; the grid holds no elevation")
    try:
        cs = np.broadcast_to(np.asarray(cell_size, dtype=np.float64), (2,))
        og = np.asarray(origin, dtype=np.float64).reshape(2)
    except (TypeError, ValueError):
        raise BadFile(p, "cell size must be one or two numbers and the origin two numbers") from None
    if not np.all(np.isfinite(cs)) or np.any(cs <= 0) or np.any(cs > _MAX_COORD):
        raise BadFile(
            p, f"cell size must be positive and at most {_MAX_COORD:g}, got {tuple(cs.tolist())}", "fix the georeference or pass cell_size="
        )
    if not np.all(np.isfinite(og)) or np.any(np.abs(og) > _MAX_COORD):
        raise BadFile(p, f"the origin (south-west corner) must be finite, within {_MAX_COORD:g} of 0", "fix the georeference or pass origin=")
    try:
        return Heightmap(z, cell_size=(float(cs[0]), float(cs[1])), origin=(float(origin[0]), float(origin[1])), source=str(p), meta=meta)
    except BadInput as e:  # Heightmap's own checks; re-raised naming the file
        raise BadFile(p, str(e)) from e


#: largest heightmap (cells) the loaders decode by default; see load_heightmap(max_cells=)
MAX_HEIGHTMAP_CELLS = 50_000_000


def _check_cells(p: Path, shape: tuple, max_cells: int) -> None:
    limit = max_cells or MAX_HEIGHTMAP_CELLS
    try:
        n = math.prod(int(x) for x in shape)
    except (TypeError, ValueError):
        raise BadFile(p, "announces a grid shape that is not a list of sizes") from None
    if n > limit:
        raise BadFile(
            p,
            f"announces a grid of {'x'.join(str(int(x)) for x in shape)} = {n} cells, more than the {limit} allowed",
            "pass max_cells= to load_heightmap if the grid is real, or resample it",
        )


def _numeric_grid(a: np.ndarray, p: Path) -> np.ndarray:
    kind = a.dtype.kind
    if a.dtype.hasobject:
        raise BadFile(p, "holds Python objects (dtype object), not elevations", "save a float or integer array")
    if kind == "c":
        raise BadFile(p, f"holds complex numbers (dtype {a.dtype}), not elevations", "save the real part as float")
    if kind == "b":
        raise BadFile(p, "holds booleans (a mask?), not elevations", "save float or integer elevations")
    if kind not in "iuf":
        raise BadFile(p, f"has dtype {a.dtype}, expected float or integer elevations", "save a numeric 2D array")
    return a


def _apply_nodata(a: np.ndarray, nodata: float | None) -> np.ndarray:
    """Float64 copy of ``a`` with cells equal to ``nodata`` (compared in the file's dtype) set to NaN."""
    z = a.astype(np.float64)
    if nodata is None or (isinstance(nodata, float) and math.isnan(nodata)):
        return z
    if a.dtype.kind == "f":
        with np.errstate(over="ignore"):
            mask = a == a.dtype.type(nodata)
    else:
        mask = z == float(nodata)
    z[mask] = np.nan
    return z


def _load_npy(p: Path, nodata: float | None, max_cells: int = 0) -> tuple[np.ndarray, dict]:
    try:
        with open(p, "rb") as fh:  # the header first: a tiny file may announce a huge array
            version = np.lib.format.read_magic(fh)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, _, _ = read(fh, max_header_size=65536) if version != (1, 0) else read(fh)
    except Exception as e:
        raise BadFile(p, f"is not a .npy array ({_lib_message(e)})", "the file is truncated or corrupt; save it again") from e
    _check_cells(p, shape, max_cells)
    try:
        a = np.load(p, allow_pickle=False)
    except ValueError as e:
        if "allow_pickle" in str(e):
            raise BadFile(p, "holds Python objects (dtype object), not elevations", "save a float or integer array") from e
        raise BadFile(p, "is not a complete .npy array", "the file is truncated or corrupt; save it again") from e
    except Exception as e:  # numpy's messages quote the header bytes: not repeated here
        raise BadFile(p, f"cannot be read as .npy ({_lib_message(e)})", "the file is truncated or corrupt; save it again") from e
    if not isinstance(a, np.ndarray):
        raise BadFile(p, "is not a single .npy array", "save one 2D array with numpy.save")
    _numeric_grid(a, p)
    return _apply_nodata(a, nodata), {"format": "npy", "dtype": str(a.dtype)}


def _load_png(
    p: Path, nodata: float | None, z_scale: float | None, z_range: tuple[float, float] | None, max_cells: int = 0
) -> tuple[np.ndarray, dict, tuple | None, tuple | None]:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(p) as im:
            _check_cells(p, (im.size[1], im.size[0]), max_cells)  # before decoding: PNGs compress zeros 1000:1
            im.load()
            mode = im.mode
            text = dict(getattr(im, "text", {}) or {})
            a = np.asarray(im)
    except SmartShapesError:
        raise
    except UnidentifiedImageError as e:
        raise BadFile(p, "is not a PNG image Pillow can read", "the file is corrupt or not an image") from e
    except Image.DecompressionBombError as e:
        raise BadFile(p, "has more pixels than Pillow's safety limit", "raise PIL.Image.MAX_IMAGE_PIXELS or save as .npy/.tif") from e
    except (OSError, SyntaxError, ValueError) as e:
        raise BadFile(p, f"cannot be decoded as PNG ({_lib_message(e)})", "the file is truncated or corrupt; save it again") from e
    alpha = None
    if mode in ("I;16", "I;16B", "I;16L", "I;16N"):
        bits = 16
    elif mode == "I":
        bits = 16 if a.size and a.max() <= 65535 and a.min() >= 0 else 32
    elif mode == "L":
        bits = 8
    elif mode == "LA":
        bits, alpha = 8, a[..., 1]
        a = a[..., 0]
    elif mode == "F":
        bits = 32
    else:
        raise BadFile(
            p,
            f"is a {mode} image; a heightmap PNG must be grayscale (8- or 16-bit)",
            "convert it to 16-bit grayscale, e.g. numpy + Pillow Image.fromarray(z.astype('uint16'))",
        )
    meta: dict[str, Any] = {"format": "png", "mode": mode, "bits": bits}
    stored = None
    if _PNG_META_KEY in text:
        stored = loads_json(text[_PNG_META_KEY], where=p, format="smartshapes.heightmap.png", what=f"'{_PNG_META_KEY}' text chunk")
    raw = a.astype(np.float64)
    if z_scale is not None and z_range is not None:
        raise BadInput("give either z_scale or z_range, not both")
    if z_scale is not None:
        z = raw * float(z_scale)
        meta["vertical"] = f"raw * {z_scale}"
    elif z_range is not None:
        lo, hi = float(z_range[0]), float(z_range[1])
        z = lo + raw / float(2**bits - 1) * (hi - lo)
        meta["vertical"] = f"0..{2**bits - 1} -> {lo}..{hi}"
    elif stored is not None:
        lo, hi = float(stored["z_min"]), float(stored["z_max"])
        c0, c1 = int(stored["code_min"]), int(stored["code_max"])
        z = lo + (raw - c0) / max(c1 - c0, 1) * (hi - lo)
        meta["vertical"] = f"codes {c0}..{c1} -> {lo}..{hi} (stored)"
        if stored.get("nodata_code") is not None:
            z[raw == float(stored["nodata_code"])] = np.nan
    else:
        z = raw
        meta["vertical"] = "raw integer values"
    if nodata is not None:
        z[raw == float(nodata)] = np.nan
    if alpha is not None:
        z[alpha == 0] = np.nan
    cell = tuple(stored["cell_size"]) if stored and "cell_size" in stored else None
    origin = tuple(stored["origin"]) if stored and "origin" in stored else None
    return z, meta, cell, origin


def _tiff_georef(p: Path, tags: dict[int, Any], geokeys: dict | None, rows: int) -> tuple[tuple | None, tuple | None, bool, dict]:
    """Cell size, SW origin and whether rows run south->north, from GeoTIFF tags (33550, 33922, 34264)."""
    meta: dict[str, Any] = {}
    pixel_is_point = False
    if geokeys:
        raster = geokeys.get("GTRasterTypeGeoKey")
        pixel_is_point = raster is not None and int(raster) == 2
        for key in ("ProjectedCSTypeGeoKey", "GeographicTypeGeoKey"):
            code = geokeys.get(key)
            if code is not None and 1024 <= int(code) < 32767:
                meta["crs"] = f"EPSG:{int(code)}"
                meta["crs_kind"] = "projected" if key.startswith("Projected") else "geographic"
                break
        if "crs" not in meta and geokeys.get("GTModelTypeGeoKey") is not None:
            meta["crs_kind"] = "geographic" if int(geokeys["GTModelTypeGeoKey"]) == 2 else "projected"
    scale = tags.get(33550)
    tie = tags.get(33922)
    affine = tags.get(34264)
    half = 0.5 if pixel_is_point else 0.0  # PixelIsPoint tie points sit on cell centres
    if scale is not None:
        sx, sy = float(scale[0]), float(scale[1])
        if not (sx > 0 and sy != 0 and math.isfinite(sx) and math.isfinite(sy)):
            raise BadFile(p, f"ModelPixelScaleTag has a degenerate pixel size {tuple(scale[:2])}", "fix the georeference or pass cell_size=")
        if tie is None or len(tie) < 6:
            return (sx, abs(sy)), None, sy < 0, meta
        if len(tie) > 6:
            meta["georef_note"] = "several tie points: only the first is used"
        i, j, x, y = float(tie[0]), float(tie[1]), float(tie[3]), float(tie[4])
        left = x - (i + half) * sx
        if sy > 0:  # standard: world y decreases down the rows, row 0 north
            top = y + (j + half) * sy
            return (sx, sy), (left, top - rows * sy), False, meta
        bottom = y - (j + half) * -sy  # a negative y scale means row 0 is the southern edge
        return (sx, -sy), (left, bottom), True, meta
    if affine is not None and len(affine) >= 16:
        a, b, _, d, e, f = (float(v) for v in affine[:6])
        if abs(b) > 0 or abs(e) > 0:
            raise BadFile(p, "is a rotated GeoTIFF (ModelTransformationTag with rotation terms)", "resample it to a north-up grid (gdalwarp)")
        sx, sy = a, float(affine[5])
        if sx <= 0 or sy == 0:
            raise BadFile(p, f"ModelTransformationTag has a degenerate pixel size ({sx}, {sy})")
        left = d - half * sx
        if sy < 0:  # usual north-up: y decreases with row
            top = float(affine[7]) - half * sy
            return (sx, -sy), (left, top + rows * sy), False, meta
        return (sx, sy), (left, float(affine[7]) - half * sy), True, meta
    return None, None, False, meta


def _load_tiff(p: Path, nodata: float | None, max_cells: int = 0) -> tuple[np.ndarray, dict, tuple | None, tuple | None]:
    import tifffile

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with tifffile.TiffFile(p) as tf:
                page = tf.pages[0]
                spp = int(getattr(page, "samplesperpixel", 1))
                if spp > 1:
                    raise BadFile(
                        p, f"has {spp} samples per pixel (a colour image?); a heightmap TIFF has one band", "export a single-band elevation TIFF"
                    )
                _check_cells(p, tuple(page.shape), max_cells)  # before decoding: compressed zeros are tiny
                a = page.asarray()
                tags = {t.code: t.value for t in page.tags.values()}  # type: ignore[union-attr]  # the first page is a TiffPage
                geokeys = tf.geotiff_metadata if tf.is_geotiff else None
                n_pages = len(tf.pages)
    except SmartShapesError:
        raise
    except Exception as e:
        raise BadFile(p, f"cannot be read as TIFF ({_lib_message(e)})", "the file is truncated or corrupt; export it again") from e
    _numeric_grid(a, p)
    a = np.squeeze(a) if a.ndim > 2 else a
    meta: dict[str, Any] = {"format": "tiff", "dtype": str(a.dtype)}
    if n_pages > 1:
        meta["pages"] = n_pages
        meta["note"] = "only the first page is read"
    file_nodata = None
    if 42113 in tags:
        s = str(tags[42113]).strip().strip("\x00")
        try:
            file_nodata = float(s)
        except ValueError as e:
            raise BadFile(p, "GDAL_NODATA tag (42113) is not a number", "fix the tag or pass nodata=") from e
        meta["nodata"] = file_nodata
    z = _apply_nodata(a, nodata if nodata is not None else file_nodata) if a.ndim == 2 else a.astype(np.float64)
    if a.ndim != 2:
        return z, meta, None, None
    cell, origin, flip, geo = _tiff_georef(p, tags, geokeys, a.shape[0])
    meta.update(geo)
    if flip:
        z = z[::-1].copy()
    return z, meta, cell, origin


_ASC_KEYS = {
    "ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter",
    "cellsize", "dx", "dy", "xdim", "ydim", "nodata_value", "nodata", "byteorder",
}  # fmt: skip
_MAX_COORD = 1e9  # largest |coordinate| or cell size of a georeference (metres or degrees)
_MAX_GRID_SIDE = 10_000_000  # largest ncols / nrows
_ASC_FIX = "an ESRI ASCII header has ncols, nrows, xllcorner|xllcenter, yllcorner|yllcenter, cellsize (or dx, dy), NODATA_value"


def _load_asc(p: Path, nodata: float | None, max_cells: int = 0) -> tuple[np.ndarray, dict, tuple, tuple]:
    raw = p.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise BadFile(p, f"is not a text file (byte {raw[e.start]:#04x} at offset {e.start})", "an ESRI ASCII grid is plain text") from e
    lines = text.splitlines()
    header: dict[str, tuple[str, int]] = {}
    i = 0
    while i < len(lines):
        toks = lines[i].split()
        if not toks:
            i += 1
            continue
        try:
            float(toks[0])
            break  # first data line
        except ValueError:
            pass
        key = toks[0].lower()
        if key not in _ASC_KEYS:
            raise BadFile(p, f"line {i + 1}: expected a header key ({', '.join(sorted(_ASC_KEYS))}) or a row of numbers", _ASC_FIX)
        if len(toks) != 2:
            raise BadFile(p, f"line {i + 1}: header key {key} needs exactly one value, got {len(toks) - 1}", _ASC_FIX)
        if key in header:
            raise BadFile(p, f"line {i + 1}: header key {key} appears twice")
        header[key] = (toks[1], i + 1)
        i += 1

    def num(key: str, *, integer: bool = False, allow_nan: bool = False) -> float:
        s, ln = header[key]
        try:
            v = float(s)
        except ValueError:
            raise BadFile(p, f"line {ln}: {key} must be a number") from None
        if allow_nan and math.isnan(v):
            return v
        if not math.isfinite(v) or abs(v) > _MAX_COORD:
            raise BadFile(p, f"line {ln}: {key} must be a finite number of magnitude at most {_MAX_COORD:g}")
        if integer and (v != int(v) or not 1 <= v <= _MAX_GRID_SIDE):
            raise BadFile(p, f"line {ln}: {key} must be a whole number in 1..{_MAX_GRID_SIDE}")
        return v

    if "dx" not in header and "xdim" in header:
        header["dx"] = header.pop("xdim")
    if "dy" not in header and "ydim" in header:
        header["dy"] = header.pop("ydim")
    missing = [k for k in ("ncols", "nrows") if k not in header]
    if not any(k in header for k in ("xllcorner", "xllcenter")):
        missing.append("xllcorner")
    if not any(k in header for k in ("yllcorner", "yllcenter")):
        missing.append("yllcorner")
    if "cellsize" not in header and not ("dx" in header and "dy" in header):
        missing.append("cellsize")
    if missing:
        what = "has no header" if not header else "header lacks " + ", ".join(missing)
        raise BadFile(p, f"{what}: not an ESRI ASCII grid", _ASC_FIX)
    for a, b in (("xllcorner", "xllcenter"), ("yllcorner", "yllcenter")):
        if a in header and b in header:
            raise BadFile(p, f"header has both {a} and {b}; keep one")
    ncols, nrows = int(num("ncols", integer=True)), int(num("nrows", integer=True))
    if "cellsize" in header:
        dx = dy = num("cellsize")
    else:
        dx, dy = num("dx"), num("dy")
    if not (dx > 0 and dy > 0 and math.isfinite(dx) and math.isfinite(dy)):
        raise BadFile(p, f"cell size must be positive, got ({dx}, {dy})")
    x0 = num("xllcorner") if "xllcorner" in header else num("xllcenter") - 0.5 * dx
    y0 = num("yllcorner") if "yllcorner" in header else num("yllcenter") - 0.5 * dy
    nd_key = "nodata_value" if "nodata_value" in header else ("nodata" if "nodata" in header else None)
    file_nodata = num(nd_key, allow_nan=True) if nd_key else None

    # data: one row per line (the usual layout) or rows wrapped over several lines, converted
    # line by line into the preallocated grid (no list of all tokens: memory ~ the grid)
    expected = nrows * ncols
    _check_cells(p, (nrows, ncols), max_cells)
    z = np.empty(expected, dtype=np.float64)
    counts_l: list[int] = []
    linenos: list[int] = []
    filled = 0
    for j in range(i, len(lines)):
        toks = lines[j].split()
        if not toks:
            continue
        counts_l.append(len(toks))
        linenos.append(j + 1)
        if 0 <= filled and filled + len(toks) <= expected:
            try:
                z[filled : filled + len(toks)] = np.array(toks, dtype=np.float64)
            except ValueError:
                for c, t in enumerate(toks):
                    try:
                        float(t)
                    except ValueError:
                        raise BadFile(p, f"line {j + 1}, value {c + 1}: expected a number", "fix or remove that value") from None
                raise
            filled += len(toks)
        else:
            filled = -1  # more values than the header announces: only count them from here on
    counts = np.asarray(counts_l, dtype=np.int64)
    total = int(counts.sum())
    if total != expected:  # rows wrapped over several lines are fine as long as the total is right
        bad = np.flatnonzero(counts != ncols)
        first_bad = (f"line {linenos[int(bad[0])]} has {int(counts[bad[0]])} values, expected {ncols} (ncols)") if bad.size else ""
        if len(counts) < nrows:
            full = int(bad[0]) if bad.size else len(counts)
            msg = f"is truncated: {full} complete rows of values found, expected {nrows} (nrows)"
            raise BadFile(p, msg + (f"; {first_bad}" if bad.size else ""), "the file was cut short; copy or export it again")
        if bad.size:
            raise BadFile(p, first_bad, "fix that row or the ncols header")
        raise BadFile(p, f"has {len(counts)} rows of values, expected {nrows} (nrows)", "fix the nrows header or remove the extra rows")
    z = z.reshape(nrows, ncols)  # type: ignore[assignment]
    nd = nodata if nodata is not None else file_nodata
    if nd is not None and math.isfinite(nd):
        z[z == nd] = np.nan
    meta = {"format": "asc", "nodata": file_nodata}
    return z, meta, (dx, dy), (x0, y0)


def load_heightmap(
    path: PathLike,
    *,
    cell_size: float | tuple[float, float] | None = None,
    origin: tuple[float, float] | None = None,
    nodata: float | None = None,
    z_scale: float | None = None,
    z_range: tuple[float, float] | None = None,
    max_cells: int = 0,
) -> Heightmap:
    """Load an elevation grid from .npy, .png, .tif/.tiff or ESRI ASCII .asc, validated.

    Conventions of the result (:class:`~smartshapes.core.heightmap.Heightmap`): row 0 north,
    column 0 west, ``origin`` the south-west corner of the grid, nodata as NaN.

    Per format:

    - ``.npy``: a 2D float or integer array; no georeference (cell size 1 unless given).
    - ``.png``: 8- or 16-bit grayscale. **Vertical scale**: the raw integer codes are the
      elevations unless ``z_scale`` (elevation = code * z_scale) or ``z_range`` (code 0 ->
      z_range[0], the largest code 255/65535 -> z_range[1]) is given. PNGs written by
      :func:`save_heightmap` carry their metric range, cell size and origin in a text chunk, so
      they load back in metres. An alpha channel of 0 marks nodata.
    - ``.tif``: single band; GeoTIFF ModelPixelScaleTag (33550) + ModelTiepointTag (33922), or a
      north-up ModelTransformationTag (34264), give cell size and origin; GDAL_NODATA (42113)
      the nodata value; the EPSG code goes to ``meta["crs"]``. Geographic grids keep their cell
      size in degrees.
    - ``.asc``: header keys case-insensitive (ncols, nrows, xllcorner|xllcenter,
      yllcorner|yllcenter, cellsize or dx/dy, NODATA_value); every row count is checked.

    Parameters
    ----------
    path : str or os.PathLike
    cell_size : float or (dx, dy), optional
        Overrides the file's cell size (world units per cell); default from the file, else 1.
    origin : (x0, y0), optional
        Overrides the file's south-west corner; default from the file, else (0, 0).
    nodata : float, optional
        A value (in the file's units, raw code for PNG) to read as NaN, replacing the file's own.
    z_scale, z_range : optional
        PNG vertical scale, see above.
    max_cells : int, optional
        Largest grid accepted, checked from the header before anything is decoded (default
        :data:`MAX_HEIGHTMAP_CELLS`, 50 million cells: 400 MB of float64; a 1.7 MB compressed
        TIFF can announce 400 million).

    Returns
    -------
    Heightmap
        ``meta`` holds ``format`` and what the file said (``nodata``, ``crs``, PNG ``vertical``).

    Raises
    ------
    MissingFile, UnsupportedFormat, BadFile
        Also for wrong dtypes (strings, objects, complex, booleans), non-2D arrays, infinite
        values, an all-nodata grid and inconsistent ESRI ASCII row/column counts.
    """
    p = check_input_file(path, formats=HEIGHTMAP_FORMATS, what="heightmap")
    ext = p.suffix.lower()
    file_cell: tuple | None = None
    file_origin: tuple | None = None
    if ext != ".png" and (z_scale is not None or z_range is not None):
        raise BadInput(f"{p}: z_scale and z_range only apply to PNG heightmaps")
    if ext == ".npy":
        z, meta = _load_npy(p, nodata, max_cells)
    elif ext == ".png":
        z, meta, file_cell, file_origin = _load_png(p, nodata, z_scale, z_range, max_cells)
    elif ext in (".tif", ".tiff"):
        z, meta, file_cell, file_origin = _load_tiff(p, nodata, max_cells)
    else:
        z, meta, file_cell, file_origin = _load_asc(p, nodata, max_cells)
    cs = cell_size if cell_size is not None else (file_cell if file_cell is not None else (1.0, 1.0))
    og = origin if origin is not None else (file_origin if file_origin is not None else (0.0, 0.0))
    return _finish_heightmap(z, p, cell_size=cs, origin=og, meta=meta)


def _hm_check(hm: Any) -> Heightmap:
    if not isinstance(hm, Heightmap):
        raise BadInput(f"save_heightmap needs a Heightmap, got {type(hm).__name__}")
    if not np.isfinite(hm.z).any():
        raise BadInput(f"{hm.source}: every cell is NaN; nothing to save")
    return hm


def _asc_text(hm: Heightmap) -> str:
    z = hm.z
    finite = np.isfinite(z)
    vals = z[finite]
    nodata = -9999.0
    while np.any(vals == nodata):  # pick a nodata value no real cell uses
        nodata = nodata * 10 - 9
    # integers as such, anything else with 17 significant digits so float64 values read back exactly
    fmt = "%d" if np.all(vals == np.round(vals)) and np.all(np.abs(vals) < 2**53) else "%.17g"
    dx, dy = hm.cell_size
    rows, cols = hm.shape
    buf = _pyio.StringIO()
    buf.write(f"ncols {cols}\nnrows {rows}\nxllcorner {hm.origin[0]!r}\nyllcorner {hm.origin[1]!r}\n")
    buf.write(f"cellsize {dx!r}\n" if dx == dy else f"dx {dx!r}\ndy {dy!r}\n")
    buf.write(f"NODATA_value {int(nodata) if nodata == int(nodata) else nodata!r}\n")
    np.savetxt(buf, np.where(finite, z, nodata), fmt=fmt, delimiter=" ")
    return buf.getvalue()


def _png_bytes(hm: Heightmap) -> bytes:
    from PIL import Image, PngImagePlugin

    z = hm.z
    finite = np.isfinite(z)
    lo, hi = float(np.min(z[finite])), float(np.max(z[finite]))
    base = 1 if not finite.all() else 0  # code 0 is reserved for nodata when there is any
    top = 65535
    span = hi - lo
    t = (z - lo) / span if span > 0 else np.zeros_like(z)
    codes = np.where(finite, np.rint(base + np.nan_to_num(t) * (top - base)), 0).astype(np.uint16)
    info = PngImagePlugin.PngInfo()
    info.add_text(
        _PNG_META_KEY,
        json.dumps(
            {
                "version": 1,
                "z_min": lo,
                "z_max": hi,
                "code_min": base,
                "code_max": top,
                "nodata_code": 0 if base else None,
                "cell_size": list(hm.cell_size),
                "origin": list(hm.origin),
            }
        ),
    )
    buf = _pyio.BytesIO()
    Image.fromarray(codes).save(buf, format="PNG", pnginfo=info)
    return buf.getvalue()


def _tiff_bytes(hm: Heightmap) -> bytes:
    import tifffile

    rows, _ = hm.shape
    dx, dy = hm.cell_size
    x0, y0 = hm.origin
    data = _compact_float(hm.z)
    geokeys = [1, 1, 0, 1, 1025, 0, 1, 1]  # GTRasterTypeGeoKey = RasterPixelIsArea
    crs = str(hm.meta.get("crs", ""))
    if crs.upper().startswith("EPSG:") and crs[5:].isdigit():
        kind = hm.meta.get("crs_kind", "projected")
        key = 2048 if kind == "geographic" else 3072
        geokeys = [1, 1, 0, 3, 1024, 0, 1, 2 if kind == "geographic" else 1, 1025, 0, 1, 1, key, 0, 1, int(crs[5:])]
    extratags = [
        (33550, "d", 3, (dx, dy, 0.0), True),
        (33922, "d", 6, (0.0, 0.0, 0.0, x0, y0 + rows * dy, 0.0), True),
        (34735, "H", len(geokeys), tuple(geokeys), True),
        (42113, "s", 0, "nan", True),
    ]
    buf = _pyio.BytesIO()
    tifffile.imwrite(buf, data, photometric="minisblack", compression="zlib", extratags=extratags)
    return buf.getvalue()


def save_heightmap(hm: Heightmap, path: PathLike) -> Path:
    """Save a heightmap atomically as .npy, .asc, .png or .tif (format from the extension).

    - ``.npy``: the grid only (float32 when lossless, else float64), NaN nodata; cell size and
      origin are not stored.
    - ``.asc``: ESRI ASCII with ``xllcorner``/``yllcorner``, ``cellsize`` (or ``dx``/``dy``) and a
      ``NODATA_value`` that no valid cell uses; values written without loss.
    - ``.png``: 16-bit grayscale, the finite range mapped to codes 0..65535 (1..65535 when some
      cells are nodata, code 0 marking them); the metric range, cell size and origin go into a
      text chunk, so :func:`load_heightmap` recovers metres to within (max - min) / 65534.
    - ``.tif``: float32/float64 GeoTIFF with pixel scale, tie point (row 0 north), NaN nodata
      (GDAL_NODATA ``nan``) and the EPSG code of ``meta["crs"]`` when there is one.
    """
    hm = _hm_check(hm)
    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".npy":
        with atomic_write(p, "wb") as f:
            np.save(f, _compact_float(hm.z), allow_pickle=False)
        return p
    if ext == ".asc":
        return write_text_atomic(p, _asc_text(hm))
    if ext == ".png":
        return write_bytes_atomic(p, _png_bytes(hm))
    if ext in (".tif", ".tiff"):
        return write_bytes_atomic(p, _tiff_bytes(hm))
    raise UnsupportedFormat(p, f"cannot write heightmaps as {ext or '(no extension)'!r}", "use .npy, .asc, .png or .tif")


# ==========================================================================================
# describe / info
# ==========================================================================================


def _mesh_summary(m: Any) -> dict:
    import trimesh

    V = np.asarray(m.vertices)
    F = np.asarray(m.faces)
    used = np.unique(F)
    comps = trimesh.graph.connected_components(m.edges_unique, nodes=used, engine="scipy")
    closed = bool(m.is_watertight)
    d: dict[str, Any] = {
        "vertices": int(len(V)),
        "faces": int(len(F)),
        "bounds": [V.min(axis=0).tolist(), V.max(axis=0).tolist()],
        "area": float(m.area),
        "closed": closed,
        "components": int(len(comps)),
    }
    if closed:
        d["volume"] = float(m.volume)
    if len(used) != len(V):
        d["unreferenced_vertices"] = int(len(V) - len(used))
    return d


def _npz_summary(p: Path) -> dict:
    try:
        with np.load(p, allow_pickle=False) as z:
            files = list(z.files)
            if "vertices" in files and "faces" in files:
                m = _trimesh_from(check_mesh_arrays(z["vertices"], z["faces"], path=p))
                return {"kind": "mesh", "format": "npz", **_mesh_summary(m)}
            if any(re.fullmatch(r"vertices_\d+", k) for k in files) or ("vertices" in files and z["vertices"].ndim == 3):
                return {}
            arrays = {}
            for k in files:
                a = z[k]
                arrays[k] = {"shape": list(a.shape), "dtype": str(a.dtype)}
            return {"kind": "arrays", "format": "npz", "arrays": arrays}
    except SmartShapesError:
        raise
    except Exception as e:
        raise _npz_error(p, e) from e


def _trimesh_from(VF: tuple[np.ndarray, np.ndarray]) -> Any:
    import trimesh

    return trimesh.Trimesh(VF[0], VF[1], process=False, validate=False)


def _describe_element(obj: dict, path: Path) -> dict[str, Any]:
    from smartshapes.core.coherency import summarize
    from smartshapes.core.element import Element

    root = Element.from_json(json.dumps(obj), where=str(path))
    return {"kind": "complex object", "format": obj["format"], **summarize(root, _element_checks(root))}


#: root element type -> ``"module:function"`` giving the CoherencyChecks of such an object
#: (``fn(root) -> CoherencyChecks``), imported only when one is described, in addition to the
#: tools' own (:attr:`smartshapes.manifest.ToolSpec.element_checks`; an entry here takes precedence)
ELEMENT_CHECKS: dict[str, str] = {}


def _element_checks(root: Any) -> Any:
    """The coherency checks of an element file's tool, or None when its root type is not a known one."""
    from smartshapes import manifest

    ref = ELEMENT_CHECKS.get(root.type) or manifest.element_checks(root.type)
    if ref is None:
        return None
    return manifest.resolve(ref)(root)


#: ``"format"`` field of a JSON file -> ``fn(obj, path) -> dict`` (or ``"module:function"``) used by
#: :func:`describe`. The tools declare their JSON formats (worlds, palettes, controller networks) in
#: their :class:`~smartshapes.manifest.ToolSpec`; :func:`describe` imports only the one a file needs.
#: An entry here takes precedence over the manifest.
JSON_DESCRIBERS: dict[str, Any] = {"smartshapes.element": _describe_element}


#: file extension -> ``"module:function"`` of a binary format describer, ``fn(path) -> dict``, in
#: addition to the tools' own (:attr:`smartshapes.manifest.ToolSpec.extensions`), imported only when
#: such a file is described, so core never imports the tools.
EXTENSION_DESCRIBERS: dict[str, str] = {}


def _extension_describers() -> dict[str, str]:
    from smartshapes import manifest

    return {**manifest.extension_describers(), **EXTENSION_DESCRIBERS}


def _json_describer(fmt: Any) -> Any:
    """The describer of JSON format ``fmt`` (a function), or None."""
    from smartshapes import manifest

    if not isinstance(fmt, str):
        return None
    fn = JSON_DESCRIBERS.get(fmt)
    if fn is None:
        fn = manifest.json_describer(fmt)
    return manifest.resolve(fn) if isinstance(fn, str) else fn


def describe(path: PathLike) -> dict:
    """Sniff what ``path`` is and summarise it as a JSON-able dict (``smartshapes info FILE``).

    ``kind`` is one of ``"mesh"`` (vertex/face counts, bounds, area, closed, components, volume
    when closed), ``"heightmap"`` (:meth:`Heightmap.stats`), ``"sequence"`` (a folder of numbered
    frames or one NPZ of frames: frame count, vertex count range, first/last frame), ``"json"``
    (top-level keys), ``"arrays"`` (an NPZ/NPY of other arrays: names, shapes, dtypes).

    Raises
    ------
    MissingFile, UnsupportedFormat, BadFile
        As the matching loader does.
    """
    p = Path(path)
    if not p.exists():
        raise MissingFile(p, "does not exist", _suggest(p))
    base: dict[str, Any] = {"path": str(p)}
    if p.is_dir():
        from smartshapes.core.sequence import MeshSequence

        return {**base, **MeshSequence(p).describe()}
    ext = p.suffix.lower()
    extensions = _extension_describers()
    known = MESH_FORMATS + HEIGHTMAP_FORMATS + (".json", ".geojson", ".npz") + tuple(extensions)
    p = check_input_file(p, formats=known, what="smartshapes")
    base["bytes"] = int(p.stat().st_size)
    if ext in extensions:
        from smartshapes import manifest

        return {**base, **manifest.resolve(extensions[ext])(p)}
    if ext in MESH_FORMATS:
        m = load_mesh(p)
        return {**base, "kind": "mesh", "format": ext.lstrip("."), **_mesh_summary(m)}
    if ext in (".json", ".geojson"):
        obj = load_json(p)
        d: dict[str, Any] = {**base, "kind": "json", "type": type(obj).__name__}
        fmt = obj.get("format") if isinstance(obj, dict) else None
        describer = _json_describer(fmt)
        if describer is not None:
            from smartshapes.core.validate import guarded, redact

            try:
                return {**base, **guarded(p, str(fmt), lambda: describer(obj, p), doc=obj)}
            except SmartShapesError as e:
                problem = e.problem if isinstance(e, BadFile) else redact(str(e), obj)
                raise BadFile(p, problem, "the file does not follow its declared format") from None
        if isinstance(obj, dict):
            d["keys"] = list(obj.keys())
        elif isinstance(obj, list):
            d["length"] = len(obj)
        return d
    if ext == ".npz":
        d = _npz_summary(p)
        if d:
            return {**base, **d}
        from smartshapes.core.sequence import MeshSequence

        return {**base, **MeshSequence(p).describe()}
    if ext == ".npy":
        try:
            hdr = np.load(p, mmap_mode="r", allow_pickle=False)
            shape, dtype = hdr.shape, hdr.dtype
            del hdr
        except Exception:
            shape, dtype = None, None  # let load_heightmap produce the precise error
        if shape is not None and (len(shape) != 2 or dtype.kind not in "iuf"):
            return {**base, "kind": "arrays", "format": "npy", "arrays": {"": {"shape": list(shape), "dtype": str(dtype)}}}
    hm = load_heightmap(p)
    d = {**base, **hm.stats(), "format": hm.meta.get("format")}
    for k in ("crs", "vertical", "nodata"):
        if k in hm.meta and hm.meta[k] is not None:
            d[k] = hm.meta[k]
    return d


def _fmt_value(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return str(v).lower() if isinstance(v, bool) else "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        if len(v) > 12 and all(not isinstance(x, (list, dict)) for x in v):
            return "[" + ", ".join(_fmt_value(x) for x in v[:10]) + f", ... ({len(v)} items)]"
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    return str(v)


def format_description(d: Mapping[str, Any], *, indent: int = 0) -> str:
    """Render a :func:`describe` dict as aligned ``key: value`` lines for humans."""
    if not d:
        return ""
    width = max(len(str(k)) for k in d)
    pad = " " * indent
    out = []
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.append(f"{pad}{k}:")
            sub = format_description(v, indent=indent + 2)
            if sub:
                out.append(sub)
        else:
            out.append(f"{pad}{str(k).ljust(width)} : {_fmt_value(v)}")
    return "\n".join(out)
