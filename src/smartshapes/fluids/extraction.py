"""Feature extraction over a whole sequence: detection, segmentation, aggregation (thesis 4.3.3).

:func:`extract_features` runs :class:`~smartshapes.fluids.detection.FrameDetector` and
:func:`~smartshapes.fluids.segmentation.segment` on every frame of a
:class:`~smartshapes.core.sequence.MeshSequence` (lazily loaded; in a process pool when
``workers > 1``, with a progress bar), then :func:`~smartshapes.fluids.aggregation.aggregate`.
The result, a :class:`FeatureSet`, holds the frame features (with their vertex ids) and the
space-time features, picks a feature by a point at a frame (selection, thesis 4.3.5), and writes
``FEATURES.json``::

    {"format": "smartshapes.fluids.features", "version": 1,
     "sequence": {"source", "frames", "frame_numbers", "characteristic_length", "bounds",
                  "frame_features"},   # per frame, how many components R^t has
     "detection": {beta, gamma, lam, morphology, curvature, min_vertices},
     "aggregation": {"epsilon", "weights"},
     "features": [{"id", "first_frame", "last_frame",
                   "frames": [{"frame", "index", "centroid", "area", "volume", "closed", "n_vertices"}]}]}

The parameters stored make the file reproducible: :func:`load_features` re-runs the extraction
on the sequence when vertex ids are needed (rendering, copy) and checks the result matches.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.core.io import load_json, write_json_atomic
from smartshapes.core.progress import progress
from smartshapes.core.sequence import MeshSequence
from smartshapes.errors import BadFile, BadInput
from smartshapes.fluids.aggregation import DEFAULT_EPSILON, DEFAULT_WEIGHTS, SpaceTimeFeature, aggregate, resolve_epsilon
from smartshapes.fluids.detection import DetectionParams, FrameDetector
from smartshapes.fluids.segmentation import FrameFeature, segment

__all__ = [
    "FEATURES_FORMAT",
    "FeatureSet",
    "open_sequence",
    "load_frame",
    "detect_frame",
    "extract_features",
    "load_features",
    "characteristic_length",
    "map_frames",
    "paint_stroke",
    "paint_strokes",
]

FEATURES_FORMAT = "smartshapes.fluids.features"
FEATURES_VERSION = 1
#: where an executor's tasks get their frames (:func:`extract_features`)
FRAME_MODES = ("auto", "storage", "ship")

log = logging.getLogger("smartshapes")

Paint = Mapping[int, tuple[np.ndarray, np.ndarray]]


def open_sequence(source: str | os.PathLike[str] | MeshSequence) -> MeshSequence:
    """A :class:`MeshSequence` for a folder or ``.npz``, refusing gaps in the frame numbers.

    A :class:`~smartshapes.fluids.store.FrameStore` (the editor's edited sequence) passes through.
    """
    from smartshapes.fluids.store import FrameStore

    if isinstance(source, (MeshSequence, FrameStore)):
        seq = source
    else:
        seq = MeshSequence(source, cache_size=4)
    if seq.gaps:
        from smartshapes.core.sequence import _short_list

        raise BadFile(
            seq.source,
            f"frames are missing: numbers {_short_list(seq.gaps)} have no file",
            "a liquid animation needs every frame; add the missing frames",
        )
    return seq


def _face_count_in_file(path: str) -> int | None:
    """Faces a mesh file declares (OBJ ``f`` lines, PLY ``element face N``); None if not checkable."""
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".obj":
            data = Path(path).read_bytes()
            return data.count(b"\nf ") + (1 if data.startswith(b"f ") else 0)
        if ext == ".ply":
            with open(path, "rb") as fh:
                head = fh.read(65536)
            end = head.find(b"end_header")
            for line in head[: end if end >= 0 else len(head)].splitlines():
                parts = line.split()
                if len(parts) == 3 and parts[0] == b"element" and parts[1] == b"face":
                    return int(parts[2])
    except (OSError, ValueError):
        return None
    return None


def load_frame(seq: MeshSequence, t: int):
    """Frame ``t`` of ``seq``, refusing polygon faces (the loaders would triangulate them silently).

    Raises :class:`BadFile` naming the frame's file when an OBJ / PLY frame holds faces that are not
    triangles (more triangles after loading than faces in the file).
    """
    fr = seq[t]
    declared = _face_count_in_file(fr.path) if seq.format in (".obj", ".ply") else None
    if declared is not None and len(fr.faces) > declared:
        raise BadFile(
            fr.path,
            f"frame {fr.number}: holds {declared} faces of which some are not triangles (they load as {len(fr.faces)} triangles)",
            "export the frames as triangle meshes",
        )
    return fr


def characteristic_length(bounds: np.ndarray) -> float:
    """``L(M)``: the diagonal of a bounding box ``(2, 3)`` (1.0 for a degenerate box)."""
    d = float(np.linalg.norm(np.asarray(bounds)[1] - np.asarray(bounds)[0]))
    return d if d > 0 else 1.0


def detect_frame(seq: MeshSequence, t: int, params: DetectionParams, paint: tuple[np.ndarray, np.ndarray] | None = None):
    """Detection and segmentation of frame ``t``: ``(frame features, bbox (2, 3))``."""
    fr = load_frame(seq, t)
    return _detect_loaded(t, fr.vertices, fr.faces, params, paint)


def _detect_loaded(t: int, vertices: np.ndarray, faces: np.ndarray, params: DetectionParams, paint: tuple[np.ndarray, np.ndarray] | None):
    """:func:`detect_frame` of a frame already loaded (its arrays)."""
    det = FrameDetector.from_arrays(vertices, faces)
    add, rem = paint if paint is not None else (None, None)
    R = det.detect(params, paint_add=add, paint_remove=rem)
    feats = segment(
        det.vertices,
        det.faces,
        R,
        frame=t,
        indptr=det.indptr,
        indices=det.indices,
        mesh_boundary=det.mesh_boundary,
        adjacency=det.adjacency,
        min_vertices=params.min_vertices,
    )
    return feats, np.stack([det.vertices.min(axis=0), det.vertices.max(axis=0)])


# --- the tasks of extract_features (run on an executor's workers, or here) ------------------------
def _detect_frames(seq: MeshSequence, frames: list[int], params: DetectionParams, paint: dict) -> list:
    """Task: detection + segmentation of ``frames`` of ``seq``, read from storage where the task runs."""
    return [(t, *detect_frame(seq, t, params, paint.get(t))) for t in frames]


def _detect_shipped(frames: list[tuple[int, np.ndarray, np.ndarray]], params: DetectionParams, paint: dict) -> list:
    """Task: detection + segmentation of frames loaded by the caller and shipped with the task."""
    return [(t, *_detect_loaded(t, V, F, params, paint.get(t))) for t, V, F in frames]


def _can_read(paths: list[str]) -> bool:
    """Run on the workers: can this one open the sequence's files?"""
    return all(os.access(p, os.R_OK) for p in paths)


def _apply_chunk(seq: MeshSequence, frames: list[int], fn) -> list:
    return [(t, fn(load_frame(seq, t))) for t in frames]


def map_frames(seq: MeshSequence, fn, *, workers: int | None = None, show_progress: bool = False, desc: str = "fluids") -> list:
    """``[fn(frame) for frame in seq]`` over a process pool (``fn`` must be a picklable top-level function)."""
    T = len(seq)
    workers = max(1, min(int(workers or min(os.cpu_count() or 1, 8)), T))
    if workers == 1:
        return [fn(load_frame(seq, t)) for t in progress(range(T), desc=desc, total=T, enabled=show_progress, unit="frame")]
    chunks = [c for c in (list(range(T))[i :: workers * 2] for i in range(workers * 2)) if c]
    out: dict[int, Any] = {}
    with ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context()) as pool:
        futs = [pool.submit(_apply_chunk, seq, c, fn) for c in chunks]
        for fut in progress(futs, desc=desc, total=len(futs), enabled=show_progress, unit="chunk"):
            out.update(dict(fut.result()))
    return [out[t] for t in range(T)]


def _pool_context():
    # fork is fast (no re-import, numba caches inherited) but unsafe once threads run (editor, viser)
    if "fork" in mp.get_all_start_methods() and threading.active_count() == 1:
        return mp.get_context("fork")
    return mp.get_context("spawn")


@dataclass
class FeatureSet:
    """Frame features and space-time features of one sequence (the preservative structure, 4.1.2).

    Attributes
    ----------
    source : str, the sequence's folder or file
    frame_numbers : list of int
    params : DetectionParams
    epsilon, weights : aggregation threshold and cost weights
    link_closed_open : aggregation keeps closed-open links (see :func:`aggregate`)
    bounds : (2, 3) bounding box of the whole sequence; ``l = L(M)`` is its diagonal
    frame_features : per frame, its FrameFeature list
    features : the SpaceTimeFeature list
    paint : per frame, (added, removed) vertex ids of the user's paint strokes
    """

    source: str
    frame_numbers: list[int]
    params: DetectionParams
    epsilon: float
    weights: tuple[float, ...]  # (ω_d, ω_s, ω_v), as given
    bounds: np.ndarray
    frame_features: list[list[FrameFeature]]
    features: list[SpaceTimeFeature]
    paint: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    link_closed_open: bool = True

    @property
    def n_frames(self) -> int:
        return len(self.frame_features)

    @property
    def characteristic_length(self) -> float:
        return characteristic_length(self.bounds)

    def feature(self, feature_id: int) -> SpaceTimeFeature:
        """The space-time feature with this id (BadInput listing the valid ids otherwise)."""
        if isinstance(feature_id, bool) or not isinstance(feature_id, (int, np.integer)) or not 0 <= int(feature_id) < len(self.features):
            raise BadInput(f"no space-time feature {feature_id!r}: ids are 0..{len(self.features) - 1}")
        return self.features[int(feature_id)]

    def frame_feature(self, frame: int, index: int) -> FrameFeature:
        return self.frame_features[frame][index]

    def members(self, feature_id: int) -> list[FrameFeature]:
        """The frame features of a space-time feature, in time order."""
        return [self.frame_features[t][k] for t, k in self.feature(feature_id).nodes]

    def feature_of(self, frame: int, index: int) -> int:
        """Id of the space-time feature a frame feature belongs to."""
        lookup = self._lookup()
        return lookup[(frame, index)]

    def _lookup(self) -> dict[tuple[int, int], int]:
        cache = getattr(self, "_node_lookup", None)
        if cache is None or len(cache) != sum(len(f) for f in self.features):
            cache = {node: f.id for f in self.features for node in f.nodes}
            object.__setattr__(self, "_node_lookup", cache)
        return cache

    def frame_labels(self, frame: int, n_vertices: int) -> np.ndarray:
        """(n,) int64: the space-time feature id of each vertex of frame ``frame``, -1 outside all."""
        lab = np.full(int(n_vertices), -1, dtype=np.int64)
        for ff in self.frame_features[frame]:
            if ff.vertex_ids.size and ff.vertex_ids.max() >= n_vertices:
                raise BadInput(f"frame {frame} has {n_vertices} vertices but its features index vertex {int(ff.vertex_ids.max())}; wrong sequence?")
            lab[ff.vertex_ids] = self.feature_of(frame, ff.index)
        return lab

    def select(self, point, frame: int, vertices: np.ndarray, *, radius: float | None = None) -> int:
        """Selection (4.3.5): the space-time feature under ``point`` at ``frame``.

        The frame feature holding the vertex of ``M^frame`` nearest to ``point`` wins; if that vertex
        is in no feature, the feature with the nearest vertex within ``radius`` (default 2 % of
        ``L(M)``) is taken.

        Parameters
        ----------
        point : (3,) float, world position (e.g. where a click ray hits the surface)
        frame : int
        vertices : (n, 3) the frame's vertices

        Returns
        -------
        int, the feature id.

        Raises
        ------
        BadInput
            When no feature is near the point at that frame.
        """
        t = self._frame_index(frame)
        p = np.asarray(point, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise BadInput(f"pick point must be three finite numbers X,Y,Z, got {point!r}")
        V = np.asarray(vertices, dtype=np.float64)
        lab = self.frame_labels(t, len(V))
        d2 = np.einsum("ij,ij->i", V - p, V - p)
        nearest = int(np.argmin(d2))
        if lab[nearest] >= 0:
            return int(lab[nearest])
        r = 0.02 * self.characteristic_length if radius is None else float(radius)
        inside = np.flatnonzero(lab >= 0)
        if inside.size:
            j = inside[np.argmin(d2[inside])]
            if d2[j] <= r * r:
                return int(lab[j])
        raise BadInput(
            f"no space-time feature at {p.round(4).tolist()} in frame {t} (nearest feature vertex is farther than "
            f"{r:.3g}); pick on a highlighted region or lower gamma"
        )

    def _frame_index(self, frame: int) -> int:
        if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or not 0 <= int(frame) < self.n_frames:
            raise BadInput(f"frame must be an index in 0..{self.n_frames - 1}, got {frame!r}")
        return int(frame)

    def reaggregate(
        self, *, epsilon: float | None = None, weights: Sequence[float] | None = None, link_closed_open: bool | None = None
    ) -> "FeatureSet":
        """A new set with the same frame features aggregated with another threshold / weights."""
        eps = self.epsilon if epsilon is None else float(epsilon)
        w = self.weights if weights is None else tuple(float(x) for x in weights)
        lco = self.link_closed_open if link_closed_open is None else bool(link_closed_open)
        feats = aggregate(self.frame_features, self.characteristic_length, epsilon=eps, weights=w, link_closed_open=lco)
        return FeatureSet(
            self.source, list(self.frame_numbers), self.params, eps, w, self.bounds.copy(), self.frame_features, feats, dict(self.paint), lco
        )

    def as_complex_object(self, *, sequence=None):
        """This set as a complex object of thesis 3.1: ``feature_set`` -> ``feature`` -> ``frame_feature``.

        ``sequence``: the MeshSequence the set is used with (adds the ``same_sequence`` check).
        See :mod:`smartshapes.fluids.complex_object` and its :data:`FEATURE_CHECKS`.
        """
        from smartshapes.fluids.complex_object import feature_set_object

        return feature_set_object(self, sequence=sequence)

    # --- FEATURES.json ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The FEATURES.json content (see the module docstring)."""
        return {
            "format": FEATURES_FORMAT,
            "version": FEATURES_VERSION,
            "sequence": {
                "source": self.source,
                "frames": self.n_frames,
                "frame_numbers": list(map(int, self.frame_numbers)),
                "characteristic_length": self.characteristic_length,
                "bounds": self.bounds.tolist(),
                "frame_features": [len(f) for f in self.frame_features],
            },
            "detection": self.params.to_dict(),
            "aggregation": {"epsilon": self.epsilon, "weights": list(self.weights), "link_closed_open": self.link_closed_open},
            "paint": {str(t): {"add": a.tolist(), "remove": r.tolist()} for t, (a, r) in sorted(self.paint.items())},
            "features": [
                {
                    "id": f.id,
                    "first_frame": f.first_frame,
                    "last_frame": f.last_frame,
                    "frames": [self.frame_features[t][k].summary() for t, k in f.nodes],
                }
                for f in self.features
            ],
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write FEATURES.json atomically."""
        return write_json_atomic(path, self.to_dict(), indent=1)


def normalise_paint(paint, n_frames: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Paint strokes ``{frame: (added vertex ids, removed vertex ids)}`` as int64 arrays, frames checked."""
    out = {int(t): (np.asarray(a, dtype=np.int64), np.asarray(r, dtype=np.int64)) for t, (a, r) in (paint or {}).items()}
    for t in out:
        if not 0 <= t < n_frames:
            raise BadInput(f"paint strokes for frame {t}, but the sequence has frames 0..{n_frames - 1}")
    return out


def paint_stroke(
    paint: Paint | None, vertices: np.ndarray, frame: int, point, radius: float, *, add: bool
) -> tuple[dict[int, tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """Paint (4.3.3.2): the vertices of ``frame`` within ``radius`` of ``point`` painted into (``add``) or out of ``R^t``.

    The nearest vertex is painted when none is within the radius. Returns the new paint dict
    ``{frame: (added ids, removed ids)}`` (``paint`` is not modified; painting in a vertex takes it
    off the removed list and the reverse) and the ids the brush covered.
    """
    p = np.asarray(point, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise BadInput(f"paint point must be three finite numbers X,Y,Z, got {point!r}")
    if isinstance(radius, bool) or not np.isfinite(radius) or radius < 0:
        raise BadInput(f"paint radius must be a number >= 0, got {radius!r}")
    V = np.asarray(vertices, dtype=np.float64)
    d2 = np.einsum("ij,ij->i", V - p, V - p)
    ids = np.flatnonzero(d2 <= float(radius) ** 2)
    if ids.size == 0:
        ids = np.array([int(np.argmin(d2))])
    out = dict(paint or {})
    a, rm = out.get(int(frame), (np.zeros(0, np.int64), np.zeros(0, np.int64)))
    if add:
        a, rm = np.union1d(a, ids), np.setdiff1d(rm, ids)
    else:
        a, rm = np.setdiff1d(a, ids), np.union1d(rm, ids)
    out[int(frame)] = (a.astype(np.int64), rm.astype(np.int64))
    return out, ids


def paint_strokes(
    source: str | os.PathLike[str] | MeshSequence, strokes: Sequence[tuple[int, Any, float, bool]], paint: Paint | None = None
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Apply ``strokes`` ``(frame, point, radius, add)`` in order with :func:`paint_stroke` (the CLI's ``--paint-in`` / ``--paint-out``)."""
    seq = open_sequence(source)
    out = normalise_paint(paint, len(seq))
    for t, point, radius, add in strokes:
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= int(t) < len(seq):
            raise BadInput(f"paint stroke at frame {t!r}: the sequence has frames 0..{len(seq) - 1}")
        out, _ = paint_stroke(out, load_frame(seq, int(t)).vertices, int(t), point, radius, add=add)
    return out


def _frames_mode(executor, seq, frames: str) -> str:
    """Where the tasks of :func:`extract_features` get their frames: ``"storage"`` or ``"ship"``."""
    from smartshapes.core.executor import on_every_worker

    if frames not in FRAME_MODES:
        raise BadInput(f"frames must be one of {', '.join(FRAME_MODES)}, got {frames!r}")
    if executor is None:  # the tasks run here, where the sequence is
        return "storage"
    if not isinstance(seq, MeshSequence):  # an edited FrameStore lives in this process only
        if frames == "storage":
            raise BadInput(f"{type(seq).__name__} {seq.source}: an edited sequence exists only here; use frames='ship' (or 'auto')")
        return "ship"
    if frames == "ship":
        return "ship"
    paths = sorted({str(seq.source), seq.paths[0], seq.paths[-1]})
    seen = on_every_worker(executor, _can_read, paths)
    blind = [w for w, ok in seen.items() if not ok]
    if not blind:
        return "storage"
    if frames == "storage":
        raise BadFile(
            seq.source,
            f"{len(blind)} of {len(seen)} workers of the executor cannot read it (e.g. {blind[0]})",
            "put the sequence on a filesystem every worker sees at the same path, or ship the frames (frames='ship')",
        )
    log.info("fluids: %d of %d workers cannot read %s; shipping frames from here", len(blind), len(seen), seq.source)
    return "ship"


def _readonly_features(feats: list) -> list:
    for ff in feats:  # as segment() leaves them (pickling drops the flag)
        for a in (ff.vertex_ids, ff.centroid):
            if a.flags.writeable:
                a.setflags(write=False)
    return feats


def extract_features(
    source: str | os.PathLike[str] | MeshSequence,
    params: DetectionParams | None = None,
    *,
    epsilon: float | str = DEFAULT_EPSILON,
    weights: Sequence[float] = DEFAULT_WEIGHTS,
    paint: Paint | None = None,
    link_closed_open: bool = True,
    workers: int | None = None,
    executor: Executor | None = None,
    frames: str = "auto",
    frames_per_task: int | None = None,
    show_progress: bool = True,
) -> FeatureSet:
    """Detection, segmentation and aggregation of a whole sequence (thesis 4.3.3).

    Detection and segmentation are independent from frame to frame: they run as tasks, one per
    group of frames, here, in a process pool of ``workers`` or on ``executor``; aggregation needs
    every frame's features and runs here. The tasks call the same functions on the same float64
    arrays, and the results are assembled in frame order, so the feature set is the same bit for
    bit whatever runs the tasks and in whatever order they finish.

    Parameters
    ----------
    source : folder / ``.npz`` / MeshSequence (or an edited FrameStore)
    params : DetectionParams, default ``DetectionParams()``
    epsilon, weights : aggregation threshold and Eq. 4.22 weights; ``epsilon="thesis"`` is the
        thesis's ``0.3 * L(M)`` (:func:`~smartshapes.fluids.aggregation.resolve_epsilon`; the set
        records the number)
    paint : {frame: (added ids, removed ids)}, the user's paint strokes (:func:`paint_stroke`)
    link_closed_open : keep aggregation edges between closed and open frame features
    workers : int, processes of the pool made here when no ``executor`` is given (default: the CPU
        count, at most 8); 1 runs in this process
    executor : concurrent.futures.Executor, optional
        Runs the tasks (a process pool, ``smartshapes.distributed.get_executor()`` for a Dask
        cluster; :mod:`smartshapes.core.executor`); not with ``workers``.
    frames : "auto", "storage" or "ship"
        Where an executor's tasks get their frames. ``"storage"``: each task reads its frames from
        the sequence's files (the sequence object holds paths only; an executor that can share it
        sends it once), so the workers must see the files at the same path. ``"ship"``: frames are
        read here and sent with their task (at most two tasks per worker in flight), for an edited
        FrameStore or files the workers cannot see. ``"auto"``: asks the workers whether they can
        read the sequence, and chooses.
    frames_per_task : int, optional
        Frames per task. Default with an executor or a pool: about 16 tasks per worker (at most 64
        frames a task), which amortises the cost per task (Dask: ~3 ms on 2 cores) yet balances the
        load and keeps what a dying worker loses small; 1 in this process.
    show_progress : bool, a progress bar on stderr

    Returns
    -------
    FeatureSet
    """
    if executor is not None and workers is not None:
        raise BadInput("give workers= (a process pool made here) or executor=, not both")
    if frames_per_task is not None and (
        isinstance(frames_per_task, bool) or not isinstance(frames_per_task, (int, np.integer)) or frames_per_task < 1
    ):
        raise BadInput(f"frames_per_task must be a whole number >= 1, got {frames_per_task!r}")
    seq = open_sequence(source)
    params = params or DetectionParams()
    paint = normalise_paint(paint, len(seq))
    if not isinstance(epsilon, str):
        resolve_epsilon(epsilon, 1.0)  # a bad number fails before the detection runs
    if frames not in FRAME_MODES:
        raise BadInput(f"frames must be one of {', '.join(FRAME_MODES)}, got {frames!r}")
    T = len(seq)
    if executor is not None:
        results = _detect_sequence(seq, params, paint, executor, frames, frames_per_task, show_progress)
    else:
        workers = max(1, min(int(min(os.cpu_count() or 1, 8) if workers is None else workers), T))
        if workers == 1:
            results = _detect_sequence(seq, params, paint, None, frames, frames_per_task, show_progress)
        else:
            with ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context()) as pool:
                results = _detect_sequence(seq, params, paint, pool, frames, frames_per_task, show_progress)
    # aggregation (4.3.3.4, Algorithm 3), here: it needs every frame's features
    frame_features = [results[t][0] for t in range(T)]
    boxes = np.array([results[t][1] for t in range(T)])
    bounds = np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
    w = tuple(float(x) for x in weights)
    epsilon = resolve_epsilon(epsilon, characteristic_length(bounds))
    feats = aggregate(frame_features, characteristic_length(bounds), epsilon=epsilon, weights=w, link_closed_open=link_closed_open)
    return FeatureSet(str(seq.source), seq.frame_numbers, params, float(epsilon), w, bounds, frame_features, feats, paint, bool(link_closed_open))


def _detect_sequence(
    seq, params: DetectionParams, paint: dict, executor: Executor | None, frames: str, frames_per_task: int | None, show_progress: bool
):
    """``{t: (frame features, bbox)}`` for every frame: the tasks of :func:`extract_features`, here or on ``executor``."""
    from smartshapes.core.executor import run_tasks, shared, worker_count

    T = len(seq)
    n = worker_count(executor)
    if frames_per_task is None:
        frames_per_task = 1 if executor is None else int(np.clip(T // (16 * n), 1, 64))
    groups = [list(range(i, min(i + int(frames_per_task), T))) for i in range(0, T, int(frames_per_task))]
    mode = _frames_mode(executor, seq, frames)
    results: dict[int, tuple] = {}
    desc = "fluids: detecting"
    with shared(executor, seq) if mode == "storage" else contextlib.nullcontext(None) as sseq:
        if mode == "storage":
            items: Any = [(sseq, g, params, {t: paint[t] for t in g if t in paint}) for g in groups]
            fn: Callable[..., list] = _detect_frames  # (or _detect_shipped below: other arguments)
            cap: int | None = None
        else:

            def shipped():
                for g in groups:
                    loaded = [(t, load_frame(seq, t)) for t in g]  # validated here, as the storage path does
                    yield [(t, f.vertices, f.faces) for t, f in loaded], params, {t: paint[t] for t in g if t in paint}

            items, fn, cap = shipped(), _detect_shipped, 2 * n
        tasks = run_tasks(
            executor,
            fn,
            items,
            total=len(groups),
            max_pending=cap,
            desc=desc,
            show_progress=show_progress,
            unit="frame",
            weights=[len(g) for g in groups],
        )
        for _, chunk in tasks:
            for t, feats, bbox in chunk:
                results[t] = (_readonly_features(feats), bbox)
    return results


def _describe_features(obj: dict, path: Path) -> dict:
    """``smartshapes info FEATURES.json``: a summary of a features file, and the set as a complex
    object (element counts per type, violations of :data:`~smartshapes.fluids.complex_object.FEATURE_CHECKS`)."""
    from smartshapes.core.coherency import summarize
    from smartshapes.fluids.complex_object import FEATURE_CHECKS, feature_set_object_from_json

    feats = obj.get("features", [])
    if not isinstance(feats, list):
        raise BadInput("features must be a list")
    lengths = sorted((int(f["last_frame"]) - int(f["first_frame"]) + 1 for f in feats), reverse=True)
    seq = obj.get("sequence", {})
    return {
        "kind": "fluids features",
        "sequence": seq.get("source"),
        "frames": seq.get("frames"),
        "features": len(feats),
        "longest": lengths[:5],
        "detection": obj.get("detection"),
        "complex_object": summarize(feature_set_object_from_json(obj, where=str(path)), FEATURE_CHECKS),
    }


def _register_describer() -> None:
    from smartshapes.core.io import JSON_DESCRIBERS

    JSON_DESCRIBERS.setdefault(FEATURES_FORMAT, _describe_features)


_register_describer()


def _recorded_sequence(path: Path, source: object) -> Path:
    """The sequence a features file records, resolved against the file's folder when relative.

    The recorded path is file content, so a message about it names the features file, not the path.
    """
    if not isinstance(source, str) or not source:
        raise BadFile(path, "records no sequence to rebuild its features from", "pass the sequence too: load_features(path, sequence=FOLDER)")
    src = Path(source)
    if not src.is_absolute() and not src.exists():
        src = path.parent / src
    if not src.exists():
        raise BadFile(path, "records a sequence that does not exist on this machine", "pass the sequence too: load_features(path, sequence=FOLDER)")
    return src


def load_features(
    path: str | os.PathLike[str],
    sequence: str | os.PathLike[str] | MeshSequence | None = None,
    *,
    workers: int | None = None,
    show_progress: bool = False,
) -> FeatureSet:
    """Read FEATURES.json and rebuild the full FeatureSet by re-running its extraction.

    ``sequence`` defaults to the source recorded in the file. The rebuilt features must match the
    file (same ids, frames and vertex counts), else :class:`BadFile` says the sequence differs.
    """
    d = load_json(path, format=FEATURES_FORMAT)  # bounded parse + schema (smartshapes.core.schemas.FEATURES)
    p = Path(path)
    if not isinstance(d, dict) or d.get("format") != FEATURES_FORMAT:
        raise BadFile(
            p,
            f"is not a features file (format {d.get('format') if isinstance(d, dict) else None!r}, expected {FEATURES_FORMAT!r})",
            "write it with 'smartshapes fluids features'",
        )
    if d.get("version") != FEATURES_VERSION:
        raise BadFile(p, f"has version {d.get('version')!r}; this smartshapes reads version {FEATURES_VERSION}")
    try:
        params = DetectionParams.from_dict(d["detection"], where=f"{p}: detection")
        agg = d["aggregation"]
        eps, weights = float(agg["epsilon"]), tuple(float(x) for x in agg["weights"])
        lco = bool(agg.get("link_closed_open", True))
        recorded = d["sequence"]
        features = d["features"]
        paint = {int(t): (np.asarray(v["add"], dtype=np.int64), np.asarray(v["remove"], dtype=np.int64)) for t, v in d.get("paint", {}).items()}
    except (KeyError, TypeError, ValueError) as e:
        raise BadFile(p, f"missing or malformed field ({type(e).__name__})", "write it again with 'smartshapes fluids features'") from None
    if sequence is not None:
        seq = open_sequence(sequence)
    else:
        seq = open_sequence(_recorded_sequence(p, recorded.get("source")))
    if len(seq) != recorded.get("frames"):
        raise BadFile(
            p, f"describes {recorded.get('frames')} frames but {seq.source} has {len(seq)}", "use the sequence the features were computed on"
        )
    fs = extract_features(seq, params, epsilon=eps, weights=weights, paint=paint, link_closed_open=lco, workers=workers, show_progress=show_progress)
    mine = [(f.id, f.first_frame, f.last_frame) for f in fs.features]
    theirs = [(int(f["id"]), int(f["first_frame"]), int(f["last_frame"])) for f in features]
    if mine != theirs:
        raise BadFile(
            p,
            f"its {len(theirs)} features do not match the {len(mine)} found again on {seq.source}",
            "the sequence changed since; run 'smartshapes fluids features' again",
        )
    return fs
