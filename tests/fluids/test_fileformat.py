"""The .stf feature file: exact round trip, versioned, checksummed, validated, fuzzed."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from smartshapes.errors import BadFile, SmartShapesError
from smartshapes.fluids.fileformat import MAGIC, feature_from_bytes, feature_to_bytes, load_feature, save_feature


@pytest.fixture(scope="module")
def small_rep(crown_rep):
    """The drop's first mesh frame and two crown texture frames (a mixed feature, small)."""
    import copy

    rep = copy.deepcopy(crown_rep)
    rep.frames = [rep.frames[8], rep.frames[9], rep.frames[10]]
    rep.offsets = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.02, 0.0]])
    return rep


@pytest.fixture(scope="module")
def blob(small_rep):
    return feature_to_bytes(small_rep)


def test_a_feature_round_trips_exactly(small_rep, tmp_path):
    path = save_feature(small_rep, tmp_path / "crown.stf")
    back = load_feature(path)
    assert back.kinds == small_rep.kinds == "mtt"
    np.testing.assert_array_equal(back.axes, small_rep.axes)
    np.testing.assert_array_equal(back.offsets, small_rep.offsets)
    for a, b in zip(back.frames, small_rep.frames):
        assert a.frame == b.frame
        np.testing.assert_array_equal(a.centre, b.centre)
        if a.kind == "mesh":
            np.testing.assert_array_equal(a.vertices, b.vertices)
            np.testing.assert_array_equal(a.faces, b.faces)
        else:
            np.testing.assert_array_equal(a.disp, b.disp)
            np.testing.assert_array_equal(a.normal, b.normal)
            np.testing.assert_array_equal(a.mask, b.mask)
            assert (a.half_size, a.height, a.base) == (b.half_size, b.height, b.base)
    assert back.source == small_rep.source and back.feature_id == small_rep.feature_id


def test_truncated_files_name_the_problem(blob):
    for cut in (0, 5, len(MAGIC) + 3, 40, len(blob) // 2, len(blob) - 9, len(blob) - 1):
        with pytest.raises(BadFile, match="truncated|magic|end marker|corrupt"):
            feature_from_bytes(blob[:cut], where="crown.stf")


def test_another_version_is_refused_with_its_number(blob):
    other = blob[:8] + struct.pack("<H", 7) + blob[10:]
    with pytest.raises(BadFile, match="version 7"):
        feature_from_bytes(other, where="crown.stf")


def test_a_flipped_byte_fails_a_checksum(blob):
    i = len(blob) - 200
    bad = blob[:i] + bytes([blob[i] ^ 0x40]) + blob[i + 1 :]
    with pytest.raises(BadFile):
        feature_from_bytes(bad, where="crown.stf")
    hlen = struct.unpack("<I", blob[12:16])[0]
    bad = blob[:20] + bytes([blob[20] ^ 1]) + blob[21:]
    with pytest.raises(BadFile, match="header checksum"):
        feature_from_bytes(bad)
    assert hlen > 0


def test_a_compression_bomb_is_bounded(blob):
    # a block announcing R x R x 3 floats but decompressing to much more is refused, not inflated
    hlen = struct.unpack("<I", blob[12:16])[0]
    start = 16 + hlen + 4
    clen = struct.unpack("<I", blob[start : start + 4])[0]
    bomb = zlib.compress(b"\0" * (50 * 1024 * 1024))
    bad = blob[:start] + struct.pack("<I", len(bomb)) + bomb + blob[start + 4 + clen :]
    with pytest.raises(BadFile, match="decompressed"):
        feature_from_bytes(bad)


def test_missing_and_foreign_files(tmp_path):
    with pytest.raises(BadFile, match="does not exist"):
        load_feature(tmp_path / "nope.stf")
    (tmp_path / "x.stf").write_bytes(b"PK\x03\x04 not a feature")
    with pytest.raises(BadFile, match="magic"):
        load_feature(tmp_path / "x.stf")


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.binary(max_size=512))
def test_arbitrary_bytes_raise_only_smartshapes_errors(data):
    with pytest.raises(SmartShapesError):
        feature_from_bytes(MAGIC + data)
    with pytest.raises(SmartShapesError):
        feature_from_bytes(data)


@settings(max_examples=200, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture], deadline=None)
@given(st.data())
def test_mutated_valid_files_raise_only_smartshapes_errors(blob, data):
    b = bytearray(blob)
    for _ in range(data.draw(st.integers(1, 8))):
        i = data.draw(st.integers(0, len(b) - 1))
        b[i] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        b = b[: data.draw(st.integers(0, len(b)))]
    try:
        feature_from_bytes(bytes(b))
    except SmartShapesError:
        pass


def test_info_describes_a_feature_file_and_rejects_a_corrupt_one(small_rep, blob, tmp_path):
    from smartshapes.core.io import describe

    path = save_feature(small_rep, tmp_path / "crown.stf")
    d = describe(path)
    assert d["kind"] == "space-time feature" and d["frames"] == 3
    assert (d["mesh_frames"], d["texture_frames"]) == (1, 2)
    bad = tmp_path / "cut.stf"
    bad.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(SmartShapesError, match="cut.stf"):
        describe(bad)


def _zero_texture_file(R: int, *, fps=30.0, version: int = 2, blocks: bool = True) -> bytes:
    """A valid .stf of one R x R texture frame of zeros, written without ever holding R x R x 3 floats.

    ``blocks=False`` writes empty blocks instead (a file that can only be refused from its header).
    """
    header = {
        "kind": "smartshapes.fluids.feature",
        "source": "crafted",
        "feature_id": 0,
        "fps": fps,
        "axes": np.eye(3).tolist(),
        "origin": [0.0, 0.0, 0.0],
        "offsets": [[0.0, 0.0, 0.0]],
        "frames": [{"kind": "texture", "frame": 0, "centre": [0.0, 0.0, 0.0], "size": R, "half_size": 1.0, "height": 0.0, "base": 0.0}],
    }
    import json

    hb = json.dumps(header).encode()
    out = [MAGIC, struct.pack("<HHI", version, 0, len(hb)), hb, struct.pack("<I", zlib.crc32(hb))]
    chunk = bytes(1 << 22)
    for nbytes in (12 * R * R, 12 * R * R, R * R) if blocks else (0, 0, 0):
        c, crc, left, parts = zlib.compressobj(6), 0, nbytes, []
        while left:
            piece = chunk[: min(left, len(chunk))]
            parts.append(c.compress(piece))
            crc = zlib.crc32(piece, crc)
            left -= len(piece)
        parts.append(c.flush())
        comp = b"".join(parts)
        out += [struct.pack("<I", len(comp)), comp, struct.pack("<I", crc)]
    out.append(b"SSTF-END")
    return b"".join(out)


def _peak_bytes(fn):
    import tracemalloc

    tracemalloc.start()
    try:
        fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak


def test_a_texture_bomb_is_refused_before_anything_is_allocated():
    from smartshapes.fluids.fileformat import MAX_DECODED_BYTES

    # issue 17: a 1.6 MB file announcing one 8192^2 zero texture (1.7 GB decoded) peaked at 2.7 GB
    bomb = _zero_texture_file(8192, blocks=False)  # refused from its header: the blocks are never read

    def load():
        with pytest.raises(BadFile, match="out of range|limit"):
            feature_from_bytes(bomb, where="bomb.stf")

    assert _peak_bytes(load) < 3 * len(bomb) + 1_000_000
    # within the texture range but past the decoded-size limit: refused the same way
    big = _zero_texture_file(4096, blocks=False)
    with pytest.raises(BadFile, match="limit"):
        feature_from_bytes(big, where="big.stf", max_bytes=MAX_DECODED_BYTES // 4)


def test_a_large_genuine_file_loads_at_about_the_size_of_its_arrays():
    R = 2048
    blob = _zero_texture_file(R)
    decoded = 25 * R * R  # 105 MB of arrays from a ~100 kB file
    got = []
    peak = _peak_bytes(lambda: got.append(feature_from_bytes(blob)))
    assert got[0].frames[0].disp.shape == (R, R, 3) and got[0].frames[0].disp.flags.writeable
    assert peak < 1.15 * decoded + 20_000_000  # never the 2-3x of inflating then copying
    with pytest.raises(BadFile, match=r"limit of 50000000 bytes"):
        feature_from_bytes(blob, where="crafted.stf", max_bytes=50_000_000)


@pytest.mark.parametrize("fps", [-24.0, 0.0, float("nan"), "24", True])
def test_a_frame_rate_must_be_positive_or_unknown(fps):
    import json

    blob = _zero_texture_file(8, fps=fps if not isinstance(fps, float) or np.isfinite(fps) else None)
    if isinstance(fps, float) and not np.isfinite(fps):  # JSON has no NaN: write it the way Python would
        hlen = struct.unpack("<I", blob[12:16])[0]
        h = json.loads(blob[16 : 16 + hlen])
        h["fps"] = float("nan")
        hb = json.dumps(h).encode()
        blob = blob[:12] + struct.pack("<I", len(hb)) + hb + struct.pack("<I", zlib.crc32(hb)) + blob[16 + hlen + 4 :]
    # a NaN is refused already by the bounded JSON loader of the header (JSON has no NaN)
    with pytest.raises(BadFile, match="fps|NaN"):
        feature_from_bytes(blob, where="x.stf")


def test_an_unknown_frame_rate_reads_as_unknown_and_version_1_files_still_load(small_rep):
    import copy

    rep = copy.deepcopy(small_rep)
    rep.fps = 0.0
    back = feature_from_bytes(feature_to_bytes(rep))
    assert back.fps == 0.0  # written as null
    v1 = _zero_texture_file(8, fps=0.0, version=1)  # what the first version wrote for "unknown"
    assert feature_from_bytes(v1).fps == 0.0
    with pytest.raises(BadFile, match="fps"):
        feature_from_bytes(_zero_texture_file(8, fps=0.0, version=2))
