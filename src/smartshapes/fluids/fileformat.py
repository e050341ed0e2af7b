"""The space-time feature file (``.stf``): a versioned binary format of our own (thesis 4.3.5).

"The current feature can be exported into a dedicated binary file format which stores its
representation at each frame." Layout (all integers little-endian)::

    offset  size  field
    0       8     magic  b"SSTF\\x89\\r\\n\\x1a" (the \\x89 and CR LF catch text-mode mangling)
    8       2     format version (uint16) = 1
    10      2     flags (uint16) = 0
    12      4     header length H (uint32)
    16      H     header: UTF-8 JSON (below)
    16+H    4     CRC-32 of the header bytes
    then one block per array listed in the header, in order:
            4     compressed length C (uint32)
            C     zlib-compressed raw array bytes (little-endian, C order)
            4     CRC-32 of the *uncompressed* bytes
    end     8     b"SSTF-END"

Header JSON: ``{"kind": "smartshapes.fluids.feature", "source", "feature_id", "fps", "axes" (3x3),
"origin" (3), "offsets" (T x 3), "frames": [...]}`` where each frame has ``kind`` ("mesh" or
"texture"), ``frame`` and ``centre``; mesh frames ``n_vertices``, ``n_faces``; texture frames
``size``, ``half_size``, ``height``, ``base``. The arrays follow frame by frame: mesh frames
``vertices`` (float32, n x 3) then ``faces`` (int32, m x 3); texture frames ``disp`` (float32,
R x R x 3), ``normal`` (float32, R x R x 3), ``mask`` (uint8, R x R).

:func:`load_feature` validates everything (magic, version, header schema, sizes, checksums,
finite values, face indices, the end marker, trailing bytes) and raises
:class:`~smartshapes.errors.BadFile` naming the file and the problem; arbitrary bytes never raise
anything else (fuzzed in ``tests/fluids/test_fileformat.py`` and ``tests/reliability``).

Resource bounds: the header is parsed by :func:`smartshapes.core.validate.parse_json` (at most
16 MB, depth 8); before any array is decompressed the sizes all frames announce are added up and
compared with ``max_bytes`` (default :data:`MAX_DECODED_BYTES`, 256 MiB, about 300 frames of
128^2 textures), and each array is decompressed at most to its announced size, so a small
crafted file (a 1.6 MB zero texture announcing 8192^2 texels) is refused before it allocates.
"""

from __future__ import annotations

import io
import json
import os
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.core.io import write_bytes_atomic
from smartshapes.core.validate import Limits, parse_json
from smartshapes.errors import BadFile, MissingFile, SmartShapesError
from smartshapes.fluids.representation import FeatureRepresentation, MeshFrame, TextureFrame

__all__ = ["MAGIC", "VERSION", "EXTENSION", "feature_to_bytes", "feature_from_bytes", "save_feature", "load_feature"]

MAGIC = b"SSTF\x89\r\n\x1a"
END = b"SSTF-END"
VERSION = 1
EXTENSION = ".stf"
KIND = "smartshapes.fluids.feature"
_MAX_HEADER = 16 * 1024 * 1024
_MAX_ARRAY = 1 << 28  # bytes per array
_MAX_FRAMES = 100_000
#: default bound of the total decoded size of a feature file (all arrays of all frames), bytes
MAX_DECODED_BYTES = 256 * 1024 * 1024
_MAX_FPS = 10_000.0
_HEADER_LIMITS = Limits(max_bytes=_MAX_HEADER, max_depth=8, max_items=4_000_000)


def _arrays_of(f) -> list[tuple[str, np.ndarray]]:
    if isinstance(f, MeshFrame):
        return [("vertices", np.ascontiguousarray(f.vertices, dtype="<f4")), ("faces", np.ascontiguousarray(f.faces, dtype="<i4"))]
    return [("disp", np.ascontiguousarray(f.disp, dtype="<f4")), ("normal", np.ascontiguousarray(f.normal, dtype="<f4")),
            ("mask", np.ascontiguousarray(f.mask, dtype=np.uint8))]


def feature_to_bytes(rep: FeatureRepresentation) -> bytes:
    """Serialise a representation to the ``.stf`` format."""
    frames = []
    for f in rep.frames:
        d: dict[str, Any] = {"kind": f.kind, "frame": int(f.frame), "centre": [float(x) for x in f.centre]}
        if isinstance(f, MeshFrame):
            d.update(n_vertices=int(len(f.vertices)), n_faces=int(len(f.faces)))
        else:
            d.update(size=int(f.size), half_size=float(f.half_size), height=float(f.height), base=float(f.base))
        frames.append(d)
    header = {
        "kind": KIND,
        "source": str(rep.source),
        "feature_id": int(rep.feature_id),
        "fps": float(rep.fps),
        "axes": rep.axes.tolist(),
        "origin": rep.origin.tolist(),
        "offsets": rep.offsets.tolist(),
        "frames": frames,
    }
    hb = json.dumps(header, separators=(",", ":")).encode("utf-8")
    out = io.BytesIO()
    out.write(MAGIC)
    out.write(struct.pack("<HHI", VERSION, 0, len(hb)))
    out.write(hb)
    out.write(struct.pack("<I", zlib.crc32(hb)))
    for f in rep.frames:
        for _, a in _arrays_of(f):
            raw = a.tobytes()
            comp = zlib.compress(raw, 6)
            out.write(struct.pack("<I", len(comp)))
            out.write(comp)
            out.write(struct.pack("<I", zlib.crc32(raw)))
    out.write(END)
    return out.getvalue()


def save_feature(rep: FeatureRepresentation, path: str | os.PathLike[str]) -> Path:
    """Export (4.3.5): write the representation to ``path`` atomically."""
    return write_bytes_atomic(path, feature_to_bytes(rep))


class _Reader:
    def __init__(self, data: bytes, where: str):
        self.data = memoryview(data)
        self.pos = 0
        self.where = where

    def fail(self, problem: str, fix: str | None = "the file is truncated or corrupt; export the feature again") -> BadFile:
        return BadFile(self.where, problem, fix)

    def take(self, n: int, what: str) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise self.fail(f"truncated: {what} needs {n} bytes at offset {self.pos}, only {len(self.data) - self.pos} left")
        b = bytes(self.data[self.pos:self.pos + n])
        self.pos += n
        return b

    def view(self, n: int, what: str) -> memoryview:
        """Like :meth:`take` without copying (for compressed blocks, which can be large)."""
        if n < 0 or self.pos + n > len(self.data):
            raise self.fail(f"truncated: {what} needs {n} bytes at offset {self.pos}, only {len(self.data) - self.pos} left")
        v = self.data[self.pos:self.pos + n]
        self.pos += n
        return v

    def u32(self, what: str) -> int:
        return struct.unpack("<I", self.take(4, what))[0]


def _get(d: Any, key: str, kind: type | tuple, r: _Reader, where: str):
    if not isinstance(d, dict) or key not in d:
        raise r.fail(f"header: {where} has no field {key!r}")
    v = d[key]
    if isinstance(v, bool) and kind is not bool:
        raise r.fail(f"header: {where}.{key} has the wrong type (bool)")
    if not isinstance(v, kind):
        raise r.fail(f"header: {where}.{key} has the wrong type ({type(v).__name__})")
    return v


def _vec(v: Any, shape: tuple[int, ...], r: _Reader, what: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise r.fail(f"header: {what} is not an array of numbers") from None
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise r.fail(f"header: {what} must be finite numbers of shape {shape}, got shape {a.shape}")
    return a


def _int(d: dict, key: str, lo: int, hi: int, r: _Reader, where: str) -> int:
    v = _get(d, key, int, r, where)
    if not lo <= v <= hi:
        raise r.fail(f"header: {where}.{key} is out of range {lo}..{hi}")
    return int(v)


def _num(d: dict, key: str, r: _Reader, where: str, *, positive: bool = False) -> float:
    v = _get(d, key, (int, float), r, where)
    if not np.isfinite(v) or (positive and v <= 0):
        raise r.fail(f"header: {where}.{key} must be a finite{' positive' if positive else ''} number")
    return float(v)


def _block(r: _Reader, dtype: str, shape: tuple[int, ...], what: str) -> np.ndarray:
    expected = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if expected > _MAX_ARRAY:
        raise r.fail(f"{what}: announced size {expected} bytes is too large")
    clen = r.u32(f"{what} length")
    comp = r.view(clen, what)
    d = zlib.decompressobj()
    try:
        raw = d.decompress(comp, expected + 1)
    except zlib.error:
        raise r.fail(f"{what}: compressed data is corrupt (zlib error)") from None
    if len(raw) != expected or d.unconsumed_tail or not d.eof:
        raise r.fail(f"{what}: holds {len(raw)}{'+' if d.unconsumed_tail else ''} bytes once decompressed, expected {expected}")
    crc = r.u32(f"{what} checksum")
    if zlib.crc32(raw) != crc:
        raise r.fail(f"{what}: checksum mismatch (the data is corrupt)")
    a = np.frombuffer(raw, dtype=dtype).reshape(shape).copy()
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise r.fail(f"{what}: holds NaN or infinite values")
    return a


def feature_from_bytes(data: bytes, *, where: str = "<bytes>", max_bytes: int = MAX_DECODED_BYTES) -> FeatureRepresentation:
    """Parse and validate ``.stf`` bytes (see the module docstring); BadFile on any problem.

    ``max_bytes`` bounds the total decoded size of the arrays, checked from the header before
    anything is decompressed.
    """
    try:
        return _parse(bytes(data), where, max_bytes)
    except SmartShapesError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, OverflowError, MemoryError, RecursionError) as e:  # last line of defence
        raise BadFile(where, f"is not a valid feature file ({type(e).__name__})", "export the feature again") from None


def _announced_bytes(frames_h: list, r: _Reader) -> int:
    """Total decoded bytes the frame headers announce (before any array is decompressed)."""
    total = 0
    for i, fh in enumerate(frames_h):
        w = f"frames[{i}]"
        kind = _get(fh, "kind", str, r, w)
        if kind == "mesh":
            total += _int(fh, "n_vertices", 1, 10**8, r, w) * 12 + _int(fh, "n_faces", 1, 10**8, r, w) * 12
        elif kind == "texture":
            R = _int(fh, "size", 1, 8192, r, w)
            total += R * R * (12 + 12 + 1)
        else:
            raise r.fail(f"header: {w}.kind must be 'mesh' or 'texture'")
    return total


def _parse(data: bytes, where: str, max_bytes: int = MAX_DECODED_BYTES) -> FeatureRepresentation:
    r = _Reader(data, where)
    if len(data) < len(MAGIC) or data[:len(MAGIC)] != MAGIC:
        raise r.fail("is not a smartshapes space-time feature file (bad magic bytes)", "export features with 'smartshapes fluids copy -o FEATURE.stf'")
    r.take(len(MAGIC), "magic")
    version, flags, hlen = struct.unpack("<HHI", r.take(8, "version and header length"))
    if version != VERSION:
        raise r.fail(f"has format version {version}; this smartshapes reads version {VERSION}", "export it again with this version")
    if flags != 0:
        raise r.fail(f"has unknown flags {flags:#x}")
    if hlen > _MAX_HEADER:
        raise r.fail(f"announces a {hlen}-byte header, more than the {_MAX_HEADER} allowed")
    hb = r.take(hlen, "header")
    if zlib.crc32(hb) != r.u32("header checksum"):
        raise r.fail("header checksum mismatch (the file is corrupt)")
    try:
        h = parse_json(hb, f"{where}: header", limits=_HEADER_LIMITS, what=".stf header")
    except BadFile as e:
        raise r.fail(e.problem) from None
    if not isinstance(h, dict) or h.get("kind") != KIND:
        raise r.fail(f"header kind is not {KIND!r}")
    frames_h = _get(h, "frames", list, r, "header")
    T = len(frames_h)
    if not 1 <= T <= _MAX_FRAMES:
        raise r.fail(f"header: holds {T} frames; a feature has 1..{_MAX_FRAMES}")
    announced = _announced_bytes(frames_h, r)
    if announced > max_bytes:
        raise r.fail(f"header announces {announced} bytes of decoded arrays, more than the {max_bytes} allowed",
                     "pass a larger max_bytes to load_feature if this feature is real")
    if announced > 1100 * len(data) + (1 << 20):  # zlib cannot expand more than ~1032:1
        raise r.fail(f"header announces {announced} bytes of arrays, more than {len(data)} compressed bytes can hold")
    axes = _vec(_get(h, "axes", list, r, "header"), (3, 3), r, "axes")
    if not np.allclose(axes @ axes.T, np.eye(3), atol=1e-5):
        raise r.fail("header: axes are not orthonormal")
    origin = _vec(_get(h, "origin", list, r, "header"), (3,), r, "origin")
    offsets = _vec(_get(h, "offsets", list, r, "header"), (T, 3), r, "offsets")
    source = _get(h, "source", str, r, "header")
    fid = _get(h, "feature_id", int, r, "header")
    fps = _num(h, "fps", r, "header")
    if not 0 <= fps <= _MAX_FPS:  # 0 = unknown (FeatureRepresentation.fps)
        raise r.fail(f"header: fps must be 0 (unknown) or a frame rate in (0, {_MAX_FPS:g}]")
    reps = []
    last = None
    for i, fh in enumerate(frames_h):
        w = f"frames[{i}]"
        kind = _get(fh, "kind", str, r, w)
        frame = _int(fh, "frame", 0, 10**9, r, w)
        if last is not None and frame != last + 1:
            raise r.fail(f"header: {w}.frame does not follow the previous frame")
        last = frame
        centre = _vec(_get(fh, "centre", list, r, w), (3,), r, f"{w}.centre")
        if kind == "mesh":
            nv = _int(fh, "n_vertices", 1, 10**8, r, w)
            nf = _int(fh, "n_faces", 1, 10**8, r, w)
            V = _block(r, "<f4", (nv, 3), f"{w} vertices")
            F = _block(r, "<i4", (nf, 3), f"{w} faces")
            if F.min() < 0 or F.max() >= nv:
                raise r.fail(f"{w} faces: index out of range 0..{nv - 1}")
            reps.append(MeshFrame(frame, V, F, centre))
        elif kind == "texture":
            R = _int(fh, "size", 1, 8192, r, w)
            half = _num(fh, "half_size", r, w, positive=True)
            height = _num(fh, "height", r, w)
            base = _num(fh, "base", r, w)
            D = _block(r, "<f4", (R, R, 3), f"{w} displacement texture")
            N = _block(r, "<f4", (R, R, 3), f"{w} normal texture")
            M = _block(r, "|u1", (R, R), f"{w} mask")
            if M.max(initial=0) > 1:
                raise r.fail(f"{w} mask: values must be 0 or 1")
            reps.append(TextureFrame(frame, centre, half, D, N, M.astype(bool), height, base))
        else:
            raise r.fail(f"header: {w}.kind must be 'mesh' or 'texture'")
    end = r.take(len(END), "end marker")
    if end != END:
        raise r.fail("end marker missing (the file is corrupt)")
    if r.pos != len(data):
        raise r.fail(f"has {len(data) - r.pos} unexpected bytes after the end marker")
    return FeatureRepresentation(reps, axes, origin, offsets, source, fid, fps)


def load_feature(path: str | os.PathLike[str], *, max_bytes: int = MAX_DECODED_BYTES) -> FeatureRepresentation:
    """Import (4.3.5): read and validate a ``.stf`` file (the file is never modified).

    ``max_bytes`` bounds the decoded size of its arrays (and, with the header, the file size).
    """
    p = Path(path)
    if not p.exists():
        raise MissingFile(p, "does not exist")
    if p.is_dir():
        raise MissingFile(p, "is a folder, expected a .stf feature file")
    try:
        size = p.stat().st_size
        if size > max_bytes + max_bytes // 50 + _MAX_HEADER + (1 << 20):  # incompressible arrays + header + block framing
            raise BadFile(p, f"is {size} bytes, more than a feature of at most {max_bytes} decoded bytes can take")
        data = p.read_bytes()
    except OSError as e:
        raise BadFile(p, f"cannot be read: {e.strerror or type(e).__name__}") from None
    return feature_from_bytes(data, where=str(p), max_bytes=max_bytes)


def describe_feature_file(path: str | os.PathLike[str]) -> dict:
    """Summary of a ``.stf`` space-time feature file for ``smartshapes info`` (validates it fully)."""
    rep = load_feature(path)
    kinds = rep.kinds
    return {
        "kind": "space-time feature",
        "format": "stf",
        "frames": len(rep),
        "first_frame": int(rep.first_frame),
        "mesh_frames": kinds.count("m"),
        "texture_frames": kinds.count("t"),
        "source": rep.source,
        "feature_id": int(rep.feature_id),
        "fps": float(rep.fps),
        "origin": [float(x) for x in rep.origin],
    }
