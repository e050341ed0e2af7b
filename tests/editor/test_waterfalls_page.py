"""The Waterfalls editor page: drawing controllers, editing, layers, and a browser session."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.errors import SmartShapesError


@pytest.fixture
def wf(editor_app):
    page = editor_app.ui.call(editor_app.activate, "waterfalls", timeout=180)
    return editor_app, page


def _valley_points(page):
    hm = page.terrain.hm
    xc = hm.meta["valley_center_x"]
    _, ys = hm.cell_centers()
    return xc, ys


def test_drawing_a_contact_a_pool_and_a_fall_builds_the_whole_scene(wf, tmp_path):
    app, page = wf
    call = app.ui.call
    xc, ys = _valley_points(page)
    for r in (20, 35, 50):
        call(page.place, (xc[r], ys[r]))
    assert page.result is None
    call(page.finish)
    assert page.result is not None and len(page.result.graph.arcs) == 1
    page.kind.value = "pool"
    cx, cy = xc[70], ys[70]
    for k in range(5):
        a = 2 * np.pi * k / 5
        call(page.place, (cx + 45 * np.cos(a), cy + 45 * np.sin(a)))
    call(page.finish)
    page.kind.value = "free_fall"
    call(page.place, (xc[50], ys[50]))  # the magnet reuses the contact's last point
    call(page.place, (cx, cy))  # second point: the fall is made at once
    R = page.result
    assert {a.kind for a in R.graph.arcs} == {"contact", "free_fall"}
    assert R.graph.nodes["pool:pool2"].type == "pool" if "pool:pool2" in R.graph.nodes else any(n.type == "pool" for n in R.graph.nodes.values())
    assert R.maps.water.any() and np.nanmax(np.abs(R.adaptation.carved - page.terrain.z)) > 0
    assert page.timing.content.startswith("**Last update")
    # the fall's splash emitter is drawn at its foot, and the water can be coloured by particles
    assert len(R.emitters) == 1 and np.hypot(*(R.emitters.position[0, :2] - [cx, cy])) < 3 * page.terrain.cell
    page.water_colour.value = "particles"
    call(page.redraw)
    # moving a point is one undoable edit and updates incrementally
    net = page.document.state
    pid = net.controllers["c1"].points[1]
    old = net.points[pid].xy.copy()
    call(page.move, pid, old + [30.0, 0.0])
    assert page.result.dirty is not None
    assert call(app.undo)
    np.testing.assert_allclose(page.document.state.points[pid].xy, old)
    saved = call(app.save_path, tmp_path / "scene.json")
    from smartshapes.waterfalls import load_scene

    assert load_scene(saved).to_dict() == page.document.state.to_dict()


def test_cutting_and_merging_at_a_point_keep_the_flow_and_undo_exactly(wf):
    app, page = wf
    call = app.ui.call
    xc, ys = _valley_points(page)
    for r in (20, 30, 40, 50):
        call(page.place, (xc[r], ys[r]))
    call(page.finish)
    net0 = page.document.state.to_dict()
    (cid,) = page.document.state.controllers
    mid = page.document.state.controllers[cid].points[2]
    call(page.select, mid)
    (new,) = call(page.cut_selected)
    net = page.document.state
    assert set(net.controllers) == {cid, new}
    assert net.controllers[cid].points[-1] == mid == net.controllers[new].points[0]
    R = page.result
    assert len(R.graph.arcs) == 2 and any(n.type == "branch" for n in R.graph.nodes.values())
    flows = sorted(a.flow for a in R.graph.arcs)
    np.testing.assert_allclose(flows[0], flows[1], rtol=1e-12)  # one in, one out: the flow passes through
    merged = call(page.merge_selected)
    assert merged == cid and page.document.state.to_dict()["controllers"] == net0["controllers"]
    assert call(app.undo) and set(page.document.state.controllers) == {cid, new}
    assert call(app.undo) and page.document.state.to_dict() == net0
    # an end point cannot be cut, a lone contact cannot be merged: reported, nothing changes
    call(page.select, page.document.state.controllers[cid].points[0])
    with pytest.raises(SmartShapesError, match="interior point"):
        call(page.cut_selected)
    with pytest.raises(SmartShapesError, match="exactly one of each"):
        call(page.merge_selected)
    assert page.document.state.to_dict() == net0


def test_a_branch_strength_shifts_the_split_and_keeps_flow_conserved(wf):
    app, page = wf
    call = app.ui.call
    xc, ys = _valley_points(page)
    for r in (20, 40):
        call(page.place, (xc[r], ys[r]))
    call(page.finish)
    for dx in (-25.0, 25.0):
        call(page.place, (xc[40], ys[40]))  # the magnet reuses the junction
        call(page.place, (xc[60] + dx, ys[60]))
        call(page.finish)
    net = page.document.state
    assert len(net.controllers) == 3

    def shares():
        G = page.result.graph
        out = {a.controller: a.flow for a in G.arcs}
        (trunk,) = [c for c in net.controllers if c not in branches]
        assert abs(sum(out[b] for b in branches) - out[trunk]) < 1e-9 * out[trunk]  # conserved at the junction
        return {b: out[b] / out[trunk] for b in branches}

    branches = [cid for cid, c in net.controllers.items() if c.points[0] == net.controllers["c1"].points[-1]]
    assert len(branches) == 2
    before = shares()
    call(page.select, net.controllers[branches[1]].points[-1])
    assert call(page.set_strength_selected, 3.0) == branches[1]
    after = shares()
    assert after[branches[1]] > before[branches[1]] + 0.1 and page.document.state.controllers[branches[1]].strength == 3.0
    with pytest.raises(SmartShapesError, match="positive"):
        call(page.set_strength_selected, -1.0)
    call(page.select, net.controllers["c1"].points[0])  # a source: on no branch after its first point
    with pytest.raises(SmartShapesError, match="select a point inside the branch"):
        call(page.set_strength_selected, 2.0)
    assert call(app.undo) and shares() == pytest.approx(before)


def test_bad_actions_are_reported_not_raised(wf):
    app, page = wf
    with pytest.raises(SmartShapesError, match="off the terrain"):
        app.ui.call(page.place, (-1e6, 0.0))
    with pytest.raises(SmartShapesError, match="needs at least"):
        app.ui.call(page.finish)
    with pytest.raises(SmartShapesError, match="select a control point"):
        app.ui.call(page.delete_selected)
    with pytest.raises(SmartShapesError, match="select a control point"):
        app.ui.call(page.cut_selected)
    # through the editor thread a bad click only shows in the status line
    app.ui.run(page.place, (-1e6, 0.0)).result(timeout=30)
    assert app.ui.status.level == "error" and "off the terrain" in app.ui.status.text


@pytest.mark.browser
def test_clicking_a_contact_and_a_fall_into_a_pool_in_the_browser(editor_page):
    app = editor_page.app
    page = app.ui.call(app.activate, "waterfalls", timeout=180)
    editor_page.wait_page_camera()
    before_png = editor_page.wait_for_picture()
    editor_page.screenshot("before")
    xc, ys = _valley_points(page)
    z = lambda x, y: float(page.terrain.height(np.array([[x, y]]))[0])  # noqa: E731

    def click(x, y):
        n = len(page.pending) + len(page.document.state.controllers)
        editor_page.click_world((x, y, z(x, y)))
        editor_page.wait_for(
            lambda: len(page.pending) + len(page.document.state.controllers) > n or page.pending == [], 60, what="the click to place a point"
        )
        editor_page.idle()

    for r in (25, 40, 55):
        click(xc[r], ys[r])
    assert len(page.pending) == 3
    editor_page.click_text("Finish controller")
    editor_page.wait_for(lambda: page.result is not None, 120, what="the contact to be built")
    editor_page.choose("Controller type", "pool")
    editor_page.idle()
    cx, cy = xc[75], ys[75]
    for k in range(4):
        a = 2 * np.pi * k / 4 + 0.3
        click(cx + 50 * np.cos(a), cy + 50 * np.sin(a))
    editor_page.click_text("Finish controller")
    editor_page.wait_for(lambda: any(c.type == "pool" for c in page.document.state.controllers.values()), 120, what="the pool")
    editor_page.choose("Controller type", "free_fall")
    editor_page.idle()
    click(xc[55], ys[55])  # on the contact's last point: selects it (a click on the terrain next to it: the magnet starts the fall)
    if not page.pending:
        editor_page.wait_for(lambda: page.selected is not None, 60, what="the click to select the contact's last point")
        # a second click on the selected point starts the fall from it (wait for that click itself:
        # "nothing pending" is already true before it arrives)
        editor_page.click_world((xc[55], ys[55], z(xc[55], ys[55])))
        editor_page.wait_for(lambda: len(page.pending) == 1, 60, what=f"the second click to start the fall (status: {app.ui.status})")
        editor_page.idle()
    assert len(page.pending) == 1
    editor_page.click_world((cx, cy, z(cx, cy)))
    editor_page.wait_for(
        lambda: page.result is not None and any(a.kind == "free_fall" for a in page.result.graph.arcs),
        120,
        what=f"the free fall (status: {app.ui.status}, pending {page.pending})",
    )
    editor_page.idle()
    R = page.result
    assert len(R.graph.arcs) == 2 and any(n.type == "pool" for n in R.graph.nodes.values())
    assert all(len(a.kappa) for a in R.waterfall.arcs.values())
    assert R.maps.water.sum() > 0 and np.nanmax(np.abs(R.adaptation.carved - page.terrain.z)) > 0
    shot = editor_page.screenshot("waterfalls")
    after_png = editor_page.wait_for_picture(different_from=before_png, min_difference=0.5)
    assert editor_page.image_difference(after_png, before_png) > 0.5, shot


def test_the_readout_shows_the_core_coherency_of_the_network_after_edits_and_undo(wf):
    """The page checks the built network as a complex object (3.1) with the core runner, as the
    grammars page does, after every change -- an undo included."""
    from smartshapes.waterfalls.complex_object import NETWORK_CHECKS

    app, page = wf
    call = app.ui.call
    xc, ys = _valley_points(page)
    for r in (20, 30, 40, 50):
        call(page.place, (xc[r], ys[r]))
    call(page.finish)

    def shown():
        expected = NETWORK_CHECKS.violations(page.result.as_complex_object())
        assert [(v.check, v.element_id) for v in page.last_violations] == [(v.check, v.element_id) for v in expected]
        return "Coherency: coherent (0 violations)" in page.info.content if not expected else f"**{len(expected)} violations**" in page.info.content

    assert shown() and page.result.as_complex_object().of_type("node")
    (cid,) = page.document.state.controllers
    call(page.select, page.document.state.controllers[cid].points[2])
    call(page.cut_selected)
    assert shown() and len(page.result.as_complex_object().of_type("controller")) == 2
    assert call(app.undo)
    assert shown() and len(page.result.as_complex_object().of_type("controller")) == 1
