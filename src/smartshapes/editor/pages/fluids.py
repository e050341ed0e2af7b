"""Fluid sculpting page: play a liquid animation, detect and select space-time features, copy, cut,
paste them with a gizmo, time scale and fades, edit their trajectory (thesis 4.3, Figs. 4.22-4.29).

The document is an immutable :class:`FluidsState` (the edited frames live in a
:class:`~smartshapes.fluids.store.FrameStore`, so undo shares unchanged frames). Every widget calls
the fluids API the CLI calls. The data are y-up (like ``shared/data/fluids``); the scene shows
them under ``<root>/world``, rotated so that +y points up in the viewer's z-up world, and clicks
are turned back into data coordinates.

Widgets, top to bottom: the sequence (path, frame range, Open), playback (frame slider, Play,
Pause), colouring, detection (beta and gamma sliders, curvature sign, erosion / dilation /
opening / closure buttons with their order, *Compute features*), the click tool (select a feature,
paint vertices in or out of ``R^t``, place the paste; shift-click adds a feature to a group or
takes it out, copied and cut as one, thesis 4.3.5), the feature list, the clipboard (Copy,
Cut, Export .stf; import with File > Upload), the paste (gizmo, start frame, time scale, scale,
fades) and per-frame trajectory editing.
"""

from __future__ import annotations

import copy as _copy
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.editor.adapter import ClickEvent, GizmoEvent, ValueEvent, escape_markdown
from smartshapes.editor.document import ChangeEvent, Document
from smartshapes.editor.pages import Page, coherency_readout, ray_triangle_hit, register_page
from smartshapes.errors import BadInput, EditorError

__all__ = ["FluidsPage", "FluidsState", "to_view", "from_view", "example_state"]

#: data (y up) -> viewer (z up): a quarter turn about x, (x, y, z) -> (x, -z, y)
VIEW_WXYZ = (np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0)
_R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
SELECTED = np.array([235, 20, 120], dtype=np.uint8)  # magenta: not in the feature palette
DETECTED = np.array([90, 200, 110], dtype=np.uint8)
PAINTED = np.array([200, 90, 220], dtype=np.uint8)
MODES = ("Select feature", "Paint in", "Paint out", "Place paste")
COLOURINGS = ("Features", "Detection", "Curvature", "Water")


def to_view(p: np.ndarray) -> np.ndarray:
    """Data coordinates (y up) -> viewer coordinates (z up)."""
    return np.asarray(p, dtype=np.float64) @ _R.T


def from_view(p: np.ndarray) -> np.ndarray:
    """Viewer coordinates -> data coordinates."""
    return np.asarray(p, dtype=np.float64) @ _R


@dataclass(frozen=True, eq=False)
class FluidsState:
    """The fluids page's document: never modified in place (edits build a new state)."""

    store: Any  #: FrameStore of the edited sequence
    params: Any  #: DetectionParams
    epsilon: float = 0.01
    paint: dict = field(default_factory=dict)  #: {frame: (added ids, removed ids)}
    features: Any = None  #: FeatureSet for (store, params, paint, epsilon), or None
    clipboard: Any = None  #: FeatureRepresentation, "the current feature"
    selected: int | None = None  #: selected space-time feature id (the last one clicked)
    group: tuple = ()  #: the feature group shift-clicks built (ids, in click order); empty: just ``selected``

    @property
    def selection(self) -> tuple:
        """The ids Copy and Cut act on: the group, else the selected feature."""
        return tuple(self.group) if self.group else (() if self.selected is None else (self.selected,))

    @property
    def features_current(self) -> bool:
        f = self.features
        return f is not None and f.params == self.params and f.epsilon == self.epsilon and _same_paint(f.paint, self.paint)


def _same_paint(a: dict, b: dict) -> bool:
    if set(a) != set(b):
        return False
    return all(np.array_equal(a[t][0], b[t][0]) and np.array_equal(a[t][1], b[t][1]) for t in a)


def example_state() -> FluidsState:
    """The page's first document: the analytic bump animation (3 bumps, 40 frames)."""
    from smartshapes.examples.liquid import bump_animation
    from smartshapes.fluids.detection import DetectionParams
    from smartshapes.fluids.store import FrameStore

    ex = bump_animation(frames=40, resolution=128)
    return FluidsState(FrameStore(ex.frames, name="example: moving bumps"), DetectionParams())


def _checked(seq):
    """``seq`` once every frame has been read (a truncated or corrupt frame raises here, naming its
    file, before the document changes: opening is all or nothing)."""
    seq.summary()
    return seq


def _save(state: FluidsState, path: Path) -> None:
    path = Path(path)
    if path.suffix.lower() == ".stf":
        if state.clipboard is None:
            raise EditorError("there is no current feature to save: select a feature and Copy it first")
        from smartshapes.fluids.fileformat import save_feature

        save_feature(state.clipboard, path)
        return
    from smartshapes.fluids.tools import write_frames_like

    write_frames_like(state.store, iter(state.store), path, overwrite=True)


def _encode(state: FluidsState) -> bytes:
    if state.clipboard is None:
        raise EditorError("there is no current feature to download: select a feature and Copy it first")
    from smartshapes.fluids.fileformat import feature_to_bytes

    return feature_to_bytes(state.clipboard)


class FluidsPage(Page):
    """Space-time features of liquid animations: detect, select, copy, cut, paste, fade, retime."""

    name = "fluids"
    title = "Fluid sculpting"
    file_types = ("", ".npz", ".stf")
    download_name = "feature.stf"

    # --- construction ------------------------------------------------------------------------------
    def build(self) -> None:
        ui = self.ui
        self.frame = 0
        self.mode = MODES[0]
        self.colouring = COLOURINGS[0]
        self.paste_position: np.ndarray | None = None  # data coordinates
        self.paste_rotation = np.eye(3)
        self._detectors: dict[int, Any] = {}
        self._detector_store: Any = None
        self._shown: tuple[np.ndarray, np.ndarray] | None = None
        self._playing = threading.Event()
        self._player: threading.Thread | None = None
        self.last_violations: list = []  #: core coherency violations of the current feature set (refreshed after every change, undo included)
        self._checked: tuple = (None, [])
        self.document = Document(example_state(), save=_save, encode=_encode, copy=lambda s: s, name="liquid animation")
        self.document.on_change(self._changed)
        self._world = ui.add_frame(f"{self.root}/world", wxyz=VIEW_WXYZ)

        self.info = ui.markdown("")
        with ui.folder("Sequence"):
            self.path_field = ui.text("Sequence", "", hint="folder of numbered frames or one .npz, on the server")
            self.range_field = ui.text("Frames", "", hint="optional Python slice of the frames to load, e.g. 8:25")
            ui.button("Open sequence", lambda e: self.open_sequence(self.path_field.value, self.range_field.value))
        with ui.folder("Playback"):
            self.frame_slider = ui.slider("Frame", 0, max(len(self.state.store) - 1, 1), 1, 0, self._on_frame)
            ui.button("Play", lambda e: self.play())
            ui.button("Pause", lambda e: self.pause())
            self.colour_menu = ui.dropdown("Colour by", COLOURINGS, self.colouring, self._on_colouring)
        with ui.folder("Detection"):
            p = self.state.params
            self.beta_slider = ui.slider(
                "beta", 0, 50, 1, p.beta, lambda e: self.set_params(beta=int(e.value)), hint="diffusion iterations of the curvature (Eq. 4.19)"
            )
            self.gamma_slider = ui.slider(
                "gamma", 0.0, 60.0, 0.5, p.gamma, lambda e: self.set_params(gamma=float(e.value)), hint="curvature threshold, 1/m (Eq. 4.20)"
            )
            self.sign_menu = ui.dropdown(
                "Curvature",
                ("convex", "thesis", "magnitude"),
                p.curvature,
                lambda e: self.set_params(curvature=str(e.value)),
                hint="convex: 2H > 0 on crests",
            )
            self.order_field = ui.number("Order k", 1, min=1, max=50, step=1, hint="order of the next morphology step")
            for label, op in (("Erode", "erode"), ("Dilate", "dilate"), ("Opening", "open"), ("Closure", "close")):
                ui.button(label, lambda e, op=op: self.add_morphology(op, int(self.order_field.value)))
            ui.button("No morphology", lambda e: self.set_params(morphology=()))
            self.morph_info = ui.markdown("")
            self.eps_field = ui.number(
                "Threshold",
                0.01,
                lambda e: self.set_epsilon(float(e.value)),
                min=0.0,
                step=0.001,
                hint="aggregation: edges costing more (Eq. 4.22) are dropped",
            )
            ui.button("Compute features", lambda e: self.compute_features(), hint="detection, segmentation, aggregation on every frame")
        with ui.folder("Click tool"):
            self.mode_menu = ui.dropdown("Click", MODES, self.mode, self._on_mode)
            self.brush_field = ui.number("Brush radius", 0.02, min=0.0, step=0.005, hint="paint radius, length units")
        self.features_info = ui.markdown("")
        with ui.folder("Current feature"):
            ui.button("Copy", lambda e: self.copy_selected())
            ui.button("Cut", lambda e: self.cut_selected())
            ui.button("Export", self._on_export, hint="download the current feature as .stf (import: File > Upload)")
            self.clip_info = ui.markdown("No current feature.")
        with ui.folder("Paste"):
            self.start_field = ui.number("Start frame", 0, min=0, step=1)
            self.tscale_field = ui.number("Time scale", 1.0, min=0.05, step=0.05, hint="> 1 slows the feature down")
            self.scale_field = ui.number("Scale", 1.0, min=0.01, step=0.05)
            self.fin_field = ui.number("Fade in", 0, min=0, step=1, hint="frames")
            self.fout_field = ui.number("Fade out", 0, min=0, step=1, hint="frames")
            self.refine_field = ui.checkbox(
                "Refine patch", True, hint="refine the target patch to the feature's texel size first, so a coarse target keeps the fine detail"
            )
            ui.button("Paste", lambda e: self.paste())
        with ui.folder("Trajectory"):
            self.kframe_field = ui.number("Feature frame", 0, min=0, step=1, hint="frame of the current feature to move")
            self.dx_field = ui.number("Move x", 0.0, step=0.01)
            self.dy_field = ui.number("Move y", 0.0, step=0.01)
            self.dz_field = ui.number("Move z", 0.0, step=0.01)
            ui.button(
                "Move frame",
                lambda e: self.move_feature_frame(int(self.kframe_field.value), (self.dx_field.value, self.dy_field.value, self.dz_field.value)),
            )
        self.redraw()

    # --- state helpers ---------------------------------------------------------------------------------
    @property
    def state(self) -> FluidsState:
        return self.document.state

    def _set(self, new: FluidsState, label: str) -> FluidsState:
        return self.document.set_state(new, label=label)

    def detector(self, t: int):
        """The cached detection operators of frame t of the current sequence."""
        from smartshapes.fluids.detection import FrameDetector

        store = self.state.store
        if self._detector_store is not store:
            self._detectors, self._detector_store = {}, store
        if t not in self._detectors:
            if len(self._detectors) >= 12:
                self._detectors.pop(next(iter(self._detectors)))
            fr = store[t]
            self._detectors[t] = FrameDetector.from_arrays(fr.vertices, fr.faces)
        return self._detectors[t]

    # --- sequence ----------------------------------------------------------------------------------------
    def load(self, path: Path) -> FluidsState:
        """A sequence folder or ``.npz`` as a new document (``.stf`` files are imported, see :meth:`open_path`)."""
        from smartshapes.core.sequence import MeshSequence
        from smartshapes.fluids.extraction import open_sequence
        from smartshapes.fluids.store import FrameStore

        seq = _checked(open_sequence(MeshSequence(path, cache_size=16)))
        return replace(self.state, store=FrameStore(seq), paint={}, features=None, selected=None, group=())

    def open_path(self, path) -> None:
        p = Path(path).expanduser()
        if p.suffix.lower() == ".stf":
            self.import_feature(p)
            return
        super().open_path(p)

    def open_bytes(self, name: str, content: bytes) -> None:
        if Path(name).suffix.lower() == ".stf":
            from smartshapes.fluids.fileformat import feature_from_bytes

            rep = feature_from_bytes(content, where=name)
            self._set(replace(self.state, clipboard=rep), f"import {name}")
            self.ui.report(f"imported {name}: {len(rep)} frames ({rep.kinds.count('m')} mesh, {rep.kinds.count('t')} texture)")
            return
        super().open_bytes(name, content)

    def open_sequence(self, path: str, frames: str | None = None) -> FluidsState:
        """Open a sequence (optionally a slice ``A:B`` of its frames) as a new document."""
        from smartshapes.core.sequence import MeshSequence
        from smartshapes.fluids.extraction import open_sequence
        from smartshapes.fluids.store import FrameStore

        text = str(path or "").strip()
        if not text:
            raise BadInput("type the path of a sequence (a folder of frames or an .npz) in Sequence first")
        seq = open_sequence(MeshSequence(self.ui.resolve_path(text, purpose="open"), cache_size=16))
        spec = str(frames or "").strip()
        if spec:
            try:
                parts = [int(x) if x.strip() else None for x in spec.split(":")]
                if not 1 <= len(parts) <= 3:
                    raise ValueError
                sl = slice(*parts) if len(parts) > 1 else slice(parts[0], parts[0] + 1)
            except (ValueError, TypeError):
                raise BadInput(f"Frames: expected a slice like 8:25, got {spec!r}") from None
            seq = seq[sl]
            if len(seq) == 0:
                raise BadInput(f"Frames {spec} selects no frame")
        seq = _checked(seq)
        state = replace(self.state, store=FrameStore(seq, name=f"{text}[{spec}]" if spec else text), paint={}, features=None, selected=None, group=())
        self.document.replace(state, path=None)
        self.frame = 0
        self.ui.set_camera(*self.camera())
        self.ui.report(f"opened {text}: {len(seq)} frames")
        return state

    # --- playback ---------------------------------------------------------------------------------------
    def show_frame(self, t: int) -> None:
        n = len(self.state.store)
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= int(t) < n:
            raise BadInput(f"frame must be in 0..{n - 1}, got {t!r}")
        self.frame = int(t)
        if int(self.frame_slider.value) != self.frame:
            self.frame_slider.value = self.frame
        self.redraw()

    def play(self) -> None:
        if self._playing.is_set():
            return
        self._playing.set()

        pace = threading.Event()  # never set: wait() is an interruptible sleep

        def run() -> None:
            while self._playing.is_set() and self.ui.running:
                fut = self.ui.run(lambda: self.show_frame((self.frame + 1) % len(self.state.store)))
                try:
                    fut.result(timeout=30)  # one frame at a time: the player never floods the editor thread
                except Exception:
                    break
                pace.wait(0.15)

        self._player = threading.Thread(target=run, name="fluids-play", daemon=True)
        self._player.start()

    def pause(self) -> None:
        self._playing.clear()

    def deactivated(self) -> None:
        self.pause()

    # --- detection ---------------------------------------------------------------------------------------
    def set_params(self, **changes: Any) -> FluidsState:
        """Change detection parameters (the shown frame is re-detected from its cached operators)."""
        params = self.state.params.with_(**changes)
        label = ", ".join(f"{k}={v}" for k, v in changes.items())
        return self._set(replace(self.state, params=params), f"detection {label}")

    def add_morphology(self, op: str, k: int) -> FluidsState:
        """Append an erosion / dilation / opening / closure of order k (Eqs. 4.12-4.17)."""
        steps = tuple(self.state.params.morphology) + ((op, int(k)),)
        return self.set_params(morphology=steps)

    def set_epsilon(self, eps: float) -> FluidsState:
        if not np.isfinite(eps) or eps < 0:
            raise BadInput(f"Threshold must be >= 0, got {eps!r}")
        st = self.state
        feats = st.features.reaggregate(epsilon=eps) if st.features is not None else None
        return self._set(replace(st, epsilon=float(eps), features=feats, selected=None, group=()), f"threshold {eps:g}")

    def region(self, t: int) -> np.ndarray:
        """``R^t`` for the current parameters and paint strokes."""
        st = self.state
        add, rem = st.paint.get(t, (None, None))
        return self.detector(t).detect(st.params, paint_add=add, paint_remove=rem)

    def compute_features(self) -> Any:
        """Detection, segmentation and aggregation of every frame (thesis 4.3.3)."""
        from smartshapes.fluids.extraction import extract_features

        st = self.state
        fs = extract_features(st.store, st.params, epsilon=st.epsilon, paint=st.paint, workers=1, show_progress=False)
        self._set(replace(st, features=fs, selected=None, group=()), "compute features")
        self.colouring = "Features"
        self.colour_menu.value = "Features"
        self.redraw()
        self.ui.report(f"{len(fs.features)} space-time features in {fs.n_frames} frames")
        return fs

    # --- picking ---------------------------------------------------------------------------------------
    def pick(self, origin_view, direction_view) -> np.ndarray | None:
        """The data-space point where a viewer ray hits the shown frame, or None."""
        if self._shown is None:
            return None
        V, F = self._shown
        o, d = from_view(origin_view), from_view(direction_view)
        face, t = ray_triangle_hit(o, d, V, F)
        return None if face < 0 else o + t * d

    def select_at(self, point, t: int | None = None, *, add: bool = False) -> int:
        """Select the space-time feature under a data-space point at frame t (thesis 4.3.5).

        ``add`` (a shift-click): add it to the feature group, or take it out if it is in.
        """
        st = self.state
        t = self.frame if t is None else int(t)
        if not st.features_current:
            raise EditorError("the features are not computed for these settings: press Compute features first")
        fid = st.features.select(point, t, st.store[t].vertices)
        if add:
            group = list(st.selection)
            if fid in group:
                group.remove(fid)
            else:
                group.append(fid)
            sel = group[-1] if group else None
            self._set(
                replace(st, selected=sel, group=tuple(group) if len(group) > 1 else ()), f"group features {', '.join(map(str, group)) or 'none'}"
            )
            self.ui.report(f"feature group: {', '.join(map(str, group)) or 'empty'}")
            return fid
        self._set(replace(st, selected=fid, group=()), f"select feature {fid}")
        f = st.features.feature(fid)
        if self.paste_position is None:
            self.paste_position = np.asarray(point, dtype=np.float64)
        self.ui.report(f"selected feature {fid}: frames {f.first_frame}..{f.last_frame}")
        return fid

    def paint_at(self, point, *, add: bool, t: int | None = None) -> int:
        """Paint the vertices within the brush radius of ``point`` into (or out of) ``R^t``."""
        from smartshapes.fluids.extraction import paint_stroke

        st = self.state
        t = self.frame if t is None else int(t)
        paint, ids = paint_stroke(st.paint, st.store[t].vertices, t, point, float(self.brush_field.value), add=add)
        self._set(replace(st, paint=paint), f"paint {'in' if add else 'out'} {ids.size} vertices at frame {t}")
        return int(ids.size)

    def set_paste_position(self, point) -> None:
        self.paste_position = np.asarray(point, dtype=np.float64).reshape(3)
        self.redraw()

    # --- clipboard ----------------------------------------------------------------------------------------
    def _selected(self) -> tuple:
        st = self.state
        if not st.selection or not st.features_current:
            raise EditorError("select a space-time feature first (Click: Select feature, then click on it; shift-click to group)")
        return st.selection

    def copy_selected(self) -> Any:
        """Copy (4.3.5): the selected feature, or the feature group, becomes the current feature."""
        from smartshapes.fluids.tools import copy_features

        st = self.state
        ids = self._selected()
        rep = copy_features(st.store, st.features, list(ids))
        what = f"features {', '.join(map(str, ids))}" if len(ids) > 1 else f"feature {ids[0]}"
        self._set(replace(st, clipboard=rep), f"copy {what}")
        self.ui.report(f"copied {what}: {len(rep)} frames ({rep.kinds.count('m')} mesh, {rep.kinds.count('t')} texture)")
        return rep

    def cut_selected(self) -> Any:
        """Cut (4.3.5): copy, then remove the feature (or every feature of the group) from the animation."""
        from smartshapes.fluids.tools import copy_features, cut_edits

        st = self.state
        ids = self._selected()
        rep = copy_features(st.store, st.features, list(ids))
        edits = cut_edits(st.store, st.features, list(ids))
        store = st.store.with_frames(edits)
        what = f"features {', '.join(map(str, ids))}" if len(ids) > 1 else f"feature {ids[0]}"
        self._set(replace(st, store=store, clipboard=rep, features=None, selected=None, group=()), f"cut {what}")
        self.ui.report(f"cut {what} from {len(edits)} frames (Compute features again to select others)")
        return rep

    def transform(self):
        """The space-time transform the paste widgets describe."""
        from smartshapes.fluids.tools import SpaceTimeTransform

        if self.paste_position is None:
            raise EditorError("choose where to paste: Click: Place paste, then click on the surface")
        R = self.paste_rotation
        ry = -np.degrees(np.arcsin(np.clip(R[2, 0], -1, 1)))
        rx = np.degrees(np.arctan2(R[2, 1], R[2, 2]))
        rz = np.degrees(np.arctan2(R[1, 0], R[0, 0]))
        return SpaceTimeTransform(
            tuple(self.paste_position),
            rotation=(rx, ry, rz),
            scale=float(self.scale_field.value),
            start_frame=int(self.start_field.value),
            time_scale=float(self.tscale_field.value),
            fade_in=int(self.fin_field.value),
            fade_out=int(self.fout_field.value),
        )

    def paste(self) -> list[int]:
        """Paste (4.3.5) the current feature with the transform, start frame, time scale and fades."""
        from smartshapes.fluids.tools import paste_edits

        st = self.state
        if st.clipboard is None:
            raise EditorError("there is no current feature: Copy or Cut one, or upload a .stf file")
        edits = paste_edits(st.store, [(st.clipboard, self.transform())], refine=bool(self.refine_field.value))
        self._set(replace(st, store=st.store.with_frames(edits), features=None, selected=None, group=()), f"paste into {len(edits)} frames")
        self.ui.report(f"pasted the current feature into frames {min(edits)}..{max(edits)}")
        return sorted(edits)

    def import_feature(self, path) -> Any:
        from smartshapes.fluids.fileformat import load_feature

        rep = load_feature(path)
        self._set(replace(self.state, clipboard=rep), f"import {Path(path).name}")
        self.ui.report(f"imported {path}: {len(rep)} frames")
        return rep

    def move_feature_frame(self, k: int, delta) -> Any:
        """Trajectory editing (4.3.5): move frame k of the current feature (local units)."""
        st = self.state
        if st.clipboard is None:
            raise EditorError("there is no current feature to edit")
        rep = _copy.deepcopy(st.clipboard)  # the document's states are never modified in place
        rep.move_frame(int(k), [float(x) for x in delta])
        return self._set(replace(st, clipboard=rep), f"move feature frame {k}")

    # --- drawing ------------------------------------------------------------------------------------------
    def _colours(self, t: int, V: np.ndarray) -> np.ndarray:
        from smartshapes.fluids.render import WATER, curvature_colors, feature_colors

        st = self.state
        mode = self.colouring
        if mode == "Features" and not st.features_current:
            mode = "Detection"
        if mode == "Curvature":
            return curvature_colors(self.detector(t).curvature(st.params.curvature))
        if mode == "Water":
            return np.tile(WATER, (len(V), 1))
        if mode == "Features":
            lab = st.features.frame_labels(t, len(V))
            col = feature_colors(lab)
            if st.selection:  # the others fade towards water, the selection (or group) stands out
                chosen = np.isin(lab, list(st.selection))
                others = (lab >= 0) & ~chosen
                col[others] = ((col[others].astype(np.uint16) + WATER) // 2).astype(np.uint8)
                col[chosen] = SELECTED
            return col
        col = np.tile(WATER, (len(V), 1))
        col[self.region(t)] = DETECTED
        add, rem = st.paint.get(t, (np.zeros(0, np.int64), np.zeros(0, np.int64)))
        col[add] = PAINTED
        return col

    def redraw(self) -> None:
        st = self.state
        n = len(st.store)
        self.frame = min(self.frame, n - 1)
        fr = st.store[self.frame]
        V, F = np.asarray(fr.vertices), np.asarray(fr.faces)
        self._shown = (V, F)
        node = self.ui.add_mesh(f"{self.root}/world/surface", V, F, vertex_colors=self._colours(self.frame, V))
        node.on_click(self._on_click)
        p = st.params
        self.morph_info.content = "Morphology: " + (", ".join(f"{op} {k}" for op, k in p.morphology) or "none")
        feats = (
            "not computed"
            if st.features is None
            else ("stale: press Compute features" if not st.features_current else f"{len(st.features.features)}")
        )
        self.info.content = (
            f"**{escape_markdown(st.store.name)}**: {n} frames, frame {self.frame} has {len(V)} vertices; "
            f"edited frames: {len(st.store.edited)}; features: {feats}"
        )
        self._draw_features_list()
        self._draw_clipboard()

    def _draw_features_list(self) -> None:
        st = self.state
        if not st.features_current:
            self.last_violations = []
            self.features_info.content = "Press **Compute features**, then click a feature to select it."
            return
        fs = st.features
        if self._checked[0] is not fs:  # the set as a complex object (3.1), checked once per set
            from smartshapes.fluids.complex_object import FEATURE_CHECKS

            self._checked = (fs, FEATURE_CHECKS.violations(fs.as_complex_object()))
        self.last_violations = self._checked[1]
        here = sorted({fs.feature_of(self.frame, ff.index) for ff in fs.frame_features[self.frame]})
        longest = sorted(fs.features, key=len, reverse=True)[:8]
        lines = [
            f"**{len(fs.features)} space-time features**; at this frame: {', '.join(map(str, here[:12])) or 'none'}",
            f"Coherency: {coherency_readout(self.last_violations)}",
        ]
        for f in longest:
            mark = " **(selected)**" if f.id in st.selection else ""
            lines.append(f"- {f.id}: frames {f.first_frame}..{f.last_frame}{mark}")
        if st.selected is not None and st.selected not in [f.id for f in longest]:
            f = fs.feature(st.selected)
            lines.append(f"- {f.id}: frames {f.first_frame}..{f.last_frame} **(selected)**")
        self.features_info.content = "\n".join(lines)

    def _draw_clipboard(self) -> None:
        st = self.state
        self.ui.remove(f"{self.root}/world/trajectory")
        self.ui.remove(f"{self.root}/world/gizmo")
        if st.clipboard is None:
            self.clip_info.content = "No current feature."
            return
        rep = st.clipboard
        self.clip_info.content = (
            f"Current feature: {len(rep)} frames ({rep.kinds.count('m')} mesh, {rep.kinds.count('t')} texture), "
            f"from {escape_markdown(Path(rep.source).name or rep.source)}"
        )
        if self.paste_position is None:
            return
        from smartshapes.fluids.insertion import TargetFrame
        from smartshapes.fluids.tools import placement_for
        from smartshapes.core.transforms import matrix_to_wxyz

        V, F = self._shown
        pl = placement_for(rep, self.transform(), TargetFrame.from_arrays(V, F))
        pts = pl.to_world(rep.centres())
        if len(pts) > 1:
            seg = np.stack([pts[:-1], pts[1:]], axis=1)
            self.ui.add_line_segments(f"{self.root}/world/trajectory", seg, (240, 120, 30), thickness=3.0)
        size = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) * 0.08
        M4 = np.eye(4)
        M4[:3, :3] = self.paste_rotation
        gizmo = self.ui.add_gizmo(f"{self.root}/world/gizmo", scale=size, position=self.paste_position, wxyz=matrix_to_wxyz(M4))
        gizmo.on_change(self._on_gizmo)

    def camera(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        fr = self.state.store[min(self.frame, len(self.state.store) - 1)]
        lo, hi = to_view(fr.vertices).min(axis=0), to_view(fr.vertices).max(axis=0)
        c = (lo + hi) / 2
        size = float(np.linalg.norm(hi - lo))
        pos = c + size * np.array([0.0, -0.75, 0.55])
        return tuple(pos.tolist()), tuple(c.tolist())  # type: ignore[return-value]

    # --- callbacks -------------------------------------------------------------------------------------------
    def _changed(self, event: ChangeEvent) -> None:
        if event.reason == "save":
            return
        st = self.state
        n = len(st.store)
        self.frame = min(self.frame, n - 1)
        self.ui.set_slider_range(self.frame_slider, 0, max(n - 1, 1))
        self.frame_slider.value = self.frame
        p = st.params
        self.beta_slider.value = p.beta
        self.gamma_slider.value = p.gamma
        self.redraw()

    def _on_frame(self, event: ValueEvent) -> None:
        self.show_frame(int(event.value))

    def _on_colouring(self, event: ValueEvent) -> None:
        if event.value not in COLOURINGS:
            raise BadInput(f"unknown colouring {event.value!r}")
        self.colouring = str(event.value)
        self.redraw()

    def _on_mode(self, event: ValueEvent) -> None:
        if event.value not in MODES:
            raise BadInput(f"unknown click tool {event.value!r}")
        self.mode = str(event.value)

    def _on_click(self, event: ClickEvent) -> None:
        p = self.pick(event.ray_origin, event.ray_direction)
        if p is None:
            self.ui.report("nothing under the pointer; click on the liquid surface")
            return
        if self.mode == "Select feature":
            self.select_at(p, add=event.modifier is not None and "shift" in str(event.modifier))
        elif self.mode == "Paint in":
            self.paint_at(p, add=True)
        elif self.mode == "Paint out":
            self.paint_at(p, add=False)
        else:
            self.set_paste_position(p)
            self.ui.report(f"paste position {np.round(p, 3).tolist()}")

    def _on_gizmo(self, event: GizmoEvent) -> None:
        from smartshapes.core.transforms import wxyz_to_matrix

        self.paste_position = np.asarray(event.position, dtype=np.float64)
        self.paste_rotation = np.asarray(wxyz_to_matrix(event.wxyz))[:3, :3]
        if event.phase == "end":
            self.redraw()

    def _on_export(self, event: ValueEvent) -> None:
        data = _encode(self.state)
        self.ui.send_download(self.download_name, data, client_id=event.client_id)
        self.ui.report(f"sent {self.download_name} ({len(data)} bytes)")


register_page("fluids", FluidsPage.title, FluidsPage, order=150)
