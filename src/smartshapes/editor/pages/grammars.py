"""Deformation grammars page: sculpt complex objects that stay coherent (thesis 3.4).

The object (a tree, a house, a forest, a village, a flock or a whole scene, see
:mod:`smartshapes.grammars.library`) is drawn as coloured meshes
(:func:`smartshapes.grammars.render.object_meshes_with_owners`). A drag on it is a sequence of
edits of the chosen tool -- each pointer move ``delta`` becomes one raw deformation around the
pointer (:func:`smartshapes.grammars.tools.tool_deformation`) that the object's grammar
interprets (:func:`smartshapes.grammars.deform`), live; releasing the mouse makes the whole drag
one undoable edit. With *Local edit* on, the drag edits only the element it grabbed (a branch, a
wall, a tree of the forest, a bird...), through the bilateral rules; *Persistent* tags what a
local edit touched, so later global edits keep it (3.4.3.5). *Naive* applies the same edits with
no grammar, for comparison (Fig. 3.4). Every rule of the grammar has an on/off checkbox
(3.4.4.2); the readout shows the faithfulness of the last edit (3.4.5.3) and the coherency
violations of the result. A click selects an element and shows its parameters.
"""

from __future__ import annotations

import numbers
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.core.element import Element
from smartshapes.editor.adapter import ClickEvent, DragEvent, ValueEvent, escape_markdown
from smartshapes.editor.document import ChangeEvent, Document
from smartshapes.editor.pages import Page, coherency_readout, ray_triangle_hit, register_page, temporary_download
from smartshapes.errors import BadFile, BadInput

__all__ = ["GrammarsPage", "PAINTS"]

#: paint colours of the colour tool (RGB in [0, 1])
PAINTS = {"autumn red": (0.80, 0.22, 0.10), "golden": (0.90, 0.70, 0.15), "blue": (0.20, 0.35, 0.85), "spring green": (0.45, 0.78, 0.25)}
KINDS = ("tree", "house", "forest", "houses", "flock", "scene")
#: default sizes of new objects in the editor (kept small enough to redraw at every drag event)
SIZES = {"tree": 121, "house": 2, "forest": 300, "houses": 12, "flock": 200, "scene": 300}


def _encode(root: Element) -> bytes:
    return root.to_json(indent=None).encode("utf-8")


def _vertex_colours(V: np.ndarray, F: np.ndarray, C: np.ndarray) -> np.ndarray:
    out = np.zeros((len(V), 3), dtype=np.uint8)
    out[F.ravel()] = np.repeat(C, 3, axis=0)
    return out


class GrammarsPage(Page):
    """Sculpt a library object with its deformation grammar (or naively), rule by rule."""

    name = "grammars"
    title = "Deformation grammars"
    file_types = (".json",)
    download_name = "object.json"

    def build(self) -> None:
        from smartshapes.grammars.tools import TOOLS

        self.grammar = None
        self.grammar_name = ""
        self.selected: str | None = None
        self._mesh: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._ids: list[str] = []
        self._drag: dict[str, Any] | None = None
        self._rule_widgets: list[Any] = []
        self.last_faithfulness = None
        self.last_violations: list = []
        self.document = Document(self.make(KINDS[0], 0), encode=_encode, copy=Element.copy, name="object")
        self.document.on_change(self._changed)
        self.info = self.ui.markdown("")
        self.kind = self.ui.dropdown("Object", KINDS, KINDS[0], hint="the kind of complex object a new object is")
        self.seed = self.ui.number("Object seed", 0, min=0, step=1, hint="seed of the procedural generator")
        self.ui.button("New object", self._on_new, hint="replace the object by a new one of the chosen kind (undoable)")
        self.tool = self.ui.dropdown(
            "Drag tool", TOOLS, "sculpt", hint="what a drag does: sculpt brush, affine, translate, scale, radius brush, paint"
        )
        self.radius = self.ui.slider("Brush radius", 0.2, 40.0, 0.1, 2.0, hint="falloff radius of the sculpt, radius and paint brushes (m)")
        self.paint = self.ui.dropdown("Paint colour", tuple(PAINTS), "autumn red", hint="colour of the paint tool")
        self.local = self.ui.checkbox("Local edit", False, hint="a drag edits only the element it starts on (bilateral rules keep the rest coherent)")
        self.persistent = self.ui.checkbox("Persistent", False, hint="tag locally edited elements persistent: global edits keep their shape")
        self.naive = self.ui.checkbox("Naive (no grammar)", False, hint="apply edits to each element on its own, as a classical deformer would")
        self.readout = self.ui.markdown("")
        self.selection_info = self.ui.markdown("Click an element to select it.")
        self.ui.button("Export GLB", self._on_export, hint="download the object's meshes as GLB")
        self.rules_folder = self.ui.folder("Rules", expanded=False)
        self.redraw()

    # --- the tool API the widgets call (tests use it directly) ---------------------------------------
    @staticmethod
    def make(kind: str, seed: int) -> Element:
        """A new editor-sized object of ``kind``."""
        from smartshapes.grammars.tools import new_object

        if kind not in KINDS:
            raise BadInput(f"unknown object kind {kind!r}; choose one of {', '.join(KINDS)}")
        return new_object(kind, seed=int(seed), size=SIZES[kind])

    def new_object(self, kind: str, seed: Any = 0) -> Element:
        """Replace the object by a new ``kind`` grown from ``seed`` (one undoable edit)."""
        if isinstance(seed, bool) or not isinstance(seed, numbers.Real) or not float(seed).is_integer() or seed < 0:
            raise BadInput(f"Object seed must be a whole number >= 0, got {seed!r}")
        return self.document.set_state(self.make(kind, int(seed)), label=f"new {kind} (seed {int(seed)})")

    def ensure_grammar(self, root: Element) -> None:
        """Use the grammar made for ``root`` (a fresh one, with its own rule switches, when it changes)."""
        from smartshapes.grammars import get_grammar, grammar_for

        name = grammar_for(root)
        if name == self.grammar_name and self.grammar is not None:
            return
        g = get_grammar(name)
        g.validate(root)
        self.grammar, self.grammar_name = g, name
        for w in self._rule_widgets:
            w.remove()
        self._rule_widgets = []
        with self.rules_folder:
            for rname in g.rule_names():
                rule = g.get_rule(rname)
                cb = self.ui.checkbox(rname, g.is_enabled(rname), hint=(rule.doc.splitlines()[0] if rule.doc else rname)[:200])
                cb.on_change(lambda e, n=rname: self.set_rule(n, bool(e.value)))
                self._rule_widgets.append(cb)

    def set_rule(self, name: str, on: bool) -> None:
        """Switch a rule of the current grammar on or off (3.4.4.2)."""
        if self.grammar is None:
            raise BadInput("no grammar yet")
        self.grammar.set_enabled(name, on)
        self.ui.report(f"rule {name} {'on' if on else 'off'}")

    def tool_deformation(self, tool: str, at: Any, by: Any):
        """The raw deformation of ``tool`` for a pointer move ``by`` at ``at`` (brush radius from the slider)."""
        from smartshapes.grammars.tools import TOOLS, tool_deformation

        if tool not in TOOLS:
            raise BadInput(f"unknown tool {tool!r}; choose one of {', '.join(TOOLS)}")
        r = float(self.radius.value)
        if not np.isfinite(r) or r <= 0:
            raise BadInput(f"Brush radius must be > 0, got {r!r}")
        by = np.asarray(by, dtype=np.float64).reshape(3)
        if tool == "scale":
            by = np.clip(1.0 + by / r, 0.2, 5.0)
        elif tool == "color":
            by = np.asarray(PAINTS.get(str(self.paint.value), PAINTS["autumn red"]))
        return tool_deformation(tool, at, by, r)

    def apply(self, state: Element, d, *, element: str | None = None, inplace: bool = False) -> Element:
        """Interpret ``d`` on ``state`` with the grammar (or naively); updates the faithfulness readout."""
        from smartshapes.grammars import deform, naive_deform

        self.ensure_grammar(state)
        if self.naive.value:
            self.last_faithfulness = None
            return naive_deform(self.grammar, state, d, element=element, inplace=inplace)
        res = deform(self.grammar, state, d, element=element, persistent=bool(self.persistent.value) and element is not None, inplace=inplace)
        self.last_faithfulness = res.faithfulness
        return res.root

    def edit(self, tool: str, at: Any, by: Any, *, element: str | None = None) -> Element:
        """One undoable edit of ``tool`` (as the CLI's ``deform``)."""
        with self.document.lock:
            state = self.document.state
            new = self.apply(state, self.tool_deformation(tool, at, by), element=element)
        return self.document.set_state(new, label=f"{tool}{' on ' + element if element else ''}")

    def toggle_persistent(self, element_id: str) -> bool:
        """Flip the persistent tag of an element (one undoable edit); returns the new tag."""
        with self.document.lock:
            new = self.document.copy_state()
            e = new.find(element_id)
            e.persistent = not e.persistent
            tag = e.persistent
        self.document.set_state(new, label=f"{'tag' if tag else 'untag'} {element_id} persistent")
        return tag

    def pick(self, origin: np.ndarray, direction: np.ndarray) -> str | None:
        """Id of the element the ray ``origin + t direction`` hits first, or None."""
        best, best_t = None, np.inf
        for V, F, _, O in self._mesh.values():
            face, t = ray_triangle_hit(origin, direction, V, F)
            if face >= 0 and t < best_t:
                best, best_t = self._ids[O[face]], t
        return best

    def nearest(self, point: np.ndarray) -> str | None:
        """Id of the element whose drawn faces pass nearest to ``point`` (where a drag grabbed)."""
        best, best_d = None, np.inf
        p = np.asarray(point, dtype=np.float64)
        for V, F, _, O in self._mesh.values():
            c = V[F].mean(axis=1)
            d = np.einsum("ij,ij->i", c - p, c - p)
            i = int(np.argmin(d))
            if d[i] < best_d:
                best, best_d = self._ids[O[i]], float(d[i])
        return best

    def select(self, element_id: str | None, *, announce: bool = True) -> None:
        """Select an element by id (None clears) and show its parameters."""
        self.selected = None
        if element_id is None:
            self.selection_info.content = "Click an element to select it."
            return
        with self.document.lock:
            e = self.document.state.find(element_id)
            lines = [f"**Selected** `{escape_markdown(e.id)}` ({escape_markdown(e.type)}){' persistent' if e.persistent else ''}"]
            for k, v in sorted(e.params.items()):
                if isinstance(v, np.ndarray) and v.size > 6:
                    continue
                val = np.round(v, 3).tolist() if isinstance(v, np.ndarray) else (round(v, 3) if isinstance(v, float) else v)
                lines.append(f"{escape_markdown(k)}: {escape_markdown(str(val))}")
        self.selected = element_id
        self.selection_info.content = "  \n".join(lines)
        if announce:
            self.ui.report(f"selected {e.type} {element_id}")

    # --- drawing -------------------------------------------------------------------------------
    def draw(self, root: Element) -> None:
        """Send the object's meshes (one node per part)."""
        from smartshapes.grammars.render import object_meshes_with_owners

        parts, ids = object_meshes_with_owners(root)
        self._mesh, self._ids = parts, ids
        self._drawn = root
        with self.ui.atomic():
            for name, (V, F, C, _) in parts.items():
                node = self.ui.add_mesh(f"{self.root}/object/{name}", V, F, vertex_colors=_vertex_colours(V, F, C), flat_shading=True)
                node.on_click(self._on_click)
                node.on_drag(self._on_drag)
            for name in ("bark", "foliage", "walls", "windows", "roofs", "birds"):
                if name not in parts:
                    self.ui.remove(f"{self.root}/object/{name}")

    def redraw(self, *, checks: bool = True) -> None:
        """Draw the document's object and refresh the readouts.

        ``checks=False`` leaves the coherency checks to :meth:`check` (the end of a drag: the view
        answers first, the readout follows).
        """
        with self.document.lock:
            root = self.document.state
            self.ensure_grammar(root)
            if not (self._quick and root is self._drawn):  # the end of a drag drew this very state already
                self.draw(root)
            if checks:
                self.last_violations = self.grammar.checks.violations(root)
            n = len(root)
            counts: dict[str, int] = {}
            for e in root.preorder():
                counts[e.type] = counts.get(e.type, 0) + 1
            keep = self.selected if self.selected is not None and any(e.id == self.selected for e in root.preorder()) else None
        source = escape_markdown(str(self.document.path)) if self.document.path else "generated"
        kinds = ", ".join(f"{v} {k}" for k, v in counts.items())
        self.info.content = f"**{root.type}** ({source}): {n} elements ({escape_markdown(kinds)}), grammar **{self.grammar_name}**."
        self._readout(checking=not checks)
        self.select(keep, announce=False)

    def check(self, label: str = "") -> list:
        """Run the coherency checks on the current object, show them (and say so for ``label``)."""
        with self.document.lock:
            root = self.document.state
        self.last_violations = self.grammar.checks.violations(root)
        self._readout()
        if label:
            self.ui.report(f"{label}: {len(self.last_violations)} coherency violations")
        return self.last_violations

    def _readout(self, *, checking: bool = False) -> None:
        v = self.last_violations
        coh = coherency_readout(v)
        if checking:
            coh = "checking..."
        fa = self.last_faithfulness
        fa_txt = (
            "n/a (naive or no edit yet)"
            if fa is None
            else escape_markdown(
                f"rms {fa.rms:.3g}, max {fa.max:.3g} ({fa.quantity}), relative {fa.relative:.3g}, {fa.inserted} inserted, {fa.removed} removed"
            )
        )
        self.readout.content = f"Coherency: {coh}  \nFaithfulness of the last edit: {fa_txt}"

    def camera(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        if not self._mesh:
            return super().camera()
        V = np.concatenate([p[0] for p in self._mesh.values()])
        lo, hi = V.min(axis=0), V.max(axis=0)
        centre = (lo + hi) / 2
        size = float(np.linalg.norm(hi - lo))
        pos = centre + size * np.array([0.6, -0.6, 0.35])
        return tuple(pos.tolist()), tuple(centre.tolist())  # type: ignore[return-value]

    def load(self, path: Path) -> Element:
        """An element-JSON object of a library kind (checked against its grammar)."""
        from smartshapes.grammars import get_grammar, grammar_for, load_object

        root = load_object(path)
        try:
            get_grammar(grammar_for(root)).validate(root, where=str(path))
        except BadInput as exc:
            raise BadFile(path, str(exc).split(": ", 1)[-1], "open a tree, house, forest, village, flock or scene object") from None
        return root

    # --- callbacks ---------------------------------------------------------------------------------
    def _on_new(self, event: ValueEvent) -> None:
        self.new_object(str(self.kind.value), self.seed.value)
        self.ui.set_camera(*self.camera())
        self.ui.report(f"new {self.kind.value} (Undo brings the previous object back)")

    def _on_export(self, event: ValueEvent) -> None:
        from smartshapes.grammars.render import export_object

        with self.document.lock:
            data = temporary_download(export_object, self.document.state, "object.glb")
        self.ui.send_download("object.glb", data, client_id=event.client_id)
        self.ui.report(f"sent object.glb ({len(data)} bytes)")

    def _on_click(self, event: ClickEvent) -> None:
        hit = self.pick(event.ray_origin, event.ray_direction)
        if hit is None:
            self.ui.report("nothing under the pointer; click on the object")
            return
        self.select(hit)

    def _on_drag(self, event: DragEvent) -> None:
        p = np.asarray(event.end_position, dtype=np.float64)
        if event.phase == "start":
            with self.document.lock:
                work = self.document.copy_state()
            target = self.nearest(event.start_position) if self.local.value else None
            self._drag = {
                "work": work,
                "last": np.asarray(event.start_position, dtype=np.float64),
                "target": target,
                "edits": 0,
                "tool": str(self.tool.value),
            }
            if target is not None:
                self.select(target, announce=False)
        drag = self._drag
        if drag is None:
            return
        delta = p - drag["last"]
        if float(np.linalg.norm(delta)) > 1e-9 or (drag["tool"] == "color" and event.phase != "start"):
            d = self.tool_deformation(drag["tool"], drag["last"], delta)
            target = drag["target"] if drag["target"] is not None and any(e.id == drag["target"] for e in drag["work"].preorder()) else None
            drag["work"] = self.apply(drag["work"], d, element=target, inplace=True)
            drag["last"] = p
            drag["edits"] += 1
            self.draw(drag["work"])
        if event.phase == "end":
            self._drag = None
            if drag["edits"]:
                label = f"{drag['tool']} drag" + (f" on {drag['target']}" if drag["target"] else "")
                self._quick = True  # the view answers now; the coherency checks follow as their own job
                try:
                    self.document.set_state(drag["work"], label=label)
                finally:
                    self._quick = False
                self.ui.report(f"{label} done (checking coherency)")
                self.ui.run(self.check, label, label=f"check the {label}")
            else:
                self.redraw()

    _quick = False
    _drawn: Element | None = None  #: the object last sent to the browser (identity)

    def _changed(self, event: ChangeEvent) -> None:
        if event.reason != "save":
            self.redraw(checks=not self._quick)


register_page("grammars", GrammarsPage.title, GrammarsPage, order=100)
