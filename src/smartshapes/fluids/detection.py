"""Detection of the regions of interest ``R^t`` of a liquid animation (thesis 4.3.3.2).

Per frame: the curvature of every vertex (Eq. 4.18), ``beta`` iterations of Laplacian diffusion
(Eq. 4.19), a threshold ``gamma`` (Eq. 4.20), then the mathematical morphology of mesh parts
(erosion, dilation, opening, closure, Eqs. 4.10-4.17, :mod:`smartshapes.core.morphology`) and the
user's paint strokes (vertices added to or removed from ``R^t`` by clicking).

Decisions where the thesis is loose (tested in ``tests/fluids/test_detection.py``):

* **Sign of curvature.** With the Laplace-Beltrami operator of :mod:`smartshapes.core.mesh`
  (``Δpos = -2 H n``, outward normals), the thesis's literal ``curv = norm · Δpos`` is ``-2H``:
  *negative* on convex crests and droplets. Since Eq. 4.20 keeps ``curv > gamma`` and the thesis
  selects crests, the default ``curvature="convex"`` uses ``curv = -norm · Δpos = 2H`` (a sphere of
  radius r gives ``2/r``). ``"thesis"`` keeps the literal sign (select troughs with gamma < 0 ...),
  ``"magnitude"`` uses ``|2H|`` (both sides of thin sheets).
* **Diffusion.** Eq. 4.19 ``curv - λ Δcurv`` with a negative semi-definite Δ would *sharpen*. The
  thesis says diffusion "decreases the spatial frequency", so Δ is read as the positive normalised
  umbrella operator ``x - mean(ring)``; with the thesis's ``λ = 1`` an iteration is plain averaging
  over the 1-ring (:func:`smartshapes.fluids.operators.umbrella_diffusion`), stable for λ in (0, 1].
* **Order of the filters.** morphology operations run in the order given, after the threshold;
  paint strokes apply last, so a painted vertex stays as painted whatever the sliders do.

:class:`FrameDetector` caches everything that does not depend on (beta, gamma): normals, mass,
curvature, the adjacency in CSR form. A slider change re-runs only diffusion, threshold and
morphology, in a few milliseconds on a 40k-vertex frame (``bench/fluids_detection.py``).
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from smartshapes.core import morphology
from smartshapes.errors import BadInput
from smartshapes.fluids import operators as ops

__all__ = ["CURVATURE_MODES", "MORPHOLOGY_OPS", "DetectionParams", "FrameDetector", "curvature"]

CURVATURE_MODES = ("convex", "thesis", "magnitude")
#: morphology operation names and their functions (Eqs. 4.12-4.17)
MORPHOLOGY_OPS = {
    "erode": morphology.erode,
    "dilate": morphology.dilate,
    "open": morphology.opening,
    "close": morphology.closure,
}


def _int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not float(value).is_integer():
        raise BadInput(f"{name} must be a whole number, got {value!r}")
    v = int(value)  # type: ignore[call-overload]
    if not lo <= v <= hi:
        raise BadInput(f"{name} must be between {lo} and {hi}, got {v}")
    return v


@dataclass(frozen=True)
class DetectionParams:
    """Parameters of the detection (thesis 4.3.3.2).

    Attributes
    ----------
    beta : int
        Number of diffusion iterations of the curvature (Eq. 4.19), 0..1000.
    gamma : float
        Threshold on the diffused curvature (Eq. 4.20), in 1/length units (1/m for the fluid data).
    lam : float
        Diffusion factor λ of Eq. 4.19, in (0, 1]; the thesis uses 1.
    morphology : tuple of (op, k)
        Operations applied in order after the threshold: ``op`` in ``erode, dilate, open, close``,
        ``k`` the order (Eqs. 4.14-4.17).
    curvature : str
        ``"convex"`` (2H, positive on crests, default), ``"thesis"`` (norm·Δpos = -2H) or
        ``"magnitude"`` (|2H|); see the module docstring.
    min_vertices : int
        Frame features (connected components of ``R^t``) with fewer vertices are dropped by the
        segmentation (spray and mesher debris); 1 keeps everything.
    """

    beta: int = 10
    gamma: float = 8.0
    lam: float = 1.0
    morphology: tuple[tuple[str, int], ...] = (("close", 3),)
    curvature: str = "convex"
    min_vertices: int = 20

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", _int("beta", self.beta, 0, 1000))
        g = self.gamma
        if isinstance(g, bool) or not isinstance(g, numbers.Real) or not np.isfinite(g):
            raise BadInput(f"gamma must be a finite number (a curvature, 1/length), got {g!r}")
        object.__setattr__(self, "gamma", float(g))
        lam = self.lam
        if isinstance(lam, bool) or not isinstance(lam, numbers.Real) or not 0 < float(lam) <= 1:
            raise BadInput(f"lam (the diffusion factor of Eq. 4.19) must be in (0, 1], got {lam!r}")
        object.__setattr__(self, "lam", float(lam))
        if self.curvature not in CURVATURE_MODES:
            raise BadInput(f"curvature must be one of {', '.join(CURVATURE_MODES)}, got {self.curvature!r}")
        ops_list = []
        for item in self.morphology:
            try:
                op, k = item
            except (TypeError, ValueError):
                raise BadInput(f"morphology steps are (operation, order) pairs, got {item!r}") from None
            if op not in MORPHOLOGY_OPS:
                raise BadInput(f"morphology operation must be one of {', '.join(MORPHOLOGY_OPS)}, got {op!r}")
            ops_list.append((str(op), _int(f"order of {op}", k, 0, 1000)))
        object.__setattr__(self, "morphology", tuple(ops_list))
        object.__setattr__(self, "min_vertices", _int("min_vertices", self.min_vertices, 1, 10**9))

    def with_(self, **changes: Any) -> "DetectionParams":
        """A copy with some fields changed (validated)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return {
            "beta": self.beta,
            "gamma": self.gamma,
            "lam": self.lam,
            "morphology": [list(m) for m in self.morphology],
            "curvature": self.curvature,
            "min_vertices": self.min_vertices,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, where: str = "detection parameters") -> "DetectionParams":
        if not isinstance(d, Mapping):
            raise BadInput(f"{where}: expected an object, got {type(d).__name__}")
        unknown = set(d) - {"beta", "gamma", "lam", "morphology", "curvature", "min_vertices"}
        if unknown:
            raise BadInput(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")
        kw = dict(d)
        if "morphology" in kw:
            m = kw["morphology"]
            if not isinstance(m, (list, tuple)):
                raise BadInput(f"{where}: morphology must be a list of [operation, order] pairs")
            kw["morphology"] = tuple(tuple(x) if isinstance(x, (list, tuple)) else x for x in m)
        return cls(**kw)


def curvature(normals: np.ndarray, mass: np.ndarray, LV: np.ndarray, mode: str = "convex") -> np.ndarray:
    """Per-vertex curvature of Eq. 4.18 from :func:`~smartshapes.fluids.operators.frame_geometry`.

    ``norm · Δpos`` with ``Δpos = LV / mass`` is ``-2H``; ``mode`` picks the sign (module docstring).
    Vertices of zero mass get 0.

    Returns
    -------
    (n,) float64, 1/length units.
    """
    inv = np.divide(1.0, mass, out=np.zeros_like(mass), where=mass > 0)
    c = np.einsum("ij,ij->i", normals, LV) * inv  # Eq. 4.18: norm . Δpos  (= -2H)
    if mode == "convex":
        return -c
    if mode == "thesis":
        return c
    if mode == "magnitude":
        return np.abs(c)
    raise BadInput(f"curvature mode must be one of {', '.join(CURVATURE_MODES)}, got {mode!r}")


@dataclass
class FrameDetector:
    """One frame's detection operators, cached, and its detection ``R^t`` for given parameters.

    Build with :meth:`from_arrays`. Attributes are read-only arrays: ``vertices`` (n, 3), ``faces``
    (m, 3), ``normals`` (n, 3), ``mass`` (n,), ``curv0`` (n,) un-diffused curvature (2H unless the mode
    says otherwise), ``indptr``/``indices`` (CSR adjacency), ``mesh_boundary`` (n,) bool.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    mass: np.ndarray
    LV: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    mesh_boundary: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_arrays(cls, V: np.ndarray, F: np.ndarray) -> "FrameDetector":
        """Compute the cached operators of the frame ``(V, F)``."""
        V = np.ascontiguousarray(V, dtype=np.float64)
        F = np.ascontiguousarray(F, dtype=np.int64)
        N, mass, LV = ops.frame_geometry(V, F)
        indptr, indices, face_count = ops.vertex_neighbours(F, len(V))
        return cls(V, F, N, mass, LV, indptr, indices, ops.mesh_boundary_vertices(indptr, face_count))

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def adjacency(self):
        """Boolean ``scipy.sparse`` adjacency (Eq. 4.11), built once."""
        if "A" not in self._cache:
            self._cache["A"] = ops.adjacency_matrix(self.indptr, self.indices)
        return self._cache["A"]

    def curvature(self, mode: str = "convex") -> np.ndarray:
        """Eq. 4.18 with the sign of ``mode``, cached."""
        key = ("curv", mode)
        if key not in self._cache:
            c = curvature(self.normals, self.mass, self.LV, mode)
            c.setflags(write=False)
            self._cache[key] = c
        return self._cache[key]

    def diffused(self, beta: int, lam: float = 1.0, mode: str = "convex") -> np.ndarray:
        """``curv^beta`` (Eq. 4.19), the last (beta, lam, mode) kept in the cache."""
        key = ("diffused", int(beta), float(lam), mode)
        hit = self._cache.get("diffused")
        if hit is not None and hit[0] == key:
            return hit[1]
        c = ops.umbrella_diffusion(self.indptr, self.indices, self.curvature(mode), int(beta), float(lam))
        c.setflags(write=False)
        self._cache["diffused"] = (key, c)
        return c

    def threshold(self, params: DetectionParams) -> np.ndarray:
        """``R^t = {n | curv^beta(n) > gamma}`` (Eq. 4.20), before morphology."""
        return self.diffused(params.beta, params.lam, params.curvature) > params.gamma  # Eq. 4.20

    def morphology(self, R: np.ndarray, steps: Iterable[tuple[str, int]]) -> np.ndarray:
        """Apply morphology steps (Eqs. 4.12-4.17) in order to the mask R."""
        A = self.adjacency
        for op, k in steps:
            if op not in MORPHOLOGY_OPS:
                raise BadInput(f"morphology operation must be one of {', '.join(MORPHOLOGY_OPS)}, got {op!r}")
            R = MORPHOLOGY_OPS[op](A, R, k)
        return R

    def detect(self, params: DetectionParams, *, paint_add=None, paint_remove=None) -> np.ndarray:
        """The region of interest ``R^t``: threshold, morphology, then paint strokes.

        Parameters
        ----------
        params : DetectionParams
        paint_add, paint_remove : (k,) int vertex indices, optional
            Vertices the user painted into / out of ``R^t`` (removal wins when a vertex is in both).

        Returns
        -------
        (n,) bool ndarray.
        """
        R = self.morphology(self.threshold(params), params.morphology)
        n = self.n_vertices
        if paint_add is not None and len(paint_add):
            R = R | _mask(paint_add, n, "paint_add")
        if paint_remove is not None and len(paint_remove):
            R = R & ~_mask(paint_remove, n, "paint_remove")
        return R


def _mask(ids: Any, n: int, name: str) -> np.ndarray:
    ids = np.asarray(ids)
    if ids.dtype.kind not in "iu" or ids.ndim != 1:
        raise BadInput(f"{name}: expected a 1-D array of vertex indices, got dtype {ids.dtype} shape {ids.shape}")
    if ids.size and (ids.min() < 0 or ids.max() >= n):
        raise BadInput(f"{name}: vertex indices must be in 0..{n - 1}, got {int(ids.min())}..{int(ids.max())}")
    m = np.zeros(n, dtype=bool)
    m[ids] = True
    return m
