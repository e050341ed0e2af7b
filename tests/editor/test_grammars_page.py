"""The Deformation grammars editor page: edits through the page API, drags, rules, undo/redo; one browser drag."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.editor.adapter import ClickEvent, DragEvent, ValueEvent
from smartshapes.errors import BadInput


@pytest.fixture
def gp(editor_app):
    page = editor_app.ui.call(editor_app.activate, "grammars", timeout=180)
    return editor_app, page


def drag(app, page, points, node="/grammars/object/bark"):
    """Feed a drag through the page's handler, as viser would (start, updates, end)."""
    P = [np.asarray(p, dtype=np.float64) for p in points]
    phases = ["start"] + ["update"] * (len(P) - 2) + ["end"]
    for ph, p in zip(phases, P):
        app.ui.call(page._on_drag, DragEvent(1, ph, node, P[0], p, (0.5, 0.5), (0.5, 0.5)))
    app.ui.wait_idle()  # the coherency checks run as their own job after the drag


def test_a_drag_is_one_coherent_undoable_edit_and_naive_breaks_the_tree(gp):
    app, page = gp
    doc = page.document
    before = doc.copy_state()
    trunk = before.children[0]
    top = np.asarray(trunk.params["end"])
    drag(app, page, [top, top + [0.3, 0, 0], top + [0.8, 0, 0.1], top + [1.2, 0.1, 0.1]])
    assert not doc.state.same_as(before)
    assert page.grammar.checks.violations(doc.state) == [] and page.last_violations == []
    assert page.last_faithfulness is not None
    assert app.ui.call(app.undo) and doc.state.same_as(before)
    assert app.ui.call(app.redo) and not doc.state.same_as(before)
    app.ui.call(app.undo)
    page.naive.value = True
    drag(app, page, [top, top + [0.6, 0, 0], top + [1.2, 0.1, 0.1]])
    assert page.last_violations, "the naive drag must break the tree"
    page.naive.value = False


def test_local_edit_grabs_the_branch_and_persistent_tags_it(gp):
    app, page = gp
    doc = page.document
    b = doc.state.children[0].children[1]
    mid = 0.5 * (np.asarray(b.params["start"]) + np.asarray(b.params["end"]))
    page.local.value = True
    page.persistent.value = True
    drag(app, page, [mid, mid + [0.2, 0.3, 0.0], mid + [0.4, 0.5, 0.2]])
    page.local.value = page.persistent.value = False
    assert page.selected is not None
    e = doc.state.find(page.selected)
    assert e.persistent and page.grammar.checks.violations(doc.state) == []
    assert app.ui.call(page.toggle_persistent, e.id) is False


def test_rules_switch_at_run_time_and_every_object_kind_opens(gp):
    app, page = gp
    call = app.ui.call
    call(page.set_rule, "tree.sculpt_as_radius", True)
    r0 = page.document.state.children[0].params["radius"]
    trunk_end = np.asarray(page.document.state.children[0].params["end"])
    page.radius.value = 3.0
    call(page.edit, "sculpt", trunk_end, [0.0, 0.0, 0.8])
    assert page.document.state.children[0].params["radius"] > r0  # read as a radius change (Fig. 3.35c)
    call(page.set_rule, "tree.sculpt_as_radius", False)
    for kind in ("house", "forest", "houses", "flock", "scene"):
        call(page.new_object, kind, 1)
        assert page.grammar_name == {"houses": "houses"}.get(kind, kind)
        assert page.last_violations == []
        root = page.document.state
        at = page.grammar.anchor(root)
        call(page.edit, "sculpt", at, [1.0, 0.5, 0.0])
        assert page.last_violations == [], kind
    assert len([w for w in page._rule_widgets]) == len(page.grammar.rule_names())
    with pytest.raises(BadInput):
        call(page.new_object, "castle", 0)
    with pytest.raises(BadInput):
        call(page.new_object, "tree", -1)


def test_click_selects_and_export_sends_a_glb(gp):
    app, page = gp
    trunk = page.document.state.children[0]
    mid = 0.5 * (np.asarray(trunk.params["start"]) + np.asarray(trunk.params["end"]))
    app.ui.call(page._on_click, ClickEvent(1, mid + [5.0, 0, 0], np.array([-1.0, 0, 0]), (0.5, 0.5)))
    assert page.selected == trunk.id and trunk.id in page.selection_info.content
    sent = []
    app.ui.send_download = lambda name, data, client_id=None: sent.append((name, data))
    app.ui.call(page._on_export, ValueEvent(1, None))
    assert sent and sent[0][0] == "object.glb" and sent[0][1][:4] == b"glTF"


@pytest.mark.browser
def test_dragging_a_branch_in_the_browser_sculpts_the_tree_coherently(editor_page):
    app = editor_page.app
    page = app.ui.call(app.activate, "grammars", timeout=180)
    editor_page.wait_page_camera()
    before_png = editor_page.wait_for_picture()
    doc = page.document
    before = doc.copy_state()
    page.radius.value = 3.0
    # grab a branch in front (first hit along the view ray through its middle) and drag it across the view
    cam = app.ui.client_camera()
    branches = before.of_type("branch")[1:]
    mids = np.array([0.5 * (np.asarray(b.params["start"]) + np.asarray(b.params["end"])) for b in branches])
    grab = mids[int(np.argmin(np.linalg.norm(mids - cam.position, axis=1)))]
    view = grab - cam.position
    across = np.cross(view, [0.0, 0.0, 1.0])
    across = 1.6 * across / np.linalg.norm(across) + np.array([0.0, 0.0, 0.6])
    editor_page.drag_world(grab, grab + across, steps=10)
    editor_page.wait_for(lambda: doc.can_undo, 60, what="the drag to become an edit")
    editor_page.idle()
    assert not doc.state.same_as(before)
    assert page.grammar.checks.violations(doc.state) == []
    moved = max(
        float(np.linalg.norm(np.asarray(a.params["end"]) - np.asarray(b.params["end"])))
        for a, b in zip(before.of_type("branch"), doc.state.of_type("branch"))
    )
    assert moved > 0.3, f"the drag moved branch ends by only {moved:.3f} m"
    x, y, w, h = editor_page.canvas_box()
    editor_page.page.mouse.move(x + 0.4 * w, y + 0.93 * h)  # away from the object: no hover highlight
    after_png = editor_page.wait_for_picture(different_from=before_png, min_difference=0.5)
    path = editor_page.screenshot("sculpted")
    assert editor_page.image_difference(before_png, after_png) > 0.5 and path.stat().st_size > 0
