"""Helpers of the reliability suite (issue 17): one small valid file per format, every reader.

:func:`make_samples` (the ``samples`` fixture) writes, once per session, a valid file of every format smartshapes reads (worlds,
point CSVs, palettes, element objects, SCENE.json + terrain, FEATURES.json + its sequence, .stf,
parts graphs / rules / labels / cuts, meshes, heightmaps, sequences). ``READERS`` maps a reader
name to ``(sample key, function(path))``: the bad-input, bomb and fuzz tests run every one of
them on mutated copies of its sample.

A reader passes when it returns or raises a :class:`~smartshapes.errors.SmartShapesError` whose
message is one line and never repeats the file's contents (:func:`classify`).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
from smartshapes.errors import SmartShapesError

#: planted in mutated files: no error message may ever contain it
SECRET = "hunter2-SECRET"
REPO = Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------------------------------
# Sample files
# ------------------------------------------------------------------------------------------


def _tetra(k: float = 0.0):
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64) + k
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)
    return V, F


def _world(d: Path) -> dict[str, Path]:
    from smartshapes.worldbrush.io import save_palette, save_world
    from smartshapes.worldbrush.world import Graph, World
    from smartshapes.worldbrush.color import Palette, pipette
    from smartshapes.worldbrush.zones import parse_rect

    rng = np.random.default_rng(0)
    n = 120
    xy = rng.uniform(0, 40, (n, 2))
    kind = (np.arange(n) % 2).astype(np.int32)
    w = World((0, 40, 0, 40), ["house", "tree"], xy, kind, radius=rng.uniform(0.2, 1, n), graphs=[Graph("road", np.array([[0, 20.0], [40, 21.0]]))])
    out = {"world": save_world(w, d / "world.json")}
    color = pipette(w, parse_rect("0,0,40,40", "zone"), "village").calibrated(rng=np.random.default_rng(0), sweeps=5)
    out["palette"] = save_palette(Palette([color]), d / "palette.json")
    lines = ["# window: 0,40,0,40", "x,y,type,mark"] + [f"{x:.4f},{y:.4f},{'ab'[k]},{k + 1}" for (x, y), k in zip(xy[:30], kind[:30])]
    (d / "points.csv").write_text("\n".join(lines) + "\n")
    out["points_csv"] = d / "points.csv"
    (d / "segments.csv").write_text("x1,y1,x2,y2\n0,0,1,1\n2,2,3,5\n")
    out["segments_csv"] = d / "segments.csv"
    return out


def _object(d: Path) -> dict[str, Path]:
    from smartshapes.grammars import save_object
    from smartshapes.grammars.tools import new_object

    return {"object": save_object(new_object("house", seed=0, size=1), d / "house.json")}


def _terrain_and_scene(d: Path) -> dict[str, Path]:
    from smartshapes.core.heightmap import Heightmap
    from smartshapes.core.io import save_heightmap
    from smartshapes.waterfalls.controllers import Controller, ControllerNetwork, save_scene

    rows = cols = 48
    ys, xs = np.mgrid[0:rows, 0:cols]
    z = 200.0 - 2.0 * (rows - ys) * 0 + 1.5 * ys + 0.05 * (xs - cols / 2) ** 2
    hm = Heightmap(z.astype(np.float64), cell_size=(10.0, 10.0), origin=(1000.0, 2000.0), source="synthetic")
    out = {}
    for ext in ("npy", "png", "tif", "asc"):
        out[f"heightmap_{ext}"] = save_heightmap(hm, d / f"terrain.{ext}")
    net = ControllerNetwork()
    for pid, xy in {"a": (1240.0, 2400.0), "b": (1240.0, 2250.0), "c": (1240.0, 2080.0)}.items():
        net.add_point(pid, xy, offset=0.0)
    net.add_controller(Controller("river", "contact", ("a", "b", "c"), flow=2.0))
    out["scene"] = save_scene(net, d / "scene.json")
    return out


def _meshes(d: Path) -> dict[str, Path]:
    import trimesh

    from smartshapes.core.io import save_mesh, save_mesh_parts

    box = trimesh.creation.box()
    out = {f"mesh_{e}": save_mesh(box, d / f"box.{e}") for e in ("obj", "ply", "stl", "off", "glb")}
    out["mesh_parts"] = save_mesh_parts({"a": box, "b": trimesh.creation.box(bounds=[[1, 0, 0], [2, 1, 1]])}, d / "parts.obj")
    return out


def _sequences(d: Path) -> dict[str, Path]:
    from smartshapes.core.sequence import save_sequence

    save_sequence([_tetra(k) for k in range(4)], d / "seq")
    save_sequence([_tetra(k) for k in range(4)], d / "seq_obj", ext=".obj")
    save_sequence([_tetra(k) for k in range(4)], d / "seq.npz")
    return {"sequence_dir": d / "seq", "sequence_obj": d / "seq_obj", "sequence_npz": d / "seq.npz", "frame_npz": d / "seq" / "frame_0000.npz"}


def _fluids(d: Path) -> dict[str, Path]:
    from smartshapes.examples.liquid import bump_animation
    from smartshapes.fluids import extract_features
    from smartshapes.fluids.fileformat import save_feature
    from smartshapes.fluids.tools import copy_feature

    ex = bump_animation(frames=12)
    seq = ex.save(d / "bumps")
    fs = extract_features(seq, workers=1, show_progress=False)
    feats = fs.save(d / "features.json")
    from smartshapes.fluids.extraction import open_sequence

    rep = copy_feature(open_sequence(seq), fs, fs.features[0].id, margin=1, texture_size=8)
    stf = save_feature(rep, d / "feature.stf")
    return {"bumps": Path(seq), "features": Path(feats), "stf": Path(stf)}


def _parts(d: Path) -> dict[str, Path]:
    from smartshapes.core.io import write_json_atomic
    from smartshapes.examples.assemblies import generate
    from smartshapes.parts.assembly import save_assembly
    from smartshapes.parts.matching import matching_cuts
    from smartshapes.parts.shape_graph import learn_rules, save_graph, save_rules

    asm = generate("ball_track", 0, 3)
    glb, js = save_assembly(asm, d / "track")
    rules = save_rules(learn_rules([asm.graph]), d / "rules.json")
    s = matching_cuts(asm.graph, None, q=1, max_length=4)
    cuts = write_json_atomic(d / "cuts.json", s.to_dict(asm.graph, asm.graph), indent=1)
    graph_only = save_graph(asm.graph, d / "graph.json")
    names = list(asm.graph.ids)
    labels = write_json_atomic(d / "track.labels.json", {"labels": {n: t for n, t in zip(names, asm.graph.types)}, "rigid": [], "name": "track"})
    (d / "pairs.txt").write_text("track.glb track.glb\n")
    return {
        "parts_glb": glb,
        "parts_graph_json": js,
        "parts_graph": graph_only,
        "parts_rules": rules,
        "parts_cuts": cuts,
        "parts_labels": labels,
        "parts_pairs": d / "pairs.txt",
    }


def make_samples(d: Path) -> dict[str, Path]:
    """Key -> path of a valid small file (or folder) of every format smartshapes reads, written into ``d``."""
    out: dict[str, Path] = {}
    for make in (_world, _object, _terrain_and_scene, _meshes, _sequences, _fluids, _parts, _ldraw):
        out.update(make(d))
    return out


def _ldraw(d: Path) -> dict[str, Path]:
    mpd = textwrap.dedent(
        """\
        0 FILE main.ldr
        0 main
        1 4 0 0 0 1 0 0 0 1 0 0 0 1 brick.ldr
        1 1 0 -24 0 1 0 0 0 1 0 0 0 1 brick.ldr
        0 NOFILE
        0 FILE brick.ldr
        0 brick
        3 16 -20 0 -10 20 0 -10 20 0 10
        3 16 -20 0 -10 20 0 10 -20 0 10
        3 16 -20 -24 -10 20 -24 -10 20 -24 10
        3 16 -20 -24 -10 20 -24 10 -20 -24 10
        4 16 -20 0 -10 20 0 -10 20 -24 -10 -20 -24 -10
        4 16 -20 0 10 20 0 10 20 -24 10 -20 -24 10
        4 16 -20 0 -10 -20 0 10 -20 -24 10 -20 -24 -10
        4 16 20 0 -10 20 0 10 20 -24 10 20 -24 -10
        0 NOFILE
        """
    )
    (d / "model.mpd").write_text(mpd)
    return {"ldraw_mpd": d / "model.mpd"}


# ------------------------------------------------------------------------------------------
# Readers
# ------------------------------------------------------------------------------------------


def _features(path):
    from smartshapes.fluids.extraction import load_features

    return load_features(path, workers=1)


def _sequence_frames(path):
    from smartshapes.core.sequence import MeshSequence

    seq = MeshSequence(path)
    return [seq[i] for i in range(len(seq))]


def _cuts(path):
    """What ``parts swap --cuts`` does with a cuts file."""
    from smartshapes.core.io import load_json
    from smartshapes.parts.matching import MatchingCut
    from smartshapes.parts.shape_graph import load_graph

    d = load_json(path, format="smartshapes.parts.cuts")
    g = load_graph(Path(path).with_name("graph.json"))
    return [MatchingCut.from_dict(c, g, g, where=str(path)) for c in d["cuts"]]


def _ldraw_reader(path):
    from shared_data import require_shared

    from smartshapes.parts.assembly import load_assembly

    return load_assembly(path, library=require_shared("ldraw"))


def _labels(path):
    from smartshapes.parts.assembly import load_assembly

    return load_assembly(Path(path).with_name("track.glb"), labels=path)


def _reader_table():
    from smartshapes.core import io
    from smartshapes.parts.batch import read_pairs
    from smartshapes.fluids.fileformat import load_feature
    from smartshapes.grammars import load_object
    from smartshapes.parts.assembly import load_assembly
    from smartshapes.parts.shape_graph import load_graph, load_rules
    from smartshapes.waterfalls.controllers import load_scene
    from smartshapes.worldbrush.io import load_palette, load_segments_csv, load_world

    t = {
        "world": ("world", load_world),
        "world_csv": ("points_csv", load_world),
        "segments_csv": ("segments_csv", load_segments_csv),
        "palette": ("palette", load_palette),
        "object": ("object", load_object),
        "scene": ("scene", load_scene),
        "features": ("features", _features),
        "stf": ("stf", load_feature),
        "parts_graph": ("parts_graph", load_graph),
        "parts_rules": ("parts_rules", load_rules),
        "parts_cuts": ("parts_cuts", _cuts),
        "parts_labels": ("parts_labels", _labels),
        "parts_assembly_json": ("parts_graph_json", load_assembly),
        "parts_assembly_glb": ("parts_glb", load_assembly),
        "parts_pairs": ("parts_pairs", read_pairs),
        "ldraw": ("ldraw_mpd", _ldraw_reader),
        "frame_npz": ("frame_npz", io.load_npz),
        "sequence_npz": ("sequence_npz", _sequence_frames),
        "json_any": ("world", io.load_json),
    }
    for e in ("obj", "ply", "stl", "off", "glb"):
        t[f"mesh_{e}"] = (f"mesh_{e}", io.load_mesh)
    t["mesh_parts"] = ("mesh_parts", io.load_mesh_parts)
    for e in ("npy", "png", "tif", "asc"):
        t[f"heightmap_{e}"] = (f"heightmap_{e}", io.load_heightmap)
    return t


READERS = _reader_table()
#: readers of JSON documents (deep-nesting and JSON-structure fuzzing apply)
JSON_READERS = [
    "world",
    "palette",
    "object",
    "scene",
    "features",
    "parts_graph",
    "parts_rules",
    "parts_cuts",
    "parts_labels",
    "parts_assembly_json",
    "json_any",
]
#: readers whose code belongs to an engineer still rewriting it (xfail, not strict); none left
PENDING: dict[str, str] = {}


def classify(fn, path) -> tuple[str, str]:
    """``("ok", "")``, ``("error", message)`` for a SmartShapesError, ``("crash", repr)`` for anything else."""
    try:
        fn(path)
    except SmartShapesError as e:
        return "error", str(e)
    except Exception as e:  # noqa: BLE001 - the point of the suite
        import traceback

        return "crash", "".join(traceback.format_exception(type(e), e, e.__traceback__)[-6:])
    return "ok", ""


def assert_clean(result: tuple[str, str], *, secret: str | None = SECRET, what: str = "") -> None:
    """The reader returned, or raised a one-line SmartShapesError that does not repeat ``secret``."""
    kind, msg = result
    assert kind != "crash", f"{what}: not a SmartShapesError:\n{msg}"
    if kind == "error":
        assert "\n" not in msg, f"{what}: multi-line message {msg!r}"
        if secret:
            assert secret not in msg and secret.lower() not in msg.lower(), f"{what}: the message repeats file contents: {msg!r}"


# ------------------------------------------------------------------------------------------
# Subprocesses with resource limits
# ------------------------------------------------------------------------------------------

#: address-space bound of a bounded child (the issue's target is "no blow-up over 1 GB"; numba and
#: LLVM reserve a few hundred MB of address space before any data is read)
MEM_LIMIT = int(1.5 * 2**30)


def _limits(mem: int | None):
    def apply():
        if mem is not None:
            resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        os.setsid()

    return apply


def bounded_python(
    code: str, *, timeout: float = 120.0, mem: int | None = MEM_LIMIT, env: dict | None = None, cwd: str | None = None
) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter under RLIMIT_AS ``mem`` and ``timeout`` seconds (killed after)."""
    e = {**os.environ, "PYTHONPATH": str(REPO / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""), **(env or {})}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, preexec_fn=_limits(mem), env=e, cwd=cwd)


def bounded_cli(
    *args: str, timeout: float = 300.0, mem: int | None = MEM_LIMIT, env: dict | None = None, cwd: str | None = None, stdout=None
) -> subprocess.CompletedProcess:
    """``python -m smartshapes ARGS`` under the same bounds."""
    e = {**os.environ, "PYTHONPATH": str(REPO / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""), **(env or {})}
    kw = {"stdout": stdout, "stderr": subprocess.PIPE} if stdout is not None else {"capture_output": True}
    return subprocess.run(
        [sys.executable, "-m", "smartshapes", *map(str, args)], text=True, timeout=timeout, preexec_fn=_limits(mem), env=e, cwd=cwd, **kw
    )


def json_of(path: Path):
    return json.loads(Path(path).read_text())
