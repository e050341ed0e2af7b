"""Reading and writing grammar objects: ``core.Element`` JSON, validated, saved atomically.

An object file (``OBJ.json``) is the :meth:`Element.to_json` of the object: every element has a
stable ``id``, its ``type``, its ``params`` and ``children``; persistent elements carry
``"persistent": true``. :func:`load_object` names the file in every error; :func:`save_object`
writes through :func:`smartshapes.core.io.write_text_atomic`, so a failed save never leaves a
half-written file and an input file is never touched by a failed edit.
"""

from __future__ import annotations

import os
from pathlib import Path

from smartshapes.core.element import Element
from smartshapes.core.io import check_input_file, write_text_atomic
from smartshapes.errors import BadFile, BadInput

__all__ = ["load_object", "save_object"]


def load_object(path: str | os.PathLike[str], grammar=None) -> Element:
    """Read an element-JSON object; with ``grammar``, also check its element types match.

    Raises :class:`~smartshapes.errors.BadFile` (naming the file) for unreadable or malformed
    files and for objects the grammar cannot deform.
    """
    p = check_input_file(path, formats=(".json",), what="object (element JSON)")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise BadFile(p, f"is not UTF-8 text (byte {exc.start})", "save the object as element JSON") from None
    try:
        root = Element.from_json(text, where=str(p))
    except BadInput as exc:
        msg = str(exc)
        if msg.startswith(str(p)):
            msg = msg[len(str(p)) :].lstrip(": ")
        raise BadFile(p, msg, "write it with 'smartshapes grammars new' or Element.to_json") from None
    if grammar is not None:
        try:
            grammar.validate(root, where=str(p))
        except BadInput as exc:
            raise BadFile(p, str(exc).split(": ", 1)[-1], f"use the grammar made for this object (its root is a {root.type!r})") from None
    return root


def save_object(root: Element, path: str | os.PathLike[str]) -> Path:
    """Write ``root`` as element JSON, atomically; returns the path."""
    p = Path(path)
    if p.suffix.lower() != ".json":
        raise BadInput(f"{p}: objects are saved as element JSON; give a .json output path")
    return write_text_atomic(p, root.to_json(indent=None) + "\n")
