"""Grammars and their production rules ``R(t(e), t(d), t(e, S))`` (thesis Eqs. 3.6-3.11).

A :class:`Grammar` holds

* its **rules**: plain Python callables ``fn(symbol, ctx) -> iterable of Symbol | Terminal``,
  keyed by ``(element type, deformation kind, relation of the emitter)`` (Eq. 3.10). A rule
  returns ``D' = D_up ⊕ D_down`` (Eq. 3.11) as new symbols, and ``D_internal`` as terminals
  (Eq. 3.7). Several rules may share a key: they are alternatives, tried by decreasing
  ``priority`` (then registration order); the first one that is enabled and whose ``when``
  predicate accepts the symbol rewrites it. Switching rules on and off at run time is how the
  deformation behaviour changes in context (3.4.4.2: "interpreting a subsequent free-form
  deformation as a radius change").
* its **appliers**: the functions that carry out terminal symbols on internal parameters,
  keyed by ``(element type, deformation kind)`` (:meth:`Grammar.internal`);
* its **element types** (:meth:`Grammar.declare`): which parameters hold points, colours and
  radii (used by the naive deformation and the faithfulness measure), and each type's anchor
  point (where a local edit grabs it);
* its **coherency checks** (:class:`~smartshapes.core.coherency.CoherencyChecks`).

A rule registered for kind ``"geometric"`` applies to every geometric deformation (sculpt,
affine, translate, scale and any user-registered geometric kind) that has no rule of its own
with a higher priority.

The library writes its rules as module-level functions and registers them from a table of
:class:`RuleSpec` rows (:meth:`Grammar.add_rules`): a rule that needs more than ``(symbol, ctx)``
gets it bound as keyword arguments (``functools.partial``), so the table is plain data.

Grammars compose: :meth:`Grammar.include` copies another grammar's rules, appliers, types and
checks, which is how the scene grammar reuses the tree, house, forest and flock behaviours
(3.4.4.6).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Deformation, deformation_types
from smartshapes.grammars.symbols import PHASE_INTERNAL, Symbol, Terminal

__all__ = ["Rule", "RuleSpec", "Grammar", "Context", "ElementType", "RuleFn", "ALL_RELATIONS"]

RuleFn = Callable[[Symbol, "Context"], Iterable["Symbol | Terminal"] | None]
ApplyFn = Callable[[list, Deformation], None]
ALL_RELATIONS = (Relation.NONE, Relation.CHILD, Relation.PARENT, Relation.SELF)


def _relations(rel: Any) -> tuple[Relation, ...]:
    if rel in ("any", "*"):
        return ALL_RELATIONS
    items = [rel] if isinstance(rel, (str, Relation)) else list(rel)
    out = []
    for r in items:
        if isinstance(r, Relation):
            out.append(r)
        else:
            try:
                out.append(Relation(str(r)))
            except ValueError:
                raise BadInput(f"unknown relation {r!r}; use none, child, parent, self or any") from None
    return tuple(out)


def _kinds(kinds: Any) -> tuple[str, ...]:
    items = [kinds] if isinstance(kinds, str) else list(kinds)
    if not items or not all(isinstance(k, str) and k for k in items):
        raise BadInput(f"deformation kinds must be non-empty strings, got {kinds!r}")
    return tuple(items)


@dataclass
class Rule:
    """One production rule (Eq. 3.10): ``R(type, kind, relation) : D -> D'``.

    ``fn(symbol, ctx)`` returns the symbols and terminals ``D'``; ``when(symbol)`` (optional)
    says whether the rule applies to that symbol; ``enabled`` is its default state.
    """

    name: str
    types: tuple[str, ...]
    kinds: tuple[str, ...]
    relations: tuple[Relation, ...]
    fn: RuleFn
    enabled: bool = True
    when: Callable[[Symbol], bool] | None = None
    priority: float = 0.0
    doc: str = ""
    order: int = 0

    def keys(self) -> list[tuple[str, str, Relation]]:
        return [(t, k, r) for t in self.types for k in self.kinds for r in self.relations]


def rule_doc(fn: Any) -> str:
    """The docstring of a rule function, looking through ``functools.partial`` (stripped; "" if none)."""
    while hasattr(fn, "func") and hasattr(fn, "keywords"):
        fn = fn.func
    return (getattr(fn, "__doc__", None) or "").strip()


@dataclass(frozen=True)
class RuleSpec:
    """One row of a grammar's rule table: how :meth:`Grammar.add_rules` registers a rule function.

    ``types``, ``kinds`` and ``relations`` are as in :meth:`Grammar.rule`; ``fn(symbol, ctx)`` is
    a module-level function (or a ``functools.partial`` of one binding its other arguments);
    ``doc`` defaults to the function's docstring.
    """

    name: str
    types: str | tuple[str, ...]
    kinds: str | tuple[str, ...]
    relations: Any
    fn: RuleFn
    priority: float = 0.0
    when: Callable[[Symbol], bool] | None = None
    enabled: bool = True
    doc: str = ""


@dataclass
class ElementType:
    """What a grammar knows about one element type.

    ``points``: parameters holding points ((3,) or (k, 3) arrays, m); ``colours``: RGB in [0, 1];
    ``radius``: the parameter holding a radius; ``anchor``: ``fn(element) -> (3,)`` point where a
    local edit grabs the element (default: the mean of its points); ``samples``: ``fn(element)
    -> (k, 3)`` points of its visual representation the faithfulness is measured on (default:
    its points).
    """

    name: str
    points: tuple[str, ...] = ()
    colours: tuple[str, ...] = ()
    radius: str | None = None
    anchor: Callable[[Element], np.ndarray] | None = None
    doc: str = ""
    samples: Callable[[Element], np.ndarray] | None = None


class Grammar:
    """A deformation grammar (thesis 3.4.2.2): symbols, rules, appliers and coherency checks.

    Parameters
    ----------
    name : str
        Identifier (``--grammar NAME`` on the CLI).
    checks : CoherencyChecks, optional
        The coherency the rules maintain (thesis 3.1.2).
    doc : str
        One paragraph saying what the grammar models.

    Examples
    --------
    >>> g = Grammar("toy")
    >>> _ = g.declare("box", points=("corner",))
    >>> @g.internal("box", "translate")
    ... def move(elements, d):
    ...     for e in elements:
    ...         e.params["corner"] = d(e.params["corner"])[0]
    >>> @g.rule("box", "translate", "none", name="box.move")
    ... def box_move(sym, ctx):
    ...     return [ctx.internal(sym.elements, sym.deformation)]
    >>> sorted(g.rule_names())
    ['box.move']
    """

    def __init__(self, name: str, *, checks: CoherencyChecks | None = None, doc: str = ""):
        if not isinstance(name, str) or not name:
            raise BadInput(f"a grammar needs a non-empty name, got {name!r}")
        self.name = name
        self.doc = doc
        self.checks = checks if checks is not None else CoherencyChecks()
        self._rules: dict[str, Rule] = {}
        self._table: dict[tuple[str, str, Relation], list[Rule]] = {}
        self._cache: dict[tuple[str, str, Relation, bool], list[Rule]] = {}
        self._appliers: dict[tuple[str, str], ApplyFn] = {}
        self._naive: dict[str, ApplyFn] = {}
        self.types: dict[str, ElementType] = {}
        self._enabled: dict[str, bool] = {}
        self._order = 0
        #: free-form settings rules read (thresholds etc.), merged by :meth:`include`
        self.options: dict[str, Any] = {}

    def __repr__(self) -> str:
        return f"Grammar({self.name!r}, {len(self._rules)} rules, types={sorted(self.types)})"

    # --- declarations ---------------------------------------------------------------------------
    def declare(
        self,
        type: str,
        *,
        points: Sequence[str] = (),
        colours: Sequence[str] = (),
        radius: str | None = None,
        anchor: Callable[[Element], np.ndarray] | None = None,
        samples: Callable[[Element], np.ndarray] | None = None,
        doc: str = "",
    ) -> ElementType:
        """Declare an element type this grammar deforms (see :class:`ElementType`)."""
        if not isinstance(type, str) or not type:
            raise BadInput(f"element type must be a non-empty string, got {type!r}")
        et = ElementType(type, tuple(points), tuple(colours), radius, anchor, doc, samples)
        self.types[type] = et
        return et

    def rule(
        self,
        types: str | Sequence[str],
        kinds: str | Sequence[str],
        relations: Any,
        *,
        name: str,
        enabled: bool = True,
        when: Callable[[Symbol], bool] | None = None,
        priority: float = 0.0,
        doc: str = "",
    ) -> Callable[[RuleFn], RuleFn]:
        """Decorator registering ``fn(symbol, ctx)`` as the rule ``name`` for every (type, kind, relation) given.

        ``relations`` is one of / a list of ``"none" "child" "parent" "self"`` (or ``"any"``).
        """

        def deco(fn: RuleFn) -> RuleFn:
            self.add_rule(
                Rule(name, _kinds(types), _kinds(kinds), _relations(relations), fn, enabled, when, priority, doc or (fn.__doc__ or "").strip())
            )
            return fn

        return deco

    def add_rules(self, table: Iterable[RuleSpec]) -> "Grammar":
        """Register every row of a rule table (:class:`RuleSpec`), in order; returns self."""
        for r in table:
            self.add_rule(
                Rule(r.name, _kinds(r.types), _kinds(r.kinds), _relations(r.relations), r.fn, r.enabled, r.when, r.priority, r.doc or rule_doc(r.fn))
            )
        return self

    def add_rule(self, rule: Rule) -> Rule:
        """Register a :class:`Rule` (its name must be new in this grammar)."""
        if not isinstance(rule.name, str) or not rule.name:
            raise BadInput("a rule needs a non-empty name (it is how users switch it on and off)")
        if rule.name in self._rules:
            raise BadInput(f"grammar {self.name!r} already has a rule named {rule.name!r}")
        if not callable(rule.fn):
            raise BadInput(f"rule {rule.name!r}: fn must be callable(symbol, ctx)")
        self._order += 1
        rule.order = self._order
        self._rules[rule.name] = rule
        self._enabled[rule.name] = bool(rule.enabled)
        for key in rule.keys():
            lst = self._table.setdefault(key, [])
            lst.append(rule)
            lst.sort(key=lambda r: (-r.priority, r.order))
        self._cache.clear()
        return rule

    def internal(self, types: str | Sequence[str], kinds: str | Sequence[str]) -> Callable[[ApplyFn], ApplyFn]:
        """Decorator registering the applier of terminal symbols ``D_internal`` for (type, kind).

        ``fn(elements: list[Element], deformation)`` edits the internal parameters of every
        element in the list (one call for a whole batch sharing the deformation).
        """

        def deco(fn: ApplyFn) -> ApplyFn:
            for t in _kinds(types):
                for k in _kinds(kinds):
                    self._appliers[(t, k)] = fn
            return fn

        return deco

    def naive(self, types: str | Sequence[str]) -> Callable[[ApplyFn], ApplyFn]:
        """Decorator registering the *naive* deformation of an element type's visual representation.

        ``fn(elements, deformation)`` deforms each element on its own, ignoring every coherency
        rule (thesis 3.4.2.1: "applying the deformation independently to the visual
        representations of each of the object's sub-parts"). The default maps the declared
        points, colours and radius.
        """

        def deco(fn: ApplyFn) -> ApplyFn:
            for t in _kinds(types):
                self._naive[t] = fn
            return fn

        return deco

    def include(self, other: "Grammar") -> "Grammar":
        """Add every rule, applier, type, naive function, option and check of ``other``; returns self.

        Rules keep their names, enabled states and priorities; a name already present is an error.
        """
        for r in sorted(other._rules.values(), key=lambda r: r.order):
            self.add_rule(Rule(r.name, r.types, r.kinds, r.relations, r.fn, other._enabled[r.name], r.when, r.priority, r.doc))
        for k, v in other._appliers.items():
            self._appliers.setdefault(k, v)
        for k, v in other._naive.items():
            self._naive.setdefault(k, v)
        for k, v in other.types.items():
            self.types.setdefault(k, v)
        for k, v in other.options.items():
            self.options.setdefault(k, v)
        self.checks = self.checks.merge(other.checks)
        return self

    # --- run-time switches --------------------------------------------------------------------
    def rule_names(self) -> list[str]:
        """Every rule name, in registration order."""
        return [r.name for r in sorted(self._rules.values(), key=lambda r: r.order)]

    def get_rule(self, name: str) -> Rule:
        if name not in self._rules:
            raise BadInput(f"grammar {self.name!r} has no rule {name!r}; its rules are: {', '.join(self.rule_names())}")
        return self._rules[name]

    def is_enabled(self, name: str) -> bool:
        self.get_rule(name)
        return self._enabled[name]

    def set_enabled(self, name: str, on: bool = True) -> None:
        """Switch the rule ``name`` on or off (thesis 3.4.4.2)."""
        self.get_rule(name)
        self._enabled[name] = bool(on)

    def check_rule_names(self, names: Iterable[str]) -> frozenset[str]:
        """Validate rule names (e.g. from ``--rules-off``); returns them as a frozenset."""
        out = frozenset(n.strip() for n in names if n and n.strip())
        for n in out:
            self.get_rule(n)
        return out

    def enabled_state(self) -> dict[str, bool]:
        return {n: self._enabled[n] for n in self.rule_names()}

    # --- lookups ------------------------------------------------------------------------------
    def candidates(self, type: str, kind: str, rel: Relation, geometric: bool) -> list[Rule]:
        """Rules for a key, best first: those for ``kind``, plus those for ``"geometric"`` when it applies."""
        ck = (type, kind, rel, geometric)
        got = self._cache.get(ck)
        if got is None:
            got = list(self._table.get((type, kind, rel), ()))
            if geometric and kind != "geometric":
                got += self._table.get((type, "geometric", rel), ())
                got.sort(key=lambda r: (-r.priority, r.order))
            self._cache[ck] = got
        return got

    def select(self, sym: Symbol, off: frozenset[str] = frozenset()) -> Rule:
        """The rule that rewrites ``sym``: the first enabled alternative whose ``when`` accepts it."""
        cands = self.candidates(sym.type, sym.deformation.kind, sym.relation, sym.deformation.geometric)
        for r in cands:
            if self._enabled[r.name] and r.name not in off and (r.when is None or r.when(sym)):
                return r
        if not cands:
            raise BadInput(
                f"grammar {self.name!r} has no rule for a {sym.deformation.kind!r} deformation of a {sym.type!r} element "
                f"reached from {sym.relation.value} (element {sym.element.id}); "
                + (f"it knows the element types {', '.join(sorted(self.types))}" if self.types else "it declares no element types")
                + " -- is this the right --grammar for this object?"
            )
        names = ", ".join(r.name for r in cands)
        raise BadInput(
            f"every rule for a {sym.deformation.kind!r} deformation of a {sym.type!r} element reached from {sym.relation.value} is switched off ({names}); switch one back on"
        )

    def applier(self, type: str, kind: str, geometric: bool) -> ApplyFn:
        fn = self._appliers.get((type, kind))
        if fn is None and geometric:
            fn = self._appliers.get((type, "geometric"))
        if fn is None:
            raise BadInput(
                f"grammar {self.name!r} has no internal deformation for a {kind!r} deformation of a {type!r} element; register one with @grammar.internal({type!r}, {kind!r})"
            )
        return fn

    def naive_fn(self, type: str) -> ApplyFn:
        return self._naive.get(type, _default_naive(self.types.get(type)))

    def validate(self, root: Element, *, where: str = "object") -> None:
        """Check that every element type of ``root`` is one this grammar declares."""
        seen = {e.type for e in root.preorder()}
        unknown = sorted(seen - set(self.types))
        if unknown:
            raise BadInput(
                f"{where}: grammar {self.name!r} does not know the element type(s) {', '.join(unknown)} "
                f"(it deforms {', '.join(sorted(self.types))}); choose the grammar that matches the object"
            )

    def anchor(self, element: Element) -> np.ndarray:
        """Point (3,) where a local edit grabs ``element``: its type's anchor, else the mean of its points."""
        et = self.types.get(element.type)
        if et is not None and et.anchor is not None:
            return np.asarray(et.anchor(element), dtype=np.float64)
        pts = element_points(element, et.points if et else ())
        if pts.size == 0:
            for e in element.descendants():
                et2 = self.types.get(e.type)
                pts = element_points(e, et2.points if et2 else ())
                if pts.size:
                    break
        if pts.size == 0:
            raise BadInput(f"{element.type} {element.id} has no point parameters to grab; give --at instead of --element")
        return pts.mean(axis=0)

    def describe(self) -> dict[str, Any]:
        """Rules (name, keys, enabled, doc), element types and checks, as plain data."""
        return {
            "name": self.name,
            "doc": self.doc,
            "types": {
                t: {"points": list(et.points), "colours": list(et.colours), "radius": et.radius, "doc": et.doc}
                for t, et in sorted(self.types.items())
            },
            "rules": [
                {
                    "name": r.name,
                    "types": list(r.types),
                    "kinds": list(r.kinds),
                    "relations": [x.value for x in r.relations],
                    "enabled": self._enabled[r.name],
                    "priority": r.priority,
                    "doc": r.doc,
                }
                for r in sorted(self._rules.values(), key=lambda r: r.order)
            ],
            "checks": self.checks.describe(),
            "deformations": sorted(deformation_types()),
        }


def element_points(e: Element, names: Sequence[str]) -> np.ndarray:
    """(k, 3) stack of an element's point parameters ``names`` (absent ones skipped)."""
    parts = []
    for n in names:
        v = e.params.get(n)
        if v is None:
            continue
        a = np.asarray(v, dtype=np.float64)
        if a.shape[-1:] == (3,):
            parts.append(a.reshape(-1, 3))
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def _default_naive(et: ElementType | None) -> ApplyFn:
    """Naive deformation from a type declaration: points mapped, colours painted, radius scaled."""

    def apply(elements: list, d: Deformation) -> None:
        if et is None:
            return
        from smartshapes.grammars.deformations import Colour, RadiusChange

        for e in elements:
            if d.geometric:
                for n in et.points:
                    v = e.params.get(n)
                    if v is not None:
                        a = np.asarray(v, dtype=np.float64)
                        e.params[n] = d(a.reshape(-1, 3)).reshape(a.shape)
            elif isinstance(d, Colour):
                at = element_points(e, et.points)
                if at.size == 0:
                    continue
                for n in et.colours:
                    if n in e.params:
                        e.params[n] = d.blend(np.asarray(e.params[n], dtype=np.float64)[None], at.mean(axis=0)[None])[0]
            elif isinstance(d, RadiusChange) and et.radius and et.radius in e.params:
                at = element_points(e, et.points)
                if at.size:
                    e.params[et.radius] = float(e.params[et.radius]) * float(d.factor(at.mean(axis=0)[None])[0])

    return apply


@dataclass
class Context:
    """What a rule sees besides its symbol: the grammar, the object, helpers that build ``D'``.

    Rules must only *read* the object; every change goes through a terminal (so the edit is the
    independent application of Eq. 3.5 and a failed edit leaves the object untouched).
    """

    grammar: Grammar
    root: Element
    off: frozenset[str] = frozenset()
    memo: dict[str, Any] = field(default_factory=dict)
    interpreter: Any = None

    def enabled(self, name: str) -> bool:
        """Whether the rule (or rule-like switch) ``name`` is on for this edit."""
        return self.grammar._enabled.get(name, False) and name not in self.off

    def option(self, name: str, default: Any = None) -> Any:
        return self.grammar.options.get(name, default)

    # --- building D' ----------------------------------------------------------------------------
    def up(self, sym: Symbol, deformation: Deformation | None = None) -> list[Symbol]:
        """``D_up = (P(e), d, e)`` (Eq. 3.11) for each element of ``sym`` that has a parent."""
        d = sym.deformation if deformation is None else deformation
        out = []
        for e in sym.elements:
            p = e.parent
            if p is not None:
                out.append(Symbol((p,), d, (e,), Relation.CHILD))
        return out

    def down(self, elements: Sequence[Element] | Element, deformation: Deformation, *, children: Sequence[Element] | None = None) -> list[Symbol]:
        """``⊕_{c in C(e)} (c, d, e)``: the children of ``elements`` as batches (one per child type)."""
        els = (elements,) if isinstance(elements, Element) else elements
        aligned = deformation.aligned() is not None
        if children is not None:
            if aligned:
                raise BadInput("an aligned deformation needs the children found by ctx.down itself")
            kids = list(children)
            idx: list[int] = []
        elif aligned:
            kids, idx = [], []
            for i, e in enumerate(els):
                for c in e._children:  # noqa: SLF001
                    kids.append(c)
                    idx.append(i)
        else:
            kids = [c for e in els for c in e._children]  # noqa: SLF001
            idx = []
        if not kids:
            return []
        t0 = kids[0].type
        if all(c.type == t0 for c in kids):
            d = deformation.take(np.asarray(idx)) if aligned else deformation  # type: ignore[attr-defined]
            return [Symbol(tuple(kids), d, tuple(c._parent for c in kids), Relation.PARENT)]  # noqa: SLF001
        groups: dict[str, tuple[list[Element], list[int]]] = {}
        for j, c in enumerate(kids):
            g = groups.setdefault(c.type, ([], []))
            g[0].append(c)
            if aligned:
                g[1].append(idx[j])
        return [
            Symbol(tuple(g), deformation.take(np.asarray(gi)) if aligned else deformation, tuple(c._parent for c in g), Relation.PARENT)  # type: ignore[attr-defined]  # noqa: SLF001
            for g, gi in groups.values()
        ]

    def to_self(self, elements: Sequence[Element] | Element, deformation: Deformation) -> Symbol:
        """``(e, d, e)``: a symbol the SELF rule turns into ``D_internal`` (3.4.3.3)."""
        els = (elements,) if isinstance(elements, Element) else tuple(elements)
        return Symbol(els, deformation, els, Relation.SELF)

    def send(
        self, elements: Sequence[Element] | Element, deformation: Deformation, emitter: Element | None, relation: Relation | None = None
    ) -> Symbol:
        """``(e, d, S)`` for any emitter (relation computed from the first element when omitted)."""
        return Symbol(elements, deformation, emitter, relation)

    def internal(self, elements: Sequence[Element] | Element, deformation: Deformation) -> Terminal:
        """``D_internal``: a terminal carried out by the grammar's applier for (type, kind)."""
        els = (elements,) if isinstance(elements, Element) else tuple(elements)
        fn = self.grammar.applier(els[0].type, deformation.kind, deformation.geometric) if els else (lambda e, d: None)
        return Terminal(els, deformation, fn, phase=PHASE_INTERNAL)

    def terminal(self, elements: Sequence[Element] | Element, deformation: Deformation, apply: ApplyFn, *, phase: int = PHASE_INTERNAL) -> Terminal:
        """A terminal with an explicit applier (topological edits use phase 1, settling phase 2)."""
        return Terminal(elements, deformation, apply, phase=phase)
