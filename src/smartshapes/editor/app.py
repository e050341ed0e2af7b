"""The editor shell: a viser server with a tool menu, File and Edit folders and a status line.

``smartshapes edit [tool] [file] --port N`` calls :func:`serve`. The panel holds, top to bottom:

* **Tool**: a dropdown with one entry per registered page (:mod:`smartshapes.editor.pages`);
* the active page's folder (its own widgets);
* **File**: a server-side path with Open / Save, an upload button and a download button;
* **Edit**: Undo / Redo on the active page's :class:`~smartshapes.editor.document.Document`;
* the status line, where every message and error appears.

Each page's scene lives under ``/<page name>``; switching pages hides the others' nodes and
points the camera at the new page. Pages are built on first use.
"""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

from smartshapes.editor.adapter import Container, SceneNode, UploadEvent, ValueEvent, ViserAdapter, Widget
from smartshapes.editor.pages import Page, PageSpec, get_page_spec, registered_pages
from smartshapes.editor.security import Workspace
from smartshapes.errors import BadInput, EditorError

__all__ = ["EditorApp", "serve"]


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
        File to open at start; a bad file makes :meth:`start` raise (the CLI prints it). It may
        lie outside ``root`` (the local user named it) and can be saved back to itself.
    root : str or os.PathLike, optional
        The working folder: File > Open and Save, and every page's path field, only reach files
        inside it, symlinks resolved (default: the current directory). See
        :class:`~smartshapes.editor.security.Workspace`.
    token : str, optional
        The session token every request must carry in its path (default: a new random one).
        Connections without it, or WebSocket handshakes from another origin, are refused
        (:class:`~smartshapes.editor.security.AccessGuard`).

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
    ):
        self.host, self.port = host, port
        self.token = token
        self.ui = ViserAdapter(label="smartshapes editor")
        self.workspace = Workspace(root)
        self.ui.workspace = self.workspace
        self.specs: list[PageSpec] = registered_pages()
        if tool and path is None and tool not in {s.name for s in self.specs} and Path(tool).suffix:
            tool, path = None, tool  # `smartshapes edit terrain.asc`: the file picks the page
        self._initial_tool = get_page_spec(tool).name if tool else None
        self._initial_path = self.workspace.trust(path) if path is not None else None
        self.pages: dict[str, Page] = {}
        self._folders: dict[str, Container] = {}
        self._roots: dict[str, SceneNode] = {}
        self.active: Page | None = None
        self.tool_menu: Widget | None = None
        self.path_field: Widget | None = None

    # --- lifecycle ------------------------------------------------------------------------------
    def start(self) -> str:
        """Start serving and return the URL."""
        url = self.ui.start(self.host, self.port, token=self.token)
        try:
            self.ui.call(self._build_shell)
            first = self._initial_tool or (self._page_for(self._initial_path).name if self._initial_path else "home")
            self.ui.call(self.activate, first)
            if self._initial_path is not None:
                self.ui.call(self.open_path, self._initial_path)
        except BaseException:
            self.stop()
            raise
        return url

    def stop(self) -> None:
        self.ui.stop()

    @property
    def url(self) -> str:
        return self.ui.url

    def __enter__(self) -> "EditorApp":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _build_shell(self) -> None:
        ui = self.ui
        titles = [s.title for s in self.specs]
        self.tool_menu = ui.dropdown("Tool", titles, titles[0], self._on_tool, hint="the editor page to show")
        for spec in self.specs:
            self._folders[spec.name] = ui.folder(spec.title, visible=False)
        with ui.folder("File"):
            self.path_field = ui.text("Path", "", hint="a file on the server's disk")
            ui.button("Open", self._on_open, hint="open the file at Path in the current tool")
            ui.button("Save", self._on_save, hint="save to Path (or to the file it was opened from)")
            ui.upload_button("Upload file", self._on_upload, hint="open a file from your computer")
            ui.button("Download", self._on_download, hint="download the current object")
        with ui.folder("Edit"):
            ui.button("Undo", lambda e: self.undo())
            ui.button("Redo", lambda e: self.redo())
        ui.add_status_line("Ready.")

    # --- pages ----------------------------------------------------------------------------------
    def page(self, name: str) -> Page:
        """The page called ``name``, built on first use (call on the editor thread)."""
        spec = get_page_spec(name)
        if spec.name not in self.pages:
            page = spec.factory(self.ui, f"/{spec.name}")
            page.name, page.title = spec.name, spec.title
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
        with self.ui.atomic():
            for other_name, folder in self._folders.items():
                folder.visible = other_name == page.name
            for other_name, root in self._roots.items():
                root.visible = other_name == page.name
        self.active = page
        if self.tool_menu is not None:
            self.tool_menu.value = page.title
        position, look_at = page.camera()
        self.ui.set_camera(position, look_at)
        page.activated()
        self.ui.report(f"showing {page.title}")
        return page

    def _page_for(self, path: Path) -> Page:
        """The page that opens ``path``: the active one if it can, else the first that can."""
        suffix = path.suffix.lower()
        if self.active is not None and suffix in self.active.file_types:
            return self.active
        for spec in self.specs:
            if suffix in getattr(spec.factory, "file_types", ()):
                return self.page(spec.name)
        known = sorted({t for s in self.specs for t in getattr(s.factory, "file_types", ())})
        raise BadInput(f"{path}: no editor tool opens {suffix or 'files without an extension'} files; known: {', '.join(known)}")

    def _document_page(self, action: str) -> Page:
        page = self.active
        if page is None or page.document is None:
            title = page.title if page is not None else "current"
            raise EditorError(f"the {title} page has nothing to {action}; choose a tool page")
        return page

    # --- actions (the same the buttons trigger) ---------------------------------------------------
    def open_path(self, path: str | os.PathLike[str]) -> Page:
        """Open a server-side file in the page that reads its format (switching to it)."""
        text = str(path).strip()
        if not text:
            raise EditorError("type the path of a file on the server in File > Path first")
        p = self.ui.resolve_path(text, purpose="open")
        page = self._page_for(p)
        page.open_path(p)  # a bad file raises here and nothing changes
        if page is not self.active:
            self.activate(page.name)
        else:
            self.ui.set_camera(*page.camera())
        self.ui.report(f"opened {p}")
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

    def undo(self) -> bool:
        doc = self._document_page("undo").document
        label = doc.history.undo_labels[-1] if doc.can_undo else ""
        done = doc.undo()
        self.ui.report(f"undid: {label}" if done else "nothing to undo")
        return done

    def redo(self) -> bool:
        doc = self._document_page("redo").document
        label = doc.history.redo_labels[-1] if doc.can_redo else ""
        done = doc.redo()
        self.ui.report(f"redid: {label}" if done else "nothing to redo")
        return done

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
        page = self._page_for(Path(event.name))
        page.open_bytes(event.name, event.content)
        if page is not self.active:
            self.activate(page.name)
        else:
            self.ui.set_camera(*page.camera())
        self.ui.report(f"opened the uploaded {event.name}")

    def _on_download(self, event: ValueEvent) -> None:
        page = self._document_page("download")
        name = page.download_name or f"{page.name}.dat"
        self.ui.send_download(name, page.document.to_bytes(), client_id=event.client_id)
        self.ui.report(f"sent {name}")


def serve(
    tool: str | None = None,
    path: str | os.PathLike[str] | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    *,
    root: str | os.PathLike[str] | None = None,
    token: str | None = None,
) -> None:
    """Run the editor until Ctrl-C: print its URL (with its session token), then block (``smartshapes edit``)."""
    app = EditorApp(host=host, port=port, tool=tool, path=path, root=root, token=token)
    url = app.start()
    print(f"smartshapes editor: open {url} in a browser (Ctrl-C to stop)", flush=True)
    print(f"  files: Open and Save reach {app.workspace.root} only (choose another folder with --root DIR)", flush=True)
    if not app.ui.guard.loopback_only:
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
