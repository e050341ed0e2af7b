"""The Worldbrush editor page: every tool through the page API, undo/redo, and a brush stroke in the browser."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.worldbrush import load_world
from smartshapes.worldbrush.tools import stroke_dabs


@pytest.fixture
def wb(editor_app):
    page = editor_app.ui.call(editor_app.activate, "worldbrush", timeout=180)
    return editor_app, page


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
