"""Deformation types (thesis 3.4.2.1): values with a type tag, evaluated on arrays, user-extensible."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from smartshapes.core.transforms import axis_angle
from smartshapes.errors import BadInput
from smartshapes.grammars import (
    Affine,
    Colour,
    Deformation,
    Offset,
    RadiusChange,
    Scale,
    Sculpt,
    Translate,
    deform,
    deformation_from_dict,
    deformation_types,
    falloff,
    get_grammar,
    register_deformation,
)
from smartshapes.grammars.library.tree import grammar_tree


def test_falloff_is_one_at_the_centre_zero_at_the_rim_and_smooth():
    s = np.linspace(0, 1.5, 301)
    w = falloff(s)
    assert w[0] == 1.0 and np.all(w[s >= 1] == 0.0)
    assert np.all(np.diff(w) <= 0)
    h = 1e-6
    slope_at_rim = (falloff(1 - h) - falloff(1.0)) / h
    assert abs(slope_at_rim) < 1e-6  # C1 (indeed C2) at the rim


def test_sculpt_is_a_weighted_local_translation():
    d = Sculpt([1.0, 0, 0], [0, 0, 2.0], 2.0)
    P = np.array([[1.0, 0, 0], [2.0, 0, 0], [4.0, 0, 0]])
    Q = d(P)
    np.testing.assert_allclose(Q[0], [1, 0, 2])
    np.testing.assert_allclose(Q[1], [2, 0, 2 * (1 - 0.25) ** 3])
    np.testing.assert_array_equal(Q[2], P[2])
    lo, hi = d.support()
    np.testing.assert_array_equal(lo, [-1, -2, -2])


def test_affine_family_agrees_with_its_matrix():
    P = np.random.default_rng(0).normal(size=(20, 3))
    for d in (Affine(axis_angle([0, 0, 1], 0.3)), Translate([1.0, 2, 3]), Scale([2.0, 1, 0.5], [1.0, 1, 1])):
        M = d.matrix
        np.testing.assert_allclose(d(P), P @ M[:3, :3].T + M[:3, 3], atol=1e-12)
    assert Translate([1.0, 0, 0]).is_rigid() and Affine(axis_angle([1, 0, 0], 1.0)).is_rigid()
    assert not Scale([2.0, 1, 1]).is_rigid()


@pytest.mark.parametrize(
    "bad",
    [
        lambda: Sculpt([0, 0, np.nan], [0, 0, 1], 1.0),
        lambda: Sculpt([0, 0, 0], [0, 0, 1], 0.0),
        lambda: Affine(np.zeros((4, 4))),
        lambda: Affine(np.eye(3)),
        lambda: Scale([1.0, 0.0, 1.0]),
        lambda: RadiusChange([0, 0, 0], 1.0, -1.0),
        lambda: Colour([1.5, 0, 0], [0, 0, 0], 1.0),
    ],
)
def test_invalid_deformations_are_refused(bad):
    with pytest.raises(BadInput):
        bad()


def test_every_deformation_round_trips_through_json():
    ds = [
        Sculpt([1.0, 2, 3], [0.1, 0.2, 0.3], 1.5),
        Affine(axis_angle([0, 1, 0], 0.2)),
        Translate([1.0, 0, 0]),
        Scale([1.0, 2, 3], [0.0, 1, 0]),
        RadiusChange([0.0, 0, 1], 2.0, 0.5),
        Colour([0.2, 0.3, 0.4], [1.0, 1, 1], 3.0, 0.5),
        Offset(Sculpt([0.0, 0, 0], [1.0, 0, 0], 2.0), [0.0, 0, 1]),
    ]
    P = np.random.default_rng(1).normal(size=(7, 3))
    for d in ds:
        back = deformation_from_dict(d.to_dict())
        assert type(back) is type(d) and back.kind == d.kind
        if d.geometric:
            np.testing.assert_array_equal(back(P), d(P))
    with pytest.raises(BadInput, match="unknown deformation kind"):
        deformation_from_dict({"kind": "melt"})


def test_a_user_registered_geometric_deformation_flows_through_the_library_rules():
    @register_deformation
    @dataclass(frozen=True, eq=False, repr=False)
    class Twist(Deformation):
        """Rotation about z by ``rate * z`` radians."""

        kind: ClassVar[str] = "twist"
        geometric: ClassVar[bool] = True
        rate: float = 0.1

        def __call__(self, points):
            P = np.atleast_2d(np.asarray(points, dtype=np.float64))
            a = self.rate * P[:, 2]
            c, s = np.cos(a), np.sin(a)
            return np.column_stack([c * P[:, 0] - s * P[:, 1], s * P[:, 0] + c * P[:, 1], P[:, 2]])

    assert deformation_types()["twist"] is Twist
    g = get_grammar("tree")
    tree = grammar_tree(seed=2, depth=3)
    out = deform(g, tree, Twist(0.3))
    assert g.checks.violations(out.root) == []
    assert not np.allclose(out.root.of_type("branch")[-1].params["end"], tree.of_type("branch")[-1].params["end"])


def test_aligned_translation_has_one_row_per_element():
    d = Translate(np.arange(12.0).reshape(4, 3))
    assert d.aligned() == 4
    np.testing.assert_array_equal(d.row(2).vector, [6, 7, 8])
    np.testing.assert_array_equal(d.take(np.array([3, 0])).vector, [[9, 10, 11], [0, 1, 2]])
    with pytest.raises(BadInput):
        d.matrix
