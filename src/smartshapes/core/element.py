"""Complex objects: typed elements in a hierarchy (thesis 3.1.1, Table 3.1).

An :class:`Element` ``e`` has a semantic type ``t(e)`` (:attr:`Element.type`), internal parameters
(:attr:`Element.params`: its geometric or semantic description, e.g. a branch's two extremities
and radius), children ``C(e)`` (:attr:`Element.children`) and a parent ``P(e)``
(:attr:`Element.parent`) with ``e in C(P(e))``. A *simple object* has no children; a *complex
object* has some. The root of a hierarchy is the object ``e_0`` a user edits as a whole.

Elements are meant for hierarchies people edit (a tree's branches, a house's walls): tens to a few
thousand objects. Large collections (100k world points, mesh vertices) are arrays, not Elements.

Ids are stable: an element keeps its id through :meth:`Element.copy` and a JSON round trip, so
an edit history (undo/redo) and the editor can refer to elements across states. Fresh ids are
``"e<N>"`` from a process-wide counter that :meth:`Element.from_dict` moves past any id it loads,
so a loaded tree and new elements never collide.
"""

from __future__ import annotations

import enum
import itertools
import json
import re
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from smartshapes.errors import BadFile, BadInput

__all__ = ["Element", "Relation", "relation", "encode_value", "decode_value"]

_ids = itertools.count(1)
_ID_RE = re.compile(r"^e(\d+)$")
FORMAT = "smartshapes.element"
FORMAT_VERSION = 1


def _fresh_id() -> str:
    return f"e{next(_ids)}"


def _reserve_id(eid: str) -> None:
    """Move the id counter past a loaded ``e<N>`` id so fresh ids never collide with it."""
    global _ids
    m = _ID_RE.match(eid)
    if m:
        n = int(m.group(1))
        current = next(_ids)
        _ids = itertools.count(max(current, n + 1))


class Relation(enum.Enum):
    """Relation ``t(e, S)`` of an element ``e`` to an emitter ``S`` (thesis 3.4.3.3, Eq. 3.10).

    Read as "the emitter is the element's ...": ``PARENT`` when ``S = P(e)`` (a deformation
    coming down the hierarchy), ``CHILD`` when ``S in C(e)`` (coming up), ``SELF`` when ``S = e``,
    ``NONE`` otherwise, including the user's own edits (``S = 0``, passed as ``None``).
    """

    NONE = "none"
    CHILD = "child"
    PARENT = "parent"
    SELF = "self"


def relation(element: "Element", emitter: "Element | None") -> Relation:
    """Relation of ``element`` to ``emitter`` (see :class:`Relation`); ``emitter=None`` is the user."""
    if emitter is None:
        return Relation.NONE
    if emitter is element:
        return Relation.SELF
    if element.parent is emitter:
        return Relation.PARENT
    if emitter.parent is element:
        return Relation.CHILD
    return Relation.NONE


# --- parameter encoding ----------------------------------------------------------------------
def encode_value(value: Any) -> Any:
    """Turn a parameter value into plain JSON (numpy arrays and scalars included).

    Arrays become ``{"__ndarray__": nested lists, "dtype": "float64"}``; floats keep full
    precision (JSON ``repr`` round trips float64 exactly).
    """
    if isinstance(value, np.ndarray):
        return {"__ndarray__": value.tolist(), "dtype": value.dtype.str, "shape": list(value.shape)}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): encode_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [encode_value(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise BadInput(f"element parameter of type {type(value).__name__} cannot be saved; use numbers, strings, lists, dicts or numpy arrays")


def decode_value(value: Any) -> Any:
    """Inverse of :func:`encode_value`."""
    if isinstance(value, dict):
        if "__ndarray__" in value:
            dt = np.dtype(value.get("dtype", "float64"))
            if dt.kind not in "biuf":  # no objects, strings or voids: they could hold anything, or be huge
                raise BadInput(f"an encoded parameter array has dtype {dt.str}; only booleans, integers and floats are stored")
            arr = np.array(value["__ndarray__"], dtype=dt)
            return arr.reshape(value.get("shape", arr.shape))
        return {k: decode_value(v) for k, v in value.items()}
    if isinstance(value, list):
        return [decode_value(v) for v in value]
    return value


def _copy_value(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, dict):
        return {k: _copy_value(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy_value(v) for v in value]
    return value


def _values_equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype.kind == b.dtype.kind and bool(np.array_equal(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_values_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_values_equal(x, y) for x, y in zip(a, b))
    return a == b


class Element:
    """A typed element of a complex object (thesis 3.1.1).

    Parameters
    ----------
    type : str
        The semantic type ``t(e)``, e.g. ``"branch"``, ``"wall"``, ``"house"``.
    params : mapping, optional
        Internal parameters. Values are numbers, strings, lists, dicts or numpy arrays (copied).
    children : iterable of Element, optional
        Sub-objects ``C(e)``; they are detached from any previous parent.
    id : str, optional
        Stable identifier; a fresh ``"e<N>"`` when omitted.
    persistent : bool
        Tag read by tools that must not change this element (thesis 3.4.3.5).

    Examples
    --------
    >>> trunk = Element("branch", {"radius": 0.3})
    >>> leaf = trunk.add_child(Element("branch", {"radius": 0.1}))
    >>> leaf.parent is trunk, [e.type for e in trunk.preorder()]
    (True, ['branch', 'branch'])
    """

    __slots__ = ("type", "params", "_children", "_parent", "id", "persistent", "__weakref__")

    def __init__(
        self,
        type: str,
        params: Mapping[str, Any] | None = None,
        children: "list[Element] | tuple[Element, ...] | None" = None,
        *,
        id: str | None = None,
        persistent: bool = False,
    ):
        if not isinstance(type, str) or not type:
            raise BadInput(f"an element type must be a non-empty string, got {type!r}")
        self.type = type
        self.params: dict[str, Any] = {str(k): _copy_value(v) for k, v in (params or {}).items()}
        self._children: list[Element] = []
        self._parent: Element | None = None
        self.id = str(id) if id is not None else _fresh_id()
        self.persistent = bool(persistent)
        for c in children or ():
            self.add_child(c)

    # --- hierarchy --------------------------------------------------------------------------
    @property
    def children(self) -> tuple["Element", ...]:
        """``C(e)``, in order (a tuple: change it with :meth:`add_child` / :meth:`remove_child`)."""
        return tuple(self._children)

    @property
    def parent(self) -> "Element | None":
        """``P(e)``, or ``None`` for the root."""
        return self._parent

    @property
    def is_simple(self) -> bool:
        """A simple object has no sub-objects (thesis 3.1.1)."""
        return not self._children

    @property
    def root(self) -> "Element":
        e = self
        while e._parent is not None:
            e = e._parent
        return e

    @property
    def depth(self) -> int:
        """Number of ancestors (0 for the root)."""
        return sum(1 for _ in self.ancestors())

    def add_child(self, child: "Element", index: int | None = None) -> "Element":
        """Attach ``child`` (detaching it from its previous parent) and return it."""
        if not isinstance(child, Element):
            raise BadInput(f"children must be Elements, got {type(child).__name__}")
        if child is self or any(a is child for a in self.ancestors()):
            raise BadInput(f"cannot make {child.id} ({child.type}) a child of its own descendant {self.id}")
        child.detach()
        child._parent = self
        if index is None:
            self._children.append(child)
        else:
            self._children.insert(index, child)
        return child

    def remove_child(self, child: "Element") -> "Element":
        """Detach ``child`` from this element and return it."""
        for i, c in enumerate(self._children):
            if c is child:
                del self._children[i]
                child._parent = None
                return child
        raise BadInput(f"{child.id} ({child.type}) is not a child of {self.id} ({self.type})")

    def replace_child(self, old: "Element", new: "Element") -> "Element":
        """Put ``new`` where ``old`` was among the children; ``old`` is detached."""
        i = self.index_of(old)
        self.remove_child(old)
        return self.add_child(new, i)

    def index_of(self, child: "Element") -> int:
        for i, c in enumerate(self._children):
            if c is child:
                return i
        raise BadInput(f"{child.id} ({child.type}) is not a child of {self.id} ({self.type})")

    def detach(self) -> "Element":
        """Remove this element from its parent (no-op for a root); returns self."""
        if self._parent is not None:
            self._parent.remove_child(self)
        return self

    # --- traversal --------------------------------------------------------------------------
    def preorder(self) -> Iterator["Element"]:
        """This element, then each child's subtree in order (iterative: deep trees are fine)."""
        stack = [self]
        while stack:
            e = stack.pop()
            yield e
            stack.extend(reversed(e._children))

    def postorder(self) -> Iterator["Element"]:
        """Each child's subtree in order, then this element (leaves before their parents)."""
        stack: list[tuple[Element, bool]] = [(self, False)]
        while stack:
            e, seen = stack.pop()
            if seen:
                yield e
            else:
                stack.append((e, True))
                stack.extend((c, False) for c in reversed(e._children))

    def ancestors(self) -> Iterator["Element"]:
        """``P(e), P(P(e)), ...`` up to the root."""
        e = self._parent
        while e is not None:
            yield e
            e = e._parent

    def descendants(self) -> Iterator["Element"]:
        """Every element below this one, in pre-order."""
        it = self.preorder()
        next(it)
        yield from it

    def leaves(self) -> Iterator["Element"]:
        return (e for e in self.preorder() if not e._children)

    def siblings(self) -> tuple["Element", ...]:
        if self._parent is None:
            return ()
        return tuple(c for c in self._parent._children if c is not self)

    def of_type(self, type: str) -> list["Element"]:
        """All elements of this subtree with ``t(e) == type``, in pre-order."""
        return [e for e in self.preorder() if e.type == type]

    def find(self, id: str) -> "Element":
        """The element of this subtree with the given id."""
        for e in self.preorder():
            if e.id == id:
                return e
        raise BadInput(f"no element with id {id!r} under {self.id} ({self.type})")

    def index(self) -> dict[str, "Element"]:
        """id -> element for this subtree; raises if two elements share an id."""
        out: dict[str, Element] = {}
        for e in self.preorder():
            if e.id in out:
                raise BadInput(f"two elements share the id {e.id!r} ({out[e.id].type} and {e.type})")
            out[e.id] = e
        return out

    def relation_to(self, emitter: "Element | None") -> Relation:
        """``t(self, emitter)``: see :func:`relation`."""
        return relation(self, emitter)

    def __len__(self) -> int:
        """Number of elements in this subtree (itself included)."""
        return sum(1 for _ in self.preorder())

    def __iter__(self) -> Iterator["Element"]:
        return iter(self._children)

    def __repr__(self) -> str:
        return f"Element({self.type!r}, id={self.id!r}, params={sorted(self.params)}, children={len(self._children)})"

    # --- copies and comparison ----------------------------------------------------------------
    def copy(self, *, new_ids: bool = False) -> "Element":
        """Deep copy of this subtree (detached). Ids are kept unless ``new_ids`` (e.g. for a paste)."""
        clones: dict[int, Element] = {}
        for e in self.preorder():
            c = Element.__new__(Element)
            c.type = e.type
            c.params = {k: _copy_value(v) for k, v in e.params.items()}
            c._children = []
            c._parent = None
            c.id = _fresh_id() if new_ids else e.id
            c.persistent = e.persistent
            clones[id(e)] = c
            if e is not self:
                parent = clones[id(e._parent)]
                c._parent = parent
                parent._children.append(c)
        return clones[id(self)]

    __deepcopy__ = lambda self, memo: self.copy()  # noqa: E731  (copy.deepcopy support)

    def same_as(self, other: "Element") -> bool:
        """Structural equality: same ids, types, parameters (arrays exactly), tags and shape."""
        a_list, b_list = list(self.preorder()), list(other.preorder())
        if len(a_list) != len(b_list):
            return False
        for a, b in zip(a_list, b_list):
            if (a.id, a.type, a.persistent, len(a._children)) != (b.id, b.type, b.persistent, len(b._children)):
                return False
            if a.params.keys() != b.params.keys():
                return False
            if not all(_values_equal(a.params[k], b.params[k]) for k in a.params):
                return False
        return True

    # --- serialisation ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description of this subtree: ``{id, type, params, persistent, children}``."""

        def one(e: Element) -> dict[str, Any]:
            d: dict[str, Any] = {"id": e.id, "type": e.type, "params": encode_value(e.params)}
            if e.persistent:
                d["persistent"] = True
            d["children"] = [one(c) for c in e._children]
            return d

        return one(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "element") -> "Element":
        """Rebuild a subtree written by :meth:`to_dict`; ``where`` names the source in errors."""

        def build(d: Any, path: str) -> Element:
            if not isinstance(d, Mapping):
                raise BadInput(f"{path}: expected an object with 'type', got {type(d).__name__}")
            if "type" not in d:
                raise BadInput(f"{path}: missing 'type'")
            params = d.get("params", {})
            if not isinstance(params, Mapping):
                raise BadInput(f"{path}.params: expected an object, got {type(params).__name__}")
            kids = d.get("children", [])
            if not isinstance(kids, list):
                raise BadInput(f"{path}.children: expected a list, got {type(kids).__name__}")
            eid = d.get("id")
            if eid is not None:
                _reserve_id(str(eid))
            try:
                e = cls(str(d["type"]), decode_value(dict(params)), id=eid, persistent=bool(d.get("persistent", False)))
            except (TypeError, ValueError) as exc:
                raise BadInput(f"{path}: {exc}") from None
            for i, c in enumerate(kids):
                e.add_child(build(c, f"{path}.children[{i}]"))
            return e

        root = build(data, where)
        root.index()  # duplicate ids are an error
        return root

    def to_json(self, **kwargs: Any) -> str:
        """JSON text with a format header: ``{"format", "version", "root"}``."""
        kwargs.setdefault("indent", 1)
        return json.dumps({"format": FORMAT, "version": FORMAT_VERSION, "root": self.to_dict()}, **kwargs)

    @classmethod
    def from_json(cls, text: str, *, where: str = "<json>") -> "Element":
        """Parse :meth:`to_json` output (or a bare :meth:`to_dict` object)."""
        from smartshapes.core.io import loads_json

        # bounded parse + the element schema (smartshapes.core.schemas.ELEMENT): depth, sizes, types, finite numbers
        try:
            data = loads_json(text, where=where, format=FORMAT)
        except BadFile as exc:  # from_json reports BadInput (a string is not a file); the message names `where`
            raise BadInput(str(exc)) from None
        if isinstance(data, Mapping) and "root" in data:
            if data.get("format", FORMAT) != FORMAT:
                raise BadInput(f"{where}: format is {data.get('format')!r}, expected {FORMAT!r}")
            if int(data.get("version", 1)) > FORMAT_VERSION:
                raise BadInput(f"{where}: written by a newer smartshapes (version {data['version']}); upgrade smartshapes")
            data = data["root"]
        from smartshapes.core.validate import redact

        try:
            return cls.from_dict(data, where=where)
        except BadInput as exc:  # its own checks quote ids and types: no string of the file is repeated
            msg = str(exc)
            head = where if msg.startswith(where) else ""
            raise BadInput(head + redact(msg[len(head) :], data)) from None
