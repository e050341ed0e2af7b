"""Issue 14 / Fig. 3.24: the continuous move (small steps, the color kept, elements only temporarily removed)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from smartshapes.errors import BadInput
from smartshapes.worldbrush import World, move, paste, rect_zone
from smartshapes.worldbrush.analysis import fidelity_radii, pcf_errors, pcf_set
from smartshapes.worldbrush.motion import MoveSession, move_path


def _scene(a, b, seed):
    """A 6 x 2 strip of color b with a 2 x 2 patch of color a at its west end."""
    rng = np.random.default_rng(seed)
    w, _ = paste(World((0, 6, 0, 2), ["point"]), b, rect_zone(0, 0, 6, 2), rng=rng)
    w, _ = paste(w, a, rect_zone(0, 0, 2, 2), rng=rng)
    return w


def _mae(points, g_ex, r):
    return pcf_errors(g_ex, pcf_set({"point": points}, (0, 2, 0, 2), r, [("point", "point")]))["mae"]


def test_a_continuous_move_keeps_the_pcf_in_the_moved_zone_as_well_as_a_paste(points_world, exemplar_color):
    a, b = exemplar_color("cells"), exemplar_color("japanesepines")
    ex = points_world("cells")
    r = fidelity_radii((0, 1, 0, 1))
    g_ex = pcf_set({"point": ex.points("point")}, ex.extent, r, [("point", "point")])
    moved, pasted = [], []
    for s in range(3):
        w = _scene(a, b, s)
        out, rep = move(w, rect_zone(0, 0, 2, 2), (3.0, 0.0), rng=np.random.default_rng(10 + s), color=a, steps=24)
        assert rep["steps"] == 24 and rep["most_hidden"] > 0
        inside = (out.xy[:, 0] >= 3) & (out.xy[:, 0] < 5)
        moved.append(_mae(out.xy[inside] - [3, 0], g_ex, r))
        p, _ = paste(w, a, rect_zone(3, 0, 5, 2), rng=np.random.default_rng(20 + s))
        inside = (p.xy[:, 0] >= 3) & (p.xy[:, 0] < 5)
        pasted.append(_mae(p.xy[inside] - [3, 0], g_ex, r))
        # the environment the zone crossed is back, untouched, behind it
        behind = lambda W: {tuple(v) for v in np.round(W.xy[(W.xy[:, 0] >= 2.4) & (W.xy[:, 0] < 2.6)], 12)}
        assert behind(out) == behind(w)
        # cells' hard core holds inside the moved zone and across its border
        P = out.xy[(out.xy[:, 0] >= 2.6) & (out.xy[:, 0] < 5.4)]
        mine = np.isin(out.ids[(out.xy[:, 0] >= 2.6) & (out.xy[:, 0] < 5.4)], w.ids[w.xy[:, 0] < 2])
        pr = cKDTree(P).query_pairs(0.06, output_type="ndarray")
        assert not np.any(mine[pr[:, 0]] & mine[pr[:, 1]])
    assert np.mean(moved) <= 1.25 * np.mean(pasted), (moved, pasted)


def test_hidden_elements_come_back_and_discarded_ones_are_counted(exemplar_color):
    a, b = exemplar_color("cells"), exemplar_color("japanesepines")
    w = _scene(a, b, 5)
    s = MoveSession(w, rect_zone(0, 0, 2, 2), rng=np.random.default_rng(0), color=a)
    hidden = []
    for d in move_path((3.0, 0.0), steps=12):
        hidden.append(s.step(d)["hidden"])
    assert max(hidden) > 0
    mid = s.world()
    assert len(mid) < len(w)  # elements under the zone are out while it covers them
    out, rep = s.finish()
    assert rep["kept_identity"] + rep["discarded"] + rep["left_the_world"] == rep["selected"]
    assert rep["kept_identity"] >= 0.9 * rep["selected"]
    # the source is left empty, the destination's own elements of the type were replaced
    assert not np.any(out.xy[:, 0] < 1.5)


def test_move_paths_split_a_drag_into_equal_steps():
    d = move_path(path=[[0, 0], [1, 0], [1, 1]], steps=4)
    assert d.shape == (4, 2) and np.allclose(d.sum(axis=0), [1, 1]) and np.allclose(np.linalg.norm(d, axis=1), 0.5)
    assert len(move_path((1.0, 0.0), spacing=0.3)) == 4 and len(move_path((1.0, 0.0))) == 1
    with pytest.raises(BadInput, match="steps"):
        move_path((1.0, 0.0), steps=0)
