"""An editing session: a sequence of interpreted edits with exact undo and redo.

Deformation grammars are deterministic (thesis 3.4.5.5: "random behavior prevent[s] the use of
undo/redo patterns"), so an edit is fully described by its record -- the deformation, the
element id, the rules switched off and the persistent flag -- and re-applying the record to the
state before it gives the same state again, bit for bit. :class:`EditSession` keeps the state
before each edit (a copy) for undo and *replays* the record for redo; :meth:`EditSession.replay`
rebuilds any state from the initial object and the records alone.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from smartshapes.core.element import Element
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Deformation, deformation_from_dict
from smartshapes.grammars.faithfulness import Faithfulness
from smartshapes.grammars.interpreter import deform, naive_deform
from smartshapes.grammars.rules import Grammar

__all__ = ["EditRecord", "EditSession"]


@dataclass(frozen=True)
class EditRecord:
    """Everything needed to redo one edit."""

    deformation: Deformation
    element: str | None = None
    rules_off: tuple[str, ...] = ()
    persistent: bool = False
    naive: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {
            "deformation": self.deformation.to_dict(),
            "element": self.element,
            "rules_off": list(self.rules_off),
            "persistent": self.persistent,
            "naive": self.naive,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "EditRecord":
        if not isinstance(d, dict) or "deformation" not in d:
            raise BadInput(f"an edit record needs a 'deformation', got {d!r:.80}")
        return cls(
            deformation_from_dict(d["deformation"]),
            d.get("element"),
            tuple(d.get("rules_off", ())),
            bool(d.get("persistent", False)),
            bool(d.get("naive", False)),
        )


def _run(grammar: Grammar, state: Element, rec: EditRecord) -> tuple[Element, Faithfulness | None]:
    if rec.naive:
        return naive_deform(grammar, state, rec.deformation, element=rec.element), None
    res = deform(grammar, state, rec.deformation, element=rec.element, rules_off=rec.rules_off, persistent=rec.persistent)
    return res.root, res.faithfulness


@dataclass
class EditSession:
    """Edits of one object with one grammar, undoable and redoable exactly.

    >>> from smartshapes.grammars.library import get_grammar
    >>> from smartshapes.grammars.deformations import Translate
    >>> from smartshapes.objects.tree import lsystem_tree
    >>> s = EditSession(get_grammar("tree"), lsystem_tree(depth=1))
    >>> _ = s.apply(Translate([1.0, 0, 0]))
    >>> s.undo(), s.state.same_as(s.initial)
    (True, True)
    """

    grammar: Grammar
    initial: Element
    records: list[EditRecord] = field(default_factory=list)
    _states: list[Element] = field(default_factory=list)
    _redo: list[EditRecord] = field(default_factory=list)
    last_faithfulness: Faithfulness | None = None

    def __post_init__(self) -> None:
        self.initial = self.initial.copy()
        self._states = [self.initial.copy()]

    @property
    def state(self) -> Element:
        """The current object (do not mutate it; edits go through :meth:`apply`)."""
        return self._states[-1]

    def apply(
        self, deformation: Deformation, *, element: str | None = None, rules_off: Iterable[str] = (), persistent: bool = False, naive: bool = False
    ) -> Element:
        """Interpret and apply one edit; clears the redo stack; returns the new state."""
        rec = EditRecord(deformation, element, tuple(rules_off), persistent, naive)
        new, self.last_faithfulness = _run(self.grammar, self.state, rec)
        self.records.append(rec)
        self._states.append(new)
        self._redo.clear()
        return new

    def undo(self) -> bool:
        """Go back one edit (the stored previous state, exactly); False when there is none."""
        if not self.records:
            return False
        self._redo.append(self.records.pop())
        self._states.pop()
        return True

    def redo(self) -> bool:
        """Re-apply the last undone edit by replaying its record; False when there is none."""
        if not self._redo:
            return False
        rec = self._redo.pop()
        new, self.last_faithfulness = _run(self.grammar, self.state, rec)
        self.records.append(rec)
        self._states.append(new)
        return True

    def replay(self, n: int | None = None) -> Element:
        """The state after the first ``n`` records (all by default), rebuilt from the initial object."""
        state = self.initial.copy()
        for rec in self.records[: len(self.records) if n is None else n]:
            state, _ = _run(self.grammar, state, rec)
        return state
