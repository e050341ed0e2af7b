"""The one module that talks to viser: server, scene, GUI and events for the editor pages.

Pages never import viser. They build widgets and scene nodes through a :class:`ViserAdapter` and
get back small wrappers (:class:`Widget`, :class:`Container`, :class:`SceneNode`) whose callbacks
receive plain event records (:class:`ClickEvent`, :class:`DragEvent`, :class:`GizmoEvent`,
:class:`ValueEvent`, :class:`UploadEvent`) instead of viser objects, so a viser upgrade touches
this file only (viser is pinned to 1.1.1; see ``shared/design/VISER.md``).

Callbacks
---------
Every callback registered here runs on **one editor thread**, in the order the browser sent the
events: viser awaits our ``async`` handler on its event loop, and that handler only queues the
call onto a single-worker executor. So handlers never race each other (drag ``start`` always
finishes before its ``update``), and a slow handler (regenerating a tree) never stalls viser's
websocket loop. Documents still take their own lock, because tests and scripts may edit them from
other threads.

Any exception in a handler is caught: a :class:`~smartshapes.errors.SmartShapesError` shows its
message in the status line and as a notification; any other exception shows
``internal error: ...`` and its traceback goes to the log. The editor never crashes on a bad
click or a bad file.

Widget callbacks fire for changes made **in the browser** only. Assigning ``widget.value`` from
Python (e.g. to show the seed of the state an undo restored) updates the browser without calling
``on_change`` again, so pages cannot loop on their own updates.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import logging
import re
import threading
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh
import viser

from smartshapes.editor.jobs import DEFAULT_BUDGET, JobRunner, check_cancelled, protected
from smartshapes.errors import BadInput, EditorError, SmartShapesError

__all__ = [
    "ViserAdapter",
    "Widget",
    "Container",
    "SceneNode",
    "ClickEvent",
    "DragEvent",
    "GizmoEvent",
    "ValueEvent",
    "UploadEvent",
    "CameraView",
    "StatusMessage",
    "escape_markdown",
]

log = logging.getLogger("smartshapes.editor")

Color = tuple[int, int, int]


# --- event records ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClickEvent:
    """A click in the 3D view, on a scene node or (``node=None``) on the scene.

    ``ray_origin`` and ``ray_direction`` are world-space (3,) arrays (direction unit length);
    ``screen_pos`` is in 0..1 canvas coordinates, origin top left; ``instance_index`` is the
    clicked instance of a batched node (``None`` otherwise).
    """

    client_id: int | None
    ray_origin: np.ndarray
    ray_direction: np.ndarray
    screen_pos: tuple[float, float]
    instance_index: int | None = None
    modifier: str | None = None
    node: str | None = None


@dataclass(frozen=True)
class DragEvent:
    """One phase (``"start"``, ``"update"``, ``"end"``) of a pointer drag on a scene node.

    ``end_position`` is the pointer projected onto the camera-aligned plane through the grab point
    (world units); intersect ``camera position -> end_position`` with a surface to paint on it.
    """

    client_id: int | None
    phase: str
    node: str
    start_position: np.ndarray
    end_position: np.ndarray
    start_screen_pos: tuple[float, float]
    end_screen_pos: tuple[float, float]
    instance_index: int | None = None
    button: str = "left"
    modifier: str | None = None


@dataclass(frozen=True)
class GizmoEvent:
    """A transform-controls (gizmo) pose change: ``phase`` and the new pose of the gizmo."""

    client_id: int | None
    phase: str
    node: str
    position: np.ndarray
    wxyz: np.ndarray


@dataclass(frozen=True)
class ValueEvent:
    """A widget changed (or a button was pressed) in the browser; ``value`` is its new value."""

    client_id: int | None
    value: Any
    label: str = ""


@dataclass(frozen=True)
class UploadEvent:
    """A file uploaded through an upload button: its file name and bytes."""

    client_id: int | None
    name: str
    content: bytes


@dataclass(frozen=True)
class CameraView:
    """A browser's camera: pinhole, OpenCV axes (+z looks forward, +y points down the image).

    ``wxyz`` rotates camera coordinates into world coordinates (``p_world = R p_cam + position``);
    ``fov`` is the vertical field of view in radians; ``width``/``height`` the canvas in pixels.
    """

    position: np.ndarray
    wxyz: np.ndarray
    look_at: np.ndarray
    fov: float
    width: int
    height: int

    @property
    def aspect(self) -> float:
        return self.width / self.height


@dataclass(frozen=True)
class StatusMessage:
    """A line shown in the status area: ``level`` is ``"info"``, ``"warning"`` or ``"error"``."""

    level: str
    text: str


_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+!|<>~])")


def escape_markdown(text: str) -> str:
    """Escape markdown syntax so file names like ``my_terrain_v2.npy`` show as typed."""
    return _MD_SPECIAL.sub(r"\\\1", str(text))


def _vec(x: Any, n: int) -> np.ndarray:
    return np.asarray(x, dtype=np.float64).reshape(n)


def _rgb(color: Any) -> Color:
    c = np.asarray(color).reshape(-1)
    if c.size != 3:
        raise BadInput(f"a colour needs 3 components (0-255), got {c.tolist()}")
    return (int(c[0]), int(c[1]), int(c[2]))


# --- field validation -------------------------------------------------------------------------------
#: seconds an invalid typed value stays in its field before the field shows the value in use again
REVERT_AFTER = 1.0


def number_rule(
    label: str, *, min: float | None = None, max: float | None = None, gt: float | None = None, integer: bool = False
) -> Callable[[Any], Any]:
    """A validator for a number field: returns the value to use, or raises BadInput (CLI wording).

    ``min``/``max`` are inclusive bounds, ``gt`` an exclusive lower bound, ``integer`` asks for a
    whole number (returned as ``int``).
    """

    def describe() -> str:
        parts = []
        if gt is not None:
            parts.append(f"> {gt:g}")
        if min is not None and max is not None:
            parts.append(f"in {min:g}..{max:g}")
        elif min is not None:
            parts.append(f">= {min:g}")
        elif max is not None:
            parts.append(f"<= {max:g}")
        return ("a whole number" if integer else "a number") + (" " + " and ".join(parts) if parts else "")

    def rule(value: Any) -> Any:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise BadInput(f"{label} must be {describe()}, got {value!r}") from None
        if isinstance(value, bool) or not np.isfinite(v) or (integer and not v.is_integer()):
            raise BadInput(f"{label} must be {describe()}, got {value!r}")
        if (gt is not None and not v > gt) or (min is not None and v < min) or (max is not None and v > max):
            raise BadInput(f"{label} must be {describe()}, got {value:g}")
        return int(v) if integer else v

    return rule


# --- wrappers -------------------------------------------------------------------------------------
class Widget:
    """A GUI input or display element (button, slider, text, markdown, ...).

    ``value`` reads and writes the element's value; writing does not fire :meth:`on_change`.

    A field with a validation ``rule`` (see :meth:`ViserAdapter.number`) checks every value typed
    in the browser at once: a bad one is reported in the status line and never reaches the page
    (``value`` keeps the last good one, which the field shows again after :data:`REVERT_AFTER` s),
    so what the field shows is what the tools use.
    """

    def __init__(self, adapter: "ViserAdapter", handle: Any, label: str = "", rule: Callable[[Any], Any] | None = None):
        self._adapter = adapter
        self._handle = handle
        self.label = label
        self._rule = rule
        self._listeners: list[Callable[[ValueEvent], None]] = []
        self._revert: threading.Timer | None = None
        if rule is not None:
            self._accepted = rule(handle.value)
            handle.on_update(self._validate)

    @property
    def value(self) -> Any:
        return self._accepted if self._rule is not None else self._handle.value

    @value.setter
    def value(self, value: Any) -> None:
        with self._adapter._guard():
            if self._rule is not None:
                self._accepted = self._rule(value)
                value = self._accepted
            self._handle.value = value

    async def _validate(self, event: Any) -> None:
        """viser's update callback of a validated field (on viser's event loop)."""
        if getattr(event, "client_id", None) is None:
            return  # our own assignment echoed
        raw = event.target.value
        if self._revert is not None:
            self._revert.cancel()
            self._revert = None
        try:
            good = self._rule(raw)
        except BadInput as exc:
            shown = self._accepted
            self._adapter.report(f"{exc}; still using {shown:g}", level="error", client_id=event.client_id)

            def revert() -> None:
                try:
                    if self._adapter.running and self._handle.value != self._accepted:
                        self._handle.value = self._accepted
                except Exception:  # the tab may have gone
                    log.debug("could not restore %s", self.label, exc_info=True)

            self._revert = threading.Timer(REVERT_AFTER, revert)
            self._revert.daemon = True
            self._revert.start()
            return
        self._accepted = good
        if good != raw and isinstance(good, (int, float)):
            self._handle.value = good  # e.g. 3.0 -> 3: show the value used
        for fn in self._listeners:
            self._adapter.run(fn, ValueEvent(event.client_id, good, self.label), client_id=event.client_id, label=self.label)

    @property
    def visible(self) -> bool:
        return bool(self._handle.visible)

    @visible.setter
    def visible(self, visible: bool) -> None:
        with self._adapter._guard():
            self._handle.visible = bool(visible)

    @property
    def disabled(self) -> bool:
        return bool(self._handle.disabled)

    @disabled.setter
    def disabled(self, disabled: bool) -> None:
        with self._adapter._guard():
            self._handle.disabled = bool(disabled)

    @property
    def content(self) -> str:
        """Text of a markdown element."""
        return self._handle.content

    @content.setter
    def content(self, content: str) -> None:
        with self._adapter._guard():
            if self._handle.content != content:
                self._handle.content = content

    @property
    def options(self) -> tuple[str, ...]:
        """Choices of a dropdown."""
        return tuple(self._handle.options)

    @options.setter
    def options(self, options: Sequence[str]) -> None:
        with self._adapter._guard():
            if tuple(self._handle.options) != tuple(options):
                self._handle.options = tuple(options)

    def on_change(self, fn: Callable[[ValueEvent], None], *, urgent: bool = False) -> Callable[[ValueEvent], None]:
        """Call ``fn(ValueEvent)`` when the user changes the value in the browser (decorator)."""
        if self._rule is not None:
            self._listeners.append(fn)
        else:
            self._handle.on_update(self._adapter._handler(fn, self._value_event, label=self.label, urgent=urgent))
        return fn

    def on_click(self, fn: Callable[[ValueEvent], None], *, urgent: bool = False) -> Callable[[ValueEvent], None]:
        """Call ``fn(ValueEvent)`` when the user presses this button (decorator).

        ``urgent`` buttons (Cancel, Undo) first stop the job running in the session.
        """
        self._handle.on_click(self._adapter._handler(self._adapter._reporting(fn, self.label), self._value_event, label=self.label, urgent=urgent))
        return fn

    def on_upload(self, fn: Callable[[UploadEvent], None]) -> Callable[[UploadEvent], None]:
        """Call ``fn(UploadEvent)`` when the user uploads a file with this button (decorator)."""

        def convert(event: Any) -> UploadEvent:
            f = event.target.value
            return UploadEvent(event.client_id, str(f.name), bytes(f.content))

        self._handle.on_upload(self._adapter._handler(fn, convert, label=self.label))
        return fn

    def _value_event(self, event: Any) -> ValueEvent:
        return ValueEvent(event.client_id, event.target.value, self.label)

    def remove(self) -> None:
        with self._adapter._guard():
            self._handle.remove()

    def __repr__(self) -> str:
        return f"Widget({type(self._handle).__name__}, label={self.label!r})"


class Container:
    """A GUI container (folder, tab, modal): use it as a context to place widgets inside."""

    def __init__(self, handle: Any, label: str = ""):
        self._handle = handle
        self.label = label

    def __enter__(self) -> "Container":
        self._handle.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._handle.__exit__(*exc)

    @property
    def visible(self) -> bool:
        return bool(getattr(self._handle, "visible", True))

    @visible.setter
    def visible(self, visible: bool) -> None:
        if bool(getattr(self._handle, "visible", True)) != bool(visible):
            self._handle.visible = bool(visible)

    def tab(self, label: str) -> "Container":
        """A new tab of a tab group (only for containers made by :meth:`ViserAdapter.tab_group`)."""
        return Container(self._handle.add_tab(label), label)

    def remove(self) -> None:
        """Remove the container and everything in it (closes a modal)."""
        if hasattr(self._handle, "close"):
            self._handle.close()
        else:
            self._handle.remove()


class SceneNode:
    """A node of the 3D scene tree (mesh, batch, points, lines, image, gizmo, frame, label).

    Names like ``/tree/mesh`` form the kinematic tree: a child follows its parent's pose and
    visibility.
    """

    def __init__(self, adapter: "ViserAdapter", handle: Any, name: str):
        self._adapter = adapter
        self._handle = handle
        self.name = name

    @property
    def visible(self) -> bool:
        return bool(self._handle.visible)

    @visible.setter
    def visible(self, visible: bool) -> None:
        with self._adapter._guard():
            if bool(self._handle.visible) != bool(visible):
                self._adapter._touched(self.name)
                self._handle.visible = bool(visible)

    @property
    def position(self) -> np.ndarray:
        return np.asarray(self._handle.position, dtype=np.float64)

    @position.setter
    def position(self, position: Any) -> None:
        with self._adapter._guard():
            self._adapter._touched(self.name)
            self._handle.position = tuple(_vec(position, 3))

    @property
    def wxyz(self) -> np.ndarray:
        return np.asarray(self._handle.wxyz, dtype=np.float64)

    @wxyz.setter
    def wxyz(self, wxyz: Any) -> None:
        with self._adapter._guard():
            self._adapter._touched(self.name)
            self._handle.wxyz = tuple(_vec(wxyz, 4))

    def update(self, **props: Any) -> None:
        """Reassign node properties (``points=``, ``colors=``, ``image=``, ``batched_positions=``...).

        viser resends the whole array of each property, so update big geometry sparingly.
        """
        with self._adapter._guard(), self._adapter.atomic():
            self._adapter._touched(self.name)
            for key, value in props.items():
                if not hasattr(self._handle, key):
                    raise EditorError(f"scene node {self.name} ({type(self._handle).__name__}) has no property {key!r}")
                setattr(self._handle, key, value)

    def on_click(self, fn: Callable[[ClickEvent], None]) -> Callable[[ClickEvent], None]:
        """Call ``fn(ClickEvent)`` when the user clicks this node (decorator)."""
        name = self.name

        def convert(e: Any) -> ClickEvent:
            return ClickEvent(
                e.client_id,
                _vec(e.ray_origin, 3),
                _vec(e.ray_direction, 3),
                (float(e.screen_pos[0]), float(e.screen_pos[1])),
                None if e.instance_index is None else int(e.instance_index),
                e.modifier,
                name,
            )

        if not self._adapter._claim(self, "click", fn):
            return fn
        self._handle.on_click(self._adapter._handler(fn, convert, label=f"click on {name}"))
        return fn

    def on_drag(
        self, fn: Callable[[DragEvent], None], *, button: str = "left", modifier: str | None = None, coalesce: bool = True
    ) -> Callable[[DragEvent], None]:
        """Call ``fn(DragEvent)`` for each phase of a drag that starts on this node.

        With ``coalesce`` (the default) an ``update`` still waiting while the editor handles the
        previous one is replaced by the newer one, so a slow redraw plays the drag at the pace
        the editor can draw, not event by event; ``start`` and ``end`` are always delivered.
        Pass ``coalesce=False`` when every pointer position matters (a brush stroke).
        """
        name = self.name

        def convert(e: Any) -> DragEvent:
            return DragEvent(
                e.client_id,
                str(e.phase),
                name,
                _vec(e.start_position, 3),
                _vec(e.end_position, 3),
                (float(e.start_screen_pos[0]), float(e.start_screen_pos[1])),
                (float(e.end_screen_pos[0]), float(e.end_screen_pos[1])),
                None if e.instance_index is None else int(e.instance_index),
                str(e.button),
                e.modifier,
            )

        if not self._adapter._claim(self, f"drag-{button}-{modifier}", fn):
            return fn
        self._handle.on_drag(button, modifier=modifier)(
            self._adapter._handler(fn, convert, label=f"drag on {name}", coalesce=f"drag {name}" if coalesce else None)
        )
        return fn

    def on_change(self, fn: Callable[[GizmoEvent], None]) -> Callable[[GizmoEvent], None]:
        """Call ``fn(GizmoEvent)`` when the user moves this gizmo (transform controls only)."""
        name = self.name

        def convert(e: Any) -> GizmoEvent:
            return GizmoEvent(e.client_id, str(e.phase), name, _vec(e.target.position, 3), _vec(e.target.wxyz, 4))

        if not self._adapter._claim(self, "gizmo", fn):
            return fn
        self._handle.on_update(self._adapter._handler(fn, convert, label=f"move {name}", coalesce=f"gizmo {name}"))
        return fn

    def remove(self) -> None:
        with self._adapter._guard():
            self._adapter._forget(self.name)
            self._handle.remove()

    def __repr__(self) -> str:
        return f"SceneNode({type(self._handle).__name__}, {self.name!r})"


# --- the adapter -----------------------------------------------------------------------------------
class _Core:
    """What every adapter bound to one viser server shares."""

    def __init__(self, label: str):
        self.label = label
        self.server: Any = None
        self.guard: Any = None
        self.workspace: Any = None
        self.host = "127.0.0.1"
        self.port: int | None = None
        self.bound: list["ViserAdapter"] = []
        self.lock = threading.Lock()


@dataclass
class _Sent:
    """What a scene node was last sent with (to skip resending the same geometry)."""

    digest: str
    node: SceneNode
    callbacks: dict = field(default_factory=dict)


def _unlit_glb(V: np.ndarray, F: np.ndarray, colors: np.ndarray, *, double_sided: bool = False) -> bytes:
    """A GLB of one mesh with per-vertex colours and an unlit material (``KHR_materials_unlit``,
    which the browser's glTF loader draws as a plain ``MeshBasicMaterial``)."""
    import json
    import struct

    P = np.ascontiguousarray(V, dtype=np.float32)
    C = np.asarray(colors, dtype=np.uint8)
    if C.shape[1] == 3:
        C = np.column_stack([C, np.full(len(C), 255, np.uint8)])
    C = np.ascontiguousarray(C)
    I = np.ascontiguousarray(F, dtype=np.uint32).reshape(-1)
    blobs = [P.tobytes(), C.tobytes(), I.tobytes()]
    views, offset = [], 0
    for b, target in zip(blobs, (34962, 34962, 34963)):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(b), "target": target})
        offset += len(b) + (-len(b)) % 4
    lo, hi = (P.min(axis=0), P.max(axis=0)) if len(P) else (np.zeros(3), np.zeros(3))
    doc = {
        "asset": {"version": "2.0", "generator": "smartshapes"},
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "COLOR_0": 1}, "indices": 2, "material": 0, "mode": 4}]}],
        "materials": [
            {
                "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0, "roughnessFactor": 1.0},
                "doubleSided": bool(double_sided),
                "extensions": {"KHR_materials_unlit": {}},
            }
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(P), "type": "VEC3", "min": lo.tolist(), "max": hi.tolist()},
            {"bufferView": 1, "componentType": 5121, "normalized": True, "count": len(C), "type": "VEC4"},
            {"bufferView": 2, "componentType": 5125, "count": len(I), "type": "SCALAR"},
        ],
        "bufferViews": views,
        "buffers": [{"byteLength": offset}],
    }
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * ((-len(js)) % 4)
    binary = b"".join(b + b"\0" * ((-len(b)) % 4) for b in blobs)
    out = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(binary))
    out += struct.pack("<II", len(js), 0x4E4F534A) + js
    out += struct.pack("<II", len(binary), 0x004E4942) + binary
    return out


#: the light that stands in for viser's environment map (see :func:`_cheap_lighting`)
FILL_LIGHT = "/_editor/fill_light"


def _cheap_lighting(scene: Any) -> None:
    """Lighting a software-rendered browser can afford (issue 18, item 11).

    viser's defaults -- a directional light casting shadows over three cascades plus an HDRI
    environment map on every physically based material -- cost most of a frame under SwiftShader
    (measured on the 1,000-branch tree: ~1.2 s a frame, ~0.45 s without shadows and environment
    map). The editor shows shapes to edit, not a render: the directional lights stay, without
    shadows, and a hemisphere light replaces the environment map's soft fill so that surfaces
    facing away from the key light keep their colours.
    """
    scene.configure_default_lights(True, cast_shadow=False)
    scene.configure_environment_map(None)
    scene.add_light_hemisphere(FILL_LIGHT, sky_color=(255, 255, 255), ground_color=(150, 150, 150), intensity=1.6)


def _digest(*parts: Any) -> str:
    h = hashlib.blake2b(digest_size=16)
    for p in parts:
        if isinstance(p, np.ndarray):
            a = np.ascontiguousarray(p)
            h.update(str((a.dtype.str, a.shape)).encode())
            h.update(a.data)
        else:
            h.update(repr(p).encode())
        h.update(b"|")
    return h.hexdigest()


class ViserAdapter:
    """A viser server (or one browser tab of it) and everything the editor pages need from it.

    The adapter made by ``ViserAdapter()`` owns the server (:meth:`start`, :meth:`stop`). Each
    editor session gets its own adapter from :meth:`bind`: one **scope** (one browser tab's own
    scene and GUI, or the server's, which every tab shows) with its own :class:`JobRunner`,
    status line and notifications. Pages only ever see their session's adapter, so they need
    not know whether they are shared.

    Parameters
    ----------
    label : str
        Title shown at the top of the GUI panel.
    budget : float
        Seconds a job (one event's handler) may run before it is cancelled.

    Examples
    --------
    >>> ui = ViserAdapter()
    >>> url = ui.start(port=0)          # doctest: +SKIP
    >>> ui.add_mesh("/box", V, F)       # doctest: +SKIP
    >>> ui.stop()                       # doctest: +SKIP
    """

    def __init__(self, label: str = "smartshapes", *, budget: float = DEFAULT_BUDGET, _core: _Core | None = None, _audience: Any = "all"):
        self._core = _core or _Core(label)
        self.label = self._core.label
        self.budget = float(budget)
        self._audience = _audience  # "all" (the server's scope), a client id (one tab), or "none" (hidden)
        self._runner: JobRunner | None = None
        self._status_widget: Widget | None = None
        self._busy_widget: Widget | None = None
        self._cancel_widget: Widget | None = None
        self.messages: deque[StatusMessage] = deque(maxlen=200)
        self._reports = 0
        self._toasts: list[Any] = []
        self._sent: dict[str, _Sent] = {}
        self._closed = False
        self.on_cancelled: Callable[[Any], None] | None = None  # the session redraws after a cancel
        self.camera_request: tuple[np.ndarray, np.ndarray] | None = None  # the last set_camera (any scope)
        self.options: dict[str, Any] = {}  # editor-wide settings pages may read (e.g. "library")

    # --- shared state ---------------------------------------------------------------------------
    @property
    def guard(self) -> Any:
        """The :class:`~smartshapes.editor.security.AccessGuard` of the running server."""
        return self._core.guard

    @guard.setter
    def guard(self, guard: Any) -> None:
        self._core.guard = guard

    @property
    def workspace(self) -> Any:
        """The :class:`~smartshapes.editor.security.Workspace` server-side paths are confined to."""
        return self._core.workspace

    @workspace.setter
    def workspace(self, workspace: Any) -> None:
        self._core.workspace = workspace

    @property
    def host(self) -> str:
        return self._core.host

    @property
    def port(self) -> int | None:
        return self._core.port

    @property
    def client_id(self) -> int | None:
        """The browser tab this adapter draws in (None: the server's scope, every tab)."""
        return self._audience if isinstance(self._audience, int) else None

    @property
    def shared(self) -> bool:
        """True when this adapter's scene and GUI are the server's, seen by every tab."""
        return self._audience == "all"

    # --- lifecycle --------------------------------------------------------------------------------
    def start(self, host: str = "127.0.0.1", port: int = 8080, token: str | None = None) -> str:
        """Start the server (``port=0``: any free port; a busy port moves to the next free one).

        Every request must carry the session ``token`` in its path and every WebSocket
        handshake must come from the editor's own origin (:class:`~smartshapes.editor.security.AccessGuard`);
        a new random token is drawn when none is given. Returns the URL to open in a browser,
        token included.
        """
        from smartshapes.editor.security import AccessGuard, new_token

        core = self._core
        if core.server is not None:
            raise EditorError(f"the editor server is already running at {self.url}")
        if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
            raise BadInput(f"port must be an integer in 0..65535, got {port!r}")
        core.guard = AccessGuard(token or new_token(), host)
        with _guarded_websockets(core.guard), contextlib.redirect_stdout(io.StringIO()):
            # viser prints its own banner; we print the URL
            core.server = viser.ViserServer(host=host, port=port, label=core.label, verbose=False)
        self._start_runner()
        core.host = host
        core.port = int(core.server.get_port())
        core.guard.port = core.port
        core.server.scene.set_up_direction("+z")
        _cheap_lighting(core.server.scene)
        return self.url

    def _start_runner(self) -> None:
        name = "smartshapes-editor" if self.client_id is None else f"smartshapes-tab{self.client_id}"
        self._runner = JobRunner(self.budget, on_error=self._job_failed, on_busy=self._job_busy, on_cancel=self._job_cancelled, name=name)

    def bind(self, client_id: int | None = None, *, hidden: bool = False) -> "ViserAdapter":
        """An adapter for one session: browser tab ``client_id``'s own scene and GUI, or (None) the
        server's scope -- shown to every tab, or to none with ``hidden`` (a script's session).

        It shares this adapter's server and gets its own job runner and status line; close it
        with :meth:`close`.
        """
        core = self._core
        if core.server is None:
            raise EditorError("the editor server is not running; call start() first")
        audience = client_id if client_id is not None else ("none" if hidden else "all")
        if isinstance(audience, int) and audience not in core.server.get_clients():
            raise EditorError(f"browser tab {client_id} is not connected")
        child = ViserAdapter(core.label, budget=self.budget, _core=core, _audience=audience)
        child._start_runner()
        with core.lock:
            core.bound.append(child)
        return child

    def close(self) -> None:
        """Stop this session's jobs (never waiting for a running one); the server keeps running."""
        self._closed = True
        runner, self._runner = self._runner, None
        if runner is not None:
            runner.stop()
        with self._core.lock:
            if self in self._core.bound:
                self._core.bound.remove(self)

    @property
    def url(self) -> str:
        """``http://HOST:PORT/TOKEN/``: the address of the editor page, session token included."""
        core = self._core
        if core.port is None or core.guard is None:
            raise EditorError("the editor server is not running")
        host = "127.0.0.1" if core.host in ("0.0.0.0", "", "::") else core.host
        if ":" in host and not host.startswith("["):
            host = f"[{host}]"
        return f"http://{host}:{core.port}/{core.guard.token}/"

    def resolve_path(self, path: Any, *, purpose: str = "open") -> Any:
        """A server-side path typed in the browser, confined to the editor's working folder.

        Pages call this for every path field (see :class:`~smartshapes.editor.security.Workspace`);
        without a workspace (a bare adapter in tests) the path is only expanded.
        """
        from pathlib import Path

        if self.workspace is None:
            text = str(path).strip()
            if not text:
                raise EditorError(f"type a path to {purpose} first")
            return Path(text).expanduser()
        return self.workspace.resolve(path, purpose=purpose)

    @property
    def running(self) -> bool:
        return self._core.server is not None and not self._closed

    def stop(self) -> None:
        """Stop the server, every bound session and their jobs (idempotent, never waits for a job)."""
        core = self._core
        if self._core.bound and self not in core.bound:
            for child in list(core.bound):
                child.close()
        runner, self._runner = self._runner, None
        if runner is not None:
            runner.stop()
        server, core.server = core.server, None
        if server is not None and self._audience == "all" and self not in core.bound:
            with contextlib.redirect_stdout(io.StringIO()):
                server.stop()
        elif server is not None:
            core.server = server  # a bound adapter only closes itself
            self.close()

    @property
    def server(self) -> Any:
        """The viser server (for this module; pages use the adapter's methods)."""
        if self._core.server is None:
            raise EditorError("the editor server is not running; call start() first")
        return self._core.server

    def _client(self) -> Any:
        clients = self.server.get_clients()
        if self.client_id not in clients:
            raise EditorError("this browser tab has disconnected")
        return clients[self.client_id]

    # --- jobs -------------------------------------------------------------------------------------
    @property
    def runner(self) -> JobRunner:
        if self._runner is None:
            raise EditorError("the editor server is not running")
        return self._runner

    def _handler(
        self, fn: Callable[[Any], None], convert: Callable[[Any], Any], *, label: str = "", urgent: bool = False, coalesce: str | None = None
    ) -> Callable[[Any], Any]:
        """An ``async`` viser callback that queues ``fn(convert(event))`` as a job of this session.

        Events with no client (viser echoing a value assigned from Python) are ignored. Drag and
        gizmo ``update`` events with a ``coalesce`` key replace a still-waiting one.
        """

        async def handler(event: Any) -> None:
            client_id = getattr(event, "client_id", None)
            if client_id is None or self._runner is None:
                return
            try:
                converted = convert(event)
            except Exception as exc:  # a malformed event must not reach viser's loop
                self.report_exception(exc, client_id=client_id)
                return
            key = coalesce if coalesce is not None and getattr(converted, "phase", None) == "update" else None
            try:
                self._runner.submit(fn, converted, label=label, client_id=client_id, urgent=urgent, coalesce=key)
            except EditorError:
                pass  # the session has stopped

        handler.__name__ = getattr(fn, "__name__", "handler")
        return handler

    def run(self, fn: Callable[..., Any], *args: Any, client_id: int | None = None, label: str = "", urgent: bool = False) -> Future:
        """Queue ``fn(*args)`` as a job of this session, showing any error; returns its future.

        The future's result is ``fn``'s return value, or ``None`` when it raised (the error was
        reported in the status line).
        """
        return self.runner.submit(fn, *args, client_id=client_id, label=label, urgent=urgent)

    def call(self, fn: Callable[..., Any], *args: Any, timeout: float = 60.0) -> Any:
        """Run ``fn(*args)`` as a job of this session and wait for it; errors are raised, not reported.

        Scripts and tests use this to act as the user would, serialised with browser events.
        """
        if self._runner is None:
            return fn(*args)
        return self._runner.call(fn, *args, timeout=timeout)

    def wait_idle(self, timeout: float = 60.0) -> None:
        """Block until every job queued so far has finished."""
        if self._runner is not None:
            self._runner.wait_idle(timeout)

    def cancel(self, reason: str = "cancelled") -> Any:
        """Cancel the running job (and drop the waiting ones); returns it, or None when idle."""
        return self._runner.cancel(reason) if self._runner is not None else None

    def _job_failed(self, exc: BaseException, job: Any) -> None:
        self.report_exception(exc, client_id=job.client_id)

    def _job_busy(self, job: Any) -> None:
        if self._busy_widget is None or self._closed:
            return
        if job is None:
            self._busy_widget.content = ""
            if self._cancel_widget is not None:
                self._cancel_widget.disabled = True
            return
        self._busy_widget.content = f"**Working:** {escape_markdown(job.label)} ({job.elapsed:.0f} s of {self.budget:g}); Cancel stops it"
        if self._cancel_widget is not None:
            self._cancel_widget.disabled = False

    def _job_cancelled(self, job: Any) -> None:
        if self._closed:
            return
        self._job_busy(None)
        if str(job.reason) not in (
            "stopped by Undo",
            "stopped by Redo",
            "stopped by Cancel",
        ):  # those say it themselves (App.cancel, App._stopped_an_edit): one message, not two racing
            self.report(f"stopped {job.label}: {job.reason}; nothing changed", level="warning", client_id=job.client_id)
        if self.on_cancelled is not None and self._runner is not None:
            self._runner.submit(self.on_cancelled, job, label="redraw after cancel")

    def _reporting(self, fn: Callable[[Any], Any], label: str) -> Callable[[Any], Any]:
        """``fn`` that says ``"<label>: done"`` when it finished without reporting anything, so the
        status line never shows the message of an earlier action as if it were this one's."""

        def run(event: Any) -> Any:
            before = self._reports
            out = fn(event)
            if self._reports == before:
                self.report(f"{label}: done")
            return out

        run.__name__ = getattr(fn, "__name__", "handler")
        return run

    def add_busy_line(self, cancel: Callable[[ValueEvent], None]) -> Widget:
        """The "Working: ..." line and the Cancel button (enabled while a job runs)."""
        self._busy_widget = self.markdown("")
        self._cancel_widget = self.button("Cancel", cancel, hint="stop the job that is running (nothing changes)", disabled=True, urgent=True)
        return self._cancel_widget

    @contextlib.contextmanager
    def _guard(self) -> Iterator[None]:
        """A viser call: never interrupted half-way by a cancellation; refused in a cancelled job."""
        with protected():
            yield

    # --- status and notifications -----------------------------------------------------------------
    def add_status_line(self, initial: str = "Ready.") -> Widget:
        """The markdown line (in the current GUI container) where :meth:`report` writes."""
        self._status_widget = self.markdown(self._status_markdown(StatusMessage("info", initial)))
        self.messages.append(StatusMessage("info", initial))
        return self._status_widget

    @staticmethod
    def _status_markdown(msg: StatusMessage) -> str:
        head = {"info": "Status", "warning": "Warning", "error": "Error"}.get(msg.level, "Status")
        return f"**{head}:** {escape_markdown(msg.text)}"

    @property
    def status(self) -> StatusMessage | None:
        """The last message reported."""
        return self.messages[-1] if self.messages else None

    def report(self, text: str, *, level: str = "info", client_id: int | None = None, notify: bool | None = None) -> None:
        """Show ``text`` in the status line (and, for warnings/errors, as a notification).

        ``client_id`` sends the notification to that browser only; ``None`` to every browser
        of this session. A report never raises out of a cancelled job's cleanup.
        """
        if level not in ("info", "warning", "error"):
            raise BadInput(f"status level must be info, warning or error, got {level!r}")
        msg = StatusMessage(level, str(text))
        self.messages.append(msg)
        self._reports += 1
        getattr(log, {"info": "info", "warning": "warning", "error": "error"}[level])("%s", msg.text)
        if not self.running:
            return
        if self._status_widget is not None:
            self._status_widget.content = self._status_markdown(msg)
        if notify if notify is not None else level != "info":
            title = {"info": "smartshapes", "warning": "Warning", "error": "Error"}[level]
            color = {"info": "blue", "warning": "yellow", "error": "red"}[level]
            self.notify(title, msg.text, color=color, client_id=client_id)

    def report_exception(self, exc: BaseException, *, client_id: int | None = None) -> None:
        """Show an exception: its message for a SmartShapesError, ``internal error: ...`` otherwise."""
        if isinstance(exc, SmartShapesError):
            text = str(exc)
        else:
            log.error("internal error in an editor callback", exc_info=(type(exc), exc, exc.__traceback__))
            text = f"internal error: {type(exc).__name__}: {exc} (the traceback is in the log)"
        try:
            self.report(text, level="error", client_id=client_id)
        except BaseException:  # reporting must never raise out of a callback
            log.exception("could not show an error in the status line")

    def _audience_clients(self, client_id: int | None = None) -> list[Any]:
        if self._core.server is None or self._audience == "none":
            return []
        clients = self._core.server.get_clients()
        if isinstance(self._audience, int):
            return [clients[self._audience]] if self._audience in clients else []
        return [c for cid, c in clients.items() if client_id is None or cid == client_id]

    def notify(
        self, title: str, body: str, *, color: str | None = None, client_id: int | None = None, auto_close_seconds: float | None = 8.0
    ) -> None:
        """A notification (toast) at the top left of this session's browser(s) (``client_id``: one)."""
        self._toasts = self._toasts[-20:]
        for client in self._audience_clients(client_id):
            self._toasts.append(client.add_notification(title, body, color=color, auto_close_seconds=auto_close_seconds))

    def clear_notifications(self) -> None:
        """Close every notification this session showed (on a page switch: old errors are stale)."""
        toasts, self._toasts = self._toasts, []
        for t in toasts:
            try:
                t.remove()
            except Exception:  # already closed, or the tab went away
                log.debug("notification already gone", exc_info=True)

    def send_download(self, filename: str, content: bytes, *, client_id: int | None = None) -> None:
        """Offer ``content`` to the browser as a file download named ``filename``."""
        clients = self.server.get_clients()
        target = self.client_id if self.client_id is not None else client_id
        if target is not None:
            if target not in clients:
                raise EditorError("the browser that asked for the download has disconnected")
            clients[target].send_file_download(filename, content, save_immediately=True)
        else:
            self.server.send_file_download(filename, content, save_immediately=True)

    # --- clients and camera -----------------------------------------------------------------------
    def clients(self) -> list[int]:
        """Ids of the connected browsers (all of them, whatever this adapter's scope)."""
        return sorted(self._core.server.get_clients()) if self._core.server is not None else []

    def client_camera(self, client_id: int | None = None) -> CameraView | None:
        """The camera of a browser (this tab's, else the first one), ``None`` until it reported one."""
        if self._core.server is None:
            return None
        clients = self.server.get_clients()
        if client_id is None:
            client_id = self.client_id
        if not clients or (client_id is not None and client_id not in clients):
            return None
        client = clients[client_id] if client_id is not None else clients[min(clients)]
        cam = client.camera
        try:
            return CameraView(
                np.asarray(cam.position, dtype=np.float64).copy(),
                np.asarray(cam.wxyz, dtype=np.float64).copy(),
                np.asarray(cam.look_at, dtype=np.float64).copy(),
                float(cam.fov),
                int(cam.image_width),
                int(cam.image_height),
            )
        except AssertionError:  # viser asserts until the browser sent its first camera message
            return None

    def set_camera(self, position: Any, look_at: Any, *, up: Any = (0.0, 0.0, 1.0), fov: float | None = None) -> None:
        """Point the camera of this session's browser(s) (a shared session: also of later ones).

        The clipping planes follow the view distance ``d`` (near ``d / 2000``, far ``50 d``, at
        least viser's 1000), so a kilometre-wide terrain is not cut off.
        """
        position, look_at, up = _vec(position, 3), _vec(look_at, 3), _vec(up, 3)
        distance = float(np.linalg.norm(position - look_at))
        if not np.isfinite(distance) or distance <= 0:
            raise BadInput(f"camera position {position.tolist()} and look_at {look_at.tolist()} must be finite and differ")
        self.camera_request = (position, look_at)
        near, far = max(1e-3, distance / 2000.0), max(1000.0, 50.0 * distance)
        with self._guard():
            if self._audience == "all":
                cam = self.server.initial_camera
                cam.position, cam.look_at, cam.up = tuple(position), tuple(look_at), tuple(up)
                cam.near, cam.far = near, far
                if fov is not None:
                    cam.fov = float(fov)
            for client in self._audience_clients():
                with client.atomic():
                    c = client.camera
                    c.near, c.far = near, far
                    c.up_direction = tuple(up)
                    c.position = tuple(position)
                    c.look_at = tuple(look_at)  # after position: setting position shifts look_at
                    if fov is not None:
                        c.fov = float(fov)

    def atomic(self) -> contextlib.AbstractContextManager[None]:
        """Group scene/GUI updates so browsers apply them together (e.g. visibility toggles)."""
        if self._core.server is None:
            return contextlib.nullcontext()
        if isinstance(self._audience, int):
            try:
                return self._client().atomic()
            except EditorError:
                return contextlib.nullcontext()
        return self._core.server.atomic()

    # --- scene ------------------------------------------------------------------------------------
    @property
    def _scene(self) -> Any:
        check_cancelled()
        return self._client().scene if isinstance(self._audience, int) else self.server.scene

    def set_up_direction(self, direction: str = "+z") -> None:
        with self._guard():
            self._scene.set_up_direction(direction)

    def on_scene_click(self, fn: Callable[[ClickEvent], None]) -> Callable[[ClickEvent], None]:
        """Call ``fn(ClickEvent)`` (``node=None``) for clicks anywhere in the 3D view."""

        def convert(e: Any) -> ClickEvent:
            return ClickEvent(
                e.client_id, _vec(e.ray_origin, 3), _vec(e.ray_direction, 3), (float(e.screen_pos[0]), float(e.screen_pos[1])), None, e.modifier, None
            )

        self._scene.on_click()(self._handler(fn, convert, label="click"))
        return fn

    def _cached(self, name: str, digest: str) -> SceneNode | None:
        """The node already sent under ``name`` with this content (None: send it)."""
        sent = self._sent.get(name)
        if sent is not None and sent.digest == digest:
            return sent.node
        return None

    def _remember(self, name: str, digest: str, node: SceneNode) -> SceneNode:
        prefix = name.rstrip("/") + "/"
        for other in [k for k in self._sent if k.startswith(prefix)]:
            del self._sent[other]  # viser replaced the node: its children went with it
        self._sent[name] = _Sent(digest, node)
        return node

    def _touched(self, name: str) -> None:
        """A node changed after it was sent: the next add under its name sends it again."""
        sent = self._sent.get(name)
        if sent is not None:
            sent.digest = ""

    def _forget(self, name: str) -> None:
        prefix = name.rstrip("/") + "/"
        for other in [k for k in self._sent if k == name or k.startswith(prefix)]:
            del self._sent[other]

    def _claim(self, node: SceneNode, kind: str, fn: Callable[..., Any]) -> bool:
        """False when ``fn`` already handles ``kind`` events of this very (unchanged, not resent) node."""
        sent = self._sent.get(node.name)
        if sent is None or sent.node is not node:
            return True
        key = (kind, getattr(fn, "__func__", fn), id(getattr(fn, "__self__", None)))
        if key in sent.callbacks:
            return False
        sent.callbacks[key] = True
        return True

    @property
    def sent_nodes(self) -> int:
        """How many scene nodes were actually (re)sent to the browser so far (for latency tests)."""
        return self._sends

    _sends = 0

    def _count_send(self) -> None:
        self._sends += 1

    def add_frame(
        self, name: str, *, visible: bool = True, position: Any = (0, 0, 0), wxyz: Any = (1, 0, 0, 0), show_axes: bool = False
    ) -> SceneNode:
        """A group node: its children follow its pose and visibility."""
        with self._guard():
            h = self._scene.add_frame(name, show_axes=show_axes, visible=visible, position=tuple(_vec(position, 3)), wxyz=tuple(_vec(wxyz, 4)))
            self._forget(name)
            self._count_send()
            return SceneNode(self, h, name)

    def add_mesh(
        self,
        name: str,
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        color: Any = (90, 200, 255),
        vertex_colors: np.ndarray | None = None,
        flat_shading: bool = False,
        opacity: float | None = None,
        side: str = "front",
        visible: bool = True,
        position: Any = (0, 0, 0),
        wxyz: Any = (1, 0, 0, 0),
        lit: bool = True,
    ) -> SceneNode:
        """A triangle mesh, one colour or per-vertex colours.

        A mesh sent again under the same name with the same arrays and options is not resent
        (the browser already shows it): pages may redraw everything and only what changed
        travels.

        Parameters
        ----------
        vertices : (V, 3) float array
            Vertex positions; non-finite vertices are allowed only if no face uses them (they
            are dropped).
        faces : (F, 3) int array
        color : (3,) ints 0-255
            Colour of the whole mesh (ignored when ``vertex_colors`` is given).
        vertex_colors : (V, 3) or (V, 4) uint8 array, optional
            Per-vertex colours; the mesh is then sent as GLB.
        lit : bool
            False draws per-vertex colours as they are, without lighting (colours with their own
            shading baked in, like a hillshaded terrain): an unlit material costs a fraction of a
            lit one in a software-rendered browser (issue 18, item 11).
        """
        V, F, kept = self._mesh_arrays(name, vertices, faces)
        pose = {"visible": visible, "position": tuple(_vec(position, 3)), "wxyz": tuple(_vec(wxyz, 4))}
        colors = None
        if vertex_colors is not None:
            colors = np.asarray(vertex_colors)
            if colors.shape[0] != np.asarray(vertices).shape[0] or colors.ndim != 2 or colors.shape[1] not in (3, 4):
                raise BadInput(f"{name}: vertex_colors must be (V, 3) or (V, 4) with V = {np.asarray(vertices).shape[0]}, got {colors.shape}")
            colors = colors[kept]
            if colors.dtype.kind == "f":
                colors = np.clip(np.round(colors * 255.0), 0, 255)
            colors = colors.astype(np.uint8)
            if len(colors) and colors.shape[1] == 3 and (colors == colors[0]).all():
                color, colors = tuple(int(c) for c in colors[0]), None  # one colour: a plain mesh, no GLB to encode and parse
        style = _digest(
            "mesh-style", colors is None, _rgb(color) if colors is None else None, flat_shading, opacity, side, pose, lit or colors is None
        )
        digest = style + ":" + _digest("mesh", V, F, colors if colors is not None else 0)
        with self._guard():
            cached = self._cached(name, digest)
            if cached is not None:
                return cached
            sent = self._sent.get(name)
            if colors is None and sent is not None and sent.digest.startswith(style + ":") and isinstance(sent.node._handle, viser.MeshHandle):
                # same node, same look, new geometry (a drag): update its arrays in place -- the
                # browser refills the existing buffers instead of building a new mesh and material
                h = sent.node._handle
                with self.atomic():
                    h.vertices = V
                    h.faces = F
                sent.digest = digest
                self._count_send()
                return sent.node
            if colors is None:
                h = self._scene.add_mesh_simple(name, V, F, color=_rgb(color), flat_shading=flat_shading, opacity=opacity, side=side, **pose)
            elif lit:
                mesh = trimesh.Trimesh(V, F, vertex_colors=colors, process=False)
                h = self._scene.add_mesh_trimesh(name, mesh, **pose)
            else:
                h = self._scene.add_glb(name, _unlit_glb(V, F, colors, double_sided=side == "double"), **pose)
            self._count_send()
            return self._remember(name, digest, SceneNode(self, h, name))

    def add_tiled_mesh(
        self, name: str, vertices: np.ndarray, faces: np.ndarray, *, tiles: int = 4, vertex_colors: np.ndarray | None = None, **options: Any
    ) -> list[SceneNode]:
        """A big mesh as ``tiles`` x ``tiles`` meshes ``name/t<i>_<j>`` cut by face centre in x, y.

        Each tile is an :meth:`add_mesh` of its own, so an edit that changes a part of the mesh
        (a waterfall carving its channel into the terrain) sends only the tiles it touched (issue
        18, item 11). Tiles are cut on a grid over the vertices' x, y bounds, so the same mesh
        shape always gives the same tiles; tiles left empty are removed. Returns the nodes sent.
        """
        V = np.asarray(vertices, dtype=np.float64)
        F = np.asarray(faces)
        if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
            raise BadInput(f"{name}: vertices must be (V, 3) and faces (F, 3), got {V.shape} and {F.shape}")
        n = max(1, int(tiles))
        ok = np.isfinite(V).all(axis=1)
        lo, hi = (V[ok, :2].min(axis=0), V[ok, :2].max(axis=0)) if ok.any() else (np.zeros(2), np.ones(2))
        C = V[F].mean(axis=1)[:, :2] if len(F) else np.zeros((0, 2))
        cell = np.clip(((C - lo) / np.maximum(hi - lo, 1e-12) * n).astype(np.int64), 0, n - 1) if len(F) else np.zeros((0, 2), np.int64)
        key = cell[:, 0] * n + cell[:, 1]
        nodes = []
        for t in range(n * n):
            tile = f"{name}/t{t // n}_{t % n}"
            Ft = F[key == t]
            if not len(Ft):
                self.remove(tile)
                continue
            used, inverse = np.unique(Ft.ravel(), return_inverse=True)
            colors = None if vertex_colors is None else np.asarray(vertex_colors)[used]
            nodes.append(self.add_mesh(tile, V[used], inverse.reshape(-1, 3), vertex_colors=colors, **options))
        return nodes

    def add_trimesh(
        self, name: str, mesh: trimesh.Trimesh, *, visible: bool = True, position: Any = (0, 0, 0), wxyz: Any = (1, 0, 0, 0)
    ) -> SceneNode:
        """A :class:`trimesh.Trimesh` with its visuals (vertex colours, texture), sent as GLB."""
        with self._guard():
            h = self._scene.add_mesh_trimesh(name, mesh, visible=visible, position=tuple(_vec(position, 3)), wxyz=tuple(_vec(wxyz, 4)))
            self._forget(name)
            self._count_send()
            return SceneNode(self, h, name)

    @staticmethod
    def _mesh_arrays(name: str, vertices: Any, faces: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Validated float32 vertices, uint32 faces and the indices of the vertices kept."""
        V = np.asarray(vertices, dtype=np.float32)
        F = np.asarray(faces)
        if V.ndim != 2 or V.shape[1] != 3:
            raise BadInput(f"{name}: vertices must be (V, 3), got {V.shape}")
        if F.ndim != 2 or F.shape[1] != 3 or F.dtype.kind not in "iu":
            raise BadInput(f"{name}: faces must be an (F, 3) integer array, got {F.shape} {F.dtype}")
        if F.size and (F.min() < 0 or F.max() >= len(V)):
            raise BadInput(f"{name}: faces index vertices outside 0..{len(V) - 1}")
        bad = ~np.isfinite(V).all(axis=1)
        keep = np.flatnonzero(~bad)
        if bad.any():
            if bad[F].any():
                raise BadInput(f"{name}: {int(bad[F].any(axis=1).sum())} faces use NaN or infinite vertices")
            remap = np.full(len(V), -1, dtype=np.int64)
            remap[keep] = np.arange(len(keep))
            V, F = V[keep], remap[F]
        return V, F.astype(np.uint32), keep

    def add_batched_meshes(
        self,
        name: str,
        vertices: np.ndarray,
        faces: np.ndarray,
        positions: np.ndarray,
        *,
        wxyzs: np.ndarray | None = None,
        scales: np.ndarray | None = None,
        colors: Any = (90, 200, 255),
        visible: bool = True,
    ) -> SceneNode:
        """``N`` instances of one mesh in one node; clicks and drags report ``instance_index``.

        positions : (N, 3); wxyzs : (N, 4), identity by default; scales : (N,) or (N, 3);
        colors : one (3,) colour or (N, 3) uint8. When only the instances change (same mesh,
        any count), the node is updated in place: only the instance arrays travel.
        """
        V, F, _ = self._mesh_arrays(name, vertices, faces)
        P = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
        n = len(P)
        Q = np.tile(np.array([1, 0, 0, 0], np.float32), (n, 1)) if wxyzs is None else np.asarray(wxyzs, np.float32).reshape(n, 4)
        C = np.asarray(colors)
        batched_colors = _rgb(C) if C.ndim == 1 else C.astype(np.uint8).reshape(n, 3)
        S = None if scales is None else np.asarray(scales, np.float32)
        shape = _digest("batch-shape", V, F, S is None, C.ndim, visible)
        digest = shape + ":" + _digest("batch", P, Q, S if S is not None else 0, np.asarray(batched_colors))
        with self._guard():
            cached = self._cached(name, digest)
            if cached is not None:
                return cached
            sent = self._sent.get(name)
            if sent is not None and sent.digest.startswith(shape + ":") and not sent.node._handle._impl.removed:
                # same mesh: move the instances (the browser resizes its instance buffers when the
                # count changed) instead of building a new instanced mesh and its BVH
                h = sent.node._handle
                with self.atomic():
                    h.batched_positions, h.batched_wxyzs = P, Q
                    if S is not None:
                        h.batched_scales = S
                    h.batched_colors = np.asarray(batched_colors, np.uint8)
                sent.digest = digest
                self._count_send()
                return sent.node
            h = self._scene.add_batched_meshes_simple(
                name,
                V,
                F,
                batched_wxyzs=Q,
                batched_positions=P,
                batched_scales=S,
                batched_colors=batched_colors,
                lod="off",
                visible=visible,
            )
            self._count_send()
            return self._remember(name, digest, SceneNode(self, h, name))

    def add_point_cloud(
        self,
        name: str,
        points: np.ndarray,
        colors: Any,
        *,
        point_size: float = 0.05,
        shape: str = "square",
        shading: str = "gradient",
        visible: bool = True,
    ) -> SceneNode:
        """Points (N, 3) with one colour or (N, 3) uint8 colours. Point clouds cannot be clicked.

        ``point_size`` is in world units; ``shape`` is square, diamond, circle, rounded or sparkle
        and ``shading`` flat or gradient. A cloud sent again with the same look and new points is
        updated in place (only the arrays travel).
        """
        P = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        C = np.asarray(colors)
        C = np.broadcast_to(np.asarray(_rgb(C), np.uint8), P.shape) if C.ndim == 1 else C.astype(np.uint8)
        C = np.ascontiguousarray(C)
        style = _digest("points-style", float(point_size), str(shape), str(shading), visible)
        digest = style + ":" + _digest("points", P, C)
        with self._guard():
            cached = self._cached(name, digest)
            if cached is not None:
                return cached
            sent = self._sent.get(name)
            if (
                sent is not None
                and sent.digest.startswith(style + ":")
                and isinstance(sent.node._handle, viser.PointCloudHandle)
                and not sent.node._handle._impl.removed
            ):
                h = sent.node._handle
                with self.atomic():
                    h.points = P
                    h.colors = C
                sent.digest = digest
                self._count_send()
                return sent.node
            h = self._scene.add_point_cloud(
                name,
                P,
                C,
                point_size=float(point_size),
                point_shape=shape,
                point_shading=shading,
                precision="float32",
                visible=visible,  # type: ignore[arg-type]
            )
            self._count_send()
            return self._remember(name, digest, SceneNode(self, h, name))

    def add_line_segments(
        self, name: str, segments: np.ndarray, colors: Any = (20, 20, 20), *, thickness: float = 2.0, screen_units: bool = True, visible: bool = True
    ) -> SceneNode:
        """Line segments (N, 2, 3); ``thickness`` in pixels (``screen_units``) or world units."""
        S = np.asarray(segments, dtype=np.float32)
        if S.ndim != 3 or S.shape[1:] != (2, 3):
            raise BadInput(f"{name}: segments must be (N, 2, 3), got {S.shape}")
        C = np.asarray(colors)
        C = _rgb(C) if C.ndim == 1 else C.astype(np.uint8)
        digest = _digest("lines", S, C if isinstance(C, np.ndarray) else np.asarray(C), float(thickness), screen_units, visible)
        with self._guard():
            cached = self._cached(name, digest)
            if cached is not None:
                return cached
            h = self._scene.add_line_segments(
                name, S, C, thickness=float(thickness), thickness_units="screen" if screen_units else "world", visible=visible
            )
            self._count_send()
            return self._remember(name, digest, SceneNode(self, h, name))

    def add_spline(
        self, name: str, points: np.ndarray, *, color: Any = (20, 20, 20), thickness: float = 3.0, closed: bool = False, visible: bool = True
    ) -> SceneNode:
        """A Catmull-Rom spline through ``points`` (N, 3); thickness in pixels."""
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        with self._guard():
            h = self._scene.add_spline_catmull_rom(
                name, P, closed=closed, thickness=float(thickness), thickness_units="screen", color=_rgb(color), visible=visible
            )
            self._forget(name)
            self._count_send()
            return SceneNode(self, h, name)

    def add_image(
        self, name: str, image: np.ndarray, width: float, height: float, *, position: Any = (0, 0, 0), wxyz: Any = (1, 0, 0, 0), visible: bool = True
    ) -> SceneNode:
        """An (H, W, 3|4) uint8 image as a ``width`` x ``height`` rectangle in the node's xy plane.

        Row 0 of ``image`` is drawn at the rectangle's **+y** edge and column 0 at its -x edge, so
        a north-up picture (row 0 = north) seen from above (z up) is the right way up. viser's
        image node shows row 0 at -y (it is a camera-frustum image, y down), so the rows are
        flipped here.
        """
        img = np.ascontiguousarray(np.asarray(image)[::-1])
        digest = _digest("image", img, float(width), float(height), tuple(_vec(position, 3)), tuple(_vec(wxyz, 4)), visible)
        with self._guard():
            cached = self._cached(name, digest)
            if cached is not None:
                return cached
            h = self._scene.add_image(
                name, img, float(width), float(height), position=tuple(_vec(position, 3)), wxyz=tuple(_vec(wxyz, 4)), visible=visible
            )
            self._count_send()
            return self._remember(name, digest, SceneNode(self, h, name))

    def add_gizmo(
        self, name: str, *, scale: float = 1.0, position: Any = (0, 0, 0), wxyz: Any = (1, 0, 0, 0), rotations: bool = True, visible: bool = True
    ) -> SceneNode:
        """Transform controls; listen with :meth:`SceneNode.on_change`.

        A gizmo added again under the same name with the same scale and options is moved, not
        built again (the browser keeps its controls; only the pose travels).
        """
        digest = _digest("gizmo", float(scale), bool(rotations), bool(visible))
        with self._guard():
            cached = self._cached(name, digest)
            if cached is not None and not cached._handle._impl.removed:
                with self.atomic():
                    cached._handle.position = tuple(_vec(position, 3))
                    cached._handle.wxyz = tuple(_vec(wxyz, 4))
                self._sent[name].digest = digest  # a pose set here is not a change of content
                return cached
            h = self._scene.add_transform_controls(
                name,
                scale=float(scale),
                disable_rotations=not rotations,
                position=tuple(_vec(position, 3)),
                wxyz=tuple(_vec(wxyz, 4)),
                visible=visible,
            )
            self._count_send()
            return self._remember(name, digest, SceneNode(self, h, name))

    def add_label(self, name: str, text: str, *, position: Any = (0, 0, 0), visible: bool = True) -> SceneNode:
        with self._guard():
            h = self._scene.add_label(name, str(text), position=tuple(_vec(position, 3)), visible=visible)
            self._forget(name)
            self._count_send()
            return SceneNode(self, h, name)

    def add_grid(
        self, name: str, *, width: float = 10.0, height: float = 10.0, cell_size: float = 1.0, position: Any = (0, 0, 0), visible: bool = True
    ) -> SceneNode:
        with self._guard():
            h = self._scene.add_grid(
                name,
                width=float(width),
                height=float(height),
                plane="xy",
                cell_size=float(cell_size),
                section_size=float(cell_size) * 5,
                position=tuple(_vec(position, 3)),
                visible=visible,
            )
            self._forget(name)
            self._count_send()
            return SceneNode(self, h, name)

    def remove(self, name: str) -> None:
        """Remove the scene node called ``name`` (and its children); no-op if there is none."""
        with self._guard():
            self._forget(name)
            handle = self._scene.get_handle_by_name(name)
            if handle is not None:
                handle.remove()

    # --- GUI --------------------------------------------------------------------------------------
    @property
    def _gui(self) -> Any:
        check_cancelled()
        return self._client().gui if isinstance(self._audience, int) else self.server.gui

    def folder(self, label: str, *, expanded: bool = True, visible: bool = True) -> Container:
        with self._guard():
            return Container(self._gui.add_folder(label, expand_by_default=expanded, visible=visible), label)

    def tab_group(self) -> Container:
        """Tabs: ``with group.tab("Tree"): ...``."""
        with self._guard():
            return Container(self._gui.add_tab_group(), "tabs")

    def modal(self, title: str) -> Container:
        """A modal dialog; put widgets in it with ``with``, close it with ``remove()``."""
        with self._guard():
            return Container(self._gui.add_modal(title), title)

    def markdown(self, content: str, *, visible: bool = True) -> Widget:
        with self._guard():
            return Widget(self, self._gui.add_markdown(content, visible=visible))

    def button(
        self,
        label: str,
        on_click: Callable[[ValueEvent], None] | None = None,
        *,
        hint: str | None = None,
        color: str | None = None,
        disabled: bool = False,
        urgent: bool = False,
    ) -> Widget:
        with self._guard():
            w = Widget(self, self._gui.add_button(label, hint=hint, color=color, disabled=disabled), label)
        if on_click is not None:
            w.on_click(on_click, urgent=urgent)
        return w

    def slider(
        self,
        label: str,
        min: float,
        max: float,
        step: float,
        value: float,
        on_change: Callable[[ValueEvent], None] | None = None,
        *,
        hint: str | None = None,
    ) -> Widget:
        with self._guard():
            w = Widget(self, self._gui.add_slider(label, min=min, max=max, step=step, initial_value=value, hint=hint), label)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def number(
        self,
        label: str,
        value: float,
        on_change: Callable[[ValueEvent], None] | None = None,
        *,
        min: float | None = None,
        max: float | None = None,
        gt: float | None = None,
        integer: bool | None = None,
        step: float | None = None,
        hint: str | None = None,
    ) -> Widget:
        """A number field whose every typed value is checked at once (see :class:`Widget`).

        ``min``/``max`` are inclusive, ``gt`` an exclusive lower bound; ``integer`` (default:
        an integer ``value`` with a whole ``step``) asks for a whole number. The browser's field
        is not clamped: a bad value is refused with a message naming the field and the rule, and
        the field shows the value in use again.
        """
        if integer is None:
            integer = isinstance(value, (int, np.integer)) and not isinstance(value, bool) and (step is None or float(step).is_integer())
        rule = number_rule(label, min=min, max=max, gt=gt, integer=bool(integer))
        with self._guard():
            h = self._gui.add_number(label, initial_value=value, step=step, hint=hint)
            if not integer and getattr(h, "precision", 4) < 4:
                h.precision = 4  # viser limits typed decimals to the step's: a radius of 0.5 must be typeable
            w = Widget(self, h, label, rule=rule)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def text(self, label: str, value: str = "", on_change: Callable[[ValueEvent], None] | None = None, *, hint: str | None = None) -> Widget:
        with self._guard():
            w = Widget(self, self._gui.add_text(label, initial_value=value, hint=hint), label)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def dropdown(
        self,
        label: str,
        options: Sequence[str],
        value: str | None = None,
        on_change: Callable[[ValueEvent], None] | None = None,
        *,
        hint: str | None = None,
        urgent: bool = False,
    ) -> Widget:
        if not options:
            raise BadInput(f"dropdown {label!r} needs at least one option")
        with self._guard():
            w = Widget(self, self._gui.add_dropdown(label, tuple(options), initial_value=value, hint=hint), label)
        if on_change is not None:
            w.on_change(on_change, urgent=urgent)
        return w

    def checkbox(self, label: str, value: bool = False, on_change: Callable[[ValueEvent], None] | None = None, *, hint: str | None = None) -> Widget:
        with self._guard():
            w = Widget(self, self._gui.add_checkbox(label, initial_value=bool(value), hint=hint), label)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def upload_button(
        self, label: str, on_upload: Callable[[UploadEvent], None] | None = None, *, mime_type: str = "*/*", hint: str | None = None
    ) -> Widget:
        with self._guard():
            w = Widget(self, self._gui.add_upload_button(label, mime_type=mime_type, hint=hint), label)
        if on_upload is not None:
            w.on_upload(on_upload)
        return w

    def set_slider_range(self, widget: Widget, min: float, max: float) -> None:
        """Change a slider's range (e.g. the frame slider when a sequence of another length opens)."""
        if not (np.isfinite(min) and np.isfinite(max)) or max < min:
            raise BadInput(f"slider range must be finite with min <= max, got {min!r}..{max!r}")
        handle = widget._handle
        with self._guard(), self.atomic():
            if handle.min != min:
                handle.min = min
            if handle.max != max:
                handle.max = max
            if handle.value > max or handle.value < min:
                handle.value = (
                    float(np.clip(handle.value, min, max)) if isinstance(handle.value, float) else type(handle.value)(np.clip(handle.value, min, max))
                )


# --- the access guard's hook into viser's server ------------------------------------------------
_GUARD_LOCK = threading.Lock()


@contextlib.contextmanager
def _guarded_websockets(guard: Any):
    """Make the ``websockets`` server viser creates inside this block check ``guard`` first.

    viser 1.1.1 builds its server with ``websockets.asyncio.server.serve(handler, ...,
    process_request=viser_http_server)`` in its own thread and offers no hook for the handshake.
    While viser starts (until its port is bound, which :class:`viser.ViserServer` waits for) we
    swap ``serve`` for a wrapper that puts :meth:`AccessGuard.check` in front of viser's
    ``process_request``: refused requests get 403 and never reach viser; accepted HTTP requests
    reach it with the token removed from the path. Nothing connects before the guard is in place.
    """
    import websockets.asyncio.server as ws_server
    from websockets.datastructures import Headers
    from websockets.http11 import Request, Response

    def guarded(viser_process_request: Any) -> Callable[[Any, Any], Any]:
        def process_request(connection: Any, request: Any) -> Any:
            try:
                decision = guard.check(request.headers, request.path)
            except Exception:  # never let a malformed request reach viser unchecked
                log.exception("editor access check failed")
                decision = (500, "access check failed")
            if isinstance(decision, tuple):
                status, reason = decision
                log.warning("editor: refused a request (%s)", reason)
                body = guard.refused_body() if status == 403 else reason.encode()
                return Response(
                    status,
                    "Forbidden" if status == 403 else reason,
                    Headers({"Content-Type": "text/html; charset=utf-8", "Content-Length": str(len(body))}),
                    body,
                )
            if (request.headers.get("Upgrade") or "").lower() == "websocket":
                return None  # the handshake goes on, to viser's handler
            response = viser_process_request(connection, Request(path=decision, headers=request.headers)) if viser_process_request else None
            if response is not None:
                response.headers["X-Frame-Options"] = "DENY"
                response.headers["Content-Security-Policy"] = "frame-ancestors 'none'"
                response.headers["Referrer-Policy"] = "no-referrer"
                response.headers["Cache-Control"] = "no-store"
            return response

        return process_request

    original = ws_server.serve

    def serve(*args: Any, **kwargs: Any) -> Any:
        kwargs["process_request"] = guarded(kwargs.get("process_request"))
        return original(*args, **kwargs)

    with _GUARD_LOCK:
        ws_server.serve = serve  # type: ignore[assignment]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[assignment]
