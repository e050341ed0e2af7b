"""Sculpting tools on space-time features (thesis 4.3.5): select, copy, cut, paste, deform, fade.

* :func:`copy_feature` builds "the current feature" (:class:`FeatureRepresentation`) of a
  space-time feature of a :class:`~smartshapes.fluids.extraction.FeatureSet`.
* :func:`cut_frames` yields the source frames with the feature removed: open frame features are
  replaced by their smooth version ``S'`` (so the cut leaves a smooth, harmonic surface), closed
  ones (droplets) are deleted.
* :func:`paste_frames` yields the target frames with one or more features pasted, each with a
  :class:`SpaceTimeTransform`: position, rotation, scale (space), start frame and time scale (time,
  with linear resampling between texture frames), fade-in / fade-out lengths (the pasted
  displacement is blended linearly with weights from 0 to 1), and the feature's own per-frame
  trajectory edits (:meth:`FeatureRepresentation.move_frame`).
* :func:`write_frames_like` writes frames with the same layout and format as a source sequence.
"""

from __future__ import annotations

import copy as _copy
import numbers
import os
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.core.sequence import MeshSequence, save_sequence
from smartshapes.errors import BadFile, BadInput
from smartshapes.fluids.complex_object import check_same_sequence
from smartshapes.fluids.extraction import FeatureSet, load_frame, open_sequence
from smartshapes.fluids.groups import FeatureGroup, copy_group, feature_ids
from smartshapes.fluids.insertion import InsertResult, Placement, TargetFrame, insert_frame
from smartshapes.fluids.representation import FeatureRepresentation, _local_frame, feature_patch, represent_feature

__all__ = [
    "SpaceTimeTransform",
    "PasteFrame",
    "PasteReport",
    "CutReport",
    "copy_feature",
    "copy_group",
    "copy_features",
    "cut_frames",
    "paste_frames",
    "placement_for",
    "timeline",
    "group_timeline",
    "fade_weight",
    "write_frames_like",
    "euler_matrix",
    "paste_edits",
    "cut_edits",
    "FeatureGroup",
    "path_offsets",
]


def euler_matrix(degrees) -> np.ndarray:
    """Rotation ``Rz @ Ry @ Rx`` from angles (rx, ry, rz) in degrees about the world axes."""
    a = np.radians(np.asarray(degrees, dtype=np.float64).reshape(3))
    cx, cy, cz = np.cos(a)
    sx, sy, sz = np.sin(a)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _num(name: str, v, *, lo: float | None = None, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not np.isfinite(v):  # type: ignore[call-overload]
        raise BadInput(f"{name} must be a finite number, got {v!r}")
    v = float(v)
    if positive and v <= 0:
        raise BadInput(f"{name} must be positive, got {v}")
    if lo is not None and v < lo:
        raise BadInput(f"{name} must be >= {lo}, got {v}")
    return v


@dataclass(frozen=True)
class SpaceTimeTransform:
    """Space-time deformation of a pasted feature (4.3.5).

    Attributes
    ----------
    position : (3,) world point of the target where the feature's anchor goes
    rotation : (3,) degrees about the world x, y, z axes (applied after aligning to the surface)
    scale : float > 0, spatial scale
    start_frame : int >= 0, target frame where the feature's first frame appears
    time_scale : float > 0, > 1 slows the feature down (it lasts ``(T - 1) * time_scale + 1`` frames)
    fade_in, fade_out : int >= 0, frames over which the pasted displacement grows from 0 / shrinks to 0
    align : bool, turn the feature's normal axis onto the target's surface normal at ``position``
        (otherwise keep the orientation it had in its source)
    path : ((frame, (x, y, z)), ...), trajectory editing (4.3.5): at each key's *target* frame the
        moved features' centre (the mean of their frame centres) is at that world point; the
        offset this takes is interpolated linearly between keys and held before the first and
        after the last. With ``path_relative`` the points are offsets (world units) instead.
    path_features : source feature ids of the group members the path moves (default: all)
    path_relative : bool, read the path's points as offsets
    """

    position: tuple[float, float, float]
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: float = 1.0
    start_frame: int = 0
    time_scale: float = 1.0
    fade_in: int = 0
    fade_out: int = 0
    align: bool = True
    path: tuple = ()
    path_features: tuple[int, ...] | None = None
    path_relative: bool = False

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise BadInput(f"paste position must be three finite numbers X,Y,Z, got {self.position!r}")
        object.__setattr__(self, "position", tuple(map(float, p)))
        r = np.asarray(self.rotation, dtype=np.float64).reshape(-1)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise BadInput(f"rotation must be three finite angles RX,RY,RZ in degrees, got {self.rotation!r}")
        object.__setattr__(self, "rotation", tuple(map(float, r)))
        object.__setattr__(self, "scale", _num("scale", self.scale, positive=True))
        object.__setattr__(self, "time_scale", _num("time scale", self.time_scale, positive=True))
        for name in ("start_frame", "fade_in", "fade_out"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise BadInput(f"{name.replace('_', ' ')} must be a whole number >= 0, got {v!r}")
            object.__setattr__(self, name, int(v))
        keys = []
        for item in self.path:
            try:
                t, q = item
                q = np.asarray(q, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                raise BadInput(f"trajectory key must be (frame, (x, y, z)), got {item!r}") from None
            if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or t < 0:
                raise BadInput(f"trajectory key frame must be a whole number >= 0, got {t!r}")
            if q.shape != (3,) or not np.all(np.isfinite(q)):
                raise BadInput(f"trajectory key at frame {t}: expected three finite numbers X,Y,Z, got {item[1]!r}")
            keys.append((int(t), tuple(map(float, q))))
        frames = [t for t, _ in keys]
        if len(set(frames)) != len(frames):
            raise BadInput(f"trajectory: frame {next(t for t in frames if frames.count(t) > 1)} has two keys")
        object.__setattr__(self, "path", tuple(sorted(keys)))
        if self.path_features is not None:
            object.__setattr__(self, "path_features", tuple(int(x) for x in self.path_features))
        object.__setattr__(self, "path_relative", bool(self.path_relative))

    def duration(self, n_frames: int) -> int:
        """Number of target frames a feature of ``n_frames`` frames spans."""
        return int(np.floor((n_frames - 1) * self.time_scale + 1e-9)) + 1


def fade_weight(i: int, duration: int, fade_in: int, fade_out: int) -> float:
    """Linear fade (4.3.5): weight of pasted frame ``i`` of ``duration`` (0 at the first / last frame of a fade)."""
    w = 1.0
    if fade_in > 0:
        w = min(w, i / fade_in)
    if fade_out > 0:
        w = min(w, (duration - 1 - i) / fade_out)
    return float(np.clip(w, 0.0, 1.0))


@dataclass(frozen=True)
class PasteFrame:
    """What one paste does at one target frame."""

    target_frame: int
    source_position: float  #: fractional frame index in the representation
    k: int  #: representation frame used
    blend: tuple[int, float] | None  #: second texture frame and its weight, for time resampling
    weight: float  #: fade weight


def group_timeline(lengths: Sequence[int], offsets: Sequence[float], span: int, tr: SpaceTimeTransform, n_target: int) -> list[dict[int, PasteFrame]]:
    """Per member of a group, ``{target frame: PasteFrame}`` (the group's clock, see :mod:`smartshapes.fluids.groups`).

    lengths : frames of each member; offsets : source frames from the group's first frame to each
    member's; span : the group's length in source frames. Fades follow the group's lifetime.
    """
    D = tr.duration(span)
    plans: list[dict[int, PasteFrame]] = [{} for _ in lengths]
    for i in range(D):
        tt = tr.start_frame + i
        if tt >= n_target:
            break
        ug = min(i / tr.time_scale, span - 1)
        w = fade_weight(i, D, tr.fade_in, tr.fade_out)
        for m, (n, off) in enumerate(zip(lengths, offsets)):
            u = ug - off
            if u < -1e-9 or u > n - 1 + 1e-9:
                continue
            u = min(max(u, 0.0), n - 1)
            k0 = int(np.floor(u + 1e-9))
            fr = u - k0
            blend = (k0 + 1, fr) if fr > 1e-9 and k0 + 1 < n else None
            plans[m][tt] = PasteFrame(tt, u, k0, blend, w)
    return plans


def timeline(n_rep: int, tr: SpaceTimeTransform, n_target: int) -> list[PasteFrame]:
    """Target frames touched by a paste and which representation frame(s) each uses."""
    return list(group_timeline([n_rep], [0], n_rep, tr, n_target)[0].values())


def placement_for(rep: FeatureRepresentation | FeatureGroup, tr: SpaceTimeTransform, target: TargetFrame) -> Placement:
    """The local -> target-world map of a paste (one for a whole group); the target normal is taken at the start frame."""
    p = np.asarray(tr.position)
    R_user = euler_matrix(tr.rotation)
    if tr.align:
        from smartshapes.core.mesh import vertex_normals

        V = target.vertices
        d2 = np.einsum("ij,ij->i", V - p, V - p)
        half = max((f.half_size for f in rep.frames if f.kind == "texture"), default=0.0) * tr.scale  # type: ignore[union-attr]
        near = np.flatnonzero(d2 <= max(half, 1e-9) ** 2)
        if near.size < 3:
            near = np.argsort(d2)[:16]
        N = vertex_normals(V, target.faces)[near].sum(axis=0)
        if np.linalg.norm(N) < 1e-12:
            N = rep.axes[2]
        base = _local_frame(N).T  # columns u', v', n'
        M = R_user @ base
    else:
        M = R_user @ rep.axes.T
    return Placement(p, M, tr.scale, rep.anchor())


def copy_feature(
    seq: MeshSequence | str | os.PathLike, fs: FeatureSet, feature_id: int, *, margin: int = 2, texture_size: int | None = None, fps: float = 0.0
) -> FeatureRepresentation:
    """Copy (4.3.5): the representation of space-time feature ``feature_id``."""
    seq = open_sequence(seq)
    check_same_sequence(fs, seq)  # the core check feature_set.same_sequence (thesis 3.1.2)
    frames = []
    for ff in fs.members(feature_id):
        fr = load_frame(seq, ff.frame)
        frames.append((fr.vertices, fr.faces, ff))
    return represent_feature(frames, margin=margin, texture_size=texture_size, source=str(seq.source), feature_id=int(feature_id), fps=fps)


def copy_features(
    seq: MeshSequence | str | os.PathLike,
    fs: FeatureSet,
    ids: int | Sequence[int],
    *,
    margin: int = 2,
    texture_size: int | None = None,
    fps: float = 0.0,
) -> FeatureRepresentation | FeatureGroup:
    """Copy (4.3.5) one feature (an int, or a list of one) or a feature group (several ids, :func:`copy_group`)."""
    ids = [ids] if isinstance(ids, (int, np.integer)) and not isinstance(ids, bool) else list(ids)  # type: ignore[arg-type]
    if len(ids) == 1:
        return copy_feature(seq, fs, ids[0], margin=margin, texture_size=texture_size, fps=fps)
    return copy_group(seq, fs, ids, margin=margin, texture_size=texture_size, fps=fps)


@dataclass
class CutReport:
    """Per cut frame: how many vertices were smoothed / deleted and how far the surface moved."""

    frames: list[int] = field(default_factory=list)
    smoothed: list[int] = field(default_factory=list)
    deleted: list[int] = field(default_factory=list)
    max_removed: list[float] = field(default_factory=list)  #: largest |disp| removed, length units


def _cut_frame(V, F, ffs, margin, report, t):
    """Cut the frame features ``ffs`` of one frame: open ones smoothed to ``S'`` first, then every closed one deleted at once."""
    V2 = np.array(V, dtype=np.float64)
    smoothed, removed = 0, 0.0
    for ff in ffs:
        if ff.closed:
            continue
        p = feature_patch(V2, F, ff, margin=margin)
        V2[p.ids] = p.Sp
        smoothed += int(len(p.ids))
        removed = max(removed, float(np.linalg.norm(p.S - p.Sp, axis=1).max()))
    closed = [ff for ff in ffs if ff.closed]
    deleted = 0
    F2 = np.asarray(F)
    if closed:
        from smartshapes.core.mesh import submesh

        keep = np.ones(len(V2), dtype=bool)
        for ff in closed:
            keep[ff.vertex_ids] = False
        deleted = int((~keep).sum())
        V2, F2, _, _ = submesh(V2, F2, keep)
    if report is not None:
        report.frames.append(t)
        report.smoothed.append(smoothed)
        report.deleted.append(deleted)
        report.max_removed.append(removed)
    return V2, F2


def _check_same(seq, fs: FeatureSet) -> None:
    check_same_sequence(fs, seq)  # the core check feature_set.same_sequence (thesis 3.1.2)


def _ids(fs: FeatureSet, ids) -> list[int]:
    ids = [ids] if isinstance(ids, (int, np.integer)) and not isinstance(ids, bool) else list(ids)
    return feature_ids(fs, ids)


def _cut_plan(fs: FeatureSet, ids) -> dict[int, list]:
    plan: dict[int, list] = {}
    for fid in _ids(fs, ids):
        for t, k in fs.feature(fid).nodes:
            plan.setdefault(t, []).append(fs.frame_feature(t, k))
    return plan


def cut_edits(
    seq: MeshSequence | str | os.PathLike, fs: FeatureSet, feature_id: int | Sequence[int], *, margin: int = 2, report: CutReport | None = None
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Cut (4.3.5) one feature or a group (several ids), only the frames it changes: ``{frame: (V, F)}`` (see :func:`cut_frames`)."""
    seq = open_sequence(seq)
    _check_same(seq, fs)
    out = {}
    for t, ffs in sorted(_cut_plan(fs, feature_id).items()):
        fr = load_frame(seq, t)
        out[t] = _cut_frame(fr.vertices, fr.faces, ffs, margin, report, t)
    return out


def cut_frames(
    seq: MeshSequence | str | os.PathLike, fs: FeatureSet, feature_id: int | Sequence[int], *, margin: int = 2, report: CutReport | None = None
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Cut (4.3.5): every frame of ``seq``, with the feature (or every feature of a group) removed where it exists.

    Open frame features: the vertices of ``S`` (the feature dilated by ``margin``) move to ``S'``;
    closed ones: their vertices and faces are deleted (after the open ones of the frame are smoothed).
    """
    seq = open_sequence(seq)
    _check_same(seq, fs)
    plan = _cut_plan(fs, feature_id)
    for t in range(len(seq)):
        fr = load_frame(seq, t)
        if t not in plan:
            yield fr.vertices, fr.faces
        else:
            yield _cut_frame(fr.vertices, fr.faces, plan[t], margin, report, t)


@dataclass
class PasteReport:
    """Per paste, per target frame it touched: fade weight and pasted displacement statistics.

    Each entry: ``paste`` (index), ``target_frame``, ``k`` (representation frame), ``blend`` (second frame
    and weight, or None), ``weight`` (fade), ``max_displacement``, ``median_displacement`` and
    ``p90_displacement`` (over the moved vertices the texture covers), ``moved`` and ``added`` vertex counts.
    """

    entries: list[dict] = field(default_factory=list)


@dataclass
class _Paste:
    """One paste expanded: the object pasted, its transform, its members and their plans."""

    obj: Any
    tr: SpaceTimeTransform
    members: list[FeatureRepresentation]
    plans: list[dict[int, PasteFrame]]
    placement: Placement | None = None
    path: dict[int, np.ndarray] | None = None  # target frame -> local offset of the moved members
    moved: list[bool] = field(default_factory=list)


def _paste_plans(n: int, pastes) -> list[_Paste]:
    out = []
    for j, (rep, tr) in enumerate(pastes):
        if not isinstance(rep, (FeatureRepresentation, FeatureGroup)) or not isinstance(tr, SpaceTimeTransform):
            raise BadInput("paste: each paste is a (FeatureRepresentation or FeatureGroup, SpaceTimeTransform) pair")
        if tr.start_frame >= n:
            raise BadInput(f"paste {j}: start frame {tr.start_frame} is past the target's last frame {n - 1}")
        members = rep.members if isinstance(rep, FeatureGroup) else [rep]
        offsets = rep.offsets_in_time() if isinstance(rep, FeatureGroup) else [0]
        plans = group_timeline([len(m) for m in members], offsets, len(rep), tr, n)
        if tr.path_features is not None:
            have = [int(m.feature_id) for m in members]
            missing = [f for f in tr.path_features if f not in have]
            if missing:
                raise BadInput(f"paste {j}: trajectory of feature(s) {missing}, but the pasted feature(s) are {have}")
            moved = [int(m.feature_id) in tr.path_features for m in members]
        else:
            moved = [True] * len(members)
        for t, _ in () if tr.path_relative else tr.path:  # an absolute key needs a moved feature present at its frame
            if not any(t in p for p, mv in zip(plans, moved) if mv):
                span = sorted(set().union(*[set(p) for p, mv in zip(plans, moved) if mv])) or [tr.start_frame]
                raise BadInput(f"paste {j}: trajectory key at frame {t}, but the moved feature(s) are pasted into frames {span[0]}..{span[-1]} only")
        out.append(_Paste(rep, tr, members, plans, moved=moved))
    return out


def _centre_at(rep: FeatureRepresentation, u: float) -> np.ndarray:
    """The frame centre of ``rep`` (trajectory edits included) at fractional frame ``u``, local coordinates."""
    C = rep.centres()
    k0 = int(np.floor(u + 1e-9))
    if k0 + 1 >= len(C):
        return C[-1]
    w = u - k0
    return (1 - w) * C[k0] + w * C[k0 + 1]


def path_offsets(
    members: Sequence[FeatureRepresentation],
    plans: Sequence[dict[int, PasteFrame]],
    moved: Sequence[bool],
    tr: SpaceTimeTransform,
    placement: Placement,
) -> dict[int, np.ndarray]:
    """Trajectory editing (4.3.5) of a paste: ``{target frame: local offset}`` of the moved members.

    At each key ``(T, X)`` of ``tr.path`` the world offset is ``X - c(T)`` (``c`` the mean placed
    centre of the moved members present at T), or ``X`` itself when ``tr.path_relative``; it is
    interpolated linearly in target time between keys and held outside, and turned into the
    feature's local units (``R^T dx / scale``).
    """
    frames = sorted(set().union(*[set(p) for p, mv in zip(plans, moved) if mv]))
    if not tr.path or not frames:
        return {}
    kt, kx = [], []
    for T, X in tr.path:
        X = np.asarray(X, dtype=np.float64)
        if tr.path_relative:
            kx.append(X)
        else:
            cs = [placement.to_world(_centre_at(m, p[T].source_position)) for m, p, mv in zip(members, plans, moved) if mv and T in p]
            kx.append(X - np.mean(cs, axis=0))
        kt.append(T)
    kt_a, kx_a = np.array(kt, dtype=np.float64), np.array(kx)
    t = np.array(frames, dtype=np.float64)
    W = np.stack([np.interp(t, kt_a, kx_a[:, i]) for i in range(3)], axis=1)
    L = W @ placement.rotation / placement.scale  # world -> local units
    return {int(f): L[i] for i, f in enumerate(frames)}


def _paste_into(V, F, t, pastes: list[_Paste], report, refine=True):
    tf = None
    for j, ps in enumerate(pastes):
        for m, (rep, plan) in enumerate(zip(ps.members, ps.plans)):
            pf = plan.get(t)
            if pf is None:
                continue
            if tf is None:
                tf = TargetFrame.from_arrays(V, F)
            if ps.placement is None:
                ps.placement = placement_for(ps.obj, ps.tr, tf)
                ps.path = path_offsets(ps.members, ps.plans, ps.moved, ps.tr, ps.placement)
            if ps.path and ps.moved[m] and t in ps.path:
                rep = _copy.copy(rep)  # shares the frames; only the offsets differ at this target frame
                rep.offsets = rep.offsets + ps.path[t]
            k, blend = pf.k, pf.blend
            if rep.frames[k].kind == "mesh" or (blend is not None and rep.frames[blend[0]].kind == "mesh"):
                if blend is not None and blend[1] >= 0.5:
                    k = blend[0]
                blend = None
            res: InsertResult = insert_frame(tf, rep, k, ps.placement, weight=pf.weight, blend=blend, refine=refine)
            if report is not None:
                mags = np.linalg.norm(res.displacement, axis=1) if len(res.displacement) else np.zeros(0)
                inside = mags[res.coverage > 0.5] if len(mags) else mags
                report.entries.append(
                    {
                        "paste": j,
                        "feature": int(rep.feature_id),
                        "target_frame": t,
                        "k": k,
                        "blend": blend,
                        "weight": pf.weight,
                        "max_displacement": float(mags.max()) if mags.size else 0.0,
                        "median_displacement": float(np.median(inside)) if inside.size else 0.0,
                        "p90_displacement": float(np.quantile(inside, 0.9)) if inside.size else 0.0,
                        "moved": int(len(res.moved)),
                        "added": res.added,
                        "centre": [float(x) for x in ps.placement.to_world(rep.frames[k].centre + rep.offsets[k])],
                    }
                )
            V, F = res.vertices, res.faces
            tf = TargetFrame.from_arrays(V, F) if res.added else TargetFrame(V, F, tf.indptr, tf.indices, tf.mesh_boundary)
    return V, F


def paste_frames(
    target: MeshSequence | str | os.PathLike,
    pastes: Sequence[tuple[FeatureRepresentation | FeatureGroup, SpaceTimeTransform]],
    *,
    report: PasteReport | None = None,
    refine: bool = True,
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Paste (4.3.5): every frame of ``target`` with the features pasted, in order.

    Parameters
    ----------
    target : the target sequence
    pastes : (feature or feature group, transform) pairs; a feature may be pasted several times. A
        group's members share the transform (one placement, the group's clock and fades,
        :mod:`smartshapes.fluids.groups`); the transform's ``path`` edits their trajectory.
    report : PasteReport, filled with one entry per paste, member and touched frame
    refine : bool, default True
        Refine the target patch to the texture's texel size before displacing it (our addition,
        see :mod:`smartshapes.fluids.insertion`): a coarse target keeps the feature's fine detail
        (the crown into the 3 cm ocean: median peak ratio 0.76 -> 0.94). A refined frame has more
        vertices than the target's; its first ``len(target)`` vertices are the target's, in order.
        ``False`` is the thesis's insertion as written (vertex counts unchanged by texture frames).
    """
    seq = open_sequence(target)
    plans = _paste_plans(len(seq), pastes)
    for t in range(len(seq)):
        fr = load_frame(seq, t)
        yield _paste_into(fr.vertices, fr.faces, t, plans, report, refine)


def paste_edits(
    target: MeshSequence | str | os.PathLike,
    pastes: Sequence[tuple[FeatureRepresentation | FeatureGroup, SpaceTimeTransform]],
    *,
    report: PasteReport | None = None,
    refine: bool = True,
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Paste (4.3.5), only the frames it changes: ``{frame: (V, F)}`` (see :func:`paste_frames`)."""
    seq = open_sequence(target)
    plans = _paste_plans(len(seq), pastes)
    out = {}
    for t in sorted(set().union(*[set(p) for ps in plans for p in ps.plans])):
        fr = load_frame(seq, t)
        out[t] = _paste_into(fr.vertices, fr.faces, t, plans, report, refine)
    return out


_NUM = re.compile(r"^(?P<prefix>.*?)(?P<num>\d+)$")


def write_frames_like(
    seq: MeshSequence, frames: Iterable[tuple[np.ndarray, np.ndarray]], out: str | os.PathLike, *, overwrite: bool = False
) -> list[Path]:
    """Write frames into folder ``out`` with the same names, numbering and format as ``seq``.

    The folder is created if needed; ``out`` must not be the source folder (the input is never
    modified).
    """
    out = Path(out)
    src = Path(seq.source)
    if out.exists() and src.is_dir() and out.resolve() == src.resolve():
        raise BadInput(f"{out}: the output folder is the input sequence; choose another folder (inputs are never modified)")
    if src.is_dir():
        stem = Path(seq.paths[0]).stem
        m = _NUM.match(stem)
        prefix, digits = (m["prefix"], len(m["num"])) if m else ("frame_", 4)
        ext = seq.format
    else:
        prefix, digits, ext = "frame_", 4, ".npz"
    if out.suffix.lower() == ".npz" and not src.is_dir():
        return save_sequence(frames, out, overwrite=overwrite, start=seq.frame_numbers[0])
    if out.exists() and not out.is_dir():
        raise BadFile(out, "exists and is not a folder", "give a folder for the output sequence")
    if not out.exists() and not out.parent.exists():
        raise BadFile(out, f"cannot be created: {out.parent} does not exist", "create the parent folder first")
    return save_sequence(frames, out, prefix=prefix, ext=ext, digits=digits, start=seq.frame_numbers[0], overwrite=overwrite)
