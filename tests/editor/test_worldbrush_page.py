"""The Worldbrush editor page: every tool through the page API, undo/redo, palette files, and the browser."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smartshapes.editor.adapter import ValueEvent
from smartshapes.errors import BadFile, BadInput, EditorError
from smartshapes.worldbrush import Palette, load_palette, load_world, save_palette, save_world
from smartshapes.worldbrush.tools import stroke_dabs

ORIGINAL = ["village", "forest", "riverbank"]


@pytest.fixture
def wb(editor_app):
    page = editor_app.ui.call(editor_app.activate, "worldbrush", timeout=180)
    return editor_app, page


@pytest.mark.slow
def test_every_tool_is_one_undoable_edit_and_the_world_saves_and_reopens(wb, tmp_path):
    app, page = wb
    call = app.ui.call
    start = page.state.world.copy()
    assert page.state.palette.names() == ["village", "forest", "riverbank"]
    call(page.apply_tool, "paste", (250, 10), (330, 60))
    assert page.state.world.count("tree") > start.count("tree")
    call(page.apply_tool, "pipette", (0, 0), (120, 60))
    assert "my color" in page.state.palette.names()
    call(page.apply_tool, "move", (250, 10), (300, 60))  # select
    assert page.state.selection is not None
    call(page.apply_tool, "move", (0, 0), (100, 50))  # move by (100, 50)
    assert page.state.last_report["kept_identity"] > 0 and page.state.selection is None
    call(page.apply_tool, "gradient", (340, 0), (410, 150))
    call(page.apply_tool, "stretch", (250, 0), (330, 60))
    assert page.state.world.extent[1] == pytest.approx(start.extent[1] + 30)
    name = call(page.add_blend, 0.3)
    assert name in page.state.palette.names()
    for _ in range(7):
        assert call(app.undo)
    assert page.state.world.same_as(start) and page.state.palette.names() == ["village", "forest", "riverbank"]
    assert call(app.redo) and not page.state.world.same_as(start)
    saved = call(app.save_path, tmp_path / "w.json")
    assert load_world(saved).same_as(page.state.world)
    with pytest.raises(Exception, match="drag a rectangle"):
        call(page.apply_tool, "paste", (10, 10), (10, 50))


@pytest.mark.browser
def test_a_brush_stroke_dragged_in_the_browser_paints_inside_the_stroke_only(editor_page):
    app = editor_page.app
    page = app.ui.call(app.activate, "worldbrush", timeout=180)
    editor_page.wait_page_camera()
    before_png = editor_page.wait_for_picture()
    before = page.state.world.copy()
    editor_page.drag_world((300.0, 80.0, 0.0), (400.0, 80.0, 0.0), steps=12)
    editor_page.wait_for(lambda: len(page.state.world) > len(before), 60, what="the brush stroke to be painted")
    editor_page.idle()
    world = page.state.world
    new = ~np.isin(world.ids, before.ids)
    assert new.sum() > 5 and set(world.kind[new]) == {world.type_index("tree")}  # the forest color
    stroke = page.last_stroke
    radius = float(page.radius.value)
    centres = stroke_dabs(stroke, radius)
    d = np.min(np.linalg.norm(world.xy[new][:, None, :] - centres[None], axis=2), axis=1)
    assert d.max() <= radius + 1e-6  # nothing outside the dabs
    assert abs(stroke[0][0] - 300) < 8 and abs(stroke[-1][0] - 400) < 8 and abs(stroke[0][1] - 80) < 8
    kept = np.isin(before.ids, world.ids)
    assert kept.all()  # an empty region: nothing was replaced
    # the screenshot changed where the stroke is (a box around it, in page fractions)
    (x0, y0), (x1, y1) = editor_page.to_screen((290.0, 55.0, 0.0)), editor_page.to_screen((410.0, 105.0, 0.0))
    left, top, width, height = editor_page.canvas_box()
    box = ((min(x0, x1) - left) / width, (min(y0, y1) - top) / height, (max(x0, x1) - left) / width, (max(y0, y1) - top) / height)

    def changed():
        png = editor_page.frame()
        return png if editor_page.image_difference(before_png, png, box=box) > 3.0 else None

    after_png = editor_page.wait_for(changed, 90, interval=0.5, what="the painted stroke to show in the 3D view")
    path = editor_page.screenshot("brushed")
    assert editor_page.is_not_blank(after_png) and path.stat().st_size > 0


# --- the palette panel ------------------------------------------------------------------------------
def _same_color(a, b) -> bool:
    """Same types, intensities, interaction matrix and descriptor histograms (to the bit)."""
    if a.types != b.types or a.active != b.active or set(a.descriptors) != set(b.descriptors):
        return False
    if any(a.intensity[t] != b.intensity[t] for t in a.types):
        return False
    for k, da in a.descriptors.items():
        ra, rb = da.to_dict(), b.descriptors[k].to_dict()
        if ra.keys() != rb.keys():
            return False
        for f, va in ra.items():
            vb = rb[f]
            same = np.array_equal(va, vb, equal_nan=True) if isinstance(va, np.ndarray) else va == vb
            if not same:
                return False
    return True


def _set(app, widget, value):
    app.ui.call(setattr, widget, "value", value)


def test_save_palette_writes_every_color_atomically_to_the_typed_path_and_says_where(wb, tmp_path, monkeypatch):
    app, page = wb
    call = app.ui.call
    target = tmp_path / "colors.json"
    _set(app, page.palette_file, str(target))
    call(page._on_save_palette, ValueEvent(1, None))
    assert app.ui.status.level == "info" and app.ui.status.text == f"saved the palette (3 colors) to {target}"
    back = load_palette(target)
    assert back.names() == ORIGINAL
    for c in back:
        assert _same_color(c, page.state.palette.get(c.name)) and c.model is not None
    assert sorted(q.name for q in tmp_path.iterdir()) == ["colors.json"]  # no temporary file left
    # the default is palette.json in the editor's working folder (the current folder unless --root)
    from smartshapes.editor.security import Workspace

    monkeypatch.setattr(app.ui, "workspace", Workspace(tmp_path))
    _set(app, page.palette_file, "palette.json")
    assert call(page.save_palette_file) == tmp_path / "palette.json"
    assert load_palette(tmp_path / "palette.json").names() == ORIGINAL
    with pytest.raises(BadInput, match="colors.txt"):
        call(page.save_palette_file, tmp_path / "colors.txt")
    with pytest.raises(BadFile, match="nofolder"):
        call(page.save_palette_file, tmp_path / "nofolder" / "p.json")
    with pytest.raises(EditorError, match="Palette file"):
        call(page.save_palette_file, "  ")
    assert not page.document.can_undo  # saving a palette is not an edit


def test_loading_a_palette_replaces_or_merges_it_as_one_undoable_edit(wb, tmp_path):
    app, page = wb
    call = app.ui.call
    st = page.state
    world = st.world.copy()
    village, river = st.palette.get("village"), st.palette.get("riverbank")
    meadow = village.renamed("meadow").with_interactions(village.active)  # no synthesis model
    assert meadow.model is None
    f = tmp_path / "other.json"
    save_palette(Palette([meadow, river.renamed("forest")]), f)

    rep = call(lambda: page.load_palette_file(f, merge=False))
    pal = page.state.palette
    assert pal.names() == ["meadow", "forest"] and rep["loaded"] == 2 and rep["calibrated"] == 1
    assert pal.get("meadow").model is not None and _same_color(pal.get("meadow"), meadow)
    assert pal.get("forest").types == ["rock"] and page.state.world.same_as(world)
    assert page.color.options == ("meadow", "forest") and len(page.document.history) == 1
    assert call(app.undo)
    assert page.state.palette.names() == ORIGINAL and page.state.palette.get("forest").types == ["tree"]
    assert page.color.options == tuple(ORIGINAL)

    _set(app, page.merge, True)  # the checkbox decides by default
    rep = call(page.load_palette_file, f)
    pal = page.state.palette
    assert rep["merge"] and rep["replaced"] == ["forest"] and rep["colors"] == 4
    assert pal.names() == ["village", "forest", "riverbank", "meadow"] and pal.get("forest").types == ["rock"]
    assert _same_color(pal.get("village"), village) and len(page.document.history) == 1
    call(page.apply_tool, "paste", (250, 10), (330, 60))  # the merged colors paint at once
    _set(app, page.color, "meadow")
    call(page.apply_tool, "paste", (340, 10), (420, 60))
    assert page.state.world.count("house") > world.count("house")
    for _ in range(3):
        assert call(app.undo)
    assert page.state.palette.names() == ORIGINAL and page.state.world.same_as(world)
    assert page.state.palette.get("forest").types == ["tree"]


def test_a_bad_palette_file_shows_the_loader_error_naming_it_and_changes_nothing(wb, tmp_path):
    app, page = wb
    call = app.ui.call
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "smartshapes.palette", "colors": [{"name": "x", ')
    world = tmp_path / "a_world.json"
    save_world(page.state.world, world)
    empty = tmp_path / "empty.json"
    save_palette(Palette(), empty)
    not_json = tmp_path / "colors.txt"
    not_json.write_text("forest")
    before = page.state
    for bad in (broken, tmp_path / "missing.json", world, empty, not_json):
        with pytest.raises(BadFile) as info:
            call(lambda: page.load_palette_file(bad, merge=False))
        assert str(bad) in str(info.value)
        # as the button does it: the message goes to the status line, the editor carries on
        _set(app, page.palette_file, str(bad))
        assert app.ui.run(page._on_load_palette, ValueEvent(1, None)).result(timeout=30) is None
        assert app.ui.status.level == "error" and str(bad) in app.ui.status.text
        assert "internal error" not in app.ui.status.text
        assert page.state is before and not page.document.can_undo
    assert page.state.palette.names() == ORIGINAL


def test_rename_and_delete_of_the_selected_color_are_undoable_and_keep_the_model(wb):
    app, page = wb
    call = app.ui.call
    forest = page.state.palette.get("forest")
    assert page.color.value == "forest"
    _set(app, page.rename_to, "woods")
    call(page._on_rename, ValueEvent(1, None))
    pal = page.state.palette
    assert pal.names() == ["village", "woods", "riverbank"] and page.color.value == "woods"
    assert pal.get("woods").model is forest.model and _same_color(pal.get("woods"), forest)
    assert app.ui.status.text.startswith("renamed the color 'forest' to 'woods'")
    with pytest.raises(BadInput, match="already has a color named 'village'"):
        call(page.rename_color, "village")
    with pytest.raises(BadInput, match="Rename to"):
        call(page.rename_color, "  ")
    assert call(page.delete_color) == "woods"
    assert page.state.palette.names() == ["village", "riverbank"] and page.color.value in ("village", "riverbank")
    assert call(page.delete_color, "village") == "village"
    with pytest.raises(EditorError, match="only color"):
        call(page.delete_color, "riverbank")
    assert page.state.palette.names() == ["riverbank"]
    for _ in range(2):
        assert call(app.undo)
    assert page.state.palette.names() == ["village", "woods", "riverbank"]
    _set(app, page.color, "woods")
    assert call(app.undo)  # the rename: the dropdown follows the color back to its old name
    assert page.state.palette.names() == ORIGINAL and page.color.value == "forest"
    assert not page.document.can_undo


def test_download_palette_sends_the_palette_json_named_after_the_palette_file(wb):
    app, page = wb
    sent = []
    app.ui.send_download = lambda name, data, client_id=None: sent.append((name, data, client_id))
    _set(app, page.palette_file, "/somewhere/else/mine.json")
    app.ui.call(page._on_download_palette, ValueEvent(7, None))
    ((name, data, client),) = sent
    assert name == "mine.json" and client == 7
    back = Palette.from_dict(json.loads(data))
    assert back.names() == ORIGINAL and all(_same_color(c, page.state.palette.get(c.name)) for c in back)
    _set(app, page.palette_file, "")
    app.ui.call(page._on_download_palette, ValueEvent(7, None))
    assert sent[-1][0] == "palette.json"


@pytest.mark.browser
def test_a_pipetted_color_saves_to_a_typed_path_and_a_bad_load_changes_nothing_in_the_browser(editor_page, tmp_path):
    ep = editor_page
    app = ep.app
    page = app.ui.call(app.activate, "worldbrush", timeout=180)
    ep.wait_page_camera()
    ep.wait_for_picture()
    ep.choose("Paint tool", "pipette")
    ep.fill_text("Color name", "meadow")
    ep.wait_for(lambda: page.tool.value == "pipette" and page.color_name.value == "meadow", 10, what="the pipette to be chosen")
    ep.drag_world((15.0, 15.0, 0.0), (120.0, 70.0, 0.0), steps=8)
    ep.wait_for(lambda: "meadow" in page.state.palette.names(), 60, what="the pipette to learn 'meadow'")
    learned = page.state.palette.get("meadow")

    target = tmp_path / "my_palette.json"
    ep.fill_text("Palette file", str(target))
    ep.click_text("Save palette")
    ep.wait_for(lambda: target.exists(), 30, what="the palette file to be written")
    ep.wait_for(lambda: "saved the palette" in ep.status_text(), 10, what="the save message")
    assert ep.status_text() == f"Status: saved the palette (4 colors) to {target}"
    saved = load_palette(target)
    assert saved.names() == ORIGINAL + ["meadow"] and _same_color(saved.get("meadow"), learned)

    broken = tmp_path / "broken_palette.json"
    broken.write_text('{"format": "smartshapes.palette", "colors": [')
    edits = len(page.document.history)
    ep.fill_text("Palette file", str(broken))
    ep.click_text("Load palette")
    ep.wait_for(lambda: ep.status_text().startswith("Error:"), 30, what="the load error")
    assert str(broken) in ep.status_text() and "not valid JSON" in ep.status_text()
    ep.idle()
    assert page.state.palette.names() == ORIGINAL + ["meadow"] and len(page.document.history) == edits
    ep.page.get_by_text("Error", exact=True).first.wait_for(state="visible")  # the notification's title
    ep.page.get_by_text(str(broken)).last.scroll_into_view_if_needed()  # the status line, below the panel's fold
    ep.screenshot("bad-palette")

    other = tmp_path / "other.json"
    save_palette(Palette([page.state.palette.get("riverbank").renamed("rocks")]), other)
    ep.fill_text("Palette file", str(other))
    ep.click_text("Load palette")
    ep.wait_for(lambda: page.state.palette.names() == ["rocks"], 30, what="the palette to be replaced")
    ep.wait_for(lambda: "loaded 1 color from" in ep.status_text(), 10, what="the load message")
    ep.click_text("Undo")
    ep.wait_for(lambda: page.state.palette.names() == ORIGINAL + ["meadow"], 30, what="Undo to restore the palette")
    assert _same_color(page.state.palette.get("meadow"), learned)
    ep.idle()
    path = ep.screenshot("palette-restored")
    assert path.stat().st_size > 0
