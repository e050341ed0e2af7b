"""Global validators: coherency the shape graph's local rules do not capture (thesis 3.2.5.1, Fig. 3.16).

Grammar-consistent substitution only guarantees *local* coherency: every connection is allowed
and no docking site is left open. A ball track can still lose its path from entry to exit
(Fig. 3.16), or a swapped-in substructure can run through another part. A validator is a
function ``fn(assembly) -> list[str]`` (an empty list: valid) applied to every result of
:func:`smartshapes.parts.variation.vary`; register your own with :func:`register_validator`.

Built in (:data:`VALIDATORS`, by name):

``connected``
    The shape graph is connected (one component).
``entry-exit``
    Every part of type ``Entry`` reaches a part of type ``Exit`` through parts of the track
    types (:data:`TRACK_TYPES`), and there is at least one of each: the Fig. 3.16 failure.
``no-collision``
    No two unconnected parts overlap by more than 25 % of the smaller one's box volume.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.parts.assembly import Assembly

__all__ = ["VALIDATORS", "TRACK_TYPES", "register_validator", "get_validators", "connected", "entry_exit", "no_collision", "run_validators"]

Validator = Callable[[Assembly], list[str]]

#: types a ball or a car travels along, for :func:`entry_exit`
TRACK_TYPES = frozenset({"Entry", "Exit", "Track", "Curve", "Straight", "Ramp", "Spiral", "Drop", "Road", "Start", "Bridge", "Slide"})


def connected(asm: Assembly) -> list[str]:
    """Problems if the shape graph falls apart into several components."""
    k = asm.graph.n_components()
    return [] if k <= 1 else [f"the assembly falls apart into {k} pieces"]


def entry_exit(asm: Assembly, *, entry: str = "Entry", exit: str = "Exit", through: Iterable[str] = TRACK_TYPES) -> list[str]:
    """Problems if some entry cannot reach an exit along track parts (Fig. 3.16)."""
    g = asm.graph
    ents = [i for i, t in enumerate(g.types) if t == entry]
    exs = {i for i, t in enumerate(g.types) if t == exit}
    out = []
    if not ents:
        out.append(f"no {entry} part")
    if not exs:
        out.append(f"no {exit} part")
    if out:
        return out
    ok = set(through) | {entry, exit}
    adj = g.neighbours()
    for s in ents:
        seen = {s}
        stack = [s]
        reached = False
        while stack and not reached:
            v = stack.pop()
            for w in adj[v]:
                if w not in seen and g.types[w] in ok:
                    if w in exs:
                        reached = True
                        break
                    seen.add(w)
                    stack.append(w)
        if not reached:
            out.append(f"{entry} {g.ids[s]} does not reach any {exit} along {'/'.join(sorted(ok - {entry, exit}))} parts")
    return out


def no_collision(asm: Assembly, *, fraction: float = 0.25) -> list[str]:
    """Problems for unconnected parts whose boxes overlap by more than ``fraction`` of the smaller box."""
    bb = asm.part_bboxes()
    n = len(bb)
    lo = np.maximum(bb[:, None, 0], bb[None, :, 0])
    hi = np.minimum(bb[:, None, 1], bb[None, :, 1])
    inter = np.prod(np.clip(hi - lo, 0, None), axis=2)
    vol = np.prod(np.maximum(bb[:, 1] - bb[:, 0], 1e-12), axis=1)
    frac = inter / np.minimum(vol[:, None], vol[None, :])
    conn = np.zeros((n, n), dtype=bool)
    e = asm.graph.edges
    conn[e[:, 0], e[:, 1]] = conn[e[:, 1], e[:, 0]] = True
    bad = np.argwhere(np.triu(frac > fraction, 1) & ~conn)
    g = asm.graph
    return [f"parts {g.ids[i]} and {g.ids[j]} overlap ({frac[i, j]:.0%} of the smaller) without being connected" for i, j in bad[:10].tolist()] + (
        [f"... and {len(bad) - 10} more overlapping pairs"] if len(bad) > 10 else []
    )


VALIDATORS: dict[str, Validator] = {"connected": connected, "entry-exit": entry_exit, "no-collision": no_collision}


def register_validator(name: str, fn: Validator) -> Validator:
    """Add a global validator ``fn(assembly) -> list[str]`` under ``name``."""
    if not isinstance(name, str) or not name or not callable(fn):
        raise BadInput("register_validator(name, fn) needs a non-empty name and a callable fn(assembly) -> list of problems")
    VALIDATORS[name] = fn
    return fn


def get_validators(names: Iterable[str] | None) -> list[tuple[str, Validator]]:
    """The validators called ``names`` (BadInput listing the known ones for an unknown name)."""
    out = []
    for n in names or ():
        if n not in VALIDATORS:
            raise BadInput(f"unknown validator {n!r}; known: {', '.join(sorted(VALIDATORS))}")
        out.append((n, VALIDATORS[n]))
    return out


def run_validators(asm: Assembly, validators: Iterable[tuple[str, Validator]]) -> list[str]:
    """All problems the validators find, each prefixed by the validator's name."""
    out = []
    for name, fn in validators:
        out += [f"{name}: {p}" for p in fn(asm)]
    return out
