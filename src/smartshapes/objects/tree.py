"""A procedural tree as a complex object: a stochastic L-system read by a 3D turtle (thesis 3.1.1.2).

The thesis's running example (Figs 3.1b, 3.3, 3.4; rules in 3.4.2.3 and 3.4.3.4): a tree is a
hierarchy of branches, each a cylinder from ``p_start`` to ``p_end`` with a radius, whose
sub-branches start at its extremity and are thinner.

Grammar
-------
A bracketed, parametric, stochastic L-system (Prusinkiewicz & Lindenmayer 1990). Modules:

=============  ==============================================================================
``A(l, r)``    apex (bud) that will grow a branch of length ``l`` and radius ``r``; draws nothing
``F(l, r)``    draw a branch: a cylinder of radius ``r`` from the turtle's position to ``l``
               further along its heading; the turtle moves to its end
``/(phi)``     roll the turtle about its heading by ``phi`` degrees
``&(theta)``   pitch the turtle's heading down (away from its up axis) by ``theta`` degrees
``[`` ``]``    push / pop the turtle state (position, frame, current branch)
=============  ==============================================================================

* axiom: ``A(trunk_length, trunk_radius)``
* production ``p1``, applied at each of the ``depth`` derivation steps::

      A(l, r) -> F(l, r) [ /(phi_1) &(theta_1) A(l lambda_1, r rho) ] ... [ /(phi_b) &(theta_b) A(l lambda_b, r rho) ]

  with ``b = branching`` children, ``rho = radius_ratio`` and, drawn from the seeded generator
  each time the production is applied: a phase ``phi_0 ~ U(0, 360)``; rolls
  ``phi_i = phi_0 + 360 (i - 1) / b + U(-90/b, 90/b)`` (children spread evenly around the parent's
  axis, jittered); pitches ``theta_i = spread_deg U(0.75, 1.25)``; length ratios
  ``lambda_i = length_ratio U(0.85, 1.15)``. Successors are generated left to right, so the
  random stream, hence the tree, is a function of the seed alone.
* production ``p2``, applied once after the last step: ``A(l, r) -> F(l, r)`` (twigs).

So ``depth = 0`` is a bare trunk and a tree has ``sum_{k=0..depth} b^k`` branches. The turtle
starts at ``origin`` heading up (+z); after each ``F`` its heading bends towards +z by the
angle ``tropism |H x z|`` (ABOP's tropism, keeps branches growing upwards).

Complex object
--------------
``Element("tree", {"origin": (3,)})`` whose only child is the trunk; each ``F`` becomes an
``Element("branch", {"start": (3,), "end": (3,), "radius": float})`` child of the branch the
turtle drew last in the enclosing bracket, so the children of a branch are its sub-branches and
each child's ``start`` equals its parent's ``end`` exactly (the same floats). Element ids are
deterministic: ``"<id_prefix>"`` for the root and ``"<id_prefix>.b<k>"`` for the k-th branch drawn.
"""

from __future__ import annotations

import io
import numbers
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element
from smartshapes.core.io import write_bytes_atomic
from smartshapes.core.primitives import UP as _UP, cylinders as _cylinders  # moved to core (grammars draws with them)
from smartshapes.errors import BadInput

if TYPE_CHECKING:  # trimesh is imported on use
    import trimesh

__all__ = [
    "lsystem_tree",
    "derive",
    "interpret",
    "TREE_CHECKS",
    "MIN_BRANCH_LENGTH",
    "MIN_BRANCH_RADIUS",
    "branch_arrays",
    "tree_mesh",
    "tree_preview_png",
]

Module = tuple[str, tuple[float, ...]]

#: shortest branch (m) the coherency checks accept as having a positive length
MIN_BRANCH_LENGTH = 1e-6
#: thinnest branch (m) the coherency checks accept as having a positive radius
MIN_BRANCH_RADIUS = 1e-6
_MAX_BRANCHES = 100_000


# --- the L-system -------------------------------------------------------------------------
def _p1(l: float, r: float, rng: np.random.Generator, *, branching: int, length_ratio: float, radius_ratio: float, spread_deg: float) -> list[Module]:
    """Successor of ``A(l, r)`` under production p1 (random parameters from ``rng``)."""
    b = branching
    phase = rng.uniform(0.0, 360.0)
    jitter = rng.uniform(-90.0 / b, 90.0 / b, b)
    pitch = spread_deg * rng.uniform(0.75, 1.25, b)
    ratio = length_ratio * rng.uniform(0.85, 1.15, b)
    out: list[Module] = [("F", (l, r))]
    for i in range(b):
        roll = phase + 360.0 * i / b + jitter[i]
        out += [("[", ()), ("/", (float(roll),)), ("&", (float(pitch[i]),)), ("A", (l * float(ratio[i]), r * radius_ratio)), ("]", ())]
    return out


def derive(
    *,
    seed: int = 0,
    depth: int = 4,
    branching: int = 3,
    trunk_length: float = 3.0,
    trunk_radius: float = 0.25,
    length_ratio: float = 0.7,
    radius_ratio: float = 0.6,
    spread_deg: float = 35.0,
) -> list[Module]:
    """The derived word of the tree L-system (see the module docstring): a list of ``(symbol, args)``.

    Applies production p1 ``depth`` times to the axiom ``A(trunk_length, trunk_radius)``, then
    p2 once, so the word holds only ``F / & [ ]`` modules.
    """
    rng = np.random.default_rng(seed)
    word: list[Module] = [("A", (trunk_length, trunk_radius))]
    for _ in range(depth):
        nxt: list[Module] = []
        for sym, args in word:
            if sym == "A":
                l, r = args
                nxt.extend(_p1(l, r, rng, branching=branching, length_ratio=length_ratio, radius_ratio=radius_ratio, spread_deg=spread_deg))
            else:
                nxt.append((sym, args))
        word = nxt
    return [("F", args) if sym == "A" else (sym, args) for sym, args in word]  # p2


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two (3,) vectors, the same products in the same order, without its overhead (hot in the turtle)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of vector ``v`` (3,) about unit ``axis`` by ``angle`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    return v * c + _cross3(axis, v) * s + axis * (axis @ v) * (1.0 - c)


def interpret(word: list[Module], *, origin=(0.0, 0.0, 0.0), tropism: float = 0.2, id_prefix: str = "tree") -> Element:
    """Read an L-system word with a 3D turtle into a ``"tree"`` complex object (see module docstring).

    The turtle frame is heading ``H``, left ``L`` and up ``U = H x L`` (right-handed), starting
    at ``H = +z``, ``L = +y``.
    """
    try:
        origin = np.array(origin, dtype=np.float64)
    except (TypeError, ValueError):
        origin = np.full(1, np.nan)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)):
        raise BadInput("origin must be 3 finite numbers (x, y, z)")
    root = Element("tree", {"origin": origin}, id=id_prefix)
    pos = origin.copy()
    H, L = _UP.copy(), np.array([0.0, 1.0, 0.0])
    U = np.cross(H, L)
    current: Element = root
    stack: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Element]] = []
    n = 0
    for sym, args in word:
        if sym == "F":
            length, radius = args
            end = pos + length * H
            branch = Element("branch", {"start": pos, "end": end, "radius": float(radius)}, id=f"{id_prefix}.b{n}")
            n += 1
            current.add_child(branch)
            current = branch
            pos = branch.params["end"].copy()  # the next start is bit-identical to this end
            # tropism: bend H towards +z by tropism * |H x z| radians (ABOP 2.3)
            axis = _cross3(H, _UP)
            sin = float(np.linalg.norm(axis))
            if tropism and sin > 1e-12:
                axis /= sin
                angle = tropism * sin
                H, L, U = (_rotate(a, axis, angle) for a in (H, L, U))
        elif sym == "/":
            a = np.radians(args[0])
            L, U = _rotate(L, H, a), _rotate(U, H, a)
        elif sym == "&":
            a = np.radians(args[0])
            H, U = _rotate(H, L, a), _rotate(U, L, a)  # about L: H turns towards -U
        elif sym == "[":
            stack.append((pos, H, L, U, current))
        elif sym == "]":
            if not stack:
                raise BadInput("L-system word has a ']' without a matching '['")
            pos, H, L, U, current = stack.pop()
        elif sym == "A":
            continue  # an apex draws nothing
        else:
            raise BadInput(f"L-system word has an unknown module {sym!r}; expected one of F / & [ ] A")
    if stack:
        raise BadInput(f"L-system word leaves {len(stack)} '[' unclosed")
    return root


def _int_in(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= int(value) <= hi:
        raise BadInput(f"{name} must be an integer from {lo} to {hi}, got {value!r}")
    return int(value)


def _float_in(name: str, value, lo: float, hi: float, *, open_lo: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise BadInput(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < lo or v > hi or (open_lo and v == lo):
        raise BadInput(f"{name} must be in {'(' if open_lo else '['}{lo:g}, {hi:g}], got {value!r}")
    return v


def lsystem_tree(
    *,
    seed: int = 0,
    depth: int = 4,
    branching: int = 3,
    trunk_length: float = 3.0,
    trunk_radius: float = 0.25,
    length_ratio: float = 0.7,
    radius_ratio: float = 0.6,
    spread_deg: float = 35.0,
    origin=(0.0, 0.0, 0.0),
    tropism: float = 0.2,
    id_prefix: str = "tree",
) -> Element:
    """A stochastic L-system tree as a complex object (thesis 3.1.1.2, Fig. 3.3).

    Parameters
    ----------
    seed : int
        Non-negative seed of the random angles and lengths; same seed, same tree (and same ids).
    depth : int
        Derivation steps, i.e. branching levels below the trunk (0 = trunk only).
    branching : int
        Sub-branches per branch ``b``.
    trunk_length, trunk_radius : float
        Trunk size in metres.
    length_ratio : float
        Mean child / parent length ratio (each child gets it times ``U(0.85, 1.15)``).
    radius_ratio : float
        Child / parent radius ratio (exact). Above 1 the tree breaks ``branch.children_thinner``.
    spread_deg : float
        Mean angle in degrees between a child and its parent (each child gets it times ``U(0.75, 1.25)``).
    origin : (3,) float
        Foot of the trunk (z is up).
    tropism : float
        Upward bending per branch (0 = none).
    id_prefix : str
        Root id; branch ids are ``"<id_prefix>.b<k>"`` (use distinct prefixes for trees of one scene).

    Returns
    -------
    Element
        Type ``"tree"`` with params ``origin`` (3,) and one child, the trunk; every other element
        is a ``"branch"`` with ``start`` (3,), ``end`` (3,) (m) and ``radius`` (m).

    Examples
    --------
    >>> tree = lsystem_tree(seed=1, depth=2, branching=3)
    >>> tree.type, len(tree.of_type("branch")), TREE_CHECKS.is_coherent(tree)
    ('tree', 13, True)
    """
    seed = _int_in("seed", seed, 0, 2**63 - 1)
    depth = _int_in("depth", depth, 0, 16)
    branching = _int_in("branching", branching, 1, 16)
    n_branches = sum(branching**k for k in range(depth + 1))
    if n_branches > _MAX_BRANCHES:
        raise BadInput(f"depth={depth} with branching={branching} makes {n_branches} branches (limit {_MAX_BRANCHES}); lower depth or branching")
    trunk_length = _float_in("trunk_length", trunk_length, 0.0, 1e6, open_lo=True)
    trunk_radius = _float_in("trunk_radius", trunk_radius, 0.0, 1e6, open_lo=True)
    length_ratio = _float_in("length_ratio", length_ratio, 0.0, 10.0, open_lo=True)
    radius_ratio = _float_in("radius_ratio", radius_ratio, 0.0, 10.0, open_lo=True)
    spread_deg = _float_in("spread_deg", spread_deg, 0.0, 180.0)
    tropism = _float_in("tropism", tropism, 0.0, 1.0)
    o = np.asarray(origin, dtype=np.float64) if np.ndim(origin) == 1 else None
    if o is None or o.shape != (3,) or not np.all(np.isfinite(o)):
        raise BadInput(f"origin must be 3 finite numbers (x, y, z), got {origin!r}")
    if not isinstance(id_prefix, str) or not id_prefix:
        raise BadInput(f"id_prefix must be a non-empty string, got {id_prefix!r}")
    word = derive(
        seed=seed,
        depth=depth,
        branching=branching,
        trunk_length=trunk_length,
        trunk_radius=trunk_radius,
        length_ratio=length_ratio,
        radius_ratio=radius_ratio,
        spread_deg=spread_deg,
    )
    return interpret(word, origin=o, tropism=tropism, id_prefix=id_prefix)


# --- coherency (thesis 3.1.2.2) -----------------------------------------------------------
TREE_CHECKS = CoherencyChecks()
"""Coherency of L-system trees (thesis 3.1.2.2), measured in metres.

Internal (one branch's own parameters):

* ``branch.positive_length``: ``max(0, MIN_BRANCH_LENGTH - |end - start|)``; infinite when
  ``start``/``end`` are not finite 3-vectors.
* ``branch.positive_radius``: ``max(0, MIN_BRANCH_RADIUS - radius)``; infinite when the radius
  is not a finite number.

Hierarchical (a branch and its children; one ``(detail, magnitude)`` pair per child branch,
detail ``"child <id>"``):

* ``branch.children_attached``: ``|child.start - end|``, how far each sub-branch starts from
  this branch's extremity (the condition ``D_hierarchical = trans(p_start^e - p_end^eps)``
  restores, thesis 3.4.2.3).
* ``branch.children_thinner``: ``max(0, child.radius - radius)``.
* ``tree.trunk_at_origin``: ``|trunk.start - origin|`` for each branch child of the root.

A branch is a cylinder by construction (its mesh is derived from ``start``, ``end``, ``radius``
by :func:`tree_mesh`), so the thesis's internal "cylindricity" needs no separate measure.
"""


def _point(e: Element, key: str) -> np.ndarray | None:
    try:
        p = np.asarray(e.params.get(key), dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return p if p.shape == (3,) and np.all(np.isfinite(p)) else None


def _radius(e: Element) -> float | None:
    r = e.params.get("radius")
    if isinstance(r, bool) or not isinstance(r, (numbers.Real, np.ndarray)) or (isinstance(r, np.ndarray) and r.ndim != 0):
        return None
    r = float(r)
    return r if np.isfinite(r) else None


@TREE_CHECKS.internal("branch", name="branch.positive_length", tolerance=0.0, unit="m")
def positive_length(e: Element) -> float:
    """How much shorter than MIN_BRANCH_LENGTH the branch is (inf if start/end are malformed)."""
    s, t = _point(e, "start"), _point(e, "end")
    if s is None or t is None:
        return float("inf")
    return max(0.0, MIN_BRANCH_LENGTH - float(np.linalg.norm(t - s)))


@TREE_CHECKS.internal("branch", name="branch.positive_radius", tolerance=0.0, unit="m")
def positive_radius(e: Element) -> float:
    """How much thinner than MIN_BRANCH_RADIUS the branch is (inf if the radius is malformed)."""
    r = _radius(e)
    return float("inf") if r is None else max(0.0, MIN_BRANCH_RADIUS - r)


@TREE_CHECKS.hierarchical("branch", name="branch.children_attached", tolerance=1e-9, unit="m")
def children_attached(e: Element) -> list[tuple[str, float]]:
    """Distance from each child branch's start to this branch's end (sub-branches start at its extremity)."""
    end = _point(e, "end")
    out = []
    for c in e.children:
        if c.type != "branch":
            continue
        s = _point(c, "start")
        out.append((f"child {c.id}", float("inf") if end is None or s is None else float(np.linalg.norm(s - end))))
    return out


@TREE_CHECKS.hierarchical("branch", name="branch.children_thinner", tolerance=1e-9, unit="m")
def children_thinner(e: Element) -> list[tuple[str, float]]:
    """How much thicker than this branch each child branch is: ``max(0, r_child - r)``."""
    r = _radius(e)
    out = []
    for c in e.children:
        if c.type != "branch":
            continue
        rc = _radius(c)
        out.append((f"child {c.id}", float("inf") if r is None or rc is None else max(0.0, rc - r)))
    return out


@TREE_CHECKS.hierarchical("tree", name="tree.trunk_at_origin", tolerance=1e-9, unit="m")
def trunk_at_origin(e: Element) -> list[tuple[str, float]]:
    """Distance from each trunk's start (branch children of the tree) to the tree's origin."""
    o = _point(e, "origin")
    out = []
    for c in e.children:
        if c.type != "branch":
            continue
        s = _point(c, "start")
        out.append((f"trunk {c.id}", float("inf") if o is None or s is None else float(np.linalg.norm(s - o))))
    return out


# --- geometry -----------------------------------------------------------------------------
def branch_arrays(root: Element) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """Branches of a tree as arrays, in pre-order: ids, starts (n, 3), ends (n, 3), radii (n,).

    Raises :class:`~smartshapes.errors.BadInput` naming the first branch whose parameters are
    not finite 3-vectors / a finite radius.
    """
    branches = root.of_type("branch")
    if not branches:
        raise BadInput(f"{root.type} {root.id} has no 'branch' elements to mesh")
    starts, ends, radii = [], [], []
    for b in branches:
        s, t, r = _point(b, "start"), _point(b, "end"), _radius(b)
        if s is None or t is None or r is None:
            raise BadInput(
                f"branch {b.id}: params need 'start' and 'end' as 3 finite numbers and 'radius' as a finite number; got {sorted(b.params)}"
            )
        starts.append(s)
        ends.append(t)
        radii.append(r)
    return [b.id for b in branches], np.array(starts), np.array(ends), np.array(radii)


def tree_mesh(root: Element, *, sides: int = 10) -> "trimesh.Trimesh":
    """One closed, capped cylinder per branch, built for all branches at once.

    Parameters
    ----------
    root : Element
        A tree (or any subtree holding ``"branch"`` elements).
    sides : int
        Polygon sides of each cylinder (>= 3).

    Returns
    -------
    trimesh.Trimesh
        ``n * (2 sides + 2)`` vertices and ``n * 4 sides`` faces for ``n`` branches, not merged
        (each cylinder is its own watertight component, faces outward). ``metadata`` holds
        ``branch_ids`` (pre-order) and ``faces_per_branch``, so face ``f`` belongs to branch
        ``branch_ids[f // faces_per_branch]``.
    """
    import trimesh

    sides = _int_in("sides", sides, 3, 1024)
    ids, S, E, R = branch_arrays(root)
    V, F = _cylinders(S, E, R, sides)
    mesh = trimesh.Trimesh(V, F, process=False)
    mesh.metadata["branch_ids"] = ids
    mesh.metadata["faces_per_branch"] = 4 * sides
    return mesh


def tree_preview_png(
    root: Element,
    path: str | os.PathLike[str],
    *,
    size: int = 640,
    azimuth: float = 30.0,
    elevation: float = 15.0,
    sides: int = 8,
) -> Path:
    """Save an orthographic, flat-shaded view of the tree (with its shadow on the ground) as PNG.

    The cylinders of :func:`tree_mesh` are projected along a view direction (``azimuth`` about z
    from +x, ``elevation`` above the horizon, degrees), depth-sorted and painted back to front.
    Written atomically; returns the path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    _, S, E, R = branch_arrays(root)
    V, F = _cylinders(S, E, R, _int_in("sides", sides, 3, 64))
    az, el = np.radians(azimuth), np.radians(elevation)
    toward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # towards the viewer
    right = np.cross(_UP, toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)

    tri = V[F]  # (f, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nlen = np.linalg.norm(normal, axis=1)
    keep = (nlen > 0) & (normal @ toward > 0)  # front faces only
    tri, normal = tri[keep], normal[keep] / nlen[keep, None]
    order = np.argsort(tri.mean(axis=1) @ toward, kind="stable")  # far to near
    tri, normal = tri[order], normal[order]
    sun = np.array([0.4, -0.3, 0.87])
    sun /= np.linalg.norm(sun)
    light = 0.35 + 0.65 * np.clip(normal @ sun, 0.0, 1.0)
    bark = np.array([0.45, 0.31, 0.19])
    colors = np.clip(light[:, None] * bark, 0.0, 1.0)
    screen = np.stack([tri @ right, tri @ up], axis=-1)  # (f, 3, 2)

    ground = float(root.params["origin"][2]) if _point(root, "origin") is not None else float(S[:, 2].min())
    shadow = V.copy()
    shadow[:, :2] -= (V[:, 2:3] - ground) * (sun[:2] / sun[2])  # project along the sun onto z = ground
    shadow[:, 2] = ground
    shadow_screen = np.stack([shadow[F] @ right, shadow[F] @ up], axis=-1)

    allpts = np.concatenate([screen.reshape(-1, 2), shadow_screen.reshape(-1, 2)])
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    pad = 0.05 * float((hi - lo).max()) + 1e-9
    fig = Figure(figsize=(size / 100.0, size / 100.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_facecolor((0.93, 0.95, 0.97))
    # an (n, 4, 2) array of quads (matplotlib's stubs ask for a sequence; the array is what it reads fastest)
    ax.add_collection(PolyCollection(shadow_screen, facecolors=(0.62, 0.66, 0.6), edgecolors="none"))  # type: ignore[arg-type]
    ax.add_collection(PolyCollection(screen, facecolors=colors, edgecolors=colors, linewidths=0.3))  # type: ignore[arg-type]
    cx, cy = (lo + hi) / 2
    half = (hi - lo).max() / 2 + pad
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy - half, cy + half)
    ax.set_aspect("equal")
    ax.set_axis_off()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", facecolor=(0.93, 0.95, 0.97), metadata={"Software": None})
    return write_bytes_atomic(path, buf.getvalue())
