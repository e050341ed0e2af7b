"""Symbols of a deformation grammar: element deformations ``D = (e, d, S)`` (thesis Eq. 3.9).

A :class:`Symbol` is a *non-terminal*: the deformation ``d`` of element ``e`` (and, through the
rules, of its descendants) emitted by ``S`` -- another element, or ``None`` for the user (the
thesis's ``S = 0``). Its :attr:`Symbol.relation` ``t(e, S)`` (none / child / parent / self,
3.4.3.3) selects the rule that rewrites it (Eq. 3.10).

A :class:`Terminal` is a *terminal* symbol ``D_internal``: an edit of the internal parameters of
its elements only (3.4.2.2), carried out by an *applier* function once rewriting is over. Every
rule reads the object as it was before the edit, and all terminals are applied at the end: that
is the independent application ``⊕`` of Eq. 3.5 -- the result does not depend on the order in
which symbols were rewritten.

Batches: a symbol may stand for ``⊕`` of the same deformation over many elements that share the
relation to their emitters (e.g. all children of a branch, all trees of a forest), so a rule can
act on a whole distribution of children at once (array-level rules). ``elements`` and
``emitters`` are aligned tuples; a single symbol is a batch of one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from smartshapes.core.element import Element, Relation, relation
from smartshapes.grammars.deformations import Deformation

__all__ = ["Symbol", "Terminal", "PHASE_INTERNAL", "PHASE_TOPOLOGY", "PHASE_SETTLE"]

#: terminal phases: internal edits first, then hierarchy changes, then cross-element settling
PHASE_INTERNAL = 0
PHASE_TOPOLOGY = 1
PHASE_SETTLE = 2


class Symbol:
    """A non-terminal ``(e, d, S)`` (Eq. 3.9), possibly batched over several elements.

    Parameters
    ----------
    elements : Element or sequence of Element
        The deformed element(s) ``e``.
    deformation : Deformation
        ``d``; shared by every element, or aligned with them (:meth:`Deformation.aligned`).
    emitters : Element, None or sequence
        The emitter ``S`` of each element (``None`` is the user). One value is used for all.
    relation : Relation, optional
        ``t(e, S)``, common to the batch; computed from the first element when omitted.

    Attributes
    ----------
    rule : str or None
        Name of the rule that produced this symbol (None for the axiom).
    parent : Symbol or None
        The symbol whose rewriting produced this one (the derivation chain, for loop reports).
    data : dict or None
        Arrays aligned with ``elements`` that the producing rule already computed (a cache for
        array-level rules; never part of the symbol's meaning).
    """

    __slots__ = ("elements", "deformation", "emitters", "relation", "rule", "parent", "key", "depth", "data")

    def __init__(
        self,
        elements: Element | Sequence[Element],
        deformation: Deformation,
        emitters: Element | None | Sequence[Element | None] = None,
        relation_: Relation | None = None,
    ):
        els = (elements,) if isinstance(elements, Element) else tuple(elements)
        if isinstance(emitters, Element) or emitters is None:
            ems: tuple[Element | None, ...] = (emitters,) * len(els)
        else:
            ems = tuple(emitters)
        self.elements = els
        self.deformation = deformation
        self.emitters = ems
        self.relation = relation_ if relation_ is not None else (relation(els[0], ems[0]) if els else Relation.NONE)
        self.rule: str | None = None
        self.parent: Symbol | None = None
        e0 = els[0] if els else None
        s0 = ems[0] if ems else None
        self.key = (
            e0.type if e0 is not None else "",
            deformation.kind,
            self.relation,
            e0.id if e0 is not None else "",
            len(els),
            s0.id if s0 is not None else None,
        )
        self.depth = 0
        #: optional arrays a rule computed for these elements (e.g. their deformed points), aligned
        #: with ``elements``, that the next rule may reuse instead of computing them again
        self.data: dict | None = None

    @property
    def element(self) -> Element:
        """The (first) deformed element."""
        return self.elements[0]

    @property
    def emitter(self) -> Element | None:
        """The (first) emitter; None for the user."""
        return self.emitters[0]

    @property
    def type(self) -> str:
        return self.elements[0].type

    @property
    def kind(self) -> str:
        return self.deformation.kind

    def __len__(self) -> int:
        return len(self.elements)

    def describe(self) -> str:
        e = self.elements[0]
        who = "user" if self.emitters[0] is None else f"{self.emitters[0].type} {self.emitters[0].id}"
        batch = f" (+{len(self.elements) - 1} more)" if len(self.elements) > 1 else ""
        return f"({e.type} {e.id}{batch}, {self.deformation.kind}, from {who}: {self.relation.value})"

    def __repr__(self) -> str:
        return f"Symbol{self.describe()}"


class Terminal:
    """A terminal symbol: an internal edit of ``elements`` by ``deformation``, done by ``apply``.

    Parameters
    ----------
    elements : sequence of Element
    deformation : Deformation
    apply : callable
        ``apply(elements: list[Element], deformation) -> None``, mutating only the internal
        parameters of ``elements`` (phase 0) or the hierarchy (phases 1, 2). Terminals of phase 0
        sharing ``apply`` and the same deformation object are applied in one call (batched).
    phase : int
        :data:`PHASE_INTERNAL`, :data:`PHASE_TOPOLOGY` or :data:`PHASE_SETTLE`.
    """

    __slots__ = ("elements", "deformation", "apply", "phase", "rule")

    def __init__(
        self, elements: Element | Sequence[Element], deformation: Deformation, apply: Callable[[list, Any], None], *, phase: int = PHASE_INTERNAL
    ):
        self.elements = (elements,) if isinstance(elements, Element) else tuple(elements)
        self.deformation = deformation
        self.apply = apply
        self.phase = int(phase)
        self.rule: str | None = None

    def __repr__(self) -> str:
        e = self.elements[0] if self.elements else None
        what = f"{e.type} {e.id}" if e is not None else "nothing"
        more = f" (+{len(self.elements) - 1})" if len(self.elements) > 1 else ""
        return f"Terminal({what}{more}, {self.deformation.kind}, phase {self.phase}, by {self.rule})"
