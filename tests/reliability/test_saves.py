"""Whole saves (issue 17 item 4): a SIGKILL at any point leaves the old or the new version whole.

A child process saves two versions in turn, forever -- a file (``write_json_atomic``), a folder
(``atomic_folder``), a sequence (``save_sequence(overwrite=True)``) -- and is killed with SIGKILL
after a random delay; the target must then be exactly one of the two versions, never a mix, never
missing. The real verbs are killed the same way (``fluids paste --overwrite``, ``waterfalls
build``). Stale temporaries of the killed saves must be gone after the next save.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from rel import REPO

pytestmark = pytest.mark.slow  # processes killed during saves, end to end

TRIALS = 8

_CHILD = {
    "file": """
        import json
        from smartshapes.core.io import atomic_write  # what write_json_atomic & co. write through
        texts = [json.dumps({"version": v, "data": [v] * 400_000}) for v in (0, 1)]
        v = 0
        while True:
            with atomic_write(TARGET, "w") as f:
                for i in range(0, len(texts[v]), 16384):
                    f.write(texts[v][i:i + 16384])
                    f.flush()
            print("SAVED", v, flush=True)
            v = 1 - v
    """,
    "folder": """
        from smartshapes.core.folders import atomic_folder
        v = 0
        while True:
            with atomic_folder(TARGET) as tmp:
                for k in range(150):
                    (tmp / f"part_{k:03d}.txt").write_text(f"{v}\\n" * 2000)
            print("SAVED", v, flush=True)
            v = 1 - v
    """,
    "sequence": """
        import numpy as np
        from smartshapes.core.sequence import save_sequence
        V = np.random.default_rng(0).normal(size=(4000, 3)); F = np.arange(3 * 2000).reshape(-1, 3) % 4000
        v = 0
        while True:
            save_sequence(((V + v, F) for _ in range(25 + 5 * v)), TARGET, overwrite=True)
            print("SAVED", v, flush=True)
            v = 1 - v
    """,
}


def _check_file(target: Path) -> int:
    d = json.loads(target.read_text())
    assert set(d["data"]) == {d["version"]} and len(d["data"]) == 400_000
    return d["version"]


def _check_folder(target: Path) -> int:
    names = sorted(p.name for p in target.iterdir())
    assert names == [f"part_{k:03d}.txt" for k in range(150)], names[:5]
    versions = {p.read_text() for p in target.iterdir()}
    assert len(versions) == 1, "a mix of two versions"
    return int(versions.pop().split()[0])


def _check_sequence(target: Path) -> int:
    from smartshapes.core.sequence import MeshSequence

    seq = MeshSequence(target)
    firsts = {float(np.round(seq[i].vertices[0, 0] - seq[0].vertices[0, 0], 6)) for i in range(len(seq))}
    assert firsts == {0.0}, "frames of two versions"
    V0 = np.random.default_rng(0).normal(size=(4000, 3))
    v = int(round(float(seq[0].vertices[0, 0] - V0[0, 0])))
    assert len(seq) == 25 + 5 * v, f"version {v} with {len(seq)} frames"
    return v


CHECK = {"file": _check_file, "folder": _check_folder, "sequence": _check_sequence}


def _hidden(parent: Path, name: str) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(f".{name}."))


@pytest.mark.parametrize("kind", ["file", "folder", "sequence"])
def test_sigkill_at_any_point_leaves_the_old_or_the_new_version_whole(kind, tmp_path):
    target = tmp_path / ("out.json" if kind == "file" else "out")
    code = f"from pathlib import Path\nTARGET = Path({str(target)!r})\n" + textwrap.dedent(_CHILD[kind])
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    rnd = random.Random(17)
    seen = set()
    durations = []
    hits = 0
    for trial in range(TRIALS):
        p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
        try:
            t0 = time.perf_counter()
            line = p.stdout.readline()  # the first save is complete: from now on a kill hits a later save
            assert line.startswith("SAVED"), p.stderr.read()[-2000:]
            durations.append(time.perf_counter() - t0)
            time.sleep(rnd.uniform(0.0, 1.5 * min(durations)))
        finally:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            p.stdout.close()
            p.stderr.close()
        hits += bool(_hidden(tmp_path, target.name))  # the kill interrupted a save (its temporary is left)
        seen.add(CHECK[kind](target))  # whole: one version, complete
    assert seen <= {0, 1}
    assert hits >= TRIALS // 3, f"only {hits} of {TRIALS} kills hit a save in progress"
    # the next save removes what the killed ones left behind
    if kind == "file":
        from smartshapes.core.io import write_json_atomic

        write_json_atomic(target, {"version": 0, "data": [0] * 400_000})
    elif kind == "folder":
        from smartshapes.core.folders import atomic_folder

        with atomic_folder(target) as tmp:
            for k in range(150):
                (tmp / f"part_{k:03d}.txt").write_text("0\n")
    else:
        from smartshapes.core.sequence import save_sequence

        V = np.random.default_rng(0).normal(size=(4000, 3))
        save_sequence([(V, np.arange(3 * 2000).reshape(-1, 3) % 4000)] * 25, target, overwrite=True)
    assert _hidden(tmp_path, target.name) == []


def test_the_old_two_rename_fallback_is_repaired_by_the_next_save(tmp_path, monkeypatch):
    """Where no atomic exchange exists: a crash between the renames leaves OUT missing; the next save restores it."""
    from smartshapes.core import folders

    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    # what a process killed between the two renames leaves: OUT renamed aside, the new version in a .tmp
    dead = 999_999_999
    os.rename(out, tmp_path / f".out.{dead}.0123456789ab.old")
    (tmp_path / f".out.{dead}.ba9876543210.tmp").mkdir()
    assert folders.recover_folder(out) and (out / "a.txt").read_text() == "old"
    monkeypatch.setattr(folders, "_unsupported", True)  # force the fallback
    with folders.atomic_folder(out) as tmp:
        (tmp / "b.txt").write_text("new")
    assert sorted(os.listdir(out)) == ["b.txt"] and _hidden(tmp_path, "out") == []


def test_a_failing_save_leaves_the_folder_and_no_temporary(tmp_path):
    from smartshapes.core.folders import atomic_folder

    out = tmp_path / "out"
    with atomic_folder(out) as tmp:
        (tmp / "a.txt").write_text("v1")
    with pytest.raises(RuntimeError), atomic_folder(out) as tmp:
        (tmp / "a.txt").write_text("v2")
        raise RuntimeError("crash in the middle")
    assert (out / "a.txt").read_text() == "v1" and _hidden(tmp_path, "out") == []


def test_carried_files_cannot_change_the_old_version(tmp_path):
    from smartshapes.core.folders import atomic_folder

    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "frame_0000.npz").write_text("old frame")
    with atomic_folder(out, carry=lambda n: not n.startswith("frame_")) as tmp:
        with open(tmp / "notes.txt", "a") as f:  # an in-place write in the new version
            f.write(" + new")
        assert not (tmp / "frame_0000.npz").exists()
        raise_later = False
    assert (out / "notes.txt").read_text() == "mine + new" and not (out / "frame_0000.npz").exists() and not raise_later


# ------------------------------------------------------------------------------------------
# The real verbs
# ------------------------------------------------------------------------------------------


def _tree_hash(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "smartshapes", "-q", *map(str, args)]


def _kill_during(argv: list[str], delay: float) -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    try:
        p.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()


def _timed(argv: list[str]) -> float:
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    t0 = time.perf_counter()
    r = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return time.perf_counter() - t0


def test_fluids_paste_overwrite_killed_leaves_one_whole_sequence(samples, tmp_path):
    seq, stf = samples["bumps"], samples["stf"]
    out, ref = tmp_path / "OUT", tmp_path / "REF"
    base = ["fluids", "paste", seq, stf, "--frame", "0", "--no-refine"]
    _timed(_cli(*base, "--at", "0,0,0", "-o", out))
    old = _tree_hash(out)
    t_new = _timed(_cli(*base, "--at", "0.5,0.02,0.3", "-o", ref))
    new = _tree_hash(ref)
    assert old != new
    rnd = random.Random(5)
    for _ in range(2):
        _kill_during(_cli(*base, "--at", "0.5,0.02,0.3", "--overwrite", "-o", out), rnd.uniform(0.3, 1.0) * t_new)
        assert _tree_hash(out) in (old, new), "OUT_SEQ mixes two pastes"
    _timed(_cli(*base, "--at", "0.5,0.02,0.3", "--overwrite", "-o", out))
    assert _tree_hash(out) == new and _hidden(tmp_path, "OUT") == []


def test_waterfalls_build_killed_leaves_one_whole_folder(samples, tmp_path):
    out = tmp_path / "BUILD"
    args = ["waterfalls", "build", samples["scene"], "--terrain", samples["heightmap_asc"], "-o", out]
    t = _timed(_cli(*args))
    old = _tree_hash(out)
    for delay in (0.5 * t, 0.9 * t):
        _kill_during(_cli(*args, "--seed", "7"), delay)
        h = _tree_hash(out)
        assert set(h) == set(old), "files missing or extra: not a whole build"
    _timed(_cli(*args, "--seed", "7"))
    assert _hidden(tmp_path, "BUILD") == []
