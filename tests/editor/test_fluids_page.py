"""The fluid sculpting page: detection widgets, selection, copy / cut / paste, paint, trajectory, files.

Most tests drive the page through its methods on a running editor without a browser; one browser
test clicks on the drop splash's crown and pastes it.
"""

from __future__ import annotations

import numpy as np
import pytest

from shared_data import require_shared
from smartshapes.editor.adapter import ClickEvent
from smartshapes.editor.pages.fluids import FluidsPage, from_view, to_view
from smartshapes.errors import BadInput, EditorError


@pytest.fixture
def app():
    from smartshapes.editor.app import EditorApp

    a = EditorApp(host="127.0.0.1", port=0, root="/")  # the tests open shared data and tmp files
    a.start()
    try:
        yield a
    finally:
        a.stop()


@pytest.fixture
def page(app) -> FluidsPage:
    return app.ui.call(app.activate, "fluids")


def _click_from_above(page, app, p):
    o, d = to_view(np.asarray(p) + [0.0, 1.0, 0.0]), to_view(np.array([0.0, -1.0, 0.0]))
    app.ui.call(page._on_click, ClickEvent(1, o, d, (0.5, 0.5)))


def test_view_transform_is_a_rotation_taking_y_up_to_z_up():
    p = np.array([[0.1, 0.2, 0.3]])
    assert np.allclose(to_view([0, 1, 0]), [0, 0, 1]) and np.allclose(from_view(to_view(p)), p)


def test_select_copy_paste_trajectory_and_undo_on_the_example(app, page):
    ui = app.ui
    fs = ui.call(page.compute_features)
    assert len(fs.features) == 3 and page.state.features_current
    ui.call(page.show_frame, 10)
    V = page.state.store[10].vertices
    crest = V[fs.frame_features[10][0].vertex_ids[0]]
    _click_from_above(page, app, crest)  # a click on a bump selects its whole space-time feature
    fid = page.state.selected
    assert fid == fs.feature_of(10, 0) and len(fs.feature(fid)) == 30
    rep = ui.call(page.copy_selected)
    assert page.state.clipboard is rep and rep.kinds == "t" * 30
    page.mode = "Place paste"
    _click_from_above(page, app, [0.3, 0.0, -0.3])
    assert np.allclose(page.paste_position[[0, 2]], [0.3, -0.3], atol=0.02)
    page.start_field.value, page.tscale_field.value, page.fin_field.value = 2, 1.5, 3
    touched = ui.call(page.paste)
    assert touched[0] == 2 and len(touched) == 44 - 6  # 30 frames x 1.5, cut at the last frame (39)
    from smartshapes.examples.liquid import bump_animation

    flat = bump_animation(frames=40, resolution=128).frames[20][0]
    V20 = page.state.store[20].vertices[: len(flat)]  # the refinement appends its vertices after the target's
    diff = np.linalg.norm(V20 - flat, axis=1)
    moved = V20[diff > 1e-3]
    # target frame 20 shows source frame (20 - 2) / 1.5 = 12 of the bump, which has moved 12 x 3 cm along x
    assert diff.max() > 0.03 and np.allclose(np.median(moved[:, [0, 2]], axis=0), [0.3 + 0.36, -0.3], atol=0.03)
    before = page.document.history.undo_labels[-1]
    assert before.startswith("paste into")
    ui.call(page.move_feature_frame, 0, (0.0, 0.0, 0.05))
    assert page.state.clipboard.offsets[0, 2] == 0.05 and rep.offsets[0, 2] == 0.0  # the copy in history is untouched
    assert ui.call(app.undo) and ui.call(app.undo)
    assert page.state.store.edited == [] and page.state.clipboard is rep


def test_detection_widgets_paint_and_morphology_change_the_region(app, page):
    ui = app.ui
    R0 = ui.call(page.region, 0)
    ui.call(lambda: page.set_params(gamma=15.0))
    R1 = ui.call(page.region, 0)
    assert R1.sum() < R0.sum()
    ui.call(page.add_morphology, "dilate", 2)
    assert page.state.params.morphology[-1] == ("dilate", 2) and ui.call(page.region, 0).sum() > R1.sum()
    page.brush_field.value = 0.05
    n = ui.call(lambda: page.paint_at(np.array([0.5, 0.0, 0.5]), add=True))
    assert n > 3 and ui.call(page.region, 0).sum() > R1.sum() + n - 1
    assert not page.state.features_current
    with pytest.raises(EditorError, match="Compute features"):
        ui.call(page.select_at, np.zeros(3))
    ui.call(app.undo)
    assert 0 not in page.state.paint


def test_bad_actions_are_reported_and_change_nothing(app, page):
    ui = app.ui
    state = page.state
    assert ui.run(page.open_sequence, "/nonexistent/seq").result(timeout=30) is None
    assert ui.status.level == "error" and "does not exist" in ui.status.text
    assert ui.run(page.paste).result(timeout=30) is None and "no current feature" in ui.status.text
    assert ui.run(page.copy_selected).result(timeout=30) is None and "select a space-time feature" in ui.status.text
    with pytest.raises(BadInput, match="frame must be"):
        ui.call(page.show_frame, 1000)
    assert page.state is state


def test_export_and_upload_of_a_feature_file(app, page, tmp_path):
    ui = app.ui
    fs = ui.call(page.compute_features)
    ui.call(page.select_at, page.state.store[5].vertices[fs.frame_features[5][0].vertex_ids[0]], 5)
    rep = ui.call(page.copy_selected)
    data = page.document.to_bytes()  # the shell's Download
    ui.call(page.open_bytes, "bump.stf", data)
    assert page.state.clipboard is not rep and len(page.state.clipboard) == len(rep)
    with pytest.raises(Exception, match="magic"):
        ui.call(page.open_bytes, "junk.stf", b"garbage")
    ui.call(app.save_path, str(tmp_path / "saved.stf"))
    assert (tmp_path / "saved.stf").read_bytes() == data


@pytest.mark.browser
def test_clicking_the_crown_selects_it_over_frames_then_a_paste_changes_the_target(editor_page, editor_app):
    from smartshapes.core.sequence import MeshSequence
    from smartshapes.editor.pages import ray_triangle_hit

    splash = require_shared("fluids", "drop_splash")
    app, ui, ep = editor_app, editor_app.ui, editor_page
    page = ui.call(app.activate, "fluids")
    ep.fill_text("Sequence", str(splash))
    ep.fill_text("Frames", "10:22")
    ep.click_text("Open sequence")
    ep.wait_for(lambda: len(page.state.store) == 12, 60, what="the splash frames 10..21 to open")
    ep.wait_page_camera()
    ep.click_text("Compute features")
    ep.wait_for(lambda: page.state.features_current, 120, what="the features")
    ui.call(page.show_frame, 6)  # source frame 16: the crown is up
    fs = page.state.features
    crown = [
        ff
        for ff in fs.frame_features[6]
        if not ff.closed and ff.n_vertices > 300 and ff.centroid[1] > 0.07 and np.hypot(ff.centroid[0], ff.centroid[2]) < 0.1
    ]
    assert len(crown) == 1
    V, F = page.state.store[6].vertices, page.state.store[6].faces
    eye = from_view(ui.client_camera().position)
    best = None
    for v in crown[0].vertex_ids[np.argsort(np.linalg.norm(V[crown[0].vertex_ids] - eye, axis=1))][:200]:
        d = V[v] - eye
        face, t = ray_triangle_hit(eye, d, V, F)
        if face >= 0 and abs(t - 1.0) * np.linalg.norm(d) < 0.003:  # the vertex is visible from the camera
            best = V[v]
            break
    assert best is not None
    ep.wait_for_picture()
    ep.click_world(to_view(best))
    ep.wait_for(lambda: page.state.selected is not None, 60, what="a click on the crown to select a feature")
    sel = fs.feature(page.state.selected)
    assert sel.last_frame - sel.first_frame >= 5  # one click selects the feature over many frames
    assert sel.id == fs.feature_of(6, crown[0].index)
    ep.screenshot("crown-selected")
    ep.click_text("Copy")
    ep.wait_for(lambda: page.state.clipboard is not None, 60, what="the copy")
    page.paste_position = np.array([0.3, 0.05, 0.3])
    before = MeshSequence(splash)[16].vertices
    ep.click_text("Paste")
    ep.wait_for(lambda: page.state.store.edited, 120, what="the paste")
    after = page.state.store[6].vertices
    assert len(after) != len(before) or np.abs(after - before).max() > 0.01  # the target changed
    ep.screenshot("pasted")


def test_play_advances_frames_until_paused(app, page):
    import time

    ui = app.ui
    ui.call(page.show_frame, 0)
    ui.call(page.play)
    deadline = time.monotonic() + 30
    while page.frame < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    ui.call(page.pause)
    ui.wait_idle()
    stopped = page.frame
    assert stopped >= 2
    time.sleep(0.5)
    ui.wait_idle()
    assert page.frame in (stopped, (stopped + 1) % 40)  # at most the step in flight when pausing


def test_shift_clicks_group_features_copied_and_cut_as_one(app, page):
    from smartshapes.fluids.groups import FeatureGroup

    ui = app.ui
    fs = ui.call(page.compute_features)
    ui.call(page.show_frame, 15)  # all three bumps are alive at frame 15
    V = page.state.store[15].vertices
    crests = [V[ff.vertex_ids[np.argmax(V[ff.vertex_ids, 1])]] for ff in fs.frame_features[15]]
    o, d = to_view(np.asarray(crests[0]) + [0.0, 1.0, 0.0]), to_view(np.array([0.0, -1.0, 0.0]))
    ui.call(page._on_click, ClickEvent(1, o, d, (0.5, 0.5)))
    for c in crests[1:]:  # shift-click the other two: a group of three
        o = to_view(np.asarray(c) + [0.0, 1.0, 0.0])
        ui.call(page._on_click, ClickEvent(1, o, d, (0.5, 0.5), modifier="shift"))
    ids = [fs.feature_of(15, ff.index) for ff in fs.frame_features[15]]
    assert list(page.state.selection) == ids and len(set(ids)) == 3
    o = to_view(np.asarray(crests[1]) + [0.0, 1.0, 0.0])
    ui.call(page._on_click, ClickEvent(1, o, d, (0.5, 0.5), modifier="shift"))  # and out again
    assert list(page.state.selection) == [ids[0], ids[2]]
    rep = ui.call(page.copy_selected)
    assert isinstance(rep, FeatureGroup) and rep.feature_ids == [ids[0], ids[2]]
    ui.call(page.move_feature_frame, 0, (0.0, 0.0, 0.05))  # trajectory edit of the group's first frame
    assert page.state.clipboard.members[0].offsets[0, 2] == 0.05 and rep.members[0].offsets[0, 2] == 0.0
    ui.call(page.cut_selected)
    store = page.state.store
    assert set(store.edited) == set(fs.feature(ids[0]).frames) | set(fs.feature(ids[2]).frames)
    assert ui.call(app.undo) and page.state.store.edited == []


def test_the_features_readout_shows_their_core_coherency_through_undo_and_redo(app, page):
    """The feature set is checked as a complex object (3.1) with the core runner, as the grammars
    page checks its objects; undo and redo go through the same document history."""
    ui = app.ui
    fs = ui.call(page.compute_features)
    assert page.last_violations == [] and "Coherency: coherent (0 violations)" in page.features_info.content
    assert len(page.state.features.as_complex_object().of_type("feature")) == len(fs.features)
    assert ui.call(app.undo) and not page.state.features_current
    assert page.last_violations == [] and "Compute features" in page.features_info.content
    assert ui.call(app.redo) and page.state.features is fs
    assert "Coherency: coherent (0 violations)" in page.features_info.content
