"""Random edits for property-testing a grammar's coherency (used by smartshapes' own tests).

A grammar author checks their rules the way the library is checked: apply random sequences of
edits of every tool at random levels of the hierarchy and assert that
``grammar.checks.violations(state) == []`` after each one. :func:`make_deformation` turns a tool
name, a point and six numbers in [0, 1] into a deformation of that kind; :func:`edit_strategy`
is the matching hypothesis strategy (hypothesis is imported only when it is called).
"""

from __future__ import annotations

import numpy as np

from smartshapes.grammars.deformations import Affine, Colour, Deformation, RadiusChange, Scale, Sculpt, Translate

__all__ = ["TOOLS", "make_deformation", "edit_strategy", "pick_element"]

TOOLS = ("sculpt", "affine", "translate", "scale", "radius", "color")


def make_deformation(tool: str, at, u, size: float) -> Deformation:
    """A deformation of kind ``tool`` around ``at`` (3,) from six numbers ``u`` in [0, 1] and a length (m)."""
    at = np.asarray(at, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    if tool == "sculpt":
        return Sculpt(at, (u[:3] - 0.5) * size, size * (0.8 + u[3]))
    if tool == "translate":
        return Translate((u[:3] - 0.5) * size)
    if tool == "scale":
        return Scale(0.6 + 0.9 * u[:3], at)
    if tool == "affine":
        A = np.eye(4)
        A[:3, :3] += 0.4 * (u.reshape(2, 3)[[0, 1, 0]] - 0.5)
        A[:3, 3] = at - A[:3, :3] @ at + (u[:3] - 0.5) * 0.2 * size
        return Affine(A)
    if tool == "radius":
        return RadiusChange(at, size * (0.8 + u[3]), -0.7 + 1.6 * u[4])
    if tool == "color":
        return Colour(u[:3], at, size * (0.8 + u[3]), 0.3 + 0.7 * u[5])
    raise ValueError(f"unknown tool {tool!r}")


def pick_element(ids: list[str], which: float, *, global_below: float = 0.2) -> str | None:
    """None (a global edit) when ``which < global_below``, else one of ``ids`` chosen by ``which``."""
    if which < global_below or not ids:
        return None
    return ids[min(len(ids) - 1, int((which - global_below) / (1.0 - global_below) * len(ids)))]


def edit_strategy(tools: tuple[str, ...] = TOOLS):
    """Hypothesis strategy of ``(tool, which, u)`` edits (see :func:`make_deformation`, :func:`pick_element`)."""
    from hypothesis import strategies as st

    return st.tuples(st.sampled_from(tools), st.floats(0, 1), st.lists(st.floats(0, 1), min_size=6, max_size=6))
