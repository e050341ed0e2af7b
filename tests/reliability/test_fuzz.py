"""Hypothesis fuzzing of every reader (issue 17 item 5): mutated valid files never crash, hang or leak.

Two families of mutations of each reader's valid sample:

* bytes: bit flips, insertions (of the secret, of NULs, of brackets), deletions, duplications,
  truncations, and numeric tokens swapped for ``nan``, ``inf``, ``1e400``, 40-digit integers or
  the secret -- for binary and text formats alike;
* JSON structure (JSON readers): a random field replaced by a random JSON value (deep, huge,
  negative, empty, holding the secret).

Each example runs under an address-space limit (the process's current size + 1.5 GB) and a
per-example alarm; a reader passes when it returns, or raises a one-line SmartShapesError that
does not repeat the secret.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import resource
import signal
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rel import JSON_READERS, PENDING, READERS, SECRET, assert_clean, classify

#: examples per reader; SMARTSHAPES_FUZZ_SCALE multiplies them (a deeper local run: =20)
SCALE = float(os.environ.get("SMARTSHAPES_FUZZ_SCALE", "1"))
EXAMPLES = {k: max(1, int(v * SCALE)) for k, v in {"features": 8, "parts_labels": 15, "parts_assembly_glb": 15, "parts_assembly_json": 15}.items()}
DEFAULT_EXAMPLES = max(1, int(40 * SCALE))
ALARM_SECONDS = 60


def _params(names):
    return [pytest.param(n, marks=[pytest.mark.xfail(reason=PENDING[n], strict=False)] if n in PENDING else [], id=n) for n in names]


class ExampleTimeout(Exception):
    pass


@contextlib.contextmanager
def guarded_example(extra_bytes: int = int(1.5 * 2**30), seconds: int = ALARM_SECONDS):
    """Bound one example: address space (current + ``extra_bytes``) and wall time (SIGALRM)."""
    vm = 0
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmSize:"):
                vm = int(line.split()[1]) * 1024
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = vm + extra_bytes
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)

    def on_alarm(signum, frame):
        raise ExampleTimeout(f"no result after {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
        signal.signal(signal.SIGALRM, old)


_INSERTS = [SECRET.encode(), b"\x00" * 8, b"[" * 64, b"{", b"}", b"-", b"1e400", b"nan", b"\xff\xfe", b"\n", b",", b"99999999999999999999"]
_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
_TOKENS = [b"nan", b"inf", b"-inf", b"1e400", b"-1e400", b"9" * 40, b"0", b"-1", b"1e-400", SECRET.encode(), b"", b"1.5"]


@st.composite
def byte_mutation(draw, size: int):
    kind = draw(st.sampled_from(["flip", "insert", "delete", "dup", "truncate", "number"]))
    pos = draw(st.integers(0, max(size - 1, 0)))
    if kind == "flip":
        return ("flip", pos, draw(st.integers(0, 7)))
    if kind == "insert":
        return ("insert", pos, draw(st.sampled_from(_INSERTS) | st.binary(min_size=1, max_size=16)))
    if kind in ("delete", "dup"):
        return (kind, pos, draw(st.integers(1, 64)))
    if kind == "truncate":
        return ("truncate", pos, 0)
    return ("number", draw(st.integers(0, 10_000)), draw(st.sampled_from(_TOKENS)))


def apply_mutations(data: bytes, muts) -> bytes:
    b = bytearray(data)
    for kind, pos, arg in muts:
        if not b and kind != "insert":
            continue
        pos = min(pos, max(len(b) - 1, 0))
        if kind == "flip":
            b[pos] ^= 1 << arg
        elif kind == "insert":
            b[pos:pos] = arg
        elif kind == "delete":
            del b[pos : pos + arg]
        elif kind == "dup":
            b[pos:pos] = b[pos : pos + arg]
        elif kind == "truncate":
            del b[pos:]
        else:
            nums = list(_NUMBER.finditer(bytes(b)))
            if nums:
                m = nums[pos % len(nums)]
                b[m.start() : m.end()] = arg
    return bytes(b)


def _sample_bytes(samples, reader) -> tuple[Path, bytes]:
    key, _ = READERS[reader]
    p = Path(samples[key])
    return p, p.read_bytes()


def _write_case(d: Path, sample: Path, data: bytes) -> Path:
    import shutil

    d.mkdir(parents=True, exist_ok=True)
    for sib in sample.parent.iterdir():
        if sib.is_file() and sib.name != sample.name and sib.stat().st_size < 5_000_000 and not (d / sib.name).exists():
            shutil.copy2(sib, d / sib.name)
    p = d / sample.name
    p.write_bytes(data)
    return p


BYTE_READERS = sorted(READERS)


@pytest.mark.parametrize("reader", _params(BYTE_READERS))
def test_byte_mutations_of_every_reader(reader, samples, tmp_path):
    sample, valid = _sample_bytes(samples, reader)
    _, fn = READERS[reader]
    case_dir = tmp_path / "case"

    @settings(
        max_examples=EXAMPLES.get(reader, DEFAULT_EXAMPLES),
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(st.lists(byte_mutation(len(valid)), min_size=1, max_size=6))
    def one(muts):
        p = _write_case(case_dir, sample, apply_mutations(valid, muts))
        with guarded_example():
            result = classify(fn, p)
        assert_clean(result, what=f"{reader} {muts!r}")

    one()


def json_values(secret: str = SECRET):
    leaves = (
        st.none()
        | st.booleans()
        | st.integers(-(2**80), 2**80)
        | st.floats(allow_nan=False, allow_infinity=False)
        | st.sampled_from([1e308, -1e308, 1e-308, 0.0, -0.0, 2**53 + 1])
        | st.text(max_size=20)
        | st.just(secret)
        | st.just(f"admin,{secret}")
    )
    return st.recursive(
        leaves, lambda kids: st.lists(kids, max_size=6) | st.dictionaries(st.text(max_size=8) | st.just(secret), kids, max_size=6), max_leaves=30
    )


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


def _set(doc, path, value):
    if not path:
        return value
    cur = doc
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = value
    return doc


@pytest.mark.parametrize("reader", _params(JSON_READERS))
def test_json_structure_mutations_of_every_json_reader(reader, samples, tmp_path):
    sample, valid = _sample_bytes(samples, reader)
    _, fn = READERS[reader]
    paths = list(_paths(json.loads(valid)))
    case_dir = tmp_path / "case"

    @settings(
        max_examples=EXAMPLES.get(reader, DEFAULT_EXAMPLES),
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(st.lists(st.tuples(st.integers(0, len(paths) - 1), json_values()), min_size=1, max_size=3))
    def one(changes):
        doc = json.loads(valid)
        for i, value in changes:
            try:
                doc = _set(doc, paths[i], value)
            except (KeyError, IndexError, TypeError):
                pass  # an earlier change removed that path
        p = _write_case(case_dir, sample, json.dumps(doc).encode())
        with guarded_example():
            result = classify(fn, p)
        assert_clean(result, what=f"{reader} {changes!r}"[:500])

    one()
