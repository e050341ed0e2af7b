"""The browser editor (``smartshapes edit``): a viser app shell with one page per tool.

* :mod:`~smartshapes.editor.adapter`: the only module that imports viser;
* :mod:`~smartshapes.editor.document`: a page's edited state, undo/redo history and lock;
* :mod:`~smartshapes.editor.app`: the shell (tool menu, File, Edit, status line) and :func:`serve`;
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
) -> None:
    """Serve the editor on ``host:port``, print its URL (with its session token) and block until Ctrl-C.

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
    """
    from smartshapes.editor.app import serve as _serve

    _serve(tool=tool, path=path, host=host, port=port, root=root, token=token)


def __getattr__(name: str) -> Any:
    if name == "EditorApp":
        from smartshapes.editor.app import EditorApp

        return EditorApp
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
