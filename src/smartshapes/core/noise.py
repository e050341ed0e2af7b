"""Gradient (Perlin) noise and its fractal sums, vectorised over arrays of sample points.

Used by the procedural terrain (:mod:`smartshapes.examples.terrain`) and by the waterfall tool's
random cost term (thesis 4.2), so it lives in ``core`` (a tool never imports ``examples``). Every function evaluates all samples at once with NumPy (no Python
loop over samples; only a loop over the few octaves of a fractal sum) and is deterministic: the
permutation table and the lattice gradients come from ``np.random.default_rng(seed)``.

Conventions
-----------
* The lattice has period 256 in each coordinate (one permutation table of 256 entries).
* Gradient noise is **zero at every integer lattice point** and C2-continuous (quintic fade
  ``6t^5 - 15t^4 + 10t^3``, Perlin 2002).
* :func:`perlin2` uses unit gradients at random angles, so its raw range is
  ``[-sqrt(2)/2, sqrt(2)/2]``; it is scaled by ``sqrt(2)`` to span ``[-1, 1]``. :func:`perlin1` uses
  gradients uniform in ``[-1, 1]`` (raw range ``[-1/2, 1/2]``), scaled by 2.
* :func:`fbm2` (fractional Brownian motion) and :func:`ridged2` are normalised by the sum of their
  octave amplitudes, so they stay in ``[-1, 1]`` and ``[0, 1]``.

>>> import numpy as np
>>> float(perlin2(3.0, 7.0, seed=1))  # zero on the lattice
0.0
>>> z = fbm2(*np.meshgrid(np.linspace(0, 4, 65), np.linspace(0, 4, 65)), seed=1)
>>> z.shape, bool(np.abs(z).max() <= 1.0)
((65, 65), True)
"""

from __future__ import annotations

import functools
import numbers

import numpy as np

from smartshapes.errors import BadInput

__all__ = ["perlin1", "perlin2", "fbm2", "ridged2"]

_PERIOD = 256
_MASK = _PERIOD - 1
_SQRT2 = float(np.sqrt(2.0))


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or int(seed) < 0:
        raise BadInput(f"noise seed must be a non-negative integer, got {seed!r}")
    return int(seed)


@functools.lru_cache(maxsize=128)
def _tables(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Permutation table (512,) (doubled so ``perm[perm[i] + j]`` needs no wrap), 2D gradients (256, 2), 1D gradients (256,)."""
    rng = np.random.default_rng(seed)
    p = rng.permutation(_PERIOD).astype(np.intp)
    angles = rng.uniform(0.0, 2.0 * np.pi, _PERIOD)
    grad1 = rng.uniform(-1.0, 1.0, _PERIOD)
    perm = np.concatenate([p, p])
    grad2 = np.column_stack([np.cos(angles), np.sin(angles)])
    for a in (perm, grad2, grad1):
        a.flags.writeable = False
    return perm, grad2, grad1


def _coords(name: str, *values) -> list[np.ndarray]:
    out = []
    for label, v in zip(name.split(","), values):
        try:
            a = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise BadInput(f"noise coordinate {label} must be numbers or an array of numbers, got {type(v).__name__}") from None
        if not np.all(np.isfinite(a)):
            raise BadInput(f"noise coordinate {label} has NaN or infinite values; pass finite coordinates")
        out.append(a)
    try:
        return list(np.broadcast_arrays(*out))
    except ValueError:
        shapes = ", ".join(str(a.shape) for a in out)
        raise BadInput(f"noise coordinates ({name}) have shapes {shapes} that do not broadcast together") from None


def _fade(t: np.ndarray) -> np.ndarray:
    """Perlin's quintic interpolant 6t^5 - 15t^4 + 10t^3 (zero first and second derivatives at 0 and 1)."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def _scalar_or_array(a: np.ndarray):
    return a[()] if a.ndim == 0 else a


def perlin1(t, seed: int = 0):
    """1D gradient noise at positions ``t``.

    Parameters
    ----------
    t : float or array
        Sample positions (lattice units: integers are lattice points). Must be finite.
    seed : int
        Non-negative seed of the gradient table.

    Returns
    -------
    float or array shaped like ``t``
        Values in ``[-1, 1]``, zero at integers, C2-continuous.

    Examples
    --------
    >>> import numpy as np
    >>> v = perlin1(np.linspace(0, 10, 101), seed=3)
    >>> v.shape, float(v[0]), bool(np.abs(v).max() <= 1)
    ((101,), 0.0, True)
    """
    seed = _check_seed(seed)
    (t,) = _coords("t", t)
    perm, _, grad1 = _tables(seed)
    t0 = np.floor(t)
    f = t - t0
    i = t0.astype(np.int64) & _MASK
    g0 = grad1[perm[i]]
    g1 = grad1[perm[i + 1]]
    n0 = g0 * f  # contribution of the left lattice point
    n1 = g1 * (f - 1.0)  # of the right one
    return _scalar_or_array(2.0 * (n0 + _fade(f) * (n1 - n0)))


def perlin2(x, y, *, seed: int = 0):
    """2D gradient (Perlin) noise at points ``(x, y)``.

    Parameters
    ----------
    x, y : float or arrays
        Sample coordinates in lattice units (broadcast together). Must be finite.
    seed : int
        Non-negative seed of the permutation and gradient tables (keyword only).

    Returns
    -------
    float or array of the broadcast shape
        Values in ``[-1, 1]``; zero at integer lattice points; C2-continuous; period 256.

    Examples
    --------
    >>> import numpy as np
    >>> x, y = np.meshgrid(np.linspace(0, 8, 33), np.linspace(0, 8, 33))
    >>> n = perlin2(x, y, seed=0)
    >>> n.shape, float(n[0, 0])
    ((33, 33), 0.0)
    """
    seed = _check_seed(seed)
    x, y = _coords("x,y", x, y)
    perm, grad, _ = _tables(seed)
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = x - x0
    fy = y - y0
    xi = x0.astype(np.int64) & _MASK
    yi = y0.astype(np.int64) & _MASK
    px0 = perm[xi]
    px1 = perm[xi + 1]
    # hash of each cell corner -> gradient index
    h00 = perm[px0 + yi]
    h10 = perm[px1 + yi]
    h01 = perm[px0 + yi + 1]
    h11 = perm[px1 + yi + 1]
    gx, gy = grad[:, 0], grad[:, 1]
    n00 = gx[h00] * fx + gy[h00] * fy
    n10 = gx[h10] * (fx - 1.0) + gy[h10] * fy
    n01 = gx[h01] * fx + gy[h01] * (fy - 1.0)
    n11 = gx[h11] * (fx - 1.0) + gy[h11] * (fy - 1.0)
    u = _fade(fx)
    v = _fade(fy)
    nx0 = n00 + u * (n10 - n00)
    nx1 = n01 + u * (n11 - n01)
    return _scalar_or_array(_SQRT2 * (nx0 + v * (nx1 - nx0)))


def _check_octaves(octaves, lacunarity, gain) -> int:
    if isinstance(octaves, bool) or not isinstance(octaves, numbers.Integral) or not 1 <= int(octaves) <= 30:
        raise BadInput(f"octaves must be an integer from 1 to 30, got {octaves!r}")
    try:
        lacunarity, gain = float(lacunarity), float(gain)
    except (TypeError, ValueError):
        raise BadInput(f"lacunarity and gain must be numbers, got {lacunarity!r} and {gain!r}") from None
    if not np.isfinite(lacunarity) or lacunarity <= 0:
        raise BadInput(f"lacunarity (frequency ratio between octaves) must be > 0, got {lacunarity!r}")
    if not np.isfinite(gain) or gain <= 0:
        raise BadInput(f"gain (amplitude ratio between octaves) must be > 0, got {gain!r}")
    return int(octaves)


@functools.lru_cache(maxsize=128)
def _octave_shifts(seed: int, octaves: int) -> np.ndarray:
    """(octaves, 2) lattice shifts; octave 0 is unshifted, the others are decorrelated from it."""
    shifts = np.random.default_rng([seed, 0x0C7A]).uniform(0.0, float(_PERIOD), (octaves, 2))
    shifts[0] = 0.0
    shifts.flags.writeable = False
    return shifts


def _octaves(x, y, octaves, lacunarity, gain, seed, fn):
    seed = _check_seed(seed)
    octaves = _check_octaves(octaves, lacunarity, gain)
    x, y = _coords("x,y", x, y)
    shifts = _octave_shifts(seed, octaves)
    total = np.zeros(x.shape)
    amplitude, frequency, norm = 1.0, 1.0, 0.0
    for k in range(octaves):  # a loop over octaves, each vectorised over all samples
        n = perlin2(x * frequency + shifts[k, 0], y * frequency + shifts[k, 1], seed=seed)
        total += amplitude * fn(np.asarray(n))
        norm += amplitude
        amplitude *= gain
        frequency *= lacunarity
    return _scalar_or_array(total / norm)


def fbm2(x, y, *, octaves: int = 6, lacunarity: float = 2.0, gain: float = 0.5, seed: int = 0):
    """Fractional Brownian motion: a normalised sum of Perlin octaves.

    ``fbm(x, y) = sum_k gain^k n(lacunarity^k (x, y) + s_k) / sum_k gain^k`` where ``n`` is
    :func:`perlin2` and ``s_k`` a seeded lattice shift per octave (``s_0 = 0``, so one octave is
    exactly :func:`perlin2`).

    Parameters
    ----------
    x, y : float or arrays
        Coordinates in lattice units of the first (coarsest) octave.
    octaves : int
        Number of octaves (1 to 30).
    lacunarity : float
        Frequency ratio between successive octaves (> 0).
    gain : float
        Amplitude ratio between successive octaves (> 0); 0.5 gives a 1/f spectrum.
    seed : int
        Non-negative seed.

    Returns
    -------
    float or array of the broadcast shape, values in ``[-1, 1]``.
    """
    return _octaves(x, y, octaves, lacunarity, gain, seed, lambda n: n)


def ridged2(x, y, *, octaves: int = 6, lacunarity: float = 2.0, gain: float = 0.5, seed: int = 0):
    """Ridged noise: a normalised sum of ``(1 - |n|)^2`` octaves, sharp crests where ``n`` crosses 0.

    Same parameters as :func:`fbm2`. Returns values in ``[0, 1]`` (1 on a ridge line).
    """
    return _octaves(x, y, octaves, lacunarity, gain, seed, lambda n: (1.0 - np.abs(n)) ** 2)
