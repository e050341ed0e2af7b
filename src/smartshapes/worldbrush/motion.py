"""Continuous move of a selection (thesis 3.3.2.3, Fig. 3.24): small steps, the color kept, nothing lost for good.

"When a zone is selected for moving, its color is computed and maintained through the motion
despite the change of environment ... a modified Metropolis-Hastings algorithm allowing a single
operation on the element consisting of displacing it while keeping every other element
untouched. If a better position is found this way for any element, it is kept. On the other
hand, if the probability of any point is below a threshold and no better position is found, it
is temporarily discarded."

A :class:`MoveSession` holds the motion: the *moving* elements (those inside the selection when it
started) and the *environment* (everything else), which is never edited. :meth:`MoveSession.step`
moves the zone by a small displacement:

1. every moving element is translated with the zone (the temporarily discarded ones too, at their
   place in the selection, so they can come back);
2. environment elements of the selection's types under the zone are *hidden*: they are removed
   only while the zone covers them, and are back as soon as it has passed (restored behind it);
   other types stay as fixed neighbours (a forest moved across a village keeps off the houses);
3. a discarded element whose place is acceptable again (its log acceptance product, Eq. 3.4, at
   least the threshold) is restored;
4. displacement-only Metropolis-Hastings (:data:`mh.MODE_DISPLACE`, Gaussian steps of
   ``step / sqrt(lambda)``) runs on the moving elements that the motion concerns -- those an
   environment element reaches (within the interaction range), whose surroundings change, and
   those below the threshold -- every other element is kept untouched, so the selection's
   inner arrangement (its PCF) travels rigidly;
5. an element still below the threshold is temporarily discarded.

The threshold of a type is the lowest log acceptance product its elements had at the original
place (an element is discarded only when it is worse off than any element was before the move).
:meth:`MoveSession.finish` settles the destination, hides for good the environment elements of
the selection's types still under the zone (the move replaces them), and returns the world;
moving elements still discarded then are dropped and counted.
"""

from __future__ import annotations

import math
import time

import numpy as np

from smartshapes.errors import BadInput
from smartshapes.worldbrush import mh
from smartshapes.worldbrush.synthesis import _run_type, model_tables
from smartshapes.worldbrush.world import World
from smartshapes.worldbrush.zones import Zone, rect_zone

__all__ = ["MoveSession", "move_path"]


def _translated(zone: Zone, dx: float, dy: float) -> Zone:
    if zone.rect is not None:
        x0, y0, x1, y1 = zone.rect
        return rect_zone(x0 + dx, y0 + dy, x1 + dx, y1 + dy)
    from shapely import affinity

    return Zone(affinity.translate(zone.geometry, dx, dy))


def _log_ratios(fixed_xy, fixed_kind, queries, t: int, tables, extent) -> np.ndarray:
    """log prod h (Eq. 3.4) of type-t elements at ``queries`` among the fixed elements (each query alone)."""
    logH, invw, nb, _ = tables
    Q = np.ascontiguousarray(np.asarray(queries, dtype=np.float64).reshape(-1, 2))
    if len(Q) == 0:
        return np.zeros(0)
    keep = nb[fixed_kind] > 0 if len(fixed_kind) else np.zeros(0, dtype=bool)
    FX, FK = fixed_xy[keep], fixed_kind[keep]
    radii = [nb[s] / invw[s] for s in range(len(nb)) if nb[s] > 0]
    cell = mh.grid_cell_size(radii, extent)
    grid = mh.layered_grid(extent, len(nb), cell, len(FX) + 1)
    if len(FX):
        grid.insert_many(mh.layered_points(FX, FK, cell))
    return mh.log_ratio_at(grid.arrays(), logH, invw, nb, np.zeros((1, 1)), np.array([0.0, 0.0, 1.0, 1.0]), Q, np.full(len(Q), -1, dtype=np.int64))


class MoveSession:
    """A selection being moved in small steps (see the module docstring).

    Parameters
    ----------
    world : World
    zone : Zone
        The selection (clipped to the world); it must hold elements.
    rng : numpy.random.Generator
    color : Color, optional
        The selection's color (default: learned with the pipette and calibrated).
    sweeps : int
        Displacement proposals per concerned element at each step.
    step : float
        Displacement proposal sd in units of the type's mean spacing ``1 / sqrt(lambda)``.
    """

    def __init__(self, world: World, zone: Zone, *, rng: np.random.Generator, color=None, sweeps: int = 4, step: float = 0.25):
        from smartshapes.worldbrush.color import pipette

        if not isinstance(world, World):
            raise BadInput(f"expected a World, got {type(world).__name__}")
        x0, x1, y0, y1 = world.extent
        if not zone.overlaps_extent(world.extent):
            raise BadInput(
                f"the move selection {[round(v, 6) for v in zone.extent]} (xmin, xmax, ymin, ymax) lies outside the world extent {list(world.extent)}"
            )
        R = zone.intersection(rect_zone(x0, y0, x1, y1))
        sel = R.contains(world.xy)
        if R.is_empty or not sel.any():
            raise BadInput(f"the move selection {[round(v, 6) for v in R.extent]} holds no elements")
        if isinstance(sweeps, bool) or not isinstance(sweeps, (int, np.integer)) or sweeps < 0:
            raise BadInput(f"sweeps per move step must be a whole number >= 0, got {sweeps!r}")
        self.t0 = time.perf_counter()
        if color is None:
            color = pipette(world, R, "move-selection").calibrated(rng=rng)
        self.model = color.require_model()
        self.color = color
        self.rng = rng
        self.sweeps = int(sweeps)
        self.step_sd = float(step)
        world = world.with_types(self.model.types)
        sel = R.contains(world.xy)
        self.world0 = world
        self.zone0 = R
        from smartshapes.worldbrush.graphs import clip_graphs, cut_graphs

        self.env = world.subset(~sel)
        self.moving = world.subset(sel)
        # roads and rivers inside the selection move with it; the rest stays
        self.carried = clip_graphs(world.graphs, R)
        self.env.graphs = cut_graphs(world.graphs, R) if self.carried else list(world.graphs)
        n = len(self.moving)
        self.active = np.ones(n, dtype=bool)
        self.gone = np.zeros(n, dtype=bool)  # left the world: dropped for good
        self.offset = np.zeros(2)
        self.painted = [world.type_index(t) for t in self.model.types]
        self.tables = {t: model_tables(self.model.per_type[t], world.types) for t in self.model.types}
        self.steps = 0
        self.restored = 0
        self.most_discarded = 0
        self.most_hidden = 0
        self.thresholds = self._thresholds(world, R, sel)

    # --- set-up ------------------------------------------------------------------------------
    def _thresholds(self, world: World, R: Zone, sel: np.ndarray) -> dict[int, float]:
        """Per type: the lowest finite log acceptance product of its selected elements at the original place."""
        out = {}
        for tname in self.model.types:
            t = world.type_index(tname)
            tables = self.tables[tname]
            mine = np.flatnonzero(sel & (world.kind == t))
            if len(mine) == 0:
                continue
            region = R.buffer(tables[3])
            near = region.contains(world.xy) & (world.kind <= t)
            others = near & ~np.isin(np.arange(len(world)), mine)
            lr = _log_ratios_self(world.xy[others], world.kind[others], world.xy[mine], np.arange(len(mine)), t, tables, region.extent)
            fin = lr[np.isfinite(lr)]
            out[t] = float(fin.min()) if len(fin) else -math.inf
        return out

    # --- state -------------------------------------------------------------------------------
    @property
    def zone(self) -> Zone:
        """The selection at its current place."""
        return _translated(self.zone0, float(self.offset[0]), float(self.offset[1]))

    def _visible_env(self, Z: Zone) -> np.ndarray:
        """(n_env,) bool: environment elements not hidden by the zone at its place Z."""
        hidden = np.isin(self.env.kind, self.painted) & Z.contains(self.env.xy)
        return ~hidden

    def _graphs(self) -> list:
        from smartshapes.worldbrush.graphs import translate_graphs

        return list(self.env.graphs) + translate_graphs(self.carried, float(self.offset[0]), float(self.offset[1]))

    def world(self) -> World:
        """The world as it looks now (hidden elements out, discarded ones out)."""
        vis = self._visible_env(self.zone)
        keep = self.active & ~self.gone
        return _concat(self.env.subset(vis), self.moving.subset(keep), self._graphs())

    # --- motion ------------------------------------------------------------------------------
    def step(self, delta) -> dict:
        """Move the zone by ``delta = (dx, dy)`` (one small step); returns this step's figures."""
        d = np.asarray(delta, dtype=np.float64).reshape(-1)
        if d.shape != (2,) or not np.isfinite(d).all():
            raise BadInput(f"a move step must be two finite numbers DX,DY, got {delta!r}")
        self.offset += d
        self.moving.xy[:] += d
        x0, x1, y0, y1 = self.world0.extent
        P = self.moving.xy
        out = (P[:, 0] < x0) | (P[:, 0] >= x1) | (P[:, 1] < y0) | (P[:, 1] >= y1)
        self.gone |= out
        Z = self.zone
        vis = self._visible_env(Z)
        self.most_hidden = max(self.most_hidden, int((~vis).sum()))
        restored = self._settle(Z, vis, self.sweeps, border_only=True)
        self.steps += 1
        self.restored += restored
        n_disc = int((~self.active & ~self.gone).sum())
        self.most_discarded = max(self.most_discarded, n_disc)
        return {"offset": self.offset.tolist(), "hidden": int((~vis).sum()), "discarded": n_disc, "restored": restored}

    def _settle(self, Z: Zone, vis: np.ndarray, sweeps: int, *, border_only: bool) -> int:
        """Restore, displace and discard the moving elements, type by type (steps 3-5 of the module docstring)."""
        env_xy, env_kind = self.env.xy[vis], self.env.kind[vis]
        restored = 0
        mv = self.moving
        for tname in self.model.types:
            t = self.world0.type_index(tname)
            tables = self.tables[tname]
            qr = tables[3]
            thr = self.thresholds.get(t, -math.inf)
            lam = max(self.model.per_type[tname].intensity, 1e-12)
            region = Z.buffer(qr)
            rx0, rx1, ry0, ry1 = region.extent
            live = ~self.gone
            near_env = region.contains(env_xy) & (env_kind <= t)
            lower = live & self.active & (mv.kind < t)
            # 3. restore the discarded elements whose carried place is acceptable again
            cand = np.flatnonzero(live & ~self.active & (mv.kind == t))
            if len(cand):
                same = live & self.active & (mv.kind == t)
                fx = np.vstack([env_xy[near_env], mv.xy[lower | same]])
                fk = np.concatenate([env_kind[near_env], mv.kind[lower | same]])
                lr = _log_ratios(fx, fk, mv.xy[cand], t, tables, region.extent)
                back = cand[np.isfinite(lr) & (lr >= thr - 1e-9)]
                self.active[back] = True
                restored += len(back)
            mine = np.flatnonzero(live & self.active & (mv.kind == t))
            if len(mine) == 0:
                continue
            # 4. displacement MH on the elements the motion concerns
            fx_all = np.vstack([env_xy[near_env], mv.xy[lower]])
            fk_all = np.concatenate([env_kind[near_env], mv.kind[lower]])
            if border_only:
                # untouched: the elements no environment element reaches (their neighbourhood did not change) ...
                inner = np.ones(len(mine), dtype=bool)
                if len(fx_all):
                    from scipy.spatial import cKDTree

                    dist, _ = (
                        cKDTree(env_xy[near_env]).query(mv.xy[mine], k=1, distance_upper_bound=qr)
                        if near_env.any()
                        else (np.full(len(mine), np.inf), None)
                    )
                    inner = ~np.isfinite(dist)
                if inner.any():
                    # ... unless they are below the threshold (a restored neighbour came too close)
                    inner_idx = np.flatnonzero(inner)
                    lr_in = _log_ratios_self(fx_all, fk_all, mv.xy[mine], inner_idx, t, tables, region.extent)
                    bad = ~np.isfinite(lr_in) | (lr_in < thr - 1e-9)
                    inner[inner_idx[bad]] = False
            else:
                inner = np.zeros(len(mine), dtype=bool)
            concerned = mine[~inner]
            fixed_xy = np.vstack([fx_all, mv.xy[mine[inner]]])
            fixed_kind = np.concatenate([fk_all, mv.kind[mine[inner]]])
            if len(concerned) == 0:
                continue
            pos, _, st = _run_type(
                fixed_xy,
                fixed_kind,
                Z,
                (rx0, rx1, ry0, ry1),
                t,
                tables,
                0,
                sweeps,
                mh.MODE_DISPLACE,
                self.rng,
                init=mv.xy[concerned],
                displacement=self.step_sd / math.sqrt(lam),
                saturation=self.model.per_type[tname].saturation,
            )
            order = st["origin"]
            idx = concerned[order]
            mv.xy[idx] = pos
            # 5. temporarily discard what is still below the threshold
            lr = st["log_ratio"]
            low = ~np.isfinite(lr) | (lr < thr - 1e-9)
            self.active[idx[low]] = False
        return restored

    def finish(self, *, sweeps: int = 20) -> tuple[World, dict]:
        """Settle at the destination and return ``(world, report)`` (see the module docstring)."""
        Z = self.zone
        vis = self._visible_env(Z)
        self.restored += self._settle(Z, vis, int(sweeps), border_only=True)
        self.restored += self._settle(Z, vis, 0, border_only=True)  # a last chance for the discarded ones
        keep = self.active & ~self.gone
        out = _concat(self.env.subset(vis), self.moving.subset(keep), self._graphs())
        n = len(self.moving)
        report = {
            "tool": "move",
            "by": self.offset.tolist(),
            "steps": self.steps,
            "selected": n,
            "moved": int((~self.gone).sum()),
            "kept_identity": int(keep.sum()),
            "discarded": int((~self.active & ~self.gone).sum()),
            "left_the_world": int(self.gone.sum()),
            "replaced": int((~vis).sum()),
            "graphs_carried": len(self.carried),
            "most_hidden": self.most_hidden,
            "most_discarded": self.most_discarded,
            "restored": self.restored,
            "seconds": time.perf_counter() - self.t0,
        }
        return out, report


def _log_ratios_self(fixed_xy, fixed_kind, same_xy, which, t: int, tables, extent) -> np.ndarray:
    """log prod h of same_xy[which] among fixed + all of same_xy but itself."""
    logH, invw, nb, _ = tables
    keep = nb[fixed_kind] > 0 if len(fixed_kind) else np.zeros(0, dtype=bool)
    FX, FK = fixed_xy[keep], fixed_kind[keep]
    radii = [nb[s] / invw[s] for s in range(len(nb)) if nb[s] > 0]
    cell = mh.grid_cell_size(radii, extent)
    grid = mh.layered_grid(extent, len(nb), cell, len(FX) + len(same_xy) + 1)
    if len(FX):
        grid.insert_many(mh.layered_points(FX, FK, cell))
    ids = grid.insert_many(mh.layered_points(same_xy, t, cell)) if len(same_xy) else np.zeros(0, dtype=np.int64)
    Q = np.ascontiguousarray(np.asarray(same_xy, dtype=np.float64)[which])
    return mh.log_ratio_at(grid.arrays(), logH, invw, nb, np.zeros((1, 1)), np.array([0.0, 0.0, 1.0, 1.0]), Q, np.ascontiguousarray(ids[which]))


def _concat(a: World, b: World, graphs) -> World:
    assert a.next_id is not None and b.next_id is not None  # by construction: World.__post_init__ sets next_id
    return World(
        a.extent,
        a.types,
        np.vstack([a.xy, b.xy]),
        np.concatenate([a.kind, b.kind]),
        np.concatenate([a.angle, b.angle]),
        np.concatenate([a.radius, b.radius]),
        np.concatenate([a.mark, b.mark]),
        np.concatenate([a.ids, b.ids]),
        graphs,
        dict(a.maps),
        max(a.next_id, b.next_id),
    )


def move_path(by=None, *, path=None, steps: int | None = None, spacing: float | None = None) -> np.ndarray:
    """The (N, 2) small displacements of a move: along ``path`` (drag points) or the segment ``by``.

    ``steps`` splits the path's length into that many equal steps (default: steps of at most
    ``spacing``, or one step when neither is given).
    """
    if path is None:
        if by is None:
            raise BadInput("a move needs a displacement DX,DY or a path of points")
        b = np.asarray(by, dtype=np.float64).reshape(-1)
        if b.shape != (2,) or not np.isfinite(b).all():
            raise BadInput(f"--by must be two finite numbers DX,DY, got {by!r}")
        P = np.array([[0.0, 0.0], b])
    else:
        P = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(P) < 2 or not np.isfinite(P).all():
            raise BadInput("a move path needs at least two finite points")
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    L = np.concatenate([[0.0], np.cumsum(seg)])
    if L[-1] <= 0:
        return np.zeros((0, 2))
    if steps is None:
        steps = 1 if spacing is None else max(1, int(math.ceil(L[-1] / float(spacing) - 1e-9)))
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise BadInput(f"--steps must be a whole number >= 1, got {steps!r}")
    at = np.linspace(0.0, L[-1], int(steps) + 1)
    Q = np.column_stack([np.interp(at, L, P[:, 0]), np.interp(at, L, P[:, 1])])
    return np.diff(Q, axis=0)
