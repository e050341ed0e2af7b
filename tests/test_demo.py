"""``smartshapes demo``: sections, gallery, machine-readable summary and determinism."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest

from smartshapes import demo
from smartshapes.core.element import Element
from smartshapes.errors import BadInput, SmartShapesError
from smartshapes.objects.tree import TREE_CHECKS

pytestmark = pytest.mark.slow  # the whole demo, end to end


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    import resource

    out = tmp_path_factory.mktemp("demo") / "out"
    # CPU seconds (this process's threads and its finished children), not wall time: the shared
    # test machines run other jobs, and wall time there measures them, not the demo
    c0 = time.process_time() + resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    index = demo.run_demo(out, seed=7, progress=False)
    return out, index, time.process_time() + resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - c0


@pytest.fixture
def registry(monkeypatch):
    """A private copy of the section registry, restored after the test."""
    monkeypatch.setattr(demo, "_SECTIONS", dict(demo._SECTIONS))
    return demo._SECTIONS


def test_demo_is_fast(demo_run):
    # every tool runs in the demo; each section is budgeted ~15 s of CPU, the whole tour stays interactive-ish
    assert demo_run[2] < 90.0


def test_foundation_sections_are_registered_in_order():
    names = demo.available_sections()
    assert names[:2] == ["terrain", "tree"]


def test_index_html_references_only_files_that_exist(demo_run):
    out, index, _ = demo_run
    assert index == out / "index.html" and index.is_file()
    text = index.read_text(encoding="utf-8")
    refs = set(re.findall(r'(?:src|href)="([^"]+)"', text))
    assert refs, "the gallery links to nothing"
    for ref in refs:
        assert not re.match(r"^[a-z]+://", ref) and not ref.startswith("/"), f"{ref} is not a relative link"
        assert (out / ref).is_file(), f"index.html links to missing {ref}"
    for needed in [
        "terrain/terrain.png",
        "terrain/terrain.npy",
        "terrain/terrain.asc",
        "terrain/terrain.ply",
        "tree/tree.png",
        "tree/tree.json",
        "tree/tree.obj",
        "demo.json",
    ]:
        assert needed in refs
    assert re.search(r'<img src="terrain/terrain.png"', text) and re.search(r'<img src="tree/tree.png"', text)


def test_demo_json_lists_every_item_with_its_figures(demo_run):
    out, _, _ = demo_run
    summary = json.loads((out / "demo.json").read_text())
    assert summary["format"] == "smartshapes.demo" and summary["seed"] == 7
    by_name = {s["name"]: s for s in summary["sections"]}
    assert by_name["terrain"]["status"] == by_name["tree"]["status"] == "ok"
    for sec in summary["sections"]:
        for item in sec["items"]:
            assert (out / item["path"]).is_file() and item["caption"]
    tree_figs = by_name["tree"]["items"][0]["figures"]
    assert tree_figs["branches"] == 121 and tree_figs["violations"] == 0
    assert tree_figs["vertices"] == 121 * 22 and tree_figs["faces"] == 121 * 40
    report = by_name["tree"]["items"][-1]["figures"]
    assert report["naive_edit_detected_m"] == pytest.approx(report["naive_edit_displacement_m"])


def test_demo_outputs_match_what_they_describe(demo_run):
    out, _, _ = demo_run
    from smartshapes.core.io import load_heightmap, load_mesh

    z = np.load(out / "terrain" / "terrain.npy")
    assert z.shape == (129, 129) and np.isclose(z.max() - z.min(), 250.0, rtol=1e-6)
    asc = load_heightmap(out / "terrain" / "terrain.asc")
    assert np.allclose(asc.z, z) and asc.cell_size == (10.0, 10.0)
    tree = Element.from_json((out / "tree" / "tree.json").read_text(), where="tree.json")
    assert tree.type == "tree" and TREE_CHECKS.is_coherent(tree)
    mesh = load_mesh(out / "tree" / "tree.obj")
    assert len(mesh.vertices) == 121 * 22
    assert len(load_mesh(out / "terrain" / "terrain.ply").vertices) == 129 * 129
    report = json.loads((out / "tree" / "tree_coherency.json").read_text())
    assert report["violations"] == [] and report["naive_edit"]["violations"]


def test_same_seed_gives_byte_identical_json_and_npy(demo_run, tmp_path):
    out, _, _ = demo_run
    again = tmp_path / "again"
    demo.run_demo(again, seed=7, progress=False)
    for rel in ["demo.json", "tree/tree.json", "tree/tree_coherency.json", "terrain/terrain.npy", "terrain/terrain.asc"]:
        assert (out / rel).read_bytes() == (again / rel).read_bytes(), rel


def test_another_seed_gives_another_tree(demo_run, tmp_path):
    out, _, _ = demo_run
    other = tmp_path / "other"
    demo.run_demo(other, seed=8, progress=False, sections=["tree"])
    assert (other / "tree" / "tree.json").read_bytes() != (out / "tree" / "tree.json").read_bytes()
    summary = json.loads((other / "demo.json").read_text())
    assert [s["name"] for s in summary["sections"]] == ["tree"] and summary["seed"] == 8


def test_a_registered_section_appears_in_the_gallery(registry, tmp_path):
    def section(out_dir: Path, seed: int):
        p = out_dir / "numbers.json"
        p.write_text(json.dumps({"seed": seed}))
        return [demo.DemoItem("Numbers", p, "seeded numbers", {"n": np.int64(3), "xs": np.arange(2.0)})]

    demo.register_section("extra", "An extra tool", section)
    index = demo.run_demo(tmp_path / "d", seed=3, progress=False, sections=["extra"])
    assert (tmp_path / "d" / "extra" / "numbers.json").read_text() == '{"seed": 3}'
    assert 'href="extra/numbers.json"' in index.read_text() and "An extra tool" in index.read_text()
    item = json.loads((tmp_path / "d" / "demo.json").read_text())["sections"][0]["items"][0]
    assert item == {"title": "Numbers", "path": "extra/numbers.json", "caption": "seeded numbers", "figures": {"n": 3, "xs": [0.0, 1.0]}}


def test_a_failing_section_is_reported_without_losing_the_others(registry, tmp_path):
    def broken(out_dir: Path, seed: int):
        raise BadInput("the broken tool needs a file")

    def liar(out_dir: Path, seed: int):
        return [demo.DemoItem("Ghost", out_dir / "never-written.png", "")]

    demo.register_section("broken", "Broken tool", broken)
    demo.register_section("liar", "Lying tool", liar)
    out = tmp_path / "d"
    with pytest.raises(SmartShapesError, match=r"2 of 3 section\(s\) failed.*broken tool needs a file.*never-written.png"):
        demo.run_demo(out, progress=False, sections=["tree", "broken", "liar"])
    summary = json.loads((out / "demo.json").read_text())
    status = {s["name"]: s["status"] for s in summary["sections"]}
    assert status == {"tree": "ok", "broken": "failed", "liar": "failed"}
    html = (out / "index.html").read_text()
    assert "This section failed" in html and "the broken tool needs a file" in html
    assert (out / "tree" / "tree.json").is_file()


def test_registry_and_run_demo_reject_bad_arguments(registry, tmp_path):
    with pytest.raises(BadInput, match="must match"):
        demo.register_section("Has Space", "x", lambda out_dir, seed: [])
    with pytest.raises(BadInput, match="callable"):
        demo.register_section("ok", "x", "not a function")
    with pytest.raises(BadInput, match="unknown demo section"):
        demo.run_demo(tmp_path / "d", progress=False, sections=["nope"])
    with pytest.raises(BadInput, match="seed"):
        demo.run_demo(tmp_path / "d", seed=-1, progress=False)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(BadInput, match="folder"):
        demo.run_demo(f, progress=False)


def test_demo_into_a_relative_folder_works(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    index = demo.run_demo("rel-out", seed=1, progress=False, sections=["terrain", "tree"])
    assert index == (tmp_path / "rel-out" / "index.html") and index.is_file()
    for ref in __import__("re").findall(r'(?:src|href)="([^"#:]+)"', index.read_text()):
        assert (index.parent / ref).exists(), ref
