"""Minimum-slope correction with the least change (our departure from Fig. 4.4) and loop removal."""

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


def _qp(t, w, edges, gaps):
    """Reference solution of the least-change problem by SLSQP."""
    from scipy.optimize import minimize

    cons = [
        {"type": "ineq", "fun": (lambda z, a=a, b=b, g=g: z[a] - z[b] - g), "jac": (lambda z, a=a, b=b: np.eye(len(t))[a] - np.eye(len(t))[b])}
        for (a, b), g in zip(edges, gaps)
    ]
    res = minimize(
        lambda z: np.sum(w * (z - t) ** 2),
        t.copy(),
        jac=lambda z: 2 * w * (z - t),
        constraints=cons,
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 500},
    )
    return res.x


def test_a_rising_chain_is_fixed_with_the_least_change():
    T = plane_terrain((30, 30))
    params = WaterfallParams(min_slope=0.1)
    net = net_from({"a": (1, 1, 10.0), "b": (11, 1, 12.0), "c": (21, 1, 5.0)}, [("r", "contact", ["a", "b", "c"])], params)
    C = correct_slopes(net, T)
    # weights 5, 10, 5 (half the adjacent spans); u = z + cumulated drops = 10, 13, 7 -> PAVA 12, 12, 7
    assert [C.xyz[k][2] for k in "abc"] == pytest.approx([12.0, 11.0, 5.0])
    assert [x["point"] for x in C.report.raised] == ["a"] and [x["point"] for x in C.report.lowered] == ["b"]
    assert (_deficits(C) <= 1e-9).all()
    # it changes less (weighted squares) than the thesis's lowering of b to 9
    w = np.array([5.0, 10.0, 5.0])
    ours = np.sum(w * (np.array([12.0, 11.0, 5.0]) - [10, 12, 5]) ** 2)
    thesis = np.sum(w * (np.array([10.0, 9.0, 5.0]) - [10, 12, 5]) ** 2)
    assert ours < thesis


def test_a_pit_is_bridged_not_dug():
    T = plane_terrain((60, 60))
    # a river on the terrain, with a 30 m deep pit at its third point
    zs = [100.0, 99.0, 70.0, 97.0, 96.0, 95.0]
    pts = {f"p{i}": (2 + 10 * i, 5, z) for i, z in enumerate(zs)}
    net = net_from(pts, [("r", "contact", list(pts))], WaterfallParams(min_slope=0.01))
    C = correct_slopes(net, T)
    z = np.array([C.xyz[f"p{i}"][2] for i in range(6)])
    assert (_deficits(C) <= 1e-9).all()
    # the pit is raised by most of its depth, the points after it come down a little: the
    # least-squares level of the block; the thesis's lowering would take them all below 70 m
    assert z[2] - 70.0 > 15.0
    assert z.min() > 85.0
    assert np.abs(z - zs).max() == pytest.approx(z[2] - 70.0)


@pytest.mark.parametrize("seed", range(6))
def test_least_change_matches_a_quadratic_programme_on_random_networks(seed):
    from smartshapes.waterfalls.isotonic import least_change_chain, least_change_dag

    rng = np.random.default_rng(seed)
    n = 12
    t = rng.normal(0, 5, n).cumsum() * 0.3 - np.arange(n)
    w = rng.uniform(0.5, 3.0, n)
    # a chain: PAVA is exact
    g = rng.uniform(0.0, 1.0, n - 1)
    chain = least_change_chain(t, g, w)
    ref = _qp(t, w, [(i, i + 1) for i in range(n - 1)], g)
    assert np.abs(chain - ref).max() < 1e-4
    # a DAG (a tree with a split and a confluence): the dual ascent
    edges = [(i, i + 1) for i in range(n - 1)] + [(0, 5), (2, 9), (4, 11)]
    gaps = rng.uniform(0.0, 1.0, len(edges))
    z, _ = least_change_dag(t, w, np.array(edges), gaps, np.arange(n))
    ref = _qp(t, w, edges, gaps)
    assert all(z[a] - z[b] >= gg - 1e-9 for (a, b), gg in zip(edges, gaps))
    assert np.sum(w * (z - t) ** 2) <= np.sum(w * (ref - t) ** 2) + 1e-5


def test_pinned_chain_stays_between_its_ends():
    from smartshapes.waterfalls.isotonic import least_change_chain

    t = np.array([10.0, 12.0, 3.0, 8.0, 1.0])
    z = least_change_chain(t, np.full(4, 0.5), first=9.0, last=2.0)
    assert z[0] == 9.0 and z[-1] == 2.0
    assert (np.diff(z) <= -0.5 + 1e-12).all()
    z = least_change_chain(t, np.full(4, 5.0), first=9.0, last=7.0)  # not enough room: gaps shrink to fit
    assert z[0] == 9.0 and z[-1] == 7.0 and (np.diff(z) < 0).all()


def test_junction_heights_are_the_least_change_of_all_incoming_controllers():
    T = plane_terrain((40, 40))
    params = WaterfallParams(min_slope=0.1)
    pts = {"a": (1, 1, 10.0), "b": (1, 21, 6.0), "j": (11, 11, 20.0), "o": (30, 11, 0.0)}
    net = net_from(pts, [("r1", "contact", ["a", "j"]), ("r2", "contact", ["b", "j"]), ("out", "contact", ["j", "o"])], params)
    C = correct_slopes(net, T)
    assert (_deficits(C) <= 1e-9).all()
    d = np.hypot(10, 10)
    ids = ["a", "b", "j", "o"]
    w = np.array([d / 2, d / 2, d + 9.5, 9.5])
    t = np.array([10.0, 6.0, 20.0, 0.0])
    ref = _qp(t, w, [(0, 2), (1, 2), (2, 3)], [0.1 * d, 0.1 * d, 1.9])
    assert [C.xyz[k][2] for k in ids] == pytest.approx(ref, abs=1e-4)


def test_pool_planes_move_with_the_network_and_attached_points_take_the_level():
    T = plane_terrain((40, 40))
    pts = {"a": (5, 35, 8.0), "top": (20, 25, 7.0), "bot": (20, 15, 50.0), "o": (35, 5, 0.0)}
    for k in range(6):
        pts[f"q{k}"] = (20 + 5 * np.cos(k), 15 + 5 * np.sin(k), 9.0)
    net = net_from(
        pts,
        [
            ("c", "contact", ["a", "top"]),
            ("f", "free_fall", ["top", "bot"]),
            ("p", "pool", [f"q{k}" for k in range(6)]),
            ("out", "contact", ["bot", "o"]),
        ],
    )
    C = correct_slopes(net, T)
    assert C.levels["p"] < C.xyz["top"][2]
    assert C.xyz["bot"][2] == pytest.approx(C.levels["p"])
    assert C.report.pools_lowered and C.report.pools_lowered[0]["pool"] == "p"
    assert (_deficits(C) <= 1e-9).all()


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


@pytest.mark.parametrize("seed", range(4))
def test_fine_path_spans_are_each_the_pinned_least_change_profile(seed):
    from smartshapes.waterfalls.isotonic import least_change_chain, least_change_spans

    rng = np.random.default_rng(seed)
    m = 40
    step = rng.uniform(0.5, 2.0, m - 1)
    target = 50 - np.cumsum(np.concatenate([[0], step])) * 0.05 + rng.normal(0, 1.0, m)
    ci = np.array([0, 7, 15, 16, 30, m - 1])
    ctrl_z = np.sort(rng.uniform(40, 50, ci.size))[::-1]
    z = least_change_spans(target, step, ci, ctrl_z, 0.01)
    for k in range(ci.size - 1):
        i0, i1 = ci[k], ci[k + 1]
        d = step[i0:i1]
        s_eff = max(0.0, min(0.01, 0.5 * (ctrl_z[k] - ctrl_z[k + 1]) / d.sum()))
        w = np.concatenate([[0.0], d]) + np.concatenate([d, [0.0]])
        ref = least_change_chain(target[i0 : i1 + 1], s_eff * d, np.maximum(w, 1e-9), first=ctrl_z[k], last=ctrl_z[k + 1])
        np.testing.assert_allclose(z[i0 : i1 + 1], ref, atol=1e-9)
        assert (np.diff(z[i0 : i1 + 1]) <= -s_eff * d + 1e-9).all()
