"""Issue 18: the editor and CLI for a first-time user -- never frozen, nothing blank, what you see is
what you edit. One browser (or CLI) test per reproduction of the issue (item 12, negative CLI
coordinates, is tested with the CLI on the reliability branch). Screenshots go to
``test-artifacts/editor/``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from editor.conftest import RENDER_TIMEOUT, open_editor, scene_region, wait_for
from shared_data import require_shared


def _start(**kw):
    from smartshapes.editor.app import EditorApp

    app = EditorApp(host="127.0.0.1", port=0, root="/", **kw)
    app.start()
    return app


def _activate(tab, name: str):
    s = tab.session
    page = s.ui.call(s.activate, name, timeout=300)
    tab.wait_page_camera()
    return page


def _open(tab, path) -> None:
    tab.fill_text("Path", path)
    tab.click_text("Open")


def _coverage(png: bytes) -> float:
    """Fraction of the scene region that is not the (light) background."""
    g = scene_region(png)
    return float((g < 235).mean())


# --- item 1: one bad value never freezes the editor --------------------------------------------------
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item1_a_bad_radius_is_refused_and_a_slow_brush_never_blocks_undo(editor_page):
    tab = editor_page
    longleaf = require_shared("points", "longleaf.csv")
    page = _activate(tab, "worldbrush")
    _open(tab, longleaf)
    wait_for(lambda: len(page.state.world) == 584, RENDER_TIMEOUT, what="longleaf.csv to open in Worldbrush")
    tab.wait_page_camera()
    opened = page.state.world.copy()
    x0, x1, y0, y1 = page.state.world.extent
    W, H = x1 - x0, y1 - y0

    # the reproduction: radius -5, then a drag. -5 is refused in the field, before any work, the
    # field shows the radius in use again, and the drag brushes with it
    tab.fill_text("Radius", -5)
    tab.wait_status("Radius must be a number > 0, got -5")
    wait_for(lambda: tab.field_value("Radius") == "20", 30, what="the Radius field to show 20 again")
    assert page.radius.value == 20.0
    tab.screenshot("radius-refused")
    tab.drag_world((x0 + 0.3 * W, y0 + 0.3 * H, 0.0), (x0 + 0.6 * W, y0 + 0.5 * H, 0.0), steps=6)
    wait_for(lambda: page.document.can_undo, RENDER_TIMEOUT, what="the brush stroke")
    assert page.state.last_report.get("radius") == 20.0
    tab.idle()
    answered = tab.click_timed("Undo", "undid: brush")
    assert answered < 2.0, f"Undo answered after {answered:.2f} s"
    assert page.state.world.same_as(opened)

    # a valid radius far smaller than the stroke: hundreds of dabs, a job of seconds; Undo stops
    # it at once and nothing changes
    tab.fill_text("Radius", 0.25)
    wait_for(lambda: page.radius.value == 0.25, 30, what="the radius 0.25 to be used")
    tab.idle()
    tab.drag_world((x0 + 0.1 * W, y0 + 0.1 * H, 0.0), (x0 + 0.9 * W, y0 + 0.9 * H, 0.0), steps=10)
    runner = tab.ui.runner
    wait_for(
        lambda: runner.running is not None and runner.running.label.startswith("drag") and runner.running.elapsed > 0.3,
        RENDER_TIMEOUT,
        what="the brush job to be running",
    )
    wait_for(lambda: tab.visible_text("Working:"), 30, what="the Working line and its Cancel button")
    answered = tab.click_timed("Undo", "before it changed anything")
    assert answered < 2.0, f"Undo answered after {answered:.2f} s (a brush job was running)"
    assert tab.status_text().startswith("Status: stopped drag on")
    assert page.state.world.same_as(opened) and not page.document.can_undo  # the stopped brush changed nothing
    tab.screenshot("undo-answered")
    # the Cancel button stops a job the same way, and the editor goes on working
    tab.drag_world((x0 + 0.9 * W, y0 + 0.1 * H, 0.0), (x0 + 0.1 * W, y0 + 0.9 * H, 0.0), steps=10)
    wait_for(
        lambda: runner.running is not None and runner.running.label.startswith("drag") and runner.running.elapsed > 0.5,
        RENDER_TIMEOUT,
        what="the second brush job",
    )
    tab.page.screenshot(path=str(tab.screenshot_path("brush-working")), type="png")
    assert runner.running is not None, "the brush finished before Cancel could be tried"
    answered = tab.click_timed("Cancel", "nothing changed")
    assert answered < 2.0, f"Cancel answered after {answered:.2f} s"
    assert page.state.world.same_as(opened)
    # the stopped strokes changed nothing, so the first (undone) stroke is still the one to redo
    tab.click_text("Redo")
    tab.wait_status("redid: brush", timeout=10)
    assert not page.state.world.same_as(opened) and page.state.last_report.get("radius") == 20.0
    tab.click_text("Redo")
    tab.wait_status("nothing to redo", timeout=10)


# --- item 2: lat/long DEMs are drawn in metres on the Terrain page ------------------------------------
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item2_a_lat_long_dem_is_drawn_in_metres_on_the_terrain_page(browser):
    srtm = require_shared("terrain", "srtm.tif")
    app = _start(tool="terrain", path=srtm)  # smartshapes edit terrain srtm.tif
    context, tab = open_editor(browser, app, "test_item2")
    try:
        page = tab.session.active
        assert page.name == "terrain"
        hm = page.document.state
        assert hm.cell_size[0] < 0.01  # the document keeps the degree grid (Save writes it back as loaded)
        lo, hi = page._bounds
        width, relief = float(max(hi[0] - lo[0], hi[1] - lo[1])), float(hi[2] - lo[2])
        assert 20_000 < width < 60_000 and 5 < width / relief < 100  # kilometres wide, not a 0.1-wide needle
        assert "Drawn in metres" in page.info.content
        png = tab.wait_for_picture()
        shot = tab.screenshot("srtm-in-metres")
        assert _coverage(png) > 0.25, shot  # the terrain fills the view
    finally:
        context.close()
        app.stop()


# --- item 3: waterfalls after a terrain change ---------------------------------------------------------
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item3_example_network_on_srtm_and_a_terrain_change_offers_project_fit_or_clear(editor_page):
    tab = editor_page
    gl3 = require_shared("terrain", "SRTMGL3_40.09_-105.56_40.209999999999994_-105.44.asc")
    hugo = require_shared("terrain", "hugo_site.asc")
    page = _activate(tab, "waterfalls")
    tab.fill_text("Terrain file", gl3)
    tab.click_text("Load terrain")
    wait_for(lambda: page.terrain.geographic, RENDER_TIMEOUT, what="SRTMGL3 to be the terrain")
    tab.wait_page_camera()
    tab.click_text("Example network")
    tab.wait_status("example network:", timeout=RENDER_TIMEOUT)
    assert page.result is not None and len(page.result.graph.arcs) > 0
    tab.wait_page_camera()
    gl3_png = tab.wait_for_picture()
    tab.screenshot("srtmgl3-example")
    net_gl3 = page.document.state.to_dict()

    tab.fill_text("Terrain file", hugo)
    tab.click_text("Load terrain")
    wait_for(lambda: tab.page.get_by_role("button", name="Fit controllers").is_visible(), RENDER_TIMEOUT, what="the new-terrain dialog")
    tab.screenshot("new-terrain-dialog")
    tab.click_text("Fit controllers")
    wait_for(lambda: page.terrain.hm.shape == (55, 76) and page.result is not None, RENDER_TIMEOUT, what="the fitted network on hugo_site")
    assert page.terrain.inside(np.array([p.xy for p in page.document.state.points.values()])).all()
    cam = tab.wait_page_camera()  # refit to the new terrain
    hm = page.terrain.hm
    x0, x1, y0, y1 = hm.extent
    assert np.linalg.norm(cam.look_at[:2] - [(x0 + x1) / 2, (y0 + y1) / 2]) < 0.2 * (x1 - x0)
    png = tab.wait_for_picture(different_from=gl3_png)
    shot = tab.screenshot("hugo-fitted")
    assert _coverage(png) > 0.05, shot  # hugo_site is half nodata, but no speck
    # Undo brings back the old terrain and its network
    tab.click_text("Undo")
    wait_for(
        lambda: page.terrain.geographic and page.document.state.to_dict() == net_gl3, RENDER_TIMEOUT, what="Undo to restore SRTMGL3 and its network"
    )
    # clearing is offered too
    tab.click_text("Load terrain")
    wait_for(lambda: tab.page.get_by_role("button", name="Clear controllers").is_visible(), RENDER_TIMEOUT, what="the dialog again")
    tab.click_text("Clear controllers")
    wait_for(lambda: page.terrain.hm.shape == (55, 76) and not page.document.state.controllers, RENDER_TIMEOUT, what="the cleared network")
    tab.wait_page_camera()


# --- item 4: worldbrush outlines the right way up -------------------------------------------------------
def _cyan_centroid(png: bytes) -> np.ndarray | None:
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    mask = (r < 130) & (g > 165) & (b > 175) & (b - r > 70) & (abs(g - b) < 40)  # the line renders as about (83, 199, 208)
    mask[:, int(0.72 * mask.shape[1]) :] = False  # the GUI panel
    ys, xs = np.nonzero(mask)
    return None if len(xs) < 20 else np.array([xs.mean(), ys.mean()])


@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item4_paste_and_brush_outlines_are_drawn_where_the_edit_lands(editor_page):
    tab = editor_page
    page = _activate(tab, "worldbrush")
    tab.wait_for_picture()
    x0, x1, y0, y1 = page.state.world.extent
    W, H = x1 - x0, y1 - y0
    tab.choose("Paint tool", "paste")
    tab.idle()
    # a rectangle in the lower (south) part of the world: a mirrored outline would be in the upper part
    a = np.array([x0 + 0.55 * W, y0 + 0.08 * H, 0.0])
    b = np.array([x0 + 0.75 * W, y0 + 0.35 * H, 0.0])
    n = len(page.document.history)
    tab.drag_world(a, b)
    wait_for(lambda: len(page.document.history) > n, RENDER_TIMEOUT, what="the paste")
    tab.idle()
    zone = page.state.zone
    zx0, zx1, zy0, zy1 = zone.extent
    assert zy1 < y0 + 0.5 * H  # the edit landed where the drag was
    expect = np.array(tab.to_screen(((zx0 + zx1) / 2, (zy0 + zy1) / 2, 0.0)))
    mirrored = np.array(tab.to_screen(((zx0 + zx1) / 2, y0 + y1 - (zy0 + zy1) / 2, 0.0)))

    def outline():
        c = _cyan_centroid(tab.frame())
        return tuple(c) if c is not None and np.linalg.norm(c - expect) < 0.3 * np.linalg.norm(mirrored - expect) else None

    c = np.array(
        wait_for(
            outline,
            RENDER_TIMEOUT,
            interval=0.3,
            what=f"the cyan outline around the pasted rectangle (expected at {expect.round()}, mirrored at {mirrored.round()})",
        )
    )
    tab.screenshot("paste-outline")
    assert np.linalg.norm(c - expect) < np.linalg.norm(c - mirrored)
    # the brush's outline too
    tab.choose("Paint tool", "brush")
    tab.idle()
    n = len(page.document.history)
    p, q = np.array([x0 + 0.2 * W, y0 + 0.15 * H, 0.0]), np.array([x0 + 0.35 * W, y0 + 0.2 * H, 0.0])
    tab.drag_world(p, q, steps=4)
    wait_for(lambda: len(page.document.history) > n, RENDER_TIMEOUT, what="the brush stroke")
    tab.idle()
    bx0, bx1, by0, by1 = page.state.zone.extent
    expect = np.array(tab.to_screen(((bx0 + bx1) / 2, (by0 + by1) / 2, 0.0)))
    mirrored = np.array(tab.to_screen(((bx0 + bx1) / 2, y0 + y1 - (by0 + by1) / 2, 0.0)))
    c = np.array(wait_for(outline, RENDER_TIMEOUT, interval=0.3, what="the cyan outline around the brush stroke"))
    tab.screenshot("brush-outline")
    assert np.linalg.norm(c - expect) < np.linalg.norm(c - mirrored)


# --- item 5: one session per tab; --shared says so ----------------------------------------------------
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item5_two_tabs_have_their_own_page_undo_and_status(editor_page):
    a = editor_page
    b = a.new_tab()
    assert a.client_id != b.client_id and a.session is not b.session
    _activate(a, "tree")
    a.fill_text("Grow seed", 3)
    a.click_text("Regenerate")
    wait_for(lambda: a.session.pages["tree"].document.state.params.get("seed") == 3, RENDER_TIMEOUT, what="tab A's new tree")
    a.wait_status("regenerated the tree from seed 3")
    # tab B: still on Home, with its own status; nothing to undo there
    assert b.session.active.name == "home" and "tree" not in b.session.pages
    assert b.status_text() == "Status: showing Home"
    assert "own session" in b.page.inner_text("body")
    b.click_text("Undo")
    b.wait_status("Home page has nothing to undo")
    assert a.session.pages["tree"].document.can_undo and a.status_text().startswith("Status: regenerated")
    a.screenshot("tab-a")
    b.screenshot("tab-b")


@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item5_shared_sessions_are_shared_and_say_so(browser):
    app = _start(shared=True)
    context, a = open_editor(browser, app, "test_item5_shared")
    try:
        b = a.new_tab()
        assert a.session is b.session
        assert "Shared session" in a.page.inner_text("body")
        a.choose("Tool", "Tree (complex object)")
        wait_for(lambda: b.session.active.name == "tree", RENDER_TIMEOUT, what="the shared page switch")
        wait_for(lambda: "121 branches" in b.page.inner_text("body"), RENDER_TIMEOUT, what="tab B to show the Tree page too")
        b.screenshot("shared-tab-b")
    finally:
        for c in a.extra_contexts:
            c.close()
        context.close()
        app.stop()


# --- item 6: a failed open changes nothing and names the file -------------------------------------------
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item6_a_truncated_sequence_or_a_wrong_json_changes_nothing_and_names_the_file(editor_page, tmp_path):
    tab = editor_page
    frames = require_shared("fluids", "dam_break")
    seq = tmp_path / "seq"
    seq.mkdir()
    for k in range(5):
        (seq / f"frame_{k:04d}.npz").write_bytes((frames / f"frame_{k:04d}.npz").read_bytes())
    bad = seq / "frame_0003.npz"
    bad.write_bytes(bad.read_bytes()[: bad.stat().st_size // 2])
    page = _activate(tab, "fluids")
    before_state, before_info = page.document.state, page.info.content
    _open(tab, seq)
    tab.wait_status(str(bad))
    assert page.document.state is before_state and page.info.content == before_info
    assert "example" in tab.page.inner_text("body")  # the old panel, not a mixed one
    tab.screenshot("fluids-truncated")

    tree = _activate(tab, "tree")
    wrong = tmp_path / "house.json"
    from smartshapes.grammars.tools import new_object

    wrong.write_text(new_object("house", seed=0, size=2).to_json())
    before = tree.document.state
    _open(tab, wrong)
    text = tab.wait_status(str(wrong))
    assert text.startswith("Error:") and tree.document.state is before
    tab.screenshot("tree-wrong-json")


# --- item 7: control points are dragged directly; the hint says what a click does ----------------------
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item7_dragging_a_control_point_moves_it_and_a_click_selects_it(editor_page):
    tab = editor_page
    page = _activate(tab, "waterfalls")
    s = tab.session
    hm = page.terrain.hm
    xc, (_, ys) = hm.meta["valley_center_x"], hm.cell_centers()
    s.ui.call(lambda: [page.place((xc[r], ys[r])) for r in (20, 40, 60)] and page.finish())
    tab.idle()
    assert "A click on the terrain" in page.click_hint.content and "Drag a point" in page.click_hint.content
    net = page.document.state
    pid = net.controllers["c1"].points[1]
    lift = np.array([0, 0, 0.3 * page.terrain.cell])
    xyz = page.result.corrected.xyz[pid] + lift
    before = tab.wait_for_picture()
    # a click on the point selects it (no new controller)
    tab.click_world(xyz)
    wait_for(lambda: page.selected == pid, RENDER_TIMEOUT, what="the click to select the point")
    assert not page.pending and len(page.document.state.controllers) == 1
    wait_for(lambda: tab.visible_text("drag it (or its gizmo) to move it"), 30, what="the hint for the selected point")
    # a drag on it moves it (the camera does not orbit)
    tab.idle()
    cam0 = tab.ui.client_camera()
    target = np.array([xc[40] + 60.0, ys[40] + 20.0])
    z = float(page.terrain.height(target[None])[0])
    n = len(page.document.history)
    tab.drag_world(xyz, (target[0], target[1], z), steps=8)
    wait_for(lambda: len(page.document.history) > n, RENDER_TIMEOUT, what="the drag to move the point")
    tab.idle()
    moved = page.document.state.points[pid].xy
    assert np.linalg.norm(moved - target) < 3 * page.terrain.cell, (moved, target)
    cam1 = tab.ui.client_camera()
    assert np.allclose(cam0.position, cam1.position) and np.allclose(cam0.wxyz, cam1.wxyz)
    tab.wait_for_picture(different_from=before, min_difference=0.3)
    tab.screenshot("point-dragged")
    s.ui.call(s.undo)
    assert np.allclose(page.document.state.points[pid].xy, net.points[pid].xy)


# --- item 8: files open in the page asked for ---------------------------------------------------------
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item8_edit_waterfalls_hugo_opens_it_as_the_waterfalls_terrain(browser):
    hugo = require_shared("terrain", "hugo_site.asc")
    app = _start(tool="waterfalls", path=hugo)  # smartshapes edit waterfalls hugo_site.asc
    context, tab = open_editor(browser, app, "test_item8")
    try:
        page = tab.session.active
        assert page.name == "waterfalls" and page.terrain.hm.shape == (55, 76)
        assert "terrain" not in tab.session.pages
        tab.screenshot("waterfalls-hugo")
        # a .npy opened from Grammars is refused there, naming the pages that read it
        _activate(tab, "grammars")
        _open(tab, require_shared("terrain", "hugo_site.npy"))
        text = tab.wait_status("Deformation grammars page opens .json files, not .npy")  # the page title, as the CLI says it
        assert "Terrain" in text and tab.session.active.name == "grammars"
    finally:
        context.close()
        app.stop()


def test_item8_cli_edit_tool_file_refuses_a_file_the_tool_does_not_read(tmp_path):
    npy = require_shared("terrain", "hugo_site.npy")
    cmd = [sys.executable, "-m", "smartshapes", "edit", "grammars", str(npy), "--port", "0", "--root", str(tmp_path)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out
    assert "Deformation grammars page opens .json files, not .npy" in out.stderr and "Terrain" in out.stderr


# --- item 9: Parts opens a real pair with a library folder ---------------------------------------------
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item9_parts_opens_a_and_b_from_files_and_uploads_with_a_library_folder(browser):
    lib = require_shared("ldraw")
    a_file = lib / "models" / "tractor.mpd"
    b_file = lib / "models" / "4096 - Micro Wheels - EB Tractor and Trailer.mpd"
    app = _start(library=lib)  # smartshapes edit --library DIR
    context, tab = open_editor(browser, app, "test_item9")
    try:
        page = _activate(tab, "parts")
        assert tab.field_value("Library folder") == str(lib)
        tab.fill_text("A file", a_file)
        tab.click_text("Open A")
        tab.wait_status("as A", timeout=300)
        tab.upload("Upload B", b_file)
        tab.wait_status("as B", timeout=300)
        st = page.document.state
        assert st.a.meta.get("format") == "ldraw" and st.b.meta.get("format") == "ldraw"
        assert st.a.n > 10 and st.b.n > 10
        wait_for(lambda: "matching cuts" in page.cut_info.content, RENDER_TIMEOUT, what="the cuts of the pair")
        tab.wait_page_camera()
        tab.wait_for_picture()
        tab.screenshot("parts-ldraw-pair")
        # without a library the upload says how to give one
        tab.fill_text("Library folder", "")
        tab.idle()
        tab.upload("Upload A", b_file)
        text = tab.wait_status("Library folder", timeout=300)
        assert text.startswith("Error:") and "--library" in text
    finally:
        context.close()
        app.stop()


# --- item 10: fields show the value used; the status is never stale; toasts go with their page -----
@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item10_fields_show_the_value_used_and_the_status_follows_every_action(editor_page):
    tab = editor_page
    tree = _activate(tab, "tree")
    tab.fill_text("Grow seed", -3)
    tab.wait_status("Grow seed must be a whole number >= 0, got -3")
    wait_for(lambda: tab.field_value("Grow seed") == "0", 30, what="the seed field to show 0 again")
    tab.click_text("Regenerate")
    tab.wait_status("regenerated the tree from seed 0")
    assert tree.document.state.params["seed"] == 0

    parts = _activate(tab, "parts")
    tab.fill_text("q (violations)", 99)
    tab.wait_status("q (violations) must be a whole number in 0..2, got 99")
    wait_for(lambda: tab.field_value("q (violations)") == "1", 30, what="q to show 1 again")
    assert parts.q.value == 1 and parts.search().q == 1 and "q = 1" in parts.cut_info.content
    tab.screenshot("q-refused")
    # an error toast is up ...
    toast = tab.page.locator(".mantine-Notification-root", has_text="q (violations) must be")
    wait_for(lambda: toast.count() > 0, 30, what="the error notification")
    tab.click_text("Load example")
    tab.wait_status("loaded the ball tracks", timeout=300)

    wb = _activate(tab, "worldbrush")
    # ... and gone after the page switch
    wait_for(lambda: toast.count() == 0, 30, what="the old page's notifications to close")
    tab.choose("Paint tool", "paste")
    tab.idle()
    x0, x1, y0, y1 = wb.state.world.extent
    tab.drag_world((x0 + 0.8 * (x1 - x0), y0 + 0.3 * (y1 - y0), 0), (x0 + 0.95 * (x1 - x0), y0 + 0.6 * (y1 - y0), 0))
    tab.wait_status("paste:", timeout=RENDER_TIMEOUT)

    _activate(tab, "waterfalls")
    tab.click_text("Example network")
    tab.wait_status("example network:", timeout=RENDER_TIMEOUT)
    tab.screenshot("status-after-example")


# --- item 11: latency of the three edits the issue names ---------------------------------------------
_RELEASE_TO_VIEW = """(before) => new Promise((resolve) => {
  const status = () => { const el = [...document.querySelectorAll('p')].filter(p => /^(Status|Warning|Error):/.test(p.innerText)).pop(); return el ? el.innerText : ''; };
  const done = () => requestAnimationFrame(() => requestAnimationFrame(() => resolve(performance.now())));
  if (status() !== before) { done(); return; }
  const obs = new MutationObserver(() => { if (status() !== before) { obs.disconnect(); done(); } });
  obs.observe(document.body, {subtree: true, childList: true, characterData: true});
})"""


def _release_time(tab) -> float:
    """Arm a listener: the browser time of the next pointer release (read with _released)."""
    tab.page.evaluate(
        "() => { window.__released = null; window.addEventListener('pointerup', () => { window.__released = performance.now(); }, {capture: true, once: true}); }"
    )


def _measure(tab, action, reps: int) -> list[float]:
    """Seconds from pointer release to the status line announcing the edit, plus two frames."""
    out = []
    for k in range(reps):
        marker = f"measuring {k}"
        tab.ui.call(tab.ui.report, marker)
        tab.wait_status(marker)
        before = tab.status_text()
        _release_time(tab)
        action(k)
        shown = tab.page.evaluate(_RELEASE_TO_VIEW, before)
        released = tab.page.evaluate("() => window.__released")
        out.append((shown - released) / 1000.0)
        tab.idle(300)
    return out


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.timeout(900)
def test_item11_release_to_view_latency(editor_page):
    """Median release-to-view <= 1 s (more under a load above 4) for the three edits the issue names;
    2026-12-22 at load 2.8: tree 0.47 s, paste 0.55 s, waterfall move 0.57 s (BENCHMARKS.md)."""
    import os

    from smartshapes.grammars.tools import new_object

    tab = editor_page
    s = tab.session
    results: dict[str, list[float]] = {}

    # the 1,000-branch tree, a sculpt drag of 15 steps on a branch
    g = _activate(tab, "grammars")
    big = new_object("tree", seed=0, size=1000)
    s.ui.call(g.document.replace, big)  # programmatic: no refit of its own (File > Open refits)
    s.ui.call(lambda: s.refit())
    tab.wait_page_camera()
    tab.wait_for_picture()
    lo, hi = np.min([p[0].min(axis=0) for p in g._mesh.values()], axis=0), np.max([p[0].max(axis=0) for p in g._mesh.values()], axis=0)
    trunk = [e for e in g.document.state.preorder() if e.type == "branch"][0]
    at = 0.5 * (np.asarray(trunk.params["start"]) + np.asarray(trunk.params["end"]))
    span = float(np.linalg.norm(hi - lo))

    def drag_branch(k):
        tab.drag_world(at, at + [0.05 * span * (1 if k % 2 == 0 else -1), 0.0, 0.0], steps=15)

    results["tree 1,000 branches: sculpt drag (15 steps)"] = _measure(tab, drag_branch, 3)
    tab.screenshot("latency-tree")

    # a paste into a world of over 10,000 elements (a forest pasted over 1.1 km x 1 km first)
    from smartshapes.editor.pages.worldbrush import WorldbrushState
    from smartshapes.worldbrush import paste as paste_api
    from smartshapes.worldbrush import rect_zone

    wb = _activate(tab, "worldbrush")
    st0 = wb.state
    big_world, _ = paste_api(
        st0.world.with_extent((0, 1100, 0, 1000)), st0.palette.get("forest"), rect_zone(0, 0, 1100, 1000), rng=np.random.default_rng(1)
    )
    s.ui.call(wb.document.replace, WorldbrushState(big_world, st0.palette))
    s.ui.call(s.refit)
    tab.wait_page_camera()
    tab.wait_for_picture()
    tab.choose("Paint tool", "paste")
    tab.choose("Color", "village")
    tab.idle()

    def paste(k):
        c = 250.0 + 300.0 * k
        tab.drag_world((c, 300.0, 0), (c + 250.0, 650.0, 0))

    results["paste into a 10k-element world"] = _measure(tab, paste, 3)
    n_world = len(wb.state.world)
    tab.screenshot("latency-paste")

    # a waterfall point move
    wf = _activate(tab, "waterfalls")
    s.ui.call(wf.example)
    tab.idle()
    tab.wait_page_camera()
    pid = wf.document.state.controllers[next(iter(wf.document.state.controllers))].points[1]

    def move(k):
        xyz = wf.result.corrected.xyz[pid] + [0, 0, 0.3 * wf.terrain.cell]
        d = np.array([2.5 * wf.terrain.cell * (1 if k % 2 == 0 else -1), 0.0])
        to = wf.document.state.points[pid].xy + d
        tab.drag_world(xyz, (to[0], to[1], float(wf.terrain.height(to[None])[0])), steps=6)

    results["waterfall point move"] = _measure(tab, move, 3)
    tab.screenshot("latency-waterfall")

    load = os.getloadavg()
    report = {k: {"median_s": float(np.median(v)), "all_s": [round(x, 3) for x in v]} for k, v in results.items()}
    report["world elements after the pastes"] = n_world
    report["load average (1, 5, 15 min)"] = [round(x, 2) for x in load]
    from shared_data import ARTIFACTS

    (ARTIFACTS / "editor").mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / "editor" / "latency.json").write_text(json.dumps(report, indent=1))
    print(json.dumps(report, indent=1))
    assert n_world >= 10_000
    for k, v in results.items():
        assert np.median(v) <= 1.0 * max(1.0, load[0] / 4.0), f"{k}: median {np.median(v):.2f} s (load {load[0]:.1f})"
