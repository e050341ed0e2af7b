"""The tree grammar (thesis 3.4.2.3, 3.4.3.4, 3.4.4.2; Figs. 3.33-3.35).

Object: ``tree`` (params ``origin`` (3,), ``bark`` and ``foliage`` RGB) whose only child is the
trunk; every other element is a ``branch`` (``start``, ``end`` (3,) m, ``radius`` m,
``rest_length`` m: its length when grown), as built by
:func:`smartshapes.objects.tree.lsystem_tree` and :func:`grammar_tree`. A branch may also hold
``vertices``: its own visual mesh (the cylinder of :func:`~smartshapes.objects.tree.tree_mesh`,
``2 sides + 2`` vertices), which the naive per-vertex deformation writes (thesis Fig. 3.4b).

A forest tree may be *lightweight*: no branch children, its look given by ``height`` and
``seed`` (:func:`tree_template`); it grows real branches the first time an edit bends it.

Coherency (:data:`TREE_GRAMMAR_CHECKS`): :data:`~smartshapes.objects.tree.TREE_CHECKS` (positive
length and radius, children attached at the parent's end, children thinner, trunk at the origin)
plus

* ``branch.cylindrical``: a branch's mesh, when it has one, is the cylinder of its parameters;
* ``branch.not_elongated``: a branch is at most ``split_ratio`` times its rest length;
* ``tree.no_branch_intersection`` (hierarchical, m): no two branches of the tree intersect. Branches
  are capsules (axis segment, radius); the magnitude of a pair is its penetration depth
  ``r_i + r_j - dist(axis_i, axis_j)``. Where two branches meet (a parent's end and its child's
  start, or the start siblings share) each is compared beyond ``SIBLING_TRIM (r_i + r_j)`` of that
  joint, so a joint is not an intersection but a sibling closing onto another, or a child folding
  back onto its parent, under ~14.5 deg is. :func:`branch_intersections` lists the pairs.
  :func:`grammar_tree` untangles the raw L-system (which grows limbs through each other) so that
  a tree starts coherent.

Rules (names as switched by ``--rules-off``), for every geometric deformation ``d``:

==========================  ======================  ==============================================
rule                        key                     interpretation
==========================  ======================  ==============================================
``tree.down``               tree, d, none/parent    origin <- d(origin), then ``⊕ (trunk, d, tree)``
``tree.up``                 tree, d, none (in a     ``D_up = (forest, d, tree)``
                            forest)
``tree.persistent``         tree, d, parent         persistent tree: the rigid follow of its origin
``tree.instantiate``        tree, d, parent/none    lightweight tree bent: grow its branches,
                                                    interpreted by this grammar
``tree.child``              tree, d, child          ``(trunk, B, tree)``, B of Eq. 3.15
``branch.up``               branch, d, none         ``D_up = (P(e), d, e)`` (3.4.3.4)
``branch.keep_attached``    branch, d, child        ``(S, B, e)``: B keeps ``p_start`` of S, moves
                                                    ``p_end`` as d (Eq. 3.15)
``branch.no_intersection``  branch, d, parent       ``(e, d, e) ⊕ (c, d, e)``, propagated only
                                                    where it makes no two branches of the tree
                                                    intersect, siblings or not (3.4.4.2): a branch
                                                    it would push into another is held back (its
                                                    start follows its parent, its end and subtree
                                                    stay; else it follows rigidly; else its parent
                                                    is held back), and an edit that would push the
                                                    edited branch itself into another is clamped
``branch.down``             branch, d, parent       ``(e, d, e) ⊕_c (c, d, e)`` (3.4.3.4)
``branch.split_elongated``  branch, d, self         ``D_internal`` (M = T R S); branches longer
                                                    than ``split_ratio`` rest lengths split and
                                                    sprout a local L-system (Fig. 3.34d)
``branch.internal``         branch, d, self         ``D_internal`` only
``tree.sculpt_as_radius``   tree/branch, sculpt,    off by default: a sculpt is re-read as a
                            none                    radius brush (Fig. 3.35c)
``*.radius_*``              radius brush            radii scaled, children kept thinner, never
                                                    grown into another branch
==========================  ======================  ==============================================

The no-intersection rule (:func:`_plan_motions`) is planned once per edit, by the first branches
the edit reaches (the edited branch, or the trunk): all branches below take ``d``; every pair of
branches of the tree that this makes intersect (or intersect deeper) is found with a uniform grid
over the capsules' boxes (one broad phase per edit, over boxes that hold every motion a branch can
get) and a vectorised segment-segment distance; its deeper moving branch is held back and only the
pairs whose motion changed are tested again. When holding back reaches the edited branch, the edit
is faded toward the rigid follow (``x + t + lam (d(x) - x - t)``) by bisection on ``lam``.
Splitting keeps every piece at least as long as the joint zone, so a split creates no
intersection, and a sprout that would intersect another branch is not grown.

Ambiguity: Eq. 3.13 fixes ``p_end`` and moves ``p_start``, while Eq. 3.15 and the rule list that
follows fix ``p_start`` and move ``p_end``. We follow Eq. 3.15: it is the one that keeps the edited
branch attached to its parent (whose end is its start).
"""

from __future__ import annotations

import math
import weakref
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element, Relation
from smartshapes.core.spatial import box_pairs
from smartshapes.core.transforms import compose, rot, scale_along, trans
from smartshapes.errors import BadInput
from smartshapes.grammars.deformations import Affine, Deformation, Insert, RadiusChange, Sculpt, Split, Translate
from smartshapes.grammars.geometry import branch_frames_matrix, gather, gather_scalar, segment_distance
from smartshapes.grammars.rules import Context, Grammar, RuleSpec
from smartshapes.grammars.symbols import PHASE_TOPOLOGY, Symbol
from smartshapes.objects.colours import BARK, FOLIAGE
from smartshapes.objects.tree import MIN_BRANCH_LENGTH, TREE_CHECKS, derive, interpret, lsystem_tree

__all__ = [
    "tree_grammar",
    "install_tree_rules",
    "grammar_tree",
    "tree_template",
    "tree_of_size",
    "TREE_GRAMMAR_CHECKS",
    "BARK",
    "FOLIAGE",
    "SPLIT_RATIO",
    "bend_matrix",
    "branch_vertices",
    "branch_intersections",
    "untangle",
    "SIBLING_TRIM",
    "neighbour_obstacles",
    "MERGED",
    "RESEEDED",
    "BORN",
]

#: a branch longer than SPLIT_RATIO times its rest length is split (3.4.4.2)
SPLIT_RATIO = 1.8
#: thinnest radius (m) the radius rules let a branch reach
MIN_RADIUS = 1e-4
#: sides of the cylinders of the naive per-vertex representation
SIDES = 8
#: branches that meet at a joint (siblings at their shared start, a parent's end and its child's
#: start) are compared beyond SIBLING_TRIM (r_i + r_j) of it (clamped to their lengths): they
#: intersect when they close below ~asin(1 / SIBLING_TRIM) = 14.5 deg
SIBLING_TRIM = 4.0

GEOM = "geometric"


# --- geometry helpers ----------------------------------------------------------------------------
def branch_vertices(S: np.ndarray, E: np.ndarray, R: np.ndarray, sides: int = SIDES) -> np.ndarray:
    """(n, 2 sides + 2, 3) cylinder vertices of branches (the layout of ``tree_mesh``)."""
    from smartshapes.core.primitives import cylinders as _cylinders  # the foundation's cylinder builder

    V, _ = _cylinders(np.atleast_2d(S), np.atleast_2d(E), np.atleast_1d(R), sides)
    return V.reshape(len(np.atleast_2d(S)), 2 * sides + 2, 3)


def bend_matrix(start: np.ndarray, end: np.ndarray, new_end: np.ndarray, *, what: str = "branch") -> np.ndarray:
    """``B = T R S T^-1`` of thesis Eq. 3.15: keeps ``start``, takes ``end`` to ``new_end`` ((4, 4)).

    ``T = trans(p_start)``, ``S = scale(u, |A p_end - p_start| / |p_end - p_start|)``,
    ``R = rot(p_end - p_start, A p_end - p_start)``.
    """
    a = np.asarray(end, dtype=np.float64) - start
    b = np.asarray(new_end, dtype=np.float64) - start
    la, lb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if la <= MIN_BRANCH_LENGTH:
        raise BadInput(f"{what} has zero length; it cannot be bent")
    if lb <= MIN_BRANCH_LENGTH:
        raise BadInput(f"degenerate edit: it would shrink {what} to zero length (its end onto its start); drag less far")
    Tm = trans(start)
    S = scale_along(a, lb / la)  # Eq. 3.15
    R = rot(a, b)
    return compose(Tm, R, S, trans(-np.asarray(start, dtype=np.float64)))


def _endpoints(elements: Sequence[Element]) -> tuple[np.ndarray, np.ndarray]:
    return gather(elements, "start"), gather(elements, "end")


def _check_lengths(elements: Sequence[Element], S: np.ndarray, E: np.ndarray) -> np.ndarray:
    L = np.linalg.norm(E - S, axis=1)
    bad = np.flatnonzero(~(L > MIN_BRANCH_LENGTH))
    if bad.size:
        e = elements[int(bad[0])]
        raise BadInput(
            f"degenerate edit: branch {e.id} would get length {L[bad[0]]:.3g} m (zero-length branch); use a smaller displacement or radius"
        )
    return L


# --- branch intersections (3.4.4.2) ---------------------------------------------------------------
# Branches are capsules: the points within ``radius`` of the segment [start, end]. Two branches
# *intersect* when their axes are closer than the sum of their radii. Branches that meet at a
# joint always touch there, so each is compared beyond SIBLING_TRIM (r_i + r_j) of the joint.

#: container -> its branch hierarchy in pre-order (see :func:`_structure`)
_STRUCTURES: "weakref.WeakKeyDictionary[Element, tuple]" = weakref.WeakKeyDictionary()


def _structure(c: Element) -> tuple[list[Element], np.ndarray, np.ndarray]:
    """``(branches in pre-order, parent rows, depths)`` under container ``c``, cached while the hierarchy is unchanged.

    The cache is checked on every call: each branch must still have the parent it had and the
    number of children must be the same (any add, remove or move of a branch changes one of them).
    """
    got = _STRUCTURES.get(c)
    if got is not None:
        els, par, dep, ups, count = got
        if len(c._children) + sum(len(e._children) for e in els) == count and all(e._parent is u for e, u in zip(els, ups)):  # noqa: SLF001
            return els, par, dep
    roots = [c] if c.type == "branch" else [x for x in c._children if x.type == "branch"]  # noqa: SLF001
    els, pl, dl = [], [], []
    stack = roots[::-1]
    pstack = [-1] * len(roots)
    dstack = [0] * len(roots)
    pure = True
    while stack:
        e = stack.pop()
        i = len(els)
        els.append(e)
        pl.append(pstack.pop())
        k = dstack.pop()
        dl.append(k)
        kids = e._children  # noqa: SLF001
        if kids:
            if not all(x.type == "branch" for x in kids):
                kids = [x for x in kids if x.type == "branch"]
                pure = False
            stack.extend(kids[::-1])
            pstack.extend([i] * len(kids))
            dstack.extend([k + 1] * len(kids))
    par = np.asarray(pl, dtype=np.int64)
    dep = np.asarray(dl, dtype=np.int64)
    if pure and c.type != "branch":
        _STRUCTURES[c] = (els, par, dep, [e._parent for e in els], len(c._children) + sum(len(e._children) for e in els))  # noqa: SLF001
    return els, par, dep


class _Table:
    """The branches of one or more trees as arrays, in pre-order (a subtree is a contiguous range).

    ``els`` (n,) elements; ``parent`` (n,) index of the parent branch (-1 for a root branch);
    ``depth`` (n,) levels below the root branch; ``group`` (n,) which tree (pairs are only tested
    within a tree); ``S``, ``E`` (n, 3) endpoints (m) and ``R`` (n,) radii (m), as they are now.
    """

    __slots__ = ("els", "parent", "depth", "group", "S", "E", "R", "_index", "_ends")

    def __init__(self, containers: Sequence[Element]):
        parts = [_structure(c) for c in containers]
        if len(parts) == 1:
            els, par, dep = parts[0]
            grp = np.zeros(len(els), dtype=np.int64)
        else:
            els, pars, off = [], [], 0
            for e_, p_, _ in parts:
                els = els + e_
                pars.append(np.where(p_ >= 0, p_ + off, -1))
                off += len(e_)
            par = np.concatenate(pars) if pars else np.zeros(0, dtype=np.int64)
            dep = np.concatenate([x[2] for x in parts]) if parts else np.zeros(0, dtype=np.int64)
            grp = np.repeat(np.arange(len(parts)), [len(x[0]) for x in parts])
        self.els = els
        self.parent = par
        self.depth = dep
        self.group = grp
        self.S, self.E = _endpoints(els)
        self.R = np.fromiter((e.params["radius"] for e in els), dtype=np.float64, count=len(els))
        self._index: dict[int, int] | None = None
        self._ends: dict[int, int] = {}

    def __len__(self) -> int:
        return len(self.els)

    def with_obstacles(self, S: np.ndarray, E: np.ndarray, R: np.ndarray) -> "_Table":
        """A copy with static capsules appended (branches of neighbouring trees): group -1, parent -2, no element.

        Pairs are tested within a tree and between a tree and an obstacle, never between two obstacles.
        """
        t = object.__new__(_Table)
        k = len(R)
        t.els = list(self.els) + [None] * k
        t.parent = np.r_[self.parent, np.full(k, -2, dtype=np.int64)]
        t.depth = np.r_[self.depth, np.zeros(k, dtype=np.int64)]
        t.group = np.r_[self.group, np.full(k, -1, dtype=np.int64)]
        t.S, t.E, t.R = np.vstack([self.S, S]), np.vstack([self.E, E]), np.r_[self.R, R]
        t._index, t._ends = None, {}
        return t

    def end(self, i: int) -> int:
        """One past the last row of the subtree of row ``i`` (the next row at its depth or above)."""
        got = self._ends.get(i)
        if got is None:
            after = np.flatnonzero(self.depth[i + 1 :] <= self.depth[i])
            got = self._ends[i] = int(i + 1 + after[0]) if after.size else len(self.els)
        return got

    @property
    def index(self) -> dict[int, int]:
        """``id(element) -> row``."""
        if self._index is None:
            self._index = {id(e): i for i, e in enumerate(self.els)}
        return self._index


def _container(e: Element) -> Element:
    """What holds the branch hierarchy of ``e``: its tree (the first non-branch ancestor), else its root branch."""
    while e._parent is not None and e._parent.type == "branch":  # noqa: SLF001
        e = e._parent  # noqa: SLF001
    return e._parent if e._parent is not None else e  # noqa: SLF001


def _containers(elements: Sequence[Element]) -> list[Element]:
    out: dict[int, Element] = {}
    for e in elements:
        c = _container(e)
        out.setdefault(id(c), c)
    return list(out.values())


_EMPTY_PAIRS = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))


def _near_pairs(tab: _Table, S: np.ndarray, E: np.ndarray, R: np.ndarray, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(i, j)`` of branches of one tree whose capsules' boxes overlap.

    With ``active`` ((n,) bool), only pairs holding at least one active branch (others are
    entered in the grid only when their box meets the active branches' bounding box).
    """
    return _boxes_near(tab, np.minimum(S, E) - R[:, None], np.maximum(S, E) + R[:, None], active)


def _pairable(group: np.ndarray, I: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Pairs tested: two branches of one tree, or a branch and an obstacle (group -1), never two obstacles."""
    gi, gj = group[I], group[J]
    return np.where((gi < 0) | (gj < 0), (gi < 0) != (gj < 0), gi == gj)


def _boxes_near(tab: _Table, lo: np.ndarray, hi: np.ndarray, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_near_pairs` for given boxes ``[lo, hi]`` (n, 3) of the branches."""
    if active is None:
        rows = np.arange(len(lo))
    else:
        A = np.flatnonzero(active)
        if not A.size:
            return _EMPTY_PAIRS
        if A.size * len(lo) <= 32768:  # a few boxes: test them against every box directly
            ov = np.ones((A.size, len(lo)), dtype=bool)
            for k in range(3):
                ov &= (lo[A, k][:, None] <= hi[None, :, k]) & (hi[A, k][:, None] >= lo[None, :, k])
            ai, J = np.nonzero(ov)
            I = A[ai]
            keep = (I != J) & (~active[J] | (I < J)) & _pairable(tab.group, I, J)
            return I[keep], J[keep]
        alo, ahi = lo[A].min(axis=0), hi[A].max(axis=0)
        near = np.ones(len(lo), dtype=bool)
        for k in range(3):
            near &= (lo[:, k] <= ahi[k]) & (hi[:, k] >= alo[k])
        rows = np.flatnonzero(active | near)
    a, b = box_pairs(lo[rows], hi[rows])
    I, J = rows[a], rows[b]
    keep = _pairable(tab.group, I, J)
    if active is not None:
        keep &= active[I] | active[J]
    return I[keep], J[keep]


#: how two branches of a pair meet: not at all / siblings (a shared start) / the first is the parent
#: of the second (the first's end is the second's start) / the second is the parent of the first
APART, SIBLINGS, PARENT_FIRST, PARENT_SECOND = 0, 1, 2, 3


def _capsule_depth(P0, P1, rp, Q0, Q1, rq, kind) -> np.ndarray:
    """(m,) overlap depth (m) ``rp + rq - dist([P0, P1], [Q0, Q1])`` of capsule pairs, trimmed at shared joints.

    Where two branches meet (``kind``), each is compared beyond ``SIBLING_TRIM (rp + rq)`` of the
    joint (clamped to its length): siblings from their shared start, a parent from its end and its
    child from its start. So a joint is not an intersection, but a branch closing onto its
    sibling, or folding back onto its parent, closer than ~asin(1 / SIBLING_TRIM) is.
    """
    kind = np.asarray(kind)
    if np.any(kind != APART):
        t = np.where(kind != APART, SIBLING_TRIM * (rp + rq), 0.0)
        DP, DQ = P1 - P0, Q1 - Q0
        wp = np.minimum(t / np.maximum(np.linalg.norm(DP, axis=1), 1e-300), 1.0)[:, None] * DP
        wq = np.minimum(t / np.maximum(np.linalg.norm(DQ, axis=1), 1e-300), 1.0)[:, None] * DQ
        p_start = ((kind == SIBLINGS) | (kind == PARENT_SECOND))[:, None]
        q_start = ((kind == SIBLINGS) | (kind == PARENT_FIRST))[:, None]
        P0, P1 = np.where(p_start, P0 + wp, P0), np.where((kind == PARENT_FIRST)[:, None], P1 - wp, P1)
        Q0, Q1 = np.where(q_start, Q0 + wq, Q0), np.where((kind == PARENT_SECOND)[:, None], Q1 - wq, Q1)
    return rp + rq - segment_distance(P0, P1, Q0, Q1)


def _pair_kind(parent: np.ndarray, I: np.ndarray, J: np.ndarray) -> np.ndarray:
    """(m,) how branches ``I`` and ``J`` meet (:data:`SIBLINGS`, ...); root branches of one tree are siblings (one foot)."""
    kind = np.where(parent[I] == parent[J], SIBLINGS, APART)
    kind = np.where(parent[J] == I, PARENT_FIRST, kind)
    return np.where(parent[I] == J, PARENT_SECOND, kind)


def _penetration(S: np.ndarray, E: np.ndarray, R: np.ndarray, parent: np.ndarray, I: np.ndarray, J: np.ndarray) -> np.ndarray:
    """(m,) depth (m) by which capsules ``I`` and ``J`` overlap (negative: the gap), trimmed at joints."""
    if not len(I):
        return np.zeros(0)
    return _capsule_depth(S[I], E[I], R[I], S[J], E[J], R[J], _pair_kind(parent, I, J))


def branch_intersections(tree: Element) -> tuple[list[tuple[str, str]], np.ndarray]:
    """Every pair of intersecting branches of ``tree`` and how deep they overlap (thesis 3.4.4.2).

    Parameters
    ----------
    tree : Element
        A ``tree`` (or a root ``branch``); its branches are capsules (start, end, radius).

    Returns
    -------
    pairs : list of (str, str)
        Ids of the branches of each intersecting pair (never a branch and its parent; siblings
        are compared beyond ``SIBLING_TRIM (r_i + r_j)`` of the start they share).
    depth : (m,) float array
        Penetration depth ``r_i + r_j - dist(axis_i, axis_j) > 0`` of each pair (m).

    Examples
    --------
    >>> pairs, depth = branch_intersections(grammar_tree(seed=1, depth=3))
    >>> pairs, depth.size
    ([], 0)
    """
    tab = _Table([tree])
    if len(tab) < 2:
        return [], np.zeros(0)
    I, J = _near_pairs(tab, tab.S, tab.E, tab.R)
    pen = _penetration(tab.S, tab.E, tab.R, tab.parent, I, J)
    bad = np.flatnonzero(pen > 0)
    return [(tab.els[I[k]].id, tab.els[J[k]].id) for k in bad.tolist()], pen[bad]


@dataclass(frozen=True, eq=False, repr=False)
class _Faded(Deformation):
    """``x -> x + t + lam (d(x) - x - t)``: the edit ``d`` faded toward the translation ``t``.

    ``t`` is what ``d`` does to the start of the branch it is sent to, so every ``lam`` keeps
    that branch attached; ``lam = 1`` is ``d``, ``lam = 0`` the rigid follow. It is how the
    no-intersection rule clamps an edit that cannot be applied in full (3.4.4.2).
    """

    kind: ClassVar[str] = "clamped"
    geometric: ClassVar[bool] = True
    base: Deformation = field(default_factory=lambda: Translate([0.0, 0.0, 0.0]))
    shift: np.ndarray = field(default_factory=lambda: np.zeros(3))
    lam: float = 1.0

    def __call__(self, points: np.ndarray) -> np.ndarray:
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return P + self.shift + self.lam * (self.base(P) - P - self.shift)

    def support(self):
        return self.base.support() if not np.any(self.shift) else None

    def __repr__(self) -> str:
        return f"_Faded({self.base!r}, lam={self.lam:.4g})"


@dataclass(frozen=True, eq=False, repr=False)
class _Frames(Deformation):
    """One affine map per branch of a batch (aligned): ``M`` (k, 4, 4), row ``i`` for branch ``i``.

    What the no-intersection rule sends to anchored branches: ``M = T R S`` takes each one's
    ``[p_start, p_end]`` to ``[new start, p_end]`` (its end stays, Eq. 3.13's form of B).
    """

    kind: ClassVar[str] = "frames"
    geometric: ClassVar[bool] = True
    M: np.ndarray = field(default_factory=lambda: np.eye(4)[None])

    def __call__(self, points: np.ndarray) -> np.ndarray:
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.einsum("kij,kj->ki", self.M[:, :3, :3], P) + self.M[:, :3, 3]

    def aligned(self) -> int | None:
        return len(self.M)

    def row(self, i: int) -> "_Frames":
        return _Frames(self.M[i : i + 1])

    def take(self, index: np.ndarray) -> "_Frames":
        return _Frames(self.M[np.asarray(index)])

    def __repr__(self) -> str:
        return f"_Frames({len(self.M)} branches)"


def _is_scale(d: Deformation) -> bool:
    return d.kind == "scale" or (isinstance(d, _Faded) and d.base.kind == "scale")


#: numerical slack (m) of the intersection guard: a pair must get this much deeper to count
PENETRATION_EPS = 1e-9
#: most halvings of the edit tried when even the edited branch cannot move in full (clamping)
CLAMP_STEPS = 6
#: rounds of "hold back one branch of each new intersection" before the edit is clamped
MAX_STIFFEN = 12
_PLAN = "tree.no_intersection"


#: motions of a branch below the edited ones: takes d / follows its parent's end rigidly (its
#: subtree with it) / is anchored (its start follows, its end and its subtree stay)
FREE, RIGID, ANCHORED = 0, 1, 2
#: an anchored branch may not get shorter than this fraction of its length
MIN_ANCHORED = 0.25


class _Plan:
    """How the no-intersection rule moves the branches below the edited ones (3.4.4.2).

    ``scope``: ids of the elements it covers; ``held``: id -> (mode, (3,) start displacement)
    of each branch that does not take d (:data:`RIGID` or :data:`ANCHORED`, its subtree with it);
    ``lam``: how much of the edit the top branches get (1 = all, see :class:`_Faded`); ``shift``
    (k, 3): the tops' start displacements; ``S1``, ``E1`` (n, 3): the planned endpoints of every
    row of ``table``.
    """

    __slots__ = ("scope", "held", "lam", "shift", "table", "S1", "E1")

    def __init__(self, scope, held, lam, shift, table, S1, E1):
        self.scope, self.held, self.lam, self.shift = scope, held, lam, shift
        self.table, self.S1, self.E1 = table, S1, E1


def _plan_motions(
    tops: Sequence[Element], d: Deformation, exclude: set | frozenset = frozenset(), reseeded: dict | None = None, born: dict | None = None
) -> _Plan:
    """Decide how each branch below ``tops`` moves so that no two branches newly intersect (3.4.4.2).

    The thesis's rule propagates the deformation "down the hierarchy only if it does not
    generate intersections between the sub-branches". Every branch of the tree is tested, not
    only siblings: all branches under ``tops`` first take ``d``. For each pair of branches
    (anywhere in the tree) that the current motions make intersect, or intersect deeper, one
    branch is held back: the one still taking ``d`` (else the moving one, else the deeper). A
    held-back branch is *anchored*: its start follows its parent's end (attachment), its end and
    its subtree stay where they are (Eq. 3.13's form of B, fixing ``p_end``); when that would
    leave it shorter than ``MIN_ANCHORED`` of its length, or it is persistent, it follows its
    parent rigidly with its subtree instead (the hierarchical translation of 3.4.2.3). A branch
    already held back that still intersects passes the holding to its parent, and so on up. The
    pairs found bad are settled first (only they are re-tested), then every pair whose motion
    changed is tested again. When the holding reaches a top (the edited branch, or the trunk of a
    global edit), the edit itself is faded (:class:`_Faded`) by bisection to the largest fraction
    that intersects nothing new: a drag into another branch stops short of it.

    The branches of the neighbouring trees of a forest are static obstacles (:func:`_obstacles`;
    ``exclude``: ids of trees this edit merges away): a branch pushed into a neighbour's is held
    back the same way, and a drag of the edited branch into a neighbour stops short of it.

    Returns a :class:`_Plan`: the rules then only read it (:func:`_guarded_children`).
    """
    tab = _Table(_containers(tops))
    obstacles = _obstacles(_containers(tops), tab, d, exclude, reseeded, born)
    if obstacles is not None:
        tab = tab.with_obstacles(*obstacles)
    n = len(tab)
    idx = tab.index
    T = np.array([idx[id(t)] for t in tops], dtype=np.int64)
    ends = [tab.end(int(t)) for t in T]
    in_scope = np.zeros(n, dtype=bool)
    top_of = np.full(n, -1, dtype=np.int64)
    for k in range(len(T)):
        in_scope[T[k] : ends[k]] = True
        top_of[T[k] : ends[k]] = k
    sc = np.flatnonzero(in_scope)
    S0, E0, R, par, dep = tab.S, tab.E, tab.R, tab.parent, tab.depth
    DS, DE = d(S0[sc]), d(E0[sc])
    tt = DS[np.searchsorted(sc, T)] - S0[T]  # (k, 3): what d does to each top's start
    tsc = tt[top_of[sc]]
    is_top = np.zeros(n, dtype=bool)
    is_top[T] = True
    pers = np.zeros(n, dtype=bool)
    pers[sc] = [tab.els[i].persistent for i in sc.tolist()]
    L0 = np.linalg.norm(E0 - S0, axis=1)

    def state(mode: np.ndarray, lam: float):
        S1, E1 = S0.copy(), E0.copy()
        if lam == 1.0:
            S1[sc], E1[sc] = DS, DE  # bit-identical to what the rules compute with d
        else:
            S1[sc] = S0[sc] + tsc + lam * (DS - S0[sc] - tsc)  # as _Faded computes it
            E1[sc] = E0[sc] + tsc + lam * (DE - E0[sc] - tsc)
        rr = np.full(n, -1, dtype=np.int64)
        covered = -1
        for r in np.flatnonzero(mode).tolist():  # topmost held roots; subtrees are index ranges
            if r < covered:
                continue
            covered = tab.end(r)
            rr[r:covered] = r
            t = S1[r] - S0[r]
            if mode[r] == RIGID:
                S1[r:covered] = S0[r:covered] + t
                E1[r:covered] = E0[r:covered] + t
            else:
                S1[r:covered], E1[r:covered] = S0[r:covered], E0[r:covered]
                S1[r] = S0[r] + t
        return S1, E1, rr

    def anchorable(i: int, S1: np.ndarray) -> bool:
        # anchoring keeps the end and moves the start as the parent's end: not too short, not persistent
        return not pers[i] and bool(np.linalg.norm(E0[i] - S1[i]) >= MIN_ANCHORED * L0[i])

    # Broad phase once: a branch that takes d (or a fraction of it) or is anchored stays inside
    # the box of its endpoints before, after d and after the rigid follow of its top, so pairs
    # of those boxes hold every pair any round can make; only rigid followers need a new search.
    Pall = np.stack([S0[sc], E0[sc], DS, DE, S0[sc] + tsc, E0[sc] + tsc])
    lo = np.minimum(S0, E0) - R[:, None]
    hi = np.maximum(S0, E0) + R[:, None]
    lo[sc] = Pall.min(axis=0) - R[sc, None]
    hi[sc] = Pall.max(axis=0) + R[sc, None]
    moves = in_scope.copy()
    moves[sc] = np.any(DS != S0[sc], axis=1) | np.any(DE != E0[sc], axis=1) | np.any(tsc != 0.0, axis=1)
    CI, CJ = _boxes_near(tab, lo, hi, moves)
    CP0 = np.maximum(_penetration(S0, E0, R, par, CI, CJ), 0.0)

    def hold(a: np.ndarray, b: np.ndarray, mode: np.ndarray, S1: np.ndarray, E1: np.ndarray, rr: np.ndarray) -> bool:
        """Hold back one branch of each bad pair ``(a, b)`` (changes ``mode``); False: fade the edit."""
        moved = in_scope & (np.any(S1 != S0, axis=1) | np.any(E1 != E0, axis=1))
        # victim: a moving branch that still takes d, else the moving one, else the deeper
        free_a = moved[a] & (rr[a] < 0) & ~is_top[a]
        free_b = moved[b] & (rr[b] < 0) & ~is_top[b]
        deeper_a = (dep[a] > dep[b]) | ((dep[a] == dep[b]) & (np.linalg.norm(E1[a] - E0[a], axis=1) >= np.linalg.norm(E1[b] - E0[b], axis=1)))
        pick_a = np.where(free_a != free_b, free_a, np.where(moved[a] != moved[b], moved[a], deeper_a))
        for v in np.unique(np.where(pick_a, a, b)).tolist():
            r = int(rr[v])
            if r < 0 and is_top[v]:
                return False  # the edited branch itself: fade the edit
            if r < 0 and np.any(E1[v] != E0[v]):  # takes d: hold it back
                mode[v] = ANCHORED if anchorable(v, S1) else RIGID
                continue
            if r >= 0 and mode[r] == RIGID and not is_top[r] and anchorable(r, S1):
                mode[r] = ANCHORED
                continue
            r = v if r < 0 else r  # held already (or only its start moves): hold its parent back
            p = int(par[r])
            if is_top[r] or p < 0 or is_top[p] or not in_scope[p]:
                return False  # the holding reached the edited branches: fade the edit
            if mode[p] == FREE:
                mode[p] = ANCHORED if anchorable(p, S1) else RIGID
        return True

    def attempt(lam: float):
        mode = np.where(pers, RIGID, FREE).astype(np.int8)
        S1, E1, rr = state(mode, lam)
        active = in_scope & (np.any(S1 != S0, axis=1) | np.any(E1 != E0, axis=1))  # pairs to (re)test
        for _ in range(MAX_STIFFEN):
            sel = np.flatnonzero(active[CI] | active[CJ])
            I, J, P0 = CI[sel], CJ[sel], CP0[sel]
            follow = active & (rr >= 0) & (mode[np.maximum(rr, 0)] == RIGID)
            if follow.any():  # rigid followers leave their boxes: search their pairs again
                FI, FJ = _near_pairs(tab, S1, E1, R, follow)
                I, J = np.r_[I, FI], np.r_[J, FJ]
                P0 = np.r_[P0, np.maximum(_penetration(S0, E0, R, par, FI, FJ), 0.0)]
            same = (rr[I] >= 0) & (rr[I] == rr[J]) & (mode[np.maximum(rr[I], 0)] == RIGID)  # unchanged inside
            I, J, P0 = I[~same], J[~same], P0[~same]
            bad = _penetration(S1, E1, R, par, I, J) > P0 + PENETRATION_EPS
            if not bad.any():
                return S1, E1, rr, mode
            a, b, p0 = I[bad], J[bad], P0[bad]
            Sr, Er = S1, E1
            for _ in range(MAX_STIFFEN):  # settle these pairs first (cheap: only they are tested)
                if not hold(a, b, mode, S1, E1, rr):
                    return None
                S1, E1, rr = state(mode, lam)
                still = _penetration(S1, E1, R, par, a, b) > p0 + PENETRATION_EPS
                if not still.any():
                    break
                a, b, p0 = a[still], b[still], p0[still]
            active = np.any(S1 != Sr, axis=1) | np.any(E1 != Er, axis=1)
            active[a] = active[b] = True  # pairs left as they were are tested again
        return None

    lam = 1.0
    got = attempt(1.0)
    if got is None:
        # fade the edit by bisection, down to a motion step of half the thinnest branch moved
        reach = float(np.max(np.linalg.norm(np.r_[DS - S0[sc] - tsc, DE - E0[sc] - tsc], axis=1)))
        tol = 0.5 * float(R[sc].min())
        safe, fails, best = 0.0, 1.0, None
        for _ in range(CLAMP_STEPS):
            if (fails - safe) * reach <= tol:
                break
            mid = 0.5 * (safe + fails)
            res = attempt(mid)
            if res is None:
                fails = mid
            else:
                safe, best = mid, res
        if best is None:  # lam = 0: the tops only follow their starts rigidly, as their subtrees do
            m0 = np.where(pers, RIGID, FREE).astype(np.int8)
            S1, E1, rr = state(m0, 0.0)
            best = (S1, E1, rr, m0)
        lam, got = safe, best
    S1, E1, rr, mode = got
    roots = np.flatnonzero((mode > 0) & (rr == np.arange(n)) & ~is_top)
    els = tab.els
    held = {id(els[i]): (int(mode[i]), S1[i] - S0[i]) for i in roots.tolist()}
    return _Plan({id(els[i]) for i in sc.tolist()}, held, lam, tt, tab, S1, E1)


#: ctx.memo key: ids of the trees an edit merges away (they are no obstacle to the trees it bends)
MERGED = "forest.merged"
#: ctx.memo key: {id(tree): seed} of lightweight trees the edit gives a new crown (obstacles read the new one)
RESEEDED = "forest.reseeded"
#: ctx.memo key: {id(forest): [trees]} the edit inserts into a forest (obstacles before they are inserted)
BORN = "forest.born"


def neighbour_obstacles(
    tree: Element,
    exclude: set | frozenset = frozenset(),
    box: tuple[np.ndarray, np.ndarray] | None = None,
    reseeded: dict | None = None,
    born: dict | None = None,
):
    """The branches of the trees around ``tree`` in its forest as capsules ``(S, E, R)``, or None (not in a forest).

    Trees are pre-selected on their feet (within their reach bound of ``box``, default the tree's
    own reach around its foot), lightweight ones read as their templates
    (:mod:`smartshapes.grammars.library.crowns`); ``exclude`` holds ids of trees to leave out.
    """
    from smartshapes.grammars.library.crowns import crown_reach, tree_capsules

    f = tree._parent  # noqa: SLF001
    if f is None or f.type != "forest":
        return None
    others = [t for t in f._children if t.type == "tree" and t is not tree and id(t) not in exclude]  # noqa: SLF001
    others += list((born or {}).get(id(f), ()))  # trees this edit is about to insert
    if not others:
        return None
    if box is None:
        o = np.asarray(tree.params["origin"], dtype=np.float64)
        r = float(crown_reach([tree])[0])
        box = (o - r, o + r)
    lo, hi = np.asarray(box[0], dtype=np.float64), np.asarray(box[1], dtype=np.float64)
    O = np.array([t.params["origin"] for t in others], dtype=np.float64)
    h = np.array([float(t.params.get("height", 4.0)) for t in others])
    pad = 1.1 * h + 1.0
    near = np.flatnonzero(np.all((O[:, :2] >= lo[None, :2] - pad[:, None]) & (O[:, :2] <= hi[None, :2] + pad[:, None]), axis=1))
    if not near.size:
        return None
    pick = [others[i] for i in near.tolist()]
    if reseeded:
        pick = [Element("tree", {**t.params, "seed": reseeded[id(t)]}, id=t.id) if id(t) in reseeded else t for t in pick]
    S, E, R, _ = tree_capsules(pick)
    inside = np.all((np.minimum(S, E) - R[:, None] <= hi) & (np.maximum(S, E) + R[:, None] >= lo), axis=1)
    return (S[inside], E[inside], R[inside]) if inside.any() else None


def _obstacles(containers: Sequence[Element], tab: _Table, d: Deformation, exclude, reseeded=None, born=None) -> tuple | None:
    """Neighbouring trees' branches that the motion of ``containers``' branches under ``d`` can reach (static obstacles)."""
    if len(containers) != 1 or containers[0].type != "tree":
        return None
    c = containers[0]
    if len(tab) == 0:
        return None
    P = np.vstack([tab.S, tab.E])
    Q = np.vstack([P, d(P)])
    lo, hi = Q.min(axis=0) - tab.R.max(), Q.max(axis=0) + tab.R.max()
    given = c.params.get("neighbours")  # a template being grown: its tree's neighbours, found by tree.instantiate
    if given is not None:
        S, E, R = given
        inside = np.all((np.minimum(S, E) - R[:, None] <= hi) & (np.maximum(S, E) + R[:, None] >= lo), axis=1)
        return (S[inside], E[inside], R[inside]) if inside.any() else None
    return neighbour_obstacles(c, exclude, (lo, hi), reseeded, born)


def _register_plan(ctx: Context, plan: _Plan) -> None:
    ctx.memo.setdefault(_PLAN, []).append(plan)  # several when one edit reaches several trees


def _planned(ctx: Context, e: Element) -> _Plan | None:
    """The plan covering ``e`` in this interpretation, if any."""
    for plan in ctx.memo.get(_PLAN, ()):
        if id(e) in plan.scope:
            return plan
    return None


def _grown_radii(tab: _Table, edited: np.ndarray, R1: np.ndarray) -> np.ndarray:
    """(n,) radii: ``R1`` where it grows no branch into another, else less (3.4.4.2).

    A pair the growth would make intersect (or intersect deeper) first shares its gap in
    proportion to the radii (``r_i = max(r_i, d_ij r_i / (r_i + r_j))``); if that is still too
    much (the joint trimming grows with the radii), both keep their old radii.
    """
    R0 = tab.R
    R = np.where(edited, R1, R0)
    grow = edited & (R > R0)
    if not grow.any():
        return R
    I, J = _near_pairs(tab, tab.S, tab.E, np.maximum(R0, R), grow)
    if not len(I):
        return R
    P0 = np.maximum(_penetration(tab.S, tab.E, R0, tab.parent, I, J), 0.0)
    for step in range(3):
        bad = _penetration(tab.S, tab.E, R, tab.parent, I, J) > P0 + PENETRATION_EPS
        if not bad.any():
            return R
        a, b = I[bad], J[bad]
        if step == 0:
            gap = R0[a] + R0[b] - _penetration(tab.S, tab.E, R0, tab.parent, a, b)  # axis distance (trimmed)
            share = np.where(gap > R0[a] + R0[b], gap / (R0[a] + R0[b]), 1.0)
            caps = np.full(len(R), np.inf)
            np.minimum.at(caps, a, R0[a] * share)
            np.minimum.at(caps, b, R0[b] * share)
            R = np.where(grow, np.minimum(R, np.maximum(R0, caps)), R)
        else:
            R[a] = np.where(grow[a], R0[a], R[a])
            R[b] = np.where(grow[b], R0[b], R[b])
    return R


# --- appliers (terminal symbols) ---------------------------------------------------------------
def _apply_branch_geometric(elements: list[Element], d: Deformation) -> None:
    """``D_internal`` of branches: ``p_start <- d(p_start)``, ``p_end <- d(p_end)``; meshes by ``M = T R S``."""
    S, E = _endpoints(elements)
    S2, E2 = d(S), d(E)
    L2 = _check_lengths(elements, S2, E2)
    has_mesh = [i for i, e in enumerate(elements) if "vertices" in e.params]
    if has_mesh:
        idx = np.array(has_mesh)
        M = branch_frames_matrix(S[idx], E[idx], S2[idx], E2[idx])  # M = T x R x S (3.4.2.3)
        for j, i in enumerate(has_mesh):
            V = np.asarray(elements[i].params["vertices"], dtype=np.float64)
            elements[i].params["vertices"] = V @ M[j, :3, :3].T + M[j, :3, 3]
    rescale = _is_scale(d)
    if rescale:
        L = np.linalg.norm(E - S, axis=1)
    for i, e in enumerate(elements):
        p = e.params
        p["start"] = S2[i]
        p["end"] = E2[i]
        if rescale and "rest_length" in p:
            p["rest_length"] = float(p["rest_length"]) * float(L2[i] / L[i])


def _set_endpoints(S: np.ndarray, E: np.ndarray, S2: np.ndarray, E2: np.ndarray, L2: np.ndarray, rescale: bool):
    """``D_internal`` with the deformed endpoints already computed by the rule (same result as the applier)."""

    def apply(elements: list[Element], d: Deformation) -> None:
        mesh = [i for i, e in enumerate(elements) if "vertices" in e.params]
        if mesh:
            idx = np.array(mesh)
            M = branch_frames_matrix(S[idx], E[idx], S2[idx], E2[idx])  # M = T x R x S (3.4.2.3)
            for j, i in enumerate(mesh):
                V = np.asarray(elements[i].params["vertices"], dtype=np.float64)
                elements[i].params["vertices"] = V @ M[j, :3, :3].T + M[j, :3, 3]
        L = np.linalg.norm(E - S, axis=1) if rescale else None
        for i, e in enumerate(elements):
            p = e.params
            p["start"] = S2[i]
            p["end"] = E2[i]
            if rescale and "rest_length" in p:
                p["rest_length"] = float(p["rest_length"]) * float(L2[i] / L[i])

    return apply


def _apply_tree_geometric(elements: list[Element], d: Deformation) -> None:
    """``D_internal`` of a tree: its origin (foot of the trunk) follows ``d``."""
    O = d(gather(elements, "origin"))
    for i, e in enumerate(elements):
        e.params["origin"] = O[i]


def _apply_radius(elements: list[Element], d: RadiusChange) -> None:
    """Radii scaled by the brush at each branch's midpoint, then kept below the parent's (top-down).

    A branch never grows into another one (3.4.4.2): growth is capped by :func:`_grown_radii`.
    """
    S, E = _endpoints(elements)
    f = d.factor(0.5 * (S + E))
    R0 = gather_scalar(elements, "radius")
    R1 = np.maximum(MIN_RADIUS, R0 * f)
    if np.any(R1 > R0):
        tab = _Table(_containers(elements))
        rows = np.array([tab.index[id(e)] for e in elements], dtype=np.int64)
        edited = np.zeros(len(tab), dtype=bool)
        edited[rows] = True
        Rn = tab.R.copy()
        Rn[rows] = R1
        R1 = _grown_radii(tab, edited, Rn)[rows]
    for i, e in enumerate(elements):
        r = float(R1[i])
        p = e.parent
        if p is not None and p.type == "branch":
            r = min(r, float(p.params["radius"]))
        e.params["radius"] = r


def _apply_split(elements: list[Element], d: Split) -> None:
    """Split elongated branches into ``ceil(L / rest)`` consecutive pieces and sprout at each junction.

    A sprout that would intersect another branch of its tree is not grown (3.4.4.2).
    """
    ids_of: dict[int, set[str]] = {}
    sprouts: list[Element] = []
    for e in elements:
        root = e.root
        ids = ids_of.get(id(root))
        if ids is None:
            ids = ids_of[id(root)] = {x.id for x in root.preorder()}
        sprouts += _split_branch(e, ids, d.data.get("ratio", SPLIT_RATIO))
    if sprouts:
        _drop_crossing_sprouts(sprouts)


def _drop_crossing_sprouts(sprouts: list[Element]) -> None:
    """Detach every sprout whose branches intersect another branch (or another sprout) of its tree, or a neighbouring tree's."""
    cs = _containers(sprouts)
    tab = _Table(cs)
    if len(cs) == 1 and cs[0].type == "tree":
        obs = cs[0].params.get("neighbours")
        if obs is None:
            lo, hi = np.minimum(tab.S, tab.E).min(axis=0) - tab.R.max(), np.maximum(tab.S, tab.E).max(axis=0) + tab.R.max()
            obs = neighbour_obstacles(cs[0], box=(lo, hi))
        if obs is not None and len(obs[2]):
            tab = tab.with_obstacles(*obs)
    owner = np.full(len(tab), -1, dtype=np.int64)
    for k, sp in enumerate(sprouts):
        r = tab.index[id(sp)]
        owner[r : tab.end(r)] = k
    I, J = _near_pairs(tab, tab.S, tab.E, tab.R, owner >= 0)
    bad = _penetration(tab.S, tab.E, tab.R, tab.parent, I, J) > PENETRATION_EPS
    dropped: set[int] = set()
    for oi, oj in zip(owner[I[bad]].tolist(), owner[J[bad]].tolist()):
        if oi in dropped or oj in dropped:
            continue
        dropped.add(oj if oj >= 0 else oi)  # of two sprouts, the later one goes
    for k in sorted(dropped):
        sprouts[k].detach()


def _fresh(ids: set[str], base: str) -> str:
    if base not in ids:
        ids.add(base)
        return base
    k = 2
    while f"{base}{k}" in ids:
        k += 1
    ids.add(f"{base}{k}")
    return f"{base}{k}"


def _sprout(at: np.ndarray, axis: np.ndarray, *, seed: int, length: float, radius: float, prefix: str) -> Element:
    """A local L-system (thesis 3.4.4.2) grown at ``at``, leaning away from ``axis``: its first branch."""
    word = [("/", (float(seed % 360),)), ("&", (50.0,))] + derive(
        seed=seed, depth=1, branching=2, trunk_length=length, trunk_radius=radius, length_ratio=0.7, radius_ratio=0.6, spread_deg=30.0
    )
    local = interpret(word, origin=np.zeros(3), tropism=0.0, id_prefix=prefix)
    R = rot([0.0, 0.0, 1.0], axis)[:3, :3]
    first = local.children[0]
    first.detach()
    for b in first.preorder():
        b.params["start"] = b.params["start"] @ R.T + at
        b.params["end"] = b.params["end"] @ R.T + at
        b.params["rest_length"] = float(np.linalg.norm(b.params["end"] - b.params["start"]))
    return first


def _split_branch(e: Element, ids: set[str], ratio: float) -> list[Element]:
    """Split ``e`` in place when longer than ``ratio`` rest lengths; returns the sprouts it grew."""
    s = np.asarray(e.params["start"], dtype=np.float64)
    t = np.asarray(e.params["end"], dtype=np.float64)
    L = float(np.linalg.norm(t - s))
    rest = float(e.params.get("rest_length", L))
    if L <= ratio * rest:
        return []
    r = float(e.params["radius"])
    # every piece at least as long as the joint zone of the intersection test (SIBLING_TRIM times
    # the radii at its joints), so that splitting never makes two branches newly intersect
    p = e._parent  # noqa: SLF001
    near = [c for c in e._children] + ([p] + [c for c in p._children] if p is not None and p.type == "branch" else [])  # noqa: SLF001
    r_big = max([r] + [float(x.params["radius"]) for x in near if x.type == "branch"])
    # (but never longer than ``ratio`` rest lengths: branch.not_elongated comes first)
    m = max(2, math.ceil(L / (ratio * rest) - 1e-12), min(math.ceil(L / rest - 1e-12), int(L // (SIBLING_TRIM * (r + r_big)))))
    kids = list(e.children)
    for c in kids:
        c.detach()
    pts = s + (np.arange(m + 1)[:, None] / m) * (t - s)
    pts[m] = t  # the last end stays bit-identical to where the children start
    axis = (t - s) / L
    e.params["end"] = pts[1]
    e.params.pop("vertices", None)
    prev = e
    grown: list[Element] = []
    for k in range(1, m):
        part = Element("branch", {"start": pts[k].copy(), "end": pts[k + 1].copy(), "radius": r, "rest_length": rest}, id=_fresh(ids, f"{e.id}.p{k}"))
        prev.add_child(part)
        seed = zlib.crc32(f"{e.id}/{k}/{len(ids)}".encode())
        sprout = _sprout(prev.params["end"], axis, seed=seed, length=0.5 * rest, radius=0.6 * r, prefix=_fresh(ids, f"{e.id}.g{k}"))
        for b in sprout.preorder():
            b.id = _fresh(ids, b.id)
        sprout.params["start"] = prev.params["end"].copy()
        prev.add_child(sprout)
        grown.append(sprout)
        prev = part
    for c in kids:
        prev.add_child(c)
    return grown


_AXIS_T = np.linspace(0.0, 1.0, 5)[:, None]


def _axis_samples(e: Element) -> np.ndarray:
    """Five points along a branch's axis: where a bent (naive) branch and a straight one differ."""
    s = np.asarray(e.params["start"], dtype=np.float64)
    t = np.asarray(e.params["end"], dtype=np.float64)
    return s + _AXIS_T * (t - s)


# --- rules ---------------------------------------------------------------------------------------
def _is_lightweight(e: Element) -> bool:
    return e.type == "tree" and not any(c.type == "branch" for c in e._children)  # noqa: SLF001


def _persistent_split(sym: Symbol) -> tuple[list[int], list[int]]:
    keep, pers = [], []
    for i, e in enumerate(sym.elements):
        (pers if e.persistent else keep).append(i)
    return keep, pers


def _sub(sym: Symbol, idx: list[int]) -> tuple[tuple[Element, ...], Deformation]:
    els = tuple(sym.elements[i] for i in idx)
    d = sym.deformation
    if d.aligned() is not None:
        d = d.take(np.asarray(idx))  # type: ignore[attr-defined]
    return els, d


def _rigid_follow_batch(elements: Sequence[Element], d: Deformation, anchor: str) -> Translate:
    A = gather(elements, anchor)
    return Translate(d(A) - A)


def _bend_emitter(sym: Symbol, what: str) -> Symbol:
    """``(S, B, e)``: the emitter S (the edited branch or trunk) bends by B, which keeps its start and takes its end where d does (Eqs. 3.14, 3.15)."""
    e = sym.emitter
    assert e is not None
    s, t = (np.asarray(e.params[k], dtype=np.float64) for k in ("start", "end"))
    B = bend_matrix(s, t, sym.deformation(t[None])[0], what=f"{what} {e.id}")
    return Symbol((e,), Affine(B), (sym.element,), Relation.PARENT)


def _down(sym: Symbol, ctx: Context, guard: bool) -> list:
    """``(e, d, e) ⊕ (c, d, e)`` for the branches of ``sym``; persistent ones follow rigidly (3.4.3.5).

    With ``guard`` and a motion plan of the tree, the children read the plan (held-back branches,
    :func:`_guarded_children`); otherwise they all get d.
    """
    keep, pers = _persistent_split(sym)
    out: list = []
    if pers:
        els, d = _sub(sym, pers)
        t = _rigid_follow_batch(els, d, "start")
        out.append(ctx.to_self(els, t))
        out += ctx.down(els, t)
    if not keep:
        return out
    els, d = _sub(sym, keep) if pers else (sym.elements, sym.deformation)
    me = ctx.to_self(els, d)
    if sym.data is not None and not pers:
        me.data = sym.data  # the parent level already deformed these endpoints
    out.append(me)
    if guard and d.aligned() is None and _planned(ctx, els[0]) is not None:
        out += _guarded_children(els, d, ctx)
    else:
        out += ctx.down(els, d)
    return out


# --- rules ------------------------------------------------------------------------------------
def _when_tree_persistent(s: Symbol) -> bool:
    return any(e.persistent for e in s.elements) and s.relation is Relation.PARENT


def tree_persistent(sym: Symbol, ctx: Context) -> list:
    """A persistent tree reached from above keeps its shape: it only follows its origin rigidly (3.4.3.5)."""
    keep, pers = _persistent_split(sym)
    out: list = []
    if keep:
        els, d = _sub(sym, keep)
        out.append(Symbol(els, d, tuple(e.parent for e in els), Relation.PARENT))
    els, d = _sub(sym, pers)
    t = _rigid_follow_batch(els, d, "origin")
    out.append(ctx.internal(els, t))
    out += ctx.down(els, t)
    return out


def _when_tree_instantiate(s: Symbol) -> bool:
    return (
        not s.deformation.is_rigid() and any(_is_lightweight(e) for e in s.elements) and (s.relation is Relation.PARENT or s.element.parent is None)
    )


def tree_instantiate(sym: Symbol, ctx: Context) -> list:
    """A lightweight tree that is bent grows its branches (its template), interpreted by this grammar."""
    from smartshapes.grammars.interpreter import apply_terminals, interpret as _interpret

    out: list = []
    light = [i for i, e in enumerate(sym.elements) if _is_lightweight(e)]
    rest = [i for i in range(len(sym.elements)) if i not in set(light)]
    if rest:
        els, d = _sub(sym, rest)
        out.append(Symbol(els, d, tuple(e.parent for e in els), sym.relation))
    for i in light:
        e = sym.elements[i]
        d = sym.deformation.row(i)
        template = tree_template(e)
        P = np.array([b.params[k] for b in template.descendants() if b.type == "branch" for k in ("start", "end")])
        Q = np.vstack([P, d(P)])
        got = neighbour_obstacles(
            e, ctx.memo.get(MERGED, frozenset()), (Q.min(axis=0) - 1.0, Q.max(axis=0) + 1.0), ctx.memo.get(RESEEDED), ctx.memo.get(BORN)
        )
        if got is not None:
            template.params["neighbours"] = got  # read by the no-intersection plan of the template's trunk
        it = _interpret(ctx.grammar, template, d, rules_off=ctx.off)
        apply_terminals(it.terminals)
        trunk = template.children[0]
        trunk.detach()
        out.append(ctx.internal((e,), d))
        out.append(ctx.terminal((e,), Insert([trunk]), _insert_children, phase=PHASE_TOPOLOGY))
    return out


def _when_tree_up(s: Symbol) -> bool:
    return s.element.parent is not None


def tree_up(sym: Symbol, ctx: Context) -> list:
    """A tree edited inside a distribution tells its parent (``D_up``, Eq. 3.11)."""
    return ctx.up(sym)


def tree_down(sym: Symbol, ctx: Context) -> list:
    """``(tree, d) -> (tree, d, tree) ⊕ (trunk, d, tree)``: the foot follows d, the trunk gets d (3.4.2.3)."""
    if sym.data is not None and "origin" in sym.data:
        O2 = sym.data["origin"]  # a distribution already placed the feet

        def apply(elements, d):
            for i, e in enumerate(elements):
                e.params["origin"] = O2[i]

        first = ctx.terminal(sym.elements, sym.deformation, apply)
    else:
        first = ctx.internal(sym.elements, sym.deformation)
    return [first, *ctx.down(sym.elements, sym.deformation)]


def tree_child(sym: Symbol, ctx: Context) -> list:
    """The trunk was edited locally: it keeps its foot on the origin and bends as d (Eq. 3.15)."""
    return [_bend_emitter(sym, "trunk")]


def branch_up(sym: Symbol, ctx: Context) -> list:
    """``R(branch, d, none): (e, d, S) -> (P(e), d, e)`` (3.4.3.4)."""
    return ctx.up(sym)


def branch_keep_attached(sym: Symbol, ctx: Context) -> list:
    """``R(branch, d, child): (e, d, S) -> (S, B, e)``: B keeps S's start on e's end (Eqs. 3.14, 3.15)."""
    return [_bend_emitter(sym, "branch")]


def branch_no_intersection(sym: Symbol, ctx: Context) -> list:
    """``(e, d, e) ⊕ (c, d, e)``, but no branch is pushed into another one of its tree (3.4.4.2).

    The first branches the edit reaches (the edited one, or the trunk) plan the whole
    propagation below them (:func:`_plan_motions`): a branch that ``d`` would push into any
    branch of the tree (not only a sibling) is held back (anchored, or following its parent
    rigidly, its subtree with it), and an edit that would push the edited branch itself into
    another is clamped to the largest safe part (:class:`_Faded`). Deeper symbols only read
    the plan. Whole trees moved rigidly (or by one translation each) need no plan.
    """
    if _planned(ctx, sym.element) is not None:
        return _down(sym, ctx, True)
    d = sym.deformation
    if d.aligned() is not None or (d.is_rigid() and all(_holds_whole_tree(e) for e in sym.elements)):
        return _down(sym, ctx, False)  # whole trees moved rigidly: nothing can newly intersect
    plan = _plan_motions(sym.elements, d, ctx.memo.get(MERGED, frozenset()), ctx.memo.get(RESEEDED), ctx.memo.get(BORN))
    _register_plan(ctx, plan)
    if plan.lam >= 1.0:
        return _down(sym, ctx, True)
    if plan.lam <= 0.0:
        return _down(Symbol(sym.elements, Translate(plan.shift), sym.emitters, Relation.PARENT), ctx, True)
    out: list = []
    for k, e in enumerate(sym.elements):
        faded = _Faded(d, plan.shift[k], plan.lam)
        out += _down(Symbol((e,), faded, (sym.emitters[k],), Relation.PARENT), ctx, True)
    return out


def branch_down(sym: Symbol, ctx: Context) -> list:
    """``R(branch, d, parent): (e, d, S) -> (e, d, e) ⊕_{c in C(e)} (c, d, e)`` (3.4.3.4)."""
    return _down(sym, ctx, False)


def branch_split(sym: Symbol, ctx: Context) -> list:
    """``D_internal``; branches the edit stretches past ``split_ratio`` rest lengths split and sprout (Fig. 3.34d)."""
    els = sym.elements
    d = sym.deformation
    if sym.data is not None:
        S, E, S2, E2 = sym.data["S"], sym.data["E"], sym.data["S2"], sym.data["E2"]
    else:
        S, E = _endpoints(els)
        S2, E2 = d(S), d(E)
    L2 = _check_lengths(els, S2, E2)
    rest = np.array([float(e.params.get("rest_length", 0.0)) or np.inf for e in els])
    ratio = float(ctx.option("split_ratio", SPLIT_RATIO))
    if sym.data is not None:
        out: list = [ctx.terminal(els, d, _set_endpoints(S, E, S2, E2, L2, _is_scale(d)))]
    else:
        out = [ctx.internal(els, d)]
    long = np.flatnonzero(L2 > ratio * rest)
    if long.size:
        out.append(ctx.terminal(tuple(els[i] for i in long), Split(2, {"ratio": ratio}), _apply_split, phase=PHASE_TOPOLOGY))
    return out


def branch_internal(sym: Symbol, ctx: Context) -> list:
    """``R(branch, d, self): D -> D_internal`` (3.4.3.3): the branch stays a cylinder (M = T R S)."""
    S, E = _endpoints(sym.elements)
    _check_lengths(sym.elements, sym.deformation(S), sym.deformation(E))
    return [ctx.internal(sym.elements, sym.deformation)]


def sculpt_as_radius(sym: Symbol, ctx: Context) -> list:
    """A sculpt becomes a radius brush: radii grow by ``1 + delta_z / R`` at the brush centre (drag up thickens)."""
    sc = sym.deformation
    assert isinstance(sc, Sculpt)
    amount = float(np.clip(sc.delta[2] / sc.radius, -0.9, 4.0))
    return [Symbol(sym.elements, RadiusChange(sc.center, sc.radius, amount), sym.emitters, sym.relation)]


def tree_radius_down(sym: Symbol, ctx: Context) -> list:
    """The brush reaches the trunk and, through it, every branch."""
    return ctx.down(sym.elements, sym.deformation)


def tree_radius_child(sym: Symbol, ctx: Context) -> list:
    """A trunk edited locally: its subtree is re-thinned from the trunk down."""
    return [Symbol((sym.emitter,), sym.deformation, (sym.element,), Relation.PARENT)]


def branch_radius_up(sym: Symbol, ctx: Context) -> list:
    """A branch edited locally asks its parent, which bounds its radius (``D_up``)."""
    return ctx.up(sym)


def branch_radius_child(sym: Symbol, ctx: Context) -> list:
    """The parent sends the brush back down to the edited child, which stays thinner than the parent."""
    return [Symbol((sym.emitter,), sym.deformation, (sym.element,), Relation.PARENT)]


def branch_radius_down(sym: Symbol, ctx: Context) -> list:
    """Radius scaled (self), then the brush goes on to the children, each kept thinner than its parent."""
    return [ctx.to_self(sym.elements, sym.deformation), *ctx.down(sym.elements, sym.deformation)]


def branch_radius_internal(sym: Symbol, ctx: Context) -> list:
    """``D_internal``: the new radius (clamped to the parent's, top-down)."""
    return [ctx.internal(sym.elements, sym.deformation)]


#: rules registered by :func:`install_tree_rules` (in this order)
TREE_RULES = (
    # tree (root)
    RuleSpec("tree.persistent", "tree", GEOM, ("none", "parent"), tree_persistent, priority=3, when=_when_tree_persistent),
    RuleSpec("tree.instantiate", "tree", GEOM, ("none", "parent"), tree_instantiate, priority=2, when=_when_tree_instantiate),
    RuleSpec("tree.up", "tree", GEOM, "none", tree_up, priority=1, when=_when_tree_up),
    RuleSpec("tree.down", "tree", GEOM, ("none", "parent"), tree_down),
    RuleSpec("tree.child", "tree", GEOM, "child", tree_child),
    # branches
    RuleSpec("branch.up", "branch", GEOM, "none", branch_up),
    RuleSpec("branch.keep_attached", "branch", GEOM, "child", branch_keep_attached),
    RuleSpec("branch.no_intersection", "branch", GEOM, "parent", branch_no_intersection, priority=1),
    RuleSpec("branch.down", "branch", GEOM, "parent", branch_down),
    RuleSpec("branch.split_elongated", "branch", GEOM, "self", branch_split, priority=1),
    RuleSpec("branch.internal", "branch", GEOM, "self", branch_internal),
    # sculpt read as a radius change (Fig. 3.35c)
    RuleSpec("tree.sculpt_as_radius", ("tree", "branch"), "sculpt", "none", sculpt_as_radius, priority=10, enabled=False),
    # radius brush
    RuleSpec("tree.radius_down", "tree", "radius", ("none", "parent"), tree_radius_down),
    RuleSpec("tree.radius_child", "tree", "radius", "child", tree_radius_child),
    RuleSpec("branch.radius_up", "branch", "radius", "none", branch_radius_up),
    RuleSpec("branch.radius_child", "branch", "radius", "child", branch_radius_child),
    RuleSpec("branch.radius_down", "branch", "radius", "parent", branch_radius_down),
    RuleSpec("branch.radius_internal", "branch", "radius", "self", branch_radius_internal),
)


def install_tree_rules(g: Grammar) -> Grammar:
    """Add the tree rules, appliers, types and checks to ``g`` (see the module docstring)."""
    g.declare(
        "tree",
        points=("origin",),
        colours=("foliage", "bark"),
        anchor=_tree_anchor,
        doc="a tree: origin (foot), bark and foliage colours; children: its trunk",
    )
    g.declare(
        "branch",
        points=("start", "end"),
        radius="radius",
        anchor=lambda e: np.asarray(e.params["end"], dtype=np.float64),
        samples=_axis_samples,
        doc="a cylinder from start to end with a radius and a rest length",
    )
    g.options.setdefault("split_ratio", SPLIT_RATIO)
    g.checks = g.checks.merge(TREE_GRAMMAR_CHECKS)
    g.internal("branch", GEOM)(_apply_branch_geometric)
    g.internal("tree", GEOM)(_apply_tree_geometric)
    g.internal("branch", "radius")(_apply_radius)

    g.add_rules(TREE_RULES)

    from smartshapes.grammars.library.colour import install_colour_rules

    install_colour_rules(g)
    g.naive("branch")(_naive_branch)
    g.naive("tree")(_naive_tree)
    return g


def _insert_children(elements: list[Element], d: Insert) -> None:
    for e in elements:
        for c in d.elements:
            e.add_child(c)


def _holds_whole_tree(e: Element) -> bool:
    """True when ``e`` is the only root branch of its tree (moving it rigidly moves the whole tree)."""
    p = e._parent  # noqa: SLF001
    return p is None or (p.type != "branch" and sum(c.type == "branch" for c in p._children) == 1)  # noqa: SLF001


def _guarded_children(parents: Sequence[Element], d: Deformation, ctx: Context) -> list[Symbol]:
    """Children of ``parents`` get d, except those the plan holds back (rigid follow, or anchored) (3.4.4.2)."""
    kids = [c for p in parents for c in p._children]  # noqa: SLF001
    if not kids:
        return []
    plan = _planned(ctx, kids[0])
    if plan is None or not all(c.type == "branch" for c in kids):
        return ctx.down(parents, d)
    tab = plan.table
    idx = tab.index
    rows = np.fromiter((idx[id(c)] for c in kids), dtype=np.int64, count=len(kids))
    held = plan.held
    stuck = [i for i, c in enumerate(kids) if id(c) in held] if held else []
    out: list = []
    if len(stuck) < len(kids):
        if stuck:
            free_idx = np.setdiff1d(np.arange(len(kids)), stuck)
            free = tuple(kids[i] for i in free_idx.tolist())
            fr = rows[free_idx]
        else:
            free, fr = tuple(kids), rows
        sym = Symbol(free, d, tuple(c._parent for c in free), Relation.PARENT)  # noqa: SLF001
        sym.data = {"S": tab.S[fr], "E": tab.E[fr], "S2": plan.S1[fr], "E2": plan.E1[fr]}
        out.append(sym)
    rigid = [i for i in stuck if held[id(kids[i])][0] == RIGID]
    if rigid:
        follow = tuple(kids[i] for i in rigid)
        t = Translate(np.array([held[id(c)][1] for c in follow]))
        out.append(Symbol(follow, t, tuple(c._parent for c in follow), Relation.PARENT))  # noqa: SLF001
    anchored = [i for i in stuck if held[id(kids[i])][0] == ANCHORED]
    if anchored:
        # their ends (where their own children start) stay; their starts follow the parent (Eq. 3.13)
        r = rows[anchored]
        S0, E0, S2, E2 = tab.S[r], tab.E[r], plan.S1[r], plan.E1[r]
        me = ctx.to_self(tuple(kids[i] for i in anchored), _Frames(branch_frames_matrix(S0, E0, S2, E2)))
        me.data = {"S": S0, "E": E0, "S2": S2, "E2": E2}
        out.append(me)
    return out


# --- naive deformation (thesis Fig. 3.4) ----------------------------------------------------------
def _naive_branch(elements: list[Element], d: Deformation) -> None:
    """Each branch's own cylinder mesh deformed vertex by vertex (no longer a cylinder under a sculpt)."""
    if d.geometric:
        S, E = _endpoints(elements)
        R = gather_scalar(elements, "radius")
        V = branch_vertices(S, E, R)
        for i, e in enumerate(elements):
            if "vertices" in e.params:
                V[i] = np.asarray(e.params["vertices"], dtype=np.float64).reshape(V[i].shape)
        flat = V.reshape(-1, 3)
        moved = d(flat).reshape(V.shape)
        S2, E2 = d(S), d(E)
        for i, e in enumerate(elements):
            e.params["vertices"] = moved[i]
            e.params["start"] = S2[i]
            e.params["end"] = E2[i]
    elif isinstance(d, RadiusChange):
        S, E = _endpoints(elements)
        f = d.factor(0.5 * (S + E))
        for i, e in enumerate(elements):
            e.params["radius"] = float(e.params["radius"]) * float(f[i])


def _naive_tree(elements: list[Element], d: Deformation) -> None:
    from smartshapes.grammars.deformations import Colour

    if d.geometric:
        O = d(gather(elements, "origin"))
        for i, e in enumerate(elements):
            e.params["origin"] = O[i]
    elif isinstance(d, Colour):
        C = np.array([_crown_centre(e) for e in elements])
        for name in ("foliage", "bark"):
            cols = np.array([np.asarray(e.params.get(name, FOLIAGE if name == "foliage" else BARK), dtype=np.float64) for e in elements])
            new = d.blend(cols, C)
            for i, e in enumerate(elements):
                e.params[name] = new[i]


# --- coherency ------------------------------------------------------------------------------------
TREE_GRAMMAR_CHECKS = TREE_CHECKS.merge(CoherencyChecks())
"""Tree coherency: the foundation's :data:`TREE_CHECKS` plus cylindricity and elongation."""


@TREE_GRAMMAR_CHECKS.internal("branch", name="branch.cylindrical", tolerance=1e-6, unit="m")
def cylindrical(e: Element) -> float:
    """How far the branch's own mesh (when it has one) is from the cylinder (start, end, radius)."""
    V = e.params.get("vertices")
    if V is None:
        return 0.0
    try:
        V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
        s = np.asarray(e.params["start"], dtype=np.float64)
        t = np.asarray(e.params["end"], dtype=np.float64)
        r = float(e.params["radius"])
    except (KeyError, TypeError, ValueError):
        return float("inf")
    n = len(V) - 2
    if n < 6 or n % 2:
        return float("inf")
    sides = n // 2
    a = t - s
    L = float(np.linalg.norm(a))
    if not L > 0:
        return float("inf")
    u = a / L
    ring = V[:n] - s
    along = ring @ u
    radial = np.linalg.norm(ring - along[:, None] * u, axis=1)
    want_along = np.r_[np.zeros(sides), np.full(sides, L)]
    caps = np.linalg.norm(V[n:] - np.stack([s, t]), axis=1)
    return float(max(np.abs(radial - r).max(), np.abs(along - want_along).max(), caps.max()))


@TREE_GRAMMAR_CHECKS.internal("branch", name="branch.not_elongated", tolerance=1e-9, unit="m")
def not_elongated(e: Element) -> float:
    """How much longer than ``split_ratio`` times its rest length the branch is (3.4.4.2)."""
    rest = e.params.get("rest_length")
    if rest is None:
        return 0.0
    try:
        L = float(np.linalg.norm(np.asarray(e.params["end"], dtype=np.float64) - np.asarray(e.params["start"], dtype=np.float64)))
    except (KeyError, TypeError, ValueError):
        return float("inf")
    return max(0.0, L - SPLIT_RATIO * float(rest))


@TREE_GRAMMAR_CHECKS.hierarchical("tree", name="tree.no_branch_intersection", tolerance=1e-6, unit="m")
def no_branch_intersection(e: Element) -> float | list[tuple[str, float]]:
    """How deep two branches of the tree overlap (m): one ``"<id> x <id>"`` per intersecting pair (3.4.4.2).

    Branches are capsules (axis, radius); a branch and its parent are not compared (they meet at
    their joint) and siblings are compared beyond ``SIBLING_TRIM (r_i + r_j)`` of their shared start.
    """
    if not any(c.type == "branch" for c in e._children):  # noqa: SLF001
        return 0.0  # a lightweight tree
    try:
        pairs, depth = branch_intersections(e)
    except (KeyError, TypeError, ValueError):
        return float("inf")
    if not pairs:
        return 0.0
    return [(f"{a} x {b}", float(m)) for (a, b), m in zip(pairs, depth.tolist())]


# --- object builders ------------------------------------------------------------------------------
#: gap (fraction of the radii sum) untangle leaves between branches it moves and the others
UNTANGLE_CLEARANCE = 0.1
#: re-rolls (about the parent's axis, radians) then (shrink, roll) poses tried for a branch the
#: L-system grew through another one (:func:`untangle`)
_ROLLS = np.radians([45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0])
_SHRINKS = [(s_, a_) for s_ in (0.7, 0.5, 0.35, 0.2, 0.1, 0.05) for a_ in np.radians([0.0, 60.0, -60.0, 120.0, -120.0, 180.0])]


def _axis_rotations(u: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(m, 3, 3) rotations by ``angles`` (rad) about the unit axis ``u`` (Rodrigues)."""
    K = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    a = np.asarray(angles, dtype=np.float64)[:, None, None]
    return np.eye(3)[None] + np.sin(a) * K[None] + (1.0 - np.cos(a)) * (K @ K)[None]


def _hits(c: int, s: np.ndarray, e: np.ndarray, S: np.ndarray, E: np.ndarray, R: np.ndarray, par: np.ndarray, others: np.ndarray) -> np.ndarray:
    """(m,) whether each pose ``[s, e[k]]`` of branch ``c`` intersects a branch of ``others``."""
    # every pose lies in the ball of radius |e - s| around s: keep the branches that ball reaches
    reach = float(np.linalg.norm(e - s, axis=1).max()) + R[c]
    o = others[segment_distance(np.broadcast_to(s, (len(others), 3)), np.broadcast_to(s, (len(others), 3)), S[others], E[others]) < reach + R[others]]
    m, k = len(e), len(o)
    if not k:
        return np.zeros(m, dtype=bool)
    kind = np.where(par[o] == par[c], SIBLINGS, APART)
    kind = np.tile(np.where(o == par[c], PARENT_SECOND, kind), m)
    depth = _capsule_depth(
        np.broadcast_to(s, (m * k, 3)), np.repeat(e, k, axis=0), R[c], np.tile(S[o], (m, 1)), np.tile(E[o], (m, 1)), np.tile(R[o], m), kind
    )
    return np.any(depth.reshape(m, k) > -UNTANGLE_CLEARANCE * (R[c] + R[o])[None, :], axis=1)


def untangle(tree: Element) -> Element:
    """Make an L-system tree free of branch intersections, in place (for :data:`TREE_GRAMMAR_CHECKS`).

    A stochastic L-system grows branches through one another (two limbs crossing); the tree
    grammar keeps a tree free of intersections (3.4.4.2), so it must start free of them. Level by
    level from the trunk, each branch that intersects a branch already kept is re-rolled about
    its parent's axis (its subtree with it), else shortened, else pruned with its subtree.
    Returns ``tree``.
    """
    tab = _Table([tree])
    n = len(tab)
    if n < 3:
        return tree
    S, E, R, par, dep = tab.S.copy(), tab.E.copy(), tab.R, tab.parent, tab.depth
    alive = np.ones(n, dtype=bool)
    poses = [(1.0, a) for a in _ROLLS] + _SHRINKS
    scale = np.array([p[0] for p in poses])
    for k in range(1, int(dep.max()) + 1):
        lvl = (dep == k) & alive
        if not lvl.any():
            continue
        placed = alive & (dep < k)
        I, J = _near_pairs(tab, S, E, R, lvl)
        keep = (placed | lvl)[I] & (placed | lvl)[J]
        I, J = I[keep], J[keep]
        bad = _penetration(S, E, R, par, I, J) > 0.0
        if not bad.any():
            continue
        a, b = I[bad], J[bad]
        hit = np.zeros(n, dtype=bool)
        hit[np.where(lvl[b] & (~lvl[a] | (b > a)), b, a)] = True  # of two new branches, the later moves
        kept = placed | (lvl & ~hit)
        for c in np.flatnonzero(hit).tolist():
            sub = slice(c, tab.end(c))
            p = int(par[c])
            u = E[p] - S[p]
            u = u / np.linalg.norm(u)
            M = _axis_rotations(u, np.array([q[1] for q in poses])) * scale[:, None, None]
            pivot = S[c]
            ends = pivot + np.einsum("mij,j->mi", M, E[c] - pivot)
            free = np.flatnonzero(~_hits(c, pivot, ends, S, E, R, par, np.flatnonzero(kept)))
            if not free.size:
                alive[sub] = False
                continue
            A = M[free[0]]
            S[sub] = pivot + (S[sub] - pivot) @ A.T
            E[sub] = pivot + (E[sub] - pivot) @ A.T
            kept[c] = True
    moved = np.flatnonzero(alive & (np.any(S != tab.S, axis=1) | np.any(E != tab.E, axis=1)))
    for i in moved.tolist():
        b = tab.els[i]
        b.params["start"], b.params["end"] = S[i].copy(), E[i].copy()
        b.params.pop("vertices", None)
        if "rest_length" in b.params:
            b.params["rest_length"] = float(np.linalg.norm(E[i] - S[i]))
    cut = np.flatnonzero(~alive & np.r_[True, alive[np.maximum(par[1:], 0)]] & (par >= 0))
    for i in cut.tolist():
        tab.els[i].detach()
    return tree


def _crown_centre(e: Element) -> np.ndarray:
    o = np.asarray(e.params.get("origin", np.zeros(3)), dtype=np.float64)
    h = float(e.params.get("height", 0.0))
    if h <= 0:
        ends = [np.asarray(b.params["end"], dtype=np.float64) for b in e.descendants() if b.type == "branch"]
        if ends:
            return np.mean(ends, axis=0)
    return o + np.array([0.0, 0.0, 0.7 * h])


def _tree_anchor(e: Element) -> np.ndarray:
    return _crown_centre(e)


def _prepare(tree: Element, *, foliage=FOLIAGE) -> Element:
    untangle(tree)
    tree.params.setdefault("bark", BARK.copy())
    tree.params.setdefault("foliage", np.asarray(foliage, dtype=np.float64).copy())
    for b in tree.descendants():
        if b.type == "branch" and "rest_length" not in b.params:
            b.params["rest_length"] = float(np.linalg.norm(np.asarray(b.params["end"]) - np.asarray(b.params["start"])))
    return tree


def grammar_tree(
    *, seed: int = 0, depth: int = 4, branching: int = 3, origin=(0.0, 0.0, 0.0), id_prefix: str = "tree", foliage=FOLIAGE, **kwargs
) -> Element:
    """An L-system tree (:func:`~smartshapes.objects.tree.lsystem_tree`) ready for the tree grammar.

    Adds ``bark`` / ``foliage`` colours to the root and ``rest_length`` to every branch.
    """
    return _prepare(lsystem_tree(seed=seed, depth=depth, branching=branching, origin=origin, id_prefix=id_prefix, **kwargs), foliage=foliage)


def tree_of_size(n: int, *, seed: int = 0, branching: int = 3, origin=(0.0, 0.0, 0.0), id_prefix: str = "tree") -> Element:
    """The smallest full L-system tree with at least ``n`` branches (``branching`` children each)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise BadInput(f"tree size must be an integer >= 1 (branches), got {n!r}")
    depth, total = 0, 1
    while total < n:
        depth += 1
        total += branching**depth
    return grammar_tree(seed=seed, depth=depth, branching=branching, origin=origin, id_prefix=id_prefix)


def tree_template(tree: Element) -> Element:
    """The branches of a lightweight forest tree (``origin``, ``height``, ``seed``) as a full tree.

    Deterministic in those parameters; ids are ``"<tree id>.b<k>"``.
    """
    o = np.asarray(tree.params["origin"], dtype=np.float64)
    h = float(tree.params.get("height", 4.0))
    seed = int(tree.params.get("seed", 0))
    t = lsystem_tree(seed=seed, depth=2, branching=3, trunk_length=h / 2.3, trunk_radius=0.035 * h, origin=o, id_prefix=tree.id)
    t.params.update({k: v for k, v in tree.params.items() if k not in ("origin",)})
    return _prepare(t)


def tree_grammar() -> Grammar:
    """The tree grammar of thesis 3.4.2.3-3.4.4.2 (see the module docstring)."""
    g = Grammar(
        "tree",
        doc="L-system trees: branches stay cylinders attached at their parent's end, thinner than it, "
        "never pushed into another branch; elongated branches split and sprout; sculpts can be read as radius changes; "
        "paint recolours foliage only.",
    )
    return install_tree_rules(g)
