"""Tree page: the example L-system tree as a complex object (thesis 3.1.1.2, Fig. 3.3).

Shows :func:`smartshapes.objects.tree.lsystem_tree` as one mesh (:func:`tree_mesh`, one
cylinder per branch). Clicking a branch selects it: the click ray is intersected with the
mesh's triangles in Python and the face's branch (``tree_mesh`` keeps ``branch_ids`` and
``faces_per_branch``) is shown with its parameters. "Regenerate" grows a new tree from the
"Grow seed" as one undoable edit; the tree saves and opens as element JSON
(:meth:`Element.to_json`).
"""

from __future__ import annotations

import numbers
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.core.element import Element
from smartshapes.editor.adapter import ClickEvent, ValueEvent, escape_markdown
from smartshapes.editor.document import ChangeEvent, Document
from smartshapes.editor.pages import Page, ray_triangle_hit, register_page
from smartshapes.errors import BadFile, BadInput

__all__ = ["TreePage"]

BARK = (120, 86, 56)
SELECTED = (255, 140, 0)


def _encode(tree: Element) -> bytes:
    return tree.to_json().encode("utf-8")


class TreePage(Page):
    """The example tree: select branches, regenerate from a seed (undoable), open/save JSON."""

    name = "tree"
    title = "Tree (complex object)"
    file_types = (".json",)
    download_name = "tree.json"

    def build(self) -> None:
        self.selected: str | None = None
        self._mesh: tuple[np.ndarray, np.ndarray, list[str], int] | None = None
        self.document = Document(self.grow(0), encode=_encode, copy=Element.copy, name="tree")
        self.document.on_change(self._changed)
        self.info = self.ui.markdown("")
        self.seed = self.ui.number("Grow seed", 0, min=0, step=1, hint="seed of the L-system's random angles and lengths")
        self.ui.button("Regenerate", self._on_regenerate, hint="grow a new tree from the seed (undoable)")
        self.selection_info = self.ui.markdown("Click a branch to select it.")
        self.redraw()

    # --- the tool API the widgets call -----------------------------------------------------------
    @staticmethod
    def grow(seed: int) -> Element:
        """The example tree for ``seed``; the seed is kept in the root's params."""
        from smartshapes.objects.tree import lsystem_tree

        tree = lsystem_tree(seed=seed)
        tree.params["seed"] = int(seed)
        return tree

    def regenerate(self, seed: Any) -> Element:
        """Replace the tree by the one grown from ``seed`` (one undoable edit)."""
        if isinstance(seed, bool) or not isinstance(seed, numbers.Real) or not float(seed).is_integer() or seed < 0:
            raise BadInput(f"Grow seed must be a whole number >= 0, got {seed!r}")
        seed = int(seed)
        return self.document.set_state(self.grow(seed), label=f"regenerate tree (seed {seed})")

    def pick(self, origin: np.ndarray, direction: np.ndarray) -> str | None:
        """Id of the branch the ray ``origin + t direction`` hits first, or None."""
        if self._mesh is None:
            return None
        V, F, ids, per_branch = self._mesh
        face, _ = ray_triangle_hit(origin, direction, V, F)
        return None if face < 0 else ids[face // per_branch]

    def select(self, branch_id: str | None, *, announce: bool = True) -> None:
        """Select a branch by id (None clears the selection) and show its parameters.

        ``announce`` also says so in the status line (not when a redraw keeps the selection).
        """
        branch = None
        if branch_id is not None:
            with self.document.lock:
                branch = self.document.state.find(branch_id)  # BadInput for an unknown id
                if branch.type != "branch":
                    raise BadInput(f"{branch_id} is a {branch.type}, not a branch")
                start, end = (np.array(branch.params[k], dtype=np.float64) for k in ("start", "end"))
                radius = float(branch.params["radius"])
                depth, n_children = branch.depth - 1, len(branch.children)  # the trunk is depth 0
        self.ui.remove(f"{self.root}/selected")
        self.selected = branch_id
        if branch is None:
            self.selection_info.content = "Click a branch to select it."
            return
        from smartshapes.objects.tree import tree_mesh

        halo = Element("tree", children=[Element("branch", {"start": start, "end": end, "radius": radius * 1.25})])
        mesh = tree_mesh(halo, sides=12)
        node = self.ui.add_mesh(f"{self.root}/selected", mesh.vertices, mesh.faces, color=SELECTED)
        node.on_click(self._on_click)
        length = float(np.linalg.norm(end - start))
        self.selection_info.content = (
            f"**Selected branch** `{branch_id}`  \n"
            f"depth {depth}, length {length:.3f} m, radius {radius:.4f} m, {n_children} sub-branches  \n"
            f"start {np.round(start, 3).tolist()}  \nend {np.round(end, 3).tolist()}"
        )
        if announce:
            self.ui.report(f"selected branch {branch_id}")

    def redraw(self) -> None:
        """Send the current tree's mesh; keep the selection if that branch still exists."""
        from smartshapes.objects.tree import tree_mesh

        with self.document.lock:
            tree = self.document.state
            mesh = tree_mesh(tree)
            n_branches = len(mesh.metadata["branch_ids"])
            seed = tree.params.get("seed")
            keep = self.selected if self.selected is not None and any(e.id == self.selected for e in tree.preorder()) else None
        self._mesh = (np.asarray(mesh.vertices), np.asarray(mesh.faces), list(mesh.metadata["branch_ids"]), int(mesh.metadata["faces_per_branch"]))
        node = self.ui.add_mesh(f"{self.root}/mesh", mesh.vertices, mesh.faces, color=BARK)
        node.on_click(self._on_click)
        if isinstance(seed, numbers.Integral):
            self.seed.value = int(seed)
        source = escape_markdown(str(self.document.path)) if self.document.path else ("seed " + str(seed) if seed is not None else "uploaded")
        self.info.content = f"**{n_branches} branches** ({source}). Click a branch to select it."
        self.select(keep, announce=False)

    def camera(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        if self._mesh is None:
            return super().camera()
        V = self._mesh[0]
        lo, hi = V.min(axis=0), V.max(axis=0)
        centre = (lo + hi) / 2
        size = float(np.linalg.norm(hi - lo))
        position = centre + size * np.array([0.85, -0.85, 0.25])
        return tuple(position.tolist()), tuple(centre.tolist())  # type: ignore[return-value]

    def load(self, path: Path) -> Element:
        """An element-JSON tree file (as saved by this page or ``Element.to_json``)."""
        from smartshapes.core.io import check_input_file
        from smartshapes.objects.tree import branch_arrays

        p = check_input_file(path, formats=self.file_types, what="tree")
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise BadFile(p, f"is not UTF-8 text (byte {exc.start})", "save the tree as element JSON") from None
        tree = Element.from_json(text, where=str(p))
        branch_arrays(tree)  # every branch has a finite start, end and radius
        return tree

    # --- callbacks ---------------------------------------------------------------------------------
    def _on_regenerate(self, event: ValueEvent) -> None:
        seed = self.seed.value
        self.regenerate(seed)
        self.ui.report(f"regenerated the tree from seed {int(seed)} (Undo restores the previous one)")

    def _on_click(self, event: ClickEvent) -> None:
        branch = self.pick(event.ray_origin, event.ray_direction)
        if branch is None:
            self.ui.report("no branch under the pointer; click on the tree")
        else:
            self.select(branch)

    def _changed(self, event: ChangeEvent) -> None:
        if event.reason != "save":
            self.redraw()


register_page("tree", TreePage.title, TreePage, order=10)
