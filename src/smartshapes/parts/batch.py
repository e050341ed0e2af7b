"""Batch variations of many assembly pairs, here or as tasks on an executor, deduplicated here (thesis 3.2.4).

:func:`smartshapes.parts.vary` makes up to ``count`` distinct valid variations of one input pair
(cross-object, in-object or structural). :func:`vary_many` runs it for every pair of a list, one
task per pair: the task loads its pair from storage (paths reach the workers, not meshes), runs
``vary`` with the pair's own seed, ``SeedSequence([seed, pair index])``, and returns its
variations. The caller then keeps, in pair order and within a pair in ``vary``'s order (lowest
distortion first), each variation whose typed shape graph is not isomorphic to an input of any
pair nor to a variation already kept (the :class:`~smartshapes.parts.variation.IsomorphismIndex`
that ``vary`` uses within a pair). The result depends on the pairs, the options and the seed only:
the in-process path (``executor=None``) and any ``concurrent.futures.Executor`` (a process pool, a
Dask cluster through :func:`smartshapes.distributed.get_executor`) give the same variations.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.errors import BadFile, BadInput

__all__ = ["PairResult", "ManyReport", "vary_many", "pair_seed", "read_pairs"]


def pair_seed(seed: int, index: int) -> int:
    """The ``vary`` seed of pair ``index``: independent of the worker that runs it."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1, dtype=np.uint32)[0])


@dataclass
class PairResult:
    """What one task returns: the pair's input graphs and its ``vary`` report."""

    index: int
    names: tuple[str, ...]
    input_graphs: list
    report: Any  # VariationReport


@dataclass
class ManyReport:
    """Distinct variations over all pairs, with where each came from.

    ``variations`` is a list of ``(pair index, Variation)``; ``counts`` sums the pairs' counts and
    adds ``duplicates_across_pairs`` (variations dropped on the client).
    """

    variations: list[tuple[int, Any]]
    pairs: list[PairResult]
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "count": len(self.variations),
            "pairs": len(self.pairs),
            "counts": dict(self.counts),
            "seconds": round(self.seconds, 3),
            "variations": [{"pair": i, "inputs": list(self.pairs[i].names), **v.summary()} for i, v in self.variations],
        }


def _load(spec, load_kwargs: dict):
    from smartshapes.parts.assembly import Assembly, load_assembly

    if spec is None or isinstance(spec, Assembly):
        return spec
    return load_assembly(spec, **load_kwargs)


def _vary_pair(index: int, a, b, load_kwargs: dict, vary_kwargs: dict, seed: int) -> PairResult:
    """Task: load the pair (on the worker, from storage) and run :func:`~smartshapes.parts.vary` on it."""
    from smartshapes.parts.variation import vary

    A, B = _load(a, load_kwargs), _load(b, load_kwargs)
    rep = vary(A, B, seed=seed, **vary_kwargs)
    return PairResult(index, tuple(x.name for x in (A, B) if x is not None), [x.graph for x in (A, B) if x is not None], rep)


def read_pairs(path: str | os.PathLike[str]) -> list[tuple[str, str | None]]:
    """A pairs file: one ``A [B]`` per line (paths relative to the file), ``#`` comments, blank lines skipped."""
    p = Path(path)
    if not p.is_file():
        raise BadFile(p, "does not exist or is not a file", "list one 'A.glb B.glb' pair per line")
    out = []
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise BadFile(p, f"is not UTF-8 text (byte offset {e.start})", "list one 'A.glb B.glb' pair per line") from None
    for k, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        toks = line.split()
        if "\x00" in line:
            raise BadFile(p, f"line {k} holds a NUL byte: not a pairs file", "list one 'A [B]' pair per line")
        if len(toks) > 2:
            raise BadFile(p, f"line {k} has {len(toks)} paths; a pair is 'A [B]' (no spaces in names)")
        paths = [str((p.parent / t).resolve()) if not os.path.isabs(t) else t for t in toks]
        for j, q in enumerate(paths, 1):
            if not os.path.exists(q):  # by position only: the line may not be a path at all (issue 17)
                raise BadFile(p, f"line {k}: path {j} of the pair does not exist", "paths are relative to the pairs file")
        out.append((paths[0], paths[1] if len(paths) > 1 else None))
    if not out:
        raise BadFile(p, "lists no pair", "write one 'A [B]' per line")
    return out


def vary_many(
    pairs: Sequence[tuple[Any, Any]],
    *,
    mode: str,
    count: int = 10,
    seed: int = 0,
    total: int | None = None,
    executor: Executor | None = None,
    load: dict | None = None,
    show_progress: bool = False,
    **vary_kwargs,
) -> ManyReport:
    """:func:`smartshapes.parts.vary` over many pairs (one task each), deduplicated across pairs.

    Parameters
    ----------
    pairs : sequence of (A, B)
        Paths (loaded where the task runs, with ``load`` as :func:`load_assembly` keywords) or
        Assembly objects; B may be None for ``in`` and ``structural``.
    mode, count : as ``vary`` (``count`` per pair)
    seed : int
        Pair k runs ``vary`` with :func:`pair_seed` (seed, k).
    total : int, optional
        Keep at most this many variations overall (after deduplication, in pair order).
    executor : concurrent.futures.Executor, optional
        Runs one task per pair (:mod:`smartshapes.core.executor`); None runs the pairs here, one
        after the other (the same results).
    vary_kwargs
        Any other ``vary`` option (q, max_length, rounds, validators, max_distortion, keep, change...).

    Returns
    -------
    ManyReport
    """
    from smartshapes.core.executor import run_tasks
    from smartshapes.parts.variation import MODES, IsomorphismIndex

    t0 = time.perf_counter()
    if mode not in MODES:
        raise BadInput(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    pairs = [tuple(p) + (None,) * (2 - len(tuple(p))) for p in pairs]
    if not pairs:
        raise BadInput("vary_many needs at least one pair of assemblies")
    if any(len(p) != 2 for p in pairs):
        raise BadInput("each pair is (A, B) or (A, None)")
    if mode == "cross":
        missing = [k for k, (_, b) in enumerate(pairs) if b is None]
        if missing:
            raise BadInput(f"cross-object variation needs two assemblies per pair; pair {missing[0]} has one")
    if total is not None and (isinstance(total, bool) or not isinstance(total, (int, np.integer)) or total < 1):
        raise BadInput(f"total must be a positive integer, got {total!r}")
    load = dict(load or {})
    vk = dict(vary_kwargs, mode=mode, count=count)
    items = [(k, a, b, load, vk, pair_seed(seed, k)) for k, (a, b) in enumerate(pairs)]
    results: dict[int, PairResult] = dict(run_tasks(executor, _vary_pair, items, desc="parts: pairs", show_progress=show_progress, unit="pair"))
    ordered = [results[k] for k in range(len(pairs))]
    seen = IsomorphismIndex()
    for r in ordered:
        for g in r.input_graphs:
            seen.add(g)
    kept: list[tuple[int, Any]] = []
    counts: dict[str, int] = {}
    dup = 0
    for r in ordered:
        for key, v in r.report.counts.items():
            counts[key] = counts.get(key, 0) + int(v)
        for var in r.report.variations:
            if total is not None and len(kept) >= total:
                break
            if not seen.add(var.assembly.graph):
                dup += 1
                continue
            var.assembly.graph.name = f"{mode}_p{r.index:03d}_{len(kept) + 1:04d}"
            kept.append((r.index, var))
    counts["duplicates_across_pairs"] = dup
    counts["variations"] = len(kept)
    return ManyReport(kept, ordered, counts, time.perf_counter() - t0)
