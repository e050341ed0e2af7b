"""The browser editor (``smartshapes edit``): a viser app shell with one page per tool.

* :mod:`~smartshapes.editor.adapter`: the only module that imports viser;
* :mod:`~smartshapes.editor.document`: a page's edited state, undo/redo history and lock;
* :mod:`~smartshapes.editor.jobs`: every event as a cancellable job with a time budget;
* :mod:`~smartshapes.editor.app`: one session per browser tab (tool menu, File, Edit, Cancel,
  status line) and :func:`serve`;
* :mod:`~smartshapes.editor.security`: the session token, Origin and Host checks, and the working folder;
* :mod:`~smartshapes.editor.pages`: the page registry and one module per tool.

Importing this package is cheap; viser loads when the editor starts.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from smartshapes.editor.app import EditorApp

__all__ = ["serve", "EditorApp"]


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
    budget: float | None = None,
) -> None:
    """Serve the editor on ``host:port``, print its URL (with its session token) and block until
    Ctrl-C or SIGTERM.

    Parameters
    ----------
    tool : str, optional
        Page to open first (``"tree"``, ``"terrain"``, ...; see ``smartshapes edit --help``).
    path : str or os.PathLike, optional
        File to open at start (a bad file raises a SmartShapesError before serving).
    host, port
        Where to listen; 127.0.0.1 serves this machine only. Port 0 picks a free port.
    root : str or os.PathLike, optional
        Working folder the browser's Open and Save are confined to (default: the current one).
    token : str, optional
        Session token of the URL (default: a new random one). Only the editor's own page, with
        its token, can connect (see :mod:`smartshapes.editor.security`).
    shared : bool
        One session for every browser tab; by default each tab has its own documents and undo.
    library : str or os.PathLike, optional
        LDraw library folder for the Parts page (default: ``$LDRAWDIR``).
    budget : float, optional
        Seconds an editor job may run before it is stopped (default
        :data:`smartshapes.editor.jobs.DEFAULT_BUDGET`).
    """
    from smartshapes.editor.app import serve as _serve
    from smartshapes.editor.jobs import DEFAULT_BUDGET

    _serve(tool=tool, path=path, host=host, port=port, root=root, token=token, shared=shared, library=library, budget=budget or DEFAULT_BUDGET)


def __getattr__(name: str) -> Any:
    if name == "EditorApp":
        from smartshapes.editor.app import EditorApp

        return EditorApp
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
