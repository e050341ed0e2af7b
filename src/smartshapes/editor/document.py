"""The edited state of an editor page, its undo/redo history and its lock.

Every editor page edits one :class:`Document`: the current state of the object the page works on
(any Python value: an :class:`~smartshapes.core.element.Element` tree, a
:class:`~smartshapes.core.heightmap.Heightmap`, a world), the path it was loaded from, whether it
changed since it was last saved, and a bounded :class:`History` of the commands applied to it.

A *command* is either

* a :class:`Snapshot`: the state before and after the edit, both deep copies, so undo and redo
  restore those values exactly (``Element.same_as`` holds), or
* any object with ``apply(state) -> state`` and ``revert(state) -> state`` (see :class:`Command`),
  for edits whose snapshots would be too large (a brush stroke on a 100k-point world).

The editor runs each session's handlers one at a time (:mod:`smartshapes.editor.jobs`), but
scripts and tests may edit a document from other threads, so every method that reads or writes
the state takes the document's :class:`threading.RLock` (:attr:`Document.lock`). A page that
mutates ``doc.state`` in place must hold it too::

    with doc.lock:
        ...

Never hold the lock during a long computation: compute on a copy, then :meth:`Document.set_state`
(a cancelled job can then always be abandoned, and Undo never waits). Every change happens in a
:func:`~smartshapes.editor.jobs.protected` section: a cancelled job cannot change the document,
and a cancellation never lands half-way through a change.

Change listeners (:meth:`Document.on_change`) are called after each change, outside the lock,
so a page can redraw its scene without blocking other editors.

>>> doc = Document([1, 2])
>>> doc.set_state([1, 2, 3], label="append 3")
[1, 2, 3]
>>> doc.undo(), doc.state
(True, [1, 2])
>>> doc.redo(), doc.state, doc.dirty
(True, [1, 2, 3], True)
"""

from __future__ import annotations

import copy as _copy
import itertools
import logging
import os
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from smartshapes.editor.jobs import protected
from smartshapes.errors import BadInput, EditorError

__all__ = ["Command", "Snapshot", "History", "Document", "ChangeEvent"]

log = logging.getLogger(__name__)


@runtime_checkable
class Command(Protocol):
    """An undoable edit: ``revert(apply(s))`` must give back a state equal to ``s``.

    ``apply`` and ``revert`` may return a new value or the (mutated) state they were given; they
    must not leave the state half-changed when they raise.
    """

    def apply(self, state: Any) -> Any: ...

    def revert(self, state: Any) -> Any: ...


def _label_of(command: Any) -> str:
    return str(getattr(command, "label", "") or type(command).__name__)


@dataclass(frozen=True)
class Snapshot:
    """A command given by the state before and after an edit.

    Both states are stored as copies (made by ``copy``) and copied again each time they are
    restored, so the live state never aliases the history.

    Parameters
    ----------
    before, after : any
        The state before and after the edit.
    label : str
        What the edit was, for the status line ("regenerate tree, seed 3").
    copy : callable
        Deep copy used for the states; :func:`copy.deepcopy` by default (``Element`` supports it).
    """

    before: Any
    after: Any
    label: str = "edit"
    copy: Callable[[Any], Any] = field(default=_copy.deepcopy, repr=False, compare=False)

    @classmethod
    def of(cls, before: Any, after: Any, label: str = "edit", *, copy: Callable[[Any], Any] = _copy.deepcopy) -> "Snapshot":
        """A snapshot holding copies of ``before`` and ``after`` (the arguments stay the caller's)."""
        return cls(copy(before), copy(after), label, copy)

    def apply(self, state: Any) -> Any:
        return self.copy(self.after)

    def revert(self, state: Any) -> Any:
        return self.copy(self.before)


@dataclass
class _Entry:
    command: Any
    serial: int


class History:
    """Two bounded stacks of commands: the ones that can be undone and the ones that can be redone.

    :class:`History` only keeps commands; :class:`Document` applies them. Doing a new command
    clears the redo stack. At most ``max_depth`` commands are kept for undo; the oldest are
    dropped first.

    Parameters
    ----------
    max_depth : int
        How many commands can be undone in a row (>= 1).
    """

    def __init__(self, max_depth: int = 100):
        if not isinstance(max_depth, int) or max_depth < 1:
            raise BadInput(f"history max_depth must be an integer >= 1, got {max_depth!r}")
        self.max_depth = max_depth
        self._undo: deque[_Entry] = deque()
        self._redo: list[_Entry] = []
        self._serials = itertools.count(1)
        self._floor = 0  # serial of the newest command dropped off the bottom of the undo stack

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    @property
    def undo_labels(self) -> list[str]:
        """Labels of the undoable commands, most recent last."""
        return [_label_of(e.command) for e in self._undo]

    @property
    def redo_labels(self) -> list[str]:
        """Labels of the redoable commands, next redo last."""
        return [_label_of(e.command) for e in self._redo]

    @property
    def position(self) -> int:
        """Serial number of the last applied command (or of the last one forgotten, when none is
        left to undo).

        Two equal positions mean the same point in the edit history, which is how
        :class:`Document` knows that undoing back to the saved state makes it clean again.
        """
        return self._undo[-1].serial if self._undo else self._floor

    def push(self, command: Any) -> None:
        """Record a command that was just applied; the redo stack is cleared."""
        self._undo.append(_Entry(command, next(self._serials)))
        self._redo.clear()
        while len(self._undo) > self.max_depth:
            self._floor = self._undo.popleft().serial

    def pop_undo(self) -> _Entry:
        return self._undo.pop()

    def push_redo(self, entry: _Entry) -> None:
        self._redo.append(entry)

    def pop_redo(self) -> _Entry:
        return self._redo.pop()

    def push_undo(self, entry: _Entry) -> None:
        self._undo.append(entry)

    def clear(self) -> None:
        """Forget every command (after a file is opened); the position moves to a fresh serial."""
        self._undo.clear()
        self._redo.clear()
        self._floor = next(self._serials)

    def __len__(self) -> int:
        return len(self._undo)


@dataclass(frozen=True)
class ChangeEvent:
    """What a change listener is told: the document and why it changed.

    ``reason`` is one of ``"do"``, ``"undo"``, ``"redo"``, ``"replace"`` (a file was opened or the
    state was reset), ``"restore"`` (a replace failed and the previous state is back) and
    ``"save"``; ``label`` is the command's label (or the path for
    open/save).
    """

    document: "Document"
    reason: str
    label: str = ""


class Document:
    """The state a page edits, with its lock, history, source path and dirty flag.

    Parameters
    ----------
    state : any
        The initial state. It is *not* copied: the document owns it from now on.
    path : str or os.PathLike, optional
        Where the state was loaded from; :meth:`save` writes there by default.
    encode : callable, optional
        ``encode(state) -> bytes``, the file content of the state (for :meth:`to_bytes`, i.e.
        downloads, and for :meth:`save` when no ``save`` function is given).
    save : callable, optional
        ``save(state, path)``, an atomic writer whose format follows the path's extension (e.g.
        :func:`smartshapes.core.io.save_heightmap`). Without it :meth:`save` writes ``encode``'s
        bytes atomically. A page with neither cannot save.
    copy : callable
        Deep copy of a state, used for snapshots; :func:`copy.deepcopy` by default.
    max_depth : int
        Number of edits that can be undone in a row.
    name : str
        What the document is, for messages ("tree", "terrain").
    """

    def __init__(
        self,
        state: Any,
        *,
        path: str | os.PathLike[str] | None = None,
        encode: Callable[[Any], bytes] | None = None,
        save: Callable[[Any, Path], Any] | None = None,
        copy: Callable[[Any], Any] = _copy.deepcopy,
        max_depth: int = 100,
        name: str = "document",
    ):
        self.lock = threading.RLock()
        self.history = History(max_depth)
        self.name = name
        self._state = state
        self._path = Path(path) if path is not None else None
        self._encode = encode
        self._save = save
        self._copy = copy
        self._saved_position: int | None = 0
        self._listeners: list[Callable[[ChangeEvent], None]] = []

    # --- state --------------------------------------------------------------------------------
    @property
    def state(self) -> Any:
        """The current state (read it under :attr:`lock` if another thread may edit)."""
        with self.lock:
            return self._state

    @property
    def path(self) -> Path | None:
        """The file the state came from or was last saved to."""
        with self.lock:
            return self._path

    @property
    def dirty(self) -> bool:
        """True when the state differs from the last one opened or saved."""
        with self.lock:
            return self._saved_position != self.history.position

    @property
    def can_undo(self) -> bool:
        with self.lock:
            return self.history.can_undo

    @property
    def can_redo(self) -> bool:
        with self.lock:
            return self.history.can_redo

    def copy_state(self) -> Any:
        """A deep copy of the current state, taken under the lock."""
        with self.lock:
            return self._copy(self._state)

    # --- editing ------------------------------------------------------------------------------
    def do(self, command: Any) -> Any:
        """Apply ``command`` to the state, record it for undo and return the new state.

        If ``command.apply`` raises, the state and the history are unchanged and the error
        propagates (the editor shows it in its status line).
        """
        if not isinstance(command, Command):
            raise BadInput(f"a command needs apply(state) and revert(state) methods, got {type(command).__name__}")
        with self.lock:
            new_state = command.apply(self._state)
            with protected():  # a cancelled job changes nothing; a cancel never lands half-way
                self._state = new_state
                self.history.push(command)
        self._notify("do", _label_of(command))
        return new_state

    def set_state(self, new_state: Any, label: str = "edit") -> Any:
        """Make ``new_state`` current as one undoable edit (a :class:`Snapshot` of both states).

        The document keeps ``new_state`` itself as the live state and stores copies in the
        history, so later in-place edits of the live state cannot change what undo restores.
        """
        with self.lock:
            command = Snapshot.of(self._state, new_state, label, copy=self._copy)
            with protected():
                self._state = new_state
                self.history.push(command)
        self._notify("do", label)
        return new_state

    def undo(self) -> bool:
        """Revert the last command; False (and no change) when there is nothing to undo."""
        with self.lock, protected():
            if not self.history.can_undo:
                return False
            entry = self.history.pop_undo()
            try:
                self._state = entry.command.revert(self._state)
            except BaseException:
                self.history.push_undo(entry)
                raise
            self.history.push_redo(entry)
        self._notify("undo", _label_of(entry.command))
        return True

    def redo(self) -> bool:
        """Re-apply the last undone command; False when there is nothing to redo."""
        with self.lock, protected():
            if not self.history.can_redo:
                return False
            entry = self.history.pop_redo()
            try:
                self._state = entry.command.apply(self._state)
            except BaseException:
                self.history.push_redo(entry)
                raise
            self.history.push_undo(entry)
        self._notify("redo", _label_of(entry.command))
        return True

    def replace(self, state: Any, *, path: str | os.PathLike[str] | None = None) -> None:
        """Start over from ``state`` (a file was opened): the history is cleared, not dirty.

        Transactional: if a change listener fails on the new state (the page cannot draw it),
        the previous state, path and history come back, the listeners are told again, and the
        error propagates -- nothing changed.
        """
        with self.lock, protected():
            before = (self._state, self._path, self.history, self._saved_position)
            self._state = state
            self._path = Path(path) if path is not None else None
            fresh = History(self.history.max_depth)
            fresh._serials = self.history._serials
            self.history = fresh
            self.history.clear()
            self._saved_position = self.history.position
        try:
            self._notify("replace", str(path or ""))
        except BaseException:
            with self.lock, protected():
                self._state, self._path, self.history, self._saved_position = before
            try:
                self._notify("restore", str(before[1] or ""))
            except Exception:
                log.exception("%s: could not redraw the previous state after a failed open", self.name)
            raise

    # --- files --------------------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The file content of the current state (for a download)."""
        if self._encode is None:
            raise EditorError(f"the {self.name} cannot be saved: this page has no file format")
        with self.lock:
            data = self._encode(self._state)
        if not isinstance(data, (bytes, bytearray)):
            raise EditorError(f"the {self.name} encoder returned {type(data).__name__}, expected bytes")
        return bytes(data)

    def save(self, path: str | os.PathLike[str] | None = None) -> Path:
        """Write the state atomically to ``path`` (default: :attr:`path`) and return the path.

        The page's ``save`` function is used if it has one, else ``encode``'s bytes go through
        :func:`smartshapes.core.io.write_bytes_atomic`; either way the file is replaced in one
        step, so a failed save leaves the previous file untouched. Afterwards the document is
        clean and :attr:`path` is the saved path. The lock is held while writing, so the state
        cannot change under the writer.
        """
        with self.lock:
            target = Path(path) if path is not None and str(path).strip() != "" else self._path
            if target is None:
                raise EditorError(f"the {self.name} has no file yet; enter a path to save it to")
            if self._save is not None:
                self._save(self._state, target)
            elif self._encode is not None:
                from smartshapes.core.io import write_bytes_atomic  # lazy: the shell starts without io

                write_bytes_atomic(target, self.to_bytes())
            else:
                raise EditorError(f"the {self.name} cannot be saved: this page has no file format")
            self._path = target
            self._saved_position = self.history.position
        self._notify("save", str(target))
        return target

    def mark_clean(self) -> None:
        """Declare the current state saved (e.g. after the page saved it another way)."""
        with self.lock:
            self._saved_position = self.history.position

    # --- listeners ----------------------------------------------------------------------------
    def on_change(self, listener: Callable[[ChangeEvent], None]) -> Callable[[], None]:
        """Call ``listener(event)`` after every change; returns a function that unsubscribes it."""
        with self.lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self.lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return unsubscribe

    def _notify(self, reason: str, label: str) -> None:
        with self.lock:
            listeners = list(self._listeners)
        event = ChangeEvent(self, reason, label)
        first_error: BaseException | None = None
        for listener in listeners:  # every listener runs even if one fails; the first error is raised
            try:
                listener(event)
            except Exception as exc:
                log.exception("change listener %r of %s failed", listener, self.name)
                first_error = first_error or exc
        if first_error is not None:
            raise first_error

    def __repr__(self) -> str:
        return (
            f"Document({self.name!r}, path={str(self._path) if self._path else None!r}, "
            f"undo={len(self.history)}, redo={len(self.history.redo_labels)}, dirty={self.dirty})"
        )
