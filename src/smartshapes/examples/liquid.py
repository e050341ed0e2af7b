"""Procedural liquid mesh sequences for the fluids tool (thesis 4.3): tests, demo and benchmarks.

All sequences are y-up (like ``shared/data/fluids``), in metres, one open height-field mesh per
frame over the square ``[-size/2, size/2]²`` of the x-z plane, faces counter-clockwise seen from
above (normals +y).

- :func:`bump_animation`: moving bumps whose true trajectories and frame ranges are known (the
  analytic test of feature extraction). Each bump is the compact C² profile
  ``h (1 - (d/r)²)³`` for ``d < r``, present with full height from its first to its last frame.
- :func:`periodic_bumps`: bumps going round closed loops while their height pulses, with a period of
  ``period`` frames (a looping, *periodic* animation, thesis 4.1.1).
- :func:`tessendorf_ocean`: a deep-water ocean after Tessendorf (2001): Phillips spectrum, FFT
  synthesis, choppy horizontal displacement (a *stationary* animation).

Each returns a :class:`LiquidExample`: ``frames`` (list of ``(V, F)``), ``fps`` and ``truth``
(whatever is known analytically), and ``save(folder)`` writes numbered NPZ frames readable by
:class:`smartshapes.core.sequence.MeshSequence`.
"""

from __future__ import annotations

import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smartshapes.errors import BadInput

__all__ = ["BumpTrack", "LiquidExample", "grid_faces", "bump_animation", "DEFAULT_BUMPS", "periodic_bumps", "tessendorf_ocean"]


def _int(name: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not float(v).is_integer() or not lo <= v <= hi:  # type: ignore[operator]
        raise BadInput(f"{name} must be a whole number in {lo}..{hi}, got {v!r}")
    return int(v)  # type: ignore[call-overload]


def _pos(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not np.isfinite(v) or v <= 0:  # type: ignore[call-overload]
        raise BadInput(f"{name} must be a positive number, got {v!r}")
    return float(v)


def grid_faces(n: int) -> np.ndarray:
    """Faces of an ``n x n`` vertex grid (vertex ``i * n + j`` at row i (z), column j (x)), normals +y."""
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    p00 = (i * n + j).ravel()
    p01 = p00 + 1  # +x
    p10 = p00 + n  # +z
    p11 = p10 + 1
    # z x x = +y: (p00, p10, p01) is counter-clockwise seen from +y
    return np.concatenate([np.stack([p00, p10, p01], 1), np.stack([p01, p10, p11], 1)]).astype(np.int64)


def _grid(size: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.linspace(-size / 2, size / 2, n)
    X, Z = np.meshgrid(x, x)  # row = z, column = x
    return X, Z


@dataclass
class LiquidExample:
    """A procedural liquid sequence: frames ``(V, F)``, frame rate and the analytic truth."""

    frames: list[tuple[np.ndarray, np.ndarray]]
    fps: float
    truth: dict = field(default_factory=dict)
    name: str = "liquid"

    def __len__(self) -> int:
        return len(self.frames)

    def save(self, folder: str | os.PathLike[str], *, overwrite: bool = True) -> Path:
        """Write ``frame_0000.npz ...`` into ``folder`` (created); returns the folder."""
        from smartshapes.core.sequence import save_sequence

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        save_sequence(self.frames, folder, overwrite=overwrite)
        return folder


@dataclass(frozen=True)
class BumpTrack:
    """One bump of :func:`bump_animation`: alive over ``first..last`` frames (inclusive).

    ``start`` (x, z) is its centre at ``first``; it moves by ``velocity`` (x, z) per frame.
    """

    first: int
    last: int
    start: tuple[float, float]
    velocity: tuple[float, float]
    radius: float = 0.15
    height: float = 0.08

    def centre(self, t: int) -> np.ndarray:
        return np.asarray(self.start, dtype=np.float64) + (t - self.first) * np.asarray(self.velocity, dtype=np.float64)


#: three bumps in separate lanes; births are far from deaths
DEFAULT_BUMPS = (
    BumpTrack(0, 29, (-0.6, -0.5), (0.03, 0.0)),
    BumpTrack(5, 39, (0.6, 0.3), (-0.025, 0.0)),
    BumpTrack(12, 35, (-0.7, 0.6), (0.0, -0.03)),
)


def _bump_height(X: np.ndarray, Z: np.ndarray, c: np.ndarray, r: float, h: float) -> np.ndarray:
    d2 = ((X - c[0]) ** 2 + (Z - c[1]) ** 2) / (r * r)
    return np.where(d2 < 1.0, h * (1.0 - np.minimum(d2, 1.0)) ** 3, 0.0)


def bump_animation(*, frames: int = 40, size: float = 2.0, resolution: int = 128, bumps=DEFAULT_BUMPS, fps: float = 30.0) -> LiquidExample:
    """A flat liquid surface with moving bumps of known trajectories (the analytic test animation).

    Parameters
    ----------
    frames : int, number of frames
    size : float, side of the square surface, m
    resolution : int, vertices per side (``resolution²`` vertices per frame)
    bumps : sequence of BumpTrack
    fps : float

    Returns
    -------
    LiquidExample whose ``truth["bumps"]`` lists, per bump, ``first``, ``last``, ``radius`` and
    ``centres`` ((last - first + 1, 3) x, y, z of the bump's top).
    """
    T = _int("frames", frames, 1, 100000)
    n = _int("resolution", resolution, 3, 4096)
    size = _pos("size", size)
    X, Z = _grid(size, n)
    F = grid_faces(n)
    out = []
    for t in range(T):
        Y = np.zeros_like(X)
        for b in bumps:
            if b.first <= t <= b.last:
                Y = Y + _bump_height(X, Z, b.centre(t), b.radius, b.height)
        out.append((np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1), F))
    truth = {
        "bumps": [
            {
                "first": b.first,
                "last": min(b.last, T - 1),
                "radius": b.radius,
                "centres": np.array([[*b.centre(t)[:1], b.height, b.centre(t)[1]] for t in range(b.first, min(b.last, T - 1) + 1)]),
            }
            for b in bumps
            if b.first < T
        ]
    }
    return LiquidExample(out, float(fps), truth, "bumps")


def periodic_bumps(*, period: int = 12, cycles: int = 4, size: float = 2.0, resolution: int = 64, fps: float = 30.0) -> LiquidExample:
    """Two bumps going round ellipses with pulsing heights, period ``period`` frames, ``cycles`` times.

    Frame ``t`` and frame ``t + period`` are identical: the animation loops (periodic, 4.1.1).
    """
    P = _int("period", period, 2, 10000)
    C = _int("cycles", cycles, 1, 1000)
    n = _int("resolution", resolution, 3, 4096)
    size = _pos("size", size)
    X, Z = _grid(size, n)
    F = grid_faces(n)
    out = []
    for t in range(P * C):
        ph = 2 * np.pi * t / P
        Y = np.zeros_like(X)
        for k, (cx, cz) in enumerate(((-0.4, 0.0), (0.45, 0.1))):
            a = ph + k * np.pi / 2
            c = np.array([cx + 0.25 * np.cos(a), cz + 0.12 * np.sin(a)])
            Y += _bump_height(X, Z, c, 0.2, 0.05 + 0.04 * np.sin(a))
        out.append((np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1), F))
    return LiquidExample(out, float(fps), {"period": P}, "periodic")


def tessendorf_ocean(
    *,
    frames: int = 60,
    size: float = 4.0,
    resolution: int = 96,
    wind_speed: float = 2.5,
    wind_direction: float = 0.0,
    amplitude: float = 0.02,
    choppiness: float = 0.8,
    fps: float = 60.0,
    seed: int = 0,
) -> LiquidExample:
    """A procedural deep-water ocean patch (Tessendorf 2001, "Simulating Ocean Water").

    Phillips spectrum ``P(k) = A exp(-1/(k L)²) / k⁴ |k̂·ŵ|² exp(-k² ℓ²)`` with ``L = V²/g`` and the
    small-wave cut-off ``ℓ = L / 1000``; ``h̃0 = (ξr + i ξi) sqrt(P / 2)``, dispersion ``ω = sqrt(g k)``,
    ``h̃(k, t) = h̃0(k) e^{iωt} + conj(h̃0(-k)) e^{-iωt}``, heights by inverse FFT and the choppy
    horizontal displacement ``D = Σ -i (k/|k|) h̃ e^{ik·x}`` scaled by ``choppiness``. The spectrum
    is rescaled so that the RMS height is ``amplitude`` metres.

    Parameters
    ----------
    frames, size (m), resolution (FFT grid, vertices per side), wind_speed (m/s),
    wind_direction (radians in the x-z plane), amplitude (RMS height, m), choppiness (0 = none),
    fps, seed (the random phases; a numpy Generator seeded with it).

    Returns
    -------
    LiquidExample with ``truth = {"rms_height": amplitude}``.
    """
    T = _int("frames", frames, 1, 100000)
    n = _int("resolution", resolution, 4, 2048)
    size = _pos("size", size)
    V = _pos("wind_speed", wind_speed)
    amplitude = _pos("amplitude", amplitude)
    if not np.isfinite(choppiness) or choppiness < 0:
        raise BadInput(f"choppiness must be >= 0, got {choppiness!r}")
    rng = np.random.default_rng(_int("seed", seed, 0, 2**63 - 1))
    g = 9.81
    k1 = 2 * np.pi * np.fft.fftfreq(n, d=size / n)
    KX, KZ = np.meshgrid(k1, k1)  # row = z, column = x
    k = np.hypot(KX, KZ)
    ks = np.where(k == 0, 1.0, k)
    Lw = V * V / g
    w = np.array([np.cos(wind_direction), np.sin(wind_direction)])
    kdotw = (KX * w[0] + KZ * w[1]) / ks
    P = np.exp(-1.0 / (ks * Lw) ** 2) / ks**4 * kdotw**2 * np.exp(-((ks * Lw / 1000.0) ** 2))
    P[k == 0] = 0.0
    xi = rng.standard_normal((2, n, n))
    h0 = (xi[0] + 1j * xi[1]) * np.sqrt(P / 2)
    # h0(-k): index -i mod n
    h0m = np.conj(np.roll(np.flip(h0, axis=(0, 1)), 1, axis=(0, 1)))
    omega = np.sqrt(g * k)
    x = np.linspace(-size / 2, size / 2, n, endpoint=False)
    X, Z = np.meshgrid(x, x)
    F = grid_faces(n)
    heights, dxs, dzs = [], [], []
    for t in range(T):
        time = t / fps
        ht = h0 * np.exp(1j * omega * time) + h0m * np.exp(-1j * omega * time)
        heights.append(np.real(np.fft.ifft2(ht)))
        dxs.append(np.real(np.fft.ifft2(-1j * KX / ks * ht)))
        dzs.append(np.real(np.fft.ifft2(-1j * KZ / ks * ht)))
    H = np.array(heights)
    scale = amplitude / max(float(np.sqrt(np.mean(H**2))), 1e-300)
    out = []
    for t in range(T):
        Vt = np.stack([(X + choppiness * scale * dxs[t]).ravel(), (scale * H[t]).ravel(), (Z + choppiness * scale * dzs[t]).ravel()], axis=1)
        out.append((Vt, F))
    return LiquidExample(out, float(fps), {"rms_height": amplitude}, "ocean")
