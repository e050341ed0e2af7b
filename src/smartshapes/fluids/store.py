"""An editable, memory-light liquid animation: a base sequence plus the frames an edit replaced.

The editor keeps its document immutable so that undo can share arrays between states: a
:class:`FrameStore` reads unchanged frames from its base (a lazily loaded
:class:`~smartshapes.core.sequence.MeshSequence` or a list of arrays) and holds only the frames
that cut / paste produced. :meth:`with_frames` returns a new store; nothing is modified in place.
It offers the part of the ``MeshSequence`` interface the fluids functions use (``len``,
indexing to :class:`~smartshapes.core.sequence.Frame`, ``source``, ``frame_numbers``, ``gaps``,
``format``, ``paths``), and pickles (for the process pool) with its replaced frames.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from smartshapes.core.io import check_mesh_arrays
from smartshapes.core.sequence import Frame, MeshSequence
from smartshapes.errors import BadInput

__all__ = ["FrameStore"]


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


class FrameStore:
    """Frames of a liquid animation: ``base`` frames, some replaced by ``overrides``.

    Parameters
    ----------
    base : MeshSequence, a folder / ``.npz`` path, or a list of (V, F) pairs
    overrides : {frame index: (V, F)}
    name : str, shown as the source
    """

    def __init__(self, base, overrides: Mapping[int, tuple[np.ndarray, np.ndarray]] | None = None, *, name: str | None = None):
        if isinstance(base, (str, os.PathLike)):
            base = MeshSequence(base, cache_size=16)
        if isinstance(base, MeshSequence):
            self._seq: MeshSequence | None = base
            self._list: list | None = None
            n = len(base)
            self._numbers = base.frame_numbers
            src = str(base.source)
        else:
            frames = list(base)
            if not frames:
                raise BadInput("a frame store needs at least one frame")
            self._seq = None
            self._list = [tuple(_ro(a) for a in check_mesh_arrays(V, F, what=f"frame {k}")) for k, (V, F) in enumerate(frames)]
            n = len(self._list)
            self._numbers = list(range(n))
            src = "<memory>"
        self._n = n
        self.name = name or src
        self.overrides: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for t, (V, F) in (overrides or {}).items():
            if not 0 <= int(t) < n:
                raise BadInput(f"frame {t} is outside 0..{n - 1}")
            V, F = check_mesh_arrays(V, F, what=f"frame {t}")
            self.overrides[int(t)] = (_ro(V), _ro(F))

    # --- the MeshSequence interface used by the fluids functions -------------------------------
    def __len__(self) -> int:
        return self._n

    def __getitem__(self, t: int) -> Frame:
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)):
            raise BadInput(f"frame index must be an integer, got {type(t).__name__}")
        t = int(t) + self._n if t < 0 else int(t)
        if not 0 <= t < self._n:
            raise IndexError(f"frame index {t} out of range for {self._n} frames")
        if t in self.overrides:
            V, F = self.overrides[t]
            return Frame(V, F, t, f"{self.name}[edited frame {t}]", self._numbers[t])
        if self._seq is not None:
            return self._seq[t]  # type: ignore[return-value]
        V, F = self._list[t]  # type: ignore[index]
        return Frame(V, F, t, f"{self.name}[frame {t}]", t)

    def __iter__(self):
        for t in range(self._n):
            yield self[t]

    @property
    def source(self) -> Path:
        return Path(self.name)

    @property
    def frame_numbers(self) -> list[int]:
        return list(self._numbers)

    @property
    def gaps(self) -> list[int]:
        return self._seq.gaps if self._seq is not None else []

    @property
    def format(self) -> str:
        return self._seq.format if self._seq is not None else ".npz"

    @property
    def paths(self) -> list[str]:
        return self._seq.paths if self._seq is not None else [f"frame_{k:04d}.npz" for k in range(self._n)]

    # --- edits ---------------------------------------------------------------------------------
    def with_frames(self, frames: Mapping[int, tuple[np.ndarray, np.ndarray]] | Iterable[tuple[np.ndarray, np.ndarray]]) -> "FrameStore":
        """A new store where the given frames replace the current ones.

        ``frames`` is a mapping {index: (V, F)}, or an iterable of every frame in order (frames equal
        to the current ones, same array objects, stay shared).
        """
        new = object.__new__(FrameStore)
        new.__dict__.update(self.__dict__)
        new.overrides = dict(self.overrides)
        items = frames.items() if isinstance(frames, Mapping) else enumerate(frames)
        for t, (V, F) in items:
            cur = self[t]
            if V is cur.vertices and F is cur.faces:
                continue
            V, F = check_mesh_arrays(V, F, what=f"frame {t}")
            new.overrides[int(t)] = (_ro(V), _ro(F))
        return new

    @property
    def edited(self) -> list[int]:
        """Frames replaced by edits."""
        return sorted(self.overrides)

    def __repr__(self) -> str:
        return f"FrameStore({self.name!r}, frames={self._n}, edited={len(self.overrides)})"
