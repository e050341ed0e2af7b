"""``smartshapes waterfalls build / check / example`` and the output folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from waterfalls.waterfall_scenes import hugo_network, valley_scene
from shared_data import require_shared
from smartshapes.cli import main
from smartshapes.core.io import load_heightmap, save_heightmap
from smartshapes.waterfalls.controllers import save_scene


@pytest.fixture()
def valley_files(tmp_path):
    T, net = valley_scene(shape=(97, 97))
    terrain = save_heightmap(T.hm, tmp_path / "valley.asc")
    scene = save_scene(net, tmp_path / "scene.json")
    return terrain, scene


def test_build_writes_every_output_on_the_input_grid(valley_files, tmp_path, capsys):
    terrain, scene = valley_files
    out = tmp_path / "out"
    assert main(["-q", "waterfalls", "build", str(scene), "--terrain", str(terrain), "-o", str(out)]) == 0
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert {"network.json", "water.glb", "terrain.npy", "terrain.png", "terrain.asc", "report.json"} <= names
    assert {"maps/water.png", "maps/foam.png", "maps/rocks.png", "maps/waves.png", "maps/speed.png", "maps/types.png", "maps/maps.npz"} <= names
    net = json.loads((out / "network.json").read_text())
    assert {n["type"] for n in net["nodes"]} <= {"source", "well", "branch", "pool"}
    assert set(net["arcs"][0]) >= {"origin", "end", "flow"}
    assert set(net["segments"][0]) >= {"type", "slope", "flow", "speed", "width", "depth", "implausible"}
    rep = json.loads((out / "report.json").read_text())
    assert {"G", "W", "M", "terrain", "speed", "maps"} <= set(rep["timings"])
    src = load_heightmap(terrain)
    for ext in ("asc", "png", "npy"):
        carved = load_heightmap(out / f"terrain.{ext}", cell_size=None if ext != "npy" else src.cell_size)
        assert carved.shape == src.shape and carved.cell_size == src.cell_size
    a = load_heightmap(out / "terrain.asc")
    assert a.origin == src.origin
    assert "timings (ms)" in capsys.readouterr().out


def test_geographic_terrain_outputs_keep_degrees(tmp_path):
    dem = require_shared("terrain", "SRTMGL3_40.09_-105.56_40.209999999999994_-105.44.asc")
    scene = tmp_path / "s.json"
    assert main(["-q", "waterfalls", "example", "--terrain", str(dem), "-o", str(scene), "--controllers", "4"]) == 0
    out = tmp_path / "o"
    assert main(["-q", "waterfalls", "build", str(scene), "--terrain", str(dem), "-o", str(out)]) == 0
    src, carved = load_heightmap(dem), load_heightmap(out / "terrain.asc")
    assert carved.cell_size == pytest.approx(src.cell_size) and carved.origin == pytest.approx(src.origin)
    assert main(["waterfalls", "check", str(scene), "--terrain", str(dem)]) == 0


def test_check_reports_and_exits_1_when_the_scene_needs_correction(dem, tmp_path, capsys):
    terrain = require_shared("terrain", "hugo_site.asc")
    net = hugo_network()
    net.points["n1"].offset = 40.0  # a bump the water cannot climb
    scene = save_scene(net, tmp_path / "h.json")
    assert main(["waterfalls", "check", str(scene), "--terrain", str(terrain)]) == 1
    text = capsys.readouterr().out
    assert "n1" in text and "off the minimum slope" in text
    assert main(["waterfalls", "check", str(scene), "--terrain", str(terrain), "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert "n1" in [x["point"] for x in rep["downhill"]["lowered_points"]]
    assert rep["conservation"]["worst_m3s"] <= 1e-9


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d["controllers"][0]["points"].append("nowhere"), "unknown point 'nowhere'"),
        (lambda d: d["points"]["n0"].update(xy=[-500.0, 10.0]), "off the terrain"),
        (lambda d: d["points"]["n0"].update(xy=[20.0, 20.0]), "nodata"),
        (lambda d: d["controllers"].append({"id": "lake", "type": "pool", "points": []}), "at least 3"),
    ],
)
def test_bad_scenes_fail_clearly_and_leave_no_output(tmp_path, capsys, mutate, match):
    terrain = require_shared("terrain", "hugo_site.asc")
    d = hugo_network().to_dict()
    mutate(d)
    scene = tmp_path / "bad.json"
    scene.write_text(json.dumps(d))
    out = tmp_path / "out"
    assert main(["-q", "waterfalls", "build", str(scene), "--terrain", str(terrain), "-o", str(out)]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


def test_a_failed_rebuild_keeps_the_previous_output(valley_files, tmp_path, monkeypatch):
    terrain, scene = valley_files
    out = tmp_path / "out"
    assert main(["-q", "waterfalls", "build", str(scene), "--terrain", str(terrain), "-o", str(out)]) == 0
    before = (out / "network.json").read_bytes()
    import smartshapes.waterfalls.export as ex

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(ex, "type_image", boom)
    with pytest.raises(OSError):
        main(["-q", "waterfalls", "build", str(scene), "--terrain", str(terrain), "-o", str(out)])
    assert (out / "network.json").read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


def test_example_writes_a_scene_the_build_accepts(tmp_path):
    dem = require_shared("terrain", "AST_L1A_00303182012144228_Z.tif")
    scene = tmp_path / "ex.json"
    assert main(["-q", "waterfalls", "example", "--terrain", str(dem), "-o", str(scene), "--seed", "4", "--falls", "2"]) == 0
    d = json.loads(scene.read_text())
    assert d["format"] == "smartshapes.waterfalls.scene" and d["controllers"]
    assert main(["-q", "waterfalls", "build", str(scene), "--terrain", str(dem), "-o", str(tmp_path / "o")]) == 0


def test_npy_terrain_needs_its_cell_size_from_the_command_line(tmp_path):
    T, net = valley_scene(shape=(65, 65))
    npy = tmp_path / "t.npy"
    np.save(npy, T.z.astype(np.float32))
    scene = save_scene(net, tmp_path / "s.json")
    assert main(["-q", "waterfalls", "build", str(scene), "--terrain", str(npy), "--cell-size", "20", "-o", str(tmp_path / "o")]) == 0
    assert main(["waterfalls", "build", str(scene)]) == 2  # --terrain is required (an argparse error)


def test_output_equal_to_an_input_is_refused(valley_files, capsys):
    terrain, scene = valley_files
    assert main(["waterfalls", "build", str(scene), "--terrain", str(terrain), "-o", str(scene)]) == 2
    assert "never modified" in capsys.readouterr().err


def test_info_describes_a_scene_file(valley_files, capsys):
    _, scene = valley_files
    assert main(["info", str(scene), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["kind"] == "waterfall scene" and d["controllers"] == {"contact": 4, "free_fall": 1, "pool": 1}
