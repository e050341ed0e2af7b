"""Process-level set-up that must never stop smartshapes from starting: the numba cache folder.

Numba compiles the ``@njit(cache=True)`` kernels of smartshapes once and stores them in a cache
folder: next to the sources (``__pycache__``), else in the user's cache (``~/.cache/numba``). When
neither is writable (a read-only install with no writable ``HOME``, a container, a locked-down
CI runner) numba raises ``RuntimeError: cannot cache function ...`` *at import*, so the CLI died
before parsing its arguments. :func:`configure_numba_cache`, called by ``smartshapes/__init__``
before any tool imports numba, checks those folders and otherwise points ``NUMBA_CACHE_DIR`` at
a private folder in the system temporary directory; if even that is not writable, kernels are
compiled without a cache (slower first calls, nothing else changes).
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["configure_numba_cache", "writable_dir"]

log = logging.getLogger("smartshapes")
_done: str | None = None


def writable_dir(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is (or can be made) a folder we can create files in."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except (OSError, ValueError):
        return False
    return True


def _user_cache() -> Path | None:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    if base.startswith("~"):  # no HOME and no passwd entry
        return None
    return Path(base) / "numba"


def _fallback_dir() -> Path:
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    return Path(tempfile.gettempdir()) / f"smartshapes-numba-cache-{uid}"


def _disable_numba_caching() -> None:
    """Last resort: compile without a cache instead of raising at decoration time."""
    try:
        from numba.core import dispatcher
    except Exception:  # numba itself unusable: the import error will say so where it is used
        return
    original = dispatcher.Dispatcher.enable_caching
    if getattr(original, "_smartshapes_safe", False):
        return

    def enable_caching(self: Any) -> None:  # pragma: no cover - only without any writable folder
        try:
            original(self)
        except RuntimeError:
            from numba.core.caching import NullCache

            self._cache = NullCache()

    enable_caching._smartshapes_safe = True  # type: ignore[attr-defined]
    dispatcher.Dispatcher.enable_caching = enable_caching  # type: ignore[method-assign]  # numba's hook, patched on purpose


def configure_numba_cache() -> str | None:
    """Make sure numba has a writable cache folder; returns the folder chosen (``None``: numba's own).

    Order: a usable ``NUMBA_CACHE_DIR`` the user set; numba's defaults (next to the sources, the
    user cache) when writable; ``$TMPDIR/smartshapes-numba-cache-<uid>``; no cache at all.
    Idempotent and cheap (a few system calls).
    """
    global _done
    if _done is not None:
        return _done or None
    chosen: str | None = None
    env = os.environ.get("NUMBA_CACHE_DIR")
    here = Path(__file__).resolve().parent / "__pycache__"
    user = _user_cache()
    if env and writable_dir(env):
        chosen = env
    elif not env and (writable_dir(here) or (user is not None and writable_dir(user))):
        chosen = None  # numba's own locators will find a writable folder
    else:
        fb = _fallback_dir()
        if writable_dir(fb):
            try:
                os.chmod(fb, 0o700)
            except OSError:
                pass
            chosen = str(fb)
            log.info("numba cache: %s (the default folders are not writable)", fb)
        else:
            chosen = None
            _disable_numba_caching()
            log.info("numba cache: no writable folder; compiling without a cache")
        if env is not None or chosen is not None:
            os.environ["NUMBA_CACHE_DIR"] = chosen or ""
        if "numba" in sys.modules:  # numba read NUMBA_CACHE_DIR at import: update its config too
            try:
                from numba.core import config

                config.CACHE_DIR = chosen or ""  # type: ignore[attr-defined]  # set at run time by numba
            except Exception:
                pass
    _done = chosen or ""
    return chosen
