"""Who may drive the editor, and which files it may touch.

The editor is a server: anything that can open its WebSocket can press every button, open any
file it may read and save anywhere it may write. Two guards keep that to the user who started it:

:class:`AccessGuard`
    Checks every HTTP request and WebSocket handshake before viser sees it (as Jupyter does):

    * a random **session token** is part of the URL path (``http://127.0.0.1:8080/<token>/``,
      printed by ``smartshapes edit``). viser's page derives its WebSocket address from the page
      address, so the page's own socket carries the token (``ws://127.0.0.1:8080/<token>``);
      a request without it gets ``403`` and a short explanation, never the editor;
    * the **Origin** header of a WebSocket handshake must be the editor's own scheme, host and
      port: a page from any other site (or another port of this machine) is refused even if it
      guessed the token. Browsers always send Origin on WebSocket handshakes; a client that sends
      none is not a web page (a local script) and only needs the token;
    * the **Host** header must name this machine when the editor listens on a loopback address,
      which stops DNS-rebinding pages (``evil.example`` resolving to 127.0.0.1).

    The token is compared in constant time (:func:`hmac.compare_digest`).

:class:`Workspace`
    Confines every server-side path the browser names (File > Open and Save, a page's own path
    fields) to one folder, the *working folder* (the current directory, or ``--root DIR``).
    Paths are resolved with symlinks followed before the check, so ``link -> /etc`` does not
    escape. A file given on the ``smartshapes edit`` command line is trusted (the local user
    typed it): it may be opened wherever it is, and saved back to itself.

Neither guard ever quotes a file's contents in a message: only names.
"""

from __future__ import annotations

import hmac
import http
import ipaddress
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from smartshapes.errors import EditorError

__all__ = ["AccessGuard", "Workspace", "new_token", "LOOPBACK_NAMES"]

#: host names that always mean "this machine"
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1", "[::1]"})

_REFUSED_PAGE = b"""<!doctype html><meta charset="utf-8"><title>smartshapes editor</title>
<body style="font-family:sans-serif;max-width:40em;margin:4em auto">
<h1>smartshapes editor</h1>
<p>This address needs the editor's session token. Open the full URL that
<code>smartshapes edit</code> printed in its terminal (it ends with <code>/&lt;token&gt;/</code>).</p>
</body>"""


def new_token(nbytes: int = 24) -> str:
    """A fresh URL-safe random session token (``nbytes`` of entropy, 32 characters by default)."""
    if not isinstance(nbytes, int) or not 16 <= nbytes <= 64:
        raise EditorError(f"token size must be an integer number of bytes in 16..64, got {nbytes!r}")
    return secrets.token_urlsafe(nbytes)


def _is_loopback(host: str) -> bool:
    h = host.strip("[]").lower()
    if h in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def _split_host_port(value: str) -> tuple[str, int | None]:
    """``"127.0.0.1:8080" -> ("127.0.0.1", 8080)``; ``"[::1]:80"`` and a missing port work too."""
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        if end < 0:
            return value, None
        host, rest = value[1:end], value[end + 1 :]
        port = rest[1:] if rest.startswith(":") else ""
    elif value.count(":") == 1:
        host, port = value.split(":")
    else:
        host, port = value, ""
    try:
        return host, int(port) if port else None
    except ValueError:
        return host, -1


@dataclass
class AccessGuard:
    """Token, Origin and Host checks for the editor's server (see the module docstring).

    Parameters
    ----------
    token : str
        The session token (URL-safe characters).
    host : str
        The address the server listens on (``127.0.0.1``, ``0.0.0.0``, a name...).
    port : int
        The port it is bound to (set once known: :attr:`port` may be assigned after binding).

    Examples
    --------
    >>> g = AccessGuard("abc" * 8, "127.0.0.1", 8080)
    >>> g.allows_origin("http://127.0.0.1:8080", "127.0.0.1:8080")
    True
    >>> g.allows_origin("http://evil.example", "127.0.0.1:8080")
    False
    >>> g.strip_token("/" + "abc" * 8 + "/index.html")
    '/index.html'
    >>> g.strip_token("/index.html") is None
    True
    """

    token: str
    host: str = "127.0.0.1"
    port: int | None = None
    refused: list[str] = field(default_factory=list)  # why recent requests were refused (tests, logs)

    def __post_init__(self) -> None:
        if not self.token or any(c not in "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_" for c in self.token):
            raise EditorError("the editor token must be a non-empty string of URL-safe characters (A-Z a-z 0-9 - _)")

    # --- the pieces ---------------------------------------------------------------------------
    @property
    def loopback_only(self) -> bool:
        """True when the server listens on a loopback address only (then Host is checked)."""
        return _is_loopback(self.host)

    def allows_host(self, host_header: str | None) -> bool:
        """The Host header names this server (any name when listening on every interface)."""
        if not host_header:
            return False
        name, port = _split_host_port(host_header)
        if self.port is not None and port not in (None, self.port):
            return False
        if self.loopback_only:
            return _is_loopback(name) or name == self.host.lower()
        return True

    def allows_origin(self, origin: str | None, host_header: str | None) -> bool:
        """A WebSocket handshake's Origin is this editor's own (``None``: not a browser)."""
        if origin is None:
            return True
        try:
            parts = urlsplit(origin.strip())
            port = parts.port
        except ValueError:
            return False
        if parts.scheme not in ("http", "https") or not parts.hostname:
            return False
        if port is None:
            port = 443 if parts.scheme == "https" else 80
        if self.port is not None and port != self.port:
            return False
        name = parts.hostname.lower()
        if self.loopback_only:
            return _is_loopback(name) or name == self.host.lower()
        # listening on every interface: the page must come from the address it connects to
        own, _ = _split_host_port(host_header or "")
        return name == own or (_is_loopback(name) and _is_loopback(own))

    def strip_token(self, path: str) -> str | None:
        """The request path without its leading ``/<token>`` (``None`` when the token is wrong)."""
        raw = unquote(path.partition("?")[0])
        prefix = "/" + self.token
        head = raw[: len(prefix)]
        if not hmac.compare_digest(head.encode(), prefix.encode()):
            return None
        rest = raw[len(prefix) :]
        if rest and not rest.startswith("/"):
            return None
        return rest or "/"

    # --- the hook -----------------------------------------------------------------------------
    def check(self, headers: Any, path: str) -> tuple[int, str] | str:
        """Decide on one request: the path to serve (token removed), or ``(status, reason)``.

        ``headers`` is a mapping with ``get`` (websockets' ``Headers``); ``path`` the request target.
        """
        host_header = headers.get("Host")
        if not self.allows_host(host_header):
            return self._refuse(http.HTTPStatus.FORBIDDEN, "the Host header does not name this editor")
        is_ws = (headers.get("Upgrade") or "").lower() == "websocket"
        rest = self.strip_token(path)
        if rest is None:
            return self._refuse(http.HTTPStatus.FORBIDDEN, "missing or wrong session token")
        if is_ws:
            if not self.allows_origin(headers.get("Origin"), host_header):
                return self._refuse(http.HTTPStatus.FORBIDDEN, "cross-origin WebSocket refused")
            if rest != "/":
                return self._refuse(http.HTTPStatus.NOT_FOUND, "unknown WebSocket path")
        return rest

    def _refuse(self, status: int, reason: str) -> tuple[int, str]:
        self.refused.append(reason)
        del self.refused[:-50]
        return int(status), reason

    @staticmethod
    def refused_body() -> bytes:
        return _REFUSED_PAGE


@dataclass
class Workspace:
    """The folder the browser may open files from and save files into.

    Parameters
    ----------
    root : path-like, optional
        The working folder (default: the current directory). It must exist.
    trusted : iterable of path-like
        Files the local user named on the command line: they may be opened and saved to
        even outside ``root``.

    Examples
    --------
    >>> import tempfile
    >>> ws = Workspace(tempfile.gettempdir())
    >>> ws.resolve("a.json").name
    'a.json'
    >>> ws.resolve("/etc/passwd")
    Traceback (most recent call last):
    ...
    smartshapes.errors.EditorError: /etc/passwd is outside the editor's working folder ...
    """

    root: Path | str | None = None
    trusted: set[Path] = field(default_factory=set)

    def __post_init__(self) -> None:
        root = Path(self.root).expanduser() if self.root is not None else Path.cwd()
        try:
            resolved = root.resolve(strict=True)
        except (OSError, RuntimeError):
            raise EditorError(f"the editor's working folder {root} does not exist") from None
        if not resolved.is_dir():
            raise EditorError(f"the editor's working folder {root} is not a folder")
        self.root = resolved
        self.trusted = {self._real(Path(p)) for p in self.trusted}

    @staticmethod
    def _real(p: Path) -> Path:
        try:
            return p.expanduser().resolve(strict=False)
        except (OSError, RuntimeError):  # a symlink loop
            raise EditorError(f"{p}: the path cannot be resolved (a symbolic link loop?)") from None

    def trust(self, path: str | os.PathLike[str]) -> Path:
        """Allow one file outside the working folder (a file named on the command line)."""
        real = self._real(Path(path))
        self.trusted.add(real)
        return real

    def resolve(self, path: str | os.PathLike[str], *, purpose: str = "open") -> Path:
        """``path`` (relative paths are taken from the working folder), checked to stay inside it.

        Symlinks are resolved first. Raises :class:`~smartshapes.errors.EditorError` naming the
        path (never reading it) when it leads outside the working folder.
        """
        text = str(path).strip()
        if not text:
            raise EditorError(f"type a path to {purpose} first")
        if "\x00" in text:
            raise EditorError("a path cannot contain a NUL character")
        p = Path(text).expanduser()
        assert self.root is not None  # by construction: __post_init__ replaces None by the resolved folder
        if not p.is_absolute():
            p = Path(self.root) / p
        real = self._real(p)
        if real in self.trusted:
            return real
        root = Path(self.root)
        if real != root and root not in real.parents:
            raise EditorError(
                f"{text} is outside the editor's working folder {root}; the editor only opens and saves "
                "files there (start it with --root DIR to choose another folder)"
            )
        return real
