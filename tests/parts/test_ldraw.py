"""The LDraw reader: counts against the bundle's README, type naming, library search, clear errors."""

from __future__ import annotations

import hashlib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from parts.helpers import MODELS, model_path
from shared_data import require_shared

from smartshapes.errors import BadFile, MissingFile
from smartshapes.parts.ldraw import LDRAW_TO_WORLD, find_library, read_ldraw

# (part instances, triangles, quads, distinct types, minifig instances) from shared/data/ldraw/README.md
README = {
    "tractor": (20, 1056, 5296, 5, 0),
    "eb": (57, 4080, 13849, 8, 0),
    "truck": (111, 8263, 25963, 17, 10),
    "crossing": (240, 38158, 77323, 18, 64),
}


@pytest.mark.parametrize("key", list(MODELS))
def test_part_counts_triangles_and_types_match_the_bundle_readme(key):
    m = read_ldraw(model_path(key))
    parts, tris, quads, ntypes, minifigs = README[key]
    assert len(m.parts) == parts
    assert (m.triangles, m.quads) == (tris, quads)
    # the README counts types by the first word of the description; our type is the LDraw
    # category, which a "0 !CATEGORY" line may refine (Minifig -> Minifig Headwear)
    first = [p.description.split()[0].lstrip("~_=|") for p in m.parts]
    words = Counter(first)
    assert len(words) == ntypes
    assert words.get("Minifig", 0) == minifigs
    assert all(p.type == w or p.type.startswith("Minifig ") for p, w in zip(m.parts, first))  # the bundle's category lines are minifig ones
    # every part's mesh holds its triangles and quads (quads split in two)
    assert all(len(p.faces) > 0 and np.all(np.isfinite(p.vertices)) for p in m.parts)


def test_the_type_is_the_first_word_of_the_part_description_or_its_category_line():
    m = read_ldraw(model_path("tractor"))
    by_file = {p.file.lower(): p for p in m.parts}
    assert by_file["3001.dat"].type == "Brick" and by_file["3001.dat"].description.startswith("Brick  2 x  4")
    assert by_file["3022.dat"].type == "Plate"
    assert by_file["87697.dat"].type == "Tyre"
    crossing = {p.file.lower(): p for p in read_ldraw(model_path("crossing")).parts}
    assert crossing["4506.dat"].description.startswith("Minifig") and crossing["4506.dat"].type == "Minifig Headwear"
    assert crossing["3626bp01.dat"].type == "Minifig"  # no category line: the first word


def test_world_frame_is_z_up_and_a_proper_rotation():
    assert np.allclose(LDRAW_TO_WORLD @ LDRAW_TO_WORLD.T, np.eye(3)) and np.isclose(np.linalg.det(LDRAW_TO_WORLD), 1.0)
    m = read_ldraw(model_path("tractor"))
    tyres = [p for p in m.parts if p.type == "Tyre"]
    bricks = [p for p in m.parts if p.type == "Brick"]
    # the bricks of the cab sit above the tyres' lowest point: z is up
    assert min(b.vertices[:, 2].min() for b in bricks) > min(t.vertices[:, 2].min() for t in tyres)


def test_library_is_found_above_the_model_by_ldrawdir_and_by_the_option(monkeypatch, tmp_path):
    root = require_shared("ldraw")
    monkeypatch.delenv("LDRAWDIR", raising=False)
    assert find_library(model_path("tractor")).root.resolve() == root.resolve()
    lonely = tmp_path / "m.ldr"
    lonely.write_text("1 16 0 0 0 1 0 0 0 1 0 0 0 1 3001.dat\n")
    with pytest.raises(MissingFile, match="LDRAWDIR"):
        read_ldraw(lonely)
    monkeypatch.setenv("LDRAWDIR", str(root))
    assert len(read_ldraw(lonely).parts) == 1
    monkeypatch.setenv("LDRAWDIR", str(tmp_path / "nowhere"))
    assert len(read_ldraw(lonely, library=root).parts) == 1  # the explicit option wins


def _mini_library(tmp_path: Path) -> Path:
    lib = tmp_path / "lib"
    (lib / "parts").mkdir(parents=True)
    (lib / "p").mkdir()
    (lib / "parts" / "box.dat").write_text("0 Brick  Test Box\n0 !LDRAW_ORG Part\n3 16 0 0 0 10 0 0 0 10 0\n4 16 0 0 0 10 0 0 10 10 0 0 10 0\n")
    (lib / "parts" / "empty.dat").write_text("0 Plate  Nothing Here\n0 !LDRAW_ORG Part\n2 24 0 0 0 1 1 1\n")
    (lib / "models").mkdir()
    return lib


def test_a_missing_part_names_the_model_the_submodel_and_the_part(tmp_path):
    lib = _mini_library(tmp_path)
    model = lib / "models" / "car.mpd"
    model.write_text(
        "0 FILE main.ldr\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 wheel.ldr\n0 NOFILE\n0 FILE wheel.ldr\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 9999.dat\n0 NOFILE\n"
    )
    before = hashlib.sha256(model.read_bytes()).hexdigest()
    with pytest.raises(BadFile) as exc:
        read_ldraw(model)
    msg = str(exc.value)
    assert str(model) in msg and "'9999.dat'" in msg and "in 'wheel.ldr'" in msg and "line 5" in msg
    assert hashlib.sha256(model.read_bytes()).hexdigest() == before  # the input is never modified


def test_malformed_lines_and_parts_without_geometry_are_clear_errors(tmp_path):
    lib = _mini_library(tmp_path)
    bad = lib / "models" / "bad.ldr"
    bad.write_text("0 test\n1 16 0 0 0 1 0 0 box.dat\n")
    with pytest.raises(BadFile, match=r"line 2: a type-1 .* needs 15 fields"):
        read_ldraw(bad)
    bad.write_text("0 test\n3 16 0 0 zero 1 0 0 0 1 0\n")
    with pytest.raises(BadFile, match="line 2: .*non-numeric"):
        read_ldraw(bad)
    bad.write_text("1 16 0 0 0 1 0 0 0 1 0 0 0 1 box.dat\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 empty.dat\n")
    with pytest.raises(BadFile, match=r"'empty.dat' \(Plate  Nothing Here\) has no geometry"):
        read_ldraw(bad)


def test_mpd_sub_files_are_found_whatever_the_case_and_expanded_per_use(tmp_path):
    lib = _mini_library(tmp_path)
    model = lib / "models" / "two.mpd"
    model.write_text(
        "0 FILE Main.ldr\n1 16 0 0 0 1 0 0 0 1 0 0 0 1 SUB.LDR\n1 16 100 0 0 1 0 0 0 1 0 0 0 1 sub.ldr\n0 NOFILE\n"
        "0 FILE sub.ldr\n1 4 0 0 0 1 0 0 0 1 0 0 0 1 BOX.DAT\n1 2 0 -24 0 1 0 0 0 1 0 0 0 1 box.dat\n0 NOFILE\n"
    )
    m = read_ldraw(model)
    assert len(m.parts) == 4 and {p.type for p in m.parts} == {"Brick"}
    xs = sorted(round(float(p.vertices[:, 0].min())) for p in m.parts)
    assert xs == [0, 0, 100, 100]
    assert sorted(round(float(p.vertices[:, 2].max())) for p in m.parts) == [0, 0, 24, 24]  # -y (LDraw) is +z
