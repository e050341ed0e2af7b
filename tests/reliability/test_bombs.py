"""Small files that announce huge contents (issue 17 item 3): refused before they allocate.

Each one is read in a fresh interpreter under an address-space limit (``RLIMIT_AS`` 1.5 GB) and
a timeout; the child reports its peak resident memory, which must stay under 1 GB, and the read
must end in a SmartShapesError (a one-line error from the CLI), never in a MemoryError, a kill
or a hang.
"""

from __future__ import annotations

import json
import struct
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pytest

from rel import bounded_cli, bounded_python

PEAK_LIMIT_MB = 1024


_CHUNK = 1 << 22


def _zeros_block(n: int) -> bytes:
    """One .stf array block of ``n`` zero bytes, compressed without ever holding ``n`` bytes.

    A zlib stream built from one raw-deflate block per 4 MiB chunk (each ended by a full flush,
    so every chunk compresses to the same bytes), an empty final block and the Adler-32 of the
    whole: ~1000:1, in a fraction of the time compressing the zeros would take.
    """
    zero = bytes(_CHUNK)
    k, rest = divmod(n, _CHUNK)
    raw = zlib.compressobj(9, zlib.DEFLATED, -15)
    blocks = []
    if k:
        one = raw.compress(zero) + raw.flush(zlib.Z_FULL_FLUSH)
        blocks.append(one * k)
    if rest:
        blocks.append(raw.compress(bytes(rest)) + raw.flush(zlib.Z_FULL_FLUSH))
    blocks.append(raw.flush(zlib.Z_FINISH))
    adler, crc = 1, 0
    for _ in range(k):
        adler, crc = zlib.adler32(zero, adler), zlib.crc32(zero, crc)
    if rest:
        adler, crc = zlib.adler32(bytes(rest), adler), zlib.crc32(bytes(rest), crc)
    data = b"\x78\xda" + b"".join(blocks) + struct.pack(">I", adler)
    return struct.pack("<I", len(data)) + data + struct.pack("<I", crc)


def stf_texture_bomb(path: Path, size: int = 8192) -> Path:
    """A .stf with one ``size``^2 texture frame of zeros (8192: 1.6 GB of arrays in ~1.6 MB)."""
    from smartshapes.fluids.fileformat import END, MAGIC, VERSION

    header = {
        "kind": "smartshapes.fluids.feature",
        "source": "bomb",
        "feature_id": 0,
        "fps": 24.0,
        "axes": np.eye(3).tolist(),
        "origin": [0, 0, 0],
        "offsets": [[0, 0, 0]],
        "frames": [{"kind": "texture", "frame": 0, "centre": [0, 0, 0], "size": size, "half_size": 1.0, "height": 0.0, "base": 0.0}],
    }
    hb = json.dumps(header).encode()
    with open(path, "wb") as f:
        f.write(MAGIC + struct.pack("<HHI", VERSION, 0, len(hb)) + hb + struct.pack("<I", zlib.crc32(hb)))
        tex = _zeros_block(size * size * 12)
        f.write(tex + tex + _zeros_block(size * size))
        f.write(END)
    return path


# the child's own high-water mark: VmHWM belongs to the address space exec created (ru_maxrss is
# not reset by execve on Linux: a child of a 1.6 GB test process would report 1.6 GB)
_PEAK = "print('PEAK_MB', [int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM:')][0] / 1024)"


def _run_reader(call: str, timeout: float = 120.0):
    code = textwrap.dedent(f"""
        import sys
        from smartshapes.errors import SmartShapesError
        try:
            {call}
            print('RESULT ok')
        except SmartShapesError as e:
            print('RESULT error', str(e).replace(chr(10), ' '))
        {_PEAK}
    """)
    r = bounded_python(code, timeout=timeout)
    out = r.stdout
    assert r.returncode == 0, f"child died ({r.returncode}): {r.stderr[-2000:]}"
    peak = float(out.split("PEAK_MB")[1].split()[0])
    result = out.split("RESULT ")[1].splitlines()[0]
    return result, peak


def test_stf_texture_bomb_is_refused_before_allocating(tmp_path):
    p = stf_texture_bomb(tmp_path / "bomb.stf")
    assert p.stat().st_size < 3_000_000
    result, peak = _run_reader(f"from smartshapes.fluids.fileformat import load_feature; load_feature({str(p)!r})")
    assert result.startswith("error"), result  # refused from the header: texture size or decoded budget
    assert peak < 300, f"peak {peak:.0f} MB"
    r = bounded_cli("info", p, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr


def test_the_largest_texture_the_format_allows_stays_under_a_gigabyte(tmp_path):
    from smartshapes.fluids import fileformat

    size = getattr(fileformat, "_MAX_TEXTURE", 4096)
    p = stf_texture_bomb(tmp_path / "max.stf", size=size)
    result, peak = _run_reader(f"from smartshapes.fluids.fileformat import load_feature; load_feature({str(p)!r})", timeout=300)
    assert peak < PEAK_LIMIT_MB, f"{result}: peak {peak:.0f} MB"


def test_stf_texture_within_the_budget_still_loads(tmp_path):
    p = stf_texture_bomb(tmp_path / "ok.stf", size=512)  # 6.5 MB of arrays
    result, peak = _run_reader(f"from smartshapes.fluids.fileformat import load_feature; r = load_feature({str(p)!r}); assert len(r) == 1")
    assert result == "ok" and peak < PEAK_LIMIT_MB


def test_stf_budget_is_a_parameter(tmp_path):
    p = stf_texture_bomb(tmp_path / "ok.stf", size=512)
    result, _ = _run_reader(f"from smartshapes.fluids.fileformat import load_feature; load_feature({str(p)!r}, max_bytes=1_000_000)")
    assert result.startswith("error") and "1000000" in result


@pytest.mark.parametrize("kind", ["png", "tif", "npy"])
def test_heightmap_bombs_are_refused_from_their_header(tmp_path, kind):
    """20000^2 zeros: 1.7 MB as a compressed TIFF, 400 million cells (3.2 GB as float64)."""
    p = tmp_path / f"bomb.{kind}"
    n = 20000
    if kind == "tif":
        import tifffile

        n = 20480
        tiles = (np.zeros((256, 256), np.uint8) for _ in range((n // 256) ** 2))  # the writer never holds the grid either
        tifffile.imwrite(p, tiles, shape=(n, n), dtype=np.uint8, compression="zlib", tile=(256, 256))
    elif kind == "png":
        _png_bomb(p, n)
    else:
        with open(p, "wb") as f:  # a header announcing (n, n) float64 and no data
            np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False, "shape": (n, n)})
    assert p.stat().st_size < 5_000_000
    result, peak = _run_reader(f"from smartshapes.core.io import load_heightmap; load_heightmap({str(p)!r})")
    assert result.startswith("error"), result
    assert peak < PEAK_LIMIT_MB, f"peak {peak:.0f} MB"


def _png_bomb(p: Path, n: int) -> None:
    """An ``n`` x ``n`` 8-bit grey PNG of zeros, written chunk by chunk."""

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    comp = zlib.compressobj(9)
    row = b"\x00" * (n + 1)
    idat = b"".join(comp.compress(row) for _ in range(n)) + comp.flush()
    with open(p, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", n, n, 8, 0, 0, 0, 0)) + chunk(b"IDAT", idat) + chunk(b"IEND", b""))


def test_json_near_the_item_limit_stays_under_a_gigabyte(tmp_path):
    """The worst document the default limits let through (~8 million items) fits in memory."""
    p = tmp_path / "many.json"
    p.write_bytes(b"[" + b"{}," * 3_900_000 + b"{}]")
    result, peak = _run_reader(f"from smartshapes.core.io import load_json; load_json({str(p)!r})")
    assert peak < PEAK_LIMIT_MB, f"peak {peak:.0f} MB"
    p.write_bytes(b"[" + b"[]," * 9_000_000 + b"[]]")
    result, peak = _run_reader(f"from smartshapes.core.io import load_json; load_json({str(p)!r})")
    assert result.startswith("error") and peak < PEAK_LIMIT_MB, (result, peak)


def _mpd_bomb(path: Path, levels: int = 40) -> Path:
    """Submodel k references submodel k+1 twice: 2^levels instanced bricks from a few lines."""
    lines = []
    for k in range(levels):
        lines += [f"0 FILE m{k}.ldr", f"0 m{k}"]
        lines += [f"1 16 0 0 0 1 0 0 0 1 0 0 0 1 m{k + 1}.ldr", f"1 16 0 -24 0 1 0 0 0 1 0 0 0 1 m{k + 1}.ldr", "0 NOFILE"]
    lines += [f"0 FILE m{levels}.ldr", f"0 m{levels}", "3 16 0 0 0 1 0 0 0 0 1", "0 NOFILE"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_mpd_exponential_expansion_is_refused_within_bounds(tmp_path, shared):
    p = _mpd_bomb(tmp_path / "bomb.mpd")
    lib = shared("ldraw")
    result, peak = _run_reader(f"from smartshapes.parts.assembly import load_assembly; load_assembly({str(p)!r}, library={str(lib)!r})", timeout=180)
    assert result.startswith("error") and "limit" in result, result
    assert peak < PEAK_LIMIT_MB


def test_mpd_exponential_expansion_with_parts_at_the_leaves_is_refused(tmp_path, shared):
    """The issue's variant: each sub-model uses the next twice, a real part at the bottom."""
    p = _mpd_bomb(tmp_path / "bomb.mpd")
    p.write_text(p.read_text().replace("3 16 0 0 0 1 0 0 0 0 1", "1 4 0 0 0 1 0 0 0 1 0 0 0 1 3001.dat"))
    result, peak = _run_reader(
        f"from smartshapes.parts.assembly import load_assembly; load_assembly({str(p)!r}, library={str(shared('ldraw'))!r})", timeout=180
    )
    assert result.startswith("error") and "limit" in result, result
    assert peak < PEAK_LIMIT_MB
