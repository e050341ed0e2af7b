"""The parts page: cuts highlighted, swap with frames, vary into a gallery, export; one browser round trip."""

from __future__ import annotations

import io
import json
import zipfile

import pytest

from smartshapes.errors import EditorError
from smartshapes.parts.shape_graph import check, learn_rules


@pytest.fixture
def parts(editor_app):
    page = editor_app.ui.call(lambda: editor_app.activate("parts"))
    return editor_app, page


def test_swap_results_pass_check_and_undo_restores_the_inputs(parts):
    app, page = parts
    st = page.document.state
    R = learn_rules([st.a.graph, st.b.graph])
    with pytest.raises(EditorError, match="choose a cut first"):
        app.ui.call(page.do_swap)
    assert len(page.search().cuts) > 0
    app.ui.call(page.select_cut, 0)
    app.ui.call(page.do_swap)
    res = page.document.state.results
    assert len(res) == 2 and all(check(r.assembly.graph, R) == [] for r in res)
    assert all(r.frames_host.shape[1:] == (4, 4) for r in res)
    app.ui.call(app.undo)
    assert page.document.state.results == () and page.document.state.a is st.a


def test_vary_fills_the_gallery_and_export_zips_glb_and_graph_pairs(parts):
    app, page = parts
    app.ui.call(page.do_vary, "structural", 4)
    st = page.document.state
    assert st.gallery and st.gallery_mode == "structural"
    R = learn_rules([st.a.graph, st.b.graph])
    assert all(check(v.assembly.graph, R) == [] for v in st.gallery)
    z = zipfile.ZipFile(io.BytesIO(app.ui.call(page.export_bytes)))
    names = z.namelist()
    assert len(names) == 2 * len(st.gallery)
    g = json.loads(z.read(next(n for n in names if n.endswith(".graph.json"))))
    assert g["format"] == "smartshapes.parts.graph" and g["mesh"].endswith(".glb")


@pytest.mark.browser
def test_choosing_the_first_cut_and_swapping_shows_a_result_that_passes_check(editor_page):
    app = editor_page.app
    home = editor_page.frame()
    editor_page.choose("Tool", "Parts (replaceable substructures)")
    editor_page.wait_for(lambda: app.active is not None and app.active.name == "parts", 30, what="the parts page")
    page = app.pages["parts"]
    editor_page.wait_page_camera()
    inputs = editor_page.wait_for_picture(different_from=home, min_difference=3.0)
    first = page._cut_label(0, page.search().cuts[0])
    editor_page.choose("Cut", first)
    editor_page.wait_for(lambda: page.selected == 0, 30, what="cut 0 to be selected")
    highlighted = editor_page.wait_for_picture(different_from=inputs, min_difference=0.3)
    editor_page.screenshot("cut-selected")
    editor_page.click_text("Swap")
    editor_page.wait_for(lambda: len(page.document.state.results) == 2, 60, what="the swap results")
    st = page.document.state
    R = learn_rules([st.a.graph, st.b.graph])
    for r in st.results:
        assert check(r.assembly.graph, R) == []
    swapped = editor_page.wait_for_picture(different_from=highlighted, min_difference=1.0)
    path = editor_page.screenshot("swapped")
    assert editor_page.is_not_blank(path.read_bytes()) and editor_page.image_difference(swapped, inputs) > 1.0
    editor_page.wait_for(lambda: "swapped along cut 0" in editor_page.status_text(), 30, what="the swap message")
