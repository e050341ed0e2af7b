"""``smartshapes grammars new | deform | check | export | rules``."""

from __future__ import annotations

import json

import pytest

from smartshapes.cli import main


def run(capsys, *args):
    code = main(["grammars", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("kind,size", [("tree", 40), ("house", 2), ("forest", 80), ("houses", 6), ("flock", 40), ("scene", 120)])
def test_new_objects_are_coherent_and_deterministic(tmp_path, capsys, kind, size):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert run(capsys, "new", kind, "--size", str(size), "--seed", "3", "-o", str(a))[0] == 0
    assert run(capsys, "new", kind, "--size", str(size), "--seed", "3", "-o", str(b))[0] == 0
    assert a.read_bytes() == b.read_bytes()
    code, out, _ = run(capsys, "check", str(a))
    assert code == 0 and json.loads(out) == []


def test_deform_keeps_coherency_and_naive_breaks_it(tmp_path, capsys):
    obj, good, bad = tmp_path / "t.json", tmp_path / "good.json", tmp_path / "bad.json"
    run(capsys, "new", "tree", "--size", "40", "-o", str(obj))
    before = obj.read_bytes()
    code, out, _ = run(
        capsys, "deform", str(obj), "--grammar", "tree", "--tool", "sculpt", "--at", "0,0,4", "--by", "1.2,0,0", "--radius", "2", "-o", str(good)
    )
    summary = json.loads(out)
    assert code == 0 and summary["violations"] == 0 and summary["faithfulness"]["measured"] > 0
    assert run(capsys, "check", str(good), "--grammar", "tree")[0] == 0
    code, out, _ = run(
        capsys,
        "deform",
        str(obj),
        "--grammar",
        "tree",
        "--tool",
        "sculpt",
        "--at",
        "0,0,4",
        "--by",
        "1.2,0,0",
        "--radius",
        "2",
        "--naive",
        "-o",
        str(bad),
    )
    assert code == 0 and json.loads(out)["violations"] > 0
    code, out, err = run(capsys, "check", str(bad), "--grammar", "tree")
    assert code == 1 and json.loads(out) and "violation" in err
    assert obj.read_bytes() == before


def test_local_edit_with_persistence_and_rules_off(tmp_path, capsys):
    obj, out_p = tmp_path / "t.json", tmp_path / "o.json"
    run(capsys, "new", "tree", "--size", "13", "-o", str(obj))
    code, out, _ = run(
        capsys,
        "deform",
        str(obj),
        "--tool",
        "translate",
        "--element",
        "tree.b2",
        "--at",
        "9,9,9",
        "--by",
        "0,3,0",
        "--persistent",
        "--rules-off",
        "branch.split_elongated",
        "-o",
        str(out_p),
    )
    assert code == 0
    from smartshapes.grammars import load_object

    assert load_object(out_p).find("tree.b2").persistent


@pytest.mark.parametrize(
    "args,message",
    [
        (["--tool", "translate", "--element", "nope", "--by", "1,0,0"], "no element with id 'nope'"),
        (["--grammar", "house", "--tool", "translate", "--at", "0,0,0", "--by", "1,0,0"], "does not know the element type"),
        (["--tool", "sculpt", "--at", "0,0", "--by", "1,0,0"], "--at: expected three numbers"),
        (["--tool", "sculpt", "--at", "0,0,nan", "--by", "1,0,0"], "finite"),
        (["--tool", "scale", "--at", "0,0,0", "--by", "1e-9,1e-9,1e-9"], "zero-length branch"),
        (["--tool", "sculpt", "--by", "1,0,0"], "give --at"),
        (["--tool", "translate", "--at", "0,0,0", "--by", "1,0,0", "--rules-off", "tree.bogus"], "has no rule 'tree.bogus'"),
    ],
)
def test_bad_edits_give_one_clear_error_and_leave_the_file_untouched(tmp_path, capsys, args, message):
    obj, out_p = tmp_path / "t.json", tmp_path / "o.json"
    run(capsys, "new", "tree", "--size", "13", "-o", str(obj))
    before = obj.read_bytes()
    code, _, err = run(capsys, "deform", str(obj), *args, "-o", str(out_p))
    assert code == 2 and message in err and "Traceback" not in err
    assert obj.read_bytes() == before and not out_p.exists()


def test_deform_a_zero_length_branch_by_nan_file_is_a_bad_file(tmp_path, capsys):
    p = tmp_path / "broken.json"
    p.write_text('{"format": "smartshapes.element", "version": 1, "root": {"type": "tree", "params": {}, "children": [')
    code, _, err = run(capsys, "check", str(p))
    assert code == 2 and "broken.json" in err


def test_export_writes_glb_and_obj(tmp_path, capsys):
    import trimesh

    obj = tmp_path / "s.json"
    run(capsys, "new", "scene", "--size", "120", "-o", str(obj))
    for ext in ("glb", "obj"):
        out_p = tmp_path / f"s.{ext}"
        assert run(capsys, "export", str(obj), "-o", str(out_p))[0] == 0
        if ext == "glb":
            assert len(trimesh.load(out_p).geometry) == 6  # bark, foliage, walls, windows, roofs, birds
        else:
            assert sum(line.startswith("o ") for line in out_p.read_text().splitlines()) == 6
    code, _, err = run(capsys, "export", str(obj), "-o", str(tmp_path / "s.stl"))
    assert code == 2 and ".glb or .obj" in err


def test_rules_lists_each_rule_with_its_key(capsys):
    code, out, _ = run(capsys, "rules", "house")
    assert code == 0 and "house.scale_last_floor" in out and "(house, scale, self)" in out


@pytest.mark.parametrize("shape, corners", [("L", 6), ("T", 8), ("U", 8)])
def test_new_house_with_a_polygonal_footprint_and_a_wall_drag(tmp_path, capsys, shape, corners):
    from smartshapes.grammars import load_object

    obj, out = tmp_path / "h.json", tmp_path / "out.json"
    assert run(capsys, "new", "house", "--footprint", shape, "--seed", "1", "-o", str(obj))[0] == 0
    h = load_object(obj)
    f0 = next(c for c in h.children if c.type == "floor")
    assert len(f0.params["corners"]) == corners
    assert run(capsys, "check", str(obj))[1].strip() == "[]"
    wall = next(w for w in f0.children if w.id.endswith(".w2"))
    assert run(capsys, "deform", str(obj), "--tool", "translate", "--element", wall.id, "--by", "0.6,0.4,0", "-o", str(out))[0] == 0
    assert run(capsys, "check", str(out))[1].strip() == "[]"
    code, _, err = run(capsys, "new", "tree", "--footprint", "L", "-o", str(tmp_path / "t.json"))
    assert code == 2 and "--footprint is for houses" in err
