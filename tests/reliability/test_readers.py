"""Every reader, every class of bad input (issue 17): a one-line SmartShapesError or a clean load.

The classes: empty, random bytes, text that is not the format (with a secret in it), truncated
halves, flipped bytes, NUL bytes; for JSON readers also deep nesting, item bombs, NaN/Infinity/
1e400 literals, and every field of a valid document replaced by a value of each wrong kind
(strings holding a secret, huge and negative numbers, nulls, arrays, objects). A reader passes
when it returns or raises a :class:`SmartShapesError` whose message is one line and never repeats
the secret planted in the file.
"""

from __future__ import annotations

import json
import os
import random
import zlib
from pathlib import Path

import pytest

from rel import JSON_READERS, PENDING, READERS, SECRET, assert_clean, classify

FILE_READERS = sorted(READERS)


def _params(names):
    out = []
    for n in names:
        marks = [pytest.mark.xfail(reason=PENDING[n], strict=False)] if n in PENDING else []
        out.append(pytest.param(n, marks=marks, id=n))
    return out


def _bad_contents(valid: bytes) -> dict[str, bytes]:
    rnd = random.Random(17)
    flipped = bytearray(valid)
    for _ in range(max(1, len(flipped) // 50)):
        i = rnd.randrange(len(flipped))
        flipped[i] ^= 1 << rnd.randrange(8)
    return {
        "empty": b"",
        "one byte": b"{",
        "random bytes": bytes(rnd.randrange(256) for _ in range(2048)) + SECRET.encode(),
        "secret text": f"admin,{SECRET}\nroot:x:0:0:{SECRET}:/root:/bin/bash\n".encode(),
        "secret csv": f"x,y\n1,{SECRET}\n{SECRET},2\n".encode(),
        "secret header": f"{SECRET} 12\nncols {SECRET}\n".encode(),
        "truncated half": valid[: len(valid) // 2],
        "truncated end": valid[:-7] if len(valid) > 7 else b"",
        "flipped bytes": bytes(flipped),
        "NUL bytes": valid[: len(valid) // 3] + b"\x00" * 64 + valid[len(valid) // 3 :],
        "doubled": valid + valid,
    }


def _write_like(tmp_path: Path, sample: Path, data: bytes) -> Path:
    """``data`` written under the sample's own file name, next to copies of its companions."""
    import shutil

    for sib in sample.parent.iterdir():  # companions: graph.json for cuts, track.glb for labels, ...
        if sib.is_file() and sib.name != sample.name and sib.stat().st_size < 5_000_000:
            shutil.copy2(sib, tmp_path / sib.name)
    p = tmp_path / sample.name
    p.write_bytes(data)
    return p


@pytest.mark.parametrize("reader", _params([n for n in FILE_READERS]))
def test_every_reader_refuses_bad_bytes_with_one_clean_line(reader, samples, tmp_path):
    key, fn = READERS[reader]
    sample = samples[key]
    valid = sample.read_bytes()
    failures = []
    for case, data in _bad_contents(valid).items():
        d = tmp_path / case.replace(" ", "_")
        d.mkdir()
        p = _write_like(d, sample, data)
        try:
            assert_clean(classify(fn, p), what=f"{reader} / {case}")
        except AssertionError as e:
            failures.append(str(e))
    assert not failures, "\n\n".join(failures)


def test_a_missing_file_and_a_folder_are_clean_errors(samples, tmp_path):
    for name, (key, fn) in READERS.items():
        if name in PENDING:
            continue
        for p in (tmp_path / ("nope" + samples[key].suffix), tmp_path):
            kind, msg = classify(fn, p)
            assert kind == "error", f"{name} on {p}: {kind} {msg}"


# ------------------------------------------------------------------------------------------
# JSON readers
# ------------------------------------------------------------------------------------------


def _json_bombs() -> dict[str, bytes]:
    return {
        "deep arrays": b"[" * 100_000 + b"]" * 100_000,
        "deep objects": b'{"a":' * 50_000 + b"1" + b"}" * 50_000,
        "deep in a field": b'{"format": "x", "extent": ' + b"[" * 5000 + b"]" * 5000 + b"}",
        "item bomb": b"[" + b"{}," * 5_000_000 + b"{}]",
        "NaN": b'{"x": NaN}',
        "Infinity": b'{"x": -Infinity}',
        "1e400": b'{"x": 1e400}',
        "huge int": b'{"x": ' + b"9" * 5000 + b"}",
        "not an object": b"[1, 2, 3]",
        "a string": b'"' + SECRET.encode() + b'"',
        "bad escape": b'{"x": "\\uZZZZ ' + SECRET.encode() + b'"}',
        "latin-1": '{"x": "\u00e9t\u00e9"}'.encode("latin-1"),
    }


@pytest.mark.parametrize("reader", _params(JSON_READERS))
def test_json_readers_survive_bombs_and_non_numbers(reader, samples, tmp_path):
    key, fn = READERS[reader]
    failures = []
    for case, data in _json_bombs().items():
        d = tmp_path / case.replace(" ", "_")
        d.mkdir()
        p = _write_like(d, samples[key], data)
        result = classify(fn, p)
        try:
            assert_clean(result, what=f"{reader} / {case}")
            if case in ("deep arrays", "deep objects", "item bomb", "NaN", "Infinity", "1e400", "huge int"):
                assert result[0] == "error", f"{reader} / {case}: accepted"
        except AssertionError as e:
            failures.append(str(e))
    assert not failures, "\n\n".join(failures)


def _paths(doc, prefix=()):
    """Every (path, value) of a JSON document, depth first."""
    yield prefix, doc
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


def _replaced(doc, path, value):
    doc = json.loads(json.dumps(doc))
    if not path:
        return value
    cur = doc
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = value
    return doc


#: the wrong kinds a field is replaced with (a number where a name goes, a name where a number goes ...)
WRONG = [SECRET, f"admin,{SECRET}", 5, -1, 0, 1e30, -1e300, 1.5, None, True, [], {}, [SECRET], {SECRET: SECRET}, [[[[[]]]]]]
#: fields sampled per reader (spread over the document); features re-run an extraction when valid
FIELDS = {"features": 12}
#: fields that name another file; always fuzzed (a recorded path is file content too)
REFERENCES = {"source", "path", "file", "library", "terrain", "sequence"}


@pytest.mark.parametrize("reader", _params(JSON_READERS))
def test_every_field_of_every_json_format_refuses_wrong_kinds(reader, samples, tmp_path):
    key, fn = READERS[reader]
    sample = samples[key]
    doc = json.loads(sample.read_text())
    paths = [p for p, _ in _paths(doc)]
    n = FIELDS.get(reader, 40)
    # a fixed seed (str hash() differs per process), and the fields that name other files always
    rnd = random.Random(zlib.crc32(reader.encode()))
    n = int(os.environ.get("SMARTSHAPES_FUZZ_FIELDS", n))
    named = [q for q in paths[1:] if q and q[-1] in REFERENCES]
    rest = [q for q in paths[1:] if q not in named]
    picked = paths if len(paths) <= n else [paths[0]] + named + sorted(rnd.sample(rest, max(0, min(len(rest), n - 1 - len(named)))), key=len)
    failures = []
    for j, path in enumerate(picked):
        values = WRONG if reader != "features" else [SECRET, -1, 1e30, None, {}]
        for k, value in enumerate(values):
            d = tmp_path / f"{j}_{k}"
            d.mkdir()
            p = _write_like(d, sample, json.dumps(_replaced(doc, path, value)).encode())
            try:
                assert_clean(classify(fn, p), what=f"{reader}: {'/'.join(map(str, path))} = {value!r}")
            except AssertionError as e:
                failures.append(str(e))
    assert not failures, f"{len(failures)} failures:\n\n" + "\n\n".join(failures[:12])


@pytest.mark.parametrize("reader", _params(JSON_READERS))
def test_numbers_out_of_range_are_refused_or_harmless(reader, samples, tmp_path):
    """Every number of a valid document replaced by NaN-like extremes: no crash, no hang, no echo."""
    key, fn = READERS[reader]
    sample = samples[key]
    doc = json.loads(sample.read_text())
    nums = [p for p, v in _paths(doc) if isinstance(v, (int, float)) and not isinstance(v, bool)]
    rnd = random.Random(3)
    picked = nums if len(nums) <= 25 else rnd.sample(nums, 25)
    if reader == "features":
        picked = picked[:6]
    failures = []
    for j, path in enumerate(picked):
        for k, value in enumerate((1e300, -1e300, 2**70, -(2**70), 1e-300)):
            d = tmp_path / f"{j}_{k}"
            d.mkdir()
            p = _write_like(d, sample, json.dumps(_replaced(doc, path, value)).encode())
            try:
                assert_clean(classify(fn, p), what=f"{reader}: {'/'.join(map(str, path))} = {value!r}")
            except AssertionError as e:
                failures.append(str(e))
    assert not failures, f"{len(failures)} failures:\n\n" + "\n\n".join(failures[:12])


def test_sequence_folders_with_bad_frames_are_clean_errors(samples, tmp_path):
    import shutil

    from rel import _sequence_frames

    for key in ("sequence_dir", "sequence_obj"):
        src = samples[key]
        for case, data in _bad_contents(b"x" * 64).items():
            d = tmp_path / f"{key}_{case.replace(' ', '_')}"
            shutil.copytree(src, d)
            victim = sorted(d.iterdir())[1]
            victim.write_bytes(data)
            assert_clean(classify(_sequence_frames, d), what=f"{key} / {case}")
    assert os.listdir(samples["sequence_dir"])  # the samples are untouched
