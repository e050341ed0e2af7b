"""Waterfalls page: draw controller networks on a terrain; flows, types, water and carved terrain follow (thesis 4.2).

The document is the :class:`~smartshapes.waterfalls.ControllerNetwork` (SCENE.json); the terrain
is the page's (the procedural valley by default, or a heightmap loaded from a path). Every edit
goes through :class:`~smartshapes.waterfalls.WaterfallScene`, which recomputes only the stages
and the terrain window the edit reaches, and the timings of the last update are shown.

Interaction (the *What a click does* line under the menu always says it for the current state;
viser sends no hover events, so the hint is in the panel):

* pick a controller type and **click on the terrain** to place its control points; a free
  fall is made at its second point, a contact or a pool by **Finish controller**;
* with **Magnet** on, a click near an existing point reuses it (a junction);
* **drag a control point** to move it (one undoable edit; it keeps its offset above the
  terrain), or drag the gizmo of the selected point;
* **click a control point** to select it (its gizmo appears); click it again to start a
  controller from it; while a controller is being drawn, a click on a point adds it (a junction);
* **Load terrain** (or File > Open of a heightmap) changes the terrain: a lat/long grid is
  converted to metres (:func:`~smartshapes.waterfalls.metric_terrain`), and when the scene has
  controllers a dialog offers to **project** them onto the new terrain (same x, y, clamped
  inside it), **fit** them into it (scaled and centred) or **clear** them -- one undoable edit
  with the terrain, so Undo brings back both. The camera refits to the terrain;
* **Cut at selected point** splits the contact or fall through the selected point into two
  controllers sharing it; **Merge at selected point** joins the contact ending there with the one
  starting there (:meth:`~smartshapes.waterfalls.ControllerNetwork.cut` / ``merge``);
  **Set strength of selected branch** gives the contact or fall through the selected point the
  *Strength* (its relative share where flows split, Eqs. 4.1-4.2);
* **Project to terrain** puts every point on the terrain (pools at their contour's mean height);
* layer toggles: controllers, hydraulic graph (line width = flow), types (Fig. 4.21 colours,
  implausible segments in red), water mesh (coloured by speed, foam, particles or type; the
  splash emitters at the fall ends as white points), carved terrain.

All of it calls the same API as ``smartshapes waterfalls``; every edit is one undoable step.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.editor.adapter import ClickEvent, GizmoEvent, ValueEvent, escape_markdown
from smartshapes.editor.document import ChangeEvent, Document
from smartshapes.editor.pages import Page, coherency_readout, ray_triangle_hit, register_page
from smartshapes.errors import BadInput, EditorError

__all__ = ["WaterfallsPage", "MAGNET_CELLS"]

#: a click within this many terrain cells of a point reuses the point (magnet)
MAGNET_CELLS = 2.5
TYPE_RGB = {"contact": (30, 110, 220), "free_fall": (0, 210, 255), "pool": (20, 60, 160)}
NODE_RGB = {"source": (27, 158, 119), "well": (117, 112, 179), "branch": (217, 95, 2), "pool": (31, 120, 180)}


def _encode(net) -> bytes:
    import json

    return json.dumps(net.to_dict(), indent=1).encode("utf-8")


def _copy(net):
    return net.copy()


def _colormap(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Turbo colours (V, 3) uint8 of values scaled from [lo, hi]."""
    import matplotlib

    t = np.clip((np.nan_to_num(values) - lo) / max(hi - lo, 1e-12), 0, 1)
    return (matplotlib.colormaps["turbo"](t)[:, :3] * 255).astype(np.uint8)


class WaterfallsPage(Page):
    """Controller networks over a terrain, with the whole waterfall pipeline kept up to date."""

    name = "waterfalls"
    title = "Waterfalls"
    file_types = (".json", ".asc", ".tif", ".tiff", ".png", ".npy")  # scenes, and terrains
    download_name = "scene.json"
    terrain_types = (".asc", ".tif", ".tiff", ".png", ".npy")

    # --- set-up -------------------------------------------------------------------------------
    def build(self) -> None:
        from smartshapes.waterfalls import ControllerNetwork

        self.scene = None  # WaterfallScene, or None while the network is empty
        self.pending: list[str] = []  # point ids of the controller being drawn
        self.pending_points: dict[str, np.ndarray] = {}  # new points not yet in the document
        self.selected: str | None = None
        self.last_update_ms: float | None = None
        self._terrain_mesh = None
        self.set_terrain(self.default_terrain(), redraw=False)
        self.last_violations: list = []  #: core coherency violations of the built network (refreshed after every change, undo included)
        self.document = Document(ControllerNetwork(), encode=_encode, copy=_copy, name="waterfall scene")
        self.document.on_change(self._changed)
        self.info = self.ui.markdown("")
        self.kind = self.ui.dropdown(
            "Controller type",
            ["contact", "free_fall", "pool", "select"],
            "contact",
            lambda e: self._hint(),
            hint="what the next clicks on the terrain draw; 'select': clicks only select points",
        )
        self.click_hint = self.ui.markdown("")
        self.magnet = self.ui.checkbox("Magnet", True, hint="a click near an existing point reuses it (junctions)")
        self.ui.button("Finish controller", self._on_finish, hint="make the contact or pool from the points placed so far")
        self.ui.button("Cancel drawing", lambda e: self.cancel(), hint="forget the points of the controller being drawn")
        self.ui.button("Project to terrain", lambda e: self.project(), hint="put every point on the terrain; pools at their contour's mean height")
        self.ui.button("Example network", self._on_example, hint="a network following the terrain's drainage (undoable)")
        self.ui.button(
            "Delete selected point's controllers", lambda e: self.delete_selected(), hint="remove every controller using the selected point"
        )
        self.ui.button(
            "Cut at selected point",
            lambda e: self.cut_selected(),
            hint="cut the contact or fall passing through the selected point into two controllers sharing it",
        )
        self.ui.button(
            "Merge at selected point",
            lambda e: self.merge_selected(),
            hint="merge the contact ending at the selected point with the one starting there",
        )
        self.strength = self.ui.number("Strength", 1.0, min=0.01, step=0.1, hint="relative share of the flow where branches split (Eqs. 4.1-4.2)")
        self.ui.button(
            "Set strength of selected branch",
            lambda e: self.set_strength_selected(),
            hint="give the contact or fall through the selected point that strength",
        )
        self.show_controllers = self.ui.checkbox("Controllers", True, lambda e: self.redraw())
        self.show_graph = self.ui.checkbox("Hydraulic graph", True, lambda e: self.redraw())
        self.show_types = self.ui.checkbox("Types", True, lambda e: self.redraw())
        self.show_water = self.ui.checkbox("Water mesh", True, lambda e: self.redraw())
        self.water_colour = self.ui.dropdown("Water colour", ["speed", "foam", "particles", "type"], "speed", lambda e: self.redraw())
        self.show_carved = self.ui.checkbox("Carved terrain", True, lambda e: self.redraw())
        self.terrain_path = self.ui.text(
            "Terrain file", "", hint="path of a .asc/.tif/.png/.npy heightmap on the server (lat/long grids are converted to metres)"
        )
        self.ui.button(
            "Load terrain", self._on_load_terrain, hint="use that heightmap; with controllers, a dialog offers to project, fit or clear them"
        )
        self.timing = self.ui.markdown("")
        self._offer = None  # the open "new terrain" dialog
        self._pending_terrain = None
        self._drag: dict | None = None
        self._drawn_terrain = self.terrain
        self.redraw()

    @staticmethod
    def default_terrain():
        from smartshapes.examples.terrain import fbm_terrain
        from smartshapes.waterfalls import metric_terrain

        return metric_terrain(fbm_terrain((129, 129), cell_size=10.0, seed=0))

    def set_terrain(self, terrain, *, redraw: bool = True) -> None:
        """Use another terrain (a :class:`~smartshapes.waterfalls.TerrainGrid`); the scene is rebuilt.

        Not an edit: the controllers stay as they are (see :meth:`change_terrain` for the editor's
        way, which offers to project, fit or clear them, undoably).
        """
        self._use_terrain(terrain)
        if redraw:
            self._rebuild()

    def _use_terrain(self, terrain) -> None:
        from smartshapes.editor.pages.terrain import terrain_display_mesh

        self.terrain = terrain
        V, F, C = terrain_display_mesh(terrain.hm)
        self._terrain_mesh = (V, F, C)
        self.scene = None

    def read_terrain(self, path) -> Any:
        """The metric terrain of a heightmap file (lat/long grids converted to metres)."""
        from smartshapes.core.io import load_heightmap
        from smartshapes.waterfalls import metric_terrain

        return metric_terrain(load_heightmap(path))

    def change_terrain(self, terrain, how: str | None = None, *, name: str = "") -> str:
        """Use ``terrain`` for the scene; ``how`` says what happens to the controllers.

        ``"project"`` keeps every point's x, y (clamped a cell inside the new terrain) and puts it
        on the new surface; ``"fit"`` scales and centres the network's extent into the new
        terrain first; ``"clear"`` removes every controller. With no controller the terrain just
        changes. ``how=None`` with controllers opens the dialog that asks (and returns
        ``"asked"``). Terrain and controllers change together as one undoable edit; a choice whose
        network cannot be built on the new terrain raises, and nothing changes.
        """
        with self.document.lock:
            net = self.document.state
        if net.controllers and how is None:
            self._ask(terrain, name)
            return "asked"
        if how not in (None, "project", "fit", "clear"):
            raise BadInput(f"a new terrain's controllers can be projected, fitted or cleared, not {how!r}")
        new = self.adapt_network(net, terrain, how or "project")
        if new.controllers:
            from smartshapes.waterfalls import WaterfallScene

            try:
                WaterfallScene(terrain, new)  # the whole pipeline runs on it, or nothing changes
            except BadInput as exc:
                done = {"project": "projected", "fit": "fitted"}.get(how or "project", how)
                others = " or ".join(o for o in ("fit", "clear") if o != how)
                raise EditorError(f"the controllers cannot be {done} onto {name or 'the new terrain'}: {exc}; try {others}") from None
        self.pending, self.pending_points, self.selected = [], {}, None
        what = "clear" if how == "clear" else (how or "keep")
        self.document.do(
            _TerrainChange(self, self.terrain, terrain, new, f"new terrain {name}".strip() + (f" ({what} controllers)" if net.controllers else ""))
        )
        return how or "project"

    def adapt_network(self, net, terrain, how: str):
        """``net``'s controllers on ``terrain``: projected, fitted or cleared (see :meth:`change_terrain`)."""
        from smartshapes.waterfalls import ControllerNetwork

        if how == "clear" or not net.controllers:
            out = ControllerNetwork()
            out.params = net.params
            return out
        xs, ys = terrain.hm.cell_centers()
        lo = np.array([min(xs[1], xs[-2]), min(ys[1], ys[-2])])
        hi = np.array([max(xs[1], xs[-2]), max(ys[1], ys[-2])])
        used = net.used_points()
        P = np.array([net.points[p].xy for p in used])

        def placed(Q: np.ndarray):
            out = net.copy()
            for pid, q in zip(used, np.clip(Q, lo, hi)):
                p = out.points[pid]
                p.xy = np.asarray(q, dtype=np.float64)
                p.z = None
                p.offset = p.offset or 0.0
            return out.project_to_terrain(terrain)

        if how != "fit":
            return placed(P)
        # fit: the network's extent scaled into the valid cells' extent, centred on their centroid;
        # over a terrain with nodata (a basin mask) it shrinks until every controller lies on data
        X, Y = np.meshgrid(xs, ys)
        valid = terrain.valid
        vxy = np.column_stack([X[valid], Y[valid]])
        vlo, vhi = np.maximum(vxy.min(axis=0), lo), np.minimum(vxy.max(axis=0), hi)
        centre_new = vxy.mean(axis=0)
        a, b = P.min(axis=0), P.max(axis=0)
        k0 = float(np.min(0.8 * (vhi - vlo) / np.maximum(b - a, 1e-9)))
        out = None
        for shrink in (1.0, 0.75, 0.56, 0.42, 0.32, 0.24, 0.18):
            out = placed(centre_new + (P - (a + b) / 2) * k0 * shrink)
            try:
                out.validate_on(terrain)
                return out
            except BadInput:
                continue
        return out

    def _ask(self, terrain, name: str) -> None:
        """The "new terrain" dialog: project, fit or clear the controllers, or keep the old terrain."""
        with self.document.lock:
            net = self.document.state
        fits = True
        try:
            net.validate_on(terrain)
        except BadInput:
            fits = False
        self._close_offer()
        self._pending_terrain = (terrain, name)
        modal = self.ui.modal("New terrain")
        with modal:
            self.ui.markdown(
                f"**{escape_markdown(name or 'The new terrain')}** ({terrain.hm.shape[1]} x {terrain.hm.shape[0]} cells of {terrain.cell:.3g} m"
                + (", converted from degrees" if terrain.geographic else "")
                + f"). The scene has {len(net.controllers)} controllers"
                + (", all on the new terrain." if fits else ", some off the new terrain.")
                + " What should happen to them?"
            )
            self.ui.button(
                "Project controllers",
                lambda e: self._answer("project"),
                hint="keep their x, y (clamped inside the terrain) and put them on the new surface",
            )
            self.ui.button("Fit controllers", lambda e: self._answer("fit"), hint="scale and centre the network into the new terrain")
            self.ui.button("Clear controllers", lambda e: self._answer("clear"), hint="start with no controller on the new terrain")
            self.ui.button("Keep the old terrain", lambda e: self._answer(None), hint="change nothing")
        self._offer = modal
        self.ui.report(f"{name or 'new terrain'}: choose what happens to the {len(net.controllers)} controllers (project, fit or clear)")

    def _close_offer(self) -> None:
        if self._offer is not None:
            self._offer.remove()
        self._offer = None

    def _answer(self, how: str | None) -> None:
        pending, self._pending_terrain = self._pending_terrain, None
        self._close_offer()
        if pending is None:
            return
        if how is None:
            self.ui.report("kept the old terrain; nothing changed")
            return
        terrain, name = pending
        self.change_terrain(terrain, how, name=name)
        self.ui.report(
            f"terrain {name}: controllers {'cleared' if how == 'clear' else how + ('ed' if how == 'project' else 'ted')} (Undo brings back the old terrain and controllers)"
        )

    def open_path(self, path) -> None:
        """A scene (.json) replaces the controllers; a heightmap changes the terrain (:meth:`change_terrain`)."""
        from pathlib import Path as _P

        p = _P(path).expanduser()
        if p.suffix.lower() in self.terrain_types:
            self.change_terrain(self.read_terrain(p), name=p.name)
            return
        super().open_path(p)

    def open_bytes(self, name: str, content: bytes) -> None:
        from pathlib import Path as _P
        import tempfile

        if _P(name).suffix.lower() in self.terrain_types:
            with tempfile.TemporaryDirectory(prefix="smartshapes-upload-") as d:
                tmp = _P(d) / _P(name).name
                tmp.write_bytes(content)
                terrain = self.read_terrain(tmp)
            self.change_terrain(terrain, name=name)
            return
        super().open_bytes(name, content)

    def camera(self):
        hm = self.terrain.hm
        x0, x1, y0, y1 = hm.extent
        z = self.terrain.z
        zc = float(np.nanmean(z))
        c = np.array([(x0 + x1) / 2, (y0 + y1) / 2, zc])
        w = max(x1 - x0, y1 - y0)
        pos = c + np.array([0.0, -0.55 * w, 0.95 * w])
        return tuple(pos.tolist()), tuple(c.tolist())

    def load(self, path: Path):
        from smartshapes.waterfalls import load_scene

        net = load_scene(path)
        net.validate_on(self.terrain)
        return net

    # --- the API the widgets call -------------------------------------------------------------
    @property
    def result(self):
        """The last :class:`~smartshapes.waterfalls.SceneResult` (None while the network is empty)."""
        return None if self.scene is None else self.scene.result

    def terrain_hit(self, origin: np.ndarray, direction: np.ndarray) -> np.ndarray | None:
        """World point where a ray meets the terrain (None if it misses)."""
        V, F, _ = self._terrain_mesh
        face, t = ray_triangle_hit(np.asarray(origin, float), np.asarray(direction, float), V, F)
        if face < 0:
            return None
        p = np.asarray(origin, float) + t * np.asarray(direction, float)
        h = float(self.terrain.height(p[None, :2])[0])
        return np.array([p[0], p[1], h if np.isfinite(h) else p[2]])

    def _all_points(self) -> dict[str, np.ndarray]:
        with self.document.lock:
            net = self.document.state
            pts = {pid: p.xy.copy() for pid, p in net.points.items() if pid in set(net.used_points())}
        pts.update(self.pending_points)
        return pts

    def place(self, xy: Any) -> str:
        """Add a control point of the controller being drawn at top-view ``xy`` (metres); returns its id.

        With the magnet on, an existing point within :data:`MAGNET_CELLS` cells is reused. A free
        fall is created as soon as it has its two points.
        """
        xy = np.asarray(xy, dtype=np.float64)[:2]
        if self.kind.value == "select":
            raise EditorError("choose a controller type (contact, free_fall, pool) to place points; 'select' picks existing points")
        if not self.terrain.inside(xy[None])[0] or not np.isfinite(self.terrain.height(xy[None])[0]):
            raise BadInput(f"({xy[0]:.1f}, {xy[1]:.1f}) is off the terrain or over nodata; click on the terrain")
        pid = None
        if self.magnet.value:
            pts = self._all_points()
            if pts:
                ids = list(pts)
                d = np.linalg.norm(np.array([pts[i] for i in ids]) - xy, axis=1)
                k = int(np.argmin(d))
                if d[k] <= MAGNET_CELLS * self.terrain.cell:
                    pid = ids[k]
        if pid is not None and self.pending and self.pending[-1] == pid:
            raise BadInput(f"point {pid} is already the last point of this controller")
        if pid is None:
            with self.document.lock:
                taken = set(self.document.state.points) | set(self.pending_points)
            k = len(taken) + 1
            while f"p{k}" in taken:
                k += 1
            pid = f"p{k}"
            self.pending_points[pid] = xy
        self.pending.append(pid)
        kind = str(self.kind.value)
        if kind == "select":
            raise EditorError("choose a controller type (contact, free_fall, pool) to place points; 'select' picks existing points")
        if kind == "free_fall" and len(self.pending) == 2:
            self.finish()
        else:
            self._draw_pending()
            self.ui.report(
                f"{kind}: {len(self.pending)} point(s) placed"
                + ("; press Finish controller when done" if kind != "free_fall" else "; click the bottom of the fall")
            )
        return pid

    def finish(self) -> str:
        """Make the controller from the points placed (one undoable edit); returns its id."""
        from smartshapes.waterfalls import Controller

        kind = str(self.kind.value)
        need = {"contact": 2, "free_fall": 2, "pool": 3}[kind]
        if len(self.pending) < need:
            raise EditorError(f"a {kind.replace('_', ' ')} needs at least {need} points; {len(self.pending)} placed")
        with self.document.lock:
            net = self.document.copy_state()
        for pid, xy in self.pending_points.items():
            if pid in self.pending:
                net.add_point(pid, xy, offset=0.0)
        cid = net.new_controller_id({"contact": "c", "free_fall": "fall", "pool": "pool"}[kind])
        net.add_controller(Controller(cid, kind, tuple(self.pending)))
        self.pending, self.pending_points = [], {}
        self.document.set_state(net, label=f"add {kind} {cid}")
        self.ui.report(f"added {kind} {cid}")
        return cid

    def cancel(self) -> None:
        """Forget the controller being drawn."""
        self.pending, self.pending_points = [], {}
        self._draw_pending()

    def move(self, pid: str, xy: Any) -> None:
        """Move a control point (top view; it keeps its height offset above the terrain). One edit."""
        with self.document.lock:
            net = self.document.copy_state()
        if pid not in net.points:
            raise BadInput(f"no control point {pid!r}")
        xy = np.asarray(xy, dtype=np.float64)[:2]
        if not self.terrain.inside(xy[None])[0]:
            raise BadInput(f"point {pid} cannot leave the terrain")
        p = net.points[pid]
        if p.z is not None:  # keep its height above the terrain
            h0 = float(self.terrain.height(p.xy[None])[0])
            p.offset, p.z = (p.z - h0 if np.isfinite(h0) else 0.0), None
        p.xy = xy.copy()
        self.document.set_state(net, label=f"move {pid}")

    def project(self) -> None:
        """Project every point on the terrain (one edit)."""
        with self.document.lock:
            net = self.document.state.project_to_terrain(self.terrain)
        self.document.set_state(net, label="project to terrain")

    def example(self) -> None:
        """Replace the network by an example following the terrain's drainage (one edit)."""
        from smartshapes.examples.waterfall_scene import example_network

        net = example_network(self.terrain, seed=0, max_controllers=8, falls=1)
        self.pending, self.pending_points, self.selected = [], {}, None
        self.document.set_state(net, label="example network")

    def _on_example(self, event: ValueEvent) -> None:
        self.example()
        kinds = [c.type for c in self.document.state.controllers.values()]
        self.ui.report(
            f"example network: {kinds.count('contact')} contacts, {kinds.count('free_fall')} falls, {kinds.count('pool')} pools (Undo restores the previous network)"
        )

    def delete_selected(self) -> None:
        """Remove the controllers that use the selected point (one edit)."""
        if self.selected is None:
            raise EditorError("select a control point first (click it)")
        with self.document.lock:
            net = self.document.copy_state()
        gone = [cid for cid, c in net.controllers.items() if self.selected in c.points]
        for cid in gone:
            net.remove_controller(cid)
        self.selected = None
        self.document.set_state(net, label=f"delete {', '.join(gone)}")

    def _selected_point(self) -> str:
        if self.selected is None:
            raise EditorError("select a control point first (pick 'select', then click a point)")
        return self.selected

    def cut_selected(self) -> list[str]:
        """Cut every controller that passes through the selected point (interior point) there; one edit.

        Returns the ids of the new (downstream) controllers. :meth:`ControllerNetwork.cut` does the work.
        """
        pid = self._selected_point()
        with self.document.lock:
            net = self.document.copy_state()
        through = [cid for cid, c in net.controllers.items() if c.is_arc and pid in c.points[1:-1]]
        if not through:
            raise EditorError(f"no contact or fall passes through point {pid} (it must be an interior point, not an end)")
        new = [net.cut(cid, pid)[1] for cid in through]
        self.document.set_state(net, label=f"cut {', '.join(through)} at {pid}")
        self.ui.report(f"cut {', '.join(through)} at {pid}: new {', '.join(new)}")
        return new

    def merge_selected(self) -> str:
        """Merge the contact ending at the selected point with the contact starting there; one edit.

        The point must join exactly one incoming and one outgoing contact (not a branch node);
        :meth:`ControllerNetwork.merge` does the work. Returns the merged controller's id.
        """
        pid = self._selected_point()
        with self.document.lock:
            net = self.document.copy_state()
        ins = [cid for cid, c in net.controllers.items() if c.type == "contact" and c.points[-1] == pid]
        outs = [cid for cid, c in net.controllers.items() if c.type == "contact" and c.points[0] == pid]
        if len(ins) != 1 or len(outs) != 1:
            raise EditorError(f"point {pid} joins {len(ins)} incoming and {len(outs)} outgoing contacts; merging needs exactly one of each")
        a = net.merge(ins[0], outs[0])
        self.document.set_state(net, label=f"merge {outs[0]} into {a}")
        self.ui.report(f"merged {outs[0]} into {a}")
        return a

    def set_strength_selected(self, value: float | None = None) -> str:
        """Set the relative flow strength of the controller the selected point belongs to; one edit.

        The point must lie on exactly one contact or fall after its first point (a point inside
        a branch, or its end), so that the choice is not ambiguous at a junction. ``value``
        defaults to the *Strength* field. Returns the controller's id.
        """
        from dataclasses import replace

        pid = self._selected_point()
        v = float(self.strength.value if value is None else value)
        if not np.isfinite(v) or v <= 0:
            raise EditorError(f"a strength must be a positive number, got {v!r}")
        with self.document.lock:
            net = self.document.copy_state()
        owners = [cid for cid, c in net.controllers.items() if c.is_arc and pid in c.points[1:]]
        if len(owners) != 1:
            raise EditorError(
                f"point {pid} ends or lies on {len(owners)} contacts/falls (a source, or a confluence); select a point inside the branch to weigh"
            )
        cid = owners[0]
        net.controllers[cid] = replace(net.controllers[cid], strength=v)
        self.document.set_state(net, label=f"strength {v:g} on {cid}")
        self.ui.report(f"{cid} now has strength {v:g}")
        return cid

    # --- pipeline ------------------------------------------------------------------------------
    def _rebuild(self) -> None:
        from smartshapes.waterfalls import WaterfallScene

        with self.document.lock:
            net = self.document.copy_state()
        t0 = time.perf_counter()
        if not net.controllers:
            self.scene = None
        elif self.scene is None:
            self.scene = WaterfallScene(self.terrain, net)
        else:
            self.scene.update(net)
        self.last_update_ms = 1000 * (time.perf_counter() - t0)
        self.redraw()

    def _changed(self, event: ChangeEvent) -> None:
        if event.reason != "save":
            try:
                self._rebuild()
            except BadInput as exc:  # e.g. an opened scene with a point off this terrain
                self.scene = None
                self.redraw()
                raise EditorError(f"the scene cannot be built on this terrain: {exc}") from exc
            finally:
                if self._drawn_terrain is not self.terrain:  # the terrain changed (or an undo brought one back)
                    self._drawn_terrain = self.terrain
                    if self.session is not None and self.session.active is self:
                        self.ui.set_camera(*self.camera())

    # --- drawing -------------------------------------------------------------------------------
    def _draw_pending(self) -> None:
        pts = self._all_points()
        node = f"{self.root}/pending"
        self.ui.remove(node)
        if self.pending:
            P = np.array([[*pts[p], float(self.terrain.height(pts[p][None])[0]) + 2 * self.terrain.cell * 0.1] for p in self.pending])
            self.ui.add_point_cloud(node, P, (255, 60, 60), point_size=self.terrain.cell)
        if hasattr(self, "click_hint"):
            self._hint()

    #: the terrain is drawn as tiles x tiles meshes: a point move re-sends only the tiles it carved;
    #: unlit, its colours are hillshaded already (a lit material costs most of a software-rendered frame)
    terrain_tiles = 4

    def redraw(self) -> None:
        """Send every layer of the current scene to the browser."""
        ui, root = self.ui, self.root
        T = self.terrain
        R = self.result
        V, F, C = self._terrain_mesh
        cell = T.cell
        with ui.atomic():
            if R is not None and self.show_carved.value:
                from smartshapes.core.heightmap import Heightmap
                from smartshapes.editor.pages.terrain import terrain_display_mesh

                Vc, Fc, Cc = terrain_display_mesh(Heightmap(R.adaptation.carved, cell_size=T.hm.cell_size, origin=T.hm.origin))
                tiles = ui.add_tiled_mesh(f"{root}/terrain", Vc, Fc, vertex_colors=Cc, tiles=self.terrain_tiles, lit=False)
            else:
                tiles = ui.add_tiled_mesh(f"{root}/terrain", V, F, vertex_colors=C, tiles=self.terrain_tiles, lit=False)
            for node in tiles:  # a point move carves a few tiles: only those travel
                node.on_click(self._on_click)
            drawn: set[str] = set()  # layers sent now; the others are removed (unchanged ones are not resent)
            with self.document.lock:
                net = self.document.state.copy()
            used = net.used_points()
            if used:
                xyz = net.resolve(T) if R is None else {**net.resolve(T), **R.corrected.xyz}
                lift = 0.3 * cell
                if self.show_controllers.value:
                    from smartshapes.waterfalls import cardinal_spline

                    segs, cols = [], []
                    for c in net.controllers.values():
                        P = np.array([xyz[p] for p in c.points])
                        pts, _ = cardinal_spline(P[:, :2], net.params.samples_per_span, tension=net.params.tension, closed=c.type == "pool")
                        z = np.interp(
                            np.linspace(0, len(P) - (0 if c.type == "pool" else 1), len(pts)),
                            np.arange(len(P) + (1 if c.type == "pool" else 0)),
                            np.append(P[:, 2], P[0, 2]) if c.type == "pool" else P[:, 2],
                        )
                        Q = np.column_stack([pts, z + lift])
                        if c.type == "pool":
                            Q = np.vstack([Q, Q[:1]])
                        segs.append(np.stack([Q[:-1], Q[1:]], axis=1))
                        cols.append(np.broadcast_to(np.array(TYPE_RGB[c.type], np.uint8), (len(Q) - 1, 2, 3)))
                    ui.add_line_segments(f"{root}/controllers", np.concatenate(segs), np.concatenate(cols), thickness=3.0)
                    drawn.add("controllers")
                P = np.array([xyz[p] for p in used]) + [0, 0, lift]
                self._point_ids = list(used)
                self._point_xyz = P
                self._draw_points(P)
                drawn.add("points")
                if self.selected in xyz:
                    self._draw_gizmo(xyz[self.selected] + [0, 0, lift])
                    drawn.add("gizmo")
            if R is not None:
                drawn |= self._draw_result(R, cell)
            for name in ("controllers", "graph", "types", "water", "points", "gizmo"):
                if name not in drawn:
                    ui.remove(f"{root}/{name}")
            self._draw_pending()
        self._info()
        self._hint()

    def _draw_points(self, P: np.ndarray) -> None:
        """The control points as one batch of spheres: click to select, drag to move."""
        ico = _icosphere()
        colors = np.array([(255, 160, 0) if p == self.selected else (250, 250, 250) for p in self._point_ids], np.uint8)
        pnode = self.ui.add_batched_meshes(f"{self.root}/points", ico[0] * (0.6 * self.terrain.cell), ico[1], P, colors=colors)
        pnode.on_click(self._on_point_click)
        pnode.on_drag(self._on_point_drag)

    def _draw_gizmo(self, at: np.ndarray) -> None:
        g = self.ui.add_gizmo(f"{self.root}/gizmo", scale=4 * self.terrain.cell, position=at, rotations=False)
        g.on_change(self._on_gizmo)

    def click_action(self, on_point: bool = False) -> str:
        """What a click does now (the hint line): on the terrain, or on a control point."""
        kind = str(self.kind.value).replace("_", " ")
        if on_point:
            if self.pending:
                return f"adds the point to the {kind} being drawn (a junction)"
            return "selects the point (click the selected point again to start a " + (kind if kind != "select" else "contact") + " from it)"
        if kind == "select":
            return "clears the selection"
        if self.pending:
            what = "ends the fall there" if kind == "free fall" else f"adds point {len(self.pending) + 1} of the {kind}"
            return what + ("" if kind == "free fall" else " (Finish controller makes it)")
        return f"starts a {kind} there" + (" (a point within the magnet reach is reused)" if self.magnet.value else "")

    def _hint(self) -> None:
        sel = (
            f" The selected point **{escape_markdown(self.selected)}**: drag it (or its gizmo) to move it; Cut, Merge, Strength and Delete act on it."
            if self.selected
            else ""
        )
        self.click_hint.content = (
            f"**A click on the terrain** {escape_markdown(self.click_action(False))}. **On a point** it {escape_markdown(self.click_action(True))}. "
            f"**Drag a point** to move it.{sel}"
        )

    def _draw_result(self, R, cell: float) -> None:
        from smartshapes.waterfalls.classification import POOL_TYPE
        from smartshapes.waterfalls.export import TYPE_COLORS

        ui, root = self.ui, self.root
        lift = 0.5 * cell
        drawn: set[str] = set()
        if self.show_graph.value and R.graph.arcs:
            drawn.add("graph")
            G = R.graph
            fmax = max(a.flow for a in G.arcs)
            bins = {}
            for a in G.arcs:
                k = int(np.clip(np.ceil(4 * a.flow / fmax), 1, 4))
                p, q = G.nodes[a.origin].xyz, G.nodes[a.end].xyz
                bins.setdefault(k, []).append([p + [0, 0, 3 * lift], q + [0, 0, 3 * lift]])
            for k in range(1, 5):  # only the bins that changed travel; an emptied bin goes
                if k in bins:
                    ui.add_line_segments(f"{root}/graph/flow{k}", np.array(bins[k]), (8, 48, 107), thickness=1.5 * k)
                else:
                    ui.remove(f"{root}/graph/flow{k}")
            N = np.array([n.xyz for n in G.nodes.values()]) + [0, 0, 3 * lift]
            ncol = np.array([NODE_RGB[n.type] for n in G.nodes.values()], np.uint8)
            ui.add_point_cloud(f"{root}/graph/nodes", N, ncol, point_size=1.5 * cell)
        if self.show_types.value:
            segs, cols = [], []
            for a in R.waterfall.arcs.values():
                P = a.xyz + [0, 0, 2 * lift]
                if a.kind == "free_fall":
                    segs.append(np.stack([P[:-1], P[1:]], axis=1))
                    c = (255, 0, 0) if a.implausible[0] else tuple(TYPE_COLORS[a.kappa[0]])
                    cols.append(np.broadcast_to(np.array(c, np.uint8), (len(P) - 1, 2, 3)))
                else:
                    segs.append(np.stack([P[:-1], P[1:]], axis=1))
                    c = np.where(a.implausible[:, None], np.array([255, 0, 0]), TYPE_COLORS[a.kappa])
                    cols.append(np.repeat(c[:, None, :], 2, axis=1).astype(np.uint8))
            if segs:
                ui.add_line_segments(f"{root}/types", np.concatenate(segs), np.concatenate(cols), thickness=4.0)
                drawn.add("types")
        if self.show_water.value and R.mesh.faces.size:
            M = R.mesh
            mode = str(self.water_colour.value)
            if mode == "speed":
                col = _colormap(M.attributes["speed"], 0.0, max(float(M.attributes["speed"].max()), 1e-9))
            elif mode in ("foam", "particles"):
                col = _colormap(M.attributes[mode], 0.0, 1.0)
            else:
                col = TYPE_COLORS[np.clip(M.attributes["type"], 0, POOL_TYPE)]
            node = ui.add_mesh(f"{root}/water", M.vertices + [0, 0, 0.15 * cell], M.faces, vertex_colors=col, side="double")
            node.on_click(self._on_click)
            drawn.add("water")
            S = M.emitters
            if len(S):  # splash emitters at the free-fall ends (4.2.4), white
                ui.add_point_cloud(f"{root}/water/splashes", S.position + [0, 0, 0.5 * cell], (255, 255, 255), point_size=2.0 * cell)
            else:
                ui.remove(f"{root}/water/splashes")
        return drawn

    def _info(self) -> None:
        R = self.result
        with self.document.lock:
            net = self.document.state
            n_ctrl = len(net.controllers)
        if R is None:
            self.last_violations = []
            self.info.content = f"**{n_ctrl} controllers.** Pick a type and click on the terrain to place points."
            self.timing.content = ""
            return
        from smartshapes.waterfalls.complex_object import NETWORK_CHECKS

        self.last_violations = NETWORK_CHECKS.violations(R.as_complex_object())  # the built network as a complex object (3.1)
        ch = R.check()
        kinds = [c.type for c in R.corrected.network.controllers.values()]
        imp = len(ch["implausible"])
        self.info.content = (
            f"**{kinds.count('contact')} contacts, {kinds.count('free_fall')} falls, {kinds.count('pool')} pools**; "
            f"{len(R.graph.nodes)} nodes, {len(R.graph.arcs)} arcs; flow conserved to {ch['conservation']['worst_m3s']:.1g} m3/s  \n"
            + (f"**{imp} implausible segment(s)** (red)  \n" if imp else "")
            + (f"{len(ch['downhill']['lowered_points'])} point(s) lowered to the minimum slope  \n" if ch["downhill"]["lowered_points"] else "")
            + (f"loops removed: {', '.join(escape_markdown(lp['removed']) for lp in ch['loops'])}  \n" if ch["loops"] else "")
            + f"Coherency: {coherency_readout(self.last_violations)}"
        )
        t = R.timings
        win = t.get("window_cells")
        self.timing.content = (
            f"**Last update {self.last_update_ms:.0f} ms**: G {1000 * t['G']:.0f}, W {1000 * t['W']:.0f}, M {1000 * t['M']:.0f}, "
            f"terrain {1000 * t['terrain']:.0f}, speed {1000 * t['speed']:.0f}, maps {1000 * t['maps']:.0f} ms"
            + (f"; {win} cells re-solved" if win is not None else "")
        )

    # --- callbacks -------------------------------------------------------------------------------
    def _on_click(self, event: ClickEvent) -> None:
        p = self.terrain_hit(event.ray_origin, event.ray_direction)
        if p is None:
            self.ui.report("click on the terrain to place a point")
            return
        if self.kind.value == "select":
            if self.selected is not None:
                self.select(None)
                self.ui.report("selection cleared")
            return
        self.place(p[:2])

    def _on_point_click(self, event: ClickEvent) -> None:
        ids = getattr(self, "_point_ids", [])
        if event.instance_index is None or not 0 <= event.instance_index < len(ids):
            return
        self.click_point(ids[event.instance_index])

    def click_point(self, pid: str) -> None:
        """A click on control point ``pid``: while drawing, add it (a junction); else select it, and
        a click on the selected point starts a controller from it."""
        if self.pending or (self.selected == pid and self.kind.value != "select"):
            self.place(self._all_points()[pid])
            return
        self.select(pid)

    def select(self, pid: str | None) -> None:
        """Select a control point (its gizmo appears) or clear the selection."""
        if pid is not None and pid not in self._all_points():
            raise BadInput(f"no control point {pid!r}")
        self.selected = pid
        self.redraw()
        if pid is not None:
            self.ui.report(
                f"selected point {pid}: drag it to move it; click it again to start a {str(self.kind.value).replace('_', ' ') if self.kind.value != 'select' else 'contact'} from it"
            )

    def drag_target(self, client_id: int | None, screen_point: np.ndarray) -> np.ndarray | None:
        """Where the pointer ray through the drag's world point meets the terrain (x, y, z), or None."""
        cam = self.ui.client_camera(client_id) if self.ui.running else None
        if cam is None:
            return None
        d = np.asarray(screen_point, float) - cam.position
        n = float(np.linalg.norm(d))
        return None if n == 0 else self.terrain_hit(cam.position, d / n)

    def _on_point_drag(self, event) -> None:
        ids = getattr(self, "_point_ids", [])
        if event.phase == "start":
            if event.instance_index is None or not 0 <= event.instance_index < len(ids):
                self._drag = None
                return
            pid = ids[event.instance_index]
            self._drag = {"pid": pid, "index": event.instance_index, "xy": None}
            if self.selected != pid:
                self.selected = pid
            return
        drag = self._drag
        if drag is None:
            return
        hit = self.drag_target(event.client_id, event.end_position)
        if hit is not None:
            drag["xy"] = hit[:2]
            if event.phase == "update":  # at the end, the move's redraw draws the points there
                P = self._point_xyz.copy()
                P[drag["index"]] = hit + [0, 0, 0.3 * self.terrain.cell]
                self._draw_points(P)  # same spheres: only the instance positions travel
        if event.phase == "end":
            self._drag = None
            if drag["xy"] is None:
                self.redraw()
                return
            self.move(drag["pid"], drag["xy"])
            self.ui.report(f"moved point {drag['pid']} (Undo puts it back)")

    def _on_gizmo(self, event: GizmoEvent) -> None:
        if event.phase != "end" or self.selected is None:
            return
        self.move(self.selected, event.position[:2])

    def _on_finish(self, event: ValueEvent) -> None:
        self.finish()

    def _on_load_terrain(self, event: ValueEvent) -> None:
        path = str(self.terrain_path.value).strip()
        if not path:
            raise EditorError("type the path of a heightmap in Terrain file first")
        p = self.ui.resolve_path(path, purpose="open")
        terrain = self.read_terrain(p)
        if self.change_terrain(terrain, name=p.name) != "asked":
            self.ui.report(f"terrain {p.name} loaded" + (f" ({terrain.note})" if terrain.geographic else ""))


class _TerrainChange:
    """One undoable edit: the page's terrain and its controller network change together."""

    def __init__(self, page: WaterfallsPage, old_terrain, new_terrain, new_net, label: str):
        self.page, self.old_terrain, self.new_terrain, self.new_net, self.label = page, old_terrain, new_terrain, new_net, label
        self.old_net = None

    def apply(self, net):
        self.old_net = net.copy() if self.old_net is None else self.old_net
        self.page._use_terrain(self.new_terrain)
        return self.new_net.copy()

    def revert(self, net):
        self.page._use_terrain(self.old_terrain)
        return self.old_net.copy()


def _icosphere():
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=1)
    return np.asarray(s.vertices), np.asarray(s.faces)


register_page("waterfalls", WaterfallsPage.title, WaterfallsPage, order=140)
