"""Parts page: two assemblies, their matching cuts, swaps with boundary frames, a gallery of variations (thesis 3.2).

Layout (z up): input A on the left and B on the right; the swap results A' and B' in the row in
front of them, with the host boundary frames drawn as red/green/blue axes (X, Y, Z); the gallery
of :func:`smartshapes.parts.vary` results in the rows after that.

* **Cut** lists the matching cuts (:func:`smartshapes.parts.matching_cuts`, best first, at most
  :data:`MAX_LISTED`). Choosing one highlights S1 in A and S2 in B: their parts keep their
  colours and the rest turns grey. (viser 1.1 sends no hover events, so the highlight follows
  the selection rather than the pointer.)
* **Swap** exchanges S1 and S2 (:func:`smartshapes.parts.swap`): A' and B' appear with their frames.
  A swap whose distortion score is above **Max distortion** is still shown, with a warning.
* **Vary** fills the gallery with distinct valid variations in the chosen mode, rejecting those
  above the threshold. **Results as inputs** makes A' and B' the new A and B (iterated synthesis).
* **Export** (and the shell's Download) gives a zip of every result as ``NAME.glb`` +
  ``NAME.graph.json``.
* **Inputs**: *Open A* / *Open B* read a model file from the server (the path beside each), *Upload
  A* / *Upload B* one from your computer (File > Open and Upload replace A). LDraw models find
  their parts in the **Library folder** (default: ``smartshapes edit --library``, else
  ``$LDRAWDIR``; empty: the folder above the model that holds ``parts/`` and ``p/``).

Swaps, variations and loads are undoable edits of the page's document.
"""

from __future__ import annotations

import io
import os
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.editor.adapter import ValueEvent, escape_markdown
from smartshapes.editor.document import ChangeEvent, Document
from smartshapes.editor.pages import Page, register_page
from smartshapes.errors import BadInput, EditorError

__all__ = ["PartsPage", "PartsSession", "EXAMPLES", "MAX_LISTED"]

#: most cuts listed in the dropdown
MAX_LISTED = 150
NO_CUT = "(choose a cut)"
GREY = np.array([228, 230, 233], dtype=np.uint8)
#: example pairs: label -> (generator name, size) or "ldraw"
EXAMPLES: dict[str, Any] = {
    "ball tracks": ("ball_track", 8),
    "castles": ("castle", 4),
    "racetracks": ("racetrack", 12),
    "playgrounds": ("playground", 3),
    "LDraw tractors": "ldraw",
}


def _ldraw_models() -> tuple[Path, Path] | None:
    env = os.environ.get("SMARTSHAPES_SHARED")
    roots = [Path(env)] if env else []
    roots.append(Path(__file__).resolve().parents[5] / "shared")
    for r in roots:
        base = (r if r.name == "data" else r / "data") / "ldraw" / "models"
        a, b = base / "tractor.mpd", base / "4096 - Micro Wheels - EB Tractor and Trailer.mpd"
        if a.is_file() and b.is_file():
            return a, b
    return None


@dataclass
class PartsSession:
    """The page's document state: the inputs, the last swap and the gallery."""

    a: Any
    b: Any
    source: str
    results: tuple = ()
    cut: dict | None = None
    gallery: list = field(default_factory=list)
    gallery_mode: str = ""


def _encode(state: PartsSession) -> bytes:
    """A zip of every result (swap results, then the gallery) as NAME.glb + NAME.graph.json."""
    from smartshapes.parts.assembly import assembly_glb_bytes
    from smartshapes.parts.shape_graph import graph_to_dict

    items = [r.assembly for r in state.results] + [v.assembly for v in state.gallery]
    if not items:
        raise EditorError("nothing to export yet: swap along a cut or press Vary first")
    import json
    import re

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        seen: set[str] = set()
        for asm in items:
            name = re.sub(r"[^A-Za-z0-9_.-]+", "_", asm.name).strip("_") or "result"
            while name in seen:
                name += "_"
            seen.add(name)
            asm.refresh_bboxes()
            d = graph_to_dict(asm.graph)
            d["mesh"], d["name"] = f"{name}.glb", name
            z.writestr(f"{name}.glb", assembly_glb_bytes(asm))
            z.writestr(f"{name}.graph.json", json.dumps(d, indent=1))
    return buf.getvalue()


class PartsPage(Page):
    """Matching cuts, swaps and variations of two assemblies."""

    name = "parts"
    title = "Parts (replaceable substructures)"
    file_types = (".ldr", ".mpd", ".glb", ".gltf", ".obj", ".ply", ".stl", ".off")
    download_name = "parts_results.zip"

    # --- building ------------------------------------------------------------------------------
    def build(self) -> None:
        self._search = None
        self._search_key: tuple | None = None
        self.selected: int | None = None
        self._extent = 1.0
        self._rows = 1
        self.document = Document(
            self.example_session("ball tracks"), encode=_encode, copy=lambda s: replace(s, gallery=list(s.gallery)), name="parts"
        )
        self.document.on_change(self._changed)
        self.info = self.ui.markdown("")
        self.example = self.ui.dropdown(
            "Example", list(EXAMPLES), "ball tracks", hint="procedural pairs (thesis Figs 3.12-3.15) or the LDraw tractors"
        )
        self.ui.button("Load example", self._on_example, hint="replace A and B by the example pair (undoable)")
        self.q = self.ui.number(
            "q (violations)", 1, self._on_search_params, min=0, max=2, step=1, hint="dummy edges each cut may use in each dual graph (0-2)"
        )
        self.max_length = self.ui.number(
            "Max cut length", 6, self._on_search_params, min=3, max=10, step=1, hint="most connections a cut crosses (3-10)"
        )
        self.cut_menu = self.ui.dropdown("Cut", [NO_CUT], NO_CUT, self._on_cut, hint="a matching cut: S1 is highlighted in A, S2 in B")
        self.cut_info = self.ui.markdown("")
        self.threshold = self.ui.slider(
            "Max distortion", 0.0, 3.0, 0.05, 1.0, hint="swaps above this distortion score are rejected by Vary (and flagged by Swap)"
        )
        self.ui.button("Swap", self._on_swap, hint="exchange S1 and S2: A' and B' with their boundary frames (undoable)")
        self.mode = self.ui.dropdown("Mode", ["cross", "in", "structural"], "cross", hint="cross-object, in-object or structural variation (3.2.4)")
        self.count = self.ui.number("Count", 6, min=1, max=24, step=1, hint="most variations in the gallery")
        self.seed = self.ui.number("Seed", 0, min=0, step=1, hint="order in which cuts are tried")
        self.ui.button("Vary", self._on_vary, hint="fill the gallery with distinct valid variations (undoable)")
        self.ui.button("Results as inputs", self._on_promote, hint="make A' and B' the new A and B (iterate)")
        self.ui.button("Export", self._on_export, hint="download every result as GLB + graph JSON (zip)")
        with self.ui.folder("Inputs"):
            lib = self.ui.options.get("library") or os.environ.get("LDRAWDIR") or ""
            self.library = self.ui.text(
                "Library folder", str(lib), hint="LDraw library (holding parts/ and p/) for LDraw models; empty: the folder above the model"
            )
            self.path_a = self.ui.text("A file", "", hint="a model on the server (.ldr, .mpd, .glb, .obj, ...)")
            self.ui.button("Open A", lambda e: self._on_open_input("a"), hint="replace A by that model (undoable)")
            self.ui.upload_button("Upload A", lambda e: self._on_upload_input("a", e), hint="replace A by a model from your computer")
            self.path_b = self.ui.text("B file", "", hint="a model on the server (.ldr, .mpd, .glb, .obj, ...)")
            self.ui.button("Open B", lambda e: self._on_open_input("b"), hint="replace B by that model (undoable)")
            self.ui.upload_button("Upload B", lambda e: self._on_upload_input("b", e), hint="replace B by a model from your computer")
        self.redraw()

    # --- the tool API the widgets (and tests) call ----------------------------------------------------
    @staticmethod
    def example_session(label: str) -> PartsSession:
        """The session of an example pair (see :data:`EXAMPLES`)."""
        if label not in EXAMPLES:
            raise BadInput(f"unknown example {label!r}; choose one of {', '.join(EXAMPLES)}")
        spec = EXAMPLES[label]
        if spec == "ldraw":
            from smartshapes.parts.assembly import load_assembly

            paths = _ldraw_models()
            if paths is None:
                raise EditorError("the LDraw tractors are not here: set SMARTSHAPES_SHARED to the folder holding data/ldraw")
            a, b = (load_assembly(p) for p in paths)
            return PartsSession(a, b, "LDraw tractors")
        from smartshapes.examples.assemblies import GENERATORS

        kind, size = spec
        a, b = GENERATORS[kind](0, size), GENERATORS[kind](1, size)
        return PartsSession(a, b, f"{label} (seeds 0 and 1)")

    def load_example(self, label: str) -> PartsSession:
        """Replace A and B by an example pair (one undoable edit)."""
        return self.document.set_state(self.example_session(label), label=f"load {label}")

    def search(self):
        """The matching cuts of the current A and B with the page's q and max length (cached)."""
        from smartshapes.parts.matching import matching_cuts

        q, L = self._int(self.q.value, "q", 0, 4), self._int(self.max_length.value, "Max cut length", 3, 16)
        with self.document.lock:
            st = self.document.state
            a, b = st.a, st.b
        key = (id(a), id(b), q, L)
        if self._search_key != key:
            self._search = matching_cuts(a.graph, b.graph, q=q, max_length=L)
            self._search_key = key
        return self._search

    def select_cut(self, index: int | None) -> None:
        """Highlight S1 in A and S2 in B for cut ``index`` (None: no highlight)."""
        s = self.search()
        if index is not None and not 0 <= index < min(len(s.cuts), MAX_LISTED):
            raise BadInput(f"cut {index} is not listed (there are {min(len(s.cuts), MAX_LISTED)})")
        self.selected = index
        with self.document.lock:
            st = self.document.state
        if index is None:
            self.cut_info.content = f"{len(s.cuts)} matching cuts; choose one to see S1 and S2."
            self._draw_inputs(st, None)
            return
        c = s.cuts[index]
        d = c.to_dict(st.a.graph, st.b.graph)
        fmt = lambda h: ", ".join(f"{v} {k}" for k, v in h.items())  # noqa: E731
        self.cut_info.content = (
            f"**Cut {index}**: crosses {c.length} connections, {c.violations} violation(s)  \n"
            f"S1 in A: {escape_markdown(fmt(d['s1_types']))}  \nS2 in B: {escape_markdown(fmt(d['s2_types']))}"
        )
        self._draw_inputs(st, c)

    def do_swap(self, index: int | None = None) -> PartsSession:
        """Swap along cut ``index`` (default: the selected one); one undoable edit."""
        from smartshapes.parts.substitute import swap

        index = self.selected if index is None else index
        if index is None:
            raise EditorError("choose a cut first (the Cut menu)")
        s = self.search()
        if not 0 <= index < len(s.cuts):
            raise BadInput(f"cut {index} does not exist (there are {len(s.cuts)})")
        c = s.cuts[index]
        with self.document.lock:
            st = self.document.state
        ra, rb = swap(st.a, st.b, c, names=(f"{st.a.name}_swap{index}", f"{st.b.name}_swap{index}"))
        new = replace(st, results=(ra, rb), cut=dict(index=index, **c.to_dict(st.a.graph, st.b.graph)), gallery=list(st.gallery))
        out = self.document.set_state(new, label=f"swap along cut {index}")
        worst = max(ra.distortion["score"], rb.distortion["score"])
        thr = float(self.threshold.value)
        if worst > thr:
            self.ui.report(f"swapped along cut {index}: distortion {worst:.2f} is above the threshold {thr:.2f}", level="warning")
        else:
            self.ui.report(f"swapped along cut {index}: distortion {worst:.2f}; frames land within {ra.errors['mapped']['origin_max']:.2g}")
        return out

    def do_vary(self, mode: str | None = None, count: int | None = None) -> PartsSession:
        """Fill the gallery with :func:`smartshapes.parts.vary` results; one undoable edit."""
        from smartshapes.parts.variation import vary

        mode = mode or str(self.mode.value)
        count = self._int(self.count.value if count is None else count, "Count", 1, 64)
        seed = self._int(self.seed.value, "Seed", 0, 2**31)
        with self.document.lock:
            st = self.document.state
        rep = vary(
            st.a,
            None if mode == "in" else st.b,
            mode=mode,
            count=count,
            seed=seed,
            q=self._int(self.q.value, "q", 0, 4),
            max_length=self._int(self.max_length.value, "Max cut length", 3, 16),
            rounds=2,
            max_distortion=float(self.threshold.value),
            validators=("connected",),
            max_cuts_per_pair=80,
        )
        out = self.document.set_state(replace(st, gallery=list(rep.variations), gallery_mode=mode), label=f"vary ({mode})")
        c = rep.counts
        self.ui.report(
            f"{len(rep.variations)} distinct valid {mode} variations ({c['tried']} tried, {c['duplicates']} duplicates, {c['too_distorted']} too distorted)"
        )
        return out

    def promote(self) -> PartsSession:
        """Make the swap results the new inputs (one undoable edit)."""
        with self.document.lock:
            st = self.document.state
        if not st.results:
            raise EditorError("swap first: there are no results to use as inputs")
        a, b = (r.assembly for r in st.results)
        return self.document.set_state(PartsSession(a, b, f"results of {st.source}"), label="results as inputs")

    def export_bytes(self) -> bytes:
        """The zip the Export button sends."""
        with self.document.lock:
            return _encode(self.document.state)

    # --- drawing -----------------------------------------------------------------------------------
    def _colors(self, asm, keep: set[int] | None) -> np.ndarray:
        V, F, C, owner = asm.merged()
        if keep is None:
            return C
        vowner = np.concatenate([np.full(len(v), k) for k, v in enumerate(asm.vertices)])
        mask = np.isin(vowner, list(keep))
        return np.where(mask[:, None], C, GREY[None, :])

    def _place(self, asm, col: int, row: int) -> np.ndarray:
        """Translation putting ``asm`` in cell (col, row) of the layout (col -1 / +1: left / right)."""
        bb = asm.part_bboxes()
        lo, hi = bb[:, 0].min(axis=0), bb[:, 1].max(axis=0)
        centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        return np.array([col * 0.6 * self._extent, -row * 1.25 * self._extent, 0.0]) - centre

    def _mesh(self, name: str, asm, col: float, row: int, keep: set[int] | None = None) -> None:
        V, F, _, _ = asm.merged(colors=False)
        off = self._place(asm, col, row)
        self.ui.add_mesh(f"{self.root}/{name}", V + off, F, vertex_colors=self._colors(asm, keep), side="double")

    def _draw_inputs(self, st: PartsSession, cut) -> None:
        keep1 = None if cut is None else set(cut.s1.tolist())
        keep2 = None if cut is None else set(cut.s2.tolist())
        self._mesh("a", st.a, -1, 0, keep1)
        self._mesh("b", st.b, 1, 0, keep2)

    def _frames(self, name: str, frames: np.ndarray, off: np.ndarray) -> None:
        L = 0.05 * self._extent
        segs, cols = [], []
        for M in frames:
            o = M[:3, 3] + off
            for k, c in enumerate(((230, 30, 30), (30, 170, 30), (30, 80, 235))):
                segs.append([o, o + L * M[:3, k]])
                cols.append([c, c])
        self.ui.add_line_segments(f"{self.root}/{name}", np.asarray(segs), np.asarray(cols, dtype=np.uint8), thickness=4.0)

    def redraw(self) -> None:
        """Send the inputs, the swap results with their frames and the gallery."""
        with self.document.lock:
            st = self.document.state
        ext = []
        for asm in (st.a, st.b, *[r.assembly for r in st.results]):
            bb = asm.part_bboxes()
            ext.append(float(np.max(bb[:, 1].max(axis=0)[:2] - bb[:, 0].min(axis=0)[:2])))
        self._extent = max(ext) * 1.15 if ext else 1.0
        old_key = self._search_key
        s = self.search()
        keep = self.selected if (self._search_key == old_key and self.selected is not None and self.selected < min(len(s.cuts), MAX_LISTED)) else None
        with self.ui.atomic():
            for node in ("result", "gallery", "frames_a", "frames_b", "ra", "rb"):
                self.ui.remove(f"{self.root}/{node}")
            self.selected = keep
            self._draw_inputs(st, None if keep is None else s.cuts[keep])
            rows = 1
            if st.results:
                ra, rb = st.results
                for res, col, nm in ((ra, -1, "ra"), (rb, 1, "rb")):
                    inserted = {res.assembly.graph.index(p) for p in res.inserted}
                    self._mesh(nm, res.assembly, col, 1, inserted)
                    self._frames(f"frames_{nm[-1]}", res.frames_host, self._place(res.assembly, col, 1))
                rows = 2
            for k, v in enumerate(st.gallery):  # half-size thumbnails, four per row
                r, c = divmod(k, 4)
                V, F, C, _ = v.assembly.merged()
                bb = v.assembly.part_bboxes()
                lo, hi = bb[:, 0].min(axis=0), bb[:, 1].max(axis=0)
                base = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
                target = np.array([(c - 1.5) * 0.55 * self._extent, -(rows + 0.6 * r) * 1.25 * self._extent + 0.3 * self._extent, 0.0])
                self.ui.add_mesh(f"{self.root}/gallery/{k}", 0.5 * (V - base) + target, F, vertex_colors=C, side="double")
            self._rows = rows + int(np.ceil(0.6 * ((len(st.gallery) + 3) // 4)))
        labels = [NO_CUT] + [self._cut_label(k, c) for k, c in enumerate(s.cuts[:MAX_LISTED])]
        self.cut_menu.options = labels
        self.cut_menu.value = NO_CUT if keep is None else labels[keep + 1]
        self.cut_info.content = (
            f"{len(s.cuts)} matching cuts (q = {s.q}, length <= {s.max_length}, {s.seconds:.2f} s)"
            + (f"; the first {MAX_LISTED} are listed" if len(s.cuts) > MAX_LISTED else "")
            + "."
        )
        res = ""
        if st.results:
            ra, rb = st.results
            res = (
                f"  \n**Swap** along cut {st.cut['index']}: A' {ra.assembly.n} parts, B' {rb.assembly.n} parts; distortion "
                f"{ra.distortion['score']:.2f} / {rb.distortion['score']:.2f}"
            )
        gal = f"  \n**Gallery**: {len(st.gallery)} {st.gallery_mode} variations" if st.gallery else ""
        self.info.content = f"**{escape_markdown(st.source)}**: A {st.a.n} parts, B {st.b.n} parts{res}{gal}"

    @staticmethod
    def _cut_label(k: int, c) -> str:
        return f"{k}: {c.length} connections, |S1| {len(c.s1)}, |S2| {len(c.s2)}, q {c.violations}"

    def camera(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        e = self._extent
        depth = 1.25 * e * max(self._rows - 1, 0)
        centre = np.array([0.0, -depth / 2, 0.15 * e])
        size = max(1.3 * e, depth + e)
        pos = centre + size * np.array([0.0, -0.8, 0.62])
        return tuple(pos.tolist()), tuple(centre.tolist())  # type: ignore[return-value]

    def load(self, path: Path) -> PartsSession:
        """Open an assembly as A (B stays)."""
        a = self.read_assembly(path)
        with self.document.lock:
            st = self.document.state
        return PartsSession(a, st.b, f"{Path(path).name} and {st.b.name}")

    def library_folder(self) -> Path | None:
        """The LDraw library of the *Library folder* field (None: search above each model)."""
        text = str(self.library.value).strip()
        if not text:
            return None
        given = self.ui.options.get("library")
        if given is not None and Path(text).expanduser() == Path(given):
            return Path(given)  # named on the command line: trusted
        env = os.environ.get("LDRAWDIR")
        if env and text == env:
            return Path(env)
        return self.ui.resolve_path(text, purpose="read the LDraw library from")

    def read_assembly(self, path: Path, *, name: str | None = None):
        """A model file as an assembly, LDraw parts from :meth:`library_folder`."""
        from smartshapes.errors import MissingFile
        from smartshapes.parts.assembly import load_assembly

        try:
            return load_assembly(path, library=self.library_folder())
        except MissingFile as exc:
            if "LDraw library" in str(exc):
                raise MissingFile(
                    name or path,
                    exc.problem,
                    "type the folder holding parts/ and p/ in Parts > Inputs > Library folder "
                    "(or start the editor with --library FOLDER or LDRAWDIR set)",
                ) from None
            raise

    def open_input(self, which: str, path: str | Path, *, name: str | None = None) -> PartsSession:
        """Replace input ``which`` ("a" or "b") by the model at ``path`` (one undoable edit; the
        swap and gallery, made from the old pair, are dropped)."""
        if which not in ("a", "b"):
            raise BadInput(f"the inputs are 'a' and 'b', not {which!r}")
        asm = self.read_assembly(Path(path), name=name)
        with self.document.lock:
            st = self.document.state
        a, b = (asm, st.b) if which == "a" else (st.a, asm)
        shown = name or Path(path).name
        new = PartsSession(a, b, f"{shown if which == 'a' else a.name} and {shown if which == 'b' else b.name}")
        return self.document.set_state(new, label=f"open {shown} as {which.upper()}")

    def _on_open_input(self, which: str) -> None:
        field = self.path_a if which == "a" else self.path_b
        text = str(field.value).strip()
        if not text:
            raise EditorError(f"type the path of a model in '{which.upper()} file' first")
        p = self.ui.resolve_path(text, purpose="open")
        st = self.open_input(which, p)
        self.ui.set_camera(*self.camera())
        self.ui.report(f"opened {p} as {which.upper()} ({(st.a if which == 'a' else st.b).n} parts; Undo restores the previous one)")

    def _on_upload_input(self, which: str, event) -> None:
        import tempfile

        suffix = Path(event.name).suffix.lower()
        if suffix not in self.file_types:
            raise EditorError(f"{event.name}: the Parts page opens {', '.join(self.file_types)} models, not {suffix or 'files without an extension'}")
        with tempfile.TemporaryDirectory(prefix="smartshapes-upload-") as d:
            tmp = Path(d) / Path(event.name).name
            tmp.write_bytes(event.content)
            st = self.open_input(which, tmp, name=event.name)
        self.ui.set_camera(*self.camera())
        self.ui.report(f"opened the uploaded {event.name} as {which.upper()} ({(st.a if which == 'a' else st.b).n} parts)")

    # --- callbacks -----------------------------------------------------------------------------------
    @staticmethod
    def _int(value: Any, what: str, lo: int, hi: int) -> int:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise BadInput(f"{what} must be a whole number, got {value!r}") from None
        if not v.is_integer() or not lo <= v <= hi:
            raise BadInput(f"{what} must be a whole number in {lo}..{hi}, got {value!r}")
        return int(v)

    def _on_example(self, event: ValueEvent) -> None:
        self.load_example(str(self.example.value))
        self.ui.set_camera(*self.camera())
        self.ui.report(f"loaded the {self.example.value} (Undo restores the previous pair)")

    def _on_search_params(self, event: ValueEvent) -> None:
        self.redraw()
        s = self.search()
        self.ui.report(f"{len(s.cuts)} matching cuts with q = {s.q} and length <= {s.max_length}")

    def _on_cut(self, event: ValueEvent) -> None:
        v = str(event.value)
        self.select_cut(None if v == NO_CUT else int(v.split(":", 1)[0]))

    def _on_swap(self, event: ValueEvent) -> None:
        self.do_swap()
        self.ui.set_camera(*self.camera())

    def _on_vary(self, event: ValueEvent) -> None:
        self.do_vary()
        self.ui.set_camera(*self.camera())

    def _on_promote(self, event: ValueEvent) -> None:
        self.promote()
        self.ui.report("the swap results are now A and B")

    def _on_export(self, event: ValueEvent) -> None:
        data = self.export_bytes()
        self.ui.send_download(self.download_name, data, client_id=event.client_id)
        self.ui.report(f"exported {self.download_name} ({len(data) / 1024:.0f} kB)")

    def _changed(self, event: ChangeEvent) -> None:
        if event.reason != "save":
            self.redraw()


register_page("parts", PartsPage.title, PartsPage, order=30)
