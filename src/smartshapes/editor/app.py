"""The editor shell: a viser server with one session per browser tab, each with a tool menu, File and
Edit folders, a Cancel button and a status line.

``smartshapes edit [tool] [file] --port N`` calls :func:`serve`. Every browser tab that connects
gets its own :class:`Session` -- its own pages, documents, undo history, status line and camera
-- drawn in that tab's own scene and GUI (viser's per-client scope). Two tabs never see each
other's edits. With ``--shared`` (``EditorApp(shared=True)``) there is one session for every
tab instead, as a collaboration mode, and the panel says so.

A session's panel holds, top to bottom:

* **Tool**: a dropdown with one entry per registered page (:mod:`smartshapes.editor.pages`);
* a line saying whether the session is this tab's own or shared;
* the active page's folder (its own widgets);
* **File**: a server-side path with Open / Save, an upload button and a download button. Open
  and Upload read the file **into the page shown** (Home, which edits nothing, picks the page
  that reads the file's type); a file the page cannot read is refused with the pages that can;
* **Edit**: Undo / Redo on the active page's :class:`~smartshapes.editor.document.Document`;
* the "Working: ..." line with **Cancel**, and the status line, where every message and error
  appears.

Every event runs as a job of its session (:mod:`smartshapes.editor.jobs`): one at a time, in
order, with a time budget. Cancel, Undo, Redo and a page switch stop a running job first, so the
editor always answers.

Each page's scene lives under ``/<page name>``; switching pages hides the others' nodes, closes
the old notifications and points the camera at the new page. Pages are built on first use.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

from smartshapes.editor.adapter import Container, SceneNode, UploadEvent, ValueEvent, ViserAdapter, Widget
from smartshapes.editor.jobs import DEFAULT_BUDGET, JobRunner, current_job
from smartshapes.editor.pages import Page, PageSpec, get_page_spec, registered_pages
from smartshapes.editor.security import Workspace
from smartshapes.errors import BadInput, EditorError, SmartShapesError

__all__ = ["EditorApp", "Session", "serve"]

log = logging.getLogger("smartshapes.editor")

TAB_NOTE = "This tab has **its own session**: other tabs do not see its documents, undo or status."
SHARED_NOTE = "**Shared session** (`--shared`): every tab on this URL sees and edits the same documents, undo and status."


class Session:
    """One editor session: pages, documents, undo, status and camera of one browser tab (or shared).

    Parameters
    ----------
    app : EditorApp
        The editor it belongs to (file types, initial file, options).
    ui : ViserAdapter
        The session's adapter (:meth:`ViserAdapter.bind`): its scope, job runner and status line.
    kind : str
        ``"tab"`` (one browser tab), ``"shared"`` (every tab) or ``"script"`` (no tab: scripts and
        tests drive it through :meth:`ViserAdapter.call`; drawn nowhere).
    """

    def __init__(self, app: "EditorApp", ui: ViserAdapter, kind: str):
        self.app = app
        self.ui = ui
        self.kind = kind
        self.specs: list[PageSpec] = app.specs
        self.pages: dict[str, Page] = {}
        self._folders: dict[str, Container] = {}
        self._roots: dict[str, SceneNode] = {}
        self.active: Page | None = None
        self.tool_menu: Widget | None = None
        self.path_field: Widget | None = None
        self.ready = threading.Event()
        self.error: BaseException | None = None
        self._prefix = "/_script" if kind == "script" else ""
        ui.on_cancelled = self._after_cancel

    @property
    def client_id(self) -> int | None:
        return self.ui.client_id

    # --- building -----------------------------------------------------------------------------
    def build(self, tool: str | None = None, path: Path | None = None) -> None:
        """Build the shell, show the first page and open ``path`` in it (on the session's runner)."""
        try:
            self._build_shell()
            first = tool or (self._page_for(path, None).name if path is not None else "home")
            self.activate(first)
            if path is not None:
                self.open_path(path)
        except BaseException as exc:
            self.error = exc
            raise
        finally:
            self.ready.set()

    def _build_shell(self) -> None:
        ui = self.ui
        outer = ui.folder("Editor (script session)", visible=False) if self.kind == "script" else None
        if outer is not None:
            outer.__enter__()
            self._hidden = ui.add_frame(self._prefix, visible=False)
        try:
            titles = [s.title for s in self.specs]
            self.tool_menu = ui.dropdown("Tool", titles, titles[0], self._on_tool, hint="the editor page to show", urgent=True)
            self.note = ui.markdown(SHARED_NOTE if self.kind == "shared" else TAB_NOTE)
            for spec in self.specs:
                self._folders[spec.name] = ui.folder(spec.title, visible=False)
            with ui.folder("File"):
                self.path_field = ui.text("Path", "", hint="a file on the server's disk, opened into the page shown")
                ui.button("Open", self._on_open, hint="open the file at Path in the page shown (Home: in the page that reads it)")
                ui.button("Save", self._on_save, hint="save to Path (or to the file it was opened from)")
                ui.upload_button("Upload file", self._on_upload, hint="open a file from your computer in the page shown")
                ui.button("Download", self._on_download, hint="download the current object")
            with ui.folder("Edit"):
                ui.button("Undo", lambda e: self.undo(), hint="undo the last edit (stops a running job first)", urgent=True)
                ui.button("Redo", lambda e: self.redo(), hint="redo the last undone edit", urgent=True)
            ui.add_busy_line(lambda e: self.cancel())
            ui.add_status_line("Ready.")
        finally:
            if outer is not None:
                outer.__exit__(None, None, None)

    # --- pages ----------------------------------------------------------------------------------
    def page(self, name: str) -> Page:
        """The page called ``name``, built on first use (call on the session's runner)."""
        spec = get_page_spec(name)
        if spec.name not in self.pages:
            page = spec.factory(self.ui, f"{self._prefix}/{spec.name}")
            page.name, page.title = spec.name, spec.title
            page.session = self
            self._roots[spec.name] = self.ui.add_frame(page.root, visible=False)
            with self._folders[spec.name]:
                page.build()
            self.pages[spec.name] = page
        return self.pages[spec.name]

    def activate(self, name: str) -> Page:
        """Show page ``name``: its folder and scene, the camera on it; hide the others."""
        page = self.page(name)
        previous = self.active
        if previous is not None and previous is not page:
            previous.deactivated()
        self.ui.clear_notifications()  # the old page's errors are stale now
        with self.ui.atomic():
            for other_name, folder in self._folders.items():
                folder.visible = other_name == page.name
            for other_name, root in self._roots.items():
                root.visible = other_name == page.name
        self.active = page
        if self.tool_menu is not None and self.tool_menu.value != page.title:
            self.tool_menu.value = page.title
        self.refit()
        page.activated()
        self.ui.report(f"showing {page.title}")
        return page

    def refit(self) -> None:
        """Point the camera at what the active page shows now."""
        if self.active is not None:
            position, look_at = self.active.camera()
            self.ui.set_camera(position, look_at)

    def _page_for(self, path: Path, page: Page | None) -> Page:
        """The page that opens ``path``: ``page`` (the one shown) if it edits files, else (Home)
        the first page that reads the file's type. A page that cannot read it says which can."""
        suffix = Path(path).suffix.lower()
        readers = [s for s in self.specs if suffix in getattr(s.factory, "file_types", ())]
        if page is not None and getattr(page, "file_types", ()):
            if suffix in page.file_types:
                return page
            if readers:
                raise BadInput(
                    f"{path}: the {page.title} page opens {_types(page.file_types)} files, not {suffix or 'files without an extension'}; "
                    f"{' or '.join(s.title for s in readers)} opens it (choose that tool first)"
                )
            raise BadInput(
                f"{path}: the {page.title} page opens {_types(page.file_types)} files, and no editor tool opens {suffix or 'files without an extension'} files"
            )
        if readers:
            return self.page(readers[0].name)
        known = sorted({t for s in self.specs for t in getattr(s.factory, "file_types", ()) if t})
        raise BadInput(f"{path}: no editor tool opens {suffix or 'files without an extension'} files; known: {', '.join(known)}")

    def _document_page(self, action: str) -> Page:
        page = self.active
        if page is None or page.document is None:
            title = page.title if page is not None else "current"
            raise EditorError(f"the {title} page has nothing to {action}; choose a tool page")
        return page

    # --- actions (the same the buttons trigger) ---------------------------------------------------
    def open_path(self, path: str | os.PathLike[str], tool: str | None = None) -> Page:
        """Open a server-side file in page ``tool`` (default: the page shown; Home: the page that
        reads its type). The document is replaced only once the file has loaded completely."""
        text = str(path).strip()
        if not text:
            raise EditorError("type the path of a file on the server in File > Path first")
        p = self.ui.resolve_path(text, purpose="open")
        page = self._page_for(p, self.page(tool) if tool else self.active)
        page.open_path(p)  # a bad file raises here and nothing changes
        if page is not self.active:
            self.activate(page.name)
        else:
            self.refit()
        self.ui.report(f"opened {p} in {page.title}")
        return page

    def save_path(self, path: str | os.PathLike[str] | None = None) -> Path:
        """Save the active page's document to ``path`` (default: where it came from)."""
        page = self._document_page("save")
        text = str(path).strip() if path is not None else ""
        if text:
            target_path = self.ui.resolve_path(text, purpose="save")
        elif page.document.path is not None:
            # where the document came from: a confined open, or a file named on the command line
            target_path = self.ui.resolve_path(page.document.path, purpose="save")
        else:
            target_path = None  # the document raises "no file yet; enter a path"
        target = page.document.save(target_path)
        self.ui.report(f"saved {target}")
        return target

    def _stopped_an_edit(self, action: str) -> bool:
        """True (and said) when this Undo/Redo stopped an edit the user had started: that edit,
        which changed nothing, is what gets undone."""
        job = current_job()
        pre = job.preempted if job is not None else None
        if pre is None or pre.client_id is None:  # nothing stopped, or only a follow-up job
            return False
        self.ui.report(f"stopped {pre.label} before it changed anything ({action} again to {action.lower()} the edit before it)")
        return True

    def undo(self) -> bool:
        if self._stopped_an_edit("Undo"):
            return False
        doc = self._document_page("undo").document
        label = doc.history.undo_labels[-1] if doc.can_undo else ""
        done = doc.undo()
        self.ui.report(f"undid: {label}" if done else "nothing to undo")
        return done

    def redo(self) -> bool:
        if self._stopped_an_edit("Redo"):
            return False
        doc = self._document_page("redo").document
        label = doc.history.redo_labels[-1] if doc.can_redo else ""
        done = doc.redo()
        self.ui.report(f"redid: {label}" if done else "nothing to redo")
        return done

    def cancel(self) -> None:
        """The Cancel button: it runs urgently, so the running job (if any) is already stopped."""
        last = self.ui.runner.last_cancel
        if last is None or time.monotonic() - last[1] > 2.0:
            self.ui.report("nothing is running")
        else:  # the one message of a cancel (the runner's own notice is not repeated for it)
            self.ui.report(f"stopped {last[0].label}: cancelled; nothing changed", level="warning")

    def _after_cancel(self, job: Any) -> None:
        """A cancelled job may have drawn half its update: redraw the page shown from its document."""
        page = self.active
        redraw = getattr(page, "redraw", None)
        if callable(redraw) and page is not None and page.document is not None:
            redraw()

    # --- widget callbacks -----------------------------------------------------------------------
    def _on_tool(self, event: ValueEvent) -> None:
        for spec in self.specs:
            if spec.title == event.value:
                self.activate(spec.name)
                return
        raise EditorError(f"unknown tool {event.value!r}")

    def _on_open(self, event: ValueEvent) -> None:
        self.open_path(self.path_field.value)

    def _on_save(self, event: ValueEvent) -> None:
        target = self.save_path(self.path_field.value)
        self.path_field.value = str(target)

    def _on_upload(self, event: UploadEvent) -> None:
        page = self._page_for(Path(event.name), self.active)
        page.open_bytes(event.name, event.content)
        if page is not self.active:
            self.activate(page.name)
        else:
            self.refit()
        self.ui.report(f"opened the uploaded {event.name} in {page.title}")

    def _on_download(self, event: ValueEvent) -> None:
        page = self._document_page("download")
        name = page.download_name or f"{page.name}.dat"
        self.ui.send_download(name, page.document.to_bytes(), client_id=event.client_id)
        self.ui.report(f"sent {name}")

    def close(self) -> None:
        self.ui.close()


def _types(types: tuple[str, ...]) -> str:
    return ", ".join(t if t else "folder" for t in types)


class EditorApp:
    """The browser editor.

    Parameters
    ----------
    host : str
        Interface to listen on; the default serves this machine only.
    port : int
        Port (0 picks a free one; a busy port moves to the next free one).
    tool : str, optional
        Page to show first (``"tree"``, ``"terrain"``, ...); default: the page that opens
        ``path``, else Home. A file name given as ``tool`` (no ``path``) is taken as the path.
    path : str or os.PathLike, optional
        File to open at start, in ``tool``'s page (which must read its type); a bad file makes
        :meth:`start` raise (the CLI prints it). It may lie outside ``root`` (the local user named
        it) and can be saved back to itself. Every new tab opens it.
    root : str or os.PathLike, optional
        The working folder: File > Open and Save, and every page's path field, only reach files
        inside it, symlinks resolved (default: the current directory). See
        :class:`~smartshapes.editor.security.Workspace`.
    token : str, optional
        The session token every request must carry in its path (default: a new random one).
        Connections without it, or WebSocket handshakes from another origin, are refused
        (:class:`~smartshapes.editor.security.AccessGuard`).
    shared : bool
        One session for every tab (collaboration) instead of one per tab.
    library : str or os.PathLike, optional
        LDraw library folder for the Parts page (default: ``$LDRAWDIR``, else the folder above
        each model).
    budget : float
        Seconds an editor job may run before it is stopped.

    Scripts and tests drive a session through :attr:`ui` (``app.ui.call(app.activate, "tree")``):
    :meth:`session` is the newest tab's session, or a hidden *script session* when no browser is
    connected (the shared one with ``shared``).

    Examples
    --------
    >>> app = EditorApp(port=0)      # doctest: +SKIP
    >>> url = app.start()            # doctest: +SKIP
    >>> app.stop()                   # doctest: +SKIP
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        tool: str | None = None,
        path: str | os.PathLike[str] | None = None,
        *,
        root: str | os.PathLike[str] | None = None,
        token: str | None = None,
        shared: bool = False,
        library: str | os.PathLike[str] | None = None,
        budget: float = DEFAULT_BUDGET,
    ):
        self.host, self.port = host, port
        self.token = token
        self.shared = bool(shared)
        self.server_ui = ViserAdapter(label="smartshapes editor", budget=budget)
        self.workspace = Workspace(root)
        self.server_ui.workspace = self.workspace
        self.options: dict[str, Any] = {"library": Path(library).expanduser() if library is not None else None}
        self.specs: list[PageSpec] = registered_pages()
        if tool and path is None and tool not in {s.name for s in self.specs} and Path(tool).suffix:
            tool, path = None, tool  # `smartshapes edit terrain.asc`: the file picks the page
        self._initial_tool = get_page_spec(tool).name if tool else None
        self._initial_path = self.workspace.trust(path) if path is not None else None
        self.sessions: dict[int, Session] = {}
        self._shared_session: Session | None = None
        self._script_session: Session | None = None
        self._order: list[int] = []
        self._lock = threading.RLock()

    # --- lifecycle ------------------------------------------------------------------------------
    def start(self) -> str:
        """Start serving and return the URL; a bad start file raises (before any tab connects)."""
        url = self.server_ui.start(self.host, self.port, token=self.token)
        self.server_ui.options = self.options
        try:
            if self.shared:
                self._shared_session = self._new_session(self.server_ui.bind(None), "shared")
            elif self._initial_path is not None:
                self._script()  # opens the start file once now, so a bad one fails before serving
            server = self.server_ui.server
            server.on_client_connect(self._connected)
            server.on_client_disconnect(self._disconnected)
        except BaseException:
            self.stop()
            raise
        return url

    def _new_session(self, ui: ViserAdapter, kind: str) -> Session:
        ui.options = self.options
        s = Session(self, ui, kind)
        try:
            ui.call(s.build, self._initial_tool, self._initial_path, timeout=600)
        except BaseException:
            ui.close()
            raise
        return s

    def _script(self) -> Session:
        with self._lock:
            if self._script_session is None:
                self._script_session = self._new_session(self.server_ui.bind(None, hidden=True), "script")
            return self._script_session

    def _connected(self, client: Any) -> None:
        """A tab connected: give it its own session (built on its runner, so this returns at once)."""
        if self.shared:
            return
        try:
            ui = self.server_ui.bind(client.client_id)
        except SmartShapesError:
            return  # gone already
        ui.options = self.options
        s = Session(self, ui, "tab")
        with self._lock:
            self.sessions[client.client_id] = s
            self._order.append(client.client_id)
        ui.run(s.build, self._initial_tool, self._initial_path, label="open the editor")

    def _disconnected(self, client: Any) -> None:
        with self._lock:
            s = self.sessions.pop(client.client_id, None)
            if client.client_id in self._order:
                self._order.remove(client.client_id)
        if s is not None:
            s.close()

    def stop(self) -> None:
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s.close()
        self.server_ui.stop()

    @property
    def url(self) -> str:
        return self.server_ui.url

    def clients(self) -> list[int]:
        """Ids of the connected browser tabs."""
        return self.server_ui.clients()

    def __enter__(self) -> "EditorApp":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- sessions -------------------------------------------------------------------------------
    def session(self, client_id: int | None = None, *, timeout: float = 120.0) -> Session:
        """The session of tab ``client_id``; by default the one running the calling job, else the
        shared one (``shared``), else the newest tab's, else the script session. Waits (up to
        ``timeout`` s) until that session's shell is built."""
        deadline = time.monotonic() + timeout
        if client_id is not None and not self.shared:  # viser lists a tab a moment before its connect callback runs
            while client_id not in self.sessions and client_id in self.clients() and time.monotonic() < deadline:
                time.sleep(0.02)
        with self._lock:
            s: Session | None
            if client_id is not None:
                s = self._shared_session if self.shared else self.sessions.get(client_id)
                if s is None:
                    raise EditorError(f"no editor session for browser tab {client_id}")
            else:
                s = self._calling_session()
                if s is None:
                    if self.shared:
                        s = self._shared_session
                    elif self._order:
                        s = self.sessions[self._order[-1]]
        if s is None:
            s = self._script()
        if not s.ready.is_set() and JobRunner.current() is not s.ui._runner:
            if not s.ready.wait(timeout):
                raise EditorError(f"the editor session of tab {s.client_id} is still starting after {timeout:.0f} s")
        return s

    def _calling_session(self) -> Session | None:
        runner = JobRunner.current()
        if runner is None:
            return None
        for s in (self._shared_session, self._script_session, *self.sessions.values()):
            if s is not None and s.ui._runner is runner:
                return s
        return None

    # the session API, for scripts and tests: it acts on :meth:`session`
    @property
    def ui(self) -> ViserAdapter:
        """The adapter of :meth:`session` (the server's own while the editor is not running)."""
        return self.session().ui if self.server_ui.running else self.server_ui

    @property
    def pages(self) -> dict[str, Page]:
        return self.session().pages

    @property
    def active(self) -> Page | None:
        return self.session().active

    def page(self, name: str) -> Page:
        return self.session().page(name)

    def activate(self, name: str) -> Page:
        return self.session().activate(name)

    def open_path(self, path: str | os.PathLike[str], tool: str | None = None) -> Page:
        return self.session().open_path(path, tool)

    def save_path(self, path: str | os.PathLike[str] | None = None) -> Path:
        return self.session().save_path(path)

    def undo(self) -> bool:
        return self.session().undo()

    def redo(self) -> bool:
        return self.session().redo()


def serve(
    tool: str | None = None,
    path: str | os.PathLike[str] | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    *,
    root: str | os.PathLike[str] | None = None,
    token: str | None = None,
    shared: bool = False,
    library: str | os.PathLike[str] | None = None,
    budget: float = DEFAULT_BUDGET,
) -> None:
    """Run the editor until Ctrl-C or SIGTERM: print its URL (with its session token), then block
    (``smartshapes edit``). Stopping never waits for a running job."""
    app = EditorApp(host=host, port=port, tool=tool, path=path, root=root, token=token, shared=shared, library=library, budget=budget)
    url = app.start()
    print(f"smartshapes editor: open {url} in a browser (Ctrl-C to stop)", flush=True)
    print(f"  files: Open and Save reach {app.workspace.root} only (choose another folder with --root DIR)", flush=True)
    print(
        "  sessions: "
        + (
            "one shared session: every tab sees and edits the same documents"
            if shared
            else "each browser tab has its own documents and undo (--shared to share one)"
        ),
        flush=True,
    )
    if not app.server_ui.guard.loopback_only:
        print("  listening on every interface: anyone on the network who has this URL can edit; keep the token secret", flush=True)
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set()) if threading.current_thread() is threading.main_thread() else None
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        app.stop()
