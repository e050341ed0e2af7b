"""The painting tools (thesis 3.3.2.3, Fig. 3.18): paste, brush, gradient, stretch and move.

They differ in their synthesis zone (cyan in Fig. 3.18) and influence zone (green):

* :func:`paste`: a rectangle or closed polygon, optionally enlarged by a margin for influence
  (the margin's elements are neighbours, never changed, so there is no seam, Fig. 3.19);
* :func:`brush`: a stroke sampled into circular dabs; each dab synthesises its new area with the
  union of the previous dabs as influence (Fig. 3.21);
* :func:`gradient`: a rectangle cut into slices, each painted with a color interpolated between
  two colors (3.3.3) and the neighbouring slice as influence (Fig. 3.22);
* :func:`stretch`: a seam-carving cut orthogonal to the stretch direction (a minimal-density path
  through the selection), the far side moved by the stretch amount, and the opened gap filled
  with the selection's own color, the stretched selection as influence (Fig. 3.23);
* :func:`move`: the selection moves as a whole, then a displacement-only Metropolis-Hastings pass
  keeps its color among its new surroundings; elements that cannot reach a position at least as
  good as the worst one they had are discarded (Fig. 3.24). It reports how many kept their identity.

Every tool returns ``(new_world, report)``; the input world is never modified.
"""

from __future__ import annotations

import math
import time
from typing import cast

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush.color import Color, pipette, require_model
from smartshapes.worldbrush.interpolation import interpolate_colors
from smartshapes.worldbrush.synthesis import synthesize
from smartshapes.worldbrush.world import World, check_world
from smartshapes.worldbrush.zones import Zone, clip_to_world, disc_zone, polygon_zone, rect_zone

__all__ = ["paste", "brush", "gradient", "stretch", "move", "stroke_dabs", "find_seam"]


def _synthesize(*args, **kwargs) -> tuple[World, dict]:
    """:func:`~smartshapes.worldbrush.synthesis.synthesize`, whose first result is a World (it is annotated ``object``)."""
    out, rep = synthesize(*args, **kwargs)
    return cast(World, out), rep


def paste(
    world: World, color: Color, zone: Zone, *, influence: float = 0.0, rng: np.random.Generator, sweeps: int | None = None, graphs: bool | str = True
) -> tuple[World, dict]:
    """Paste ``color`` into ``zone`` (Fig. 3.19): its types inside are replaced by a new distribution.

    Parameters
    ----------
    influence : float
        Width of the influence margin around the zone (world units); 0 = no influence.
    graphs : bool or "replace"
        ``True`` (default): lay the color's graphs (roads, rivers learned with it) in the zone
        first (:func:`smartshapes.worldbrush.graphs.lay_stencil`, Fig. 3.20): the types its active
        GCFs follow, each only where the world has no graph of that type crossing the zone. Rocks
        pasted along a river keep that river and follow it by their GCF (laying the exemplar's
        river there would cut the world's into pieces). ``"replace"``: the graphs of the color's types in the zone are
        replaced by its own. ``False``: no graph is laid.
    """
    from smartshapes.worldbrush.graphs import cut_graphs, graph_types_in, lay_stencil, stencil_types

    if graphs not in (True, False, "replace"):
        raise BadInput(f"graphs must be True, False or 'replace', got {graphs!r}")
    world = check_world(world)
    model = require_model(color)
    D = clip_to_world(zone, world, "paste zone")
    inf = D.buffer(influence) if influence > 0 else None
    laid = []
    if graphs and color.graphs.get("graphs"):
        # the graph types the color's elements follow (its active GCFs): a riverbank color learned
        # where a road also ran does not lay that road
        types = set(stencil_types(color.graphs)) & {k.split(":")[2] for k in color.active if k.startswith("gcf:")}
        if graphs != "replace":
            types -= graph_types_in(world.graphs, D)
        if types:
            laid = [g for g in lay_stencil(color.graphs, D) if g.type in types]
            world = world.copy()
            world.graphs = cut_graphs(world.graphs, D, types) + laid
    out, rep = _synthesize(world, model, D, influence=inf, rng=rng, sweeps=sweeps, attributes=color.attributes)
    rep.update(tool="paste", color=color.name, influence=float(influence), graphs_laid=len(laid))
    return out, rep


#: most dabs one brush stroke may place
MAX_DABS = 100_000


def stroke_dabs(stroke, radius: float, spacing: float | None = None) -> np.ndarray:
    """Dab centres every ``spacing`` (default ``radius``) along the polyline ``stroke`` (m, 2)."""
    P = np.asarray(stroke, dtype=np.float64).reshape(-1, 2)
    if len(P) == 0 or not np.isfinite(P).all():
        raise BadInput("a brush stroke needs at least one finite point x,y")
    r = float(radius)
    if not (r > 0 and math.isfinite(r)):
        raise BadInput(f"brush radius must be a positive number, got {radius!r}")
    s = r if spacing is None else float(spacing)
    if not (s > 0 and math.isfinite(s)):
        raise BadInput(f"dab spacing must be a positive number, got {spacing!r}")
    if len(P) == 1:
        return P.copy()
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    L = np.concatenate([[0.0], np.cumsum(seg)])
    if L[-1] == 0:
        return P[:1].copy()
    if L[-1] / s > MAX_DABS:
        raise BadInput(f"a stroke of length {L[-1]:.6g} with dabs every {s:.6g} makes more than {MAX_DABS} dabs; use a larger spacing or radius")
    n = max(1, int(math.floor(L[-1] / s + 1e-9)))
    at = np.linspace(0.0, L[-1], n + 1)
    return np.column_stack([np.interp(at, L, P[:, 0]), np.interp(at, L, P[:, 1])])


def brush(
    world: World,
    color: Color,
    stroke,
    radius: float,
    *,
    spacing: float | None = None,
    rng: np.random.Generator,
    sweeps: int | None = None,
    graph: str | None = None,
) -> tuple[World, dict]:
    """Brush ``color`` along ``stroke`` (Fig. 3.21): dabs of ``radius``, influence = previous dabs.

    ``graph`` (a graph type: "road", "river") first lays the stroke itself as a graph of that type,
    so the dabs are painted around a road or a river following the color's GCFs to it.
    Returns the new world and a report with each dab's zone area, count and time.
    """
    from smartshapes.worldbrush.graphs import stroke_graph

    world = check_world(world)
    model = require_model(color)
    if graph is not None:
        g = stroke_graph(stroke, graph)
        world = world.copy()
        world.graphs = world.graphs + [g]
    centres = stroke_dabs(stroke, radius, spacing)
    done: Zone | None = None
    dabs = []
    t0 = time.perf_counter()
    for c in centres:
        disc = disc_zone(c, radius)
        if not disc.overlaps_extent(world.extent):
            continue
        disc = clip_to_world(disc, world, "brush dab")
        D = disc if done is None else disc.difference(done)
        if D.area <= 1e-12 * disc.area:
            continue
        ts = time.perf_counter()
        world, rep = _synthesize(world, model, D, influence=done, rng=rng, sweeps=sweeps, attributes=color.attributes)
        dabs.append(
            {
                "center": [float(c[0]), float(c[1])],
                "area": D.area,
                "added": sum(v["count"] for v in rep["types"].values()),
                "seconds": time.perf_counter() - ts,
            }
        )
        done = disc if done is None else done.union(disc)
    if not dabs:
        raise BadInput(f"the brush stroke never touches the world extent {list(world.extent)}")
    return world, {"tool": "brush", "color": color.name, "radius": float(radius), "dabs": dabs, "seconds": time.perf_counter() - t0, "zone": done}


def gradient(
    world: World,
    color_a: Color,
    color_b: Color,
    zone: Zone,
    slices: int,
    *,
    axis: str | None = None,
    rng: np.random.Generator,
    sweeps: int | None = None,
) -> tuple[World, dict]:
    """Paint a gradient from ``color_a`` to ``color_b`` across the rectangle ``zone`` in ``slices`` slices (Fig. 3.22).

    Slice i (from the low side of ``axis``, default the rectangle's longer side) is painted with
    the color interpolated at ``t = (i + 1/2) / slices`` and the previous slice as influence.
    """
    world = check_world(world)
    require_model(color_a), require_model(color_b)
    if zone.rect is None:
        raise BadInput("the gradient tool works on a rectangle X0,Y0,X1,Y1")
    if isinstance(slices, bool) or not isinstance(slices, (int, np.integer)) or slices < 1:
        raise BadInput(f"--slices must be a whole number >= 1, got {slices!r}")
    R = clip_to_world(zone, world, "gradient rectangle")
    assert R.rect is not None  # by construction: a rectangle clipped to the world's extent is a rectangle
    x0, y0, x1, y1 = R.rect
    if axis is None:
        axis = "x" if (x1 - x0) >= (y1 - y0) else "y"
    if axis not in ("x", "y"):
        raise BadInput(f"gradient axis must be 'x' or 'y', got {axis!r}")
    painted = set(color_a.types) | set(color_b.types)
    world = world.with_types([t for t in color_a.types + color_b.types])
    drop = np.isin(world.kind, [world.type_index(t) for t in painted]) & R.contains(world.xy)
    world = world.subset(~drop)
    edges = np.linspace(x0 if axis == "x" else y0, x1 if axis == "x" else y1, slices + 1)
    prev = None
    rep_slices = []
    t0 = time.perf_counter()
    for i in range(slices):
        t = (i + 0.5) / slices
        c = interpolate_colors(color_a, color_b, t)
        S = rect_zone(edges[i], y0, edges[i + 1], y1) if axis == "x" else rect_zone(x0, edges[i], x1, edges[i + 1])
        world, rep = _synthesize(world, c.model, S, influence=prev, rng=rng, sweeps=sweeps, attributes=c.attributes)
        rep_slices.append({"t": t, "counts": {k: v["count"] for k, v in rep["types"].items()}})
        prev = S
    return world, {
        "tool": "gradient",
        "from": color_a.name,
        "to": color_b.name,
        "axis": axis,
        "slices": rep_slices,
        "seconds": time.perf_counter() - t0,
    }


# =============================================================================================
# Stretch
# =============================================================================================


def find_seam(energy: np.ndarray) -> np.ndarray:
    """Minimal-energy 8-connected path from the first to the last row of ``energy`` (rows, cols).

    Seam carving (Avidan & Shamir 2007) by dynamic programming: one column per row, moving by
    at most one column between rows. Returns the (rows,) column indices.
    """
    E = np.asarray(energy, dtype=np.float64)
    rows, cols = E.shape
    M = E.copy()
    back = np.zeros((rows, cols), dtype=np.int64)
    for r in range(1, rows):
        prev = M[r - 1]
        left = np.concatenate([[np.inf], prev[:-1]])
        right = np.concatenate([prev[1:], [np.inf]])
        stack = np.vstack([left, prev, right])
        k = np.argmin(stack, axis=0)
        back[r] = k - 1
        M[r] += stack[k, np.arange(cols)]
    seam = np.zeros(rows, dtype=np.int64)
    seam[-1] = int(np.argmin(M[-1]))
    for r in range(rows - 1, 0, -1):
        seam[r - 1] = seam[r] + back[r, seam[r]]
    return seam


def _swap(P: np.ndarray) -> np.ndarray:
    return P[:, ::-1].copy()


def stretch(
    world: World, zone: Zone, axis: str, amount: float, *, rng: np.random.Generator, color: Color | None = None, sweeps: int | None = None
) -> tuple[World, dict]:
    """Stretch the selection ``zone`` along ``axis`` by ``amount`` (seam-carving insertion, Fig. 3.23).

    1. The selection's color is learned with the pipette (unless ``color`` is given) and calibrated.
    2. A cut orthogonal to ``axis`` is found: the minimal path through a smoothed density raster
       of the selection's elements (:func:`find_seam`), so it avoids cutting through clusters.
    3. Everything on the far side of the cut, within the selection's band across ``axis`` (up to
       the world's edge), moves by ``amount``; the world's extent grows by ``amount``.
    4. The opened gap is synthesised with that color, the stretched selection as influence.
    """
    world = check_world(world)
    if zone.rect is None:
        raise BadInput("the stretch tool works on a rectangle X0,Y0,X1,Y1")
    if axis not in ("x", "y"):
        raise BadInput(f"--axis must be x or y, got {axis!r}")
    amount = float(amount)
    if not (amount > 0 and math.isfinite(amount)):
        raise BadInput(f"--amount must be a positive distance, got {amount}")
    R = clip_to_world(zone, world, "stretch rectangle")
    t0 = time.perf_counter()
    if color is None:
        color = pipette(world, R, "stretch-selection").calibrated(rng=rng)
    model = require_model(color)
    # work in coordinates where the stretch is along u (= x for axis x, = y for axis y)
    sw = axis == "y"
    P = _swap(world.xy) if sw else world.xy.copy()
    assert R.rect is not None  # by construction: a rectangle clipped to the world's extent is a rectangle
    rx0, ry0, rx1, ry1 = R.rect
    u0, v0, u1, v1 = (ry0, rx0, ry1, rx1) if sw else (rx0, ry0, rx1, ry1)
    inside = R.contains(world.xy)
    lam = max(inside.sum(), 1) / R.area
    cell = 0.5 / math.sqrt(lam)
    nu = int(np.clip(math.ceil((u1 - u0) / cell), 8, 256))
    nv = int(np.clip(math.ceil((v1 - v0) / cell), 8, 256))
    H = np.histogram2d(P[inside, 1], P[inside, 0], bins=(nv, nu), range=((v0, v1), (u0, u1)))[0]
    from scipy.ndimage import gaussian_filter

    E = gaussian_filter(H, sigma=1.0, mode="nearest")
    # keep the cut away from the selection's sides along u
    margin = max(1, nu // 8)
    E[:, :margin] = E[:, -margin:] = E.max() + 1.0 if E.size else 1.0
    seam = find_seam(E)
    vs = v0 + (np.arange(nv) + 0.5) * (v1 - v0) / nv
    us = u0 + (seam + 0.5) * (u1 - u0) / nu
    vs = np.concatenate([[v0], vs, [v1]])
    us = np.concatenate([[us[0]], us, [us[-1]]])

    def beyond(Q: np.ndarray) -> np.ndarray:
        band = (Q[:, 1] >= v0) & (Q[:, 1] < v1)
        return band & (Q[:, 0] > np.interp(Q[:, 1], vs, us))

    move = beyond(P)
    P[move, 0] += amount
    new_xy = _swap(P) if sw else P
    graphs = []
    for g in world.graphs:
        G = _swap(g.points) if sw else g.points.copy()
        m = beyond(G)
        G[m, 0] += amount
        graphs.append(type(g)(g.type, _swap(G) if sw else G, g.closed))
    ex0, ex1, ey0, ey1 = world.extent
    extent = (ex0, ex1, ey0, ey1 + amount) if sw else (ex0, ex1 + amount, ey0, ey1)
    stretched = World(
        extent, list(world.types), new_xy, world.kind, world.angle, world.radius, world.mark, world.ids, graphs, dict(world.maps), world.next_id
    )
    gap_uv = np.vstack([np.column_stack([us, vs]), np.column_stack([us[::-1] + amount, vs[::-1]])])
    gap = polygon_zone(_swap(gap_uv) if sw else gap_uv)
    influence = rect_zone(rx0, ry0, rx1, ry1 + amount) if sw else rect_zone(rx0, ry0, rx1 + amount, ry1)
    out, rep = _synthesize(stretched, model, gap, influence=influence, rng=rng, sweeps=sweeps, attributes=color.attributes)
    seam_xy = np.column_stack([us, vs])
    return out, {
        "tool": "stretch",
        "axis": axis,
        "amount": amount,
        "moved": int(move.sum()),
        "added": sum(v["count"] for v in rep["types"].values()),
        "seam": (_swap(seam_xy) if sw else seam_xy).tolist(),
        "gap_area": gap.area,
        "seconds": time.perf_counter() - t0,
    }


# =============================================================================================
# Move
# =============================================================================================


def move(
    world: World,
    zone: Zone,
    by=None,
    *,
    rng: np.random.Generator,
    color: Color | None = None,
    path=None,
    steps: int | None = None,
    sweeps: int = 4,
    step: float = 0.25,
    settle: int = 20,
) -> tuple[World, dict]:
    """Move the elements inside ``zone`` by ``by = (dx, dy)`` (or along ``path``) in small steps, keeping their color (Fig. 3.24).

    The selection's color is learned (unless given) and calibrated; the zone then moves in
    ``steps`` equal steps along the segment ``by`` or the drag ``path`` ((m, 2) points, the
    editor's drag): a :class:`~smartshapes.worldbrush.motion.MoveSession` (see there: environment
    elements under the zone are hidden only while it covers them, moving elements that cannot
    find an acceptable place are discarded only until they can). The default step count makes
    steps of at most half the mean spacing of the selection's densest type; ``steps=1`` is one
    jump. ``sweeps`` displacement proposals per concerned element and step, ``settle`` at the
    destination.

    Returns
    -------
    world, report
        ``report["kept_identity"]`` counts the moved elements that kept their id,
        ``report["discarded"]`` those dropped at the end, ``restored`` how many times a
        discarded element came back, ``replaced`` the environment elements under the destination.
    """
    from smartshapes.worldbrush.motion import MoveSession, move_path

    world = check_world(world)
    session = MoveSession(world, zone, rng=rng, color=color, sweeps=sweeps, step=step)
    lam = max(session.model.per_type[t].intensity for t in session.model.types)
    deltas = move_path(by, path=path, steps=steps, spacing=None if steps is not None else 0.5 / math.sqrt(lam))
    for d in deltas:
        session.step(d)
    out, report = session.finish(sweeps=settle)
    return out, report
