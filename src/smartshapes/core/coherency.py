"""The coherency protocol: named, measurable checks per element type (thesis 3.1.2).

The thesis splits the coherency of an element into *internal* coherency (a function of its
internal parameters: "a branch is a cylinder") and *hierarchical* coherency (a function of its
children: "sub-branches start at the branch's extremity"). Here a check is a plain function of an
:class:`~smartshapes.core.element.Element` returning how far the element is from coherent, in the
check's own unit (a distance, an angle, a ratio), so tests and tools can measure coherency rather
than just assert it:

>>> checks = CoherencyChecks()
>>> @checks.internal("branch", tolerance=1e-9, unit="m")
... def positive_radius(e):
...     return max(0.0, -e.params["radius"])
>>> from smartshapes.core.element import Element
>>> checks.violations(Element("branch", {"radius": -0.5}))[0].magnitude
0.5

A check may also return an iterable of ``(detail, magnitude)`` pairs, e.g. one per child, so a
violation says *which* child is detached.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from smartshapes.core.element import Element
from smartshapes.errors import BadInput, IncoherentObject

__all__ = ["Violation", "Check", "CoherencyChecks", "summarize"]

Kind = Literal["internal", "hierarchical"]
CheckResult = float | Iterable[tuple[str, float]]


@dataclass(frozen=True)
class Violation:
    """One measured failure of a coherency check.

    ``magnitude`` is in the check's ``unit`` and exceeds its ``tolerance``.
    """

    check: str
    kind: Kind
    element_id: str
    element_type: str
    magnitude: float
    tolerance: float
    unit: str = ""
    detail: str = ""

    def __str__(self) -> str:
        where = f"{self.element_type} {self.element_id}" + (f" ({self.detail})" if self.detail else "")
        return f"{self.check}: {where} is off by {self.magnitude:.4g}{self.unit} (tolerance {self.tolerance:g}{self.unit})"


@dataclass(frozen=True)
class Check:
    """A named coherency check for elements of one type."""

    name: str
    type: str
    kind: Kind
    fn: Callable[[Element], CheckResult]
    tolerance: float = 1e-9
    unit: str = ""
    doc: str = ""

    def measure(self, element: Element) -> list[tuple[str, float]]:
        """``[(detail, magnitude), ...]`` of this check on one element (NaN counts as infinite)."""
        out = self.fn(element)
        pairs = [("", float(out))] if np.isscalar(out) else [(str(d), float(m)) for d, m in out]  # type: ignore[union-attr, arg-type]
        return [(d, float("inf") if np.isnan(m) else m) for d, m in pairs]


@dataclass
class CoherencyChecks:
    """A set of coherency checks keyed by element type.

    Each tool (a grammar, a world, an assembly) owns one set; :meth:`merge` combines sets.
    """

    checks: dict[str, list[Check]] = field(default_factory=dict)

    def register(
        self, type: str, kind: Kind, fn: Callable[[Element], CheckResult], *, name: str | None = None, tolerance: float = 1e-9, unit: str = ""
    ) -> Check:
        """Add a check for elements of ``type``; returns the :class:`Check`."""
        if kind not in ("internal", "hierarchical"):
            raise BadInput(f"a coherency check is 'internal' or 'hierarchical', got {kind!r}")
        if tolerance < 0:
            raise BadInput(f"tolerance must be >= 0, got {tolerance}")
        check = Check(name or f"{type}.{fn.__name__}", type, kind, fn, float(tolerance), unit, (fn.__doc__ or "").strip())
        self.checks.setdefault(type, []).append(check)
        return check

    def internal(
        self, type: str, *, name: str | None = None, tolerance: float = 1e-9, unit: str = ""
    ) -> Callable[[Callable[[Element], CheckResult]], Callable[[Element], CheckResult]]:
        """Decorator: declare an internal-coherency check (depends on the element's own parameters)."""

        def deco(fn: Callable[[Element], CheckResult]) -> Callable[[Element], CheckResult]:
            self.register(type, "internal", fn, name=name, tolerance=tolerance, unit=unit)
            return fn

        return deco

    def hierarchical(
        self, type: str, *, name: str | None = None, tolerance: float = 1e-9, unit: str = ""
    ) -> Callable[[Callable[[Element], CheckResult]], Callable[[Element], CheckResult]]:
        """Decorator: declare a hierarchical-coherency check (depends on the element and its children)."""

        def deco(fn: Callable[[Element], CheckResult]) -> Callable[[Element], CheckResult]:
            self.register(type, "hierarchical", fn, name=name, tolerance=tolerance, unit=unit)
            return fn

        return deco

    def for_type(self, type: str) -> list[Check]:
        return list(self.checks.get(type, ()))

    def merge(self, other: "CoherencyChecks") -> "CoherencyChecks":
        """A new set holding the checks of both."""
        out = CoherencyChecks({k: list(v) for k, v in self.checks.items()})
        for k, v in other.checks.items():
            out.checks.setdefault(k, []).extend(v)
        return out

    # --- evaluation ---------------------------------------------------------------------------
    def measure(self, root: Element, *, kind: Kind | None = None) -> dict[str, float]:
        """Worst magnitude of every applicable check over the subtree: ``{check name: max}``."""
        worst: dict[str, float] = {}
        for e in root.preorder():
            for c in self.checks.get(e.type, ()):
                if kind is not None and c.kind != kind:
                    continue
                for _, m in c.measure(e):
                    worst[c.name] = max(worst.get(c.name, 0.0), m)
        return worst

    def violations(self, root: Element, *, kind: Kind | None = None) -> list[Violation]:
        """Every (element, check, detail) whose magnitude exceeds the check's tolerance, in pre-order."""
        out: list[Violation] = []
        for e in root.preorder():
            for c in self.checks.get(e.type, ()):
                if kind is not None and c.kind != kind:
                    continue
                for detail, m in c.measure(e):
                    if m > c.tolerance:
                        out.append(Violation(c.name, c.kind, e.id, e.type, m, c.tolerance, c.unit, detail))
        return out

    def is_coherent(self, root: Element) -> bool:
        return not self.violations(root)

    def assert_coherent(self, root: Element, *, what: str = "object") -> None:
        """Raise :class:`~smartshapes.errors.IncoherentObject` listing the violations, if any."""
        v = self.violations(root)
        if v:
            shown = "; ".join(str(x) for x in v[:5])
            more = f" (and {len(v) - 5} more)" if len(v) > 5 else ""
            raise IncoherentObject(f"{what} breaks {len(v)} coherency constraint(s): {shown}{more}", v)

    def describe(self) -> list[dict[str, Any]]:
        """The declared checks, for docs and the editor: name, type, kind, tolerance, unit, doc."""
        return [
            {"name": c.name, "type": c.type, "kind": c.kind, "tolerance": c.tolerance, "unit": c.unit, "doc": c.doc}
            for cs in self.checks.values()
            for c in cs
        ]


def summarize(root: Element, checks: CoherencyChecks | None = None, *, shown: int = 5) -> dict[str, Any]:
    """What ``smartshapes info`` says of a complex object (thesis 3.1), the same for every tool.

    Returns ``root_type``, ``elements`` (count), ``depth`` (deepest element's ancestors),
    ``types`` (element count per type, sorted by type) and ``persistent`` (count); with
    ``checks``, ``coherency``: ``checks`` (how many declared checks apply to the object's types),
    ``violations`` (count), ``by_check`` (violation count per check name), ``worst`` (worst
    magnitude per violated check, in its unit) and ``first`` (up to ``shown`` violations as text).
    """
    from collections import Counter

    elements = list(root.preorder())
    types = Counter(e.type for e in elements)
    out: dict[str, Any] = {
        "root_type": root.type,
        "elements": len(elements),
        "depth": max(e.depth for e in elements),
        "types": dict(sorted(types.items())),
        "persistent": sum(e.persistent for e in elements),
    }
    if checks is not None:
        v = checks.violations(root)
        by = Counter(x.check for x in v)
        worst: dict[str, float] = {}
        for x in v:
            worst[x.check] = max(worst.get(x.check, 0.0), x.magnitude)
        out["coherency"] = {
            "checks": sum(len(checks.for_type(t)) for t in types),
            "violations": len(v),
            "by_check": dict(sorted(by.items())),
            "worst": dict(sorted(worst.items())),
            "first": [str(x) for x in v[:shown]],
        }
    return out
