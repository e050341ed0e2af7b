"""The coherency protocol: internal and hierarchical checks return measurable violations (3.1.2)."""

import numpy as np
import pytest

from smartshapes.core.coherency import CoherencyChecks
from smartshapes.core.element import Element
from smartshapes.errors import BadInput, IncoherentObject


def branch(start, end, radius, *kids):
    return Element("branch", {"start": np.array(start, float), "end": np.array(end, float), "radius": radius}, list(kids))


@pytest.fixture
def checks():
    c = CoherencyChecks()

    @c.internal("branch", tolerance=1e-9, unit="m")
    def positive_radius(e):
        """A branch has a positive radius."""
        return max(0.0, -e.params["radius"])

    @c.hierarchical("branch", tolerance=1e-6, unit="m")
    def children_attached(e):
        """Each sub-branch starts at the end of its parent."""
        return [(c.id, float(np.linalg.norm(c.params["start"] - e.params["end"]))) for c in e.children]

    return c


def test_coherent_tree_has_no_violation(checks):
    t = branch([0, 0, 0], [0, 0, 1], 0.2, branch([0, 0, 1], [0, 1, 2], 0.1), branch([0, 0, 1], [1, 0, 2], 0.1))
    assert checks.violations(t) == []
    assert checks.is_coherent(t)
    assert checks.measure(t) == {"branch.positive_radius": 0.0, "branch.children_attached": 0.0}


def test_detached_child_is_reported_with_the_distance_it_moved(checks):
    kid = branch([0.3, 0, 1.4], [0, 1, 2], 0.1)
    t = branch([0, 0, 0], [0, 0, 1], 0.2, kid)
    (v,) = checks.violations(t)
    assert v.check == "branch.children_attached" and v.kind == "hierarchical"
    assert v.element_id == t.id and v.detail == kid.id
    assert v.magnitude == pytest.approx(0.5)
    assert "0.5m" in str(v)
    with pytest.raises(IncoherentObject, match="children_attached") as err:
        checks.assert_coherent(t, what="tree")
    assert err.value.violations == [v]


def test_kind_filter_and_nan_counts_as_violation(checks):
    t = branch([0, 0, 0], [0, 0, 1], float("nan"))
    internal = checks.violations(t, kind="internal")
    assert len(internal) == 0  # max(0, -nan) is 0 in python: the check decides
    c = CoherencyChecks()
    c.register("branch", "internal", lambda e: float("nan"), name="always_nan")
    assert c.violations(t)[0].magnitude == float("inf")


def test_merge_and_describe(checks):
    other = CoherencyChecks()
    other.register("leaf", "internal", lambda e: 0.0, name="leaf.ok")
    both = checks.merge(other)
    names = {d["name"] for d in both.describe()}
    assert names == {"branch.positive_radius", "branch.children_attached", "leaf.ok"}
    assert "starts at the end" in [d for d in both.describe() if d["name"] == "branch.children_attached"][0]["doc"]
    with pytest.raises(BadInput):
        other.register("x", "sideways", lambda e: 0.0)


def test_summarize_counts_types_and_violations_as_info_reports_them(checks):
    from smartshapes.core.coherency import summarize

    kid = branch([0.3, 0, 1.4], [0, 1, 2], 0.1)
    t = Element("tree", {}, [branch([0, 0, 0], [0, 0, 1], 0.2, kid, branch([0, 0, 1], [1, 0, 2], 0.1))])
    s = summarize(t)
    assert s == {"root_type": "tree", "elements": 4, "depth": 2, "types": {"branch": 3, "tree": 1}, "persistent": 0}
    co = summarize(t, checks)["coherency"]
    assert co["checks"] == 2 and co["violations"] == 1 and co["by_check"] == {"branch.children_attached": 1}
    assert co["worst"]["branch.children_attached"] == pytest.approx(0.5) and co["first"] == [str(checks.violations(t)[0])]
