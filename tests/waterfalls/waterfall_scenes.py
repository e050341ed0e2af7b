"""Scenes for the waterfall tests: analytic terrains, the procedural valley, hand-placed networks on real DEMs."""

from __future__ import annotations

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.waterfalls.controllers import Controller, ControllerNetwork
from smartshapes.waterfalls.grid import metric_terrain

DEMS = {
    "hugo": "hugo_site.asc",
    "frontrange": "SRTMGL3_40.09_-105.56_40.209999999999994_-105.44.asc",
    "zion": "srtm.tif",
    "exploradores": "AST_L1A_00303182012144228_Z.tif",
}


def plane_terrain(shape=(64, 64), cell=1.0, slope=(0.0, -0.1), z0=100.0):
    """z = z0 + sx * x + sy * y on a grid of metre cells (y north)."""
    rows, cols = shape
    hm = Heightmap(np.zeros(shape), cell_size=(cell, cell))
    xs, ys = hm.cell_centers()
    X, Y = np.meshgrid(xs, ys)
    hm = Heightmap(z0 + slope[0] * X + slope[1] * Y, cell_size=(cell, cell), source="plane")
    return metric_terrain(hm)


def net_from(points: dict, controllers: list[tuple], params=None) -> ControllerNetwork:
    """A network from {id: (x, y) or (x, y, z)} and [(id, type, [point ids], {extra})]."""
    net = ControllerNetwork(params=params)
    for pid, p in points.items():
        if len(p) == 3:
            net.add_point(pid, p[:2], z=p[2])
        else:
            net.add_point(pid, p[:2], offset=0.0)
    for c in controllers:
        extra = c[3] if len(c) > 3 else {}
        net.add_controller(Controller(c[0], c[1], tuple(c[2]), **extra))
    return net


def hugo_network() -> ControllerNetwork:
    """Hand-placed on the Sevilleta basin: two tributaries meeting, then the outlet reach (metres, local)."""
    pts = {
        "n0": (310.0, 360.0), "n1": (420.0, 330.0), "j": (560.0, 290.0),
        "s0": (290.0, 175.0), "s1": (400.0, 215.0), "s2": (500.0, 250.0),
        "o1": (650.0, 280.0), "o2": (735.0, 272.0),
    }  # fmt: skip
    return net_from(pts, [("north", "contact", ["n0", "n1", "j"]), ("south", "contact", ["s0", "s1", "s2", "j"]), ("outlet", "contact", ["j", "o1", "o2"])])


def exploradores_network() -> ControllerNetwork:
    """Hand-placed on the San Valentin rock walls: a stream, a 276 m free fall, its pool, the outflow."""
    X = lambda c: 627175.0 + 30.0 * (c + 0.5)  # noqa: E731
    Y = lambda r: 4852085.0 - 30.0 * (r + 0.5)  # noqa: E731
    pts = {"u0": (X(170), Y(588)), "u1": (X(171), Y(593)), "top": (X(170), Y(597)), "bot": (X(170), Y(600)), "o1": (X(172), Y(610))}
    for k in range(8):
        a = 2 * np.pi * k / 8
        pts[f"q{k}"] = (X(170) + 55 * np.cos(a), Y(600) + 55 * np.sin(a))
    return net_from(
        pts,
        [
            ("stream", "contact", ["u0", "u1", "top"]),
            ("fall", "free_fall", ["top", "bot"]),
            ("plunge_pool", "pool", [f"q{k}" for k in range(8)], {"level": 2188.0}),
            ("outflow", "contact", ["bot", "o1"]),
        ],
    )


def valley_scene(seed: int = 0, shape=(129, 129)):
    """The procedural valley with a tributary, a free fall into a pool and the outflow."""
    from smartshapes.examples.terrain import fbm_terrain

    hm = fbm_terrain(shape, cell_size=10.0, seed=seed)
    T = metric_terrain(hm)
    xc = hm.meta["valley_center_x"]
    _, ys = hm.cell_centers()
    s = shape[0] / 129
    R = lambda r: int(round(r * s))  # noqa: E731
    pts = {f"a{i}": (xc[R(r)], ys[R(r)]) for i, r in enumerate([10, 30, 50, 70])}
    pts["t1"] = (xc[R(20)] + 200, ys[R(20)])
    pts["t2"] = (xc[R(40)] + 60, ys[R(40)])
    pts["f0"] = (xc[R(80)], ys[R(80)])
    cx, cy = xc[R(95)], ys[R(95)]
    for k in range(6):
        a = 2 * np.pi * k / 6
        pts[f"q{k}"] = (cx + 40 * np.cos(a), cy + 40 * np.sin(a))
    pts["f1"] = (cx, cy)
    pts["o1"] = (xc[R(115)], ys[R(115)])
    net = net_from(
        pts,
        [
            ("main", "contact", ["a0", "a1", "a2", "a3"]),
            ("trib", "contact", ["t1", "t2", "a2"]),
            ("c2", "contact", ["a3", "f0"]),
            ("fall", "free_fall", ["f0", "f1"]),
            ("pool", "pool", [f"q{k}" for k in range(6)]),
            ("out", "contact", ["q3", "o1"]),
        ],
    )
    return T, net
