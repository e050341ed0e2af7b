"""``smartshapes worldbrush <verb>``: every verb end to end, errors with exit code 2, inputs untouched."""

from __future__ import annotations

import json
import shutil

import pytest

from smartshapes.cli import main
from smartshapes.worldbrush import World, load_palette, load_world, save_world
from shared_data import require_shared


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    d = tmp_path_factory.mktemp("wbcli")
    cells = d / "cells.csv"
    shutil.copy(require_shared("points", "cells.csv"), cells)  # a working copy, to check it is never modified
    red = require_shared("points", "redwood.csv")
    pal = d / "pal.json"
    assert main(["-q", "worldbrush", "pipette", str(cells), "--zone", "0,0,1,1", "--name", "cells", "--palette", str(pal)]) == 0
    assert main(["-q", "worldbrush", "pipette", str(red), "--zone", "0,-1,1,0", "--name", "redwood", "--palette", str(pal)]) == 0
    save_world(World((0, 3, 0, 2), ["point"]), d / "empty.json")
    return d, cells, pal


def run(args, capsys):
    code = main(["-q", "worldbrush", *map(str, args)])
    return code, capsys.readouterr()


def test_pipette_writes_calibrated_colors_to_the_palette(ws):
    d, cells, pal = ws
    p = load_palette(pal)
    assert p.names() == ["cells", "redwood"] and p.get("cells").model is not None
    assert p.get("cells").intensity == {"point": 42.0}


def test_paste_brush_gradient_stretch_move_and_render_end_to_end(ws, capsys):
    d, cells, pal = ws
    empty = d / "empty.json"
    code, out = run(
        ["paste", empty, "--palette", pal, "--color", "cells", "--rect", "0,0,1.5,2", "--influence", "0.1", "--seed", "3", "-o", d / "a.json"], capsys
    )
    assert code == 0 and "point 126" in out.out
    a = load_world(d / "a.json")
    assert len(a) == 126 and (a.xy[:, 0] < 1.5).all()
    code, _ = run(
        ["paste", empty, "--palette", pal, "--color", "cells", "--rect", "0,0,1.5,2", "--influence", "0.1", "--seed", "3", "-o", d / "a2.json"],
        capsys,
    )
    assert load_world(d / "a2.json").same_as(a)  # --seed makes it reproducible
    code, out = run(
        ["brush", d / "a.json", "--palette", pal, "--color", "redwood", "--stroke", "1.8,0.3 2.7,1.7", "--radius", "0.25", "-o", d / "b.json"], capsys
    )
    assert code == 0 and "dabs of radius 0.25" in out.out and len(load_world(d / "b.json")) > len(a)
    code, out = run(
        [
            "brush",
            d / "a.json",
            "--palette",
            pal,
            "--color",
            "redwood",
            "--stroke",
            "1.8,0.3 2.7,1.7",
            "--radius",
            "0.25",
            "--graph",
            "road",
            "-o",
            d / "b2.json",
        ],
        capsys,
    )
    assert code == 0 and "laid as a road" in out.out and load_world(d / "b2.json").graph_types() == ["road"]  # the stroke is a road now
    code, out = run(
        ["paste", empty, "--palette", pal, "--color", "cells", "--rect", "0,0,1.5,2", "--no-graphs", "--seed", "3", "-o", d / "a3.json"], capsys
    )
    assert code == 0 and load_world(d / "a3.json").same_as(a)  # a color without graphs: --no-graphs changes nothing
    code, _ = run(
        ["gradient", empty, "--palette", pal, "--from", "cells", "--to", "redwood", "--rect", "0,0,3,2", "--slices", "3", "-o", d / "c.json"], capsys
    )
    assert code == 0 and len(load_world(d / "c.json")) == pytest.approx(6 * 52, abs=3)
    code, out = run(["stretch", d / "a.json", "--rect", "0,0,1.5,2", "--axis", "x", "--amount", "0.4", "-o", d / "e.json"], capsys)
    assert code == 0 and load_world(d / "e.json").extent == (0, 3.4, 0, 2)
    code, out = run(["move", d / "a.json", "--rect", "0,0,0.7,0.7", "--by", "1.5,1.0", "-o", d / "f.json"], capsys)
    assert code == 0 and "kept their identity" in out.out
    code, _ = run(["render", d / "b.json", "--width", "300", "-o", d / "b.png"], capsys)
    from PIL import Image

    assert code == 0 and Image.open(d / "b.png").size == (300, 200)


def test_negative_coordinates_are_values_not_options(ws, capsys):
    d, cells, pal = ws
    save_world(World((-2, 2, -2, 2), ["point"]), d / "centred.json")
    code, _ = run(["paste", d / "centred.json", "--palette", pal, "--color", "cells", "--rect", "-1,-1,0,0", "-o", d / "g.json"], capsys)
    assert code == 0 and (load_world(d / "g.json").xy < 0).all()
    code, _ = run(["move", d / "g.json", "--rect", "-1,-1,0,0", "--by", "-0.5,1.5", "-o", d / "h.json"], capsys)
    assert code == 0


def test_interpolate_and_pcf_verbs(ws, capsys):
    d, cells, pal = ws
    code, out = run(["interpolate", "--palette", pal, "cells", "redwood", "--t", "0.25", "--name", "mostly-cells"], capsys)
    assert code == 0 and "paintable" in out.out
    c = load_palette(pal).get("mostly-cells")
    assert c.intensity["point"] == pytest.approx(47.0)
    code, _ = run(["pcf", cells, "--type", "point", "-o", d / "pcf.csv"], capsys)
    assert code == 0
    rows = [ln.split(",") for ln in (d / "pcf.csv").read_text().splitlines() if not ln.startswith("#")]
    assert rows[0] == ["r", "g_translate", "g_iso"] and len(rows) == 258
    ama = require_shared("points", "amacrine.csv")
    code, _ = run(["pcf", ama, "--type", "on", "--vs", "off", "--rmax", "0.25", "-o", d / "cross.csv"], capsys)
    assert code == 0


@pytest.mark.parametrize(
    "args,message",
    [
        (["paste", "{empty}", "--palette", "{pal}", "--color", "blue", "--rect", "0,0,1,1", "-o", "{d}/x.json"], "unknown color 'blue'"),
        (["paste", "{empty}", "--palette", "{pal}", "--color", "cells", "--rect", "5,5,6,6", "-o", "{d}/x.json"], "outside the world extent"),
        (["paste", "{empty}", "--palette", "{pal}", "--color", "cells", "--rect", "0,0,1", "-o", "{d}/x.json"], "--rect: expected four numbers"),
        (["paste", "{empty}", "--palette", "{pal}", "--color", "cells", "--rect", "0,0,1,1", "-o", "{empty}"], "is the input file"),
        (["pcf", "{cells}", "--type", "tree", "-o", "{d}/x.csv"], "unknown element type 'tree'"),
        (["pipette", "{cells}", "--zone", "2,2,3,3", "--name", "x", "--palette", "{d}/p2.json"], "not inside the world extent"),
        (["render", "{d}/bad.csv", "-o", "{d}/x.png"], "line 3"),
        (["move", "{empty}", "--rect", "0,0,1,1", "--by", "1,1", "-o", "{d}/x.json"], "holds no elements"),
    ],
)
def test_user_mistakes_give_one_error_line_and_exit_code_2_and_touch_no_input(ws, capsys, args, message):
    d, cells, pal = ws
    (d / "bad.csv").write_text("# window: 0,1,0,1\nx,y\n0.5,oops\n")
    before = {p: p.read_bytes() for p in (cells, pal, d / "empty.json")}
    args = [a.format(d=d, pal=pal, cells=cells, empty=d / "empty.json") for a in args]
    code, out = run(args, capsys)
    assert code == 2 and message in out.err and out.err.count("\n") == 1
    assert all(p.read_bytes() == b for p, b in before.items())
    assert not (d / "x.json").exists()


def test_info_describes_a_world_file(ws, capsys):
    d, cells, pal = ws
    assert main(["info", str(d / "empty.json"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["kind"] == "world" and info["extent"] == [0, 3, 0, 2]
