"""Worldbrush page: paint a world with learned distribution colors (thesis 3.3, Figs. 3.18-3.24).

The world is seen from above: its maps and graphs as one ground image, its elements as one
cloud of flat round points per type (coloured as in :mod:`smartshapes.worldbrush.render`). Every tool
is a mouse drag on the ground:

* **pipette**: drag a rectangle; its color (named in *Color name*) is learned, calibrated and
  added to the palette;
* **paste**: drag a rectangle; the selected color is synthesised in it (with the *Influence*
  margin);
* **brush**: drag a stroke; dabs of *Radius* are painted along it;
* **gradient**: drag a rectangle; slices go from *Color* to *Color B*;
* **stretch**: drag a rectangle; it is stretched along *Axis* by *Amount*;
* **move**: drag a rectangle to select, then drag from anywhere by the displacement wanted.

The **Palette** folder lists the colors and edits them:

* *Blend t* and *Add blended color* interpolate *Color* and *Color B* (1D optimal transport);
* *Rename color* renames the selected *Color* to *Rename to*; *Delete color* removes it (the
  last color cannot be deleted: the tools need one to paint);
* *Palette file* is a path on the server's disk (``palette.json``: in the editor's current
  folder); *Save palette* writes the palette there atomically
  (:func:`smartshapes.worldbrush.io.save_palette`), *Load palette* reads one
  (:func:`~smartshapes.worldbrush.io.load_palette`) and replaces the palette with it -- or, with
  *Merge* ticked, adds its colors (same names replaced). A loaded color without a calibrated
  synthesis model is calibrated as the pipette does, so it can paint at once. A bad file shows
  the loader's error (naming the file) and changes nothing; *Download palette* sends the
  palette's JSON to the browser, named after *Palette file*.

Every edit is one undoable step of the page's document (world and palette together: loading,
merging, renaming and deleting colors included); File > Open reads JSON worlds and point CSVs,
Save writes a JSON world. The page starts on the example world
(:func:`smartshapes.examples.world.village_world`) with an empty strip east of it to paint in, and
three colors learned from it.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smartshapes.editor.adapter import DragEvent, ValueEvent, escape_markdown
from smartshapes.editor.document import ChangeEvent, Document
from smartshapes.editor.pages import Page, register_page, temporary_download
from smartshapes.errors import BadFile, BadInput, EditorError, SmartShapesError

__all__ = ["WorldbrushPage", "WorldbrushState", "TOOLS", "example_state"]

TOOLS = ("brush", "paste", "pipette", "gradient", "stretch", "move")
#: calibration of colors the pipette learns or a palette file brings without a model (fast, as the CLI's)
_CALIBRATION = dict(iterations=8, repeats=1)
DEFAULT_PALETTE_FILE = "palette.json"
#: colour of the last edit's zone outline
ZONE_RGB = (0, 190, 210)
#: most dabs one brush stroke may paint (a radius far smaller than the stroke is refused before any work)
MAX_DABS = 1000


@dataclass
class WorldbrushState:
    """What the page edits: the world, the palette, and the zone of the last edit (highlighted)."""

    world: object
    palette: object
    zone: object | None = None
    selection: tuple[float, float, float, float] | None = None  # the move tool's pending selection
    last_report: dict = field(default_factory=dict)


def _copy(s: WorldbrushState) -> WorldbrushState:
    return WorldbrushState(s.world.copy(), s.palette.copy(), s.zone, s.selection, dict(s.last_report))


def example_state(seed: int = 0) -> WorldbrushState:
    """The example world with an empty strip east of it, and its village / forest / riverbank colors."""
    from smartshapes.examples.world import village_world
    from smartshapes.worldbrush import Palette, pipette, rect_zone

    ex = village_world(seed)
    x0, x1, y0, y1 = ex.extent
    W, H = x1 - x0, y1 - y0
    rng = np.random.default_rng(seed)
    fast = dict(iterations=6, repeats=1)
    vx, vy, vr = 0.25 * W, 0.78 * H, 0.17 * min(W, H) + 10
    colors = [
        pipette(ex, rect_zone(max(0, vx - vr), max(0, vy - vr), min(W, vx + vr), min(H, vy + vr)), "village", types=["house", "tree"]),
        pipette(ex, rect_zone(0.6 * W, 0.0, W, 0.4 * H), "forest", types=["tree"]),
        pipette(ex, rect_zone(0, 0, W, H), "riverbank", types=["rock"], interactions="rock:pcf:rock,rock:gcf:river"),
    ]
    palette = Palette(c.calibrated(rng=rng, **fast) for c in colors)
    world = ex.with_extent((x0, x1 + 0.75 * W, y0, y1))
    return WorldbrushState(world, palette)


def _quantised(radius: float) -> float:
    """``radius`` rounded to a step of 2^(1/8) (9 %): the disc size follows the element density,
    and an edit that changes the count a little keeps the same size, so the browser only gets new
    points, not a new node (issue 18, item 11)."""
    return float(2.0 ** (round(8.0 * math.log2(radius)) / 8.0)) if radius > 0 else radius


def _summary(rep: dict) -> str:
    """One line of a tool report's scalar figures (floats to 3 significant digits)."""
    parts = []
    for k, v in rep.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, str)) or k == "seconds":
            continue
        parts.append(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}")
    return ", ".join(parts)[:200]


def _renamed_to(value: str, before, after: list[str]) -> str:
    """What a dropdown showing ``value`` shows once its options go from ``before`` to ``after``.

    ``value`` is gone: if exactly one name left and one came (a rename, or its undo), the
    dropdown follows the color to its new name; otherwise it shows the first color.
    """
    gone = [n for n in before if n not in after]
    came = [n for n in after if n not in before]
    return came[0] if gone == [value] and len(came) == 1 else after[0]


def _save(state: WorldbrushState, path: Path) -> None:
    from smartshapes.worldbrush.io import save_world

    save_world(state.world, path)


class WorldbrushPage(Page):
    """Learn colors with the pipette and paint them with paste, brush, gradient, stretch and move."""

    name = "worldbrush"
    title = "Worldbrush (paint distributions)"
    file_types = (".json", ".csv")
    download_name = "world.json"

    def build(self) -> None:
        self._seed = 0
        self._stroke: list[np.ndarray] = []
        self._drawn_types: set[str] = set()
        self.document = Document(
            example_state(0), save=_save, encode=lambda s: temporary_download(_save, s, self.download_name), copy=_copy, name="world"
        )
        self.document.on_change(self._changed)
        ui = self.ui
        self.info = ui.markdown("")
        self.tool = ui.dropdown("Paint tool", list(TOOLS), "brush", hint="what a drag on the ground does")
        names = self.document.state.palette.names()
        self.color = ui.dropdown("Color", names, "forest" if "forest" in names else names[0], hint="the color painted (and the gradient's start)")
        self.color_b = ui.dropdown(
            "Color B", names, "village" if "village" in names else names[-1], hint="the gradient's end; the blend's other color"
        )
        self.radius = ui.number("Radius", 20.0, gt=0, step=1.0, hint="brush dab radius (world units, > 0)")
        self.influence = ui.number("Influence", 10.0, min=0.0, step=1.0, hint="paste: width of the influence margin (0 = none)")
        self.slices = ui.number("Slices", 5, min=1, max=100, step=1, hint="gradient: number of slices (1-100)")
        self.axis = ui.dropdown("Axis", ["x", "y"], "x", hint="stretch direction")
        self.amount = ui.number("Amount", 30.0, gt=0, step=1.0, hint="stretch distance (> 0)")
        self.color_name = ui.text("Color name", "my color", hint="name of the color the pipette learns")
        with ui.folder("Palette"):
            self.palette_info = ui.markdown("")
            self.blend = ui.slider("Blend t", 0.0, 1.0, 0.05, 0.5, hint="interpolation between Color (0) and Color B (1)")
            ui.button("Add blended color", self._on_blend, hint="add the interpolated color to the palette (undoable)")
            self.rename_to = ui.text("Rename to", "", hint="the new name of the selected Color")
            ui.button("Rename color", self._on_rename, hint="rename the selected Color to 'Rename to' (undoable)")
            ui.button("Delete color", self._on_delete, hint="remove the selected Color from the palette (undoable)")
            self.palette_file = ui.text(
                "Palette file", DEFAULT_PALETTE_FILE, hint="a palette JSON on the server's disk (relative: the editor's current folder)"
            )
            self.merge = ui.checkbox(
                "Merge", False, hint="Load palette adds the file's colors (same names replaced) instead of replacing the palette"
            )
            ui.button("Save palette", self._on_save_palette, hint="write the palette to 'Palette file' (atomic)")
            ui.button("Load palette", self._on_load_palette, hint="read 'Palette file' into the palette (undoable)")
            ui.button("Download palette", self._on_download_palette, hint="download the palette as JSON")
        self.redraw()

    # --- the tool API the drags call (also used by tests) -----------------------------------------
    @property
    def state(self) -> WorldbrushState:
        return self.document.state

    def _rng(self) -> np.random.Generator:
        self._seed += 1
        return np.random.default_rng(self._seed)

    @staticmethod
    def _color(palette, name: str):
        return palette.get(name)

    def check_stroke(self, stroke: np.ndarray, radius: float) -> int:
        """The number of dabs a brush stroke paints; refuses a radius too small for the stroke
        (more than :data:`MAX_DABS` dabs) before any work."""
        from smartshapes.worldbrush.tools import stroke_dabs

        n = len(stroke_dabs(stroke, radius))
        if n > MAX_DABS:
            length = float(np.linalg.norm(np.diff(np.asarray(stroke, float).reshape(-1, 2), axis=0), axis=1).sum())
            raise BadInput(
                f"Radius {radius:g} would paint {n} dabs along this {length:.0f}-long stroke (at most {MAX_DABS}); use a radius of at least {length / MAX_DABS:.2g}"
            )
        return n

    def apply_tool(self, tool: str, start, end, *, stroke=None) -> dict:
        """Apply ``tool`` to a drag from world point ``start`` to ``end`` (stroke points for the brush)."""
        from smartshapes.worldbrush import brush, gradient, move, paste, pipette, rect_zone, stretch

        if tool not in TOOLS:
            raise BadInput(f"unknown tool {tool!r}; choose one of {', '.join(TOOLS)}")
        a = np.asarray(start, dtype=np.float64).reshape(-1)[:2]
        b = np.asarray(end, dtype=np.float64).reshape(-1)[:2]
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise EditorError("the drag did not hit the ground; drag on the world")
        with self.document.lock:  # the tools make new worlds: compute outside the lock (Undo never waits)
            st = self.state
        world, palette = st.world, st.palette
        rng = self._rng()
        zone = None
        selection = None
        if tool == "brush":
            pts = np.asarray(stroke if stroke is not None and len(stroke) else [a, b], dtype=np.float64).reshape(-1, 2)
            radius = float(self.radius.value)
            self.check_stroke(pts, radius)
            world, rep = brush(world, self._color(st.palette, self.color.value), pts, radius, rng=rng)
            zone = rep.pop("zone")
            label = f"brush {self.color.value} ({sum(d['added'] for d in rep['dabs'])} elements)"
        else:
            if tool != "move" or st.selection is None:
                if abs(a[0] - b[0]) < 1e-9 or abs(a[1] - b[1]) < 1e-9:
                    raise EditorError(f"drag a rectangle for the {tool} tool (the drag had no width or height)")
                rect = rect_zone(a[0], a[1], b[0], b[1])
            if tool == "pipette":
                name = str(self.color_name.value).strip()
                if not name:
                    raise BadInput("type a name for the new color in 'Color name'")
                c = pipette(world, rect, name).calibrated(rng=rng, **_CALIBRATION)
                palette = palette.copy()
                palette.add(c)
                zone, rep, label = rect, {"color": name, "types": c.types}, f"pipette {name}"
            elif tool == "paste":
                world, rep = paste(world, self._color(palette, self.color.value), rect, influence=float(self.influence.value), rng=rng)
                zone, label = rect, f"paste {self.color.value}"
            elif tool == "gradient":
                k = self.slices.value
                if not float(k).is_integer():
                    raise BadInput(f"Slices must be a whole number, got {k}")
                world, rep = gradient(world, self._color(palette, self.color.value), self._color(palette, self.color_b.value), rect, int(k), rng=rng)
                zone, label = rect, f"gradient {self.color.value} -> {self.color_b.value}"
            elif tool == "stretch":
                world, rep = stretch(world, rect, str(self.axis.value), float(self.amount.value), rng=rng)
                zone, label = rect, f"stretch by {float(self.amount.value):g} along {self.axis.value}"
            else:  # move: first drag selects, second drag moves
                if st.selection is None:
                    selection = (rect.rect[0], rect.rect[1], rect.rect[2], rect.rect[3])
                    new = WorldbrushState(world, palette, rect, selection, {"tool": "move", "selected": int(rect.contains(world.xy).sum())})
                    self.document.set_state(new, label="select for move")
                    return new.last_report
                sel = rect_zone(*st.selection)
                # continuous move (Fig. 3.24): the zone follows the drag's path in small steps
                path = np.asarray(stroke, dtype=np.float64).reshape(-1, 2) if stroke is not None and len(stroke) >= 2 else None
                world, rep = move(world, sel, (b - a), path=path, rng=rng)
                x0, y0, x1, y1 = st.selection
                zone, label = (
                    rect_zone(x0 + b[0] - a[0], y0 + b[1] - a[1], x1 + b[0] - a[0], y1 + b[1] - a[1]),
                    f"move ({rep['kept_identity']} kept their identity)",
                )
        rep = {k: v for k, v in rep.items() if k != "zone"}
        self.document.set_state(WorldbrushState(world, palette, zone, selection, rep), label=label)
        return rep

    def add_blend(self, t: float | None = None) -> str:
        """Add ``interpolate(Color, Color B, t)`` to the palette (one undoable edit); returns its name."""
        from smartshapes.worldbrush.interpolation import interpolate_colors

        t = float(self.blend.value if t is None else t)
        a, b = self.color.value, self.color_b.value
        with self.document.lock:
            st = self.state
            c = interpolate_colors(st.palette.get(a), st.palette.get(b), t)
            pal = st.palette.copy()
            pal.add(c)
            new = WorldbrushState(st.world, pal, st.zone, st.selection, {"blend": c.name})
        self.document.set_state(new, label=f"blend {c.name}")
        return c.name

    # --- the palette panel: files, rename, delete (also used by tests) -------------------------------
    def _palette_path(self, path: str | Path | None) -> Path:
        text = str(self.palette_file.value if path is None else path).strip()
        if not text:
            raise EditorError(f"type a palette file path in 'Palette file' first (e.g. {DEFAULT_PALETTE_FILE})")
        return self.ui.resolve_path(text, purpose="open or save")

    def save_palette_file(self, path: str | Path | None = None) -> Path:
        """Write the palette to ``path`` (default: *Palette file*) atomically; returns the absolute path.

        Goes through :func:`smartshapes.worldbrush.io.save_palette` (a ``.json`` name; the folder
        must exist), so a failed save leaves any previous file intact.
        """
        from smartshapes.worldbrush.io import save_palette

        p = self._palette_path(path)
        with self.document.lock:
            save_palette(self.state.palette, p)
        return p.absolute()

    def load_palette_file(self, path: str | Path | None = None, *, merge: bool | None = None) -> dict:
        """Read the palette file at ``path`` (default: *Palette file*) as one undoable edit.

        ``merge`` (default: the *Merge* checkbox) adds the file's colors to the palette, a color
        of the same name being replaced; otherwise the file's palette replaces the current one.
        Colors without a synthesis model are calibrated (as the pipette does). A bad file raises
        the loader's :class:`~smartshapes.errors.BadFile` naming it, and nothing changes.

        Returns
        -------
        dict
            ``path`` (absolute), ``merge``, ``loaded`` (colors read), ``replaced`` (names
            overwritten by a merge), ``calibrated`` (how many were calibrated), ``colors``
            (palette size after the edit).
        """
        from smartshapes.worldbrush import Palette
        from smartshapes.worldbrush.io import load_palette

        p = self._palette_path(path)
        merge = bool(self.merge.value if merge is None else merge)
        loaded = load_palette(p)
        if len(loaded) == 0 and not merge:
            raise BadFile(
                p,
                "holds no colors, and the page needs at least one to paint",
                "choose a palette with colors (or tick Merge, which then adds nothing)",
            )
        rng = self._rng()
        fresh, calibrated = [], 0
        for c in loaded:  # a handful of colors, each calibrated at most once
            if c.model is None:
                try:
                    c = c.calibrated(rng=rng, **_CALIBRATION)
                except (SmartShapesError, ValueError, TypeError, IndexError, ZeroDivisionError) as exc:
                    raise BadFile(p, f"color {c.name!r} cannot be calibrated for painting ({exc})", "learn it again with the pipette") from None
                calibrated += 1
            fresh.append(c)
        with self.document.lock:
            st = self.state
            if merge:
                pal = st.palette.copy()
                replaced = [c.name for c in fresh if c.name in pal]
                for c in fresh:
                    pal.add(c)
            else:
                pal, replaced = Palette(fresh), []
            rep = {
                "path": str(p.absolute()),
                "merge": merge,
                "loaded": len(fresh),
                "replaced": replaced,
                "calibrated": calibrated,
                "colors": len(pal),
            }
            new = WorldbrushState(st.world, pal, st.zone, st.selection, {"palette": p.name, "loaded": len(fresh), "colors": len(pal)})
        self.document.set_state(new, label=f"{'merge' if merge else 'load'} palette {p.name}")
        return rep

    def rename_color(self, new_name: str | None = None, name: str | None = None) -> str:
        """Rename the color ``name`` (default: the selected *Color*) to ``new_name`` (default: *Rename to*).

        One undoable edit; the color keeps its place in the palette and its calibrated model.
        Returns the new name.
        """
        from smartshapes.worldbrush import Palette

        old = str(self.color.value if name is None else name)
        new = str(self.rename_to.value if new_name is None else new_name).strip()
        if not new:
            raise BadInput("type the color's new name in 'Rename to'")
        with self.document.lock:
            st = self.state
            st.palette.get(old)  # the error lists the palette's colors
            if new == old:
                raise BadInput(f"the color is already called {old!r}; type another name in 'Rename to'")
            if new in st.palette:
                raise BadInput(f"the palette already has a color named {new!r}; choose another name or delete that color first")
            pal = Palette(c.renamed(new) if c.name == old else c for c in st.palette)
            state = WorldbrushState(st.world, pal, st.zone, st.selection, {"renamed": old, "to": new})
        self.document.set_state(state, label=f"rename color {old} -> {new}")
        return new

    def delete_color(self, name: str | None = None) -> str:
        """Remove the color ``name`` (default: the selected *Color*) as one undoable edit; returns it."""
        name = str(self.color.value if name is None else name)
        with self.document.lock:
            st = self.state
            st.palette.get(name)
            if len(st.palette) == 1:
                raise EditorError(
                    f"{name!r} is the palette's only color and the tools need one to paint; learn another with the pipette (or load a palette) first"
                )
            pal = st.palette.copy()
            pal.remove(name)
            state = WorldbrushState(st.world, pal, st.zone, st.selection, {"deleted": name})
        self.document.set_state(state, label=f"delete color {name}")
        return name

    def palette_download(self) -> tuple[str, bytes]:
        """``(file name, bytes)`` of the palette JSON: named after *Palette file*, written by ``save_palette``."""
        from smartshapes.worldbrush.io import save_palette

        name = Path(str(self.palette_file.value).strip()).name
        if Path(name).suffix.lower() != ".json":
            name = DEFAULT_PALETTE_FILE
        with self.document.lock:
            return name, temporary_download(save_palette, self.state.palette, name)

    # --- drawing -----------------------------------------------------------------------------------
    def redraw(self) -> None:
        from smartshapes.worldbrush.render import type_color

        with self.document.lock:
            st = self.state
            world = st.world
            img = self._ground_image(world)
            x0, x1, y0, y1 = world.extent
            kinds = [(t, world.xy[world.kind == i]) for i, t in enumerate(world.types)]
            names = st.palette.names()
            counts = world.counts()
            rep = st.last_report
        W, H = x1 - x0, y1 - y0
        self._extent = (x0, x1, y0, y1)
        self.ground = self.ui.add_image(f"{self.root}/ground", img, W, H, position=((x0 + x1) / 2, (y0 + y1) / 2, 0.0))
        self.ground.on_drag(self._on_drag, coalesce=False)  # every pointer position is a stroke point
        lam = max(len(world), 1) / (W * H)
        radius = _quantised(min(0.35 / math.sqrt(lam), 0.02 * max(W, H)))
        drawn = set()
        for i, (t, P) in enumerate(kinds):
            name = f"{self.root}/elements/{i}"
            if len(P) == 0:
                self.ui.remove(name)
                continue
            pos = np.column_stack([P, np.full(len(P), 0.05 * max(W, H) / 100)])
            # one point sprite per element (flat, unlit discs in the render's colours): under
            # software WebGL 10k instanced disc meshes cost ~0.6 s a frame, 10k points next to
            # nothing (issue 18 item 11)
            shade = type_color(i)
            # viser draws a point point_size / tan(fov / 2) pixels across per unit of depth: twice
            # its size in world units, so a disc of this radius is a point of size `radius`
            self.ui.add_point_cloud(name, pos, shade, point_size=radius, shape="circle", shading="flat")
            drawn.add(name)
        for name in self._drawn_types - drawn:
            self.ui.remove(name)
        self._drawn_types = drawn
        self.ui.remove(f"{self.root}/stroke")
        self._draw_zone(st.zone, 0.05 * max(W, H) / 100)
        for w in (self.color, self.color_b):
            keep = w.value if w.value in names else _renamed_to(w.value, w.options, names)
            w.options = names
            w.value = keep
        legend = ", ".join(f"{t} {counts[t]}" for t in world.types)
        sel = " A move selection is active: drag by the displacement." if st.selection is not None else ""
        last = ""
        if rep:
            last = "  \nLast edit: " + escape_markdown(_summary(rep))
        self.info.content = f"**{len(world)} elements** ({escape_markdown(legend)}) in {W:g} x {H:g}.{sel}{last}"
        self.palette_info.content = f"**{len(names)} color{'s' if len(names) != 1 else ''}:** " + escape_markdown(", ".join(names))

    def _ground_image(self, world) -> np.ndarray:
        """The ground picture (maps and graphs, no elements), drawn again only when they changed.

        An edit of the elements (paste, brush...) leaves maps, graphs and extent alone, and drawing
        the picture is most of a redraw (0.23 of 0.24 s after a paste into 10k elements): its key
        is a digest of what it shows (issue 18, item 11)."""
        from smartshapes.worldbrush.render import render_world

        width = int(min(1024, max(256, 4 * (world.extent[1] - world.extent[0]))))
        h = hashlib.blake2b(digest_size=16)
        h.update(repr((tuple(float(v) for v in world.extent), width)).encode())
        for name, hm in world.maps.items():
            data = np.ascontiguousarray(np.asarray(hm.z, dtype=np.float64))
            h.update(repr((name, data.shape, data.dtype.str, np.asarray(hm.origin).tolist(), np.asarray(hm.cell_size).tolist())).encode())
            h.update(data.data)
        for g in world.graphs:
            pts = np.ascontiguousarray(g.points, dtype=np.float64)
            h.update(repr((g.type, bool(g.closed), pts.shape)).encode())
            h.update(pts.data)
        key = h.hexdigest()
        cached = getattr(self, "_ground_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        img = render_world(world, width=width, show_elements=False)
        self._ground_cache = (key, img)
        return img

    def _draw_zone(self, zone, z: float) -> None:
        """The outline of the last edit's zone (pipette, paste, brush, gradient, stretch, move), in
        world coordinates, as 3-pixel cyan lines above the ground (not in the ground image, where
        a 1-pixel line vanishes when the view shrinks it)."""
        name = f"{self.root}/zone"
        if zone is None or zone.is_empty:
            self.ui.remove(name)
            return
        segs = []
        bnd = zone.geometry.boundary
        for line in getattr(bnd, "geoms", [bnd]):
            P = np.asarray(line.coords, dtype=np.float64)[:, :2]
            if len(P) >= 2:
                Q = np.column_stack([P, np.full(len(P), 2.0 * z)])
                segs.append(np.stack([Q[:-1], Q[1:]], axis=1))
        if not segs:
            self.ui.remove(name)
            return
        self.ui.add_line_segments(name, np.concatenate(segs), ZONE_RGB, thickness=3.0)

    def camera(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        x0, x1, y0, y1 = getattr(self, "_extent", (0.0, 1.0, 0.0, 1.0))
        # top-down, the world a little left of centre so the GUI panel (right) does not hide it
        cx, cy = (x0 + x1) / 2 + 0.12 * (x1 - x0), (y0 + y1) / 2
        d = 0.9 * max(x1 - x0, 1.6 * (y1 - y0))
        return (cx, cy - 1e-3 * d, d), (cx, cy, 0.0)

    def ground_point(self, end_position, client_id=None) -> np.ndarray:
        """Where the pointer ray through ``end_position`` meets the ground z = 0 (world x, y)."""
        p = np.asarray(end_position, dtype=np.float64)
        cam = self.ui.client_camera(client_id) if self.ui.running else None
        if cam is None:
            return p[:2]
        o = cam.position
        d = p - o
        if abs(d[2]) < 1e-12:
            return p[:2]
        g = o + (-o[2] / d[2]) * d
        return g[:2]

    def load(self, path: Path) -> WorldbrushState:
        from smartshapes.worldbrush.io import load_world

        world = load_world(path)
        pal = self.document.state.palette if self.document is not None else None
        return WorldbrushState(world, pal.copy() if pal is not None else example_state().palette)

    # --- callbacks ---------------------------------------------------------------------------------
    def _on_drag(self, event: DragEvent) -> None:
        p = self.ground_point(event.end_position, event.client_id)
        if event.phase == "start":
            self._stroke = [self.ground_point(event.start_position, event.client_id), p]
            return
        if not self._stroke:
            return
        self._stroke.append(p)
        if event.phase == "update":
            if self.tool.value == "brush" and len(self._stroke) >= 2:
                S = np.array(self._stroke)
                segs = np.stack([np.column_stack([S[:-1], np.full(len(S) - 1, 0.5)]), np.column_stack([S[1:], np.full(len(S) - 1, 0.5)])], axis=1)
                self.ui.add_line_segments(f"{self.root}/stroke", segs, (0, 190, 210), thickness=3.0)
            return
        stroke, self._stroke = np.array(self._stroke), []
        rep = self.apply_tool(str(self.tool.value), stroke[0], stroke[-1], stroke=stroke)
        self.last_stroke = stroke
        self.ui.report(f"{self.tool.value}: {_summary(rep)}")

    def _on_blend(self, event: ValueEvent) -> None:
        name = self.add_blend()
        self.ui.report(f"added the blended color {name!r} to the palette (Undo removes it)")

    def _on_rename(self, event: ValueEvent) -> None:
        old = str(self.color.value)
        new = self.rename_color()
        self.ui.report(f"renamed the color {old!r} to {new!r} (Undo renames it back)")

    def _on_delete(self, event: ValueEvent) -> None:
        name = self.delete_color()
        self.ui.report(f"deleted the color {name!r} (Undo brings it back)")

    def _on_save_palette(self, event: ValueEvent) -> None:
        with self.document.lock:  # the count is the one written
            target = self.save_palette_file()
            n = len(self.state.palette)
        self.ui.report(f"saved the palette ({n} color{'s' if n != 1 else ''}) to {target}")

    def _on_load_palette(self, event: ValueEvent) -> None:
        rep = self.load_palette_file()
        n, k = rep["loaded"], rep["colors"]
        what = f"{n} color{'s' if n != 1 else ''}"
        if rep["merge"]:
            text = f"merged {what} from {rep['path']} ({len(rep['replaced'])} replaced); the palette has {k}"
        else:
            text = f"loaded {what} from {rep['path']}, replacing the palette"
        if rep["calibrated"]:
            text += f"; calibrated {rep['calibrated']} that had no synthesis model"
        self.ui.report(text + " (Undo restores the previous palette)")

    def _on_download_palette(self, event: ValueEvent) -> None:
        with self.document.lock:
            name, data = self.palette_download()
            n = len(self.state.palette)
        self.ui.send_download(name, data, client_id=event.client_id)
        self.ui.report(f"sent {name} ({n} color{'s' if n != 1 else ''}, {len(data) / 1024:.0f} kB)")

    def _changed(self, event: ChangeEvent) -> None:
        if event.reason != "save":
            self.redraw()


register_page("worldbrush", WorldbrushPage.title, WorldbrushPage, order=100)
