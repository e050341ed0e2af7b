"""The space-time feature file (``.stf``): a versioned binary format of our own (thesis 4.3.5).

"The current feature can be exported into a dedicated binary file format which stores its
representation at each frame." A file holds one feature or a feature group
(:class:`~smartshapes.fluids.groups.FeatureGroup`). Layout (all integers little-endian)::

    offset  size  field
    0       8     magic  b"SSTF\x89\r\n\x1a" (the \x89 and CR LF catch text-mode mangling)
    8       2     format version (uint16) = 2 (version 1 files are read too)
    10      2     flags (uint16) = 0
    12      4     header length H (uint32)
    16      H     header: UTF-8 JSON (below)
    16+H    4     CRC-32 of the header bytes
    then one block per array listed in the header, in order:
            4     compressed length C (uint32)
            C     zlib-compressed raw array bytes (little-endian, C order)
            4     CRC-32 of the *uncompressed* bytes
    end     8     b"SSTF-END"

Header JSON of one feature: ``{"kind": "smartshapes.fluids.feature", "source", "feature_id",
"fps", "axes" (3x3), "origin" (3), "offsets" (T x 3), "frames": [...]}`` where each frame has
``kind`` ("mesh" or "texture"), ``frame`` and ``centre``; mesh frames ``n_vertices``, ``n_faces``;
texture frames ``size``, ``half_size``, ``height``, ``base``. The arrays follow frame by frame:
mesh frames ``vertices`` (float32, n x 3) then ``faces`` (int32, m x 3); texture frames ``disp``
(float32, R x R x 3), ``normal`` (float32, R x R x 3), ``mask`` (uint8, R x R).

Header JSON of a group (version 2): ``{"kind": "smartshapes.fluids.feature_group", "source",
"fps", "axes", "origin", "members": [{"feature_id", "offsets", "frames": [...]}, ...]}`` -- one
shared local frame, the members' frames as above; the arrays follow member by member.

``fps`` is a positive number, or ``null`` when the source's frame rate is unknown (version 1
files wrote 0 for unknown, which is read as unknown); negative, zero (in version 2) and
non-finite values are refused.

:func:`load_feature` validates everything (magic, version, header schema, sizes, checksums,
finite values, face indices, the end marker, trailing bytes) and raises
:class:`~smartshapes.errors.BadFile` naming the file and the problem; arbitrary bytes never raise
anything else (fuzzed in ``tests/fluids/test_fileformat.py``). **Memory is bounded before
anything is allocated**: the header announces every array's shape, and a file whose arrays add up
to more than ``max_bytes`` once decompressed (default :data:`MAX_DECODED_BYTES`, 512 MiB; a
60-frame crown with 128² textures is 24 MB) is refused before its first block is read; each block
then inflates in 4 MiB pieces straight into its array, never past the size announced, so reading
a file peaks at about the size of its arrays.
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
from smartshapes.errors import BadFile, BadInput, MissingFile, SmartShapesError
from smartshapes.fluids.groups import FeatureGroup
from smartshapes.fluids.representation import FeatureRepresentation, FrameRep, MeshFrame, TextureFrame

__all__ = ["MAGIC", "VERSION", "EXTENSION", "MAX_DECODED_BYTES", "feature_to_bytes", "feature_from_bytes", "save_feature", "load_feature"]

MAGIC = b"SSTF\x89\r\n\x1a"
END = b"SSTF-END"
VERSION = 2
READS = (1, 2)
EXTENSION = ".stf"
KIND = "smartshapes.fluids.feature"
GROUP_KIND = "smartshapes.fluids.feature_group"
#: Most bytes a file's arrays may take once decompressed (``max_bytes`` of :func:`load_feature`).
MAX_DECODED_BYTES = 512 * 1024 * 1024
_MAX_HEADER = 64 * 1024 * 1024
_MAX_FRAMES = 1_000_000
_MAX_MEMBERS = 100_000
_MAX_TEXTURE = 4096
_MAX_FPS = 10_000.0  # frames per second: a larger rate is a corrupt header
_PIECE = 4 * 1024 * 1024
_DEFLATE_RATIO = 1040  # deflate cannot expand more than ~1032:1
_HEADER_LIMITS = Limits(max_bytes=_MAX_HEADER, max_depth=8, max_items=4_000_000)


def _arrays_of(f) -> list[tuple[str, np.ndarray]]:
    if isinstance(f, MeshFrame):
        return [("vertices", np.ascontiguousarray(f.vertices, dtype="<f4")), ("faces", np.ascontiguousarray(f.faces, dtype="<i4"))]
    return [
        ("disp", np.ascontiguousarray(f.disp, dtype="<f4")),
        ("normal", np.ascontiguousarray(f.normal, dtype="<f4")),
        ("mask", np.ascontiguousarray(f.mask, dtype=np.uint8)),
    ]


def _frames_header(rep: FeatureRepresentation) -> list[dict]:
    frames = []
    for f in rep.frames:
        d: dict[str, Any] = {"kind": f.kind, "frame": int(f.frame), "centre": [float(x) for x in f.centre]}
        if isinstance(f, MeshFrame):
            d.update(n_vertices=int(len(f.vertices)), n_faces=int(len(f.faces)))
        else:
            d.update(size=int(f.size), half_size=float(f.half_size), height=float(f.height), base=float(f.base))
        frames.append(d)
    return frames


def _fps_out(fps: float) -> float | None:
    return float(fps) if np.isfinite(fps) and fps > 0 else None


def feature_to_bytes(rep: FeatureRepresentation | FeatureGroup) -> bytes:
    """Serialise a feature or a feature group to the ``.stf`` format."""
    if isinstance(rep, FeatureGroup):
        members = rep.members
        header: dict[str, Any] = {
            "kind": GROUP_KIND,
            "source": str(rep.source),
            "fps": _fps_out(rep.fps),
            "axes": rep.axes.tolist(),
            "origin": rep.origin.tolist(),
            "members": [{"feature_id": int(m.feature_id), "offsets": m.offsets.tolist(), "frames": _frames_header(m)} for m in members],
        }
    elif isinstance(rep, FeatureRepresentation):
        members = [rep]
        header = {
            "kind": KIND,
            "source": str(rep.source),
            "feature_id": int(rep.feature_id),
            "fps": _fps_out(rep.fps),
            "axes": rep.axes.tolist(),
            "origin": rep.origin.tolist(),
            "offsets": rep.offsets.tolist(),
            "frames": _frames_header(rep),
        }
    else:
        raise BadInput(f"only a feature or a feature group can be saved as .stf, not a {type(rep).__name__}")
    hb = json.dumps(header, separators=(",", ":")).encode("utf-8")
    out = io.BytesIO()
    out.write(MAGIC)
    out.write(struct.pack("<HHI", VERSION, 0, len(hb)))
    out.write(hb)
    out.write(struct.pack("<I", zlib.crc32(hb)))
    for m in members:
        for f in m.frames:
            for _, a in _arrays_of(f):
                raw = a.tobytes()
                comp = zlib.compress(raw, 6)
                out.write(struct.pack("<I", len(comp)))
                out.write(comp)
                out.write(struct.pack("<I", zlib.crc32(raw)))
    out.write(END)
    return out.getvalue()


def save_feature(rep: FeatureRepresentation | FeatureGroup, path: str | os.PathLike[str]) -> Path:
    """Export (4.3.5): write the feature or feature group to ``path`` atomically."""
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
        b = bytes(self.data[self.pos : self.pos + n])
        self.pos += n
        return b

    def view(self, n: int, what: str) -> memoryview:
        """Like :meth:`take` without copying (for compressed blocks, which can be large)."""
        if n < 0 or self.pos + n > len(self.data):
            raise self.fail(f"truncated: {what} needs {n} bytes at offset {self.pos}, only {len(self.data) - self.pos} left")
        v = self.data[self.pos : self.pos + n]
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
    """One array block, inflated piece by piece into its preallocated array (never past its announced size)."""
    expected = int(np.prod(shape)) * np.dtype(dtype).itemsize
    clen = r.u32(f"{what} length")
    if clen > len(r.data) - r.pos:
        raise r.fail(f"truncated: {what} needs {clen} bytes at offset {r.pos}, only {len(r.data) - r.pos} left")
    comp = r.data[r.pos : r.pos + clen]
    r.pos += clen
    buf = np.empty(expected, dtype=np.uint8)
    d = zlib.decompressobj()
    filled = 0
    pending: bytes | memoryview = comp
    try:
        while True:
            piece = d.decompress(pending, min(expected + 1 - filled, _PIECE))
            if filled + len(piece) > expected:
                raise r.fail(f"{what}: holds more than the {expected} bytes announced once decompressed")
            buf[filled : filled + len(piece)] = np.frombuffer(piece, dtype=np.uint8)
            filled += len(piece)
            pending = d.unconsumed_tail
            if d.eof or (not piece and not pending):
                break  # (an empty input is fed again while the output limit held some back)
    except zlib.error:
        raise r.fail(f"{what}: compressed data is corrupt (zlib error)") from None
    if filled != expected or not d.eof or d.unconsumed_tail or d.unused_data:
        raise r.fail(f"{what}: holds {filled}{'+' if d.unconsumed_tail or d.unused_data else ''} bytes once decompressed, expected {expected}")
    crc = r.u32(f"{what} checksum")
    if zlib.crc32(buf.data) != crc:  # the array's bytes (buf.data: numpy's stubs give ndarray no buffer type)
        raise r.fail(f"{what}: checksum mismatch (the data is corrupt)")
    a = buf.view(dtype)
    if a.dtype.kind == "f":
        for i in range(0, len(a), 1 << 20):  # in slices: no array-sized temporary
            if not np.isfinite(a[i : i + (1 << 20)]).all():
                raise r.fail(f"{what}: holds NaN or infinite values")
    return a.reshape(shape)


def feature_from_bytes(data: bytes, *, where: str = "<bytes>", max_bytes: int = MAX_DECODED_BYTES) -> FeatureRepresentation | FeatureGroup:
    """Parse and validate ``.stf`` bytes (see the module docstring); BadFile on any problem.

    Returns a FeatureRepresentation, or a FeatureGroup for a group file. ``max_bytes``: the most the
    file's arrays may take once decompressed (checked before anything is allocated).
    """
    try:
        return _parse(bytes(data), where, int(max_bytes))
    except SmartShapesError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, OverflowError, MemoryError, RecursionError) as e:  # last line of defence
        raise BadFile(where, f"is not a valid feature file ({type(e).__name__})", "export the feature again") from None


def _frames_sizes(frames_h: list, r: _Reader, where: str) -> int:
    """Bytes the arrays of these frames announce (validating the counts), before any is read."""
    total = 0
    for i, fh in enumerate(frames_h):
        w = f"{where}frames[{i}]"
        kind = _get(fh, "kind", str, r, w)
        if kind == "mesh":
            total += 12 * _int(fh, "n_vertices", 1, 10**8, r, w) + 12 * _int(fh, "n_faces", 1, 10**8, r, w)
        elif kind == "texture":
            R = _int(fh, "size", 1, _MAX_TEXTURE, r, w)
            total += 25 * R * R
        else:
            raise r.fail(f"header: {w}.kind must be 'mesh' or 'texture'")
    return total


def _fps_in(h: dict, r: _Reader, version: int) -> float:
    if not isinstance(h, dict) or "fps" not in h:
        raise r.fail("header: header has no field 'fps'")
    v = h["fps"]
    if v is None:
        return 0.0
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise r.fail("header: fps must be a positive number of frames per second (or null when unknown)")
    if v < 0 or (v == 0 and version >= 2) or v > _MAX_FPS:
        raise r.fail(f"header: fps must be a positive number of frames per second up to {_MAX_FPS:g} (or null when unknown)")
    return float(v)  # 0 in a version-1 file: unknown


def _read_frames(r: _Reader, frames_h: list, where: str) -> list:
    reps: list[FrameRep] = []
    last = None
    for i, fh in enumerate(frames_h):
        w = f"{where}frames[{i}]"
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
        else:
            R = _int(fh, "size", 1, _MAX_TEXTURE, r, w)
            half = _num(fh, "half_size", r, w, positive=True)
            height = _num(fh, "height", r, w)
            base = _num(fh, "base", r, w)
            D = _block(r, "<f4", (R, R, 3), f"{w} displacement texture")
            N = _block(r, "<f4", (R, R, 3), f"{w} normal texture")
            M = _block(r, "|u1", (R, R), f"{w} mask")
            if M.max(initial=0) > 1:
                raise r.fail(f"{w} mask: values must be 0 or 1")
            reps.append(TextureFrame(frame, centre, half, D, N, M.view(bool), height, base))
    return reps


def _parse(data: bytes, where: str, max_bytes: int) -> FeatureRepresentation | FeatureGroup:
    r = _Reader(data, where)
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        raise r.fail(
            "is not a smartshapes space-time feature file (bad magic bytes)", "export features with 'smartshapes fluids copy -o FEATURE.stf'"
        )
    r.take(len(MAGIC), "magic")
    version, flags, hlen = struct.unpack("<HHI", r.take(8, "version and header length"))
    if version not in READS:
        raise r.fail(
            f"has format version {version}; this smartshapes reads versions {', '.join(map(str, READS))}", "export it again with this version"
        )
    if flags != 0:
        raise r.fail(f"has unknown flags {flags:#x}")
    if hlen > _MAX_HEADER:
        raise r.fail(f"announces a {hlen}-byte header, more than the {_MAX_HEADER} allowed")
    hb = r.take(hlen, "header")
    if zlib.crc32(hb) != r.u32("header checksum"):
        raise r.fail("header checksum mismatch (the file is corrupt)")
    try:  # the shared bounded JSON loader (size, depth, items)
        h = parse_json(hb, f"{where}: header", limits=_HEADER_LIMITS, what=".stf header")
    except BadFile as e:
        raise r.fail(e.problem) from None
    kind = h.get("kind") if isinstance(h, dict) else None
    if kind not in (KIND, GROUP_KIND) or (kind == GROUP_KIND and version < 2):
        raise r.fail(f"header kind must be {KIND!r}{' or ' + repr(GROUP_KIND) if version >= 2 else ''}")  # never the file's own value
    axes = _vec(_get(h, "axes", list, r, "header"), (3, 3), r, "axes")
    if not np.allclose(axes @ axes.T, np.eye(3), atol=1e-5):
        raise r.fail("header: axes are not orthonormal")
    origin = _vec(_get(h, "origin", list, r, "header"), (3,), r, "origin")
    source = _get(h, "source", str, r, "header")
    fps = _fps_in(h, r, version)
    if kind == KIND:
        members_h = [h]
        prefix = [""]
    else:
        members_h = _get(h, "members", list, r, "header")
        if not 1 <= len(members_h) <= _MAX_MEMBERS:
            raise r.fail(f"header: a group holds {len(members_h)} features; it has 1..{_MAX_MEMBERS}")
        prefix = [f"members[{j}]." for j in range(len(members_h))]
    total = 0
    frames_of = []
    for mh, pre in zip(members_h, prefix):
        frames_h = _get(mh, "frames", list, r, pre.rstrip(".") or "header")
        if not 1 <= len(frames_h) <= _MAX_FRAMES:
            raise r.fail(f"header: {pre}frames holds {len(frames_h)} frames; a feature has 1..{_MAX_FRAMES}")
        frames_of.append(frames_h)
        total += _frames_sizes(frames_h, r, pre)
    if total > max_bytes:
        raise r.fail(
            f"its arrays take {total} bytes once decompressed, more than the limit of {max_bytes} bytes",
            "if the file is genuine, load it with a larger max_bytes (smartshapes.fluids.load_feature(path, max_bytes=...))",
        )
    if total > _DEFLATE_RATIO * len(data) + (1 << 20):
        raise r.fail(f"announces {total} bytes of arrays, more than {len(data)} compressed bytes can hold (the file is corrupt)")
    members = []
    for mh, pre, frames_h in zip(members_h, prefix, frames_of):
        offsets = _vec(_get(mh, "offsets", list, r, pre.rstrip(".") or "header"), (len(frames_h), 3), r, f"{pre}offsets")
        fid = _get(mh, "feature_id", int, r, pre.rstrip(".") or "header")
        reps = _read_frames(r, frames_h, pre)
        members.append(FeatureRepresentation(reps, axes, origin, offsets, source, fid, fps))
    end = r.take(len(END), "end marker")
    if end != END:
        raise r.fail("end marker missing (the file is corrupt)")
    if r.pos != len(data):
        raise r.fail(f"has {len(data) - r.pos} unexpected bytes after the end marker")
    if kind == KIND:
        return members[0]
    try:
        return FeatureGroup(members, source, fps)
    except BadInput as e:
        raise r.fail(str(e)) from None


def load_feature(path: str | os.PathLike[str], *, max_bytes: int = MAX_DECODED_BYTES) -> FeatureRepresentation | FeatureGroup:
    """Import (4.3.5): read and validate a ``.stf`` file (the file is never modified).

    Returns a FeatureRepresentation, or a FeatureGroup when the file holds a group. ``max_bytes``:
    the most the file's arrays may take once decompressed (module docstring).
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
    out: dict[str, Any] = {
        "kind": "space-time feature group" if isinstance(rep, FeatureGroup) else "space-time feature",
        "format": "stf",
        "frames": len(rep),
        "first_frame": int(rep.first_frame),
        "mesh_frames": kinds.count("m"),
        "texture_frames": kinds.count("t"),
        "source": rep.source,
    }
    if isinstance(rep, FeatureGroup):
        out["features"] = rep.feature_ids
    else:
        out["feature_id"] = int(rep.feature_id)
    out.update(fps=float(rep.fps) if rep.fps > 0 else None, origin=[float(x) for x in rep.origin])
    return out
