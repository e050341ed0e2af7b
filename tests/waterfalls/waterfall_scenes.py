"""Scenes for the waterfall tests: analytic terrains, the procedural valley, hand-placed networks on real DEMs."""

from __future__ import annotations

import numpy as np

from smartshapes.core.heightmap import Heightmap
from smartshapes.waterfalls.controllers import Controller, ControllerNetwork
from smartshapes.waterfalls.grid import metric_terrain
from smartshapes.waterfalls.params import WaterfallParams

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
    return net_from(
        pts, [("north", "contact", ["n0", "n1", "j"]), ("south", "contact", ["s0", "s1", "s2", "j"]), ("outlet", "contact", ["j", "o1", "o2"])]
    )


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
    """The procedural valley with a tributary, a free fall into a pool and the outflow (rivers of 30 and 10 m^3/s: 13-25 m wide on 10 m cells)."""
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
            ("main", "contact", ["a0", "a1", "a2", "a3"], {"flow": 30.0}),
            ("trib", "contact", ["t1", "t2", "a2"], {"flow": 10.0}),
            ("c2", "contact", ["a3", "f0"]),
            ("fall", "free_fall", ["f0", "f1"]),
            ("pool", "pool", [f"q{k}" for k in range(6)]),
            ("out", "contact", ["q3", "o1"]),
        ],
        WaterfallParams(max_flow=100.0),
    )
    return T, net


# ------------------------------------------------------------------------------------------
# Scenes of the joins that used to be open (fall at a branch, fall over a pool lip, fall into
# a pool, very acute confluences) and of the falls of every type (particles)
# ------------------------------------------------------------------------------------------

_EX = lambda c: 627175.0 + 30.0 * (c + 0.5)  # noqa: E731  exploradores column -> x
_EY = lambda r: 4852085.0 - 30.0 * (r + 0.5)  # noqa: E731  exploradores row -> y


def _ring(cx, cy, radius, n, prefix="q"):
    return {f"{prefix}{k}": (cx + radius * np.cos(2 * np.pi * k / n), cy + radius * np.sin(2 * np.pi * k / n)) for k in range(n)}


def exploradores_branch_fall_network() -> ControllerNetwork:
    """San Valentin: two streams meet at the cliff edge and fall together (a fall from a 3-arc branch) into a pool."""
    pts = {
        "u0": (_EX(170), _EY(584)),
        "u1": (_EX(171), _EY(590)),
        "w0": (_EX(176), _EY(590)),
        "w1": (_EX(179), _EY(594)),
        "top": (_EX(171), _EY(596)),
    }
    pts["bot"] = (_EX(171), _EY(604))
    pts["o1"] = (_EX(173), _EY(614))
    pts.update(_ring(_EX(171), _EY(604), 80.0, 8))
    return net_from(
        pts,
        [
            ("west", "contact", ["u0", "u1", "top"]),
            ("east", "contact", ["w0", "w1", "top"]),
            ("fall", "free_fall", ["top", "bot"]),
            ("plunge_pool", "pool", [f"q{k}" for k in range(8)]),
            ("outflow", "contact", ["bot", "o1"]),
        ],
    )


def exploradores_pool_fall_network() -> ControllerNetwork:
    """San Valentin: a stream fills a pool on the plateau, which spills over its lip as a free fall into a plunge pool."""
    pts = {"u0": (_EX(173), _EY(582)), "u1": (_EX(174), _EY(588))}
    pts.update(_ring(_EX(174), _EY(594), 75.0, 8, "p"))
    pts["lip"] = (_EX(174), _EY(594) - 75.0)
    pts["bot"] = (_EX(174), _EY(602))
    pts.update(_ring(_EX(174), _EY(602), 80.0, 8))
    pts["o1"] = (_EX(176), _EY(612))
    return net_from(
        pts,
        [
            ("stream", "contact", ["u0", "u1", "p2"]),
            ("upper_pool", "pool", [f"p{k}" for k in range(8)]),
            ("spill", "free_fall", ["lip", "bot"]),
            ("plunge_pool", "pool", [f"q{k}" for k in range(8)]),
            ("outflow", "contact", ["bot", "o1"]),
        ],
    )


def hugo_acute_network(angle_deg: float = 10.0, length: float = 330.0) -> ControllerNetwork:
    """Sevilleta basin: two tributaries of ``length`` metres meeting at ``angle_deg`` at j, then the outlet reach."""
    j = np.array([560.0, 290.0])
    a = np.radians(angle_deg)
    d1 = np.array([-np.cos(a / 2), np.sin(a / 2)])
    d2 = np.array([-np.cos(a / 2), -np.sin(a / 2)])
    pts = {"j": tuple(j), "o1": (650.0, 280.0), "o2": (735.0, 272.0)}
    for name, d in (("a", d1), ("b", d2)):
        pts[f"{name}0"] = tuple(j + length * d)
        pts[f"{name}1"] = tuple(j + 0.5 * length * d)
    return net_from(pts, [("north", "contact", ["a0", "a1", "j"]), ("south", "contact", ["b0", "b1", "j"]), ("outlet", "contact", ["j", "o1", "o2"])])


def cliff_terrain(shape=(120, 100), cell=1.0, edge_y=60.0, drop=40.0):
    """A plateau north of ``y = edge_y`` (gentle 2 % slope south) over a ``drop`` metre cliff, then a 2 % slope south."""
    rows, cols = shape
    hm = Heightmap(np.zeros(shape), cell_size=(cell, cell))
    xs, ys = hm.cell_centers()
    X, Y = np.meshgrid(xs, ys)
    z = 100.0 + 0.02 * Y + drop / (1.0 + np.exp(-(Y - edge_y) / 0.8))
    return metric_terrain(Heightmap(z, cell_size=(cell, cell), source="cliff"))


def cliff_fall_network(kind: str, *, flow: float = 2.0, angle_deg: float = 10.0) -> ControllerNetwork:
    """Analytic scenes over :func:`cliff_terrain`; ``kind`` is one of

    ``"branch"`` (two streams meet at the edge and fall together), ``"split"`` (a stream splits at
    the edge: a contact goes on along the plateau, a fall goes down), ``"pool_lip"`` (a pool on
    the plateau spills over the edge), ``"into_pool"`` (a fall lands inside a pool), ``"acute"``
    (two contacts meeting at ``angle_deg`` on the lower slope), ``"fall"`` (one stream, one fall
    of 26 m horizontal run landing on a contact, for the particles of the fall's type).
    """
    from smartshapes.waterfalls.params import WaterfallParams

    params = WaterfallParams(max_width_cells=6.0)  # ribbons at most 6 m wide on the 1 m grid
    if kind == "branch":
        pts = {"a0": (30.0, 110.0), "b0": (70.0, 110.0), "top": (50.0, 62.0), "bot": (50.0, 40.0), "o": (50.0, 8.0)}
        ctrl = [
            ("a", "contact", ["a0", "top"], {"flow": flow}),
            ("b", "contact", ["b0", "top"], {"flow": flow}),
            ("f", "free_fall", ["top", "bot"]),
            ("o", "contact", ["bot", "o"]),
        ]
    elif kind == "split":
        pts = {"a0": (50.0, 112.0), "top": (50.0, 63.0), "e": (92.0, 70.0), "bot": (45.0, 40.0), "o": (45.0, 8.0)}
        ctrl = [
            ("a", "contact", ["a0", "top"], {"flow": flow}),
            ("e", "contact", ["top", "e"]),
            ("f", "free_fall", ["top", "bot"]),
            ("o", "contact", ["bot", "o"]),
        ]
    elif kind == "pool_lip":
        pts = {"a0": (50.0, 114.0)}
        pts.update(_ring(50.0, 80.0, 14.0, 8, "p"))
        pts["lip"] = (50.0, 66.0)
        pts["bot"] = (50.0, 40.0)
        pts["o"] = (50.0, 8.0)
        ctrl = [
            ("a", "contact", ["a0", "p2"], {"flow": flow}),
            ("lake", "pool", [f"p{k}" for k in range(8)]),
            ("f", "free_fall", ["lip", "bot"]),
            ("o", "contact", ["bot", "o"]),
        ]
    elif kind == "into_pool":
        pts = {"a0": (50.0, 112.0), "top": (50.0, 62.0), "bot": (50.0, 38.0), "o": (50.0, 6.0)}
        pts.update(_ring(50.0, 38.0, 14.0, 8))
        ctrl = [
            ("a", "contact", ["a0", "top"], {"flow": flow}),
            ("f", "free_fall", ["top", "bot"]),
            ("lake", "pool", [f"q{k}" for k in range(8)]),
            ("o", "contact", ["q6", "o"]),
        ]
    elif kind == "acute":
        a = np.radians(angle_deg)
        j = np.array([50.0, 10.0])
        pts = {"j": tuple(j), "o": (50.0, 2.0)}
        for name, s in (("a", 1.0), ("b", -1.0)):
            d = np.array([s * np.sin(a / 2), np.cos(a / 2)])
            pts[f"{name}0"] = tuple(j + 44.0 * d)
        ctrl = [("a", "contact", ["a0", "j"], {"flow": flow}), ("b", "contact", ["b0", "j"], {"flow": flow}), ("o", "contact", ["j", "o"])]
    elif kind == "fall":
        pts = {"a0": (50.0, 112.0), "top": (50.0, 70.0), "bot": (50.0, 44.0), "o": (50.0, 8.0)}
        ctrl = [("a", "contact", ["a0", "top"], {"flow": flow}), ("f", "free_fall", ["top", "bot"]), ("o", "contact", ["bot", "o"])]
    else:
        raise ValueError(kind)
    return net_from(pts, ctrl, params)
