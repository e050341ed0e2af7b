"""Element: the complex-object hierarchy of thesis 3.1.1 (Table 3.1)."""

import copy
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.core.element import Element, Relation, relation
from smartshapes.errors import BadInput


def small_house():
    house = Element("house", {"height": 6.0})
    floor0 = house.add_child(Element("floor", {"level": 0}))
    floor1 = house.add_child(Element("floor", {"level": 1}))
    roof = house.add_child(Element("roof", {"slope": 0.5}))
    walls = [floor0.add_child(Element("wall", {"length": 4.0 + i})) for i in range(4)]
    win = walls[0].add_child(Element("window", {"size": np.array([1.0, 1.2])}))
    return house, floor0, floor1, roof, walls, win


def test_parent_and_children_satisfy_e_in_C_of_P_e():
    house, *_ = small_house()
    for e in house.descendants():
        assert any(c is e for c in e.parent.children)
    assert house.parent is None and house.root is house


def test_preorder_visits_parents_before_children_and_postorder_after():
    house, floor0, floor1, roof, walls, win = small_house()
    pre = list(house.preorder())
    post = list(house.postorder())
    assert pre[0] is house and post[-1] is house
    assert len(pre) == len(post) == len(house) == 9
    pos_pre = {id(e): i for i, e in enumerate(pre)}
    pos_post = {id(e): i for i, e in enumerate(post)}
    for e in house.descendants():
        assert pos_pre[id(e.parent)] < pos_pre[id(e)]
        assert pos_post[id(e.parent)] > pos_post[id(e)]
    # children order is kept
    assert [e.type for e in pre] == ["house", "floor", "wall", "window", "wall", "wall", "wall", "floor", "roof"]


def test_ancestors_go_up_to_the_root():
    house, floor0, *_, win = small_house()
    assert [a.type for a in win.ancestors()] == ["wall", "floor", "house"]
    assert win.depth == 3 and house.depth == 0


def test_relation_of_element_to_emitter_follows_3_4_3_3():
    house, floor0, floor1, roof, walls, win = small_house()
    # the emitter is the element's parent: a deformation coming down
    assert relation(walls[0], floor0) is Relation.PARENT
    # the emitter is one of the element's children: coming up
    assert relation(floor0, walls[0]) is Relation.CHILD
    assert relation(floor0, floor0) is Relation.SELF
    # siblings, grand-parents and the user (None) are "none"
    assert relation(floor0, floor1) is Relation.NONE
    assert relation(win, floor0) is Relation.NONE
    assert relation(floor0, None) is Relation.NONE
    assert floor0.relation_to(house) is Relation.PARENT


def test_deep_copy_keeps_ids_and_is_independent():
    house, *_, win = small_house()
    c = house.copy()
    assert c.same_as(house)
    assert [e.id for e in c.preorder()] == [e.id for e in house.preorder()]
    cw = c.find(win.id)
    cw.params["size"][0] = 99.0
    assert win.params["size"][0] == 1.0
    assert not c.same_as(house)
    assert copy.deepcopy(house).same_as(house)
    assert c.parent is None


def test_copy_with_new_ids_gives_unique_ids():
    house, *_ = small_house()
    c = house.copy(new_ids=True)
    assert set(e.id for e in c.preorder()).isdisjoint(e.id for e in house.preorder())
    assert [e.type for e in c.preorder()] == [e.type for e in house.preorder()]


def test_json_round_trip_is_exact_including_float_arrays_and_tags():
    house, floor0, *_ = small_house()
    floor0.persistent = True
    floor0.params["pts"] = np.random.default_rng(1).normal(size=(5, 3))
    floor0.params["ints"] = np.arange(4, dtype=np.int32)
    back = Element.from_json(house.to_json())
    assert back.same_as(house)
    assert back.find(floor0.id).persistent
    assert back.find(floor0.id).params["ints"].dtype == np.int32


def test_loaded_ids_never_collide_with_fresh_ones():
    house, *_ = small_house()
    data = house.to_dict()
    data["id"] = "e999999"
    back = Element.from_dict(data)
    fresh = Element("x")
    assert int(fresh.id[1:]) > 999999
    assert fresh.id not in back.index()


def test_moving_a_child_detaches_it_from_its_old_parent():
    house, floor0, floor1, roof, walls, win = small_house()
    floor1.add_child(walls[1])
    assert walls[1].parent is floor1
    assert all(c is not walls[1] for c in floor0.children)
    floor0.replace_child(walls[0], Element("wall", {"length": 1.0}))
    assert walls[0].parent is None and len(floor0.children) == 3


def test_cycles_and_bad_values_are_refused_with_clear_errors():
    house, floor0, *_, win = small_house()
    with pytest.raises(BadInput, match="own descendant"):
        win.add_child(house)
    with pytest.raises(BadInput, match="non-empty string"):
        Element("")
    with pytest.raises(BadInput, match="cannot be saved"):
        Element("x", {"f": object()}).to_dict()
    with pytest.raises(BadInput, match="not valid JSON"):
        Element.from_json("{oops", where="tree.json")
    with pytest.raises(BadInput, match=r"tree.json.children\[0\]: missing 'type'"):
        Element.from_dict({"type": "a", "children": [{"params": {}}]}, where="tree.json")
    with pytest.raises(BadInput, match="share the id"):
        Element.from_dict({"type": "a", "id": "k", "children": [{"type": "b", "id": "k"}]})
    with pytest.raises(BadInput, match="no element with id"):
        house.find("nope")


def test_deep_hierarchies_do_not_hit_the_recursion_limit():
    root = Element("branch")
    e = root
    for _ in range(5000):
        e = e.add_child(Element("branch"))
    assert len(root) == 5001
    assert next(root.postorder()) is e
    assert e.depth == 5000
    c = root.copy()
    assert len(c) == 5001


# --- properties over random hierarchies -------------------------------------------------------
params_st = st.dictionaries(
    st.sampled_from(["a", "b", "radius", "name"]),
    st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.integers(-5, 5), st.text(max_size=5)),
    max_size=3,
)


@st.composite
def trees(draw):
    n = draw(st.integers(1, 25))
    parents = [draw(st.integers(0, i - 1)) for i in range(1, n)]
    els = [Element(draw(st.sampled_from(["tree", "branch", "leaf"])), draw(params_st)) for _ in range(n)]
    for i, p in enumerate(parents, start=1):
        els[p].add_child(els[i])
    return els[0]


@settings(max_examples=60, deadline=None)
@given(trees())
def test_any_hierarchy_round_trips_through_json(root):
    text = root.to_json()
    json.loads(text)  # plain JSON
    assert Element.from_json(text).same_as(root)
    assert root.copy().same_as(root)


@settings(max_examples=60, deadline=None)
@given(trees())
def test_traversals_visit_every_element_once(root):
    pre = [e.id for e in root.preorder()]
    post = [e.id for e in root.postorder()]
    assert sorted(pre) == sorted(post) and len(set(pre)) == len(pre) == len(root)
    for e in root.preorder():
        for c in e.children:
            assert relation(c, e) is Relation.PARENT and relation(e, c) is Relation.CHILD
