"""Feature extraction of long liquid sequences on a Dask cluster (thesis 4.3.3, 4.3.7).

The per-frame work of :func:`smartshapes.fluids.extraction.extract_features`, detection (4.3.3.2)
and segmentation (4.3.3.3), is independent from frame to frame, so each frame (or each group of
``frames_per_task`` frames) is one Dask task; aggregation (4.3.3.4, Algorithm 3) needs every
frame's features and runs on the client. The tasks call the very functions of the local path
(:func:`~smartshapes.fluids.extraction.detect_frame`) on the same float64 arrays, and the client
assembles them exactly as ``extract_features`` does, so the feature set is identical bit for bit,
whatever the number of workers or the order in which tasks finish.

Where frames are read
---------------------
``frames="storage"``: each task reads its frame from the sequence's files (the sequence object
holds paths only; it reaches the workers once, as a task result they share), so no frame goes
through the scheduler. Workers must see the files at the same path (a shared or replicated
filesystem). ``frames="ship"``: the client reads each frame and sends its arrays with the task
(at most two tasks per worker in flight); this is for sequences that exist only on the client (an
edited :class:`~smartshapes.fluids.store.FrameStore`) or files the workers cannot see.
``frames="auto"`` (default) asks every worker whether it can read the sequence and chooses.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from smartshapes.core.sequence import MeshSequence
from smartshapes.distributed.cluster import DaskError, run_tasks, worker_count
from smartshapes.errors import BadInput

__all__ = ["extract_features_distributed", "FRAME_MODES"]

log = logging.getLogger("smartshapes")

FRAME_MODES = ("auto", "storage", "ship")


# --- tasks (run on the workers) ------------------------------------------------------------------
def _identity(x):
    return x


def _detect_frames(seq: MeshSequence, frames: list[int], params, paint: dict) -> list[tuple[int, list, np.ndarray]]:
    """Task: detection + segmentation of ``frames`` of ``seq``, read from storage on the worker."""
    from smartshapes.fluids.extraction import detect_frame

    return [(t, *detect_frame(seq, t, params, paint.get(t))) for t in frames]  # type: ignore[misc]


def _detect_arrays(frames: list[tuple[int, np.ndarray, np.ndarray]], params, paint: dict) -> list[tuple[int, list, np.ndarray]]:
    """Task: detection + segmentation of frames whose arrays were shipped from the client."""
    from smartshapes.fluids.detection import FrameDetector
    from smartshapes.fluids.segmentation import segment

    out = []
    for t, V, F in frames:
        # the body of extraction.detect_frame, after its load_frame (done on the client)
        det = FrameDetector.from_arrays(V, F)
        add, rem = paint.get(t, (None, None))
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
        out.append((t, feats, np.stack([det.vertices.min(axis=0), det.vertices.max(axis=0)])))
    return out


def _can_read(paths: list[str]) -> bool:
    """Task run on every worker by ``client.run``: can it open the sequence's files?"""
    return all(os.access(p, os.R_OK) for p in paths)


# --- client side ---------------------------------------------------------------------------------
def _frames_mode(client, seq, frames: str) -> str:
    if frames not in FRAME_MODES:
        raise BadInput(f"frames must be one of {', '.join(FRAME_MODES)}, got {frames!r}")
    if not isinstance(seq, MeshSequence):  # an edited FrameStore lives in this process only
        if frames == "storage":
            raise BadInput(f"{type(seq).__name__} {seq.source}: an edited sequence exists only here; use frames='ship' (or 'auto')")
        return "ship"
    if frames == "ship":
        return "ship"
    paths = sorted({str(seq.source), seq.paths[0], seq.paths[-1]})
    seen = client.run(_can_read, paths)
    blind = [w for w, ok in seen.items() if not ok]
    if not blind:
        return "storage"
    if frames == "storage":
        raise DaskError(
            f"{len(blind)} of {len(seen)} Dask workers cannot read {seq.source} (e.g. {blind[0]}); put the sequence on a "
            "filesystem every worker sees at the same path, or ship the frames (frames='ship')"
        )
    log.info("fluids: %d of %d Dask workers cannot read %s; shipping frames from the client", len(blind), len(seen), seq.source)
    return "ship"


def _readonly_features(feats: list) -> list:
    for ff in feats:  # as segment() leaves them (pickling drops the flag)
        for a in (ff.vertex_ids, ff.centroid):
            if a.flags.writeable:
                a.setflags(write=False)
    return feats


def extract_features_distributed(
    source,
    params=None,
    *,
    client,
    epsilon: float | None = None,
    weights: Sequence[float] | None = None,
    paint=None,
    link_closed_open: bool = True,
    frames: str = "auto",
    frames_per_task: int | None = None,
    show_progress: bool = True,
):
    """:func:`smartshapes.fluids.extract_features` with the per-frame work as Dask tasks.

    Parameters
    ----------
    source : folder / ``.npz`` / MeshSequence / FrameStore
    params : DetectionParams, default ``DetectionParams()``
    client : distributed.Client
        From :func:`smartshapes.distributed.dask_client` or any client of the user's.
    epsilon, weights, paint, link_closed_open
        As in ``extract_features`` (aggregation threshold, Eq. 4.22 weights, paint strokes).
    frames : "auto", "storage" or "ship"
        Where the workers get frames from (module docstring).
    frames_per_task : int, optional
        Frames per task. Default: about 16 tasks per worker (at most 64 frames a task), which
        amortises Dask's cost per task (~3 ms on 2 cores) yet balances the load and keeps what a
        dying worker loses small; 1 gives one task per frame.
    show_progress : bool
        A progress bar driven by the tasks' completion.

    Returns
    -------
    FeatureSet
        Equal to the local path's, bit for bit (frame features, vertex ids, space-time features).
    """
    from smartshapes.fluids.aggregation import DEFAULT_EPSILON, DEFAULT_WEIGHTS, aggregate, resolve_epsilon
    from smartshapes.fluids.detection import DetectionParams
    from smartshapes.fluids.extraction import FeatureSet, characteristic_length, load_frame, normalise_paint, open_sequence

    epsilon = DEFAULT_EPSILON if epsilon is None else epsilon
    weights = DEFAULT_WEIGHTS if weights is None else weights
    if frames_per_task is not None and (
        isinstance(frames_per_task, bool) or not isinstance(frames_per_task, (int, np.integer)) or frames_per_task < 1
    ):
        raise BadInput(f"frames_per_task must be a whole number >= 1, got {frames_per_task!r}")
    seq = open_sequence(source)
    params = params or DetectionParams()
    paint = normalise_paint(paint, len(seq))  # the same validation as extract_features
    T = len(seq)
    if frames_per_task is None:
        frames_per_task = int(np.clip(T // (16 * max(1, worker_count(client))), 1, 64))
    groups = [list(range(i, min(i + int(frames_per_task), T))) for i in range(0, T, int(frames_per_task))]
    mode = _frames_mode(client, seq, frames)
    if mode == "storage":
        shared_seq = client.submit(_identity, seq, pure=False, key=f"smartshapes-sequence-{os.getpid()}-{id(seq):x}")
        items: Any = ((shared_seq, g, params, {t: paint[t] for t in g if t in paint}) for g in groups)
        fn, cap = _detect_frames, None
    else:

        def shipped():
            for g in groups:
                loaded = [(t, load_frame(seq, t)) for t in g]  # validated here, as the local path does
                yield [(t, f.vertices, f.faces) for t, f in loaded], params, {t: paint[t] for t in g if t in paint}

        items, fn, cap = shipped(), _detect_arrays, 2 * max(1, worker_count(client))  # type: ignore[assignment]
    results: dict[int, tuple] = {}
    try:
        for _, chunk in run_tasks(
            client,
            fn,
            items,
            total=len(groups),
            max_pending=cap,
            desc="fluids: detecting (dask)",
            show_progress=show_progress,
            unit="frame",
            weights=[len(g) for g in groups],
        ):
            for t, feats, bbox in chunk:
                results[t] = (_readonly_features(feats), bbox)
    finally:
        if mode == "storage":
            shared_seq.release()
    # aggregation on the client: the tail of extract_features, unchanged
    frame_features = [results[t][0] for t in range(T)]
    boxes = np.array([results[t][1] for t in range(T)])
    bounds = np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
    w = tuple(float(x) for x in weights)
    epsilon = resolve_epsilon(epsilon, characteristic_length(bounds))  # a number, or "thesis" (0.3 L(M))
    feats = aggregate(frame_features, characteristic_length(bounds), epsilon=epsilon, weights=w, link_closed_open=link_closed_open)
    return FeatureSet(str(seq.source), seq.frame_numbers, params, float(epsilon), w, bounds, frame_features, feats, paint, bool(link_closed_open))  # type: ignore[arg-type]
