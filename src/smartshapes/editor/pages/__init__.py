"""Editor pages: one module per tool, each registering itself with :func:`register_page`.

A tool adds its page with a module that subclasses :class:`Page` and calls :func:`register_page`
at import time, named as ``editor`` in the tool's :class:`~smartshapes.manifest.ToolSpec`
(:mod:`smartshapes.manifest`; a plug-in tool's page may live in its own package).
:func:`load_pages` imports the shell's own pages (every module of this package that is not a
tool's: home, tree, terrain) and the page of every tool of the manifest, so the shell needs no
edit. A page:

* builds its widgets with the adapter inside the folder the shell opened for it
  (:meth:`Page.build`), and its scene nodes under :attr:`Page.root` (the shell hides that node
  when another page is active);
* keeps what the user edits in a :class:`~smartshapes.editor.document.Document`
  (:attr:`Page.document`), so the shell's Undo / Redo / Save work on it;
* calls the same tool API as the CLI (no logic of its own beyond drawing).

Example::

    class MyPage(Page):
        file_types = (".json",)
        def load(self, path):
            return read_my_object(path)
        def build(self):
            self.document = Document(make_default(), encode=to_bytes, name="my object")
            self.document.on_change(lambda event: self.redraw())
            self.ui.button("Do it", lambda event: self.document.set_state(edit(self.document.state)))
            self.redraw()

    register_page("mine", "My tool", MyPage, order=50)
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from smartshapes.core.mesh import ray_triangle_hit  # noqa: F401  (re-exported for pages)
from smartshapes.errors import BadFile, BadInput, EditorError, SmartShapesError

if TYPE_CHECKING:
    from smartshapes.editor.adapter import ViserAdapter
    from smartshapes.editor.document import Document

__all__ = ["Page", "PageSpec", "register_page", "registered_pages", "load_pages", "get_page_spec", "ray_triangle_hit", "temporary_download"]


class Page:
    """Base class of an editor page.

    Parameters
    ----------
    ui : ViserAdapter
        The adapter every widget and scene node goes through.
    root : str
        Scene-tree name of the page's group node (``"/<name>"``); put every node below it.

    Class attributes
    ----------------
    file_types : tuple of str
        Lower-case extensions :meth:`open_path` reads (the shell routes files by them).
    download_name : str
        File name offered by the shell's Download button.
    """

    name: str = ""
    title: str = ""
    file_types: tuple[str, ...] = ()
    download_name: str = ""

    def __init__(self, ui: "ViserAdapter", root: str):
        self.ui = ui
        self.root = root
        self.document: Document | None = None
        self.session: Any = None  # the editor Session showing this page (set by the shell)

    # --- to override ----------------------------------------------------------------------------
    def build(self) -> None:
        """Create the page's widgets (the shell has opened its folder) and scene nodes."""

    def camera(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """``(position, look_at)`` the shell points the camera at when the page is shown."""
        return (8.0, -8.0, 6.0), (0.0, 0.0, 0.0)

    def load(self, path: Path) -> Any:
        """Read ``path`` into a new document state (raise SmartShapesErrors naming the file)."""
        raise EditorError(f"the {self.title} page opens no files; choose a tool page first")

    # --- provided -------------------------------------------------------------------------------
    def open_path(self, path: str | os.PathLike[str]) -> None:
        """Load ``path`` (:meth:`load`) and make it the document, with a fresh history.

        Transactional: the document is replaced only once the file has loaded completely (and
        the page has drawn it); otherwise nothing changes and the error names the file.
        """
        path = Path(path).expanduser()
        if self.document is None:
            raise EditorError(f"the {self.title} page has no document to open {path} into")
        state = self.read(path)
        self.document.replace(state, path=path)

    def open_bytes(self, name: str, content: bytes) -> None:
        """Load an uploaded file (written to a temporary file for :meth:`load`); it has no path yet."""
        suffix = Path(name).suffix.lower()
        if self.file_types and suffix not in self.file_types:
            raise EditorError(
                f"{name}: the {self.title} page opens {', '.join(t or 'folder' for t in self.file_types)} files, not {suffix or 'files without an extension'}"
            )
        if self.document is None:
            raise EditorError(f"the {self.title} page has no document to open {name} into")
        with tempfile.TemporaryDirectory(prefix="smartshapes-upload-") as d:
            tmp = Path(d) / Path(name).name
            tmp.write_bytes(content)
            try:
                state = self.read(tmp)
            except BadFile as exc:  # name the upload, not the temporary file
                raise BadFile(name, exc.problem, exc.fix) from None
            except SmartShapesError as exc:
                raise BadFile(name, str(exc).replace(str(tmp), name)) from None
        self.document.replace(state, path=None)

    def read(self, path: Path) -> Any:
        """:meth:`load` with every error naming the file (what the open and upload paths call).

        A :class:`~smartshapes.errors.SmartShapesError` that does not name the file gets the
        file in front; any other exception a reader lets out becomes a
        :class:`~smartshapes.errors.BadFile` (the file is not what this page reads).
        """
        try:
            return self.load(path)
        except SmartShapesError as exc:
            if str(path) in str(exc) or path.name in str(exc):
                raise
            raise BadFile(path, f"cannot be opened in the {self.title} page: {exc}") from None
        except (ValueError, KeyError, IndexError, TypeError, OSError, EOFError, AttributeError) as exc:
            raise BadFile(path, f"cannot be opened in the {self.title} page ({type(exc).__name__}: {exc})") from None

    def activated(self) -> None:
        """Called after the page became visible."""

    def deactivated(self) -> None:
        """Called before another page is shown."""


@dataclass(frozen=True)
class PageSpec:
    """A registered page: its short ``name`` (CLI tool name), ``title`` (menu), factory, order."""

    name: str
    title: str
    factory: Callable[["ViserAdapter", str], Page]
    order: float = 100.0


_registry: dict[str, PageSpec] = {}
_registry_lock = threading.Lock()
_loaded = False


def register_page(name: str, title: str, factory: Callable[["ViserAdapter", str], Page], *, order: float = 100.0) -> PageSpec:
    """Add a page to the editor's tool menu.

    Parameters
    ----------
    name : str
        Lower-case identifier, also the CLI's tool name (``smartshapes edit <name>``).
    title : str
        Shown in the tool menu.
    factory : callable
        ``factory(ui, root) -> Page``, usually the Page subclass itself.
    order : float
        Position in the menu (Home is 0, the examples 10 and 20, tools 100 by default).
    """
    if not isinstance(name, str) or not name or not name.replace("_", "").isalnum() or name != name.lower():
        raise BadInput(f"page name must be a lower-case identifier, got {name!r}")
    spec = PageSpec(name, str(title), factory, float(order))
    with _registry_lock:
        for other in _registry.values():
            if other.name != name and other.title == spec.title:
                raise BadInput(f"page title {title!r} is already used by page {other.name!r}")
        _registry[name] = spec
    return spec


def load_pages() -> None:
    """Import the shell's own page modules and each tool's page module once (each registers itself)."""
    global _loaded
    if _loaded:
        return
    from smartshapes import manifest

    tools = manifest.tools()
    tool_names = {t.name for t in tools}
    modules = [
        f"{__name__}.{info.name}"
        for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name)
        if not info.name.startswith("_") and info.name not in tool_names
    ]
    modules += sorted({t.editor for t in tools if t.editor})
    for name in modules:
        importlib.import_module(name)
    _loaded = True


def registered_pages() -> list[PageSpec]:
    """The registered pages in menu order."""
    load_pages()
    with _registry_lock:
        return sorted(_registry.values(), key=lambda s: (s.order, s.name))


def get_page_spec(name: str) -> PageSpec:
    """The page called ``name``; the error lists the known ones."""
    specs = {s.name: s for s in registered_pages()}
    if name not in specs:
        raise BadInput(f"unknown editor tool {name!r}; choose one of: {', '.join(specs)}")
    return specs[name]


def coherency_readout(violations: list) -> str:
    """The coherency line every page of a complex object shows after each change, undo included
    (thesis 3.1.2): ``coherent (0 violations)`` or the count and the names of the checks violated."""
    from smartshapes.editor.adapter import escape_markdown

    if not violations:
        return "coherent (0 violations)"
    return f"**{len(violations)} violations**: " + escape_markdown("; ".join(sorted({x.check for x in violations}))[:300])


def temporary_download(save: Callable[[Any, Path], Any], state: Any, filename: str) -> bytes:
    """The bytes ``save(state, path)`` writes for ``filename`` (for pages whose format follows the extension)."""
    with tempfile.TemporaryDirectory(prefix="smartshapes-download-") as d:
        path = Path(d) / filename
        save(state, path)
        return path.read_bytes()
