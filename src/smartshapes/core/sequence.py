"""Mesh sequences (liquid animations): lazily loaded, validated frames (thesis 4.3, input of fluids).

A liquid animation is a list of independent triangle meshes, one per frame, with no vertex
correspondence between frames (thesis 4.3.1). :class:`MeshSequence` reads one without ever
holding it all in memory: it lists the frames at construction, loads a frame when it is asked
for, validates it, and keeps a few recent ones in a small LRU cache.

Layouts read
------------
folder of numbered files
    ``frame_0000.npz``, ``water_0001.obj``, ``splash12.ply`` ...: any prefix, the number is the
    run of digits just before the extension, frames are sorted numerically. NPZ frames hold
    ``vertices`` (V, 3) float and ``faces`` (F, 3) int (the layout of ``shared/data/fluids``);
    mesh frames may be ``.obj .ply .stl .off``. One format and one prefix per folder (pass
    ``prefix=`` to pick a series); missing numbers are reported in :attr:`MeshSequence.gaps`.
    Hidden files (``.name``) and files without a trailing number are ignored.
single ``.npz``
    Either per-frame keys ``vertices_<n>`` and ``faces_<n>`` for every frame number ``n``
    (optional scalar ``frame_count`` checked against them; written by :func:`save_sequence`),
    or ``vertices`` (T, V, 3) with ``faces`` (F, 3) shared by all frames or (T, F, 3).
    Per-frame keys load lazily, one frame at a time; the (T, V, 3) layout is read whole on first
    use (it is meant for short, fixed-topology animations).
"""

from __future__ import annotations

import os
import re
import threading
import zipfile
from collections import OrderedDict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import numpy as np

from smartshapes.core import io as _io
from smartshapes.core.folders import atomic_folder
from smartshapes.errors import BadFile, BadInput, MissingFile

__all__ = ["FRAME_FORMATS", "Frame", "MeshSequence", "save_sequence"]

FRAME_FORMATS: tuple[str, ...] = (".npz", ".obj", ".ply", ".stl", ".off")
_NUMBERED = re.compile(r"^(?P<prefix>.*?)(?P<num>\d+)$")
_KEY = re.compile(r"^(vertices|faces)_(\d+)$")


@dataclass(frozen=True, eq=False)
class Frame:
    """One validated frame of a :class:`MeshSequence`.

    Attributes
    ----------
    vertices : (V, 3) float64 array, read-only
        Positions in file units (metres for the fluid data, y up there).
    faces : (F, 3) int64 array, read-only
        Triangles as vertex indices in ``[0, V)``.
    index : int
        Position in the sequence (0-based, after sorting).
    path : str
        The file it came from (for a single-NPZ sequence, ``"file.npz[vertices_0003]"``).
    number : int
        The frame number parsed from the file name or key.
    """

    vertices: np.ndarray
    faces: np.ndarray
    index: int
    path: str
    number: int = -1

    def to_trimesh(self) -> Any:
        """The frame as a ``trimesh.Trimesh`` (arrays copied, ``process=False``)."""
        import trimesh

        return trimesh.Trimesh(self.vertices.copy(), self.faces.copy(), process=False, validate=False)


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class MeshSequence:
    """A lazily loaded, validated sequence of triangle meshes (folder of frames or one NPZ).

    Parameters
    ----------
    source : str or os.PathLike
        A folder of numbered frame files or a single ``.npz`` (see the module docstring).
    cache_size : int
        How many decoded frames to keep (least recently used are dropped); 0 disables caching.
    prefix : str, optional
        Only files whose name starts with this prefix and continues with the frame number.
    require_contiguous : bool
        Raise :class:`~smartshapes.errors.BadFile` when frame numbers have gaps instead of only
        reporting them in :attr:`gaps`.

    Notes
    -----
    The object is picklable and holds only paths and options (no arrays, no open files), so a
    process pool can ship it to workers; each copy has its own cache. Access from several
    threads is safe.

    Examples
    --------
    >>> seq = MeshSequence("shared/data/fluids/drop_splash")      # doctest: +SKIP
    >>> len(seq), seq.frame_numbers[:3]                            # doctest: +SKIP
    (60, [0, 1, 2])
    >>> f = seq[20]; f.vertices.shape                              # doctest: +SKIP
    (34922, 3)
    """

    def __init__(
        self,
        source: str | os.PathLike[str],
        *,
        cache_size: int = 8,
        prefix: str | None = None,
        require_contiguous: bool = False,
    ):
        if not isinstance(cache_size, (int, np.integer)) or cache_size < 0:
            raise BadInput(f"cache_size must be a non-negative integer, got {cache_size!r}")
        self._source = Path(source)
        self._cache_size = int(cache_size)
        self._prefix = prefix
        self._require_contiguous = bool(require_contiguous)
        self._entries, self._kind, self._format = self._scan()
        self._summary: dict[str, np.ndarray] | None = None
        self._init_runtime()
        gaps = self.gaps
        if gaps and self._require_contiguous:
            raise BadFile(
                self._source,
                f"frame numbers have {len(gaps)} gaps (missing: {_short_list(gaps)})",
                "add the missing frames or pass require_contiguous=False",
            )

    # --- construction -------------------------------------------------------------------
    def _init_runtime(self) -> None:
        self._cache: OrderedDict[int, Frame] = OrderedDict()
        self._lock = threading.RLock()
        self._packed: dict[str, np.ndarray] | None = None

    def _scan(self) -> tuple[tuple[tuple[int, str, str], ...], str, str]:
        p = self._source
        if not p.exists():
            raise MissingFile(p, "does not exist", _io._suggest(p))
        if p.is_dir():
            return self._scan_folder(p)
        if p.suffix.lower() != ".npz":
            raise BadFile(p, "is a single file; a mesh sequence is a folder of numbered frames or one .npz", "give the folder that holds the frames")
        return self._scan_npz(p)

    def _scan_folder(self, p: Path) -> tuple[tuple[tuple[int, str, str], ...], str, str]:
        groups: dict[tuple[str, str], list[tuple[int, str]]] = {}
        try:
            entries = list(os.scandir(p))
        except PermissionError as e:
            raise BadFile(p, "cannot be listed: permission denied") from e
        for entry in entries:
            if entry.name.startswith(".") or not entry.is_file():
                continue
            stem, ext = os.path.splitext(entry.name)
            ext = ext.lower()
            if ext not in FRAME_FORMATS:
                continue
            m = _NUMBERED.match(stem)
            if not m:
                continue
            if self._prefix is not None and m["prefix"] != self._prefix:
                continue
            groups.setdefault((m["prefix"], ext), []).append((int(m["num"]), entry.path))
        if not groups:
            which = f" with prefix {self._prefix!r}" if self._prefix is not None else ""
            raise BadFile(
                p,
                f"holds no numbered frame files{which} ({', '.join(FRAME_FORMATS)})",
                "name frames like frame_0000.npz or mesh_0001.obj",
            )
        exts = sorted({ext for _, ext in groups})
        if len(exts) > 1:
            counts = ", ".join(f"{x}: {sum(len(v) for (_, e2), v in groups.items() if e2 == x)} files" for x in exts)
            raise BadFile(p, f"mixes frame formats ({counts})", "keep one format per folder")
        if len(groups) > 1:
            names = ", ".join(f"{pre!r}: {len(v)} files" for (pre, _), v in sorted(groups.items()))
            raise BadFile(p, f"holds several numbered series ({names})", "pass prefix= to choose one")
        (prefix, ext), files = next(iter(groups.items()))
        files.sort()
        nums = np.array([n for n, _ in files], dtype=np.int64)
        dup = nums[1:][nums[1:] == nums[:-1]]
        if dup.size:
            same = [os.path.basename(f) for n, f in files if n == dup[0]]
            raise BadFile(p, f"has several files for frame {int(dup[0])}: {', '.join(same)}", "keep one file per frame number")
        return tuple((n, f, "") for n, f in files), "folder", ext

    def _scan_npz(self, p: Path) -> tuple[tuple[tuple[int, str, str], ...], str, str]:
        _io.check_input_file(p, formats=(".npz",), what="mesh sequence")
        try:
            with zipfile.ZipFile(p) as zf:
                names = [n[:-4] for n in zf.namelist() if n.endswith(".npy")]
        except zipfile.BadZipFile as e:
            raise BadFile(p, f"is not a valid NPZ (zip) archive: {e}", "the file is truncated or corrupt; write it again") from e
        except OSError as e:
            raise BadFile(p, f"cannot be read: {e}") from e
        per: dict[str, dict[int, str]] = {"vertices": {}, "faces": {}}
        for n in names:
            m = _KEY.match(n)
            if m:
                num = int(m[2])
                if num in per[m[1]]:
                    raise BadFile(p, f"has two {m[1]} arrays for frame {num} ({per[m[1]][num]!r}, {n!r})")
                per[m[1]][num] = n
        if per["vertices"] or per["faces"]:
            v, f = set(per["vertices"]), set(per["faces"])
            if v != f:
                only_v, only_f = sorted(v - f), sorted(f - v)
                what = (f"frames {_short_list(only_v)} have vertices but no faces" if only_v else "") + (
                    ("; " if only_v else "") + f"frames {_short_list(only_f)} have faces but no vertices" if only_f else ""
                )
                raise BadFile(p, what, "every frame n needs both vertices_n and faces_n")
            if "frame_count" in names:
                fc = _io.load_npz(p).get("frame_count")
                if fc is None or fc.shape != () or int(fc) != len(v):
                    raise BadFile(p, f"frame_count says {fc} but the file holds {len(v)} frames: it is incomplete", "write the sequence again")
            nums = sorted(v)
            return tuple((n, str(p), f"{per['vertices'][n]}|{per['faces'][n]}") for n in nums), "npz", ".npz"
        if "vertices" in names and "faces" in names:
            shapes = {k: _npz_member_shape(p, k) for k in ("vertices", "faces")}
            vs, fs = shapes["vertices"], shapes["faces"]
            if vs is None or len(vs) != 3:
                raise BadFile(
                    p,
                    f"'vertices' has shape {vs}; a one-file sequence needs (T, V, 3) vertices or per-frame vertices_<n> keys",
                    "for a single mesh use load_mesh-style vertices (V, 3) in a folder of frames",
                )
            if fs is not None and len(fs) == 3 and fs[0] != vs[0]:
                raise BadFile(p, f"'vertices' has {vs[0]} frames but 'faces' has {fs[0]}")
            return tuple((t, str(p), f"#{t}") for t in range(vs[0])), "npz", ".npz"
        raise BadFile(
            p,
            f"holds no frames (arrays: {', '.join(names) or 'none'})",
            "a sequence NPZ needs vertices_<n>/faces_<n> keys, or vertices (T, V, 3) with faces",
        )

    # --- pickling -----------------------------------------------------------------------
    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for k in ("_cache", "_lock", "_packed"):
            state.pop(k, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._init_runtime()

    # --- basic properties ---------------------------------------------------------------
    @property
    def source(self) -> Path:
        """The folder or ``.npz`` the frames come from."""
        return self._source

    @property
    def format(self) -> str:
        """Frame file extension (``".npz"``, ``".obj"`` ...)."""
        return self._format

    @property
    def frame_numbers(self) -> list[int]:
        """Frame numbers in sequence order (parsed from names, sorted numerically)."""
        return [e[0] for e in self._entries]

    @property
    def paths(self) -> list[str]:
        """One path per frame (the same ``.npz`` for every frame of a one-file sequence)."""
        return [e[1] for e in self._entries]

    @property
    def gaps(self) -> list[int]:
        """Frame numbers missing between the first and the last frame."""
        nums = np.array(self.frame_numbers, dtype=np.int64)
        if nums.size < 2:
            return []
        return np.setdiff1d(np.arange(nums[0], nums[-1] + 1), nums).tolist()

    @property
    def cache_size(self) -> int:
        return self._cache_size

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        nums = self.frame_numbers
        span = f"{nums[0]}..{nums[-1]}" if nums else "-"
        return f"MeshSequence({str(self._source)!r}, frames={len(self)} [{span}], format={self._format!r})"

    # --- frame access -------------------------------------------------------------------
    @overload
    def __getitem__(self, i: int) -> Frame: ...
    @overload
    def __getitem__(self, i: slice) -> MeshSequence: ...
    def __getitem__(self, i: int | slice) -> Frame | MeshSequence:
        """Frame ``i`` (0-based position, negative from the end), or a sub-sequence for a slice."""
        if isinstance(i, slice):
            sub = object.__new__(MeshSequence)
            sub.__dict__.update(self.__getstate__())
            sub._entries = self._entries[i]
            sub._summary = None
            sub._init_runtime()
            return sub
        if not isinstance(i, (int, np.integer)) or isinstance(i, bool):
            raise BadInput(f"frame index must be an integer, got {type(i).__name__}")
        n = len(self._entries)
        j = int(i) + n if i < 0 else int(i)
        if not 0 <= j < n:
            raise IndexError(f"frame index {i} out of range for a sequence of {n} frames")
        with self._lock:
            hit = self._cache.get(j)
            if hit is not None:
                self._cache.move_to_end(j)
                return hit
        frame = self._load(j)
        if self._cache_size:
            with self._lock:
                self._cache[j] = frame
                self._cache.move_to_end(j)
                while len(self._cache) > self._cache_size:
                    self._cache.popitem(last=False)
        return frame

    def __iter__(self) -> Iterator[Frame]:
        for j in range(len(self)):
            yield self[j]  # type: ignore[misc]

    def frame(self, number: int) -> Frame:
        """The frame whose file/key number is ``number``."""
        nums = self.frame_numbers
        try:
            j = nums.index(int(number))
        except ValueError:
            raise BadInput(f"{self._source}: no frame numbered {number} (frames {nums[0]}..{nums[-1]})") from None
        return self[j]  # type: ignore[return-value]

    def _load(self, j: int) -> Frame:
        number, path, key = self._entries[j]
        if self._kind == "folder":
            where, what = path, f"frame {number}"
            if self._format == ".npz":
                arrays = _io.load_npz(path, required=("vertices", "faces"))
                V, F = arrays["vertices"], arrays["faces"]
            else:
                m = _io.load_mesh(path)
                V, F = m.vertices, m.faces
        elif key.startswith("#"):
            packed = self._packed_arrays()
            t = int(key[1:])
            V = packed["vertices"][t]
            F = packed["faces"] if packed["faces"].ndim == 2 else packed["faces"][t]
            where, what = f"{path}[vertices[{t}]]", f"frame {number}"
        else:
            vkey, fkey = key.split("|")
            where, what = f"{path}[{vkey}]", f"frame {number}"
            try:
                with np.load(path, allow_pickle=False) as z:
                    V, F = z[vkey], z[fkey]
            except Exception as e:
                raise _io._npz_error(path, e) from e
        V, F = _io.check_mesh_arrays(V, F, path=where, what=what)
        V = _readonly(np.array(V, dtype=np.float64))
        F = _readonly(np.array(F, dtype=np.int64))
        return Frame(V, F, j, where, number)

    def _packed_arrays(self) -> dict[str, np.ndarray]:
        with self._lock:
            if self._packed is None:
                self._packed = _io.load_npz(self._entries[0][1], required=("vertices", "faces"))
            return self._packed

    # --- summaries ----------------------------------------------------------------------
    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertex and face count of every frame, ``(T,)`` int arrays.

        For NPZ frames only the array headers are read (no decompression of the data).
        """
        if self._summary is not None:
            return self._summary["n_vertices"], self._summary["n_faces"]
        nv = np.empty(len(self), dtype=np.int64)
        nf = np.empty(len(self), dtype=np.int64)
        for j, (number, path, key) in enumerate(self._entries):
            shapes = None
            if self._format == ".npz" and not key.startswith("#"):
                names = ("vertices", "faces") if self._kind == "folder" else tuple(key.split("|"))
                shapes = [_npz_member_shape(path, k) for k in names]
                if any(s is None or len(s) != 2 for s in shapes):
                    shapes = None
            if shapes is None:
                fr = self[j]
                nv[j], nf[j] = len(fr.vertices), len(fr.faces)  # type: ignore[union-attr]
            else:
                nv[j], nf[j] = shapes[0][0], shapes[1][0]  # type: ignore[index]  # both shapes are read
        return nv, nf

    def summary(self) -> dict[str, np.ndarray]:
        """Per-frame table, computed in one pass over the frames and then kept.

        Returns
        -------
        dict
            ``number`` (T,), ``n_vertices`` (T,), ``n_faces`` (T,), ``bbox_min`` (T, 3),
            ``bbox_max`` (T, 3) in file units.
        """
        with self._lock:
            if self._summary is not None:
                return self._summary
        T = len(self)
        table = {
            "number": np.array(self.frame_numbers, dtype=np.int64),
            "n_vertices": np.empty(T, dtype=np.int64),
            "n_faces": np.empty(T, dtype=np.int64),
            "bbox_min": np.empty((T, 3)),
            "bbox_max": np.empty((T, 3)),
        }
        for j in range(T):
            with self._lock:
                fr = self._cache.get(j)
            if fr is None:
                fr = self._load(j)  # not cached: a summary pass must not evict the user's frames
            table["n_vertices"][j] = len(fr.vertices)
            table["n_faces"][j] = len(fr.faces)
            table["bbox_min"][j] = fr.vertices.min(axis=0)
            table["bbox_max"][j] = fr.vertices.max(axis=0)
        with self._lock:
            self._summary = table
        return table

    def bounds(self) -> np.ndarray:
        """``(2, 3)`` array: min and max corner over all frames (file units)."""
        s = self.summary()
        return np.stack([s["bbox_min"].min(axis=0), s["bbox_max"].max(axis=0)])

    def stats(self) -> dict:
        """JSON-able summary: frames, numbers, gaps, vertex/face count ranges, overall bounds."""
        s = self.summary()
        return {
            **self.describe(counts=(s["n_vertices"], s["n_faces"])),
            "bounds": self.bounds().tolist(),
        }

    def describe(self, *, counts: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
        """Cheap JSON-able summary for ``smartshapes info`` (reads only array headers for NPZ)."""
        nv, nf = counts if counts is not None else self.counts()
        nums = self.frame_numbers
        d: dict[str, Any] = {
            "kind": "sequence",
            "layout": "folder" if self._kind == "folder" else "npz",
            "format": self._format.lstrip("."),
            "frames": len(self),
            "first_frame": nums[0],
            "last_frame": nums[-1],
            "gaps": self.gaps,
            "vertices": {"min": int(nv.min()), "max": int(nv.max()), "mean": float(nv.mean())},
            "faces": {"min": int(nf.min()), "max": int(nf.max()), "mean": float(nf.mean())},
        }
        if self._kind == "folder":
            d["first_path"] = self._entries[0][1]
            d["last_path"] = self._entries[-1][1]
        return d


def _npz_member_shape(path: str | os.PathLike[str], name: str) -> tuple[int, ...] | None:
    """Shape of one array of an ``.npz`` from its .npy header only; None if it cannot be read cheaply."""
    try:
        with zipfile.ZipFile(path) as zf, zf.open(name + ".npy") as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, _, _ = np.lib.format.read_array_header_1_0(f)
            elif version == (2, 0):
                shape, _, _ = np.lib.format.read_array_header_2_0(f)
            else:
                return None
            return tuple(int(s) for s in shape)
    except Exception:
        return None


def _short_list(xs: list[int], n: int = 8) -> str:
    s = ", ".join(str(x) for x in xs[:n])
    return s + (f", ... ({len(xs)} in all)" if len(xs) > n else "")


def _frame_arrays(fr: Any, k: int) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(fr, Frame):
        V, F = fr.vertices, fr.faces
    elif isinstance(fr, tuple) and len(fr) == 2:
        V, F = fr
    elif hasattr(fr, "vertices") and hasattr(fr, "faces"):
        V, F = fr.vertices, fr.faces
    else:
        raise BadInput(f"frame {k}: expected a Frame, a trimesh.Trimesh or a (vertices, faces) pair, got {type(fr).__name__}")
    return _io.check_mesh_arrays(V, F, what=f"frame {k}")


def _store_arrays(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Fs = F.astype(np.int32) if F.size == 0 or int(F.max()) < 2**31 - 1 else F
    return _io._compact_float(V), Fs


def save_sequence(
    frames: Iterable[Any],
    target: str | os.PathLike[str],
    *,
    prefix: str = "frame_",
    ext: str = ".npz",
    digits: int = 4,
    start: int = 0,
    overwrite: bool = False,
) -> list[Path]:
    """Write frames as numbered files in a folder, or as one ``.npz``, each write atomic.

    Parameters
    ----------
    frames : iterable of Frame, trimesh.Trimesh or (vertices, faces)
        Consumed one at a time (a generator or a :class:`MeshSequence` never has to fit in memory).
    target : str or os.PathLike
        A folder (created if missing; its parent must exist) or a path ending in ``.npz`` for the
        one-file layout (``vertices_<n>``, ``faces_<n>``, ``frame_count``; streamed, atomic as a whole).
    prefix, ext, digits, start
        File names are ``f"{prefix}{start + k:0{digits}d}{ext}"``; ``ext`` one of
        :data:`FRAME_FORMATS`. NPZ frames store float32 vertices when that is lossless and int32 faces.
    overwrite : bool
        Allow replacing existing frames of the same series; the folder then reads back as exactly
        these frames (stale higher-numbered ones are gone). Either way the folder is written whole:
        the frames go to a new hidden folder that replaces the old one in one atomic rename
        (:func:`smartshapes.core.folders.atomic_folder`), keeping the folder's other files.

    Returns
    -------
    list of pathlib.Path
        The files written (one entry for the one-file layout).
    """
    target = Path(target)
    if digits < 1:
        raise BadInput(f"digits must be >= 1, got {digits}")
    if target.suffix.lower() == ".npz" and not target.is_dir():
        return [_save_single_npz(frames, target, digits=digits, start=start, overwrite=overwrite)]
    ext = ext.lower() if ext.startswith(".") else "." + ext.lower()
    if ext not in FRAME_FORMATS:
        raise BadInput(f"frame format {ext!r} is not one of {', '.join(FRAME_FORMATS)}")
    if target.exists() and not target.is_dir():
        raise BadFile(target, "exists and is not a folder", "choose a folder, or a path ending in .npz")
    if not target.exists() and not (target.parent if str(target.parent) else Path(".")).is_dir():
        raise MissingFile(target, f"cannot be created: folder {str(target.parent)!r} does not exist", "create the parent folder first")
    pat = re.compile(re.escape(prefix) + r"(\d+)" + re.escape(ext) + r"$", re.IGNORECASE)
    existing = {e.name for e in os.scandir(target) if e.is_file() and pat.match(e.name)} if target.is_dir() else set()
    if existing and not overwrite:
        raise BadFile(
            target,
            f"already holds {len(existing)} frames named {prefix}*{ext}",
            "pass overwrite=True or choose an empty folder",
        )
    written: list[Path] = []
    # the whole sequence goes to a new folder swapped in at the end (core.folders): a crash or a kill
    # leaves the previous sequence or the new one, never a mix; other files of the folder are kept
    with atomic_folder(target, carry=lambda name: not pat.match(name)) as tmp:
        for k, fr in enumerate(frames):
            V, F = _frame_arrays(fr, k)
            name = f"{prefix}{start + k:0{digits}d}{ext}"
            if ext == ".npz":
                Vs, Fs = _store_arrays(V, F)
                _io.save_npz_atomic(tmp / name, vertices=Vs, faces=Fs)
            else:
                _io.save_mesh((V, F), tmp / name)
            written.append(target / name)
        if not written:
            raise BadInput(f"{target}: no frames to write")
    return written


def _save_single_npz(frames: Iterable[Any], target: Path, *, digits: int, start: int, overwrite: bool) -> Path:
    if target.exists() and not overwrite:
        raise BadFile(target, "already exists", "pass overwrite=True or choose another name")
    count = 0
    with _io.atomic_write(target, "wb") as fh, zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for k, fr in enumerate(frames):
            V, F = _store_arrays(*_frame_arrays(fr, k))
            for name, a in ((f"vertices_{start + k:0{digits}d}", V), (f"faces_{start + k:0{digits}d}", F)):
                with zf.open(name + ".npy", "w", force_zip64=True) as m:
                    np.lib.format.write_array(m, np.ascontiguousarray(a), allow_pickle=False)
            count += 1
        if count == 0:
            raise BadInput(f"{target}: no frames to write")
        with zf.open("frame_count.npy", "w") as m:
            np.lib.format.write_array(m, np.asarray(count, dtype=np.int64), allow_pickle=False)
    return target
