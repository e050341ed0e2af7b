"""The interpreter: rewrite the user's deformation until only terminals remain, then apply them.

The user's edit is the axiom ``(e, d, 0)`` (thesis 3.4.2.2, Eq. 3.9 with the emitter ``S = 0``,
passed as ``None``): ``e`` is the object's root ``e_0`` for a global edit, or the element the user
grabbed for a local one (3.4.3). :func:`interpret` keeps a FIFO worklist of symbols; each is
rewritten by the rule its ``(type, kind, relation)`` selects (:meth:`Grammar.select`) into new
symbols and terminals. Rules only read the object, so the rewriting reads one consistent state
and the terminals are applied together at the end (:func:`apply_terminals`), which is the
independent application ``⊕`` of Eq. 3.5. Terminals are applied by phase (internal edits, then
hierarchy changes, then settling); within phase 0, terminals sharing an applier and a
deformation object run as one batched call, and terminals touching the same element keep their
emission order.

Closed loops (3.4.3.1): each symbol remembers the symbol it came from. If a new symbol repeats
the ``(element, deformation kind, relation, emitter)`` of one of its own ancestors, the rules
would rewrite it forever; :class:`RuleCycle` is raised, naming the rules along the cycle.
A cap on the number of rewrites stops runaway (non-repeating) growth the same way.

:func:`deform` is the one-call API (copy, interpret, apply, tag persistent, measure
faithfulness); :func:`naive_deform` is the same edit without any grammar, for comparison
(thesis Fig. 3.4).
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from smartshapes.core.element import Element, Relation
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Deformation
from smartshapes.grammars.faithfulness import Faithfulness, faithfulness, take_samples
from smartshapes.grammars.rules import Context, Grammar
from smartshapes.grammars.symbols import Symbol, Terminal

__all__ = ["RuleCycle", "Interpretation", "EditResult", "interpret", "apply_terminals", "deform", "naive_deform", "resolve_element"]

#: default cap on rewrites per edit (a loop is normally caught long before by RuleCycle)
MAX_REWRITES = 2_000_000


class RuleCycle(BadInput):
    """The grammar's rules rewrite a symbol into itself (the closed-loop problem, thesis 3.4.3.1).

    ``rules`` lists the rule names along the cycle, in derivation order.
    """

    def __init__(self, message: str, rules: list[str]):
        super().__init__(message)
        self.rules = rules


@dataclass
class Interpretation:
    """Result of rewriting one axiom: the terminals to apply and statistics about the derivation."""

    axiom: Symbol
    terminals: list[Terminal]
    rewrites: int
    rules_used: Counter = field(default_factory=Counter)
    trace: list[Symbol] | None = None


@dataclass
class EditResult:
    """Result of :func:`deform`.

    Attributes
    ----------
    root : Element
        The edited object (a copy unless ``inplace``).
    faithfulness : Faithfulness or None
        Distance between the raw and the interpreted edit (None when not measured).
    rewrites : int
        Symbols rewritten.
    terminals : int
        Terminal symbols applied.
    rules_used : dict
        Rule name -> number of symbols it rewrote.
    """

    root: Element
    faithfulness: Faithfulness | None
    rewrites: int
    terminals: int
    rules_used: dict[str, int]

    def summary(self) -> dict[str, Any]:
        return {
            "rewrites": self.rewrites,
            "terminals": self.terminals,
            "rules_used": dict(sorted(self.rules_used.items())),
            "faithfulness": None if self.faithfulness is None else self.faithfulness.to_dict(),
        }


def _cycle_error(new: Symbol, ancestor: Symbol) -> RuleCycle:
    chain = []
    s: Symbol | None = new
    while s is not None and s is not ancestor:
        chain.append(s)
        s = s.parent
    chain.reverse()
    rules = [x.rule or "?" for x in chain]
    steps = " -> ".join(f"{x.rule} gives {x.describe()}" for x in chain)
    return RuleCycle(
        f"the rules loop (closed-loop problem, thesis 3.4.3.1): {ancestor.describe()} is rewritten back into itself: {steps}. "
        f"Rules on the cycle: {', '.join(dict.fromkeys(rules))}. Make one of them depend on the emitter's relation "
        "(none / child / parent / self) so the deformation stops propagating, or switch one off.",
        rules,
    )


def interpret(
    grammar: Grammar,
    root: Element,
    deformation: Deformation,
    *,
    element: Element | None = None,
    rules_off: Iterable[str] = (),
    max_rewrites: int = MAX_REWRITES,
    trace: bool = False,
) -> Interpretation:
    """Rewrite the axiom ``(element or root, deformation, user)`` into terminals (nothing is changed yet).

    Parameters
    ----------
    grammar : Grammar
    root : Element
        The object ``e_0``.
    deformation : Deformation
        The user's deformation ``d``.
    element : Element, optional
        The element the user edits (a local edit, 3.4.3); the root when omitted.
    rules_off : iterable of str
        Rules switched off for this edit only (in addition to those off in the grammar).
    max_rewrites : int
        Cap on rewritten symbols.
    trace : bool
        Keep every rewritten symbol in :attr:`Interpretation.trace`.

    Raises
    ------
    RuleCycle
        The rules loop.
    BadInput
        No rule matches a symbol, or a rule rejects a degenerate edit.
    """
    if not isinstance(deformation, Deformation):
        raise BadInput(f"a deformation is needed, got {type(deformation).__name__}")
    off = grammar.check_rule_names(rules_off) if rules_off else frozenset()
    target = root if element is None else element
    axiom = Symbol((target,), deformation, (None,), Relation.NONE)
    ctx = Context(grammar, root, off)
    queue: deque[Symbol] = deque([axiom])
    terminals: list[Terminal] = []
    used: Counter = Counter()
    kept: list[Symbol] | None = [] if trace else None
    rewrites = 0
    select = grammar.select
    while queue:
        sym = queue.popleft()
        rewrites += 1
        if rewrites > max_rewrites:
            raise RuleCycle(
                f"interpretation did not finish after {max_rewrites} rewrites (last: {sym.describe()} by way of {sym.rule}); "
                "the rules keep producing new symbols",
                [sym.rule or "?"],
            )
        rule = select(sym, off)
        used[rule.name] += 1
        if kept is not None:
            kept.append(sym)
        out = rule.fn(sym, ctx)
        if not out:
            continue
        for o in out:
            if isinstance(o, Symbol):
                if not o.elements:
                    continue
                o.parent = sym
                o.rule = rule.name
                o.depth = sym.depth + 1
                key = o.key
                a: Symbol | None = sym
                while a is not None:
                    if a.key == key:
                        raise _cycle_error(o, a)
                    a = a.parent
                queue.append(o)
            elif isinstance(o, Terminal):
                if o.elements:
                    o.rule = rule.name
                    terminals.append(o)
            else:
                raise BadInput(f"rule {rule.name!r} returned {type(o).__name__}; rules return Symbols and Terminals")
    return Interpretation(axiom, terminals, rewrites, used, kept)


def apply_terminals(terminals: list[Terminal]) -> int:
    """Carry out terminal symbols (phase by phase; phase 0 batched by applier and deformation).

    Returns the number of applier calls.
    """
    calls = 0
    for phase in sorted({t.phase for t in terminals}):
        batch = [t for t in terminals if t.phase == phase]
        if phase != 0:
            for t in batch:
                t.apply(list(t.elements), t.deformation)
                calls += 1
            continue
        # group by (applier, deformation object); an element seen twice in a group opens a new group
        groups: list[tuple[Any, Deformation, list[Element], set[int]]] = []
        open_group: dict[tuple[int, int], int] = {}
        for t in batch:
            k = (id(t.apply), id(t.deformation))
            # an aligned deformation has one row per element of its own terminal: never merge it
            gi = None if t.deformation.aligned() is not None else open_group.get(k)
            if gi is not None:
                seen = groups[gi][3]
                if any(id(e) in seen for e in t.elements):
                    gi = None
            if gi is None:
                groups.append((t.apply, t.deformation, [], set()))
                gi = len(groups) - 1
                open_group[k] = gi
            g = groups[gi]
            g[2].extend(t.elements)
            g[3].update(id(e) for e in t.elements)
        for apply, d, els, _ in groups:
            apply(els, d)
            calls += 1
    return calls


def resolve_element(root: Element, element: Element | str | None) -> Element | None:
    """The element of ``root`` given by object or id (None stays None)."""
    if element is None:
        return None
    if isinstance(element, Element):
        if element.root is not root:
            raise BadInput(f"element {element.id} ({element.type}) is not part of this object")
        return element
    if not isinstance(element, str) or not element:
        raise BadInput(f"element id must be a non-empty string, got {element!r}")
    for e in root.preorder():
        if e.id == element:
            return e
    raise BadInput(f"no element with id {element!r} in this {root.type} (root {root.id}); 'smartshapes info' lists the element ids")


def deform(
    grammar: Grammar,
    root: Element,
    deformation: Deformation,
    *,
    element: Element | str | None = None,
    rules_off: Iterable[str] = (),
    persistent: bool = False,
    inplace: bool = False,
    measure: bool = True,
) -> EditResult:
    """Interpret and apply one user edit with ``grammar`` (thesis 3.4): the coherent deformation.

    Parameters
    ----------
    grammar : Grammar
    root : Element
        The object; not modified unless ``inplace``.
    deformation : Deformation
        The raw edit (e.g. ``Sculpt(center, delta, radius)``).
    element : Element or str, optional
        Element (or its id) the user edits locally; the whole object when omitted.
    rules_off : iterable of str
        Rules switched off for this edit.
    persistent : bool
        Tag the edited element persistent afterwards (3.4.3.5), so later global edits keep it.
    inplace : bool
        Edit ``root`` itself (fast path for interactive updates). A rule error leaves it
        untouched (rules only read); an applier error may not.
    measure : bool
        Compute the faithfulness (3.4.5.3).

    Returns
    -------
    EditResult

    Examples
    --------
    >>> from smartshapes.grammars.library import get_grammar
    >>> from smartshapes.grammars.deformations import Sculpt
    >>> from smartshapes.objects.tree import lsystem_tree
    >>> tree = lsystem_tree(seed=1, depth=2)
    >>> g = get_grammar("tree")
    >>> out = deform(g, tree, Sculpt([0, 0, 3.0], [0.8, 0, 0], 2.0))
    >>> g.checks.violations(out.root)
    []
    """
    work = root if inplace else root.copy()
    target = resolve_element(work, element)
    scope = work if target is None else target
    before = take_samples(grammar, scope, deformation) if measure else None
    scope_parent = scope.parent
    scope_index = scope_parent.index_of(scope) if scope_parent is not None else -1
    interp = interpret(grammar, work, deformation, element=target, rules_off=rules_off)
    apply_terminals(interp.terminals)
    if persistent and target is not None:
        target.persistent = True
    fa = None
    if before is not None:
        after_scope: Element | None = scope
        if scope.parent is not scope_parent and scope is not work:
            # the edited element was merged away or replaced: measure its old place
            after_scope = None
            if scope_parent is not None and 0 <= scope_index < len(scope_parent.children):
                cand = scope_parent.children[scope_index]
                after_scope = cand if cand.id == scope.id else None
        fa = faithfulness(grammar, before, after_scope, deformation)
    return EditResult(work, fa, interp.rewrites, len(interp.terminals), dict(interp.rules_used))


def naive_deform(
    grammar: Grammar, root: Element, deformation: Deformation, *, element: Element | str | None = None, inplace: bool = False
) -> Element:
    """The same edit without any grammar: ``d`` applied to each element's visual representation on its own.

    This is the "classical" object deformation of thesis 3.4.2.1 (Fig. 3.4): every element of
    the edited subtree (the whole object, or ``element`` and its descendants) is deformed by the
    grammar's naive function for its type, with no rule keeping branches cylindrical, children
    attached or distributions uniform.
    """
    work = root if inplace else root.copy()
    target = resolve_element(work, element)
    scope = work if target is None else target
    by_type: dict[str, list[Element]] = {}
    for e in scope.preorder():
        by_type.setdefault(e.type, []).append(e)
    for t, els in by_type.items():
        grammar.naive_fn(t)(els, deformation)
    return work
