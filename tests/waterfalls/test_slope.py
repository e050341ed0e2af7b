"""Minimum-slope correction (Fig. 4.4) and loop removal."""

from __future__ import annotations

import numpy as np
import pytest

from waterfalls.waterfall_scenes import hugo_network, net_from, plane_terrain
from smartshapes.examples.waterfall_scene import example_network
from smartshapes.waterfalls.params import WaterfallParams
from smartshapes.waterfalls.slope import correct_slopes


def _deficits(C):
    p = C.network.params
    out = []
    for c in C.network.controllers.values():
        if c.is_arc:
            for a, b in zip(c.points, c.points[1:]):
                d = np.hypot(*(C.xyz[b][:2] - C.xyz[a][:2]))
                out.append(max(p.min_slope * d, p.min_drop) - (C.xyz[a][2] - C.xyz[b][2]))
    return np.array(out)


def test_a_rising_chain_is_lowered_point_by_point_to_the_minimum_slope():
    T = plane_terrain((30, 30))
    params = WaterfallParams(min_slope=0.1)
    net = net_from({"a": (1, 1, 10.0), "b": (11, 1, 12.0), "c": (21, 1, 5.0)}, [("r", "contact", ["a", "b", "c"])], params)
    C = correct_slopes(net, T)
    assert C.xyz["a"][2] == 10.0
    assert C.xyz["b"][2] == pytest.approx(9.0)  # 10 - 0.1 * 10
    assert C.xyz["c"][2] == pytest.approx(5.0)  # already low enough: untouched
    assert [x["point"] for x in C.report.lowered] == ["b"]


def test_junction_takes_the_lowest_requirement_of_all_incoming_controllers():
    T = plane_terrain((40, 40))
    params = WaterfallParams(min_slope=0.1)
    pts = {"a": (1, 1, 10.0), "b": (1, 21, 6.0), "j": (11, 11, 20.0), "o": (30, 11, 0.0)}
    net = net_from(pts, [("r1", "contact", ["a", "j"]), ("r2", "contact", ["b", "j"]), ("out", "contact", ["j", "o"])], params)
    C = correct_slopes(net, T)
    d = np.hypot(10, 10)
    assert C.xyz["j"][2] == pytest.approx(6.0 - 0.1 * d)
    assert (_deficits(C) <= 1e-9).all()


def test_pool_planes_are_lowered_and_attached_points_take_the_level():
    T = plane_terrain((40, 40))
    pts = {"a": (5, 35, 8.0), "top": (20, 25, 7.0), "bot": (20, 15, 50.0), "o": (35, 5, 0.0)}
    for k in range(6):
        pts[f"q{k}"] = (20 + 5 * np.cos(k), 15 + 5 * np.sin(k), 9.0)
    net = net_from(pts, [("c", "contact", ["a", "top"]), ("f", "free_fall", ["top", "bot"]), ("p", "pool", [f"q{k}" for k in range(6)]), ("out", "contact", ["bot", "o"])])
    C = correct_slopes(net, T)
    assert C.levels["p"] < 7.0
    assert C.xyz["bot"][2] == pytest.approx(C.levels["p"])
    assert C.report.pools_lowered and C.report.pools_lowered[0]["pool"] == "p"


def test_loops_are_detected_and_the_latest_controller_is_removed():
    T = plane_terrain((30, 30))
    pts = {"a": (2, 2, 10.0), "b": (12, 2, 9.0), "c": (12, 12, 8.0), "d": (25, 25, 1.0)}
    net = net_from(pts, [("ab", "contact", ["a", "b"]), ("bc", "contact", ["b", "c"]), ("ca", "contact", ["c", "a"]), ("cd", "contact", ["c", "d"])])
    C = correct_slopes(net, T)
    assert C.report.loops == [{"cycle": ["ab", "bc", "ca"], "removed": "ca"}]
    assert "ca" not in C.network.controllers and "cd" in C.network.controllers
    assert (_deficits(C) <= 1e-9).all()


@pytest.mark.parametrize("name", ["hugo", "frontrange", "zion", "exploradores"])
def test_every_arc_goes_downhill_with_the_minimum_slope_on_real_terrains(dem, name):
    T = dem(name)
    net = hugo_network() if name == "hugo" else example_network(T, seed=1)
    # push some points up so that the correction has work to do
    for i, p in enumerate(list(net.points.values())[::3]):
        p.offset = (p.offset or 0.0) + 5.0 * (i % 4)
    C = correct_slopes(net, T)
    assert (_deficits(C) <= 1e-9).all()
