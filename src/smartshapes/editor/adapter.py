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
import io
import logging
import re
import threading
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh
import viser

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


# --- wrappers -------------------------------------------------------------------------------------
class Widget:
    """A GUI input or display element (button, slider, text, markdown, ...).

    ``value`` reads and writes the element's value; writing does not fire :meth:`on_change`.
    """

    def __init__(self, adapter: "ViserAdapter", handle: Any, label: str = ""):
        self._adapter = adapter
        self._handle = handle
        self.label = label

    @property
    def value(self) -> Any:
        return self._handle.value

    @value.setter
    def value(self, value: Any) -> None:
        self._handle.value = value

    @property
    def visible(self) -> bool:
        return bool(self._handle.visible)

    @visible.setter
    def visible(self, visible: bool) -> None:
        self._handle.visible = bool(visible)

    @property
    def disabled(self) -> bool:
        return bool(self._handle.disabled)

    @disabled.setter
    def disabled(self, disabled: bool) -> None:
        self._handle.disabled = bool(disabled)

    @property
    def content(self) -> str:
        """Text of a markdown element."""
        return self._handle.content

    @content.setter
    def content(self, content: str) -> None:
        self._handle.content = content

    @property
    def options(self) -> tuple[str, ...]:
        """Choices of a dropdown."""
        return tuple(self._handle.options)

    @options.setter
    def options(self, options: Sequence[str]) -> None:
        self._handle.options = tuple(options)

    def on_change(self, fn: Callable[[ValueEvent], None]) -> Callable[[ValueEvent], None]:
        """Call ``fn(ValueEvent)`` when the user changes the value in the browser (decorator)."""
        self._handle.on_update(self._adapter._handler(fn, self._value_event))
        return fn

    def on_click(self, fn: Callable[[ValueEvent], None]) -> Callable[[ValueEvent], None]:
        """Call ``fn(ValueEvent)`` when the user presses this button (decorator)."""
        self._handle.on_click(self._adapter._handler(fn, self._value_event))
        return fn

    def on_upload(self, fn: Callable[[UploadEvent], None]) -> Callable[[UploadEvent], None]:
        """Call ``fn(UploadEvent)`` when the user uploads a file with this button (decorator)."""

        def convert(event: Any) -> UploadEvent:
            f = event.target.value
            return UploadEvent(event.client_id, str(f.name), bytes(f.content))

        self._handle.on_upload(self._adapter._handler(fn, convert))
        return fn

    def _value_event(self, event: Any) -> ValueEvent:
        return ValueEvent(event.client_id, event.target.value, self.label)

    def remove(self) -> None:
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
        self._handle.visible = bool(visible)

    @property
    def position(self) -> np.ndarray:
        return np.asarray(self._handle.position, dtype=np.float64)

    @position.setter
    def position(self, position: Any) -> None:
        self._handle.position = tuple(_vec(position, 3))

    @property
    def wxyz(self) -> np.ndarray:
        return np.asarray(self._handle.wxyz, dtype=np.float64)

    @wxyz.setter
    def wxyz(self, wxyz: Any) -> None:
        self._handle.wxyz = tuple(_vec(wxyz, 4))

    def update(self, **props: Any) -> None:
        """Reassign node properties (``points=``, ``colors=``, ``image=``, ``batched_positions=``...).

        viser resends the whole array of each property, so update big geometry sparingly.
        """
        with self._adapter.atomic():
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

        self._handle.on_click(self._adapter._handler(fn, convert))
        return fn

    def on_drag(
        self, fn: Callable[[DragEvent], None], *, button: str = "left", modifier: str | None = None
    ) -> Callable[[DragEvent], None]:
        """Call ``fn(DragEvent)`` for each phase of a drag that starts on this node."""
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

        self._handle.on_drag(button, modifier=modifier)(self._adapter._handler(fn, convert))
        return fn

    def on_change(self, fn: Callable[[GizmoEvent], None]) -> Callable[[GizmoEvent], None]:
        """Call ``fn(GizmoEvent)`` when the user moves this gizmo (transform controls only)."""
        name = self.name

        def convert(e: Any) -> GizmoEvent:
            return GizmoEvent(e.client_id, str(e.phase), name, _vec(e.target.position, 3), _vec(e.target.wxyz, 4))

        self._handle.on_update(self._adapter._handler(fn, convert))
        return fn

    def remove(self) -> None:
        self._handle.remove()

    def __repr__(self) -> str:
        return f"SceneNode({type(self._handle).__name__}, {self.name!r})"


# --- the adapter -----------------------------------------------------------------------------------
class ViserAdapter:
    """A viser server and everything the editor pages need from it.

    Parameters
    ----------
    label : str
        Title shown at the top of the GUI panel.

    Examples
    --------
    >>> ui = ViserAdapter()
    >>> url = ui.start(port=0)          # doctest: +SKIP
    >>> ui.add_mesh("/box", V, F)       # doctest: +SKIP
    >>> ui.stop()                       # doctest: +SKIP
    """

    def __init__(self, label: str = "smartshapes"):
        self.label = label
        self._server: Any = None
        self._worker: ThreadPoolExecutor | None = None
        self._worker_thread: int | None = None
        self._status_widget: Widget | None = None
        self.messages: deque[StatusMessage] = deque(maxlen=200)
        self.host = "127.0.0.1"
        self.port: int | None = None
        self.guard: Any = None  # the AccessGuard of the running server
        self.workspace: Any = None  # the Workspace server-side paths are confined to (set by the app)

    # --- lifecycle --------------------------------------------------------------------------------
    def start(self, host: str = "127.0.0.1", port: int = 8080, token: str | None = None) -> str:
        """Start the server (``port=0``: any free port; a busy port moves to the next free one).

        Every request must carry the session ``token`` in its path and every WebSocket
        handshake must come from the editor's own origin (:class:`~smartshapes.editor.security.AccessGuard`);
        a new random token is drawn when none is given. Returns the URL to open in a browser,
        token included.
        """
        from smartshapes.editor.security import AccessGuard, new_token

        if self._server is not None:
            raise EditorError(f"the editor server is already running at {self.url}")
        if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
            raise BadInput(f"port must be an integer in 0..65535, got {port!r}")
        self.guard = AccessGuard(token or new_token(), host)
        with _guarded_websockets(self.guard), contextlib.redirect_stdout(io.StringIO()):
            # viser prints its own banner; we print the URL
            self._server = viser.ViserServer(host=host, port=port, label=self.label, verbose=False)
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="smartshapes-editor")
        self._worker_thread = self._worker.submit(threading.get_ident).result()
        self.host = host
        self.port = int(self._server.get_port())
        self.guard.port = self.port
        self._server.scene.set_up_direction("+z")
        return self.url

    @property
    def url(self) -> str:
        """``http://HOST:PORT/TOKEN/``: the address of the editor page, session token included."""
        if self.port is None or self.guard is None:
            raise EditorError("the editor server is not running")
        host = "127.0.0.1" if self.host in ("0.0.0.0", "", "::") else self.host
        if ":" in host and not host.startswith("["):
            host = f"[{host}]"
        return f"http://{host}:{self.port}/{self.guard.token}/"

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
        return self._server is not None

    def stop(self) -> None:
        """Stop the server and the editor thread (idempotent)."""
        server, worker = self._server, self._worker
        self._server = self._worker = None
        self._worker_thread = None
        if worker is not None:
            worker.shutdown(wait=True, cancel_futures=True)
        if server is not None:
            with contextlib.redirect_stdout(io.StringIO()):
                server.stop()

    @property
    def server(self) -> Any:
        """The viser server (for this module; pages use the adapter's methods)."""
        if self._server is None:
            raise EditorError("the editor server is not running; call start() first")
        return self._server

    # --- the editor thread ------------------------------------------------------------------------
    def _handler(self, fn: Callable[[Any], None], convert: Callable[[Any], Any]) -> Callable[[Any], Any]:
        """An ``async`` viser callback that queues ``fn(convert(event))`` on the editor thread.

        Events with no client (viser echoing a value assigned from Python) are ignored.
        """

        async def handler(event: Any) -> None:
            client_id = getattr(event, "client_id", None)
            if client_id is None:
                return
            try:
                converted = convert(event)
            except Exception as exc:  # a malformed event must not reach viser's loop
                self.report_exception(exc, client_id=client_id)
                return
            self.run(fn, converted, client_id=client_id)

        handler.__name__ = getattr(fn, "__name__", "handler")
        return handler

    def run(self, fn: Callable[..., Any], *args: Any, client_id: int | None = None) -> Future:
        """Run ``fn(*args)`` on the editor thread, showing any error; returns its future.

        The future's result is ``fn``'s return value, or ``None`` when it raised (the error was
        reported in the status line).
        """
        worker = self._worker
        if worker is None:
            raise EditorError("the editor server is not running")
        return worker.submit(self._run_safely, fn, args, client_id)

    def call(self, fn: Callable[..., Any], *args: Any, timeout: float = 60.0) -> Any:
        """Run ``fn(*args)`` on the editor thread and wait for it; errors are raised, not reported.

        Scripts and tests use this to act as the user would, serialised with browser events.
        """
        if self._worker is None or threading.get_ident() == self._worker_thread:
            return fn(*args)
        return self._worker.submit(fn, *args).result(timeout=timeout)

    def wait_idle(self, timeout: float = 60.0) -> None:
        """Block until every callback queued so far has finished."""
        if self._worker is not None and threading.get_ident() != self._worker_thread:
            self._worker.submit(lambda: None).result(timeout=timeout)

    def _run_safely(self, fn: Callable[..., Any], args: tuple[Any, ...], client_id: int | None) -> Any:
        try:
            return fn(*args)
        except Exception as exc:
            self.report_exception(exc, client_id=client_id)
            return None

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

        ``client_id`` sends the notification to that browser only; ``None`` to every browser.
        """
        if level not in ("info", "warning", "error"):
            raise BadInput(f"status level must be info, warning or error, got {level!r}")
        msg = StatusMessage(level, str(text))
        self.messages.append(msg)
        getattr(log, {"info": "info", "warning": "warning", "error": "error"}[level])("%s", msg.text)
        if self._server is None:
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
        except Exception:  # reporting must never raise out of a callback
            log.exception("could not show an error in the status line")

    def notify(self, title: str, body: str, *, color: str | None = None, client_id: int | None = None, auto_close_seconds: float | None = 8.0) -> None:
        """A notification (toast) at the top left of one browser (``client_id``) or all of them."""
        for cid, client in self.server.get_clients().items():
            if client_id is None or cid == client_id:
                client.add_notification(title, body, color=color, auto_close_seconds=auto_close_seconds)

    def send_download(self, filename: str, content: bytes, *, client_id: int | None = None) -> None:
        """Offer ``content`` to the browser as a file download named ``filename``."""
        clients = self.server.get_clients()
        if client_id is not None:
            if client_id not in clients:
                raise EditorError("the browser that asked for the download has disconnected")
            clients[client_id].send_file_download(filename, content, save_immediately=True)
        else:
            self.server.send_file_download(filename, content, save_immediately=True)

    # --- clients and camera -----------------------------------------------------------------------
    def clients(self) -> list[int]:
        """Ids of the connected browsers."""
        return sorted(self.server.get_clients()) if self._server is not None else []

    def client_camera(self, client_id: int | None = None) -> CameraView | None:
        """The camera of a browser (the first one by default), ``None`` until it reported one."""
        clients = self.server.get_clients()
        if not clients:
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
        """Point the camera of every browser (and of browsers that connect later).

        The clipping planes follow the view distance ``d`` (near ``d / 2000``, far ``50 d``, at
        least viser's 1000), so a kilometre-wide terrain is not cut off.
        """
        position, look_at, up = _vec(position, 3), _vec(look_at, 3), _vec(up, 3)
        distance = float(np.linalg.norm(position - look_at))
        if not np.isfinite(distance) or distance <= 0:
            raise BadInput(f"camera position {position.tolist()} and look_at {look_at.tolist()} must be finite and differ")
        near, far = max(1e-3, distance / 2000.0), max(1000.0, 50.0 * distance)
        cam = self.server.initial_camera
        cam.position, cam.look_at, cam.up = tuple(position), tuple(look_at), tuple(up)
        cam.near, cam.far = near, far
        if fov is not None:
            cam.fov = float(fov)
        for client in self.server.get_clients().values():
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
        if self._server is None:
            return contextlib.nullcontext()
        return self._server.atomic()

    # --- scene ------------------------------------------------------------------------------------
    @property
    def _scene(self) -> Any:
        return self.server.scene

    def set_up_direction(self, direction: str = "+z") -> None:
        self._scene.set_up_direction(direction)

    def on_scene_click(self, fn: Callable[[ClickEvent], None]) -> Callable[[ClickEvent], None]:
        """Call ``fn(ClickEvent)`` (``node=None``) for clicks anywhere in the 3D view."""

        def convert(e: Any) -> ClickEvent:
            return ClickEvent(e.client_id, _vec(e.ray_origin, 3), _vec(e.ray_direction, 3), (float(e.screen_pos[0]), float(e.screen_pos[1])), None, e.modifier, None)

        self._scene.on_click()(self._handler(fn, convert))
        return fn

    def add_frame(self, name: str, *, visible: bool = True, position: Any = (0, 0, 0), wxyz: Any = (1, 0, 0, 0), show_axes: bool = False) -> SceneNode:
        """A group node: its children follow its pose and visibility."""
        h = self._scene.add_frame(name, show_axes=show_axes, visible=visible, position=tuple(_vec(position, 3)), wxyz=tuple(_vec(wxyz, 4)))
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
    ) -> SceneNode:
        """A triangle mesh, one colour or per-vertex colours.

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
        """
        V, F, kept = self._mesh_arrays(name, vertices, faces)
        pose = {"visible": visible, "position": tuple(_vec(position, 3)), "wxyz": tuple(_vec(wxyz, 4))}
        if vertex_colors is None:
            h = self._scene.add_mesh_simple(name, V, F, color=_rgb(color), flat_shading=flat_shading, opacity=opacity, side=side, **pose)
            return SceneNode(self, h, name)
        colors = np.asarray(vertex_colors)
        if colors.shape[0] != np.asarray(vertices).shape[0] or colors.ndim != 2 or colors.shape[1] not in (3, 4):
            raise BadInput(f"{name}: vertex_colors must be (V, 3) or (V, 4) with V = {np.asarray(vertices).shape[0]}, got {colors.shape}")
        colors = colors[kept]
        if colors.dtype.kind == "f":
            colors = np.clip(np.round(colors * 255.0), 0, 255)
        colors = colors.astype(np.uint8)
        mesh = trimesh.Trimesh(V, F, vertex_colors=colors, process=False)
        return self.add_trimesh(name, mesh, **pose)

    def add_trimesh(self, name: str, mesh: trimesh.Trimesh, *, visible: bool = True, position: Any = (0, 0, 0), wxyz: Any = (1, 0, 0, 0)) -> SceneNode:
        """A :class:`trimesh.Trimesh` with its visuals (vertex colours, texture), sent as GLB."""
        h = self._scene.add_mesh_trimesh(name, mesh, visible=visible, position=tuple(_vec(position, 3)), wxyz=tuple(_vec(wxyz, 4)))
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
        colors : one (3,) colour or (N, 3) uint8.
        """
        V, F, _ = self._mesh_arrays(name, vertices, faces)
        P = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
        n = len(P)
        Q = np.tile(np.array([1, 0, 0, 0], np.float32), (n, 1)) if wxyzs is None else np.asarray(wxyzs, np.float32).reshape(n, 4)
        C = np.asarray(colors)
        batched_colors = _rgb(C) if C.ndim == 1 else C.astype(np.uint8).reshape(n, 3)
        h = self._scene.add_batched_meshes_simple(
            name, V, F, batched_wxyzs=Q, batched_positions=P, batched_scales=None if scales is None else np.asarray(scales, np.float32),
            batched_colors=batched_colors, lod="off", visible=visible,
        )
        return SceneNode(self, h, name)

    def add_point_cloud(self, name: str, points: np.ndarray, colors: Any, *, point_size: float = 0.05, visible: bool = True) -> SceneNode:
        """Points (N, 3) with one colour or (N, 3) uint8 colours. Point clouds cannot be clicked."""
        P = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        C = np.asarray(colors)
        C = np.broadcast_to(np.asarray(_rgb(C), np.uint8), P.shape) if C.ndim == 1 else C.astype(np.uint8)
        h = self._scene.add_point_cloud(name, P, np.ascontiguousarray(C), point_size=float(point_size), precision="float32", visible=visible)
        return SceneNode(self, h, name)

    def add_line_segments(self, name: str, segments: np.ndarray, colors: Any = (20, 20, 20), *, thickness: float = 2.0, screen_units: bool = True, visible: bool = True) -> SceneNode:
        """Line segments (N, 2, 3); ``thickness`` in pixels (``screen_units``) or world units."""
        S = np.asarray(segments, dtype=np.float32)
        if S.ndim != 3 or S.shape[1:] != (2, 3):
            raise BadInput(f"{name}: segments must be (N, 2, 3), got {S.shape}")
        C = np.asarray(colors)
        C = _rgb(C) if C.ndim == 1 else C.astype(np.uint8)
        h = self._scene.add_line_segments(name, S, C, thickness=float(thickness), thickness_units="screen" if screen_units else "world", visible=visible)
        return SceneNode(self, h, name)

    def add_spline(self, name: str, points: np.ndarray, *, color: Any = (20, 20, 20), thickness: float = 3.0, closed: bool = False, visible: bool = True) -> SceneNode:
        """A Catmull-Rom spline through ``points`` (N, 3); thickness in pixels."""
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        h = self._scene.add_spline_catmull_rom(name, P, closed=closed, thickness=float(thickness), thickness_units="screen", color=_rgb(color), visible=visible)
        return SceneNode(self, h, name)

    def add_image(self, name: str, image: np.ndarray, width: float, height: float, *, position: Any = (0, 0, 0), wxyz: Any = (1, 0, 0, 0), visible: bool = True) -> SceneNode:
        """An (H, W, 3|4) uint8 image as a ``width`` x ``height`` rectangle in the node's xy plane."""
        h = self._scene.add_image(name, np.asarray(image), float(width), float(height), position=tuple(_vec(position, 3)), wxyz=tuple(_vec(wxyz, 4)), visible=visible)
        return SceneNode(self, h, name)

    def add_gizmo(self, name: str, *, scale: float = 1.0, position: Any = (0, 0, 0), wxyz: Any = (1, 0, 0, 0), rotations: bool = True, visible: bool = True) -> SceneNode:
        """Transform controls; listen with :meth:`SceneNode.on_change`."""
        h = self._scene.add_transform_controls(name, scale=float(scale), disable_rotations=not rotations, position=tuple(_vec(position, 3)), wxyz=tuple(_vec(wxyz, 4)), visible=visible)
        return SceneNode(self, h, name)

    def add_label(self, name: str, text: str, *, position: Any = (0, 0, 0), visible: bool = True) -> SceneNode:
        h = self._scene.add_label(name, str(text), position=tuple(_vec(position, 3)), visible=visible)
        return SceneNode(self, h, name)

    def add_grid(self, name: str, *, width: float = 10.0, height: float = 10.0, cell_size: float = 1.0, position: Any = (0, 0, 0), visible: bool = True) -> SceneNode:
        h = self._scene.add_grid(name, width=float(width), height=float(height), plane="xy", cell_size=float(cell_size), section_size=float(cell_size) * 5, position=tuple(_vec(position, 3)), visible=visible)
        return SceneNode(self, h, name)

    def remove(self, name: str) -> None:
        """Remove the scene node called ``name`` (and its children); no-op if there is none."""
        handle = self._scene.get_handle_by_name(name)
        if handle is not None:
            handle.remove()

    # --- GUI --------------------------------------------------------------------------------------
    @property
    def _gui(self) -> Any:
        return self.server.gui

    def folder(self, label: str, *, expanded: bool = True, visible: bool = True) -> Container:
        return Container(self._gui.add_folder(label, expand_by_default=expanded, visible=visible), label)

    def tab_group(self) -> Container:
        """Tabs: ``with group.tab("Tree"): ...``."""
        return Container(self._gui.add_tab_group(), "tabs")

    def modal(self, title: str) -> Container:
        """A modal dialog; put widgets in it with ``with``, close it with ``remove()``."""
        return Container(self._gui.add_modal(title), title)

    def markdown(self, content: str, *, visible: bool = True) -> Widget:
        return Widget(self, self._gui.add_markdown(content, visible=visible))

    def button(self, label: str, on_click: Callable[[ValueEvent], None] | None = None, *, hint: str | None = None, color: str | None = None, disabled: bool = False) -> Widget:
        w = Widget(self, self._gui.add_button(label, hint=hint, color=color, disabled=disabled), label)
        if on_click is not None:
            w.on_click(on_click)
        return w

    def slider(self, label: str, min: float, max: float, step: float, value: float, on_change: Callable[[ValueEvent], None] | None = None, *, hint: str | None = None) -> Widget:
        w = Widget(self, self._gui.add_slider(label, min=min, max=max, step=step, initial_value=value, hint=hint), label)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def number(self, label: str, value: float, on_change: Callable[[ValueEvent], None] | None = None, *, min: float | None = None, max: float | None = None, step: float | None = None, hint: str | None = None) -> Widget:
        w = Widget(self, self._gui.add_number(label, initial_value=value, min=min, max=max, step=step, hint=hint), label)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def text(self, label: str, value: str = "", on_change: Callable[[ValueEvent], None] | None = None, *, hint: str | None = None) -> Widget:
        w = Widget(self, self._gui.add_text(label, initial_value=value, hint=hint), label)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def dropdown(self, label: str, options: Sequence[str], value: str | None = None, on_change: Callable[[ValueEvent], None] | None = None, *, hint: str | None = None) -> Widget:
        if not options:
            raise BadInput(f"dropdown {label!r} needs at least one option")
        w = Widget(self, self._gui.add_dropdown(label, tuple(options), initial_value=value, hint=hint), label)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def checkbox(self, label: str, value: bool = False, on_change: Callable[[ValueEvent], None] | None = None, *, hint: str | None = None) -> Widget:
        w = Widget(self, self._gui.add_checkbox(label, initial_value=bool(value), hint=hint), label)
        if on_change is not None:
            w.on_change(on_change)
        return w

    def upload_button(self, label: str, on_upload: Callable[[UploadEvent], None] | None = None, *, mime_type: str = "*/*", hint: str | None = None) -> Widget:
        w = Widget(self, self._gui.add_upload_button(label, mime_type=mime_type, hint=hint), label)
        if on_upload is not None:
            w.on_upload(on_upload)
        return w

    def set_slider_range(self, widget: Widget, min: float, max: float) -> None:
        """Change a slider's range (e.g. the frame slider when a sequence of another length opens)."""
        if not (np.isfinite(min) and np.isfinite(max)) or max < min:
            raise BadInput(f"slider range must be finite with min <= max, got {min!r}..{max!r}")
        handle = widget._handle
        with self.atomic():
            handle.min = min
            handle.max = max
            if handle.value > max or handle.value < min:
                handle.value = float(np.clip(handle.value, min, max)) if isinstance(handle.value, float) else type(handle.value)(np.clip(handle.value, min, max))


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
                return Response(status, "Forbidden" if status == 403 else reason, Headers({"Content-Type": "text/html; charset=utf-8", "Content-Length": str(len(body))}), body)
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
