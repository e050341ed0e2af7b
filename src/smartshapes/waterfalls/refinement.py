"""Fine-scale trajectories by cost-driven midpoint displacement (thesis 4.2.2.3, Fig. 4.6, Eqs. 4.3-4.5).

A contact arc is subdivided recursively: the midpoint ``m`` of a segment ``[p_i, p_i+1]`` moves
along the top-view normal ``p`` to ``x = m + lambda p``, ``lambda in [-tau, tau]``, with
``tau = |p_i+1 - p_i| / 2``, choosing the ``lambda`` of :attr:`WaterfallParams.candidates` evenly
spaced values that minimises

    C(x) = w_g C_g(x) + w_a C_a(x) + w_r C_r(x)                                     (Eq. 4.3)

* gradient cost (Eq. 4.4) ``C_g = 1/4 (|1 + <g~ . v>| + |1 + <g~ . w>|)`` where ``<g~ . v>`` is
  the mean over the segment ``[p_i, x]`` of the unit height gradient dotted with the segment's
  top-view direction ``v`` (likewise ``w`` on ``[x, p_i+1]``). Eq. 4.4 divides the integral over
  ``theta in [0, 1]`` by a segment length; an integral over the unit parameter is already the
  mean, and dividing it by a length would make ``C_g`` scale-dependent, so we read it as that
  mean (``C_g`` in ``[0, 1]``, 0 when both halves go straight down the steepest slope);
* angle cost (Eq. 4.5) ``(a/pi)^2 + (b/pi)^2 + (c/pi)^2`` with ``a, b, c`` the top-view turning
  angles at ``p_i``, ``x`` and ``p_i+1`` (a term is 0 where the neighbour does not exist);
* random cost ``C_r = (1 + perlin2(x / L, y / L)) / 2`` in ``[0, 1]``, Perlin noise whose
  wavelength ``L`` is the length of the segment being split (so the noise is as fractal as the
  subdivision), seeded by ``params.seed``.

Segments are split until shorter than ``l = max(flow / sigma, min_detail)``. Candidates off the
terrain or over nodata are never chosen, nor candidates that would turn the path by more than
``params.max_turn`` degrees at ``p_i``, ``x`` or ``p_i+1`` (Eq. 4.5 only penalises sharp angles
with weight 0.1, which lets a strong gradient pull the path into a hairpin that folds the
ribbon over itself; the thesis's Fig. 4.6 shows no such case). When every candidate is refused
the midpoint stays. All the segments of one subdivision level are solved at
once (NumPy over segments x candidates x samples).

Heights: the fine path follows the terrain between control points: its target is
``terrain + offset`` with the control points' offsets above the terrain interpolated along each
span, and its heights are the profile closest to that target (weighted by the length each
sample stands for) that descends from each control point to the next by at least ``s_eff``
per metre of path, ``s_eff = min(min_slope, drop / (2 * path length))`` (the path is longer
than the chord used by the slope correction): the least-change isotonic regression of
:func:`~smartshapes.waterfalls.isotonic.least_change_spans` with both ends pinned, so a bump
of the terrain between two control points is cut as little as a pit is filled (the thesis's
lowering would dig every sample after a pit down to it). Control points keep their corrected
heights exactly.
"""

from __future__ import annotations

import numpy as np

from smartshapes.core.noise import perlin2
from smartshapes.waterfalls.controllers import cardinal_spline
from smartshapes.waterfalls.isotonic import least_change_spans
from smartshapes.waterfalls.params import WaterfallParams

__all__ = ["initial_path", "subdivide", "assign_heights", "refine_contact", "fall_curve", "costs"]

_Q = 5  # samples per half-segment for the gradient-cost mean


def initial_path(P: np.ndarray, spacing: float, params: WaterfallParams) -> tuple[np.ndarray, np.ndarray]:
    """The controller's cardinal spline sampled every ``<= spacing`` metres of arc length.

    Returns top-view points (m, 2) and the (m,) bool mask of samples that are control points.
    """
    P2 = np.asarray(P, dtype=np.float64)[:, :2]
    dense_k = 32
    dense, span = cardinal_spline(P2, dense_k, tension=params.tension)
    seglen = np.hypot(*np.diff(dense, axis=0).T)
    out = [P2[0]]
    ctrl = [True]
    for i in range(P2.shape[0] - 1):
        sl = slice(i * dense_k, (i + 1) * dense_k + 1)
        pts = dense[sl]
        cum = np.concatenate([[0.0], np.cumsum(seglen[i * dense_k : (i + 1) * dense_k])])
        total = cum[-1]
        n = max(1, int(np.ceil(total / max(spacing, 1e-9))))
        if n > 1:
            s = np.linspace(0, total, n + 1)[1:-1]
            out.extend(np.column_stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])]))
            ctrl.extend([False] * (n - 1))
        out.append(P2[i + 1])
        ctrl.append(True)
    return np.array(out), np.array(ctrl)


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle in [0, pi] between top-view vectors (..., 2)."""
    nu = np.linalg.norm(u, axis=-1)
    nv = np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = (u * v).sum(axis=-1) / (nu * nv)
    return np.arccos(np.clip(np.nan_to_num(c, nan=1.0), -1.0, 1.0))


def _mean_grad_dot(terrain, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Mean over ``[A, B]`` of ``g~ . (B - A)/|B - A|``; A, B (..., 2)."""
    th = (np.arange(_Q) + 0.5) / _Q
    S = A[..., None, :] + th[:, None] * (B - A)[..., None, :]
    g = terrain.unit_gradient(S.reshape(-1, 2)).reshape(S.shape)
    d = B - A
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    v = np.where(n > 1e-12, d / np.maximum(n, 1e-12), 0.0)
    return (g * v[..., None, :]).sum(axis=-1).mean(axis=-1)


def costs(terrain, P: np.ndarray, idx: np.ndarray, X: np.ndarray, wavelength: np.ndarray, params: WaterfallParams) -> np.ndarray:
    """Cost C(x) (Eq. 4.3) of candidates X (s, K, 2) for splitting segments ``[P[idx], P[idx+1]]``.

    Returns (s, K) float, ``inf`` for candidates off the terrain or over nodata.
    """
    a = P[idx][:, None, :]
    b = P[idx + 1][:, None, :]
    Ab = np.broadcast_to(a, X.shape)
    Bb = np.broadcast_to(b, X.shape)
    cg = 0.25 * (np.abs(1.0 + _mean_grad_dot(terrain, Ab, X)) + np.abs(1.0 + _mean_grad_dot(terrain, X, Bb)))  # Eq. 4.4
    n = P.shape[0]
    ang_b = _angle(X - a, b - X)
    ca = (ang_b / np.pi) ** 2  # Eq. 4.5, angle b at x
    worst = ang_b
    has_prev = idx > 0
    if has_prev.any():
        prev = P[np.maximum(idx - 1, 0)][:, None, :]
        ang_a = np.where(has_prev[:, None], _angle(a - prev, X - a), 0.0)
        ca += (ang_a / np.pi) ** 2
        worst = np.maximum(worst, ang_a)
    has_next = idx + 2 < n
    if has_next.any():
        nxt = P[np.minimum(idx + 2, n - 1)][:, None, :]
        ang_c = np.where(has_next[:, None], _angle(b - X, nxt - b), 0.0)
        ca += (ang_c / np.pi) ** 2
        worst = np.maximum(worst, ang_c)
    L = wavelength[:, None]
    cr = 0.5 * (1.0 + perlin2(X[..., 0] / L, X[..., 1] / L, seed=params.seed))
    c = params.w_g * cg + params.w_a * ca + params.w_r * cr  # Eq. 4.3
    flat = X.reshape(-1, 2)
    ok = (terrain.inside(flat) & np.isfinite(terrain.height(flat))).reshape(X.shape[:2])
    ok &= worst <= np.radians(params.max_turn)  # no hairpins: the path must not fold back on itself
    return np.where(ok, c, np.inf)


def subdivide(terrain, P: np.ndarray, is_ctrl: np.ndarray, l: float, params: WaterfallParams) -> tuple[np.ndarray, np.ndarray]:
    """Recursive midpoint displacement until every segment is shorter than ``l`` (Fig. 4.6).

    Parameters
    ----------
    P : (m, 2) float
        Starting top-view path; its points never move.
    is_ctrl : (m,) bool
        Which points are control points (carried through).
    l : float
        Detail size (metres).

    Returns
    -------
    (m', 2) path and (m',) control mask.
    """
    P = np.asarray(P, dtype=np.float64)
    is_ctrl = np.asarray(is_ctrl, dtype=bool)
    K = params.candidates
    t = np.linspace(-1.0, 1.0, K)
    for _ in range(64):
        seg = np.diff(P, axis=0)
        L = np.hypot(seg[:, 0], seg[:, 1])
        idx = np.flatnonzero(L >= l)
        if idx.size == 0:
            break
        Ls = L[idx]
        d = seg[idx] / Ls[:, None]
        normal = np.column_stack([-d[:, 1], d[:, 0]])
        m = 0.5 * (P[idx] + P[idx + 1])
        lam = (0.5 * Ls)[:, None] * t[None, :]  # tau = half the segment length
        X = m[:, None, :] + lam[..., None] * normal[:, None, :]
        C = costs(terrain, P, idx, X, Ls, params)
        best = np.argmin(C, axis=1)
        allbad = ~np.isfinite(C[np.arange(idx.size), best])
        best[allbad] = K // 2
        new = X[np.arange(idx.size), best]
        P = np.insert(P, idx + 1, new, axis=0)
        is_ctrl = np.insert(is_ctrl, idx + 1, False)
    return P, is_ctrl


def assign_heights(terrain, P: np.ndarray, is_ctrl: np.ndarray, ctrl_z: np.ndarray, params: WaterfallParams) -> np.ndarray:
    """Heights (m,) of a fine contact path: terrain + interpolated offset, monotone between control points."""
    P = np.asarray(P, dtype=np.float64)
    ci = np.flatnonzero(is_ctrl)
    z = np.empty(P.shape[0])
    h = terrain.height(P)
    h = np.where(np.isfinite(h), h, np.interp(np.arange(P.shape[0]), ci, ctrl_z))
    off_c = ctrl_z - h[ci]
    step = np.hypot(*np.diff(P, axis=0).T)
    # the target: the terrain plus the control points' offsets interpolated along each span
    S = np.concatenate([[0.0], np.cumsum(step)])
    k = np.clip(np.searchsorted(ci, np.arange(P.shape[0]), side="right") - 1, 0, ci.size - 2)
    frac = (S - S[ci[k]]) / np.maximum(S[ci[k + 1]] - S[ci[k]], 1e-300)
    target = h + off_c[k] + frac * (off_c[k + 1] - off_c[k])
    z = least_change_spans(target, step, ci, np.asarray(ctrl_z, dtype=np.float64), params.min_slope)
    return z


def refine_contact(terrain, ctrl_xyz: np.ndarray, flow: float, params: WaterfallParams, *, min_detail: float) -> tuple[np.ndarray, np.ndarray]:
    """The fine trajectory of a contact arc.

    Parameters
    ----------
    ctrl_xyz : (n, 3) float
        Corrected control points, upstream first.
    flow : float
        Arc flow (m^3/s): detail size ``l = max(flow / sigma, min_detail)``.

    Returns
    -------
    xyz : (m, 3) float
        Fine path; its first and last points are the arc's ends.
    is_ctrl : (m,) bool
    """
    l = max(flow / params.sigma, min_detail)
    P, is_ctrl = initial_path(ctrl_xyz, params.start_spacing * l, params)
    P, is_ctrl = subdivide(terrain, P, is_ctrl, l, params)
    z = assign_heights(terrain, P, is_ctrl, np.asarray(ctrl_xyz, dtype=np.float64)[:, 2], params)
    return np.column_stack([P, z]), is_ctrl


def fall_curve(top: np.ndarray, bottom: np.ndarray, samples: int) -> np.ndarray:
    """Ballistic free-fall curve (samples, 3) from ``top`` to ``bottom``: horizontal motion linear
    in time, ``z = z_top - (z_top - z_bottom) t^2`` (leaves the lip horizontally)."""
    t = np.linspace(0.0, 1.0, samples)
    top = np.asarray(top, dtype=np.float64)
    bottom = np.asarray(bottom, dtype=np.float64)
    xy = top[None, :2] + t[:, None] * (bottom[:2] - top[:2])[None]
    z = top[2] - (top[2] - bottom[2]) * t**2
    return np.column_stack([xy, z])
